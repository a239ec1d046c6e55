"""The MJCF scene of a task: arena, robot with torque motors, box and place target.

Built with dm_control.mjcf and composer entities. Every path is relative to
this package's folder, never the working directory; nothing is downloaded.

Robots
------
``jaco``
    dm-control's Kinova Jaco arm (``dm_control.entities.manipulators.kinova``)
    with its velocity servos replaced by torque ``motor`` actuators whose
    ctrlrange are the datasheet peak torques in dm-control's ``jaco_arm.py``
    (30.5 N·m joints 1–3, 6.8 N·m joints 4–6), and its 3-finger hand with
    position servos on the fingers (kp, ±force from the task's ``[gripper]``).
``mjcf``
    Any arm from a model file whose controlled joints each carry a torque
    motor (``<motor>``, or ``<general>`` with fixed gain and no bias) with a
    ctrlrange (the torque limit), optionally with finger joints driven by
    position servos. The file is compiled with its own meaning first
    (:mod:`~itnn_mujoco.testbed.robot_model`); the shipped ``two_link.xml`` and
    ``panda.xml`` are two. docs/robots.md lists every rule the loader checks.

Compiled names carry the composer prefixes (``jaco_arm/joint_1``,
``jaco_arm/jaco_hand/pinchsite``, the box's free joint ``box/``);
:class:`SceneIndex` holds the ids a controller needs.

Size: the scene (about 580 lines) builds both robot kinds (the Jaco and an
MJCF arm) into one arena; the MJCF loading itself is in :mod:`.robot_model`.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import mujoco
import numpy as np
from dm_control import composer, mjcf
from dm_control.entities.manipulators import kinova
from dm_control.entities.manipulators.kinova import jaco_arm as _jaco_arm

from itnn_mujoco.errors import ConfigError, ModelError
from itnn_mujoco.testbed.robot_model import (
    RobotModel,
    check_same_in_scene,
    load_robot_model,
    rule,
)
from itnn_mujoco.testbed.task import MODELS_DIR, TaskSpec

__all__ = [
    "JACO_HOME",
    "JACO_MAX_ACCELERATION",
    "Scene",
    "SceneIndex",
    "ServoJacoHand",
    "TorqueJacoArm",
    "build_scene",
]

ARENA_XML = MODELS_DIR / "arena.xml"
BOX_XML = MODELS_DIR / "box.xml"

JACO_HOME = (0.0, 2.35, 4.2, 0.0, 1.2, 0.0)
"""rad: IK seed of the Jaco's first waypoint: elbow up, wrist bent down, the
branch the shipped task plans on."""
JACO_MAX_ACCELERATION = 1.5
"""rad/s²: planning acceleration limit of every Jaco joint. Kinova publishes no
figure; this keeps the computed-torque feedforward well inside the torque
limits with a 0.3 kg box."""
_JACO_LARGE = ("joint_1", "joint_2", "joint_3")


class TorqueJacoArm(kinova.JacoArm):
    """dm-control's Jaco arm with torque motors instead of velocity servos.

    ctrlrange = ±30.5 N·m (joints 1–3) and ±6.8 N·m (joints 4–6): the peak
    torques of Kinova's KA-75+/KA-58 actuator datasheet, as cited in
    dm-control's ``jaco_arm.py``.
    """

    def _build(self, name: str | None = None) -> None:
        super()._build(name=name)
        for actuator in self._actuators:
            actuator.remove()
        self._actuators = [_add_torque_motor(joint) for joint in self._joints]


def _add_torque_motor(joint: mjcf.Element) -> mjcf.Element:
    if joint.name in _JACO_LARGE:
        limit = _jaco_arm._LARGE_JOINT_MAX_TORQUE
    else:
        limit = _jaco_arm._SMALL_JOINT_MAX_TORQUE
    return joint.root.actuator.add(
        "motor", name=joint.name, joint=joint, ctrllimited=True, ctrlrange=(-limit, limit)
    )


class ServoJacoHand(kinova.JacoHand):
    """dm-control's 3-finger Jaco hand with position servos on the fingers.

    The stock velocity servos let a grasped box creep in the hand; position
    servos (gain ``kp`` N·m/rad, force limited to ±``force`` N·m, the stock
    range) commanded past contact squeeze it with a bounded force.
    """

    def _build(self, name: str | None = None, kp: float = 10.0, force: float = 1.0) -> None:
        super()._build(name=name, use_pinch_site_as_tcp=True)
        for actuator in self._finger_actuators:
            actuator.remove()
        self._finger_actuators = [
            joint.root.actuator.add(
                "position",
                name=joint.name,
                joint=joint,
                kp=kp,
                ctrllimited=True,
                ctrlrange=(0.15, 1.35),
                forcelimited=True,
                forcerange=(-force, force),
            )
            for joint in self._joints
        ]


@dataclasses.dataclass(frozen=True)
class SceneIndex:
    """Ids and addresses in the compiled model (all int arrays read-only).

    Controlled joints are the robot's arm joints, in the task's order; the
    fingers and the box's free joint are not controlled.
    """

    joint_ids: np.ndarray  # (n,) controlled joint ids
    qpos_adr: np.ndarray  # (n,) their qpos addresses
    dof_adr: np.ndarray  # (n,) their dof addresses
    actuator_ids: np.ndarray  # (n,) torque motor driving each controlled joint
    torque_limits: np.ndarray  # (n,) N·m, the motors' ctrlrange upper bounds
    continuous: np.ndarray  # (n,) bool: joint has no range (revolves freely)
    finger_qpos_adr: np.ndarray  # (f,)
    finger_dof_adr: np.ndarray  # (f,)
    finger_actuator_ids: np.ndarray  # (f,)
    tool_site: int
    box_body: int  # -1 without a box
    box_qpos_adr: int  # -1 without a box
    box_dof_adr: int  # -1 without a box
    target_site: int  # -1 without a place target

    @property
    def n(self) -> int:
        """Number of controlled joints."""
        return len(self.joint_ids)

    @property
    def contiguous(self) -> bool:
        """Controlled qpos and dofs are 0 … n−1 (fast slices instead of fancy indexing)."""
        r = np.arange(self.n)
        return bool(np.array_equal(self.qpos_adr, r) and np.array_equal(self.dof_adr, r))


@dataclasses.dataclass
class Scene:
    """The MJCF of a task before compilation, with handles on its parts.

    Attributes:
        spec: The task.
        arena: Root entity (floor, lights, cameras).
        arm: The robot entity.
        hand: The Jaco hand (``None`` for a robot without one).
        box: The payload entity (``None`` without a payload).
        joint_names: Full names of the controlled joints in the compiled model.
        tool_site: Full name of the tool site.
        finger_joint_names: Full names of the finger joints.
        default_seed: rad, the IK seed when the task gives none.
        robot_model: An mjcf robot's model as loaded (its reference compiled alone).
        seed_source: Where the IK seed comes from, for messages.
    """

    spec: TaskSpec
    arena: composer.Arena
    arm: composer.Entity
    hand: ServoJacoHand | None
    box: composer.Entity | None
    joint_names: tuple[str, ...]
    tool_site: str
    finger_joint_names: tuple[str, ...]
    box_joint_name: str | None
    target_site: str | None
    default_seed: tuple[float, ...]
    default_max_velocity: tuple[float, ...]
    default_max_acceleration: tuple[float, ...]
    robot_model: RobotModel | None = None
    seed_source: str = "robot.seed"

    @property
    def mjcf_model(self) -> mjcf.RootElement:
        return self.arena.mjcf_model

    def compile(self) -> mjcf.Physics:
        """A Physics of the scene (checks the controlled joints' actuators)."""
        try:
            physics = mjcf.Physics.from_mjcf_model(self.mjcf_model)
        except Exception as exc:  # mujoco raises ValueError with the compiler's text
            raise ModelError(f"{self.spec.where()}: the scene does not compile: {exc}") from exc
        self.index(physics.model.ptr)
        return physics

    def index(self, model: mujoco.MjModel) -> SceneIndex:
        """Ids of the scene's parts in a compiled ``model``.

        Raises:
            ConfigError: A controlled joint is not a hinge/slide driven by
                exactly one torque motor with a ctrlrange (``robot.joints[i]``).
        """
        spec = self.spec
        joint_ids, qadr, dadr, act_ids, limits, cont = [], [], [], [], [], []
        for i, name in enumerate(self.joint_names):
            key = f"robot.joints[{i}]"
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise ConfigError(key, name, f"a joint of the model {rule('joint')}", spec.source)
            if model.jnt_type[jid] not in (
                int(mujoco.mjtJoint.mjJNT_HINGE),
                int(mujoco.mjtJoint.mjJNT_SLIDE),
            ):
                raise ConfigError(
                    key, _short(name), f"a hinge or slide joint {rule('joint')}", spec.source
                )
            aid = _torque_motor(model, jid, _short(name), key, spec)
            joint_ids.append(jid)
            qadr.append(model.jnt_qposadr[jid])
            dadr.append(model.jnt_dofadr[jid])
            act_ids.append(aid)
            limits.append(min(-model.actuator_ctrlrange[aid, 0], model.actuator_ctrlrange[aid, 1]))
            cont.append(
                model.jnt_type[jid] == int(mujoco.mjtJoint.mjJNT_HINGE)
                and not model.jnt_limited[jid]
            )
        fq, fd, fa = [], [], []
        for i, name in enumerate(self.finger_joint_names):
            jid = model.joint(name).id
            fq.append(model.jnt_qposadr[jid])
            fd.append(model.jnt_dofadr[jid])
            if spec.robot.kind == "jaco":
                fa.append(model.actuator(name).id)
            else:
                fa.append(_finger_servo(model, jid, _short(name), f"robot.fingers[{i}]", spec))
        tool = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, self.tool_site)
        if tool < 0:
            raise ConfigError(
                "robot.tool_site",
                _short(self.tool_site),
                f"a site of the model {rule('tool-site')}",
                spec.source,
            )
        if self.robot_model is not None:
            frame = model.body(f"{self.arm.mjcf_model.model}/").id
            check_same_in_scene(self.robot_model, model, frame, f"{spec.where()}: ")
        box_body = box_q = box_d = -1
        if self.box_joint_name is not None:
            bj = model.joint(self.box_joint_name).id
            box_body = int(model.jnt_bodyid[bj])
            box_q = int(model.jnt_qposadr[bj])
            box_d = int(model.jnt_dofadr[bj])
        target = -1 if self.target_site is None else model.site(self.target_site).id
        return SceneIndex(
            joint_ids=_ro(joint_ids),
            qpos_adr=_ro(qadr),
            dof_adr=_ro(dadr),
            actuator_ids=_ro(act_ids),
            torque_limits=_ro(limits, float),
            continuous=_ro(cont, bool),
            finger_qpos_adr=_ro(fq),
            finger_dof_adr=_ro(fd),
            finger_actuator_ids=_ro(fa),
            tool_site=int(tool),
            box_body=box_body,
            box_qpos_adr=box_q,
            box_dof_adr=box_d,
            target_site=int(target),
        )


