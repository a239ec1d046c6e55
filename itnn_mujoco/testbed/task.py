"""Declarative pick-and-place tasks: one TOML file, one validated :class:`TaskSpec`.

A task file names the robot, the control period τ and the physics step, the
payload and its pick and place positions, the tool waypoints with their
durations, holds and gripper states, and the ``[controller]`` settings
(:class:`~itnn_mujoco.core.config.ControllerConfig`). Every key is checked: a bad
one raises :class:`~itnn_mujoco.errors.ConfigError` naming the file, the
dotted key, the value and what was expected::

    tasks/mine.toml: tau = 0.015: expected a multiple of physics_step = 0.002 s

The shipped tasks live in the package (``itnn_mujoco/testbed/tasks``, also reachable
as ``tasks/`` at the top of the repository); a user adds one by writing a file
and passing its path, or its bare name if it sits beside the shipped ones.
Units: metres, seconds, radians, except ``yaw`` (degrees, easier to write).

Size: the task schema (about 660 lines): every table of a task file with
its documented fields and checks, in one place so docs/tasks.md is generated
from one module's specs.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import re
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.schema import check, doc, from_mapping, to_mapping
from itnn_mujoco.testbed.disturbance import DisturbanceSpec

__all__ = [
    "DEFAULT_TASK",
    "MODELS_DIR",
    "TASKS_DIR",
    "GripperSpec",
    "PayloadSpec",
    "PlaceSpec",
    "RobotSpec",
    "TaskSpec",
    "WaypointSpec",
    "default_task_path",
    "load_task",
    "resolve_assets",
    "resolve_model",
    "shipped_tasks",
    "task_from_mapping",
]

PACKAGE_DIR = Path(__file__).resolve().parent
MODELS_DIR = PACKAGE_DIR / "models"
"""The MJCF the project owns: arena, box, two-link arm."""
TASKS_DIR = PACKAGE_DIR / "tasks"
"""The shipped task files."""
DEFAULT_TASK = "jaco_pick_place"
"""Name of the default task (the Jaco pick-and-place)."""

_TIME_TOL = 1e-9
JACO_ARM_JOINTS = 6
"""Controlled joints of the Jaco (its arm; the fingers follow their servos)."""


def _is_multiple(value: float, step: float) -> bool:
    ratio = value / step
    return abs(ratio - round(ratio)) < 1e-6 * max(1.0, ratio) and round(ratio) >= 1


@dataclasses.dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """The robot: which arm, which of its joints are controlled, where it stands."""

    kind: Literal["jaco", "mjcf"] = doc(
        "jaco",
        "jaco: dm-control's Kinova Jaco arm and 3-finger hand, torque motors on the "
        "6 arm joints; mjcf: an arm from a model file (torque motors on `joints`, "
        "docs/robots.md)",
    )
    model: str = doc(
        "",
        "mjcf: the model file, relative to the task file's folder or a file name in "
        "itnn_mujoco/testbed/models",
    )
    assets: str = doc(
        "",
        "mjcf: the folder the model's <include> files and meshdir/texturedir are relative "
        "to, instead of the model file's own; `package:NAME/sub/folder` is a folder inside "
        "an installed Python package (found without importing it)",
    )
    joints: tuple[str, ...] = doc((), "mjcf: the controlled joints, in order (jaco: fixed)")
    fingers: tuple[str, ...] = doc(
        (),
        "mjcf: the gripper's finger joints, each driven by a position servo of the model "
        "(they follow the [gripper] open/closed targets); empty: no gripper",
    )
    tool_site: str = doc(
        "",
        "the site the waypoints place; jaco: a site of the hand, default pinchsite (between the "
        "fingertips)",
    )
    base: tuple[float, float, float] = doc((0.0, 0.0, 0.0), "m: where the robot's base stands")
    seed: tuple[float, ...] = doc(
        (),
        "rad: posture the inverse kinematics of the first waypoint starts from (chooses "
        "elbow and wrist branches; a redundant arm's posture task pulls towards it); empty: "
        "jaco: its home posture; mjcf: the model's keyframe `home` (else its first "
        "keyframe), else the centre of every joint range (0 for an unlimited joint)",
    )
    max_velocity: tuple[float, ...] = doc(
        (),
        "rad/s: joint speed limits for planning, one value or one per joint; empty: the "
        "robot's own (jaco: datasheet 36°/s large joints, 48°/s small)",
    )
    max_acceleration: tuple[float, ...] = doc(
        (), "rad/s²: joint acceleration limits for planning; empty: the robot's own"
    )
    orientation: Literal["down", "free"] = doc(
        "down",
        "down: the tool site's +z axis points straight down (world −z), its x axis along "
        "world +y turned by the waypoint's yaw about the vertical; free: position only",
    )

    def __post_init__(self) -> None:
        if self.kind == "mjcf":
            check(bool(self.model), "model", self.model, "a model file for kind = 'mjcf'")
            check(
                not set(self.fingers) & set(self.joints),
                "fingers",
                self.fingers,
                "finger joints that are not among the controlled `joints`",
            )
            check(bool(self.joints), "joints", self.joints, "the controlled joints' names")
            check(bool(self.tool_site), "tool_site", self.tool_site, "a site name")
        else:
            check(not self.model, "model", self.model, "no model for kind = 'jaco' (built in)")
            check(not self.joints, "joints", self.joints, "no joints for kind = 'jaco' (fixed)")
            check(not self.assets, "assets", self.assets, "no assets for kind = 'jaco'")
            check(not self.fingers, "fingers", self.fingers, "no fingers for kind = 'jaco' (fixed)")
        check(
            len(set(self.joints)) == len(self.joints),
            "joints",
            self.joints,
            "distinct joint names",
        )
        for key in ("max_velocity", "max_acceleration"):
            v = getattr(self, key)
            check(all(x > 0 for x in v), key, v, "positive numbers")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PayloadSpec:
    """The box the hand picks up: a cube resting on the floor at the pick position."""

    size: float = doc(0.04, "m: edge length of the cube")
    mass: float = doc(0.3, "kg")
    friction: float = doc(1.0, "sliding friction coefficient of the box's surface")
    position: tuple[float, float] = doc(
        text="m: pick position, the box centre's (x, y) on the floor"
    )

    def __post_init__(self) -> None:
        check(0.01 <= self.size <= 0.08, "size", self.size, "a cube edge in [0.01, 0.08] m")
        check(0 < self.mass <= 2.0, "mass", self.mass, "a mass in (0, 2] kg")
        check(0 < self.friction <= 3.0, "friction", self.friction, "a number in (0, 3]")


@dataclasses.dataclass(frozen=True, kw_only=True)
class PlaceSpec:
    """Where the box should end: the place target (drawn, never touched)."""

    position: tuple[float, float] = doc(
        text="m: the (x, y) where the box centre should come to rest"
    )
    tolerance: float = doc(0.005, "m: the box counts as placed within this distance")

    def __post_init__(self) -> None:
        check(self.tolerance > 0, "tolerance", self.tolerance, "a positive distance")


@dataclasses.dataclass(frozen=True, kw_only=True)
class GripperSpec:
    """The finger servos' targets: what open and closed mean.

    jaco: targets of the hand's 3 finger servos (rad, defaults 0.6 and 1.2),
    whose gain and force limit are set here. mjcf: targets of the model's own
    finger servos (their units: m for a slide, rad for a hinge; required), whose
    gain and force range are the model's (``kp``/``force`` are refused).
    """

    open: float | None = doc(
        None, "finger target when open (pre-shape around the box); jaco default 0.6 rad"
    )
    closed: float | None = doc(
        None,
        "finger target when closed (beyond contact: the servo squeezes); jaco default 1.2 rad",
    )
    ramp: float = doc(0.4, "s: time the target takes to move between open and closed")
    kp: float | None = doc(None, "jaco: N·m/rad, position gain of each finger servo (default 10)")
    force: float | None = doc(
        None, "jaco: N·m, force limit of each finger servo (default 1, the stock hand's)"
    )

    def __post_init__(self) -> None:
        for key in ("open", "closed"):
            v = getattr(self, key)
            check(v is None or math.isfinite(v), key, v, "a finite finger target")
        check(self.ramp > 0, "ramp", self.ramp, "a positive duration")
        check(self.kp is None or self.kp > 0, "kp", self.kp, "a positive gain")
        check(self.force is None or self.force > 0, "force", self.force, "a positive torque")

    def for_jaco(self) -> GripperSpec:
        """The settings with the Jaco hand's defaults filled in (checked against its range)."""
        g = dataclasses.replace(
            self,
            open=0.6 if self.open is None else self.open,
            closed=1.2 if self.closed is None else self.closed,
            kp=10.0 if self.kp is None else self.kp,
            force=1.0 if self.force is None else self.force,
        )
        for key in ("open", "closed"):
            v = getattr(g, key)
            check(0.15 <= v <= 1.35, key, v, "a finger angle in [0.15, 1.35] rad")
        return g


