"""Dead-zone normalised least squares (eqs. 6–10): properties P1, P2 and plain NLS."""

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from itnn_mujoco.core.identification import dead_zone_update, discount, windowed_update

TAU = 0.01


def regression(rng, K, d, n, eta):
    """K independent instants with true weights W* and noise ‖v‖ ≤ η."""
    W_true = rng.normal(size=(K, d, n))

    def sample():
        Y = rng.normal(size=(K, d)) * rng.uniform(0.2, 3.0, size=(K, 1))
        v = rng.normal(size=(K, n))
        v *= (eta * rng.uniform(0, 1, size=(K, 1))) / np.linalg.norm(v, axis=1, keepdims=True)
        dz = TAU * (np.einsum("kdn,kd->kn", W_true, Y) + v)
        return Y, dz

    return W_true, sample


def test_P1_P2_with_bounded_noise(rng):
    K, d, n, gamma, eta, eps = 40, 6, 2, 2.0, 0.05, 1e-3
    W_true, sample = regression(rng, K, d, n, eta)
    W = np.zeros((K, d, n))
    F = np.broadcast_to(gamma * np.eye(d), (K, d, d)).copy()
    alpha = 1 + d * gamma
    steps, excess, updates = [], [], []
    for _ in range(800):
        Y, dz = sample()
        res = dead_zone_update(W, F, Y, dz, tau=TAU, eta=eta, mu=0.0, epsilon=eps, alpha=alpha)
        # F never grows: F(i−1) − F(i) is positive semidefinite
        drop = np.linalg.eigvalsh(F - res.F)
        assert drop.min() >= -1e-12 * gamma
        # F stays symmetric positive definite
        np.testing.assert_allclose(res.F, np.swapaxes(res.F, 1, 2), atol=1e-12)
        assert np.linalg.eigvalsh(res.F).min() > 0
        steps.append(np.linalg.norm(res.W - W, axis=(1, 2)))
        excess.append(res.w2 - res.delta2)
        updates.append(res.updated)
        W, F = res.W, res.F
    steps, updates = np.array(steps), np.array(updates)
    pos = np.maximum(np.array(excess), 0.0)  # (w² − δ̄²)⁺ per iteration and instant
    windows = [(0, 10), (100, 200), (200, 400), (400, 600), (600, 800)]
    # P1: Ŵ converges: the largest step shrinks window after window
    step_max = [steps[a:b].max() for a, b in windows]
    assert all(x > y for x, y in itertools.pairwise(step_max))
    assert step_max[-1] < 1e-2 * step_max[0]
    # Ŵ is close to the truth (noise-limited)
    assert np.median(np.linalg.norm(W - W_true, axis=(1, 2))) < 0.1
    # P2: lim sup (w² − δ̄²) ≤ 0: the excess over the dead zone dies out
    ex_max = [pos[a:b].max() for a, b in windows]
    assert all(x > y for x, y in itertools.pairwise(ex_max))
    assert ex_max[-1] < 1e-3 * ex_max[0]
    # the dead zone works: late samples mostly do not update
    assert updates[-200:].mean() < 0.25 and updates[:10].mean() > 0.9