def _ro(values: list, dtype: type = int) -> np.ndarray:
    a = np.array(values, dtype=dtype)
    a.setflags(write=False)
    return a


def _short(name: str) -> str:
    return name.rsplit("/", 1)[-1]


def _torque_motor(model: mujoco.MjModel, jid: int, name: str, key: str, spec: TaskSpec) -> int:
    """The id of the one torque motor driving joint ``jid``, or ConfigError."""
    drivers = [
        a
        for a in range(model.nu)
        if model.actuator_trntype[a] == int(mujoco.mjtTrn.mjTRN_JOINT)
        and model.actuator_trnid[a, 0] == jid
    ]
    expected = (
        "a joint driven by one torque motor (<motor>, or <general> with fixed gain, "
        f"no bias, no dynamics) with a ctrlrange {rule('torque-motor')}"
    )
    if not drivers:
        raise ConfigError(key, name, f"{expected}; it has no actuator", spec.source)
    if len(drivers) > 1:
        raise ConfigError(key, name, f"{expected}; it has {len(drivers)} actuators", spec.source)
    a = drivers[0]
    is_motor = (
        model.actuator_gaintype[a] == int(mujoco.mjtGain.mjGAIN_FIXED)
        and model.actuator_biastype[a] == int(mujoco.mjtBias.mjBIAS_NONE)
        and model.actuator_dyntype[a] == int(mujoco.mjtDyn.mjDYN_NONE)
    )
    aname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, a) or str(a)
    if not is_motor:
        kind = _actuator_kind(model, a)
        raise ConfigError(
            key,
            name,
            f"{expected}; its actuator {_short(aname)!r} is a {kind}, not a torque motor",
            spec.source,
        )
    lo, hi = model.actuator_ctrlrange[a]
    if not model.actuator_ctrllimited[a] or not (lo < 0 < hi):
        raise ConfigError(
            key,
            name,
            f"{expected}; its motor {_short(aname)!r} has no ctrlrange around 0",
            spec.source,
        )
    if model.actuator_gear[a, 0] != 1.0:  # the loader rewrites motors on controlled joints
        raise ConfigError(
            key, name, f"a motor of gear 1 {rule('gear')}; its motor has gear ≠ 1", spec.source
        )
    return a


