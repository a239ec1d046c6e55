"""Joint trajectories from Cartesian waypoints: mink IK, then quintic time-scaling.

Planning, for a task's waypoints w_0 … w_M:

1. Inverse kinematics (mink, QP solver daqp) of each waypoint's tool pose —
   position, and for ``orientation = "down"`` the tool's z axis pointing down,
   rotated by ``yaw`` about the vertical — starting from the previous
   solution (the first from the robot's seed posture), within the joint
   ranges and with each IK iteration's step capped by the joint speed limits.
   Fingers and the box are frozen. Continuous joints are unwrapped: each
   solution is the 2π-equivalent nearest to the previous one.
2. Between consecutive solutions q_{i−1}, q_i a quintic segment with zero
   velocity and acceleration at both ends,

       q(t) = q_{i−1} + Δq p(t/T),   p(s) = 10 s³ − 15 s⁴ + 6 s⁵,

   whose peaks 1.875 |Δq|/T and 5.7735 |Δq|/T² stay within the joint speed
   and acceleration limits: T ≥ max_j max(1.875 |Δq_j| / v_j, √(5.7735 |Δq_j| / a_j)).
   A waypoint's ``duration`` (or that minimum if absent) is rounded up to a
   multiple of τ; a ``hold`` rests there. The interpolation is in joint space:
   between waypoints the tool leaves the straight line (by 2.6 mm over the
   10 cm descents of the default task, 25 mm on its 30 cm carry); add
   waypoints where a straighter path matters.
3. Samples at t_k = k τ, k = 0 … N, with analytic q̇_d, q̈_d, and the gripper
   command g_k ∈ [0, 1] (0 open, 1 closed), moving with the same quintic
   profile over ``gripper.ramp`` from the arrival at a waypoint that changes it.

Size: one planner (about 540 lines): IK seeds, the posture task for
redundant arms, closing loops and the timing law share one solver state.
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import mink
import mujoco
import numpy as np

from itnn_mujoco.errors import ConfigError, PlanningError
from itnn_mujoco.testbed.robot_model import rule
from itnn_mujoco.testbed.scene import Scene, SceneIndex, build_scene
from itnn_mujoco.testbed.task import TaskSpec, ceil_to_step

__all__ = [
    "DOWN_QUATERNION",
    "Segment",
    "Trajectory",
    "plan_trajectory",
    "quintic",
    "solve_waypoints",
    "tool_targets",
]

DOWN_QUATERNION = np.array([0.0, 0.70710678118654757, 0.70710678118654757, 0.0])
"""Orientation (w, x, y, z) of a tool site pointing straight down (dm-control's)."""

_V_PEAK = 1.875  # max p'(s)
_A_PEAK = 10.0 / math.sqrt(3.0)  # max |p''(s)| = 5.7735


def quintic(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """p(s) = 10s³ − 15s⁴ + 6s⁵ and its first two derivatives, s ∈ [0, 1]."""
    s = np.asarray(s, float)
    p = np.clip(s**3 * (10.0 + s * (-15.0 + 6.0 * s)), 0.0, 1.0)  # rounding near s = 1
    dp = 30.0 * s**2 * (1.0 - s) ** 2
    ddp = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return p, dp, ddp


class Segment(NamedTuple):
    """Timing of one waypoint in control steps.

    The move towards the waypoint runs over samples ``start … arrive`` and
    the hold over ``arrive … end``; the next segment starts at ``end``.
    """

    name: str
    start: int
    arrive: int
    end: int


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """Desired joint motion sampled at the control period τ (arrays read-only).

    Attributes:
        t: (N+1,) s, sample times k τ.
        q: (N+1, n) rad, desired joint positions q_d.
        qd: (N+1, n) rad/s, q̇_d.
        qdd: (N+1, n) rad/s², q̈_d.
        gripper: (N+1,) gripper command in [0, 1]: 0 open, 1 closed.
        tool: (N+1, 3) m, tool-site position along q_d (forward kinematics).
        tau: s, control period.
        joint_names: The n controlled joints (full names in the compiled model).
        segments: Timing of every waypoint.
        waypoints: (M+1, n) rad, the IK solution of every waypoint.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    gripper: np.ndarray
    tool: np.ndarray
    tau: float
    joint_names: tuple[str, ...]
    segments: tuple[Segment, ...]
    waypoints: np.ndarray

    def __post_init__(self) -> None:
        n1 = len(self.t)
        for name in ("t", "q", "qd", "qdd", "gripper", "tool", "waypoints"):
            a = np.array(getattr(self, name), dtype=float)
            if name != "waypoints" and a.shape[0] != n1:
                raise ValueError(f"Trajectory.{name}: expected {n1} samples, got {a.shape[0]}")
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        n = len(self.joint_names)
        for name in ("q", "qd", "qdd"):
            if getattr(self, name).shape != (n1, n):
                raise ValueError(f"Trajectory.{name}: expected shape {(n1, n)}")

    @property
    def N(self) -> int:
        """Number of control steps (samples 0 … N)."""
        return len(self.t) - 1

    @property
    def n(self) -> int:
        """Number of controlled joints."""
        return len(self.joint_names)

    @property
    def duration(self) -> float:
        """s, N τ."""
        return self.N * self.tau

    def output(self, Lambda: np.ndarray | float) -> np.ndarray:
        """z_d = q̇_d + Λ q_d, shape (N+1, n) (ALGORITHM.md §1)."""
        lam = np.broadcast_to(np.asarray(Lambda, float), (self.n,))
        return self.qd + self.q * lam

    def segment_at(self, k: int) -> Segment:
        """The segment sample ``k`` belongs to."""
        for seg in self.segments:
            if k < seg.end:
                return seg
        return self.segments[-1]

    def event(self, name: str) -> Segment:
        """The segment of the waypoint called ``name``."""
        for seg in self.segments:
            if seg.name == name:
                return seg
        valid = ", ".join(s.name for s in self.segments)
        raise KeyError(f"no waypoint {name!r}: one of {valid}")


# -- targets and IK -----------------------------------------------------------
def tool_targets(spec: TaskSpec) -> tuple[np.ndarray, np.ndarray]:
    """World tool positions (M+1, 3) and orientations (M+1, 4) of the waypoints."""
    pos, quat = [], []
    for wp in spec.waypoints:
        origin = np.zeros(3)
        if wp.at == "pick":
            assert spec.payload is not None
            origin = np.array([*spec.payload.position, spec.payload.size / 2])
        elif wp.at == "place":
            assert spec.payload is not None and spec.place is not None
            origin = np.array([*spec.place.position, spec.payload.size / 2])
        pos.append(origin + np.asarray(wp.offset, float))
        yaw = math.radians(wp.yaw)
        qz = np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])
        q = np.zeros(4)
        mujoco.mju_mulQuat(q, qz, DOWN_QUATERNION)
        quat.append(q)
    return np.array(pos), np.array(quat)


def _seed(scene: Scene, model: mujoco.MjModel, index: SceneIndex) -> tuple[np.ndarray, str]:
    """The IK seed (n,) and where it comes from; rule ``seed``: one value per joint, in range."""
    spec = scene.spec
    given = bool(spec.robot.seed)
    seed = np.asarray(spec.robot.seed if given else scene.default_seed, float)
    source = "robot.seed" if given else scene.seed_source
    if seed.shape != (index.n,):
        raise ConfigError(
            "robot.seed",
            spec.robot.seed,
            f"{index.n} joint angles (rad) {rule('seed')}",
            spec.source,
        )
    for j, jid in enumerate(index.joint_ids):
        lo, hi = model.jnt_range[jid]
        if model.jnt_limited[jid] and not lo <= seed[j] <= hi:
            raise ConfigError(
                "robot.seed",
                list(seed) if given else f"{source}: {list(np.round(seed, 4))}",
                f"joint {model.joint(int(jid)).name.rsplit('/', 1)[-1]!r} within its range "
                f"[{lo:.4g}, {hi:.4g}] (it is {seed[j]:.4g}) {rule('seed')}",
                spec.source,
            )
    return seed, source


def _initial_qpos(scene: Scene, model: mujoco.MjModel, index: SceneIndex) -> np.ndarray:
    spec = scene.spec
    q = model.qpos0.copy()
    seed, _ = _seed(scene, model, index)
    q[index.qpos_adr] = seed
    if spec.gripper is not None:
        q[index.finger_qpos_adr] = spec.gripper.open
    if index.box_qpos_adr >= 0:
        assert spec.payload is not None
        a = index.box_qpos_adr
        q[a : a + 3] = (*spec.payload.position, spec.payload.size / 2)
        q[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
    return q


def _limits(values: tuple[float, ...], default: tuple[float, ...], key: str, spec: TaskSpec):
    v = values or default
    n = len(default)
    if len(v) == 1:
        return np.full(n, float(v[0]))
    if len(v) != n:
        raise ConfigError(key, values, f"1 or {n} values", spec.source)
    return np.asarray(v, float)


def solve_waypoints(
    scene: Scene,
    model: mujoco.MjModel,
    *,
    max_iterations: int = 400,
    position_tolerance: float = 1e-6,
    orientation_tolerance: float = 1e-5,
) -> np.ndarray:
    """Joint solutions (M+1, n) of the waypoints (step 1 of the module docstring).

    Raises:
        ConfigError: A waypoint is unreachable (key ``waypoints[i].offset``).
    """
    spec = scene.spec
    index = scene.index(model)
    n = index.n
    vmax = _limits(spec.robot.max_velocity, scene.default_max_velocity, "robot.max_velocity", spec)
    conf = mink.Configuration(model)
    conf.update(_initial_qpos(scene, model, index))
    free = sorted(set(range(model.nv)) - set(index.dof_adr.tolist()))
    down = spec.robot.orientation == "down"
    frame = mink.FrameTask(
        scene.tool_site, "site", position_cost=1.0, orientation_cost=1.0 if down else 0.0
    )
    constraints = [mink.DofFreezingTask(model, free)] if free else []
    names = [model.joint(j).name for j in index.joint_ids]
    limits = [
        mink.ConfigurationLimit(model, gain=0.5),
        mink.VelocityLimit(model, dict(zip(names, vmax, strict=True))),
    ]
    dt = 0.1  # s of "IK time": each iteration moves a joint by at most vmax·dt
    positions, quats = tool_targets(spec)
    solutions = np.zeros((len(spec.waypoints), n))
    previous = conf.q[index.qpos_adr].copy()
    # A redundant arm (more joints than the pose has constraints) keeps a posture:
    # a light pull towards the seed in the QP, then a final polish without it so
    # the tool reaches the waypoint to the tolerance.
    redundant = n > (6 if down else 3)
    posture = None
    if redundant:
        posture = mink.PostureTask(model, cost=_POSTURE_COST)
        posture.set_target(conf.q.copy())
    for i, (p, quat) in enumerate(zip(positions, quats, strict=True)):
        # A redundant arm's solutions of a pose form a family the solve can drift
        # along (a 7-joint loop back to its first pose ended 0.18 rad away in
        # joint 1): a repeated pose reuses the earlier joints, so the motion
        # closes. A non-redundant arm's solution is isolated: solving again
        # lands on the same joints to the IK tolerance (Jaco: 9 µrad).
        same = [
            h
            for h in range(i)
            if redundant
            and np.array_equal(positions[h], p)
            and (not down or np.array_equal(quats[h], quat))
        ]
        if same:
            q = solutions[same[0]].copy()
        else:
            frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3(quat), p))
            ok, err = _solve(
                conf,
                frame,
                posture,
                dt,
                limits,
                constraints,
                down,
                max_iterations,
                position_tolerance,
                orientation_tolerance,
            )
            if not ok:
                raise _unreachable(scene, model, index, i, p, err, down, conf.q)
            q = conf.q[index.qpos_adr].copy()
            cont = index.continuous
            q[cont] -= 2 * np.pi * np.round((q[cont] - previous[cont]) / (2 * np.pi))
        full = conf.q.copy()
        full[index.qpos_adr] = q
        conf.update(full)
        solutions[i] = q
        previous = q
    return solutions


_POSTURE_COST = 1e-2
"""Weight of the posture task against the tool pose task (cost 1 per m and rad):
small, so it only chooses within the redundancy."""


def _solve(conf, frame, posture, dt, limits, constraints, down, iterations, ptol, otol):
    """Iterate mink's differential IK to the tolerance: (reached, last error (6,)).

    With a posture task: first pose and posture together until the steps
    stall (the posture settled within the redundancy, a small pose error
    left by its pull), then the pose alone to the tolerance.
    """
    err = np.full(6, np.inf)
    tasks = [frame] if posture is None else [frame, posture]
    for it in range(iterations):
        err = frame.compute_error(conf)
        ok = np.linalg.norm(err[:3]) < ptol and (not down or np.linalg.norm(err[3:]) < otol)
        if ok and len(tasks) == 1:
            return True, err
        if len(tasks) == 2 and it >= iterations // 2:
            tasks = [frame]
        try:
            v = mink.solve_ik(
                conf, tasks, dt, "daqp", damping=1e-5, limits=limits, constraints=constraints
            )
        except mink.NoSolutionFound:
            break
        if len(tasks) == 2 and np.abs(v).max() * dt < _POSTURE_SETTLED:
            tasks = [frame]
            continue
        conf.integrate_inplace(v, dt)
    return False, err


_POSTURE_SETTLED = 1e-6
"""rad: a posture-and-pose step smaller than this ends the posture phase."""


def _unreachable(
    scene: Scene,
    model: mujoco.MjModel,
    index: SceneIndex,
    i: int,
    p: np.ndarray,
    err: np.ndarray,
    down: bool,
    qfull: np.ndarray,
) -> ConfigError:
    spec = scene.spec
    pos_mm = 1e3 * float(np.linalg.norm(err[:3]))
    what = f"closest pose misses it by {pos_mm:.1f} mm"
    if down:
        what += f" and {math.degrees(float(np.linalg.norm(err[3:]))):.1f}°"
    at_limit = []
    for j, jid in enumerate(index.joint_ids):
        if not model.jnt_limited[jid]:
            continue
        lo, hi = model.jnt_range[jid]
        qj = qfull[index.qpos_adr[j]]
        side = "lower" if qj - lo < 1e-3 else "upper" if hi - qj < 1e-3 else None
        if side:
            at_limit.append(f"joint {_short(index, model, j)!r} at its {side} limit {qj:.3f} rad")
    if at_limit:
        what += "; stopped by " + ", ".join(at_limit)
    _, source = _seed(scene, model, index)
    wp = spec.waypoints[i]
    where = f" ({wp.name})" if wp.name else ""
    target = ", ".join(f"{x:.3f}" for x in p)
    start = "the previous waypoint's solution" if i > 0 else f"the seed ({source})"
    # the target is the waypoint's anchor (payload.position for at = "pick", place.position
    # for at = "place", the origin otherwise) plus its offset: blame the larger of the two
    # (the anchor measured from the robot's base at the origin); the message names both
    anchor = None
    if wp.at == "pick" and spec.payload is not None:
        anchor = ("payload.position", spec.payload.position)
    elif wp.at == "place" and spec.place is not None:
        anchor = ("place.position", spec.place.position)
    offset_key = f"waypoints[{i}].offset"
    key, value, parts = offset_key, list(wp.offset), ""
    if anchor is not None:
        a_key, a_val = anchor
        parts = f" = {a_key} {list(a_val)} + {offset_key} {list(wp.offset)} (+ half the box)"
        if np.linalg.norm(a_val) >= np.linalg.norm(wp.offset):
            key, value = a_key, list(a_val)
    return ConfigError(
        key,
        value,
        f"a tool pose the robot can reach within its joint ranges{where}: the target "
        f"[{target}] m{parts} is unreachable from {start} (the {what}); another "
        "robot.seed may choose a branch that reaches it",
        spec.source,
    )


# -- timing -------------------------------------------------------------------
def plan_trajectory(
    spec: TaskSpec,
    *,
    scene: Scene | None = None,
    model: mujoco.MjModel | None = None,
) -> Trajectory:
    """The task's desired trajectory (see the module docstring).

    Args:
        spec: The task.
        scene: Its scene (built from ``spec`` if ``None``).
        model: The compiled scene (compiled if ``None``).

    Raises:
        ConfigError: An unreachable waypoint (``waypoints[i].offset``) or a
            duration shorter than the joint limits allow (``waypoints[i].duration``).
    """
    if scene is None:
        scene = build_scene(spec)
    if model is None:
        model = scene.compile().model.ptr
    index = scene.index(model)
    sol = solve_waypoints(scene, model)
    tau = spec.tau
    vmax = _limits(spec.robot.max_velocity, scene.default_max_velocity, "robot.max_velocity", spec)
    amax = _limits(
        spec.robot.max_acceleration,
        scene.default_max_acceleration,
        "robot.max_acceleration",
        spec,
    )
    segments: list[Segment] = []
    moves: list[tuple[int, int, np.ndarray, np.ndarray]] = []  # (start, steps, q0, dq)
    k = 0
    for i, wp in enumerate(spec.waypoints):
        start = k
        if i > 0:
            dq = sol[i] - sol[i - 1]
            need = np.maximum(_V_PEAK * np.abs(dq) / vmax, np.sqrt(_A_PEAK * np.abs(dq) / amax))
            t_min = float(need.max())
            if wp.duration is not None and wp.duration < t_min - 1e-9:
                j = int(need.argmax())
                raise ConfigError(
                    f"waypoints[{i}].duration",
                    wp.duration,
                    f"at least {t_min:.3f} s: joint {_short(index, model, j)} moves "
                    f"{abs(dq[j]):.3f} rad within {vmax[j]:.3f} rad/s and {amax[j]:.3f} rad/s²",
                    spec.source,
                )
            steps = ceil_to_step(wp.duration if wp.duration is not None else t_min, tau)
            if steps == 0 and np.any(dq != 0):
                steps = 1
            moves.append((k, steps, sol[i - 1], dq))
            k += steps
        arrive = k
        k += ceil_to_step(wp.hold, tau)
        segments.append(Segment(spec.waypoint_name(i), start, arrive, k))
    N = k
    if N < 1:
        raise PlanningError(f"{spec.where()}: the trajectory has no duration")
    n = index.n
    q = np.repeat(sol[:1], N + 1, axis=0)
    qd = np.zeros((N + 1, n))
    qdd = np.zeros((N + 1, n))
    for start, steps, q0, dq in moves:
        if steps == 0:
            continue
        T = steps * tau
        s = np.arange(steps + 1) / steps
        p, dp, ddp = quintic(s)
        sl = slice(start, start + steps + 1)
        q[sl] = q0 + p[:, None] * dq
        qd[sl] = dp[:, None] * dq / T
        qdd[sl] = ddp[:, None] * dq / T**2
        q[start + steps :] = q0 + dq
    gripper = _gripper_schedule(spec, segments, N)
    tool = _forward_tool(model, scene, index, q)
    return Trajectory(
        t=np.arange(N + 1) * tau,
        q=q,
        qd=qd,
        qdd=qdd,
        gripper=gripper,
        tool=tool,
        tau=tau,
        joint_names=scene.joint_names,
        segments=tuple(segments),
        waypoints=sol,
    )


def _short(index: SceneIndex, model: mujoco.MjModel, j: int) -> str:
    return model.joint(int(index.joint_ids[j])).name.rsplit("/", 1)[-1]


def _gripper_schedule(spec: TaskSpec, segments: list[Segment], N: int) -> np.ndarray:
    g = np.zeros(N + 1)
    if spec.gripper is None:
        return g
    ramp = max(1, ceil_to_step(spec.gripper.ramp, spec.tau))
    state = 1.0 if spec.waypoints[0].gripper == "closed" else 0.0
    g[:] = state
    for wp, seg in zip(spec.waypoints[1:], segments[1:], strict=True):
        if wp.gripper is None:
            continue
        new = 1.0 if wp.gripper == "closed" else 0.0
        if new == state:
            continue
        s = np.clip((np.arange(N + 1) - seg.arrive) / ramp, 0.0, 1.0)
        p, _, _ = quintic(s)
        after = np.arange(N + 1) >= seg.arrive
        g[after] = state + (new - state) * p[after]
        state = new
    return g


def _forward_tool(
    model: mujoco.MjModel, scene: Scene, index: SceneIndex, q: np.ndarray
) -> np.ndarray:
    data = mujoco.MjData(model)
    tool = np.zeros((len(q), 3))
    for k, qk in enumerate(q):
        data.qpos[index.qpos_adr] = qk
        mujoco.mj_kinematics(model, data)
        tool[k] = data.site_xpos[index.tool_site]
    return tool
