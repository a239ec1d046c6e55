"""Properties of the settings that make learning hold (issue 10).

``floor``: Ḡ is symmetric, ≥ g₀ I, 1-Lipschitz in Ĝ and independent of
how the SVD's null bases are chosen; with g₀ > λ_max(G)/2 the per-step
propagation I − G Ḡ⁻¹ of an SPD G is a contraction.
"""

import numpy as np
import pytest
from test_modification import near_singular_case, random_spd

from itnn_mujoco.core import modification
from itnn_mujoco.core.modification import modify
from itnn_mujoco.core.network import block_basis, coupling, drift


def G_with_singular_values(rng, W, phi, s):
    """W with Ĝ = U diag(s) Vᵀ for random orthogonal U, V."""
    n, L = len(s), phi.shape[0]
    U, _, Vt = np.linalg.svd(rng.normal(size=(n, n)))
    W = W.copy()
    W[L:] += block_basis(phi, n) @ (U @ np.diag(s) @ Vt - coupling(W, phi)).T / (phi @ phi)
    return W


def test_floor_is_spd_above_g0_and_lipschitz(rng):
    for _ in range(400):
        n, _L, F, W, phi, _T, _c = near_singular_case(rng)
        g0 = 10.0 ** rng.uniform(-2, 1)
        mod = modify(W, F, phi, threshold=1.0, c=0.5, floor=g0)
        assert np.allclose(mod.G_bar, mod.G_bar.T)
        assert np.linalg.eigvalsh(mod.G_bar).min() >= g0 * (1 - 1e-12)
        assert mod.absdet >= mod.bound * (1 - 1e-9) and mod.bound == pytest.approx(g0**n)
        # W̄ = Ŵ + Fβ (24) reproduces Ḡ and f̄
        Wb = modify(W, F, phi, threshold=1.0, c=0.5, floor=g0, with_W_bar=True).W_bar
        assert np.allclose(coupling(Wb, phi), mod.G_bar, atol=1e-9 * (1 + abs(mod.G_bar).max()))
        assert np.allclose(drift(Wb, phi), mod.f_bar, atol=1e-9 * (1 + abs(mod.f_bar).max()))
        # 1-Lipschitz in Frobenius norm: a random change of Ŵ
        dW = rng.normal(size=W.shape) * 1e-6
        mod2 = modify(W + dW, F, phi, threshold=1.0, c=0.5, floor=g0)
        dG = np.linalg.norm(coupling(W + dW, phi) - coupling(W, phi))
        assert np.linalg.norm(mod2.G_bar - mod.G_bar) <= dG * (1 + 1e-6) + 1e-14


def test_floor_does_not_depend_on_the_null_bases(rng, monkeypatch):
    """Rotating the SVD's bases of zero singular values (what another LAPACK may
    return) leaves the floored Ḡ unchanged; the paper's Ḡ moves by O(1)."""
    n, L = 5, 1
    F = random_spd(rng, (n + 1) * L)
    phi = np.array([1.0])
    W = G_with_singular_values(rng, np.zeros(((n + 1) * L, n)), phi, np.array([0.9, 0.4, 0, 0, 0]))
    base_floor = modify(W, F, phi, threshold=0.2, c=0.5, floor=0.3).G_bar
    base_paper = modify(W, F, phi, threshold=0.2, c=0.5).G_bar
    real_svd = modification.svd
    moved = []
    for _ in range(5):
        Q1 = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        Q2 = np.linalg.qr(rng.normal(size=(3, 3)))[0]

        def rotated(A, *, thin=False, Q1=Q1, Q2=Q2):
            U, s, Vt = real_svd(A, thin=thin)
            if not thin and A.shape == (n, n):
                U = U.copy()
                U[:, 2:] = U[:, 2:] @ Q1
                Vt[2:] = Q2.T @ Vt[2:]
            return U, s, Vt

        monkeypatch.setattr(modification, "svd", rotated)
        got = modify(W, F, phi, threshold=0.2, c=0.5, floor=0.3).G_bar
        assert np.allclose(got, base_floor, atol=1e-12)
        moved.append(np.abs(modify(W, F, phi, threshold=0.2, c=0.5).G_bar - base_paper).max())
    monkeypatch.setattr(modification, "svd", real_svd)
    assert max(moved) > 1e-3  # the rotation is real: the paper's Ḡ depends on it


