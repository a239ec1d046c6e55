"""Each baseline on the two-link task behaves as its theory says."""

import numpy as np
import pytest

from itnn_mujoco.controllers.baselines import (
    BASELINES,
    AdaptiveRBF,
    ArimotoILC,
    joint_inertia,
    law11_controller,
    make_baseline,
    rbf_centres,
)
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.runner import run_trial


@pytest.fixture(scope="module")
def env():
    return make_environment("two_link")


def trials(env, ctrl, count, **kw):
    return [run_trial(env, ctrl, **kw)[1] for _ in range(count)]


def test_protocol_and_registry(env):
    assert set(BASELINES) == {"pd_gravity", "computed_torque", "arimoto_ilc", "adaptive_rbf"}
    for name in BASELINES:
        ctrl = make_baseline(name, env)
        assert ctrl.problem.N == env.trajectory.N and ctrl.iteration == 0
        report, rec, _ = run_trial(env, ctrl)
        assert rec.full and not rec.fault and report.reached == env.trajectory.N
        assert rec.modified == 0  # no SVD modification in a baseline
        assert ctrl.iteration == 1
        # the report's states are the runner's measurements, the errors max |q_d − q|
        err = np.abs(report.x[:, : env.n] - env.trajectory.q).max(axis=1)
        assert np.allclose(report.error[1:], err[1:]) and rec.max_joint_error == err.max()


def test_unknown_name_and_bad_gains(env):
    with pytest.raises(ConfigError, match="pd_gravity, computed_torque, arimoto_ilc"):
        make_baseline("lqr", env)
    with pytest.raises(ConfigError, match="omega"):
        make_baseline("pd_gravity", env, omega=-1.0)
    with pytest.raises(ConfigError, match="gains it takes"):
        make_baseline("pd_gravity", env, rho=1.0)
    with pytest.raises(ConfigError, match="q_cutoff"):
        ArimotoILC(env, q_cutoff=60.0)  # above Nyquist 1/(2τ) = 50 Hz


def test_computed_torque_is_tiny_and_constant(env):
    recs = trials(env, make_baseline("computed_torque", env), 2)
    assert recs[0].rms_joint_error < 3e-4 and recs[0].max_joint_error < 1e-3
    # identical reset + no learning: bit-identical trials
    assert recs[0].rms_joint_error == recs[1].rms_joint_error


def test_pd_gravity_bounded_larger_and_falls_as_one_over_omega_squared(env):
    ct = trials(env, make_baseline("computed_torque", env), 1)[0]
    pd60 = trials(env, make_baseline("pd_gravity", env, omega=60.0), 1)[0]
    pd30 = trials(env, make_baseline("pd_gravity", env, omega=30.0), 1)[0]
    assert pd60.full and pd60.max_joint_error < 0.01  # bounded, well inside Ω = 0.2
    assert pd60.rms_joint_error > 4 * ct.rms_joint_error
    # a stiffness K_p = ω² m: half the bandwidth, about four times the error
    assert 2.5 < pd30.rms_joint_error / pd60.rms_joint_error < 6.0


def test_arimoto_ilc_error_falls_over_iterations(env):
    ctrl = make_baseline("arimoto_ilc", env)
    rms = np.array([r.rms_joint_error for r in trials(env, ctrl, 15)])
    assert np.all(np.diff(rms[:10]) < 0)  # falls every iteration while far from the floor
    assert rms[-1] < 0.1 * rms[0]
    assert ctrl.u_ff.any() and np.all(np.abs(ctrl.u_ff) <= env.torque_limits)
    # the learned feedforward holds the arm against gravity at the start
    assert abs(ctrl.u_ff[0, 0]) > 1.0


def test_arimoto_ilc_state_round_trip_and_frozen_trial(env):
    a = make_baseline("arimoto_ilc", env)
    trials(env, a, 3)
    b = make_baseline("arimoto_ilc", env)
    b.load_state_dict(a.state_dict())
    ra, rb = trials(env, a, 1)[0], trials(env, b, 1)[0]
    assert ra.rms_joint_error == rb.rms_joint_error and a.iteration == b.iteration == 4
    before = a.u_ff.copy()
    run_trial(env, a, learn=False)
    assert np.array_equal(a.u_ff, before) and a.iteration == 4


def test_adaptive_rbf_error_falls_along_trials(env):
    ctrl = make_baseline("adaptive_rbf", env)
    assert isinstance(ctrl, AdaptiveRBF) and ctrl.n_centres > 50
    recs = trials(env, ctrl, 12)
    rms = np.array([r.rms_joint_error for r in recs])
    assert rms[-1] < 0.4 * rms[0]
    assert np.all(np.diff(rms) < 0)
    assert recs[0].updated == env.trajectory.N  # it adapted at every step


def test_adaptive_rbf_frozen_trial_keeps_weights(env):
    ctrl = make_baseline("adaptive_rbf", env)
    trials(env, ctrl, 2)
    W = ctrl.W.copy()
    a = run_trial(env, ctrl, learn=False)[1]
    b = run_trial(env, ctrl, learn=False)[1]
    assert np.array_equal(ctrl.W, W) and a.rms_joint_error == b.rms_joint_error


def test_rbf_basis_is_normalised_and_centres_spaced(env):
    ctrl = make_baseline("adaptive_rbf", env)
    traj = env.trajectory
    phi = ctrl.basis(traj.q[100], traj.qd[100])
    assert phi.shape == (ctrl.n_centres,) and np.isclose(phi.sum(), 1.0) and phi.min() >= 0
    far = ctrl.basis(traj.q[0] + 50.0, traj.qd[0])  # far from every centre: no NaN
    assert np.isfinite(far).all() and np.isclose(far.sum(), 1.0)
    scale = np.array([0.1, 0.1, 0.2, 0.2])
    c = rbf_centres(traj.q, traj.qd, scale, 0.5)
    d = np.linalg.norm(c[:, None] - c[None], axis=-1) + np.eye(len(c)) * 1e9
    assert d.min() >= 0.25  # ≥ spacing, except the closing sample (≥ spacing/2)


def test_law11_from_zero_weights_is_singular_at_k0(env):
    cfg = load_task("two_link").controller
    ctrl = law11_controller(env, cfg)
    recs = trials(env, ctrl, 3)
    for r in recs:
        assert r.fault == "singular coupling at k=0"
        assert r.reached == 0 and not r.full and r.updated == 0
    assert not ctrl.networks.W.any()  # no sample ever reached the weights


def test_joint_inertia_is_the_mass_matrix_diagonal(env):
    m = joint_inertia(env)
    assert m.shape == (2,) and np.all(m > 0)
    ilc = make_baseline("arimoto_ilc", env)
    assert np.allclose(ilc.gamma_d, ilc.rho * m / env.trajectory.tau)
