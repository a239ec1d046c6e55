"""The testbed: a dm-control composer task and environment around a torque-driven arm.

:class:`PickPlaceTask` is a ``composer.Task``: control period τ, τ/h physics
substeps under a zero-order hold, the arm's joint torques (n,) as the action
(clipped to the motors' limits), the finger servos following the task's
gripper schedule by time index, and the identical reset iterative learning
needs. :class:`PickPlaceEnvironment` is the ``composer.Environment`` (it
passes dm_env's conformance suite) plus a fast path for a controller loop::

    env = PickPlaceEnvironment(load_task())
    traj = env.trajectory
    env.reset()
    for k in range(traj.N):
        q, qd = env.joint_state()               # (n,), (n,) copies
        u = controller(k, q, qd)                # N·m
        applied = env.step_torque(u)            # one control step, clipped torque
    env.box_to_target()                          # m

Both paths run the same physics, bit for bit: ``step_torque`` is what
``step`` does without observations, reward or Python hooks per substep.

Observations (dm_env path): ``joint_positions`` (n,), ``joint_velocities``
(n,), ``tool_pose`` (7: position m, quaternion w x y z), ``box_pose`` (7),
``time_index`` (1,) = k. Reward: −‖q_d(k) − q(k)‖ (rad), the tracking error
at the new instant. An episode ends after N control steps.

The environment is also a :class:`~itnn_mujoco.testbed.plant.Plant` for the
trial loop (``initial_state``, ``step_state``, ``new_trace``) and hands its
model to the controllers given one (:meth:`PickPlaceEnvironment.model_access`,
:mod:`.arm_model`). It applies the disturbances that change the simulation
(:meth:`~PickPlaceEnvironment.set_payload_mass`,
:meth:`~PickPlaceEnvironment.perturb_initial_state`). The modules it uses are
given its parts (model, data, addresses), never the environment, so none of
them imports this one.

Size: about 620 lines: the composer Task and the Environment are
one plant, its dm_env path and its fast path side by side.
"""

from __future__ import annotations

import collections

import dm_env
import mujoco
import numpy as np
from dm_control import composer
from dm_control.composer.observation import observable
from dm_env import specs

from itnn_mujoco.errors import ConfigError, ItnnError, ModelError, SimulationError
from itnn_mujoco.testbed import compiled as _compiled
from itnn_mujoco.testbed.arm_model import ArmModel
from itnn_mujoco.testbed.arm_trace import ArmTrace
from itnn_mujoco.testbed.physics_edits import offset_joint_positions, set_body_mass
from itnn_mujoco.testbed.scene import Scene, SceneIndex, build_scene
from itnn_mujoco.testbed.task import TaskSpec, load_task
from itnn_mujoco.testbed.trajectory import Trajectory, plan_trajectory

__all__ = ["PickPlaceEnvironment", "PickPlaceTask", "make_environment"]

_BAD_WARNINGS = (
    int(mujoco.mjtWarning.mjWARN_BADQPOS),
    int(mujoco.mjtWarning.mjWARN_BADQVEL),
    int(mujoco.mjtWarning.mjWARN_BADQACC),
    int(mujoco.mjtWarning.mjWARN_BADCTRL),
)


