"""Control law (25) with the true model: the ILC error recursion e(k+1,i) = −τK e(k+1,i−1)."""

import numpy as np
import pytest

from itnn_mujoco.core.config import BasisConfig, ControllerConfig, SegmentConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
from itnn_mujoco.core.law import control
from itnn_mujoco.errors import SingularCouplingError
from itnn_mujoco.testbed.synthetic import SyntheticPlant

TAU = 0.01


def test_true_model_gives_error_recursion_on_nonlinear_plant(rng):
    """Law (3) on the nonlinear synthetic plant, f and G known exactly."""
    plant = SyntheticPlant(n=3, tau=TAU, N=150)
    x_d = plant.desired()
    K = np.array([20.0, -40.0, 70.0])  # τK = 0.2, −0.4, 0.7
    e_prev = rng.normal(size=(plant.N + 1, 3)) * 1e-2
    e_prev[0] = 0
    for _ in range(5):
        x = plant.x0()
        e = np.zeros_like(e_prev)
        for k in range(plant.N):
            u = control(plant.G(k, x), plant.f(k, x), x, x_d[k + 1], TAU, K, e_prev[k + 1])
            x = plant.step(k, x, u)
            e[k + 1] = x_d[k + 1] - x
        np.testing.assert_allclose(e[1:], -TAU * K * e_prev[1:], rtol=1e-9, atol=1e-15)
        e_prev = e


def linear_plant(rng, n, N):
    """Δx/τ = A(k) x + b(k) + B(k) u: exactly representable with the Taylor basis."""
    A = rng.normal(size=(N, n, n)) * 0.5
    b = rng.normal(size=(N, n))
    B = np.eye(n) + 0.2 * rng.normal(size=(N, n, n))
    return A, b, B


def exact_weights(A, b, B, x_d, scale):
    """Ŵ(k) holding the true f, G for φ = [1, ξ], ξ = (x − x_d(k))/s."""
    N, n, _ = A.shape
    L = 1 + n
    W = np.zeros((N, (n + 1) * L, n))
    for k in range(N):
        W[k, 0] = A[k] @ x_d[k] + b[k]  # f at ξ = 0
        W[k, 1:L] = (A[k] * scale).T  # ∂f/∂ξ
        for j in range(n):
            W[k, L + j * L] = B[k][:, j]  # G[:, j] through the constant basis
    return W


@pytest.mark.parametrize("tauK", [0.0, 0.5, -0.3])
def test_controller_with_exact_networks_gives_error_recursion(rng, tauK):
    n, N = 3, 80
    A, b, B = linear_plant(rng, n, N)
    x_d = np.cumsum(rng.normal(size=(N + 1, n)) * 0.01, axis=0)
    cfg = ControllerConfig(
        probe=0.0,
        threshold=1e-3,
        floor=0.0,  # the threshold rule: a random (not SPD) B, the exact networks left as they are
        gain=(tauK / TAU,),
        basis=BasisConfig(kind="taylor", scale=(0.1,)),
        segments=SegmentConfig(enabled=False),
    )
    ctrl = IterativeNNController(TrackingProblem.for_state(x_d, TAU), cfg)
    ctrl.networks.W[:] = exact_weights(A, b, B, x_d, np.full(n, 0.1))
    ctrl.e_prev[1:] = rng.normal(size=(N, n)) * 1e-2
    x0 = x_d[0] + 0.01
    for _ in range(4):
        e_prev = ctrl.e_prev.copy()
        ctrl.start_trial()
        x = x0.copy()
        for k in range(N):
            u = ctrl.act(k, x)
            x = x + TAU * (A[k] @ x + b[k] + B[k] @ u)
            ctrl.observe(k, u, x)
        # keep the exact weights: run without learning, then pass the error on
        report = ctrl.end_trial(learn=False)
        assert (report.p == n).all()  # the true G is never modified
        e = x_d - report.x
        np.testing.assert_allclose(e[1:], -tauK * e_prev[1:], rtol=1e-9, atol=1e-13)
        ctrl.e_prev[:] = e


def test_law11_singular_from_zero_weights_law25_runs():
    plant = SyntheticPlant(n=2)
    base = ControllerConfig.paper(gamma=4.0)
    ctrl11 = IterativeNNController(plant.problem(), base.replace(modification=False))
    ctrl11.start_trial()
    with pytest.raises(SingularCouplingError, match="k=0"):
        ctrl11.act(0, plant.x0())
    ctrl25 = IterativeNNController(plant.problem(), base)
    ctrl25.start_trial()
    u = ctrl25.act(0, plant.x0())
    assert np.all(np.isfinite(u))


def test_control_refuses_singular_coupling():
    with pytest.raises(SingularCouplingError):
        control(
            np.zeros((2, 2)),
            np.zeros(2),
            np.zeros(2),
            np.ones(2),
            TAU,
            np.zeros(2),
            np.zeros(2),
            sigma=np.zeros(2),
        )
    with pytest.raises(SingularCouplingError):
        control(
            np.zeros((2, 2)), np.zeros(2), np.zeros(2), np.ones(2), TAU, np.zeros(2), np.zeros(2)
        )