@dataclasses.dataclass(frozen=True, kw_only=True)
class WaypointSpec:
    """A tool pose to pass through, stopping there (quintic segments)."""

    name: str = doc("", "a label for messages and logs (default: waypoint i)")
    at: Literal["world", "pick", "place"] = doc(
        "world",
        "frame of `offset`: world (absolute), pick (box centre at the pick position) or "
        "place (box centre at the place target)",
    )
    offset: tuple[float, float, float] = doc(text="m: the tool position, relative to `at`")
    yaw: float = doc(0.0, "deg: rotation of the downward tool about the vertical")
    duration: float | None = doc(
        None,
        "s: time of the move from the previous waypoint (rounded up to a multiple of tau); "
        "absent: the shortest the joint speed and acceleration limits allow",
    )
    hold: float = doc(0.0, "s: rest at this waypoint after arriving")
    gripper: Literal["open", "closed"] | None = doc(
        None, "gripper state reached during the hold (absent: unchanged)"
    )

    def __post_init__(self) -> None:
        if self.duration is not None:
            check(self.duration > 0, "duration", self.duration, "a positive duration (s)")
        check(self.hold >= 0, "hold", self.hold, "a duration ≥ 0 (s)")


@dataclasses.dataclass(frozen=True, kw_only=True)
class TaskSpec:
    """A pick-and-place task, as read from a task file.

    ``source`` is the file it came from (``None`` when built in code): messages
    name it and model paths resolve relative to it.
    """

    tau: float = doc(text="s: control period τ (the controller's sample time)")
    physics_step: float = doc(0.002, "s: MuJoCo time step h; τ/h substeps per control step")
    name: str = doc("", "task name (default: the file name without .toml)")
    description: str = doc("", "one line for listings")
    robot: RobotSpec = doc(default_factory=RobotSpec, text="the robot")
    payload: PayloadSpec | None = doc(None, "the box and its pick position (absent: no box)")
    place: PlaceSpec | None = doc(None, "the place target (needs a payload)")
    gripper: GripperSpec | None = doc(
        None, "finger servo targets (jaco: absent means its defaults; mjcf: needs robot.fingers)"
    )
    waypoints: tuple[WaypointSpec, ...] = doc(text="tool waypoints, the first is the start")
    controller: ControllerConfig = doc(default_factory=ControllerConfig, text="controller settings")
    disturbances: DisturbanceSpec = doc(
        default_factory=DisturbanceSpec, text="robustness studies (all off by default)"
    )
    source: Path | None = dataclasses.field(default=None, init=False, compare=False)

    def __post_init__(self) -> None:
        check(self.tau > 0, "tau", self.tau, "a positive period (s)")
        check(self.physics_step > 0, "physics_step", self.physics_step, "a positive step (s)")
        check(
            _is_multiple(self.tau, self.physics_step),
            "tau",
            self.tau,
            f"a multiple of physics_step = {self.physics_step:g} s",
        )
        check(len(self.waypoints) >= 2, "waypoints", len(self.waypoints), "at least 2 waypoints")
        first = self.waypoints[0]
        check(
            first.duration is None,
            "waypoints[0].duration",
            first.duration,
            "no duration: the first waypoint is the start",
        )
        if self.robot.kind == "jaco":
            g = self.gripper if self.gripper is not None else GripperSpec()
            try:
                object.__setattr__(self, "gripper", g.for_jaco())
            except ConfigError as exc:
                raise ConfigError(f"gripper.{exc.key}", exc.value, exc.expected) from None
        elif self.robot.fingers:
            g = self.gripper
            check(g is not None, "gripper", None, "a [gripper] table: robot.fingers are set")
            assert g is not None
            for key in ("open", "closed"):
                check(
                    getattr(g, key) is not None,
                    f"gripper.{key}",
                    None,
                    "a finger target (the model's units) for robot.fingers",
                )
            for key in ("kp", "force"):
                check(
                    getattr(g, key) is None,
                    f"gripper.{key}",
                    getattr(g, key),
                    "no value for an mjcf robot: its finger servos' gain and force range "
                    "are the model's",
                )
        else:
            check(self.gripper is None, "gripper", "table", "no gripper: the robot has no hand")
        if self.place is not None:
            check(self.payload is not None, "place", "table", "a [payload] table as well")
        state = "open"
        for i, wp in enumerate(self.waypoints):
            if wp.at == "pick":
                check(
                    self.payload is not None,
                    f"waypoints[{i}].at",
                    wp.at,
                    "'world' or 'place': there is no [payload] table with the pick position",
                )
            if wp.at == "place":
                check(
                    self.place is not None,
                    f"waypoints[{i}].at",
                    wp.at,
                    "'world' or 'pick': there is no [place] table",
                )
            if wp.gripper is not None:
                check(
                    self.gripper is not None,
                    f"waypoints[{i}].gripper",
                    wp.gripper,
                    "no gripper state: the robot has no hand",
                )
                if wp.gripper != state and i > 0:
                    assert self.gripper is not None
                    check(
                        wp.hold >= self.gripper.ramp - _TIME_TOL,
                        f"waypoints[{i}].hold",
                        wp.hold,
                        f"a hold ≥ gripper.ramp = {self.gripper.ramp:g} s where the gripper "
                        "changes",
                    )
                state = wp.gripper
        gain = self.controller.gain
        check(
            all(abs(self.tau * g) < 1 for g in gain),
            "controller.gain",
            list(gain),
            f"|tau K| < 1: gains below 1/tau = {1 / self.tau:g} in magnitude",
        )
        self._check_disturbances()

    def _check_disturbances(self) -> None:
        d = self.disturbances
        n = self.n_joints
        for key, v in (
            ("sensor.q_std", d.sensor.q_std),
            ("sensor.qd_std", d.sensor.qd_std),
            ("torque.std", d.torque.std),
            ("initial.std", d.initial.std),
            ("initial.offset", d.initial.offset),
        ):
            check(
                len(v) in (1, n),
                f"disturbances.{key}",
                list(v),
                f"one value or {n} (one per controlled joint)",
            )
        nyquist = 0.5 / self.tau
        check(
            d.torque.cutoff < nyquist,
            "disturbances.torque.cutoff",
            d.torque.cutoff,
            f"a frequency below 1/(2 tau) = {nyquist:g} Hz",
        )
        if d.payload.active:
            check(
                self.payload is not None,
                "disturbances.payload",
                "table",
                "a [payload] table as well (there is no box to change)",
            )

    # -- derived -----------------------------------------------------------
    @property
    def substeps(self) -> int:
        """Physics steps per control step, τ/h."""
        return round(self.tau / self.physics_step)

    @property
    def n_joints(self) -> int:
        """Number of controlled joints (jaco: its 6 arm joints)."""
        return JACO_ARM_JOINTS if self.robot.kind == "jaco" else len(self.robot.joints)

    @property
    def label(self) -> str:
        """The task's name, or the file's stem."""
        if self.name:
            return self.name
        return self.source.stem if self.source is not None else "task"

    def payload_mass(self, iteration: int | None) -> float | None:
        """The box's mass in [kg] for training trial ``iteration`` (None: an evaluation
        trial): ``payload.mass`` under the schedule of ``disturbances.payload``
        (:meth:`~.disturbance.PayloadChangeSpec.mass_at`); None for a task without a box."""
        if self.payload is None:
            return None
        return self.disturbances.payload.mass_at(self.payload.mass, iteration)

    def waypoint_name(self, i: int) -> str:
        """Label of waypoint ``i``: its name, or ``waypoint i``."""
        return self.waypoints[i].name or f"waypoint {i}"

    def waypoint_key(self, i: int) -> str:
        """The dotted key of waypoint ``i`` in the task file (for messages)."""
        wp = self.waypoints[i]
        return f"waypoints[{i}]" + (f" ({wp.name})" if wp.name else "")

    def where(self) -> str:
        """The source file for messages (``<code>`` when built in code)."""
        return str(self.source) if self.source is not None else "<code>"

    def to_mapping(self) -> dict[str, Any]:
        """The task as a plain TOML-friendly dict (``None`` entries dropped).

        The ``controller`` table holds only the values that differ from
        ControllerConfig's defaults, as a task file would: so an override
        ``controller.scheme = "paper"`` turns off the departures it does not name.
        """
        out = _drop_none(to_mapping(self))
        out["controller"] = self.controller.to_mapping(minimal=True)
        return out

    def replace(self, **changes: Any) -> TaskSpec:
        """A copy with some fields changed, validated again (keeps ``source``)."""
        new = dataclasses.replace(self, **changes)
        object.__setattr__(new, "source", self.source)
        return new