def test_floor_makes_the_step_propagation_contractive(rng):
    """For SPD G and g₀ > λ_max(G)/2, ρ(I − G Ḡ⁻¹) < 1 whatever Ŵ is."""
    for _ in range(300):
        n, _L, F, W, phi, _T, _c = near_singular_case(rng)
        A = rng.normal(size=(n, n))
        G = A @ A.T + 1e-3 * np.eye(n)
        g0 = 0.51 * np.linalg.eigvalsh(G).max()
        Gb = modify(W * 10.0 ** rng.uniform(-3, 3), F, phi, threshold=1.0, c=0.5, floor=g0).G_bar
        rho = np.abs(np.linalg.eigvals(np.eye(n) - G @ np.linalg.inv(Gb))).max()
        assert rho < 1.0


def test_reset_allowance_extends_a_segment_whose_error_is_the_initial_errors_decay():
    """An initial joint error e₀ > Ω_D that decays as e₀ e^{−λt} (ė_q = −Λ e_q, what
    exact tracking of z = q̇ + Λq leaves) lets training extend with the allowance,
    never without; an error above that decay by more than Ω_D is still refused."""
    from itnn_mujoco.core.config import ControllerConfig, SegmentConfig
    from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem

    N, n, tau, lam = 100, 2, 0.01, 10.0
    problem = TrackingProblem.for_robot(np.zeros((N + 1, n)), np.zeros((N + 1, n)), tau, lam)
    t = np.arange(N + 1) * tau
    e0 = np.array([0.02, -0.015])  # 4 Ω_D

    def horizon_after(allow: bool, extra: float) -> int:
        seg = SegmentConfig(omega=0.2, omega_d=0.005, reset_allowance=allow)
        ctrl = IterativeNNController(
            problem, ControllerConfig(probe=0.0, Lambda=(lam,), segments=seg)
        )
        ctrl.segmenter.state = ctrl.segmenter.state.__class__(horizon=50, splits=(50,))
        ctrl.start_trial()
        q = e0 * np.exp(-lam * t)[:, None] + extra * (t > 0.2)[:, None]
        qd = -lam * e0 * np.exp(-lam * t)[:, None]
        x = np.hstack([q, qd])
        for k in range(50):
            ctrl.act(k, x[k])
            ctrl.observe(k, np.zeros(n), x[k + 1])
        ctrl.end_trial()
        return ctrl.segmenter.horizon

    assert horizon_after(True, 0.0) == N  # judged error ≤ 0: extends
    assert horizon_after(False, 0.0) == 50  # the paper's judgement: 20 mrad > Ω_D
    assert horizon_after(True, 0.004) == N  # within Ω_D beyond the decay
    assert horizon_after(True, 0.006) == 50  # more than Ω_D beyond the decay


# ---------------------------------------------------------------- whole runs
def _own_plant_step(k, x, u, tau=0.01):
    """The README's plant (examples/own_plant.py): x(k+1) = x + τ (f + G u)."""
    f = np.array([-1.5 * np.sin(x[0]) + 0.5 * x[1], -0.8 * x[1] + 0.5 * np.cos(2 * k * tau)])
    G = np.array([[1.0 + 0.3 * np.sin(x[0]), 0.2], [0.1, 0.8 + 0.2 * np.cos(x[0])]])
    return x + tau * (f + G @ u)


