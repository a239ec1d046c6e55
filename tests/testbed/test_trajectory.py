"""Planning: IK reaches every waypoint pointing down, quintic timing within the limits."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from itnn_mujoco.errors import ConfigError
from itnn_mujoco.testbed.scene import build_scene
from itnn_mujoco.testbed.task import default_task_path, load_task
from itnn_mujoco.testbed.trajectory import Trajectory, plan_trajectory, quintic, tool_targets


@pytest.fixture(scope="module")
def jaco():
    spec = load_task()
    scene = build_scene(spec)
    model = scene.compile().model.ptr
    return spec, scene, model, plan_trajectory(spec, scene=scene, model=model)


@given(st.floats(0.0, 1.0))
def test_quintic_derivatives_match_finite_differences(s):
    h = 1e-6
    p, dp, ddp = quintic(np.array([s]))
    lo, hi = max(s - h, 0.0), min(s + h, 1.0)
    (p_lo, dp_lo, _), (p_hi, dp_hi, _) = quintic(np.array([lo])), quintic(np.array([hi]))
    assert dp[0] == pytest.approx((p_hi - p_lo)[0] / (hi - lo), abs=1e-5)
    assert ddp[0] == pytest.approx((dp_hi - dp_lo)[0] / (hi - lo), abs=1e-4)
    assert 0.0 <= p[0] <= 1.0


def test_quintic_boundary_values_and_peaks():
    p, dp, ddp = quintic(np.array([0.0, 1.0]))
    np.testing.assert_array_equal(p, [0.0, 1.0])
    np.testing.assert_array_equal(dp, [0.0, 0.0])
    np.testing.assert_array_equal(ddp, [0.0, 0.0])
    s = np.linspace(0, 1, 100001)
    _, dp, ddp = quintic(s)
    assert dp.max() == pytest.approx(1.875, abs=1e-9)
    assert np.abs(ddp).max() == pytest.approx(10 / np.sqrt(3), abs=1e-6)


def test_trajectory_shapes_and_read_only_arrays(jaco):
    spec, scene, _, tr = jaco
    assert isinstance(tr, Trajectory)
    N, n = tr.N, tr.n
    assert n == 6 and tr.joint_names == scene.joint_names
    assert tr.q.shape == tr.qd.shape == tr.qdd.shape == (N + 1, n)
    assert tr.t.shape == tr.gripper.shape == (N + 1,) and tr.tool.shape == (N + 1, 3)
    np.testing.assert_allclose(tr.t, np.arange(N + 1) * spec.tau)
    assert 6.0 <= tr.duration <= 8.5
    for name in ("t", "q", "qd", "qdd", "gripper", "tool", "waypoints"):
        with pytest.raises(ValueError):
            getattr(tr, name)[0] = 1.0


def test_every_waypoint_is_reached_with_the_tool_pointing_down(jaco):
    spec, scene, model, tr = jaco
    import mujoco

    targets, _ = tool_targets(spec)
    data = mujoco.MjData(model)
    index = scene.index(model)
    for seg, target in zip(tr.segments, targets, strict=True):
        np.testing.assert_allclose(tr.tool[seg.arrive], target, atol=1e-5)
        data.qpos[index.qpos_adr] = tr.q[seg.arrive]
        mujoco.mj_kinematics(model, data)
        z_axis = data.site_xmat[index.tool_site].reshape(3, 3)[:, 2]
        np.testing.assert_allclose(z_axis, [0, 0, -1], atol=1e-5)


def test_velocity_and_acceleration_within_limits(jaco):
    _, scene, _, tr = jaco
    vmax = np.array(scene.default_max_velocity)
    amax = np.array(scene.default_max_acceleration)
    assert np.all(np.abs(tr.qd) <= vmax * (1 + 1e-9))
    assert np.all(np.abs(tr.qdd) <= amax * (1 + 1e-9))
    # rest at both ends, continuous everywhere: q̇_d is the derivative of q_d
    np.testing.assert_array_equal(tr.qd[[0, -1]], 0.0)
    central = (tr.q[2:] - tr.q[:-2]) / (2 * tr.tau)
    np.testing.assert_allclose(central, tr.qd[1:-1], atol=2e-3)
    central = (tr.qd[2:] - tr.qd[:-2]) / (2 * tr.tau)
    np.testing.assert_allclose(central, tr.qdd[1:-1], atol=5e-2)  # O(jerk τ) at segment ends


def test_continuous_joints_are_unwrapped(jaco):
    _, _, _, tr = jaco
    assert np.all(np.abs(np.diff(tr.waypoints, axis=0)) < np.pi)


def test_gripper_schedule_closes_at_grasp_and_opens_at_lower(jaco):
    spec, _, _, tr = jaco
    grasp, lower = tr.event("grasp"), tr.event("lower")
    ramp = round(spec.gripper.ramp / spec.tau)
    assert np.all(tr.gripper[: grasp.arrive + 1] == 0.0)
    assert np.all(tr.gripper[grasp.arrive + ramp : lower.arrive + 1] == 1.0)
    assert np.all(tr.gripper[lower.arrive + ramp :] == 0.0)
    assert np.all(np.diff(tr.gripper[grasp.arrive : grasp.arrive + ramp + 1]) > 0)
    # the arm rests while the fingers move
    np.testing.assert_array_equal(tr.qd[grasp.arrive : grasp.end], 0.0)


def test_given_durations_are_kept(tmp_path):
    text = default_task_path().read_text()
    text = text.replace('name = "lift"', 'name = "lift"\nduration = 1.5')
    p = tmp_path / "slow_lift.toml"
    p.write_text(text)
    tr = plan_trajectory(load_task(p))
    seg = tr.event("lift")
    assert seg.arrive - seg.start == 150


def test_two_link_plan():
    spec = load_task("two_link")
    tr = plan_trajectory(spec)
    assert tr.n == 2 and np.all(tr.gripper == 0.0)
    targets, _ = tool_targets(spec)
    for seg, target in zip(tr.segments, targets, strict=True):
        np.testing.assert_allclose(tr.tool[seg.arrive], target, atol=1e-5)
    np.testing.assert_allclose(tr.output(10.0), tr.qd + 10.0 * tr.q)


def test_unreachable_waypoint_is_refused_naming_the_waypoint(tmp_path):
    text = (
        default_task_path()
        .read_text()
        .replace(
            'at = "place"\noffset = [0.0, 0.0, 0.10]', 'at = "place"\noffset = [0.9, 0.0, 0.10]', 1
        )
    )
    p = tmp_path / "far.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        plan_trajectory(load_task(p))
    msg = str(exc.value)
    assert msg.startswith(f"{p}: waypoints[3].offset = [0.9, 0.0, 0.1]: expected a tool pose")
    assert "(carry)" in msg and "target [1.350, -0.150, 0.120] m" in msg
    assert "is unreachable" in msg


def test_too_short_duration_is_refused_with_the_minimum(tmp_path):
    text = (
        default_task_path().read_text().replace('name = "carry"', 'name = "carry"\nduration = 0.5')
    )
    p = tmp_path / "fast.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        plan_trajectory(load_task(p))
    msg = str(exc.value)
    assert msg.startswith(f"{p}: waypoints[3].duration = 0.5: expected at least 1.9")
    assert "joint joint_1 moves" in msg


def test_wrong_seed_length(tmp_path):
    text = default_task_path().read_text().replace('kind = "jaco"', 'kind = "jaco"\nseed = [0, 1]')
    p = tmp_path / "seed.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        plan_trajectory(load_task(p))
    assert "robot.seed = (0.0, 1.0): expected 6 joint angles (rad)" in str(exc.value)


def test_unreachable_place_position_is_blamed_on_place_position(tmp_path):
    """The target is place.position + the waypoint's offset: a far place is the place's fault."""
    text = default_task_path().read_text()
    start = text.index("[place]")
    line_start = text.index("position", start)
    line_end = text.index("\n", line_start)
    text = text[:line_start] + "position = [2.5, -0.15]" + text[line_end:]
    p = tmp_path / "far_place.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as exc:
        plan_trajectory(load_task(p))
    msg = str(exc.value)
    assert msg.startswith(f"{p}: place.position = [2.5, -0.15]: expected a tool pose"), msg
    assert "waypoints[3].offset [0.0, 0.0, 0.1]" in msg  # the sum's other part is named too
