"""Any reasonable MJCF arm loads with its own meaning, or stops naming the file and the rule."""

from __future__ import annotations

import os
from pathlib import Path

import dm_control
import mujoco
import numpy as np
import pytest

from itnn_mujoco.errors import ConfigError, ItnnError
from itnn_mujoco.testbed.environment import PickPlaceEnvironment
from itnn_mujoco.testbed.robot_model import RULES
from itnn_mujoco.testbed.scene import build_scene
from itnn_mujoco.testbed.task import MODELS_DIR, task_from_mapping
from itnn_mujoco.testbed.trajectory import plan_trajectory
from itnn_mujoco.training.runner import RunSettings, train

MANIPULATOR = Path(dm_control.__file__).parent / "suite" / "manipulator.xml"
TWO_LINK = (MODELS_DIR / "two_link.xml").read_text()
REPO = Path(__file__).resolve().parents[2]

# The two-link arm written in degrees (MJCF's default unit): the elbow's range
# ±160°, the base rotated by euler 90°, a tilted elbow body by 30° about z.
DEGREES = """<mujoco model="deg_arm">
  <compiler angle="degree" eulerseq="zyx"/>
  <default>
    <joint type="hinge" axis="0 -1 0" damping="0.05" armature="0.05"/>
    <geom type="capsule" contype="0" conaffinity="0"/>
  </default>
  <worldbody>
    <body name="base" pos="0 0 0.5" euler="90 0 0">
      <geom name="base" type="cylinder" size="0.04 0.03"/>
      <body name="link_1" euler="-90 0 0">
        <joint name="shoulder" range="-170 170"/>
        <geom fromto="0 0 0 0.4 0 0" size="0.025" mass="1.0"/>
        <body name="link_2" pos="0.4 0 0" euler="0 30 0">
          <joint name="elbow" range="-160 160"/>
          <geom fromto="0 0 0 0.3 0 0" size="0.02" mass="0.6"/>
          <site name="tip" pos="0.3 0 0" size="0.01"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="shoulder" joint="shoulder" ctrlrange="-20 20"/>
    <motor name="elbow" joint="elbow" ctrlrange="-8 8"/>
  </actuator>
</mujoco>
"""


def _task(model: str | Path, *, joints=("shoulder", "elbow"), site="tip", offsets=None, **robot):
    offsets = offsets or [(0.45, 0.0, 0.25), (0.25, 0.0, 0.95), (0.45, 0.0, 0.25)]
    return task_from_mapping(
        {
            "tau": 0.01,
            "robot": {
                "kind": "mjcf",
                "model": str(model),
                "joints": list(joints),
                "tool_site": site,
                "orientation": "free",
                **robot,
            },
            "waypoints": [
                {"name": f"w{i}", "offset": list(o), "hold": 0.1} for i, o in enumerate(offsets)
            ],
            "controller": {"gamma": 10.0},
        },
        source=Path(model).with_suffix(".toml"),
    )


def _trains(spec, trials: int = 3) -> None:
    result = train(spec, spec.controller, RunSettings(iterations=trials, record=False))
    rms = [r.rms_joint_error for r in result.records]
    assert np.all(np.isfinite(rms)) and len(rms) == trials


def test_degree_model_compiles_in_the_scene_as_it_does_alone(tmp_path):
    path = tmp_path / "deg_arm.xml"
    path.write_text(DEGREES)
    alone = mujoco.MjModel.from_xml_path(str(path))
    scene = build_scene(_task(path))
    m = scene.compile().model.ptr
    frame = m.body("deg_arm/").id
    for b in range(1, alone.nbody):
        s = frame + b  # the robot's bodies follow its attachment frame, depth first
        assert m.body(s).name == f"deg_arm/{alone.body(b).name}"
        np.testing.assert_allclose(m.body_pos[s], alone.body_pos[b], atol=1e-12)
        np.testing.assert_allclose(m.body_quat[s], alone.body_quat[b], atol=1e-12)
        np.testing.assert_allclose(m.body_mass[s], alone.body_mass[b], rtol=1e-9)
    for j in range(alone.njnt):
        s = m.joint(f"deg_arm/{alone.joint(j).name}").id
        np.testing.assert_allclose(m.jnt_range[s], alone.jnt_range[j], atol=1e-12)
        assert m.jnt_limited[s] == alone.jnt_limited[j]
    # and the units are what the file says: ±160° is ±2.7925 rad, not ±160 rad
    np.testing.assert_allclose(m.jnt_range[m.joint("deg_arm/elbow").id], np.radians([-160, 160]))


def test_degree_model_trains_within_its_limits(tmp_path):
    path = tmp_path / "deg_arm.xml"
    path.write_text(DEGREES)
    spec = _task(path)
    tr = plan_trajectory(spec)
    lim = np.radians([170, 160])
    assert np.all(np.abs(tr.q) <= lim)
    _trains(spec)


