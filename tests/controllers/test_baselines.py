"""Each baseline on the two-link task behaves as its theory says (not as its code reads)."""

import numpy as np
import pytest

from itnn_mujoco.controllers.adaptive_rbf import AdaptiveRBF, rbf_centres
from itnn_mujoco.controllers.base import BaselineReport, Controller, LearningController
from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.controllers.ilc import ArimotoILC
from itnn_mujoco.controllers.law11 import law11_controller
from itnn_mujoco.controllers.pd_gravity import PDGravity
from itnn_mujoco.controllers.registry import BASELINES, CONTROLLERS, build, canonical
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial


@pytest.fixture(scope="module")
def env():
    return make_environment("two_link")


@pytest.fixture(scope="module")
def cfg():
    return load_task("two_link").controller


def trials(env, ctrl, count, **kw):
    return [run_trial(env, ctrl, **kw)[1] for _ in range(count)]


def closed_loop(t: np.ndarray, omega: float, zeta: float) -> np.ndarray:
    """e(t)/e(0) of ë + 2ζω ė + ω² e = 0 from rest: the computed-torque error dynamics."""
    if zeta == 1.0:
        return (1 + omega * t) * np.exp(-omega * t)
    wd = omega * np.sqrt(1 - zeta**2)
    return np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t))


@pytest.mark.parametrize(("omega", "zeta"), [(10.0, 1.0), (10.0, 0.5)])
def test_computed_torque_error_obeys_the_closed_loop_of_its_gains(env, omega, zeta):
    """With the exact model the torque cancels the dynamics: an initial error e(0) then
    decays as the second-order loop (ω, ζ) says, on both joints alike, whatever their
    inertia and coupling (up to the sampling: ωτ = 0.1 here, 2–3 % of e(0))."""
    ct = ComputedTorque(env, omega=omega, zeta=zeta)
    e0 = np.array([0.02, -0.01])  # rad
    nominal = run_trial(env, ct, capture=True)[2]
    offset = run_trial(env, ct, capture=True, initial_offset=e0)[2]
    t = np.arange(len(nominal.q)) * env.tau
    want = np.outer(closed_loop(t, omega, zeta), e0)
    got = offset.q - nominal.q  # the part of the error the offset causes
    assert np.all(np.abs(got - want).max(axis=0) < 0.04 * np.abs(e0))


def test_computed_torque_decouples_the_joints_pd_gravity_does_not(env):
    """M(q) a cancels the inertia coupling: an initial error of one joint leaves the other
    alone (< 0.2 % of it); PD + gravity, without M(q) and h(q, q̇), couples them (> 0.5 %)."""
    e0 = 0.05  # rad
    for j, other in ((0, 1), (1, 0)):
        offset = np.zeros(2)
        offset[j] = e0
        for cls, coupled in ((ComputedTorque, False), (PDGravity, True)):
            ctrl = cls(env, omega=10.0, zeta=1.0)
            nominal = run_trial(env, ctrl, capture=True)[2].q
            moved = run_trial(env, ctrl, capture=True, initial_offset=offset)[2].q
            cross = np.abs(moved - nominal)[:, other].max() / e0
            assert (cross > 5e-3) if coupled else (cross < 2e-3), (cls.__name__, j, cross)


def test_registry_names_protocols_and_what_each_knows(env, cfg):
    assert set(BASELINES) == {"pd_gravity", "computed_torque", "arimoto_ilc", "adaptive_rbf"}
    assert canonical("ilc") == "arimoto_ilc"
    knows = {name: kind.knows for name, kind in CONTROLLERS.items()}
    assert knows["computed_torque"] == "exact model"
    assert knows["arimoto_ilc"] == knows["adaptive_rbf"] == "diag M(q_d(0))"
    assert "gravity" in knows["pd_gravity"]
    for name, kind in CONTROLLERS.items():
        ctrl = build(name, env, cfg)
        assert isinstance(ctrl, Controller)
        assert isinstance(ctrl, LearningController) == kind.learns, name
    report = run_trial(env, build("pd_gravity", env, cfg))[0]
    # a baseline reports no modification diagnostics (it has none)
    assert isinstance(report, BaselineReport) and not hasattr(report, "sigma_min")


def test_unknown_name_and_bad_gains(env, cfg):
    with pytest.raises(ConfigError, match="pd_gravity, computed_torque, arimoto_ilc"):
        build("lqr", env, cfg)
    with pytest.raises(ConfigError, match="omega"):
        build("pd_gravity", env, cfg, omega=-1.0)
    with pytest.raises(ConfigError, match="gains it takes"):
        build("pd_gravity", env, cfg, rho=1.0)
    with pytest.raises(ConfigError, match="q_cutoff"):
        ArimotoILC(env, q_cutoff=60.0)  # above Nyquist 1/(2τ) = 50 Hz


def test_non_learning_trials_are_bit_identical(env):
    for cls in (ComputedTorque, PDGravity):
        a, b = trials(env, cls(env), 2)
        assert a.full and a.rms_joint_error == b.rms_joint_error and a.updated == 0