def _finger_servo(model: mujoco.MjModel, jid: int, name: str, key: str, spec: TaskSpec) -> int:
    """The id of the one position servo driving finger joint ``jid``, or ConfigError."""
    drivers = [
        a
        for a in range(model.nu)
        if model.actuator_trntype[a] == int(mujoco.mjtTrn.mjTRN_JOINT)
        and model.actuator_trnid[a, 0] == jid
    ]
    expected = f"a finger joint driven by one position servo {rule('finger-servo')}"
    if len(drivers) != 1:
        raise ConfigError(key, name, f"{expected}; it has {len(drivers)} actuators", spec.source)
    a = drivers[0]
    if _actuator_kind(model, a) != "position servo":
        raise ConfigError(
            key, name, f"{expected}; its actuator is a {_actuator_kind(model, a)}", spec.source
        )
    g = spec.gripper
    assert g is not None
    lo, hi = model.actuator_ctrlrange[a]
    for what in ("open", "closed"):
        v = getattr(g, what)
        if model.actuator_ctrllimited[a] and not lo <= v <= hi:
            raise ConfigError(
                f"gripper.{what}",
                v,
                f"a target in the ctrlrange [{lo:g}, {hi:g}] of finger {name!r}'s servo "
                f"{rule('finger-servo')}",
                spec.source,
            )
    return a


