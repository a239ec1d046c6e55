"""A user's MJCF arm, compiled with its own meaning and made ready for the arena.

The arena (``models/arena.xml``) has its own ``<compiler>``, ``<option>`` and
``<visual>``; attaching a model file's XML to it as is would reinterpret the
model (MJCF angles default to degrees, the arena's are radians) or clash
(``ValueError: Conflicting values for attribute 'shadowsize'``). So a robot
model is loaded in three steps (docs/robots.md lists every rule by name):

1. MuJoCo parses and compiles the file **alone** (``mujoco.MjSpec.from_file``):
   its own ``<compiler>`` (angle unit, eulerseq, autolimits, meshdir,
   texturedir, assetdir, inertia settings), its ``<include>`` files, class
   defaults and assets apply exactly as in ``mujoco.MjModel.from_xml_path``.
   That compiled model is the reference (rule ``compiles-alone``).
2. MuJoCo's own writer (``MjSpec.to_xml`` after compiling) turns the model
   into one canonical file in radians with its asset folders made absolute;
   dm-control parses that into an entity. (A file already in the arena's
   conventions — radians, eulerseq xyz, autolimits, its own folder for assets
   — is read by dm-control as written, keeping its exact numbers.) Motors with gear g on controlled
   joints become gear 1 with ctrlrange (and forcerange) × g: the same joint
   torques, the action in N·m (rule ``gear``). What would clash with the
   arena is dropped, for a stated reason: ``<visual>`` (the scene's rendering
   is the arena's), ``<option>`` (the task sets the physics: its
   ``physics_step``, the arena's elliptic cones and noslip), ``<keyframe>``
   (the initial state is the trajectory's start; a keyframe ``home`` seeds
   the inverse kinematics) and ``<size nkey>``. Class defaults stay the
   robot's own (dm-control scopes them to the attached model).
3. After the scene compiles, every robot joint's type, axis, range and
   limitedness and every robot body's pose, mass and inertia are checked
   against the reference (rule ``same-in-scene``), so a unit or convention
   the loader does not know stops with an error instead of a silently
   different arm.
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import mujoco
import numpy as np
from dm_control import mjcf

from itnn_mujoco.errors import ConfigError, ModelError

__all__ = ["RULES", "RobotModel", "check_same_in_scene", "load_robot_model"]

RULES = {
    "compiles-alone": "the model file compiles alone with MuJoCo (its own <compiler>)",
    "joint": "every robot.joints entry names a hinge or slide joint of the model",
    "torque-motor": "each controlled joint is driven by exactly one torque motor (<motor>, or "
    "<general> with fixed gain, no bias, no dynamics) with a ctrlrange around 0",
    "gear": "a motor with gear g becomes gear 1 with ctrlrange × g: the torque limit is "
    "|g| × ctrlrange",
    "tool-site": "robot.tool_site names a site of the model",
    "finger-servo": "each robot.fingers entry names a joint driven by one position servo, and "
    "gripper.open/closed lie in its ctrlrange",
    "seed": "robot.seed (or the default seed) has one value per controlled joint, inside its range",
    "same-in-scene": "inside the scene the robot's joints and bodies compile as they do alone",
}
"""Every check the loader makes, by name (the name appears in its error, docs/robots.md)."""

# Attribute values the arena's <compiler> gives every body: differences up to
# these are the arena's bounds, not a reinterpretation.
_BOUNDMASS = 1e-5
_BOUNDINERTIA = 1e-11
_POSE_TOL = 1e-6  # MuJoCo's XML writer keeps ~7 significant digits of a quaternion


def rule(name: str) -> str:
    """The suffix every loader error carries: ``(rule `name`, docs/robots.md)``."""
    assert name in RULES
    return f"(rule `{name}`, docs/robots.md)"


@dataclasses.dataclass(frozen=True, eq=False)
class RobotModel:
    """A robot model ready to attach, and its reference compiled alone.

    Attributes:
        path: The model file.
        root: The dm-control MJCF of the robot (radians, clashing parts dropped).
        alone: The model file compiled alone by MuJoCo (the reference).
        home: Joint positions by joint name of its keyframe ``home`` (else the
            first keyframe), ``None`` without keyframes.
        dropped: What was dropped from the file and why (one line each).
        objects: The file's top-level free bodies, each a model of its own.
        home_key: The name of the keyframe ``home`` came from.
    """

    path: Path
    root: mjcf.RootElement
    alone: mujoco.MjModel
    home: np.ndarray | None
    dropped: tuple[str, ...]
    objects: tuple[mjcf.RootElement, ...] = ()
    home_key: str = ""


def _rewrite_dirs(text: str, base: Path) -> str:
    """``<include file>`` and the asset folders, made absolute from ``base``."""

    def absolute(m: re.Match) -> str:
        value = m.group(3)
        if os.path.isabs(value):
            return m.group(0)
        return f"{m.group(1)}{m.group(2)}{os.path.normpath(base / value)}{m.group(2)}"

    text = re.sub(r"(<include\s+file\s*=\s*)([\"'])(.*?)\2", absolute, text)
    return re.sub(r"(\b(?:meshdir|texturedir|assetdir)\s*=\s*)([\"'])(.*?)\2", absolute, text)


def _compile_alone(path: Path, assets: Path | None, source: Path | None) -> mujoco.MjSpec:
    try:
        if assets is None or assets == path.parent:
            spec = mujoco.MjSpec.from_file(str(path))
            base = path.parent
        else:
            spec = mujoco.MjSpec.from_string(_rewrite_dirs(path.read_text(), assets))
            base = assets
    except (ValueError, OSError) as exc:  # the XML parser
        text = " ".join(str(exc).split())
        raise ConfigError(
            "robot.model",
            str(path),
            f"a valid MJCF file ({text}) {rule('compiles-alone')}",
            source,
        ) from None
    try:
        spec.compile()
    except ValueError as exc:  # the compiler: "Error: mesh 'x' not found in geom 0"
        text = "; ".join(
            line.removeprefix("Error: ") for line in str(exc).splitlines() if line.strip()
        )
        raise ModelError(
            f"{source or '<code>'}: robot.model = {str(path)!r}: the model does not compile: "
            f"{text} {rule('compiles-alone')}"
        ) from None
    for attr in ("meshdir", "texturedir"):
        value = getattr(spec, attr) or getattr(spec.compiler, attr, "") or ""
        if value and not os.path.isabs(value):
            setattr(spec, attr, os.path.normpath(base / value))
        elif not value:
            setattr(spec, attr, str(base))
    return spec


def _motor_like(act: mujoco.MjsActuator) -> bool:
    return (
        act.gaintype == mujoco.mjtGain.mjGAIN_FIXED
        and act.biastype == mujoco.mjtBias.mjBIAS_NONE
        and act.dyntype == mujoco.mjtDyn.mjDYN_NONE
    )


def _unit_gear(spec: mujoco.MjSpec, alone: mujoco.MjModel, joints: tuple[str, ...]) -> list[str]:
    """Motors with gear g ≠ 1 on the controlled joints: gear 1, ctrlrange and forcerange × g."""
    notes = []
    controlled = set(joints)
    for a, act in enumerate(spec.actuators):
        if alone.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or not _motor_like(act):
            continue
        jname = mujoco.mj_id2name(alone, mujoco.mjtObj.mjOBJ_JOINT, alone.actuator_trnid[a, 0])
        g = float(alone.actuator_gear[a, 0])
        if jname not in controlled or g == 1.0:
            continue
        lo, hi = sorted(g * alone.actuator_ctrlrange[a])
        act.gear = [1.0, 0, 0, 0, 0, 0]
        act.ctrlrange = [lo, hi]
        act.ctrllimited = (
            mujoco.mjtLimited.mjLIMITED_TRUE
            if alone.actuator_ctrllimited[a]
            else mujoco.mjtLimited.mjLIMITED_FALSE
        )
        if alone.actuator_forcelimited[a]:
            act.forcerange = sorted(g * alone.actuator_forcerange[a])
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        notes.append(f"motor {act.name or a} on {jname}: gear {g:g} → 1, ctrlrange × {g:g}")
    return notes


def _exact(root: mjcf.RootElement, alone: mujoco.MjModel) -> None:
    """Body poses and inertias, joint axes and ranges at full precision from the reference.

    MuJoCo's XML writer keeps 6-7 significant digits (a range of ±160° became
    ±2.79253 rad, 3 µrad off); the compiled model has them exactly. Bodies
    are numbered depth-first in document order, as ``find_all`` lists them;
    a body's joints follow in order. Explicit inertials carry what the file's
    inertia settings (inertiafromgeom, settotalmass, boundmass, mesh
    inertia) computed, so the arena's <compiler> cannot change them.
    """
    bodies = root.worldbody.find_all("body")
    if len(bodies) != alone.nbody - 1:
        return  # left to rule same-in-scene
    for b, body in enumerate(bodies, start=1):
        for attr in ("euler", "axisangle", "xyaxes", "zaxis"):
            if getattr(body, attr, None) is not None:
                setattr(body, attr, None)
        body.pos = alone.body_pos[b].copy()
        body.quat = alone.body_quat[b].copy()
        if alone.body_mass[b] > 0:  # the inertia the file's own compiler settings gave
            values = {
                "pos": alone.body_ipos[b].copy(),
                "quat": alone.body_iquat[b].copy(),
                "mass": float(alone.body_mass[b]),
                "diaginertia": alone.body_inertia[b].copy(),
            }
            if body.inertial is None:
                body.add("inertial", **values)
            else:
                body.inertial.fullinertia = None
                body.inertial.set_attributes(**values)
        joints = [j for j in body.all_children() if j.tag in ("joint", "freejoint")]
        if len(joints) != alone.body_jntnum[b]:
            continue
        for k, joint in enumerate(joints):
            j = int(alone.body_jntadr[b]) + k
            if joint.tag == "freejoint":
                continue
            joint.axis = alone.jnt_axis[j].copy()
            if alone.jnt_limited[j]:
                joint.range = alone.jnt_range[j].copy()


def _home(alone: mujoco.MjModel) -> dict[str, float] | None:
    """Hinge and slide positions by name in keyframe ``home`` (else the first)."""
    if alone.nkey == 0:
        return None
    k = max(mujoco.mj_name2id(alone, mujoco.mjtObj.mjOBJ_KEY, "home"), 0)
    return {
        alone.joint(j).name: float(alone.key_qpos[k, alone.jnt_qposadr[j]])
        for j in range(alone.njnt)
        if int(alone.jnt_type[j]) in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
        and alone.joint(j).name
    }


def _clear(element: mjcf.Element) -> None:
    """Unset every attribute of ``element`` and its children (singletons cannot be removed)."""
    for child in element.all_children():
        _clear(child)
    attrs = {name: None for name in element.get_attributes()}
    if attrs:
        element.set_attributes(**attrs)


_AS_WRITTEN_COMPILER = {"angle", "eulerseq", "autolimits", "meshdir", "texturedir", "assetdir"}
"""<compiler> attributes a file read as written may set (checked against the arena's)."""


def _as_written(spec: mujoco.MjSpec, path: Path, assets: str | Path | None) -> bool:
    """Whether dm-control may read the file as written: the arena's conventions already.

    Radians, eulerseq xyz, autolimits on (the arena's <compiler>), asset
    folders relative to the file itself. Such a file keeps its exact numbers
    (MuJoCo's writer keeps ~7 digits); any other goes through the canonical form.
    """
    c = spec.compiler
    return (
        not c.degree
        and "".join(c.eulerseq).lower() == "xyz"
        and bool(c.autolimits)
        and (assets is None or Path(assets).resolve() == path.parent.resolve())
    )


def load_robot_model(
    path: str | Path,
    joints: tuple[str, ...],
    *,
    assets: str | Path | None = None,
    source: Path | None = None,
) -> RobotModel:
    """Compile the model alone, then give its canonical radian MJCF for the arena.

    Args:
        path: The model file.
        joints: The controlled joints (their motors get gear 1, rule ``gear``).
        assets: The folder its includes and asset folders are relative to
            (default: the file's folder).
        source: The task file, for messages.

    Raises:
        ConfigError: The model does not compile alone (rule ``compiles-alone``).
    """
    path = Path(path)
    spec = _compile_alone(path, Path(assets) if assets else None, source)
    alone = alone0 = spec.compile()
    home = _home(alone)
    dropped = []
    objects = _split_free_objects(spec, source, path)
    if objects:
        alone = spec.compile()  # the reference: the file alone, its free objects set apart
        dropped.append(
            f"{len(objects)} free object(s) at the top level: moved into the arena as free "
            "entities (a <freejoint> must stay at the top level)"
        )
    gear_notes = _unit_gear(spec, alone, joints)
    if gear_notes:
        spec.compile()
    root = None
    if _as_written(spec, path, assets) and not gear_notes and not objects:
        try:
            root = mjcf.from_path(str(path))
        except Exception:  # dm-control reads some files differently: use the canonical form
            root = None
        if root is not None and set(root.compiler.get_attributes()) - _AS_WRITTEN_COMPILER:
            root = None  # inertia or bound settings of its own: the canonical form
    try:
        if root is None:
            root = mjcf.from_xml_string(spec.to_xml(), model_dir=str(path.parent))
            _exact(root, alone)
    except Exception as exc:  # dm-control's parser: ValueError, KeyError, ...
        raise ModelError(
            f"{source or '<code>'}: robot.model = {str(path)!r}: dm-control cannot parse "
            f"MuJoCo's canonical form of the model ({exc}) {rule('compiles-alone')}"
        ) from None
    for name, reason in (
        ("visual", "the scene is drawn with the arena's <visual>"),
        ("option", "the task sets the physics (physics_step, the arena's cones and noslip)"),
    ):
        element = getattr(root, name)
        if element.get_attributes() or element.all_children():
            if any(c.get_attributes() for c in element.all_children()) or (
                element.get_attributes()
            ):
                dropped.append(f"<{name}>: {reason}")
            _clear(element)
    keys = root.find_all("key")
    if keys:
        for key in keys:
            key.remove()
        dropped.append(
            "<keyframe>: the initial state is the trajectory's start (keyframe "
            "`home`, else the first, seeds the inverse kinematics)"
        )
    if root.size.nkey is not None:
        root.size.nkey = None
    # Radians as MuJoCo's writer emitted them and as the arena's; asset files are
    # read at parse time; inertias are explicit in the canonical form: what is
    # left of the file's <compiler> would only clash with the arena's.
    for attr in set(root.compiler.get_attributes()) - {"meshdir", "texturedir", "assetdir"}:
        setattr(root.compiler, attr, None)
    return RobotModel(
        path=path,
        root=root,
        alone=alone,
        home=home,
        dropped=tuple(dropped + gear_notes),
        objects=tuple(objects),
        home_key=_home_key(alone0),
    )


def _home_key(alone: mujoco.MjModel) -> str:
    if alone.nkey == 0:
        return ""
    k = max(mujoco.mj_name2id(alone, mujoco.mjtObj.mjOBJ_KEY, "home"), 0)
    return alone.key(k).name or f"keyframe {k}"


def _split_free_objects(
    spec: mujoco.MjSpec, source: Path | None, path: Path
) -> list[mjcf.RootElement]:
    """Top-level bodies with a free joint, each as its own model (removed from ``spec``).

    Attached inside the robot's frame a free joint would no longer be at the
    top level; each object becomes an MJCF of its own (the file's assets and
    classes, no actuators, sensors, tendons, equalities or keyframes), its
    free joint left to the arena's ``add_free_entity``.
    """
    top = list(spec.worldbody.bodies)
    free = [
        i for i, b in enumerate(top) if any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in b.joints)
    ]
    out = []
    for i in free:
        obj = spec.copy()
        bodies = list(obj.worldbody.bodies)
        for k, b in enumerate(bodies):
            if k != i:
                obj.delete(b)
        for group in ("actuators", "sensors", "tendons", "equalities", "keys", "excludes", "pairs"):
            for el in list(getattr(obj, group)):
                obj.delete(el)
        for j in list(bodies[i].joints):
            if j.type == mujoco.mjtJoint.mjJNT_FREE:
                obj.delete(j)
        try:
            obj.compile()
            root = mjcf.from_xml_string(obj.to_xml(), model_dir=str(path.parent))
        except Exception as exc:
            raise ModelError(
                f"{source or '<code>'}: robot.model = {str(path)!r}: its free body "
                f"{top[i].name or i!r} does not compile on its own ({exc}) "
                f"{rule('compiles-alone')}"
            ) from None
        _clear(root.visual)
        _clear(root.option)
        root.compiler.angle = None
        root.model = f"{re.sub(r'[^A-Za-z0-9_]', '_', path.stem)}_{top[i].name or f'object{i}'}"
        out.append(root)
    for i in reversed(free):
        spec.delete(top[i])
    return out


