"""Run folders: their names, a new one, a checkpoint read back, resuming and finishing.

One place for the policy ``itnn train`` (new runs and ``--resume``), ``itnn
eval`` and :func:`~itnn_mujoco.training.runner.train` share:

- :func:`check_run_name` and :func:`new_run_dir`: a run's folder is a plain
  name inside the runs folder; an existing run is never replaced unless asked;
- :func:`load_run`: a run folder's checkpoint as task, configuration and the
  trials done, or one line saying what is wrong with it;
- :func:`check_continuation`: a resumed run continues, it is never shortened
  (the CLI's ``--iterations`` and ``train(resume=True)`` ask the same);
- :func:`finished_summary`: a run with nothing left to do, so a resume
  changes no file.

Nothing here writes a file.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, NamedTuple

from itnn_mujoco.errors import CheckpointError, ConfigError

__all__ = [
    "LoadedRun",
    "check_continuation",
    "check_run_name",
    "finished_summary",
    "load_run",
    "new_run_dir",
]


def check_run_name(name: str, *, option: str = "--name") -> None:
    """Refuse a run name that is not one folder name (``""``, ``.``, ``..``, a path).

    Raises:
        ConfigError: naming ``option``.
    """
    if not name or name in (".", "..") or Path(name).name != name or "\\" in name:
        raise ConfigError(option, name, "a folder name (no '/', not '.' or '..')")


def new_run_dir(runs: str | Path, name: str, *, overwrite: bool = False) -> Path:
    """The folder of a new run ``name`` in ``runs`` (checked, not created).

    Raises:
        ConfigError: a bad name, ``runs`` is a file, the run folder is a file, or
            a run is there already (its checkpoint) and ``overwrite`` is false.
    """
    check_run_name(name)
    runs = Path(runs)
    if runs.exists() and not runs.is_dir():
        raise ConfigError("--runs", str(runs), "a folder for the run folders (this is a file)")
    run_dir = runs / name
    if run_dir.exists() and not run_dir.is_dir():
        raise ConfigError("--name", name, f"a new run name ({run_dir} is a file)")
    if (run_dir / "checkpoint.npz").exists() and not overwrite:
        raise ConfigError(
            "--name",
            name,
            f"a new run name ({run_dir} exists: use --resume {run_dir} to continue it, "
            "or --overwrite)",
        )
    return run_dir


class LoadedRun(NamedTuple):
    """A run folder's checkpoint, read back."""

    run_dir: Path
    arrays: dict[str, Any]  # the controller's state
    meta: dict[str, Any]  # task, config, settings, history
    task: Any  # TaskSpec
    config: Any  # ControllerConfig (a baseline's: the task's, for its Ω_D)
    controller: str  # registry name
    done: int  # trials done

    @property
    def settings(self) -> dict[str, Any]:
        """The run's settings as saved (RunSettings' fields)."""
        try:
            return dict(self.meta["settings"])
        except (KeyError, TypeError, ValueError) as exc:
            raise CheckpointError(
                f"{self.run_dir / 'checkpoint.npz'}: unreadable run settings ({exc})"
            ) from None


def load_run(run_dir: str | Path, *, summary_ok: bool = False) -> LoadedRun:
    """The checkpoint of ``run_dir`` with its task and configuration.

    ``summary_ok``: a run without a checkpoint (a controller that does not
    learn saves none) is read from its ``summary.json`` instead (``itnn eval``
    rebuilds such a controller from its recorded gains); its ``arrays`` hold
    only the trial count.

    Raises:
        ConfigError: ``run_dir`` is a file, or names a controller that is not
            there any more (a plugin uninstalled).
        CheckpointError: no checkpoint, or one that lacks what a run needs.
    """
    from itnn_mujoco.controllers.registry import resolve
    from itnn_mujoco.core.config import ControllerConfig
    from itnn_mujoco.testbed.task import task_from_mapping
    from itnn_mujoco.training.checkpoint import load_checkpoint

    run_dir = Path(run_dir)
    ckpt = run_dir / "checkpoint.npz"
    if run_dir.exists() and not run_dir.is_dir():
        raise ConfigError("run folder", str(run_dir), "a folder written by itnn train")
    summary_path = run_dir / "summary.json"
    if summary_ok and not ckpt.exists() and summary_path.is_file():
        try:
            summary = json.loads(summary_path.read_text())
        except (OSError, ValueError) as exc:
            raise CheckpointError(f"{summary_path}: unreadable ({exc})") from None
        if not isinstance(summary, dict) or "task_spec" not in summary:
            raise CheckpointError(
                f"{ckpt}: missing, and {summary_path} does not say how to rebuild the run "
                "(no task_spec: written by an older itnn)"
            )
        arrays: dict[str, Any] = {"iteration": summary.get("iterations", 0)}
        meta = {k: summary.get(k) for k in ("task_spec", "task_source", "config", "settings")}
        meta["controller"] = summary.get("controller", "nn")
        ckpt = summary_path
    else:
        arrays, meta = load_checkpoint(ckpt)
    try:
        task = task_from_mapping(meta["task_spec"], source=meta.get("task_source"))
        kind = resolve(meta.get("controller", "nn"))
        if kind.takes_config:
            cfg = ControllerConfig.from_mapping(meta["config"], source=ckpt)
        else:  # a baseline's or plugin's gains are meta["config"]; Ω_D is the task's
            cfg = task.controller.for_scheme("tuned")
    except (KeyError, TypeError, AttributeError) as exc:
        raise CheckpointError(f"{ckpt}: incomplete checkpoint (no {exc})") from None
    done = int(arrays.get("iteration", 0))
    return LoadedRun(run_dir, arrays, meta, task, cfg, kind.name, done)


def check_continuation(
    run_dir: str | Path, done: int, iterations: int, *, key: str = "--iterations"
) -> None:
    """A resumed run of ``done`` trials asked for ``iterations`` in all continues.

    Raises:
        ConfigError: ``iterations < done`` (a resumed run cannot be shortened), naming ``key``.
    """
    if iterations < done:
        raise ConfigError(
            key,
            iterations,
            f"at least the {done} trials {run_dir} has done (a resumed run continues; "
            "it cannot be shortened)",
        )


def finished_summary(run_dir: str | Path, iterations: int, done: int, final_eval: bool) -> Any:
    """The summary of a run that has nothing left to do (all ``iterations`` done, its
    summary written after them, not interrupted, its evaluation trial there if
    ``final_eval``), else None."""
    if done < iterations:
        return None
    try:
        summary = json.loads((Path(run_dir) / "summary.json").read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(summary, dict):
        return None
    if summary.get("interrupted") or summary.get("iterations") != done:
        return None
    if final_eval and "final_eval" not in summary:
        return None
    return summary