def test_plain_nls_when_eta_mu_zero(rng):
    """η = μ' = 0: every sample updates and it equals textbook normalised RLS."""
    K, d, n, gamma = 10, 5, 3, 0.7
    _, sample = regression(rng, K, d, n, 0.0)
    W = np.zeros((K, d, n))
    F = np.broadcast_to(gamma * np.eye(d), (K, d, d)).copy()
    info = np.broadcast_to(np.eye(d) / gamma, (K, d, d)).copy()  # F⁻¹, information form
    W_ref = W.copy()
    for _ in range(30):
        Y, dz = sample()
        res = dead_zone_update(
            W, F, Y, dz, tau=TAU, eta=0.0, mu=0.0, epsilon=1e-3, alpha=1 + d * gamma
        )
        assert res.updated.all()
        for k in range(K):
            s = 1 + np.linalg.norm(Y[k])
            yb, zb = Y[k] / s, dz[k] / s / TAU
            info[k] += np.outer(yb, yb)  # F(i)⁻¹ = F(i−1)⁻¹ + ȲȲᵀ
            Fk = np.linalg.inv(info[k])
            W_ref[k] = W_ref[k] + Fk @ np.outer(yb, zb - W_ref[k].T @ yb)
        np.testing.assert_allclose(res.F, np.linalg.inv(info), rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(res.W, W_ref, rtol=1e-7, atol=1e-9)
        W, F = res.W, res.F


def test_noise_free_converges_to_truth(rng):
    K, d, n, gamma = 20, 4, 2, 5.0
    W_true, sample = regression(rng, K, d, n, 0.0)
    W = np.zeros((K, d, n))
    F = np.broadcast_to(gamma * np.eye(d), (K, d, d)).copy()
    errs = []
    for i in range(1000):
        Y, dz = sample()
        res = dead_zone_update(
            W, F, Y, dz, tau=TAU, eta=0.0, mu=0.0, epsilon=1e-3, alpha=1 + d * gamma
        )
        W, F = res.W, res.F
        if i in (9, 99, 999):
            errs.append(np.abs(W - W_true).max())
    # the prior F(0) = γI biases like a ridge term that fades as 1/i
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-2 and errs[2] < 0.2 * errs[1]


def test_dead_zone_blocks_small_errors():
    """A sample already explained within the dead zone leaves Ŵ and F unchanged."""
    d, n = 3, 1
    W = np.zeros((1, d, n))
    F = 1e-6 * np.eye(d)[None]
    Y = np.array([[1.0, 0.5, -0.2]])
    dz = TAU * np.array([[1e-4]])
    res = dead_zone_update(W, F, Y, dz, tau=TAU, eta=0.1, mu=0.0, epsilon=1e-3, alpha=1.0)
    assert not res.updated[0]
    np.testing.assert_array_equal(res.W, W)
    np.testing.assert_array_equal(res.F, F)


def test_inputs_are_not_modified(rng):
    K, d, n = 3, 4, 1
    W = rng.normal(size=(K, d, n))
    F = np.broadcast_to(np.eye(d), (K, d, d)).copy()
    W0, F0 = W.copy(), F.copy()
    dead_zone_update(
        W,
        F,
        rng.normal(size=(K, d)),
        rng.normal(size=(K, n)),
        tau=TAU,
        eta=0.0,
        mu=0.0,
        epsilon=1e-3,
        alpha=5.0,
    )
    np.testing.assert_array_equal(W, W0)
    np.testing.assert_array_equal(F, F0)


def test_windowed_update_equals_sequential_updates(rng):
    K, S, d, n = 5, 3, 4, 2
    W = np.zeros((K, d, n))
    F = np.broadcast_to(np.eye(d), (K, d, d)).copy()
    Y = rng.normal(size=(K, S, d))
    dz = rng.normal(size=(K, S, n))
    valid = np.ones((K, S), bool)
    valid[0, 0] = False
    kw = dict(tau=TAU, eta=0.0, mu=0.0, epsilon=1e-3, alpha=5.0)
    res = windowed_update(W, F, Y, dz, valid, **kw)
    for k in range(K):
        Wk, Fk = W[k : k + 1], F[k : k + 1]
        for s in range(S):
            if valid[k, s]:
                r = dead_zone_update(Wk, Fk, Y[k : k + 1, s], dz[k : k + 1, s], **kw)
                Wk, Fk = r.W, r.F
        np.testing.assert_allclose(res.W[k], Wk[0], rtol=1e-12)
        np.testing.assert_allclose(res.F[k], Fk[0], rtol=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    d=st.integers(1, 8),
    n=st.integers(1, 4),
    gamma=st.floats(1e-3, 1e3),
    seed=st.integers(0, 2**31),
    eta=st.floats(0, 1),
)
def test_F_stays_spd_and_never_grows(d, n, gamma, seed, eta):
    rng = np.random.default_rng(seed)
    W = np.zeros((1, d, n))
    F = gamma * np.eye(d)[None]
    for _ in range(20):
        Y = rng.normal(size=(1, d)) * 10.0 ** rng.uniform(-3, 3)
        dz = rng.normal(size=(1, n)) * 10.0 ** rng.uniform(-3, 3)
        res = dead_zone_update(
            W, F, Y, dz, tau=TAU, eta=eta, mu=0.0, epsilon=1e-3, alpha=1 + d * gamma
        )
        assert np.all(np.isfinite(res.W))
        ev = np.linalg.eigvalsh(res.F[0])
        assert ev.min() > 0
        assert np.linalg.eigvalsh(F[0] - res.F[0]).min() >= -1e-10 * gamma
        W, F = res.W, res.F


@pytest.mark.parametrize("mu", [0.0, 0.02])
def test_mu_widens_the_dead_zone(rng, mu):
    d, n = 3, 1
    res = dead_zone_update(
        np.zeros((1, d, n)),
        np.eye(d)[None],
        rng.normal(size=(1, d)),
        np.zeros((1, n)),
        tau=TAU,
        eta=0.0,
        mu=mu,
        epsilon=1e-3,
        alpha=4.0,
    )
    assert res.delta2[0] == pytest.approx(4.0 * (mu**2 + 1e-3 * mu))


def test_forgetting_is_exponentially_weighted_least_squares(rng):
    """ρ < 1 (a departure): F(i)⁻¹ = ρ F(i−1)⁻¹ + ȲȲᵀ, the same Ŵ recursion."""
    K, d, n, gamma, rho = 6, 4, 2, 0.5, 0.8
    _, sample = regression(rng, K, d, n, 0.0)
    W = np.zeros((K, d, n))
    F = np.broadcast_to(gamma * np.eye(d), (K, d, d)).copy()
    info = np.broadcast_to(np.eye(d) / gamma, (K, d, d)).copy()
    W_ref = W.copy()
    for _ in range(15):
        Y, dz = sample()
        res = dead_zone_update(
            W, F, Y, dz, tau=TAU, eta=0.0, mu=0.0, epsilon=1e-3, alpha=1 + d * gamma, forgetting=rho
        )
        for k in range(K):
            s = 1 + np.linalg.norm(Y[k])
            yb, zb = Y[k] / s, dz[k] / s / TAU
            info[k] = rho * info[k] + np.outer(yb, yb)
            W_ref[k] = W_ref[k] + np.linalg.inv(info[k]) @ np.outer(yb, zb - W_ref[k].T @ yb)
        np.testing.assert_allclose(res.F, np.linalg.inv(info), rtol=1e-8, atol=1e-12)
        np.testing.assert_allclose(res.W, W_ref, rtol=1e-7, atol=1e-9)
        W, F = res.W, res.F


def test_forgetting_variance_limit_prevents_windup_per_direction(rng):
    """The same regressor direction again and again: unbounded, F would grow as ρ^−i in
    every other direction. With the cap, those stay at the prior's variance exactly
    (a trace cap would shrink them), and the excited direction is EWLS: its
    information tends to ‖Ȳ‖²/(1 − ρ) (the geometric sum of the weights ρ^j)."""
    d, gamma, rho = 4, 4.0, 0.7
    W, F = np.zeros((1, d, 1)), gamma * np.eye(d)[None]
    Y = np.array([[1.0, 0.0, 0.0, 0.0]])
    for _ in range(200):
        res = dead_zone_update(
            W,
            F,
            Y,
            np.ones((1, 1)),
            tau=TAU,
            eta=0.0,
            mu=0.0,
            epsilon=1e-3,
            alpha=1 + d * gamma,
            forgetting=rho,
            variance_limit=gamma,
        )
        W, F = res.W, res.F
        ev = np.linalg.eigvalsh(F[0])
        assert ev.max() <= gamma * (1 + 1e-12) and ev.min() > 0
    yb2 = (1.0 / (1.0 + 1.0)) ** 2  # Ȳ = Y / (1 + ‖Y‖)
    assert F[0, 0, 0] == pytest.approx((1 - rho) / yb2, rel=1e-9)
    np.testing.assert_allclose(np.diag(F[0])[1:], gamma, rtol=1e-12)
    # the weights fit the repeated target: Ȳᵀ Ŵ = Δz̄/τ
    assert (Y[0] / 2) @ W[0, :, 0] == pytest.approx(1.0 / 2 / TAU, rel=1e-9)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_discounted_recursion_is_batch_weighted_least_squares_with_the_prior(seed):
    """Trials of samples, each trial's arrival multiplying every earlier sample's weight
    by its ρ: the recursion (discount, then the dead-zone update with the dead zone
    off) ends where the batch solution of min Σⱼ wⱼ‖Ēⱼ − ŴᵀȲⱼ‖² + ‖Ŵ‖²/limit is,
    wⱼ the product of the ρ of every later trial: the prior keeps weight 1."""
    rng = np.random.default_rng(seed)
    K, d, n, limit = 2, 4, 2, 30.0
    W = np.zeros((K, d, n))
    F = np.broadcast_to(limit * np.eye(d), (K, d, d)).copy()
    Ys, Es, rhos = [], [], []
    for trial in range(6):
        rho = rng.uniform(0.01, 1.0, size=K) if trial else np.ones(K)
        F, W = discount(F, W, rho, limit)
        rhos.append(rho)
        for _ in range(3):  # three samples per trial
            Y = rng.normal(size=(K, d))
            s = 1 + np.linalg.norm(Y, axis=1, keepdims=True)
            Ebar = rng.normal(size=(K, n))
            res = dead_zone_update(
                W,
                F,
                Y,
                TAU * Ebar * s,
                tau=TAU,
                eta=0.0,
                mu=0.0,
                epsilon=1e-3,
                alpha=1 + d * limit,
            )
            assert res.updated.all()
            W, F = res.W, res.F
            Ys.append((Y / s, trial))
            Es.append(Ebar)
    for k in range(K):
        info = np.eye(d) / limit
        rhs = np.zeros((d, n))
        for (Yb, trial), Ebar in zip(Ys, Es, strict=True):
            wj = np.prod([r[k] for r in rhos[trial + 1 :]])
            info += wj * np.outer(Yb[k], Yb[k])
            rhs += wj * np.outer(Yb[k], Ebar[k])
        np.testing.assert_allclose(F[k], np.linalg.inv(info), rtol=1e-8, atol=1e-10)
        np.testing.assert_allclose(W[k], np.linalg.solve(info, rhs), rtol=1e-7, atol=1e-9)


def test_discount_returns_an_estimate_its_samples_no_longer_support_to_the_prior():
    """One direction excited by one sample: discounted by ρ, its estimate is scaled by
    ρ/λ / (ρ/λ + (1 − ρ)/limit) (λ its variance); a direction never excited keeps the
    prior's variance; F stays ≤ the prior."""
    limit, lam0 = 10.0, 0.5
    F = np.diag([lam0, limit, limit])[None]
    W = np.array([[[2.0], [0.0], [0.0]]])
    for rho in (0.5, 0.05, 1e-4):
        F1, W1 = discount(F, W, np.array([rho]), limit)
        keep = (rho / lam0) / (rho / lam0 + (1 - rho) / limit)
        assert W1[0, 0, 0] == pytest.approx(2.0 * keep, rel=1e-12)
        assert 1 / F1[0, 0, 0] == pytest.approx(rho / lam0 + (1 - rho) / limit, rel=1e-12)
        np.testing.assert_allclose(np.diag(F1[0])[1:], limit, rtol=1e-12)
        assert np.linalg.eigvalsh(F1[0]).max() <= limit * (1 + 1e-12)
    # a weak sample (λ near the prior) is forgotten almost entirely, a strong one is kept
    F_strong = np.diag([1e-4, limit, limit])[None]
    assert discount(F_strong, W, np.array([0.01]), limit)[1][0, 0, 0] > 1.9
    F_weak = np.diag([0.5 * limit, limit, limit])[None]
    assert discount(F_weak, W, np.array([0.01]), limit)[1][0, 0, 0] < 0.05


def test_discount_by_one_changes_nothing():
    F = np.array([[[2.0, 0.3], [0.3, 1.0]]])
    W = np.array([[[0.7], [-1.2]]])
    F1, W1 = discount(F, W, np.ones(1), 5.0)
    np.testing.assert_allclose(F1, F, rtol=1e-13)
    np.testing.assert_allclose(W1, W, rtol=1e-13)