def test_pd_gravity_error_falls_as_one_over_omega_squared(env):
    ct = trials(env, ComputedTorque(env), 1)[0]
    pd60 = trials(env, PDGravity(env, omega=60.0), 1)[0]
    pd30 = trials(env, PDGravity(env, omega=30.0), 1)[0]
    assert pd60.full and pd60.max_joint_error < 0.01  # bounded, well inside Ω = 0.2
    assert pd60.rms_joint_error > 4 * ct.rms_joint_error
    # a stiffness K_p = ω² m: half the bandwidth, about four times the error
    assert 2.5 < pd30.rms_joint_error / pd60.rms_joint_error < 6.0


def test_arimoto_ilc_error_falls_over_iterations(env):
    ctrl = ArimotoILC(env)
    rms = np.array([r.rms_joint_error for r in trials(env, ctrl, 15)])
    assert np.all(np.diff(rms[:10]) < 0)  # falls every iteration while far from the floor
    assert rms[-1] < 0.1 * rms[0]
    assert ctrl.u_ff.any() and np.all(np.abs(ctrl.u_ff) <= env.torque_limits)
    # the learned feedforward holds the arm against gravity at the start: g(q_d(0))
    g0 = env.model_access().gravity(env.trajectory.q[0])
    assert ctrl.u_ff[0, 0] == pytest.approx(g0[0], rel=0.2)


def test_arimoto_ilc_state_round_trip_and_frozen_trial(env):
    a = ArimotoILC(env)
    trials(env, a, 3)
    b = ArimotoILC(env)
    b.load_state_dict(a.state_dict())
    ra, rb = trials(env, a, 1)[0], trials(env, b, 1)[0]
    assert ra.rms_joint_error == rb.rms_joint_error and a.iteration == b.iteration == 4
    before = a.u_ff.copy()
    run_trial(env, a, learn=False)
    assert np.array_equal(a.u_ff, before) and a.iteration == 4


def test_adaptive_rbf_error_falls_along_trials(env):
    ctrl = AdaptiveRBF(env)
    assert ctrl.n_centres > 50
    recs = trials(env, ctrl, 12)
    rms = np.array([r.rms_joint_error for r in recs])
    assert rms[-1] < 0.4 * rms[0]
    assert np.all(np.diff(rms) < 0)
    assert recs[0].updated == env.trajectory.N  # it adapted at every step


def test_adaptive_rbf_frozen_trial_keeps_weights(env):
    ctrl = AdaptiveRBF(env)
    trials(env, ctrl, 2)
    W = ctrl.W.copy()
    a = run_trial(env, ctrl, learn=False)[1]
    b = run_trial(env, ctrl, learn=False)[1]
    assert np.array_equal(ctrl.W, W) and a.rms_joint_error == b.rms_joint_error


def test_rbf_basis_is_normalised_and_centres_spaced(env):
    ctrl = AdaptiveRBF(env)
    traj = env.trajectory
    phi = ctrl.basis(traj.q[100], traj.qd[100])
    assert phi.shape == (ctrl.n_centres,) and np.isclose(phi.sum(), 1.0) and phi.min() >= 0
    far = ctrl.basis(traj.q[0] + 50.0, traj.qd[0])  # far from every centre: no NaN
    assert np.isfinite(far).all() and np.isclose(far.sum(), 1.0)
    scale = np.array([0.1, 0.1, 0.2, 0.2])
    c = rbf_centres(traj.q, traj.qd, scale, 0.5)
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(len(c)) * 1e9
    assert d.min() >= 0.25  # ≥ spacing, except the closing sample (≥ spacing/2)


def test_law11_from_zero_weights_is_singular_at_k0(env, cfg):
    ctrl = law11_controller(env, cfg)
    recs = trials(env, ctrl, 3)
    for r in recs:
        assert r.fault == "singular coupling at k=0"
        assert r.reached == 0 and not r.full and r.updated == 0
    assert not ctrl.networks.W.any()  # no sample ever reached the weights
    assert ctrl.coupling_rank() == 0
    assert "rank 0 of 2" in ctrl.diagnosis({r.fault for r in recs})


def test_joint_inertia_is_what_the_hold_torque_needs(env):
    """m_j = diag M(q_d(0)): a unit acceleration of joint j alone needs ≈ m_j more torque
    than holding still (inverse dynamics at rest), the other joint's by M_ij."""
    model = env.model_access()
    m = model.joint_inertia()
    q0 = env.trajectory.q[0]
    rest = model.inverse_dynamics(q0, np.zeros(2), np.zeros(2))
    for j in range(2):
        a = np.zeros(2)
        a[j] = 1.0
        col = model.inverse_dynamics(q0, np.zeros(2), a) - rest
        assert col[j] == pytest.approx(m[j], rel=1e-9)
    np.testing.assert_allclose(rest, model.gravity(q0), atol=1e-9)  # at rest: g(q) only