def test_manipulator_as_shipped_in_the_wheel_trains(tmp_path):
    """dm-control's planar manipulator: degrees, its own <visual>, gears 12/8/4/2, includes."""
    spec = _task(
        MANIPULATOR,
        joints=("arm_root", "arm_shoulder", "arm_elbow", "arm_wrist"),
        site="grasp",
        offsets=[(0.3, 0.0, 0.5), (0.1, 0.0, 0.7), (0.3, 0.0, 0.5)],
    )
    env = PickPlaceEnvironment(spec)
    # gear g, ctrlrange ±1: the torque limit is g N·m
    np.testing.assert_array_equal(env.index.torque_limits, [12.0, 8.0, 4.0, 2.0])
    m = env.model
    wrist = m.joint("manipulator/arm_wrist").id
    np.testing.assert_allclose(m.jnt_range[wrist], np.radians([-140, 140]))
    tr = env.trajectory
    # 4 joints for a 3-D position: redundant, so the repeated pose reuses its joints
    np.testing.assert_array_equal(tr.waypoints[2], tr.waypoints[0])
    for j, jid in enumerate(env.index.joint_ids):
        if m.jnt_limited[jid]:
            assert np.all((tr.q[:, j] >= m.jnt_range[jid, 0]) & (tr.q[:, j] <= m.jnt_range[jid, 1]))
    env.close()
    _trains(spec)


def test_model_with_its_own_visual_option_and_keyframe_loads(tmp_path):
    xml = TWO_LINK.replace(
        "<default>",
        '<visual><quality shadowsize="2048"/></visual>\n'
        '  <option timestep="0.001" integrator="RK4"/>\n  <default>',
    ).replace("</mujoco>", '<keyframe><key name="home" qpos="-0.6 1.2"/></keyframe>\n</mujoco>')
    path = tmp_path / "arm.xml"
    path.write_text(xml)
    spec = _task(path)
    scene = build_scene(spec)
    m = scene.compile().model.ptr
    assert m.vis.quality.shadowsize == 4096  # the arena's
    assert m.opt.timestep == spec.physics_step and m.nkey == 0
    assert scene.default_seed == (-0.6, 1.2) and "home" in scene.seed_source
    assert any(d.startswith("<visual>") for d in scene.robot_model.dropped)
    _trains(spec, 2)


def test_gear_is_folded_into_the_torque_limit(tmp_path):
    xml = TWO_LINK.replace('ctrlrange="-20 20"', 'ctrlrange="-4 4" gear="5"')
    path = tmp_path / "arm.xml"
    path.write_text(xml)
    env = PickPlaceEnvironment(_task(path))
    np.testing.assert_array_equal(env.index.torque_limits, [20.0, 8.0])
    # the action is the joint torque: 15 N·m on the shoulder is 15 N·m
    env.reset()
    env.step_torque(np.array([15.0, 0.0]))
    a = env.index.actuator_ids[0]
    assert env.data.actuator_force[a] == pytest.approx(15.0)
    assert env.model.actuator_gear[a, 0] == 1.0
    env.close()


def test_includes_meshes_class_defaults_and_a_free_object_load(tmp_path):
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "tet.obj").write_text(
        "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    (tmp_path / "parts" / "arm_body.xml").write_text(
        """<mujocoinclude>
  <body name="link_1" pos="0 0 0.5" childclass="arm">
    <joint name="shoulder"/>
    <geom fromto="0 0 0 0.4 0 0" size="0.025" mass="1.0"/>
    <body name="link_2" pos="0.4 0 0">
      <joint name="elbow" range="-2.8 2.8"/>
      <geom fromto="0 0 0 0.3 0 0" size="0.02" mass="0.6"/>
      <geom type="mesh" mesh="tet" mass="0.01" pos="0.3 0 0"/>
      <site name="tip" pos="0.3 0 0" size="0.01"/>
    </body>
  </body>
</mujocoinclude>"""
    )
    (tmp_path / "arm.xml").write_text(
        """<mujoco model="inc_arm">
  <compiler angle="radian" meshdir="parts"/>
  <asset><mesh name="tet" file="tet.obj"/></asset>
  <default>
    <default class="arm">
      <joint type="hinge" axis="0 -1 0" damping="0.05" armature="0.05"/>
      <geom type="capsule" contype="0" conaffinity="0"/>
    </default>
  </default>
  <worldbody>
    <include file="parts/arm_body.xml"/>
    <body name="ball" pos="1 1 0.05"><freejoint/><geom type="sphere" size="0.05" mass="0.1"/></body>
  </worldbody>
  <actuator>
    <motor joint="shoulder" ctrlrange="-20 20"/>
    <motor joint="elbow" ctrlrange="-8 8"/>
  </actuator>
</mujoco>"""
    )
    spec = _task(tmp_path / "arm.xml")
    env = PickPlaceEnvironment(spec)
    m = env.model
    assert (
        m.mesh("arm/tet").id >= 0
        and m.jnt_type[m.joint("arm/elbow").id] == mujoco.mjtJoint.mjJNT_HINGE
    )
    assert m.dof_damping[m.joint("arm/elbow").id] == 0.05  # the class default applied
    env.close()
    _trains(spec, 2)


