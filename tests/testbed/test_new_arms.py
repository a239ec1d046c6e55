"""The widened suite's arms (issue 32): they load, they are what their files claim, they run.

Claims checked against MuJoCo's own mass matrix (``mj_fullM``, inverted) of each model file
compiled alone, along the planned motion, and against closed-form inertias where the model
is made of primitives: σ_max(M⁻¹) ≥ eᵢᵀM⁻¹eᵢ ≥ 1/Mᵢᵢ (Cauchy–Schwarz), and the last joint's
Mᵢᵢ of a flange cylinder on its axis is ½ m r².
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.testbed.environment import PickPlaceEnvironment
from itnn_mujoco.testbed.robot_model import load_robot_model
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial

# task: (torque limits N·m, σ_max(M⁻¹) along the motion: lower, upper bound in kg⁻¹m⁻²)
ARMS = {
    "ur5e_loop": ([150.0] * 3 + [28.0] * 3, (2000.0, 6000.0)),
    "ur3e_loop": ([56.0, 56.0, 28.0] + [12.0] * 3, (2000.0, 12000.0)),
    "gen3_loop": ([39.0] * 4 + [9.0] * 3, (2000.0, 4000.0)),
    "panda_no_armature": ([87.0] * 4 + [12.0] * 3, (200.0, 600.0)),
}
# the flange cylinders of the modelled UR arms: mass kg, radius m (their files)
FLANGE = {"ur5e_loop": (0.365, 0.0375), "ur3e_loop": (0.261, 0.032)}


@pytest.fixture(scope="module", params=sorted(ARMS))
def env(request):
    e = PickPlaceEnvironment(load_task(request.param))
    yield e
    e.close()


def _alone(env):
    """The model file compiled alone (the reference the loader compares with), and the
    qpos addresses of the controlled joints in it."""
    spec = env.spec
    assets = spec.robot.assets or None
    m = load_robot_model(spec.robot.model, spec.robot.joints, assets=assets).alone
    adr = [m.jnt_dofadr[m.joint(j).id] for j in spec.robot.joints]
    return m, adr


def _minv_along(env):
    m, adr = _alone(env)
    d = mujoco.MjData(m)
    tr = env.trajectory
    M = np.zeros((m.nv, m.nv))
    out = []
    for k in range(0, tr.N + 1, 5):
        d.qpos[:] = m.qpos0
        d.qpos[adr] = tr.q[k]  # hinge joints: qpos address = dof address here
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        out.append(M[np.ix_(adr, adr)].copy())
    return m, adr, np.array(out)


def test_motors_are_at_the_datasheet_limits_with_no_armature(env):
    name = env.spec.name
    limits, _ = ARMS[name]
    np.testing.assert_array_equal(env.index.torque_limits, limits)
    m = env.model
    for jid in env.index.joint_ids:
        assert m.dof_armature[m.jnt_dofadr[jid]] == 0.0
    if name == "gen3_loop":  # the small-wrist case of the widened suite
        assert max(env.index.torque_limits[4:]) <= 10.0


def test_inverse_mass_matrix_along_the_motion_is_in_the_claimed_range(env):
    name = env.spec.name
    _, (lo, hi) = ARMS[name]
    _, _, Ms = _minv_along(env)
    smax = max(np.linalg.svd(np.linalg.inv(M), compute_uv=False)[0] for M in Ms)
    assert lo <= smax <= hi, (name, smax)
    # a lower bound from the diagonal alone: σ_max(M⁻¹) ≥ max_i 1/M_ii
    assert smax >= max(1.0 / np.diag(M).min() for M in Ms) * (1 - 1e-9)
    if name in FLANGE:  # joint 6 turns only the flange cylinder, on its axis: M_66 = ½ m r²
        mass, r = FLANGE[name]
        np.testing.assert_allclose(Ms[:, -1, -1], 0.5 * mass * r**2, rtol=1e-9)
        assert 1.0 / (0.5 * mass * r**2) >= 2000.0


def test_exact_computed_torque_tracks_within_omega_d_and_the_nn_runs_a_trial(env):
    omega_d = env.spec.controller.segments.omega_d
    _, rec, _ = run_trial(env, ComputedTorque(env), learn=False)
    assert rec.full and not rec.fault
    limit = 0.01 if env.spec.name == "panda_no_armature" else omega_d  # box contact
    assert rec.max_joint_error < limit, rec.max_joint_error
    ctrl = make_controller(env, env.spec.controller)
    _, rec, _ = run_trial(env, ctrl)
    assert rec.horizon >= 1 and rec.reached >= 1 and np.isfinite(rec.rms_joint_error)