def _own_plant_run(trials, N=200, **cfg):
    from itnn_mujoco.core.config import ControllerConfig, SegmentConfig
    from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem

    tau = 0.01
    t = np.arange(N + 1) * tau
    x_d = np.stack([0.5 * np.sin(np.pi * t / t[-1]) ** 2, 0.3 * np.sin(2 * np.pi * t / t[-1])], 1)
    config = ControllerConfig(
        probe=0.0, gamma=4.0, threshold=0.2, segments=SegmentConfig(omega=0.2, omega_d=0.01), **cfg
    )
    ctrl = IterativeNNController(TrackingProblem.for_state(x_d, tau), config)
    errors = []
    for _ in range(trials):
        h = ctrl.start_trial()
        x = x_d[0].copy()
        for k in range(h):
            u = ctrl.act(k, x)
            x = _own_plant_step(k, x, u)
            if ctrl.observe(k, u, x):
                break
        r = ctrl.end_trial()
        # a trial short of the full horizon counts as 1 + the samples it reached
        errors.append(r.max_error if r.reached == N else 1.0 + r.reached)
    return np.array(errors)


def _converged_and_bursts(e, omega_d=0.01):
    conv = next(i for i in range(len(e)) if e[i] <= omega_d)
    bursts = [i for i in range(max(10, conv + 1), len(e)) if e[i] > 3 * e[i - 10 : i].min()]
    return conv, bursts


def test_long_run_on_the_readme_plant_does_not_burst():
    """120 trials of the README's plant with the tuned defaults: converged early, no
    burst after (no trial's max error above 3x the lowest of the 10 before), every
    trial full and within Ω_D. The previous tuned scheme (threshold rule, floor = 0)
    bursts from trial 10 on here (32 bursts in 300 trials, one at 8 mrad)."""
    e = _own_plant_run(120)
    conv, bursts = _converged_and_bursts(e)
    assert conv <= 5
    assert bursts == []
    assert np.all(e[conv:] <= 0.01)
    assert np.median(e[-15:]) < 0.05 * 0.01


def test_null_space_rotations_leave_a_run_unchanged(monkeypatch):
    """Five random rotations of the bases LAPACK returns for Ĝ's zero singular values
    (what another LAPACK build may legitimately return): the tuned run's converged
    iteration and late error are unchanged (the floor uses no singular vectors);
    the paper's threshold rule depends on them (the rotation is real)."""
    real_svd = modification.svd
    rng = np.random.default_rng(7)

    def random_orthogonal(m):  # uniform on O(m), reflections included (m = 1: ±1)
        Q, R = np.linalg.qr(rng.normal(size=(m, m)))
        Q = Q * np.sign(np.diag(R))
        Q[:, 0] *= rng.choice([-1.0, 1.0])
        return Q

    def rotating(A, *, thin=False):
        U, s, Vt = real_svd(A, thin=thin)
        n = A.shape[0]
        if thin or A.shape != (n, n) or s[0] == 0:
            return U, s, Vt
        r = int(np.count_nonzero(s > 1e-12 * s[0]))
        if r < n:
            U = U.copy()
            U[:, r:] = U[:, r:] @ random_orthogonal(n - r)  # V's basis kept: any pair is valid
        return U, s, Vt

    base = _own_plant_run(15, N=100)
    conv0, _ = _converged_and_bursts(base)
    # the threshold rule, one sample per trial, the paper's prior and least squares
    paper = dict(floor=0.0, window=0, init="zero", prior_scale=1.0, error_weighting=False)
    paper0 = _own_plant_run(8, N=100, **paper)
    monkeypatch.setattr(modification, "svd", rotating)
    for _ in range(5):
        e = _own_plant_run(15, N=100)
        conv, _ = _converged_and_bursts(e)
        assert abs(conv - conv0) <= 0.2 * conv0
        assert np.median(e[-10:]) == pytest.approx(np.median(base[-10:]), rel=0.2)
    assert not np.array_equal(_own_plant_run(8, N=100, **paper), paper0)
