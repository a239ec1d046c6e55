"""The Franka Panda task: the package's model, torque motors, friction grasp, 7-joint IK."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.testbed.environment import PickPlaceEnvironment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial


def run_reference(env, controller):
    """One trial through the trial loop: q, applied torques u, box and tool per sample."""
    cap = run_trial(env, controller, capture=True)[2]
    return {"q": cap.q, "u": cap.torque, "box": cap.box, "tool": cap.tool}


@pytest.fixture(scope="module")
def env():
    e = PickPlaceEnvironment(load_task("panda_pick_place"))
    yield e
    e.close()


def test_model_comes_from_the_installed_package(env):
    spec = env.spec
    assert "gymnasium_robotics" in spec.robot.assets
    m = env.model
    assert m.nmesh == 19  # the package's STL meshes, read at run time
    assert (m.nq, m.nu) == (7 + 2 + 7, 7 + 2)  # arm, fingers, free box


def test_arm_has_datasheet_torque_motors_and_finger_servos(env):
    m, index = env.model, env.index
    np.testing.assert_array_equal(index.torque_limits, [87.0] * 4 + [12.0] * 3)
    for a in index.actuator_ids:
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        assert m.actuator_gear[a, 0] == 1.0
    for a in index.finger_actuator_ids:
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
        np.testing.assert_array_equal(m.actuator_forcerange[a], [-70.0, 70.0])
    assert m.neq == 0  # no weld: friction holds the box


def test_seven_joint_trajectory_is_smooth_within_limits_and_closes(env):
    tr, m, index = env.trajectory, env.model, env.index
    assert tr.n == 7
    for j, jid in enumerate(index.joint_ids):
        lo, hi = m.jnt_range[jid]
        assert np.all((tr.q[:, j] >= lo) & (tr.q[:, j] <= hi))
    vmax, amax = env.spec.robot.max_velocity[0], env.spec.robot.max_acceleration[0]
    assert np.abs(tr.qd).max() <= vmax + 1e-9 and np.abs(tr.qdd).max() <= amax + 1e-9
    # samples follow the analytic derivatives (trapezoid rule): no jumps
    mid = (tr.qd[:-1] + tr.qd[1:]) / 2 * tr.tau
    np.testing.assert_allclose(np.diff(tr.q, axis=0), mid, atol=1e-5)
    w = {s.name: tr.waypoints[i] for i, s in enumerate(tr.segments)}
    np.testing.assert_array_equal(w["lift"], w["start"])  # a repeated pose: the same joints
    np.testing.assert_array_equal(w["retreat"], w["carry"])


def test_redundancy_is_resolved_towards_the_home_posture(env):
    """At each solution, q_home − q has no part in the null space of the tool Jacobian.

    The posture task's fixed point: the pose task's gradient lies in the row
    space of J, so the posture pull is balanced only where N (q_home − q) = 0,
    N = I − J⁺J (7 joints, 6 pose constraints: N has rank 1).
    """
    tr, m, index = env.trajectory, env.model, env.index
    home = np.array(env.task.scene.default_seed)
    d = mujoco.MjData(m)
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for q in tr.waypoints:
        d.qpos[index.qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_jacSite(m, d, jacp, jacr, index.tool_site)
        J = np.vstack([jacp, jacr])[:, index.dof_adr]
        N = np.eye(7) - np.linalg.pinv(J) @ J
        assert np.linalg.matrix_rank(N, tol=1e-6) == 1
        assert np.linalg.norm(N @ (home - q)) < 0.02 * np.linalg.norm(home - q)


def test_computed_torque_carries_the_box_to_the_target(env):
    tr = env.trajectory
    out = run_reference(env, ComputedTorque(env))
    carry = tr.event("carry")
    assert env.box_to_target() < 0.005
    assert out["box"][carry.start : carry.arrive, 2].min() > 0.025 + 0.08  # lifted ≥ 8 cm
    rel = out["box"][carry.start : carry.arrive] - out["tool"][carry.start : carry.arrive]
    assert np.ptp(rel, axis=0).max() < 1e-3  # it does not slip in the hand
    assert np.all(np.abs(out["u"]) <= env.torque_limits)
    assert float(np.sqrt(np.mean((tr.q - out["q"]) ** 2))) < 1e-3