def check_same_in_scene(
    robot: RobotModel, model: mujoco.MjModel, frame_body: int, where: str
) -> None:
    """Rule ``same-in-scene``: the robot's joints and bodies in ``model`` match ``robot.alone``.

    ``frame_body`` is the scene body the robot's world body became (its
    attachment frame); the robot's bodies follow it in depth-first order, as
    they do alone after the world body.

    Raises:
        ModelError: A joint's type, axis, range or limitedness, or a body's
            pose, mass or inertia differs (names the first difference).
    """
    ref = robot.alone
    nb = ref.nbody - 1
    ids = np.arange(frame_body + 1, frame_body + 1 + nb)
    alone_ids = np.arange(1, ref.nbody)

    def fail(what: str) -> None:
        raise ModelError(
            f"{where}robot.model = {str(robot.path)!r}: {what} inside the scene than alone "
            f"with MuJoCo: a convention of the file the loader does not carry over "
            f"{rule('same-in-scene')}"
        )

    if ids[-1] >= model.nbody or not np.all(
        np.isin(model.body_parentid[ids], np.r_[frame_body, ids])
    ):
        fail("its bodies are attached differently")
    for b_scene, b_alone in zip(ids, alone_ids, strict=True):
        name = ref.body(int(b_alone)).name or f"body {b_alone}"
        if not np.allclose(model.body_pos[b_scene], ref.body_pos[b_alone], atol=_POSE_TOL):
            fail(f"body {name!r} sits at {model.body_pos[b_scene]} m, not {ref.body_pos[b_alone]}")
        qs, qa = model.body_quat[b_scene], ref.body_quat[b_alone]
        if min(np.abs(qs - qa).max(), np.abs(qs + qa).max()) > _POSE_TOL:
            fail(f"body {name!r} has orientation {qs}, not {qa}")
        if abs(model.body_mass[b_scene] - ref.body_mass[b_alone]) > max(
            _BOUNDMASS, 1e-9 * ref.body_mass[b_alone]
        ):
            fail(
                f"body {name!r} weighs {model.body_mass[b_scene]:g} kg, "
                f"not {ref.body_mass[b_alone]:g}"
            )
        if not np.allclose(
            model.body_inertia[b_scene], ref.body_inertia[b_alone], rtol=1e-6, atol=_BOUNDINERTIA
        ):
            fail(f"body {name!r} has another inertia")
    for j in range(ref.njnt):
        b = int(ref.jnt_bodyid[j])
        js = int(model.body_jntadr[ids[b - 1]]) + (j - int(ref.body_jntadr[b]))
        name = ref.joint(j).name or f"joint {j}"
        if model.jnt_type[js] != ref.jnt_type[j]:
            fail(f"joint {name!r} has another type")
        if model.jnt_limited[js] != ref.jnt_limited[j]:
            fail(f"joint {name!r} is {'' if model.jnt_limited[js] else 'not '}limited")
        if not np.allclose(model.jnt_range[js], ref.jnt_range[j], atol=1e-9, rtol=1e-9):
            fail(f"joint {name!r} has range {model.jnt_range[js]}, not {ref.jnt_range[j]}")
        if not np.allclose(model.jnt_axis[js], ref.jnt_axis[j], atol=_POSE_TOL):
            fail(f"joint {name!r} has axis {model.jnt_axis[js]}, not {ref.jnt_axis[j]}")
