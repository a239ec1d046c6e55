"""The scene: a real Jaco with torque motors, finger servos, a free box, no weld."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from itnn_mujoco.errors import ConfigError
from itnn_mujoco.testbed.scene import build_scene
from itnn_mujoco.testbed.task import MODELS_DIR, load_task

TWO_LINK_XML = (MODELS_DIR / "two_link.xml").read_text()


@pytest.fixture(scope="module")
def jaco():
    scene = build_scene(load_task())
    physics = scene.compile()
    return scene, physics.model.ptr


def test_jaco_model_sizes_and_controlled_joints(jaco):
    scene, m = jaco
    assert (m.nq, m.nv, m.nu) == (16, 15, 9)  # 6 arm + 3 fingers + free box
    index = scene.index(m)
    assert index.n == 6 and index.contiguous
    assert [m.joint(j).name for j in index.joint_ids] == [
        f"jaco_arm/joint_{i}" for i in range(1, 7)
    ]
    # joints 1, 4, 5, 6 are continuous
    assert index.continuous.tolist() == [True, False, False, True, True, True]
    assert m.site(index.tool_site).name == "jaco_arm/jaco_hand/pinchsite"
    with pytest.raises(ValueError):
        index.qpos_adr[0] = 3  # read-only


def test_jaco_arm_has_datasheet_torque_motors(jaco):
    scene, m = jaco
    index = scene.index(m)
    np.testing.assert_array_equal(index.torque_limits, [30.5, 30.5, 30.5, 6.8, 6.8, 6.8])
    for a in index.actuator_ids:
        assert m.actuator_gaintype[a] == mujoco.mjtGain.mjGAIN_FIXED
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        assert m.actuator_gainprm[a, 0] == 1.0
        assert m.actuator_ctrlrange[a, 1] == -m.actuator_ctrlrange[a, 0]


def test_fingers_are_force_limited_position_servos(jaco):
    scene, m = jaco
    index = scene.index(m)
    for a in index.finger_actuator_ids:
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_AFFINE
        assert m.actuator_gainprm[a, 0] == 10.0 and m.actuator_biasprm[a, 1] == -10.0
        np.testing.assert_array_equal(m.actuator_forcerange[a], [-1.0, 1.0])


def test_box_is_free_and_nothing_welds_it(jaco):
    scene, m = jaco
    index = scene.index(m)
    assert m.neq == 0  # a grasp by finger contacts only
    assert m.body_mass[index.box_body] == pytest.approx(0.3)
    geom = m.body_geomadr[index.box_body]
    np.testing.assert_allclose(m.geom_size[geom], [0.02, 0.02, 0.02])
    assert m.jnt_type[m.body_jntadr[index.box_body]] == mujoco.mjtJoint.mjJNT_FREE


def test_place_target_is_visual_only(jaco):
    scene, m = jaco
    g = m.geom("place_target")
    assert g.contype[0] == 0 and g.conaffinity[0] == 0
    np.testing.assert_allclose(m.site_pos[scene.index(m).target_site], [0.45, -0.15, 0.02])


def test_composer_arena_contact_settings(jaco):
    _, m = jaco
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC
    assert m.opt.noslip_iterations == 5
    assert m.opt.timestep == 0.002


def _two_link_task(tmp_path: Path, xml: str) -> Path:
    (tmp_path / "arm.xml").write_text(xml)
    text = (MODELS_DIR.parent / "tasks" / "two_link.toml").read_text()
    p = tmp_path / "arm.toml"
    p.write_text(text.replace('model = "two_link.xml"', 'model = "arm.xml"'))
    return p


def test_robot_with_a_position_servo_is_refused(tmp_path):
    xml = TWO_LINK_XML.replace(
        '<motor name="elbow" joint="elbow" ctrlrange="-8 8"/>',
        '<position name="elbow" joint="elbow" kp="50" ctrlrange="-2 2"/>',
    )
    p = _two_link_task(tmp_path, xml)
    with pytest.raises(ConfigError) as exc:
        build_scene(load_task(p)).compile()
    msg = str(exc.value)
    assert msg.startswith(f"{p}: robot.joints[1] = 'elbow': expected a joint driven by one torque")
    assert "its actuator 'elbow' is a position servo, not a torque motor" in msg


def test_robot_without_an_actuator_is_refused(tmp_path):
    xml = TWO_LINK_XML.replace('<motor name="shoulder" joint="shoulder" ctrlrange="-20 20"/>', "")
    p = _two_link_task(tmp_path, xml)
    with pytest.raises(ConfigError) as exc:
        build_scene(load_task(p)).compile()
    assert f"{p}: robot.joints[0] = 'shoulder': expected a joint driven by one torque" in str(
        exc.value
    )
    assert "it has no actuator" in str(exc.value)


def test_motor_without_ctrlrange_is_refused(tmp_path):
    xml = TWO_LINK_XML.replace('<motor ctrllimited="true"/>', '<motor ctrllimited="false"/>')
    p = _two_link_task(tmp_path, xml)
    with pytest.raises(ConfigError) as exc:
        build_scene(load_task(p)).compile()
    assert "has no ctrlrange around 0" in str(exc.value)


def test_unknown_joint_lists_the_model_joints(tmp_path):
    p = _two_link_task(tmp_path, TWO_LINK_XML)
    p.write_text(p.read_text().replace('"elbow"]', '"wrist"]'))
    with pytest.raises(ConfigError) as exc:
        build_scene(load_task(p))
    assert "robot.joints[1] = 'wrist': expected a joint of" in str(exc.value)
    assert "shoulder, elbow" in str(exc.value)


def test_unparsable_model_is_refused(tmp_path):
    p = _two_link_task(tmp_path, "<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ConfigError) as exc:
        build_scene(load_task(p))
    assert f"{p}: robot.model = " in str(exc.value) and "a valid MJCF file" in str(exc.value)


def test_jaco_tool_site_can_be_another_hand_site(tmp_path):
    text = (MODELS_DIR.parent / "tasks" / "jaco_pick_place.toml").read_text()
    p = tmp_path / "grip.toml"
    p.write_text(text.replace('kind = "jaco"', 'kind = "jaco"\ntool_site = "gripsite"', 1))
    scene = build_scene(load_task(p))
    assert scene.tool_site == "jaco_arm/jaco_hand/gripsite"
    p.write_text(text.replace('kind = "jaco"', 'kind = "jaco"\ntool_site = "palm"', 1))
    with pytest.raises(ConfigError) as exc:
        build_scene(load_task(p))
    assert "robot.tool_site = 'palm': expected a site of the Jaco hand: gripsite, pinchsite" in str(
        exc.value
    )