def _actuator_kind(model: mujoco.MjModel, a: int) -> str:
    bias = model.actuator_biastype[a]
    if bias == int(mujoco.mjtBias.mjBIAS_AFFINE):
        prm = model.actuator_biasprm[a]
        if prm[1] != 0:
            return "position servo"
        if prm[2] != 0:
            return "velocity servo"
    if model.actuator_dyntype[a] != int(mujoco.mjtDyn.mjDYN_NONE):
        return "actuator with activation dynamics"
    return "non-motor actuator"


# -- building -----------------------------------------------------------------
def build_scene(spec: TaskSpec) -> Scene:
    """The task's MJCF: arena, robot, box and place target (not yet compiled).

    Raises:
        ConfigError: The robot's model file cannot be parsed or lacks a named
            joint or site (the message names ``robot.model`` / ``robot.joints[i]``).
    """
    arena = composer.Arena(xml_path=str(ARENA_XML))
    arena.mjcf_model.option.timestep = spec.physics_step
    robot = spec.robot
    hand = None
    fingers: tuple[str, ...] = ()
    if robot.kind == "jaco":
        arm = TorqueJacoArm()
        assert spec.gripper is not None
        hand = ServoJacoHand(kp=spec.gripper.kp, force=spec.gripper.force)
        arm.attach(hand)
        frame = arena.attach(arm)
        joints = tuple(j.full_identifier for j in arm.joints)
        tool = hand.pinch_site.full_identifier
        if robot.tool_site:
            site = hand.mjcf_model.find("site", robot.tool_site)
            if site is None:
                valid = ", ".join(s.name for s in hand.mjcf_model.find_all("site") if s.name)
                raise ConfigError(
                    "robot.tool_site",
                    robot.tool_site,
                    f"a site of the Jaco hand: {valid}",
                    spec.source,
                )
            tool = site.full_identifier
        fingers = tuple(j.full_identifier for j in hand.joints)
        seed, seed_source = JACO_HOME, "the Jaco's home posture"
        robot_model = None
        vmax = tuple(
            float(_jaco_arm._LARGE_JOINT_MAX_VELOCITY)
            if j.name in _JACO_LARGE
            else float(_jaco_arm._SMALL_JOINT_MAX_VELOCITY)
            for j in arm.joints
        )
        amax = (JACO_MAX_ACCELERATION,) * len(joints)
    else:
        robot_model = load_robot_model(
            robot.model, robot.joints, assets=robot.assets or None, source=spec.source
        )
        robot_model.root.model = re.sub(r"[^A-Za-z0-9_]", "_", Path(robot.model).stem)
        arm = composer.ModelWrapperEntity(robot_model.root)
        frame = arena.attach(arm)
        for obj in robot_model.objects:  # the file's free bodies, free in the arena
            arena.add_free_entity(composer.ModelWrapperEntity(obj)).pos = robot.base
        joints = _find_joints(arm, robot.joints, "robot.joints", spec)
        fingers = _find_joints(arm, robot.fingers, "robot.fingers", spec)
        site = arm.mjcf_model.find("site", robot.tool_site)
        if site is None:
            valid = ", ".join(s.name for s in arm.mjcf_model.find_all("site") if s.name)
            raise ConfigError(
                "robot.tool_site",
                robot.tool_site,
                f"a site of {robot.model}: {valid} {rule('tool-site')}",
                spec.source,
            )
        tool = site.full_identifier
        seed, seed_source = _default_seed(robot_model, robot.joints)
        vmax = (2.0,) * len(joints)
        amax = (8.0,) * len(joints)
    frame.pos = robot.base

    box = None
    box_joint = None
    target = None
    if spec.payload is not None:
        box = _make_box(spec)
        arena.add_free_entity(box)
        box_joint = f"{box.mjcf_model.model}/"
        if spec.place is not None:
            target = _add_target(arena, spec)
    _add_cameras(arena, spec)
    return Scene(
        spec=spec,
        arena=arena,
        arm=arm,
        hand=hand,
        box=box,
        joint_names=joints,
        tool_site=tool,
        finger_joint_names=fingers,
        box_joint_name=box_joint,
        target_site=target,
        default_seed=tuple(seed),
        default_max_velocity=vmax,
        default_max_acceleration=amax,
        robot_model=robot_model,
        seed_source=seed_source,
    )