class PickPlaceTask(composer.Task):
    """A repeated pick-and-place along a planned trajectory (composer.Task).

    Args:
        spec: The task.
        scene: Its scene (built from ``spec`` if ``None``).
        trajectory: Its planned trajectory (planned after the first compile if
            ``None``; it must belong to this scene).
    """

    def __init__(
        self,
        spec: TaskSpec,
        *,
        scene: Scene | None = None,
        trajectory: Trajectory | None = None,
    ) -> None:
        self.spec = spec
        self.scene = scene if scene is not None else build_scene(spec)
        self.set_timesteps(control_timestep=spec.tau, physics_timestep=spec.physics_step)
        self.trajectory = trajectory
        self.index: SceneIndex | None = None
        self.k = 0
        self._model: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None
        self._applied: np.ndarray | None = None
        self._finger_targets: np.ndarray | None = None
        self._task_observables = self._make_observables()

    # -- composer.Task interface --------------------------------------------
    @property
    def root_entity(self) -> composer.Arena:
        return self.scene.arena

    @property
    def task_observables(self) -> collections.OrderedDict:
        return self._task_observables

    def after_compile(self, physics, random_state) -> None:
        del random_state
        model, data = physics.model.ptr, physics.data.ptr
        self._model, self._data = model, data
        self.index = self.scene.index(model)
        if self.trajectory is None:
            self.trajectory = plan_trajectory(self.spec, scene=self.scene, model=model)
        traj = self.trajectory
        if traj.joint_names != self.scene.joint_names:
            raise ValueError(
                f"trajectory of joints {traj.joint_names}: expected one planned for this "
                f"scene's {self.scene.joint_names}"
            )
        n = self.index.n
        self._applied = np.zeros(n)
        self._lo = -self.index.torque_limits
        self._hi = self.index.torque_limits.copy()
        g = self.spec.gripper
        if g is not None and len(self.index.finger_actuator_ids):
            targets = g.open + (g.closed - g.open) * traj.gripper
            self._finger_targets = np.repeat(
                targets[:, None], len(self.index.finger_actuator_ids), 1
            )
            self._finger_targets.setflags(write=False)
        else:
            self._finger_targets = None
        self._arm_ctrl = _slice_or_index(self.index.actuator_ids)
        self._qpos = _slice_or_index(self.index.qpos_adr)
        self._dof = _slice_or_index(self.index.dof_adr)
        if self._finger_targets is not None:
            self._finger_ctrl = _slice_or_index(self.index.finger_actuator_ids)
        # a held view of mjData.ctrl (its buffer never moves): each `data.ctrl` makes a
        # new array object
        self._ctrl = data.ctrl
        self._last_target = 0 if self._finger_targets is None else len(self._finger_targets) - 1
        # the compiled control write (or its numpy twin): ids as int64 arrays, an empty
        # target table without fingers
        self._write, _ = _compiled.bound()
        self._arm_ids = np.ascontiguousarray(self.index.actuator_ids, dtype=np.int64)
        self._finger_ids = np.ascontiguousarray(self.index.finger_actuator_ids, dtype=np.int64)
        if self._finger_targets is None:
            self._targets = np.zeros((1, 0))
            self._finger_ids = np.zeros(0, dtype=np.int64)
        else:
            self._targets = np.ascontiguousarray(self._finger_targets, dtype=float)

    def initialize_episode(self, physics, random_state) -> None:
        """The identical reset: the same state, warm start and controls every episode."""
        del random_state
        self.set_initial_state(physics.model.ptr, physics.data.ptr)

    def set_initial_state(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Write the episode's initial state into ``data`` (after mj_resetData).

        q = q_d(0), q̇ = 0, fingers at their first target, the box at rest on
        the floor at the pick position; every control, activation and the
        solver's warm start (qacc_warmstart) zeroed. Call mj_forward after.
        """
        index = self.index
        assert index is not None and self.trajectory is not None
        data.qpos[:] = model.qpos0
        data.qvel[:] = 0.0
        data.act[:] = 0.0
        data.ctrl[:] = 0.0
        data.qacc_warmstart[:] = 0.0
        data.qfrc_applied[:] = 0.0
        data.xfrc_applied[:] = 0.0
        data.qpos[index.qpos_adr] = self.trajectory.q[0]
        if self._finger_targets is not None:
            data.qpos[index.finger_qpos_adr] = self._finger_targets[0]
            data.ctrl[index.finger_actuator_ids] = self._finger_targets[0]
        if index.box_qpos_adr >= 0:
            payload = self.spec.payload
            assert payload is not None
            a = index.box_qpos_adr
            data.qpos[a : a + 3] = (*payload.position, payload.size / 2)
            data.qpos[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
        data.time = 0.0
        self.k = 0
        assert self._applied is not None
        self._applied[:] = 0.0

    def action_spec(self, physics) -> specs.BoundedArray:
        """The arm's joint torques (n,), N·m, within the motors' limits."""
        del physics
        index = self.index
        assert index is not None
        return specs.BoundedArray(
            shape=(index.n,),
            dtype=np.float64,
            minimum=-index.torque_limits,
            maximum=index.torque_limits,
            name="\t".join(self.scene.joint_names),
        )

    def before_step(self, physics, action, random_state) -> None:
        del physics, random_state
        self.apply_action(action)

    def after_step(self, physics, random_state) -> None:
        del physics, random_state
        self.k += 1

    def get_reward(self, physics) -> float:
        del physics
        assert self.trajectory is not None and self._data is not None
        k = min(self.k, self.trajectory.N)
        return -float(np.linalg.norm(self.trajectory.q[k] - self._data.qpos[self._qpos]))

    def should_terminate_episode(self, physics) -> bool:
        del physics
        assert self.trajectory is not None
        return self.k >= self.trajectory.N

    @property
    def finger_targets(self) -> np.ndarray | None:
        """(N+1, f) rad, the finger servos' target at every instant (None without a hand)."""
        return self._finger_targets

    # -- the action -----------------------------------------------------------
    def apply_action(self, action: np.ndarray) -> np.ndarray:
        """Clip the torques, write them and the finger targets of instant k into ctrl."""
        applied = self._applied
        assert applied is not None
        row = min(self.k, self._last_target) if self._finger_targets is not None else -1
        self._write(
            np.asarray(action, dtype=float),
            self._lo,
            self._hi,
            applied,
            self._ctrl,
            self._arm_ids,
            self._targets,
            row,
            self._finger_ids,
        )
        return applied

    # -- observables ------------------------------------------------------------
    def _make_observables(self) -> collections.OrderedDict:
        def joint_positions(physics):
            return physics.data.qpos[self._qpos].copy()

        def joint_velocities(physics):
            return physics.data.qvel[self._dof].copy()

        def tool_pose(physics):
            d = physics.data.ptr
            return _pose(d.site_xpos[self.index.tool_site], d.site_xmat[self.index.tool_site])

        def box_pose(physics):
            d = physics.data.ptr
            if self.index.box_qpos_adr < 0:
                return np.zeros(7)
            a = self.index.box_qpos_adr
            return d.qpos[a : a + 7].copy()

        def time_index(physics):
            del physics
            return np.array([self.k], dtype=np.int64)

        obs = collections.OrderedDict(
            joint_positions=observable.Generic(joint_positions),
            joint_velocities=observable.Generic(joint_velocities),
            tool_pose=observable.Generic(tool_pose),
            box_pose=observable.Generic(box_pose),
            time_index=observable.Generic(time_index),
        )
        for o in obs.values():
            o.enabled = True
        return obs


def _pose(pos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    out = np.empty(7)
    out[:3] = pos
    mujoco.mju_mat2Quat(out[3:], xmat)
    return out


def _slice_or_index(ids: np.ndarray) -> slice | np.ndarray:
    """A slice for contiguous ids (views, faster), the index array otherwise."""
    if len(ids) and np.array_equal(ids, np.arange(ids[0], ids[0] + len(ids))):
        return slice(int(ids[0]), int(ids[0]) + len(ids))
    return ids


def _compile_error(exc: ValueError) -> str | None:
    """The compiler's own line of a MuJoCo compile error, or None if ``exc`` is another error."""
    lines = str(exc).splitlines()
    if not any(line.startswith(("Error", "Compile error")) for line in lines):
        return None
    errors = [line for line in lines if line.startswith("Error")]
    return "; ".join(e.removeprefix("Error: ") for e in errors) or lines[0]


def _model_where(spec: TaskSpec) -> str:
    where = f"{spec.where()}: "
    if spec.robot.kind == "mjcf":
        where += f"robot.model = {spec.robot.model!r}: "
    return where


class PickPlaceEnvironment(composer.Environment):
    """The task's composer environment, with a fast path for controller loops.

    Episodes are bit-identical given the same torques: no recompilation
    between episodes, a fixed initial state, warm start and controls reset.

    Args:
        spec: The task, or a path / shipped name for :func:`~itnn_mujoco.testbed.task.load_task`.
        trajectory: A trajectory planned on this task's scene (planned if ``None``).
    """

    def __init__(self, spec: TaskSpec | str | None = None, *, trajectory: Trajectory | None = None):
        if not isinstance(spec, TaskSpec):
            spec = load_task(spec)
        task = PickPlaceTask(spec, trajectory=trajectory)
        try:
            super().__init__(
                task,
                recompile_mjcf_every_episode=False,
                fixed_initial_state=True,
                strip_singleton_obs_buffer_dim=True,
                raise_exception_on_physics_error=True,
            )
        except ItnnError:
            raise
        except ValueError as exc:  # MuJoCo's compiler: "Error: mesh 'x' not found in geom 1"
            error = _compile_error(exc)
            if error is None:
                raise
            raise ModelError(_model_where(spec) + f"the model does not compile: {error}") from exc
        # The constructor compiled and ran after_compile already: a second
        # compile at the first reset would only cost time.
        self._mjcf_never_compiled = False
        self._pp: PickPlaceTask = task
        self._bind()

    def _bind(self) -> None:
        task = self._pp
        assert task.index is not None
        self._m = self.physics.model.ptr
        self._d = self.physics.data.ptr
        self._nsub = task.physics_steps_per_control_step
        self._arm_model: ArmModel | None = None
        self._x_d: np.ndarray | None = None
        # held views of mjData.warning: 0.07 µs a read instead of 0.75 µs
        self._warnings = tuple(self._d.warning[i] for i in _BAD_WARNINGS)
        # the state x = (q, q̇) read from held views of qpos and qvel, compiled
        _, self._read = _compiled.bound()
        self._qpos_v, self._qvel_v = self._d.qpos, self._d.qvel
        self._qadr = np.ascontiguousarray(task.index.qpos_adr, dtype=np.int64)
        self._dadr = np.ascontiguousarray(task.index.dof_adr, dtype=np.int64)
        self._N = task.trajectory.N if task.trajectory is not None else 0

    # -- dm_env ---------------------------------------------------------------
    def reset(self) -> dm_env.TimeStep:
        """Start an episode from the identical initial state (FIRST TimeStep)."""
        return super().reset()

    def reset_physics(self) -> None:
        """The identical reset of :meth:`reset`, physics only: no observations, no TimeStep.

        The same calls on the same data as dm-control's reset (mj_resetData,
        mj_forward with actuation disabled, the task's initial state, mj_forward
        with actuation disabled), without the observation updater's Python
        (most of reset()'s cost). For loops that read the state themselves
        (:meth:`initial_state`, the trial loop's reset); call :meth:`reset`
        before using the dm_env interface again.
        """
        m, d = self._m, self._d
        flags = m.opt.disableflags
        off = flags | int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)
        mujoco.mj_resetData(m, d)
        try:
            m.opt.disableflags = off
            mujoco.mj_forward(m, d)
            self._pp.set_initial_state(m, d)
            mujoco.mj_forward(m, d)
        finally:
            m.opt.disableflags = flags
        self._reset_next_step = False

    # -- what a controller loop needs ---------------------------------------------
    @property
    def spec(self) -> TaskSpec:
        return self._pp.spec

    @property
    def scene(self) -> Scene:
        return self._pp.scene

    @property
    def index(self) -> SceneIndex:
        assert self._pp.index is not None
        return self._pp.index

    @property
    def trajectory(self) -> Trajectory:
        assert self._pp.trajectory is not None
        return self._pp.trajectory

    @property
    def model(self) -> mujoco.MjModel:
        """The simulated model (do not change it during an episode)."""
        return self._m

    @property
    def data(self) -> mujoco.MjData:
        """The simulation's data (read it; the fast path's state)."""
        return self._d

    @property
    def n(self) -> int:
        """Number of controlled joints."""
        return self.index.n

    @property
    def k(self) -> int:
        """The current control instant (0 after reset, N at the end)."""
        return self._pp.k

    @property
    def torque_limits(self) -> np.ndarray:
        """(n,) N·m, the motors' limits (the action is clipped to ±these)."""
        return self.index.torque_limits

    def joint_positions(self) -> np.ndarray:
        """q (n,), rad (a copy)."""
        return self._d.qpos[self._pp._qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        """q̇ (n,), rad/s (a copy)."""
        return self._d.qvel[self._pp._dof].copy()

    def joint_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q, q̇), both (n,) copies: the controller's input at instant k."""
        d, t = self._d, self._pp
        return d.qpos[t._qpos].copy(), d.qvel[t._dof].copy()

    def step_torque(self, torque: np.ndarray) -> np.ndarray:
        """One control step with joint torques ``torque`` (n,), without observations.

        Clips to the limits, holds the torque and the gripper command of
        instant k for τ/h physics steps, advances k. The same physics as
        :meth:`step` (dm-control's legacy step: mj_step2 … mj_step1).

        Returns:
            The applied (clipped) torque (n,); a buffer overwritten next step.

        Raises:
            SimulationError: MuJoCo found the state invalid (NaN, divergence).
        """
        task = self._pp
        applied = task.apply_action(torque)
        m, d = self._m, self._d
        mujoco.mj_step2(m, d)
        if self._nsub > 1:
            mujoco.mj_step(m, d, self._nsub - 1)
        mujoco.mj_step1(m, d)
        k = task.k = task.k + 1
        w = self._warnings
        if w[0].number or w[1].number or w[2].number or w[3].number:
            raise SimulationError(
                f"{self.spec.where()}: the simulation became invalid in the step of instant "
                f"k={k - 1} (a torque or the state was NaN, infinite or diverging: MuJoCo "
                "reset it)"
            )
        self._reset_next_step = k >= self._N
        return applied

    def applied_torque(self) -> np.ndarray:
        """The torque (n,) of the last control step, after clipping (a copy)."""
        assert self._pp._applied is not None
        return self._pp._applied.copy()

    def tool_position(self) -> np.ndarray:
        """(3,) m, the tool site (between the fingers for the Jaco)."""
        return self._d.site_xpos[self.index.tool_site].copy()

    def box_position(self) -> np.ndarray:
        """(3,) m, the box centre (NaNs without a box)."""
        a = self.index.box_qpos_adr
        if a < 0:
            return np.full(3, np.nan)
        return self._d.qpos[a : a + 3].copy()

    def target_position(self) -> np.ndarray:
        """(3,) m, where the box centre should end (NaNs without a place target)."""
        s = self.index.target_site
        if s < 0:
            return np.full(3, np.nan)
        return self._m.site_pos[s].copy()

    def box_to_target(self) -> float:
        """m, distance from the box centre to the place target (NaN without them)."""
        return float(np.linalg.norm(self.box_position() - self.target_position()))

    @property
    def payload_mass(self) -> float | None:
        """kg, the box's current mass (None without a box)."""
        b = self.index.box_body
        return float(self._m.body_mass[b]) if b >= 0 else None

    # -- the plant protocol (testbed.plant.Plant) ------------------------------------
    @property
    def x_d(self) -> np.ndarray:
        """(N+1, 2n) desired states x_d = (q_d, q̇_d)."""
        if self._x_d is None:
            traj = self.trajectory
            self._x_d = np.hstack([traj.q, traj.qd])
            self._x_d.setflags(write=False)
        return self._x_d

    @property
    def error_index(self) -> tuple[int, ...]:
        """The joint positions q: the tracking error is q_d − q."""
        return tuple(range(self.n))

    @property
    def tau(self) -> float:
        """s, the control period τ."""
        return float(self.trajectory.tau)

    @property
    def control_limits(self) -> np.ndarray:
        """(n,) N·m, the motors' limits."""
        return self.torque_limits

    def initial_state(self, offset: np.ndarray | None = None) -> np.ndarray:
        """The identical reset (plus an initial joint error ``offset``); x(0) = (q, q̇)."""
        self.reset_physics()
        if offset is not None:
            self.perturb_initial_state(offset)
        return self._state()

    def step_state(self, k: int, u: np.ndarray) -> np.ndarray:
        """One control step with torque u (see :meth:`step_torque`); x(k+1) = (q, q̇)."""
        del k  # the environment counts its own instants
        self.step_torque(u)
        return self._state()

    def _state(self) -> np.ndarray:
        """x = (q, q̇) now, a new (2n,) array."""
        return self._read(self._qpos_v, self._qadr, self._qvel_v, self._dadr)

    def new_trace(self, capture: bool) -> ArmTrace:
        """Tool and box positions per sample (and, with ``capture``, every body's pose)."""
        return ArmTrace(self._d, self.index, self.trajectory.tool, self.box_to_target, capture)

    def model_access(self) -> ArmModel:
        """The model, for the controllers given one (contact-free inverse dynamics, g(q), M)."""
        if self._arm_model is None:
            self._arm_model = ArmModel(self._m, self._d, self.index, self.trajectory, self.reset)
        return self._arm_model

    # -- disturbances that change the simulation -------------------------------------
    def set_payload_mass(self, mass: float) -> None:
        """Change the box's mass (kg), inertia scaled alike; takes effect from the next reset.

        The state is kept (:func:`~.physics_edits.set_body_mass`), and the model
        the controllers are given follows.
        """
        b = self.index.box_body
        if b < 0:
            raise ConfigError("payload.mass", mass, "a task with a [payload]", self.spec.source)
        if not 0 < mass <= 2.0:
            raise ConfigError("payload.mass", mass, "a mass in (0, 2] kg", self.spec.source)
        set_body_mass(self._m, self._d, b, mass)
        if self._arm_model is not None:  # only if a controller was given the model already
            self._arm_model.set_body_mass(b, mass, self._m.body_inertia[b])

    def perturb_initial_state(self, offset: np.ndarray) -> None:
        """Add ``offset`` (n,) rad to the controlled joints' positions, right after a reset.

        An initial-state error: q(0) = q_d(0) + offset; everything else of the
        identical reset stays as it was (q̇ = 0, the fingers, the box, the
        controls, the solver's warm start), then mj_forward makes the derived
        quantities (poses, contacts) match. The offset is not clipped to the
        joint ranges.

        Raises:
            ConfigError: ``offset`` is not (n,) finite numbers.
            RuntimeError: called after the episode's first step.
        """
        off = np.asarray(offset, dtype=float)
        if off.shape != (self.n,) or not np.all(np.isfinite(off)):
            raise ConfigError(
                "initial_offset", offset, f"{self.n} finite joint offsets (rad)", self.spec.source
            )
        if self.k != 0:
            raise RuntimeError(f"perturb_initial_state after {self.k} steps: call it after reset")
        offset_joint_positions(self._m, self._d, self.index.qpos_adr, off)

    def physics_state(self) -> np.ndarray:
        """The full integration state (mjSTATE_INTEGRATION): equal states, equal futures."""
        return _get_state(self._m, self._d)


_STATE = int(mujoco.mjtState.mjSTATE_INTEGRATION)


def _get_state(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    out = np.empty(mujoco.mj_stateSize(m, _STATE))
    mujoco.mj_getState(m, d, out, _STATE)
    return out


def make_environment(
    task: TaskSpec | str | None = None, *, trajectory: Trajectory | None = None
) -> PickPlaceEnvironment:
    """The environment of a task (a :class:`TaskSpec`, a file, a shipped name, or the default)."""
    return PickPlaceEnvironment(task, trajectory=trajectory)