def _drop_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _drop_none(v) for k, v in value.items() if v is not None and k != "source"}
    if isinstance(value, list):
        return [_drop_none(v) for v in value]
    return value


# -- files ------------------------------------------------------------------
def shipped_tasks() -> dict[str, Path]:
    """The task files that ship with the package, by name."""
    return {p.stem: p for p in sorted(TASKS_DIR.glob("*.toml"))}


def default_task_path() -> Path:
    """The default task file (the Jaco pick-and-place), found from any working directory."""
    return TASKS_DIR / f"{DEFAULT_TASK}.toml"


def _expand(path: str | Path, key: str, source: Path | None = None) -> Path:
    """``Path(path).expanduser()``; an unknown ``~user`` is a ConfigError, not a RuntimeError."""
    try:
        return Path(path).expanduser()
    except RuntimeError:
        raise ConfigError(key, str(path), "a path (the ~user in it is unknown)", source) from None


def _is_file(p: Path) -> bool:
    """``p.is_file()``, False for a path the OS refuses (too long, NUL byte)."""
    try:
        return p.is_file()
    except (OSError, ValueError):
        return False


def _is_dir(p: Path) -> bool:
    try:
        return p.is_dir()
    except (OSError, ValueError):
        return False


def _find_task_file(path: str | Path) -> Path:
    p = _expand(path, "task")
    if _is_file(p):
        return p
    shipped = shipped_tasks()
    if p.suffix == "" and len(p.parts) == 1 and p.name in shipped:
        return shipped[p.name]
    if _is_dir(p):
        raise ConfigError("task", str(path), "a task file (TOML), not a folder")
    raise ConfigError(
        "task",
        str(path),
        "an existing task file or the name of a shipped task: " + ", ".join(shipped),
    )


