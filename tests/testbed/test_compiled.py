"""The environment's compiled control write and state read: the numpy twins' bits."""

from __future__ import annotations

import numpy as np
import pytest

from itnn_mujoco.testbed import compiled
from itnn_mujoco.testbed.environment import PickPlaceEnvironment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.testbed.trajectory import plan_trajectory

PAIRS = {"numpy": (compiled.write_controls_numpy, compiled.read_state_numpy)}
if compiled.bound()[0] is not compiled.write_controls_numpy:
    PAIRS["compiled"] = compiled.bound()


@pytest.fixture(params=sorted(PAIRS))
def pair(request):
    return PAIRS[request.param]


def test_controls_are_clipped_and_written_where_the_ids_say(pair, rng):
    write, _ = pair
    lim = np.array([1.0, 2.0, 0.5])
    arm, fingers = np.array([4, 0, 2]), np.array([1, 3])
    targets = rng.normal(size=(5, 2))
    for row in (3, -1):
        action = np.array([-3.0, 1.5, np.nan])  # below, inside, NaN (kept: MuJoCo flags it)
        applied, ctrl = np.zeros(3), np.full(5, 9.0)
        write(action, -lim, lim, applied, ctrl, arm, targets, row, fingers)
        np.testing.assert_array_equal(applied, [-1.0, 1.5, np.nan])
        np.testing.assert_array_equal(ctrl[arm], applied)
        want = targets[3] if row >= 0 else [9.0, 9.0]  # no finger row: untouched
        np.testing.assert_array_equal(ctrl[fingers], want)


def test_the_state_is_read_at_its_addresses(pair, rng):
    _, read = pair
    qpos, qvel = rng.normal(size=9), rng.normal(size=8)
    x = read(qpos, np.array([2, 3, 7]), qvel, np.array([1, 2, 6]))
    np.testing.assert_array_equal(x, np.concatenate((qpos[[2, 3, 7]], qvel[[1, 2, 6]])))


@pytest.mark.skipif(len(PAIRS) < 2, reason="numba off here (ITNN_KERNEL=0 or not installed)")
def test_an_episode_is_the_same_compiled_or_not(monkeypatch, rng):
    spec = load_task()
    traj = plan_trajectory(spec)
    fast = PickPlaceEnvironment(spec, trajectory=traj)
    monkeypatch.setenv("ITNN_KERNEL", "0")  # read when an environment is made
    ref = PickPlaceEnvironment(spec, trajectory=traj)
    assert ref.task._write is compiled.write_controls_numpy
    assert fast.task._write is not compiled.write_controls_numpy
    lim = fast.torque_limits
    torques = rng.uniform(-1.5, 1.5, (traj.N, fast.n)) * lim  # a third beyond the limits
    for env in (fast, ref):
        env.reset_physics()
    for k in range(traj.N):
        x_fast, x_ref = fast.step_state(k, torques[k]), ref.step_state(k, torques[k])
        np.testing.assert_array_equal(x_fast, x_ref)
        np.testing.assert_array_equal(fast.applied_torque(), ref.applied_torque())
    np.testing.assert_array_equal(fast.physics_state(), ref.physics_state())
    fast.close()
    ref.close()
