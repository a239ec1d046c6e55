"""The composer environment: dm_env conformance, bit-identical episodes, fast path."""

from __future__ import annotations

import dm_env
import mujoco
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.errors import ConfigError, SimulationError
from itnn_mujoco.testbed.environment import PickPlaceEnvironment, make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.testbed.trajectory import plan_trajectory
from itnn_mujoco.training.loop import run_trial

_SPEC = load_task()
_TRAJECTORY = plan_trajectory(_SPEC)


@pytest.fixture(scope="module")
def env():
    e = PickPlaceEnvironment(_SPEC, trajectory=_TRAJECTORY)
    yield e
    e.close()


@pytest.fixture(scope="module")
def torques(env):
    """The computed-torque sequence of one Jaco trial (N, n)."""
    return run_trial(env, ComputedTorque(env, omega=25.0), capture=True)[2].torque


class JacoConformanceTest(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own interface checks, with episodes that reach their LAST step."""

    def make_object_under_test(self):
        return PickPlaceEnvironment(_SPEC, trajectory=_TRAJECTORY)

    def make_action_sequence(self):
        env = self.environment
        n, N = env.n, env.trajectory.N
        hold = np.zeros(n)
        for k in range(N + 3):  # past the end: LAST, then FIRST again
            q = env.joint_positions()
            yield hold + 200.0 * (_TRAJECTORY.q[min(k, N)] - q) + env.model_access().bias_forces()


def _episode_states(env, torques, path="fast"):
    states = [env.physics_state()]
    for u in torques:
        if path == "fast":
            env.step_torque(u)
        else:
            env.step(u)
        states.append(env.physics_state())
    return np.array(states)


def test_two_episodes_with_the_same_torques_are_bit_identical(env, torques):
    env.reset()
    first = _episode_states(env, torques)
    # an unrelated episode in between: other torques, stopped halfway
    env.reset()
    rng = np.random.default_rng(1)
    for _ in range(200):
        env.step_torque(rng.uniform(-1, 1, env.n) * env.torque_limits)
    env.reset()
    second = _episode_states(env, torques)
    np.testing.assert_array_equal(first, second)
    assert env.box_to_target() < 0.005


def test_fast_path_is_the_dm_env_step(env, torques):
    env.reset()
    fast = _episode_states(env, torques[:300], "fast")
    ts = env.reset()
    assert ts.first()
    slow = _episode_states(env, torques[:300], "dm_env")
    np.testing.assert_array_equal(fast, slow)


def test_reset_physics_is_reset_without_observations(env, torques):
    """The runner's reset: the same data after it as after reset(), the same episode."""
    env.reset()
    after_reset = _episode_states(env, torques[:200])
    for _ in range(30):  # leave warm start, controls and time elsewhere
        env.step_torque(np.full(env.n, 3.0))
    env.reset_physics()
    assert env.k == 0
    after_fast = _episode_states(env, torques[:200])
    np.testing.assert_array_equal(after_fast, after_reset)
    env.reset()


def test_reset_is_identical_including_warm_start_and_controls(env):
    env.reset()
    start = env.physics_state()
    d = env.data
    assert np.all(d.qacc_warmstart == 0) and np.all(d.ctrl[env.index.actuator_ids] == 0)
    for _ in range(50):
        env.step_torque(np.full(env.n, 3.0))
    assert np.any(d.qacc_warmstart != 0)
    env.reset()
    np.testing.assert_array_equal(env.physics_state(), start)
    np.testing.assert_array_equal(env.joint_positions(), _TRAJECTORY.q[0])
    np.testing.assert_array_equal(env.joint_velocities(), 0.0)
    assert env.k == 0


def test_observations_and_reward(env):
    ts = env.reset()
    obs = ts.observation
    assert set(obs) == {
        "joint_positions",
        "joint_velocities",
        "tool_pose",
        "box_pose",
        "time_index",
    }
    assert obs["joint_positions"].shape == (6,) and obs["tool_pose"].shape == (7,)
    np.testing.assert_allclose(obs["tool_pose"][:3], _TRAJECTORY.tool[0], atol=1e-9)
    np.testing.assert_allclose(obs["box_pose"][:3], [0.45, 0.15, 0.02])
    ts = env.step(env.model_access().bias_forces())
    assert ts.mid() and ts.observation["time_index"][0] == 1 and env.k == 1
    assert ts.reward == pytest.approx(
        -np.linalg.norm(_TRAJECTORY.q[1] - ts.observation["joint_positions"])
    )
    spec = env.action_spec()
    np.testing.assert_array_equal(spec.maximum, env.torque_limits)
    assert spec.name.split("\t")[0] == "jaco_arm/joint_1"


def test_torques_are_clipped_to_the_limits(env):
    env.reset()
    applied = env.step_torque(np.array([100.0, -100.0, 1.0, 100.0, -100.0, 0.5]))
    np.testing.assert_array_equal(applied, [30.5, -30.5, 1.0, 6.8, -6.8, 0.5])
    np.testing.assert_array_equal(env.applied_torque(), applied)
    np.testing.assert_array_equal(env.data.actuator_force[env.index.actuator_ids], applied)


def test_fingers_follow_the_gripper_schedule(env, torques):
    env.reset()
    grasp = _TRAJECTORY.event("grasp")
    g = _SPEC.gripper
    for k in range(grasp.end):
        env.step_torque(torques[k])
    ctrl = env.data.ctrl[env.index.finger_actuator_ids]
    np.testing.assert_allclose(ctrl, g.closed)
    # the fingers stop on the box before reaching the closed target
    assert np.all(env.data.qpos[env.index.finger_qpos_adr] < g.closed - 0.05)


def test_model_quantities_for_a_controller(env):
    env.reset()
    model = env.model_access()
    M = model.mass_matrix()
    assert M.shape == (6, 6)
    np.testing.assert_allclose(M, M.T)
    assert np.all(np.linalg.eigvalsh(M) > 0)
    assert np.all(np.diag(M) > [4, 4, 4, 2, 2, 2])  # armature 4 / 2 included
    np.testing.assert_array_equal(model.bias_forces(), env.data.qfrc_bias[:6])
    cf = model.contact_free
    assert cf.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert not env.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    assert env.model_access() is model
    np.testing.assert_allclose(env.target_position(), [0.45, -0.15, 0.02])
    np.testing.assert_allclose(env.box_position(), [0.45, 0.15, 0.02])
    assert env.box_to_target() == pytest.approx(0.3)
    np.testing.assert_allclose(env.tool_position(), _TRAJECTORY.tool[0], atol=1e-9)


def test_nan_torque_raises_a_simulation_error(env):
    env.reset()
    with pytest.raises(SimulationError, match="invalid in the step of instant k=0"):
        env.step_torque(np.full(env.n, np.nan))
    env.reset()  # and the environment recovers
    env.step_torque(env.model_access().bias_forces())


def test_payload_mass_change_keeps_the_state(env):
    env.reset()
    b = env.index.box_body
    before = env.physics_state()
    inertia = env.model.body_inertia[b].copy()
    try:
        env.set_payload_mass(0.6)
        assert env.model.body_mass[b] == pytest.approx(0.6)
        np.testing.assert_allclose(env.model.body_inertia[b], 2 * inertia)
        np.testing.assert_array_equal(env.physics_state(), before)
        with pytest.raises(ConfigError, match=r"payload\.mass = 5\.0"):
            env.set_payload_mass(5.0)
    finally:
        env.set_payload_mass(0.3)


def test_two_link_environment_runs_to_the_end():
    e = make_environment("two_link")
    ts = e.reset()
    assert ts.first() and e.n == 2
    while not ts.last():
        ts = e.step(e.model_access().bias_forces())
    assert e.k == e.trajectory.N
    assert ts.step_type == dm_env.StepType.LAST
    assert np.isnan(e.box_to_target())
    e.close()


def test_a_fresh_environment_repeats_the_same_episode(env, torques):
    """Another process (resume from a checkpoint) sees the same trajectory and physics."""
    env.reset()
    first = _episode_states(env, torques[:200])
    other = PickPlaceEnvironment(load_task())  # plans its own trajectory
    for name in ("q", "qd", "qdd", "gripper", "tool"):
        np.testing.assert_array_equal(getattr(other.trajectory, name), getattr(_TRAJECTORY, name))
    other.reset()
    np.testing.assert_array_equal(_episode_states(other, torques[:200]), first)
    other.close()


def test_environment_refuses_a_robot_without_torque_motors(tmp_path):
    from itnn_mujoco.testbed.task import MODELS_DIR, TASKS_DIR

    xml = (MODELS_DIR / "two_link.xml").read_text()
    xml = xml.replace(
        '<motor name="shoulder" joint="shoulder" ctrlrange="-20 20"/>',
        '<velocity name="shoulder" joint="shoulder" kv="5" ctrlrange="-1 1"/>',
    )
    (tmp_path / "arm.xml").write_text(xml)
    p = tmp_path / "arm.toml"
    p.write_text((TASKS_DIR / "two_link.toml").read_text().replace("two_link.xml", "arm.xml"))
    with pytest.raises(ConfigError) as exc:
        make_environment(str(p))
    assert str(exc.value).startswith(f"{p}: robot.joints[0] = 'shoulder': expected a joint")
    assert "is a velocity servo, not a torque motor" in str(exc.value)
