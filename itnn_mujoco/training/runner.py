"""Training runs: trial after trial of the iterative NN controller on a task.

A run is a function of (task, controller configuration, run settings, seed):
:func:`train` builds the environment, the problem and the controller, runs
the trials and returns a :class:`~itnn_mujoco.training.result.TrainingResult`; with a
run folder it also writes ``checkpoint.npz`` (atomically, after every trial),
``summary.json`` and ``recording.rrd``. Nothing is global: two runs in one
process do not see each other.

One trial (:func:`run_trial`): identical reset; for k = 0 … h−1 the
controller computes the torque from (q, q̇), the environment clips it and
holds it for τ; the applied torque and the new state go back to the
controller; the trial stops when the error leaves Ω (segmented training) or
on a fault (NaN/infinite state or torque, MuJoCo instability); then the
batched update runs on the samples before the stop or the fault.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, Literal

import numpy as np

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem, TrialReport
from itnn_mujoco.errors import CheckpointError, ConfigError, SimulationError, SingularCouplingError
from itnn_mujoco.schema import check, doc
from itnn_mujoco.training.checkpoint import load_checkpoint, save_checkpoint
from itnn_mujoco.training.result import IterationRecord, TrainingResult

__all__ = ["RunSettings", "TrialCapture", "make_controller", "run_trial", "train"]


@dataclasses.dataclass(frozen=True)
class RunSettings:
    """How a training run proceeds (the controller's own settings are apart)."""

    iterations: int = doc(150, "number of training trials")
    scheme: Literal["tuned", "paper"] = doc("tuned", "tuned defaults or the paper's plain scheme")
    seed: int = doc(0, "seed of every random quantity of the run (noise, disturbances)")
    record: bool = doc(True, "write recording.rrd")
    record_every: int = doc(10, "trials recorded in full: the first, the last and every m-th")
    final_eval: bool = doc(True, "after training, one trial with the networks frozen")

    def __post_init__(self) -> None:
        check(self.iterations >= 1, "iterations", self.iterations, "an integer ≥ 1")
        check(self.record_every >= 1, "record_every", self.record_every, "an integer ≥ 1")
        check(self.seed >= 0, "seed", self.seed, "an integer ≥ 0")


@dataclasses.dataclass
class TrialCapture:
    """Per-step arrays of one trial, for the recording (samples 0 … reached)."""

    t: np.ndarray  # (K+1,) s
    q_des: np.ndarray  # (K+1, n)
    q: np.ndarray  # (K+1, n)
    torque: np.ndarray  # (K, n) applied
    tool: np.ndarray  # (K+1, 3)
    tool_des: np.ndarray  # (K+1, 3)
    box: np.ndarray  # (K+1, 3)
    xpos: np.ndarray | None  # (K+1, nbody, 3)
    xquat: np.ndarray | None  # (K+1, nbody, 4)


def make_controller(env: Any, config: ControllerConfig) -> IterativeNNController:
    """The controller for a robot environment: x = (q, q̇), z = q̇ + Λ q."""
    traj = env.trajectory
    problem = TrackingProblem.for_robot(
        traj.q, traj.qd, traj.tau, config.lambda_vector(traj.q.shape[1])
    )
    return IterativeNNController(problem, config)


def run_trial(
    env: Any,
    ctrl: IterativeNNController,
    *,
    learn: bool = True,
    capture: bool = False,
    sensor: Callable[[int, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]] | None = None,
    disturbance: Callable[[int], np.ndarray] | None = None,
    initial_offset: np.ndarray | None = None,
) -> tuple[TrialReport, IterationRecord, TrialCapture | None]:
    """One trial of ``ctrl`` on ``env`` from the identical reset.

    Args:
        env: a :class:`~itnn_mujoco.testbed.environment.PickPlaceEnvironment`.
        ctrl: the controller (its networks change when ``learn``).
        learn: run the batched update at the end.
        capture: keep per-step arrays (and body poses) for the recording.
        sensor: optional ``(k, q, q̇) → (q_meas, q̇_meas)``: what the controller
            measures at sample k (sensor noise); it learns from the same.
        disturbance: optional ``k → torque (n,)`` added to the applied torque
            (a disturbance the controller does not know of).
        initial_offset: optional (n,) rad added to the joint positions at reset
            (an initial-state error: breaks the identical-reset condition).

    Returns:
        (controller report, figures of the trial, capture or None).
    """
    t0 = time.perf_counter()
    env.reset()
    if initial_offset is not None:
        env.perturb_initial_state(initial_offset)
    traj = env.trajectory
    N, n = traj.q.shape[0] - 1, traj.q.shape[1]
    lim = np.asarray(env.torque_limits, float)
    h = ctrl.start_trial()
    torque = np.zeros((N, n))
    tool = np.full((N + 1, 3), np.nan)
    box = np.full((N + 1, 3), np.nan)
    data = env.data
    nbody = env.model.nbody
    xpos = np.zeros((N + 1, nbody, 3)) if capture else None
    xquat = np.zeros((N + 1, nbody, 4)) if capture else None
    q, qd = env.joint_state()
    tool_site, box_adr = env.index.tool_site, env.index.box_qpos_adr
    tool[0] = data.site_xpos[tool_site]
    if box_adr >= 0:
        box[0] = data.qpos[box_adr : box_adr + 3]
    if capture:
        xpos[0], xquat[0] = data.xpos, data.xquat

    def measure(k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        if sensor is not None:
            q, qd = sensor(k, q, qd)
        return np.concatenate((q, qd))

    x = measure(0, q, qd)
    q_true = np.zeros((N + 1, n))
    q_true[0] = q
    fault, stopped_at, saturated = "", None, 0
    lo = -lim
    for k in range(h):
        try:
            u = ctrl.act(k, x)
        except SingularCouplingError as exc:
            fault, stopped_at = f"singular coupling at k={exc.k}", k
            break
        except np.linalg.LinAlgError as exc:  # e.g. an SVD that did not converge
            fault, stopped_at = f"linear algebra failed at k={k} ({exc})", k
            break
        if not math.isfinite(u.sum()):  # a NaN or ±inf anywhere makes the sum non-finite
            fault, stopped_at = f"non-finite torque at k={k}", k
            break
        applied = np.minimum(np.maximum(u, lo), lim)
        if (applied != u).any():
            saturated += 1
        total = applied
        if disturbance is not None:
            total = applied + disturbance(k)
            if not math.isfinite(total.sum()):
                fault, stopped_at = f"non-finite disturbance torque at k={k}", k
                break
        try:
            env.step_torque(total)
        except SimulationError as exc:
            fault, stopped_at = str(exc).split(": ", 1)[-1], k
            break
        q, qd = env.joint_state()
        x = measure(k + 1, q, qd)
        if not (math.isfinite(q.sum()) and math.isfinite(qd.sum()) and math.isfinite(x.sum())):
            fault, stopped_at = f"non-finite state at k={k + 1}", k
            break
        torque[k] = applied
        q_true[k + 1] = q
        tool[k + 1] = data.site_xpos[tool_site]
        if box_adr >= 0:
            box[k + 1] = data.qpos[box_adr : box_adr + 3]
        if capture:
            xpos[k + 1], xquat[k + 1] = data.xpos, data.xquat
        if ctrl.observe(k, applied, x):
            break
    report = ctrl.end_trial(learn=learn, reached=stopped_at)
    K = report.reached
    wall = time.perf_counter() - t0
    e = traj.q[: K + 1] - q_true[: K + 1]
    full = K == N and not report.stopped and not fault
    rec = IterationRecord(
        iteration=report.iteration,
        horizon=report.horizon,
        reached=K,
        full=full,
        rms_joint_error=float(np.sqrt(np.mean(e[1:] ** 2))) if K else 0.0,
        max_joint_error=float(np.abs(e[1:]).max()) if K else 0.0,
        tool_error=float(np.linalg.norm(traj.tool[1 : K + 1] - tool[1 : K + 1], axis=1).max())
        if K
        else 0.0,
        box_error=env.box_to_target() if full else float("nan"),
        peak_torque_ratio=float(np.max(np.abs(torque[:K]) / lim)) if K else 0.0,
        saturated=saturated,
        updated=report.n_updated,
        modified=report.n_modified,
        fault=fault,
        wall_time=wall,
        sim_time=K * traj.tau,
        events=tuple(ev.describe() for ev in report.events),
    )
    cap = None
    if capture:
        cap = TrialCapture(
            t=traj.t[: K + 1],
            q_des=traj.q[: K + 1],
            q=q_true[: K + 1].copy(),
            torque=torque[:K].copy(),
            tool=tool[: K + 1].copy(),
            tool_des=traj.tool[: K + 1],
            box=box[: K + 1].copy(),
            xpos=xpos[: K + 1],
            xquat=xquat[: K + 1],
        )
    return report, rec, cap


# ------------------------------------------------------------------ runs
def _write_json(path: Path, doc_: dict) -> None:
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".json", dir=path.parent)
    with os.fdopen(fd, "w") as fh:
        json.dump(doc_, fh, indent=2, allow_nan=False)
        fh.write("\n")
    os.replace(tmp, path)


def train(
    task: Any,
    config: ControllerConfig,
    settings: RunSettings = RunSettings(),
    *,
    run_dir: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    recorder_factory: Callable[..., Any] | None = None,
    env: Any = None,
    on_trial: Callable[[IterationRecord], None] | None = None,
) -> TrainingResult:
    """Train from zero weights (or resume) and return every iteration's figures.

    Args:
        task: a :class:`~itnn_mujoco.testbed.task.TaskSpec`.
        config: controller configuration.
        settings: iterations, seed, recording.
        run_dir: folder for checkpoint, summary and recording (None: nothing written).
        resume: continue from ``run_dir/checkpoint.npz`` bit-for-bit.
        progress: show a progress bar.
        recorder_factory: builds the recorder (default: the Rerun recorder).
        env: an environment to reuse (default: built from ``task``).
        on_trial: called with each trial's figures.

    Ctrl-C stops after saving what the finished trials produced; the result
    then has fewer records than ``settings.iterations``.
    """
    from itnn_mujoco.testbed.disturbance import (
        generator_from_state,
        generator_state,
        payload_mass,
        trial_perturbations,
    )
    from itnn_mujoco.testbed.environment import make_environment

    env = env if env is not None else make_environment(task)
    ctrl = make_controller(env, config)
    rng = np.random.default_rng(settings.seed)  # every random draw of the run comes from here
    result = TrainingResult(
        task.name, settings.scheme, config.to_mapping(), config.segments.omega_d
    )
    run_path = Path(run_dir) if run_dir is not None else None
    ckpt_path = run_path / "checkpoint.npz" if run_path else None
    if run_path is not None:
        run_path.mkdir(parents=True, exist_ok=True)
    if resume:
        if ckpt_path is None:
            raise ConfigError("--resume", None, "a run folder")
        arrays, meta = load_checkpoint(ckpt_path)
        if (
            meta.get("task") != task.name
            or meta.get("config") != config.to_mapping()
            or meta.get("task_spec", task.to_mapping()) != task.to_mapping()
        ):
            raise CheckpointError(
                f"{ckpt_path}: written for task {meta.get('task')!r} with another "
                "task file or configuration; resume with the same task file and settings"
            )
        if "rng" in meta:
            rng = generator_from_state(meta["rng"])
        try:
            ctrl.load_state_dict(arrays)
        except (KeyError, ValueError) as exc:
            raise CheckpointError(f"{ckpt_path}: does not fit this task ({exc})") from None
        result = TrainingResult.from_mapping(meta["result"])
    recorder = None
    if run_path is not None and settings.record:
        if recorder_factory is None:
            from itnn_mujoco.training.recording import open_run_recording as recorder_factory
        recorder = recorder_factory(
            run_path / "recording.rrd",
            env=env,
            task=task,
            config=config,
            resume=resume,
            iterations=settings.iterations,
        )
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=settings.iterations, initial=len(result.records), unit="trial", dynamic_ncols=True
        )
    # what every checkpoint of this run says besides its state (computed once)
    run_meta = {
        "task": task.name,
        "task_spec": task.to_mapping(),
        "task_source": str(task.source) if task.source else None,
        "config": config.to_mapping(),
        "settings": dataclasses.asdict(settings),
    }

    def disturbed_trial(i: int | None, **kw: Any) -> tuple:
        """Trial ``i`` (None: the evaluation trial) under the task's [disturbances]."""
        mass = payload_mass(task, i)
        if mass is not None and mass != env.payload_mass:
            env.set_payload_mass(mass)
        pert = trial_perturbations(task.disturbances, env.n, env.trajectory.N, task.tau, rng)
        return run_trial(env, ctrl, **kw, **pert._asdict())

    interrupted = False
    try:
        while ctrl.iteration < settings.iterations:
            i = ctrl.iteration
            capture = recorder is not None and (
                i == 0 or i % settings.record_every == 0 or i == settings.iterations - 1
            )
            report, rec, cap = disturbed_trial(i, capture=capture)
            result.records.append(rec)
            if ckpt_path is not None:
                meta = dict(
                    run_meta,
                    rng=generator_state(rng),  # after this trial's draws
                    result=result.to_mapping(),
                )
                save_checkpoint(ckpt_path, ctrl.state_dict(), meta)
            if recorder is not None:
                recorder.log_trial_result(rec, report, cap)
            if on_trial is not None:
                on_trial(rec)
            if bar is not None:
                bar.set_postfix_str(
                    f"h={rec.horizon} reached={rec.reached} rms={rec.rms_joint_error:.2e} "
                    f"max={rec.max_joint_error:.2e}",
                    refresh=False,
                )
                bar.update(1)
        if settings.final_eval and not interrupted:
            _, rec, _ = disturbed_trial(None, learn=False)
            result.final_eval = rec
    except KeyboardInterrupt:
        interrupted = True
    finally:
        if bar is not None:
            bar.close()
        if recorder is not None:
            recorder.close()
        if run_path is not None and result.records:
            summary = result.summary()
            summary["interrupted"] = interrupted
            if task.disturbances.active:
                summary["disturbances"] = task.disturbances.describe()
            if result.final_eval is not None:
                summary["final_eval"] = result.final_eval.to_mapping()
            _write_json(run_path / "summary.json", summary)
            try:
                result.plot(run_path / "error_decay.png")
            except Exception as exc:  # a plot must never lose a run
                print(f"itnn: warning: error_decay.png not written ({exc})")
    if interrupted:
        raise KeyboardInterrupt
    return result