def test_seed_defaults_to_the_range_centre_and_is_checked(tmp_path):
    xml = TWO_LINK.replace('range="-2.8 2.8"', 'range="0.4 2.8"')
    path = tmp_path / "arm.xml"
    path.write_text(xml)
    scene = build_scene(_task(path))
    assert scene.default_seed == pytest.approx((0.0, 1.6))  # shoulder unlimited: 0; elbow: centre
    with pytest.raises(ConfigError) as exc:
        plan_trajectory(_task(path, seed=[0.0, 0.1]))
    msg = str(exc.value)
    assert "robot.seed" in msg and "'elbow' within its range [0.4, 2.8]" in msg
    assert "rule `seed`" in msg


def test_a_waypoint_past_a_joint_limit_names_the_waypoint_and_the_joint(tmp_path):
    xml = TWO_LINK.replace('range="-2.8 2.8"', 'range="0.3 2.8"')
    path = tmp_path / "arm.xml"
    path.write_text(xml)
    # a fully stretched arm needs the elbow at 0 < 0.3
    spec = _task(path, offsets=[(0.45, 0.0, 0.25), (0.699, 0.0, 0.5)], seed=[-0.6, 1.2])
    with pytest.raises(ConfigError) as exc:
        plan_trajectory(spec)
    msg = str(exc.value)
    assert msg.startswith(f"{spec.source}: waypoints[1].offset = [0.699, 0.0, 0.5]")
    assert "(w1)" in msg and "joint 'elbow' at its lower limit" in msg and "robot.seed" in msg


@pytest.mark.parametrize(
    ("edit", "rule_name"),
    [
        (('<motor name="elbow" joint="elbow" ctrlrange="-8 8"/>', ""), "torque-motor"),
        (('<site name="tip"', '<site name="nib"'), "tool-site"),
        (("<worldbody>", "<worldbody><body><joint/></body>"), "compiles-alone"),
    ],
)
def test_loader_errors_are_one_line_naming_the_file_and_the_rule(tmp_path, edit, rule_name):
    path = tmp_path / "arm.xml"
    path.write_text(TWO_LINK.replace(*edit))
    with pytest.raises(ItnnError) as exc:
        PickPlaceEnvironment(_task(path)).close()
    msg = str(exc.value)
    assert "\n" not in msg and str(tmp_path / "arm") in msg
    assert f"(rule `{rule_name}`, docs/robots.md)" in msg


def test_every_rule_is_documented():
    text = (REPO / "docs" / "robots.md").read_text()
    for name in RULES:
        assert f"`{name}`" in text, name


def test_manipulator_path_is_the_wheels():
    assert MANIPULATOR.is_file() and os.sep + "dm_control" + os.sep in str(MANIPULATOR)


@pytest.mark.parametrize(
    "compiler",
    [
        '<compiler angle="radian" boundmass="0.001" boundinertia="1e-6"/>',
        '<compiler angle="degree" inertiafromgeom="true" eulerseq="XYZ"/>',
    ],
)
def test_the_files_inertia_settings_survive_the_arenas_compiler(tmp_path, compiler):
    xml = TWO_LINK.replace('<compiler angle="radian"/>', compiler)
    if "degree" in compiler:
        xml = xml.replace('range="-2.8 2.8"', 'range="-160 160"')
        xml = xml.replace('euler="1.5708 0 0"', 'euler="90 0 0"')
    # an explicit inertial that inertiafromgeom="true" overrides with the geom's
    xml = xml.replace(
        '<geom name="link_2"',
        '<inertial pos="0.1 0 0" mass="0.9" diaginertia="0.01 0.01 0.001"/>\n<geom name="link_2"',
    )
    path = tmp_path / "arm.xml"
    path.write_text(xml)
    alone = mujoco.MjModel.from_xml_path(str(path))
    m = build_scene(_task(path)).compile().model.ptr
    for name in ("link_1", "link_2"):
        s, a = m.body(f"arm/{name}").id, alone.body(name).id
        assert m.body_mass[s] == pytest.approx(alone.body_mass[a], rel=1e-12)
        np.testing.assert_allclose(m.body_inertia[s], alone.body_inertia[a], rtol=1e-9)
        np.testing.assert_allclose(m.body_ipos[s], alone.body_ipos[a], atol=1e-12)