def _find_joints(
    arm: composer.Entity, names: tuple[str, ...], key: str, spec: TaskSpec
) -> tuple[str, ...]:
    out = []
    for i, name in enumerate(names):
        el = arm.mjcf_model.find("joint", name)
        if el is None:
            valid = ", ".join(j.name for j in arm.mjcf_model.find_all("joint") if j.name)
            raise ConfigError(
                f"{key}[{i}]",
                name,
                f"a joint of {spec.robot.model}: {valid} {rule('joint')}",
                spec.source,
            )
        out.append(el.full_identifier)
    return tuple(out)


def _default_seed(robot: RobotModel, joints: tuple[str, ...]) -> tuple[tuple[float, ...], str]:
    """The model's keyframe ``home`` (else its first) at the joints, else the range centres."""
    m = robot.alone
    ids = [m.joint(name).id for name in joints]
    if robot.home is not None:
        return tuple(robot.home[name] for name in joints), f"keyframe {robot.home_key!r}"
    centre = [float(m.jnt_range[j].mean()) if m.jnt_limited[j] else 0.0 for j in ids]
    return tuple(centre), "the centre of every joint range"


def _make_box(spec: TaskSpec) -> composer.Entity:
    payload = spec.payload
    assert payload is not None
    root = mjcf.from_path(str(BOX_XML))
    geom = root.find("geom", "box")
    half = payload.size / 2
    geom.size = (half, half, half)
    geom.mass = payload.mass
    geom.friction = (payload.friction, 0.005, 0.0001)
    return composer.ModelWrapperEntity(root)


def _add_target(arena: composer.Arena, spec: TaskSpec) -> str:
    assert spec.payload is not None and spec.place is not None
    x, y = spec.place.position
    half = spec.payload.size / 2
    pad = half + 0.006
    arena.mjcf_model.worldbody.add(
        "geom",
        name="place_target",
        type="box",
        size=(pad, pad, 0.0008),
        pos=(x, y, 0.0008),
        material="target",
        contype=0,
        conaffinity=0,
        group=1,
    )
    site = arena.mjcf_model.worldbody.add(
        "site", name="place_target", pos=(x, y, half), size=(0.004,), rgba=(0, 1, 0, 0), group=4
    )
    return site.full_identifier


def _add_cameras(arena: composer.Arena, spec: TaskSpec) -> None:
    """Two fixed cameras: ``overview`` (the workspace) and ``closeup`` (the pick position).

    Framed like MuJoCo's free camera: a look-at point, a distance (m), an
    azimuth and an elevation (degrees).
    """
    base = np.asarray(spec.robot.base, float)
    if spec.payload is not None:
        pick = np.array([*spec.payload.position, spec.payload.size / 2])
        centre = (
            pick if spec.place is None else (pick + np.array([*spec.place.position, pick[2]])) / 2
        )
        middle = (base + centre) / 2
        _orbit_camera(arena, "overview", middle + np.array([0.0, 0.02, 0.2]), 1.2, -55.0, -22.0)
        _orbit_camera(arena, "closeup", pick + np.array([0.0, 0.0, 0.06]), 0.38, -35.0, -10.0)
    else:  # a planar arm in the x-z plane: look along +y, x to the right
        _orbit_camera(arena, "overview", base + np.array([0.3, 0.0, 0.55]), 1.7, 90.0, -5.0)
        _orbit_camera(arena, "closeup", base + np.array([0.3, 0.0, 0.55]), 1.1, 90.0, -5.0)


def _orbit_camera(
    arena: composer.Arena,
    name: str,
    lookat: np.ndarray,
    distance: float,
    azimuth: float,
    elevation: float,
) -> None:
    az, el = np.radians(azimuth), np.radians(elevation)
    forward = np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    pos = np.asarray(lookat, float) - distance * forward
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    arena.mjcf_model.worldbody.add(
        "camera", name=name, pos=tuple(pos), xyaxes=(*right, *up), fovy=45
    )