def resolve_model(model: str, source: Path | None) -> Path:
    """Find a model file: absolute, relative to the task file's folder, or a shipped model.

    Raises:
        ConfigError: ``robot.model`` names no existing file.
    """
    p = _expand(model, "robot.model", source)
    candidates = [p] if p.is_absolute() else []
    if not p.is_absolute():
        if source is not None:
            candidates.append(source.parent / p)
        candidates.append(MODELS_DIR / p)
    for c in candidates:
        if _is_file(c):
            return c.resolve()
    looked = ", ".join(str(c) for c in candidates)
    shipped = ", ".join(sorted(m.name for m in MODELS_DIR.glob("*.xml")))
    raise ConfigError(
        "robot.model",
        model,
        f"an existing MJCF file (looked for {looked}; shipped models: {shipped})",
        source if source is not None else None,
    )


PACKAGE_PREFIX = "package:"


def resolve_assets(assets: str, source: Path | None) -> Path:
    """The folder ``robot.assets`` names: ``package:NAME/sub/folder`` or a path.

    A package folder is found with ``importlib.util.find_spec`` (the package is
    not imported); a relative path is relative to the task file's folder.

    Raises:
        ConfigError: The package is not installed or the folder does not exist.
    """
    if assets.startswith(PACKAGE_PREFIX):
        name, _, sub = assets[len(PACKAGE_PREFIX) :].partition("/")
        try:
            found = importlib.util.find_spec(name) if name else None
        except (ImportError, ValueError):
            found = None
        if found is None or not found.submodule_search_locations:
            raise ConfigError(
                "robot.assets",
                assets,
                f"a folder of an installed Python package (is {name!r} installed? "
                "pip install -e . installs the one the shipped tasks use)",
                source,
            )
        folder = Path(next(iter(found.submodule_search_locations))) / sub
    else:
        folder = _expand(assets, "robot.assets", source)
        if not folder.is_absolute() and source is not None:
            folder = source.parent / folder
    if not _is_dir(folder):
        raise ConfigError("robot.assets", assets, f"an existing folder (no {folder})", source)
    return folder.resolve()


