"""Reference controllers validate the scene: the fingers carry the box to the target."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.controllers.pd_gravity import PDGravity
from itnn_mujoco.testbed.environment import PickPlaceEnvironment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial


def run_reference(env, controller):
    """One trial through the trial loop: q (N+1, n) and applied torques u (N, n)."""
    cap = run_trial(env, controller, capture=True)[2]
    return {"q": cap.q, "u": cap.torque}


@pytest.fixture(scope="module")
def env():
    e = PickPlaceEnvironment(load_task())
    yield e
    e.close()


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


def _finger_box_contacts(env: PickPlaceEnvironment) -> tuple[int, int]:
    """(finger–box contacts, box–floor contacts) at the current state."""
    m, d = env.model, env.data
    box = env.index.box_body
    hand = {m.body(f"jaco_arm/jaco_hand/b_finger_{i}").id for i in (1, 2, 3)}
    hand |= {m.body(f"jaco_arm/jaco_hand/b_finger_tip_{i}").id for i in (1, 2, 3)}
    floor = m.geom("floor").id
    fingers = ground = 0
    for c in d.contact[: d.ncon]:
        b1, b2 = m.geom_bodyid[c.geom1], m.geom_bodyid[c.geom2]
        if box in (b1, b2):
            other = b2 if b1 == box else b1
            fingers += other in hand
            ground += floor in (c.geom1, c.geom2)
    return fingers, ground


def test_computed_torque_carries_the_box_to_the_target(env):
    tr = env.trajectory
    ct = ComputedTorque(env, omega=25.0)
    env.reset()
    carry = tr.event("carry")
    mid = (carry.start + carry.arrive) // 2
    lowest_carry = np.inf
    offset = np.zeros(3)  # box centre − tool, measured at mid-carry
    u = np.zeros((tr.N, env.n))
    q = np.zeros((tr.N + 1, env.n))
    for k in range(tr.N):
        q[k], qd = env.joint_state()
        if carry.start <= k <= carry.arrive:
            lowest_carry = min(lowest_carry, env.box_position()[2])
            if k > mid:  # the box moves with the hand: it does not slip
                drift = env.box_position() - env.tool_position() - offset
                assert np.linalg.norm(drift) < 1e-3
        if k == mid:
            fingers, ground = _finger_box_contacts(env)
            # pinched between fingertips 1 and 3 (the pinch site lies between
            # them), in the air
            assert fingers >= 2 and ground == 0
            offset = env.box_position() - env.tool_position()
        u[k] = env.step_torque(ct.torque(k, q[k], qd))
    q[tr.N] = env.joint_positions()
    assert env.model.neq == 0  # no weld: the contacts carry it
    assert lowest_carry > 0.02 + 0.08  # lifted ≥ 8 cm all along the carry
    assert env.box_to_target() < 0.005
    assert np.all(np.abs(u) <= env.torque_limits)
    assert _rms(tr.q - q) < 0.5e-3
    # the box rests where it was put: let it settle half a second more
    ct_hold = np.repeat(u[-1:], 50, axis=0)
    for v in ct_hold:
        env.step_torque(v)
    assert env.box_to_target() < 0.005
    assert np.linalg.norm(env.data.qvel[env.index.box_dof_adr : env.index.box_dof_adr + 3]) < 1e-3


def test_computed_torque_law_is_the_inverse_dynamics(env):
    """Without feedback error, u = M q̈_d + h − passive − friction, per mj_inverse."""
    tr = env.trajectory
    ct = ComputedTorque(env, omega=25.0)
    env.reset()
    k = 60  # moving: q̇_d, q̈_d ≠ 0
    for j in range(k):
        env.step_torque(ct.torque(j, *env.joint_state()))
    q, qd = tr.q[k], tr.qd[k]
    u = ct.torque(k, q, qd)
    m = env.model_access().contact_free
    d = mujoco.MjData(m)
    d.qpos[:] = env.data.qpos
    d.qvel[:] = env.data.qvel
    d.qpos[:6], d.qvel[:6] = q, qd
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    a = (tr.qdd[k] + tr.qdd[k + 1]) / 2
    d.qacc[:] = 0
    d.qacc[:6] = a
    mujoco.mj_inverse(m, d)
    np.testing.assert_allclose(u, d.qfrc_inverse[:6], atol=1e-10)
    # and inverse dynamics is M a + bias − passive − constraint (frictionloss)
    expect = (M @ d.qacc)[:6] + d.qfrc_bias[:6] - d.qfrc_passive[:6] - d.qfrc_constraint[:6]
    np.testing.assert_allclose(u, expect, atol=1e-8)


def test_pd_with_gravity_compensation_also_places_the_box(env):
    tr = env.trajectory
    pd = PDGravity(env, omega=20.0)
    env.reset()
    # at rest at the start, g(q) holds the arm: u(0) = g(q_d(0))
    np.testing.assert_array_equal(pd.torque(0, *env.joint_state()), pd.gravity(tr.q[0]))
    run = run_reference(env, pd)
    assert env.box_to_target() < 0.005
    assert np.all(np.abs(run["u"]) <= env.torque_limits)
    assert _rms(tr.q - run["q"]) < 3e-3  # no feedforward of q̈_d: a few mrad


def test_two_link_computed_torque():
    e = PickPlaceEnvironment(load_task("two_link"))
    run = run_reference(e, ComputedTorque(e, omega=25.0))
    assert _rms(e.trajectory.q - run["q"]) < 0.5e-3
    assert np.all(np.abs(run["u"]) <= e.torque_limits)
    e.close()
