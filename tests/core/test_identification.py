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


@pytest.mark.parametrize("rho", [0.3, 0.7, 0.95])
def test_discount_is_exponentially_weighted_least_squares_per_direction(rng, rho):
    """One regressor direction, discounted by ρ before each update: its information
    tends to ‖Ȳ‖²/(1 − ρ) (the geometric sum of the weights ρ^j); every direction the
    samples never excite stays at the prior's variance, and the weights track the
    newest sample's target with the EWLS weights."""
    d, limit = 5, 50.0
    K = 3
    W, F = np.zeros((K, d, 1)), np.broadcast_to(limit * np.eye(d), (K, d, d)).copy()
    Y = rng.normal(size=(K, d))
    Yb = Y / (1 + np.linalg.norm(Y, axis=1, keepdims=True))
    targets = rng.normal(size=300)
    for t in targets:
        F = discount(F, np.full(K, rho), limit)
        dz = TAU * t * (1 + np.linalg.norm(Y, axis=1, keepdims=True))  # E = t − ŴᵀȲ
        res = dead_zone_update(
            W, F, Y, dz, tau=TAU, eta=0.0, mu=0.0, epsilon=1e-3, alpha=1 + d * limit
        )
        W, F = res.W, res.F
    for k in range(K):
        u = Yb[k] / np.linalg.norm(Yb[k])
        info = 1.0 / (u @ F[k] @ u)
        assert info == pytest.approx(np.sum(Yb[k] ** 2) / (1 - rho), rel=1e-6)
        lam = np.linalg.eigvalsh(F[k])
        np.testing.assert_allclose(lam[1:], limit, rtol=1e-9)  # the unexcited directions
        # the prediction at Ȳ is the EWLS mean of the targets, weights ρ^j (the prior's
        # pull, information 1/limit along u, is discounted away)
        w = rho ** np.arange(len(targets))[::-1]
        ewls = np.sum(w * targets) / np.sum(w)
        assert float(W[k, :, 0] @ Yb[k]) == pytest.approx(ewls, rel=1e-3, abs=1e-6)


def test_discount_by_one_changes_nothing():
    F = np.array([[[2.0, 0.3], [0.3, 1.0]]])
    np.testing.assert_allclose(discount(F, np.ones(1), 5.0), F, rtol=1e-13)
