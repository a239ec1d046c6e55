"""Training runs: trial after trial of one controller on a task.

A run is a function of (task, controller, its configuration, run settings,
seed): :func:`train` builds the environment and the controller (the NN
controller, or any of :mod:`itnn_mujoco.controllers.registry` by name), runs
the trials through the one trial loop (:func:`~itnn_mujoco.training.loop.run_trial`)
and returns a :class:`~itnn_mujoco.training.result.TrainingResult`; with a run
folder it also writes ``summary.json``, ``trials.csv`` (one row per trial, for
pandas and plots), ``recording.rrd`` and, for a
controller that learns, ``checkpoint.npz`` (atomically, after every trial).
Nothing is global: two runs in one process do not see each other.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

import numpy as np
from tqdm import tqdm

from itnn_mujoco.atomic import atomic_open
from itnn_mujoco.controllers.base import LearningController
from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.controllers.registry import resolve
from itnn_mujoco.core.config import ControllerConfig, without_removed
from itnn_mujoco.errors import CheckpointError, ConfigError
from itnn_mujoco.schema import check, doc
from itnn_mujoco.testbed.disturbance import (
    generator_from_state,
    generator_state,
    trial_perturbations,
)
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.training.checkpoint import load_checkpoint, save_checkpoint
from itnn_mujoco.training.loop import TrialCapture, run_trial
from itnn_mujoco.training.recording import open_run_recording
from itnn_mujoco.training.result import IterationRecord, TrainingResult
from itnn_mujoco.training.run_folder import check_continuation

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
    plot: bool = doc(True, "write error_decay.png (a sweep draws its own figures)")

    def __post_init__(self) -> None:
        check(self.iterations >= 1, "iterations", self.iterations, "an integer ≥ 1")
        check(self.record_every >= 1, "record_every", self.record_every, "an integer ≥ 1")
        check(self.seed >= 0, "seed", self.seed, "an integer ≥ 0")


# ------------------------------------------------------------------ runs
def _write_json(path: Path, doc_: dict) -> None:
    with atomic_open(path) as fh:
        json.dump(doc_, fh, indent=2, allow_nan=False)
        fh.write("\n")


def train(
    task: Any,
    config: ControllerConfig,
    settings: RunSettings = RunSettings(),
    *,
    controller: str = "nn",
    gains: dict[str, Any] | None = None,
    initial_state: dict[str, np.ndarray] | None = None,
    run_dir: str | Path | None = None,
    resume: bool = False,
    progress: bool = False,
    recorder_factory: Callable[..., Any] | None = None,
    env: Any = None,
    on_trial: Callable[[IterationRecord], None] | None = None,
    on_report: Callable[[Any, IterationRecord, Any], None] | None = None,
) -> TrainingResult:
    """Run ``settings.iterations`` trials of one controller (from zero, or resumed).

    Args:
        task: a :class:`~itnn_mujoco.testbed.task.TaskSpec`.
        config: the NN controller's configuration (for every controller: its
            Ω_D is the precision of ``converged_iteration``).
        settings: iterations, seed, recording.
        controller: a name of :data:`~itnn_mujoco.controllers.registry.CONTROLLERS`
            (``nn``: the NN controller of ``config``).
        gains: a baseline's gains (its defaults where not given).
        initial_state: a ``state_dict()`` to start a learning controller from
            (e.g. law (11) from weights law (25) learned).
        run_dir: folder for summary, recording and checkpoint (None: nothing written).
        resume: continue from ``run_dir/checkpoint.npz`` bit-for-bit.
        progress: show a progress bar.
        recorder_factory: builds the recorder (default: the Rerun recorder).
        env: an environment to reuse (default: built from ``task``).
        on_trial: called with each trial's figures.
        on_report: called with (controller report, figures, controller) after each trial.

    Ctrl-C stops after saving what the finished trials produced; the result
    then has fewer records than ``settings.iterations``.
    """
    kind = resolve(controller)
    name = kind.name
    env = env if env is not None else make_environment(task)
    if kind.takes_state:  # it starts from the state itself (law (11) from (25)'s weights)
        ctrl = kind.build(env, config, state=initial_state, **(gains or {}))
        initial_state = None
    else:
        ctrl = kind.build(env, config, **(gains or {}))
    learns = isinstance(ctrl, LearningController)
    if initial_state is not None:
        if not learns:
            raise ConfigError("initial_state", name, "a controller that learns")
        ctrl.load_state_dict(initial_state)
    runs = config  # the settings the controller runs (law (11): without the modification)
    if kind.takes_config:
        runs = getattr(ctrl, "config", config)
        scheme, described = settings.scheme, runs.to_mapping()
    else:
        gains_of = getattr(ctrl, "gains", None)
        scheme, described = name, dict(gains_of()) if callable(gains_of) else dict(gains or {})
    rng = np.random.default_rng(settings.seed)  # every random draw of the run comes from here
    result = TrainingResult(task.name, scheme, described, config.segments.omega_d)
    run_path = Path(run_dir) if run_dir is not None else None
    ckpt_path = run_path / "checkpoint.npz" if run_path and learns else None
    if run_path is not None:
        run_path.mkdir(parents=True, exist_ok=True)
    planned = None  # the trial count the resumed run was started with
    if resume:
        if ckpt_path is None:
            raise ConfigError("--resume", None, "a run folder of a controller that learns")
        arrays, meta = load_checkpoint(ckpt_path)
        stored = meta.get("config")
        if kind.takes_config and isinstance(stored, Mapping):  # as it reads today
            stored = without_removed(stored)
        check_continuation(  # the CLI's check of --iterations, for every caller
            run_path,
            int(arrays.get("iteration", 0)),
            settings.iterations,
            key="settings.iterations",
        )
        if (
            meta.get("task") != task.name
            or stored != described
            or meta.get("task_spec", task.to_mapping()) != task.to_mapping()
            or meta.get("controller", "nn") != name
        ):
            raise CheckpointError(
                f"{ckpt_path}: written for task {meta.get('task')!r} with another "
                "task file, controller or configuration; resume with the same task file and "
                "settings"
            )
        if "rng" in meta:
            rng = generator_from_state(meta["rng"])
        try:
            ctrl.load_state_dict(arrays)
        except (KeyError, ValueError) as exc:
            raise CheckpointError(f"{ckpt_path}: does not fit this task ({exc})") from None
        result = TrainingResult.from_mapping(meta["result"])
        planned = (meta.get("settings") or {}).get("iterations")
    recorder = None
    if run_path is not None and settings.record:
        factory = recorder_factory or open_run_recording
        recorder = factory(
            run_path / "recording.rrd",
            env=env,
            task=task,
            threshold=float(runs.threshold) if kind.takes_config and runs.modification else None,
            resume=resume,
            records=result.records,
            iterations=planned or settings.iterations,  # colours, heat-map rows
        )
    bar = None
    if progress:
        bar = tqdm(
            total=settings.iterations, initial=len(result.records), unit="trial", dynamic_ncols=True
        )
    # what every checkpoint of this run says besides its state (computed once)
    run_meta = {
        "task": task.name,
        "task_spec": task.to_mapping(),
        "task_source": str(task.source) if task.source else None,
        "config": described,
        "settings": dataclasses.asdict(settings),
    }
    if name != "nn":
        run_meta["controller"] = name

    def disturbed_trial(i: int | None, **kw: Any) -> tuple:
        """Trial ``i`` (None: the evaluation trial) under the task's [disturbances]."""
        mass = task.payload_mass(i)  # the box's mass this trial, before its reset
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
            if ctrl.iteration != i + 1:  # a plugin's end_trial(learn=True) must count it
                raise ConfigError(
                    f"controller {name}",
                    f"iteration {ctrl.iteration} after trial {i}",
                    f"iteration {i + 1} (end_trial(learn=True) adds 1, even for a controller "
                    "that does not learn: docs/controllers.md)",
                )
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
            if on_report is not None:
                on_report(report, rec, ctrl)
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
        diagnosis = getattr(ctrl, "diagnosis", None)  # law (11): why it cannot run
        result.controller = {
            "controller": name,
            "controller_label": kind.label,
            "knows": kind.knows,
            "learns": learns,
            "note": diagnosis({r.fault for r in result.records}) if diagnosis else "",
        }
        if run_path is not None and result.records:
            summary = result.summary()
            summary["interrupted"] = interrupted
            if kind.takes_config:  # from the paper's plain scheme
                summary["departures"] = list(config.departures)
            # what `itnn eval` and `itnn reference` rebuild the run from (a run without
            # a checkpoint too: a controller that does not learn)
            summary["task_spec"] = run_meta["task_spec"]
            summary["task_source"] = run_meta["task_source"]
            if task.disturbances.active:
                summary["disturbances"] = task.disturbances.describe()
            if result.final_eval is not None:
                summary["final_eval"] = result.final_eval.to_mapping()
            _write_json(run_path / "summary.json", summary)
            result.write_trials(run_path / "trials.csv")
        if run_path is not None and result.records and settings.plot:
            try:
                result.plot(run_path / "error_decay.png")
            except Exception as exc:  # a plot must never lose a run
                print(f"itnn: warning: error_decay.png not written ({exc})")
    if interrupted:
        raise KeyboardInterrupt
    return result