def load_task(path: str | Path | None = None) -> TaskSpec:
    """Read and validate a task file.

    Args:
        path: A task file, or the bare name of a shipped task (``"two_link"``);
            ``None``: the default task.

    Returns:
        The validated task, its ``source`` set and ``robot.model`` (for an
        ``mjcf`` robot) resolved to an absolute path.

    Raises:
        ConfigError: A missing or unreadable file, a TOML syntax error (the
            message names the file, the line and what is wrong there), or a
            bad key (the message names the file, the key, the value and what
            was expected).
    """
    file = default_task_path() if path is None else _find_task_file(path)
    try:
        raw = file.read_bytes()
    except OSError as exc:
        raise ConfigError("<file>", str(file), f"a readable file ({exc.strerror})", file) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw[: exc.start].count(b"\n") + 1
        raise ConfigError(
            f"line {line}", _line(raw.decode("utf-8", "replace"), line), "UTF-8 text", file
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise _toml_error(exc, text, file) from None
    task = task_from_mapping(data, source=file)
    table = data.get("controller", {})
    task.controller.refuse_inert_probe_settings(table, source=file)
    return task


_TOML_WHERE = re.compile(
    r"^(?P<reason>.*) \(at (?:line (?P<line>\d+), column (?P<col>\d+)|(?P<end>end of document))\)$"
)


def _line(text: str, line: int) -> str:
    lines = text.splitlines()
    return lines[line - 1] if 0 < line <= len(lines) else ""


def _toml_error(exc: tomllib.TOMLDecodeError, text: str, file: Path) -> ConfigError:
    """A TOML syntax error as ``file: line L = '<the line>': expected valid TOML (...)``."""
    m = _TOML_WHERE.match(str(exc))
    if m is None:
        return ConfigError("<file>", str(file), f"valid TOML ({exc})", file)
    reason = m["reason"][:1].lower() + m["reason"][1:]
    if m["end"]:
        line = max(1, len(text.splitlines()))
        return ConfigError(
            f"line {line}", _line(text, line), f"valid TOML ({reason} at the end of the file)", file
        )
    line = int(m["line"])
    return ConfigError(
        f"line {line}", _line(text, line), f"valid TOML ({reason} at column {m['col']})", file
    )


def task_from_mapping(data: Mapping[str, Any], *, source: str | Path | None = None) -> TaskSpec:
    """Build a :class:`TaskSpec` from a mapping (a parsed task file).

    ``source`` names the file in messages and anchors relative model paths.
    """
    src = Path(source) if source is not None else None
    if not isinstance(data, Mapping):
        raise ConfigError("<top>", data, "a table", src)
    data = dict(data)
    controller = data.pop("controller", {})
    if not isinstance(controller, dict):
        raise ConfigError("controller", controller, "a table", src)
    data["controller"] = ControllerConfig.from_mapping(controller, source=src)
    spec = from_mapping(TaskSpec, data, source=src)
    object.__setattr__(spec, "source", src)
    if spec.robot.kind == "mjcf":
        model = resolve_model(spec.robot.model, src)
        assets = str(resolve_assets(spec.robot.assets, src)) if spec.robot.assets else ""
        robot = dataclasses.replace(spec.robot, model=str(model), assets=assets)
        object.__setattr__(spec, "robot", robot)
    if not spec.name and src is not None:
        object.__setattr__(spec, "name", src.stem)
    return spec


def ceil_to_step(duration: float, tau: float) -> int:
    """Number of control steps covering ``duration`` (rounded up, with a tolerance)."""
    return math.ceil(duration / tau - 1e-6)
