"""``itnn compare``: every baseline and the NN controller on the same task.

:func:`compare` runs, on one environment with the identical reset between
trials, the same number of trials of

* ``nn_tuned``   — the iterative NN controller, law (25), the task's settings;
* ``nn_paper``   — the same with the paper's plain scheme (``ControllerConfig.paper``);
* ``law11``      — the unmodified law (11) from zero weights (it cannot start);
* ``law11_warm`` — law (11) from the weights ``nn_tuned`` had when it first
  tracked the full horizon within Ω_D, for the remaining trials;
* ``pd_gravity``, ``computed_torque`` — model-based, non-learning;
* ``arimoto_ilc``, ``adaptive_rbf`` — learning baselines that know only the
  inertia diagonal diag M(q_d(0)) (:mod:`itnn_mujoco.controllers.registry`),

each one :func:`run_controller` call, i.e. one
:func:`~itnn_mujoco.training.runner.train` run through the one trial loop,
and builds a :class:`~itnn_mujoco.studies.comparison.ComparisonResult` from
their summaries. It writes itself as a markdown table (``comparison.md``), a
figure (``comparison.png``) and the records (``comparison.json``)::

    itnn compare tasks/jaco_pick_place.toml --iterations 150 --out docs/compare/jaco_pick_place

The non-learning controllers give the same trial every time (the reset is
identical and MuJoCo deterministic): they run ``constant_trials`` trials,
checked equal, and the last is replicated to the full count; their wall time
is the measured mean times the count. The table says so.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.controllers.registry import BASELINES, ControllerKind, resolve
from itnn_mujoco.controllers.registry import CONTROLLERS as REGISTRY
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.studies.comparison import CONTROLLERS, ComparisonResult, ControllerRun
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import TaskSpec, load_task
from itnn_mujoco.training.result import IterationRecord, TrainingResult
from itnn_mujoco.training.runner import RunSettings, train

__all__ = ["add_compare_parser", "cmd_compare", "compare", "run_controller"]


# ------------------------------------------------------------------ running
_RUNS: dict[str, tuple[str, str]] = {
    "nn_tuned": ("nn", "tuned"),
    "nn_paper": ("nn", "paper"),
    "law11": ("law11", "tuned"),
    "law11_warm": ("law11", "tuned"),
    "pd_gravity": ("pd_gravity", "tuned"),
    "computed_torque": ("computed_torque", "tuned"),
    "arimoto_ilc": ("arimoto_ilc", "tuned"),
    "adaptive_rbf": ("adaptive_rbf", "tuned"),
}
"""Each comparison key: (registry name, the task's scheme whose settings it runs with)."""


def run_controller(
    task: Any,
    controller: str,
    config: ControllerConfig,
    seed: int,
    iterations: int,
    run_dir: str | Path | None,
    *,
    gains: dict[str, Any] | None = None,
    initial_state: dict[str, np.ndarray] | None = None,
    env: Any = None,
    on_report: Callable[[Any, IterationRecord, Any], None] | None = None,
) -> dict[str, Any]:
    """One controller's run through :func:`~itnn_mujoco.training.runner.train`: its summary.

    The summary (``summary.json``'s document, with every trial's record) is
    all a comparison reads; with ``run_dir`` the run folder is written too.
    """
    scheme = "paper" if config == task.controller.for_scheme("paper") else "tuned"
    settings = RunSettings(
        iterations=iterations,
        scheme=scheme,
        seed=seed,
        record=run_dir is not None,
        final_eval=False,
    )
    result = train(
        task,
        config,
        settings,
        controller=controller,
        gains=gains,
        initial_state=initial_state,
        run_dir=run_dir,
        env=env,
        on_report=on_report,
    )
    return result.summary()


def _plugin(key: str, option: str = "controller") -> ControllerKind:
    """The controller of a comparison key that is none of :data:`CONTROLLERS`: an installed
    plugin's name or an import path (it runs with the task's tuned settings)."""
    try:
        return resolve(key)
    except ConfigError:
        if ":" in key:
            raise  # the import path's own reason
        raise ConfigError(
            option,
            key,
            "one of "
            + ", ".join(CONTROLLERS)
            + ", an installed plugin's name or an import path module:factory",
        ) from None


def _from_summary(key: str, summary: dict[str, Any], omega_d: float) -> TrainingResult:
    result = TrainingResult(summary["task"], summary["scheme"], summary["config"], omega_d)
    result.records = [IterationRecord.from_mapping(r) for r in summary["records"]]
    return result


def _flat(mapping: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in mapping.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _same_trial(a: IterationRecord, b: IterationRecord) -> bool:
    keys = ("reached", "rms_joint_error", "max_joint_error", "peak_torque_ratio", "fault")
    return all(getattr(a, k) == getattr(b, k) for k in keys)


def compare(
    task: Any,
    iterations: int = 150,
    *,
    controllers: Sequence[str] | None = None,
    constant_trials: int = 2,
    baseline_gains: dict[str, dict[str, Any]] | None = None,
    seed: int = 0,
    env: Any = None,
    runs_dir: str | Path | None = None,
    log: Callable[[str], None] | None = None,
) -> ComparisonResult:
    """Run the NN controller and every baseline on one task, ``iterations`` trials each.

    Each controller is one :func:`run_controller` call (one ``train()`` run);
    the comparison is built from their summaries.

    Args:
        task: a :class:`~itnn_mujoco.testbed.task.TaskSpec` (or a file / shipped name).
        iterations: trials per controller.
        controllers: keys of :data:`CONTROLLERS` to run (default: all), or
            a controller from outside the package (an installed plugin's name, an
            import path ``module:factory``: see docs/controllers.md), which runs
            with the task's tuned settings and its own default gains;
            ``law11_warm`` needs ``nn_tuned``.
        constant_trials: trials actually simulated for a non-learning controller.
        baseline_gains: gains overriding a baseline's defaults, by key.
        seed: every run's seed.
        env: an environment of ``task`` to reuse (default: built).
        runs_dir: write each controller's run folder into ``runs_dir/KEY`` (default: none).
        log: called with one line per finished controller (e.g. ``print``).

    Raises:
        ConfigError: an unknown controller key or gain, iterations < 1.
    """
    if not isinstance(task, TaskSpec):
        task = load_task(task)
    if iterations < 1:
        raise ConfigError("iterations", iterations, "an integer ≥ 1")
    if constant_trials < 1:
        raise ConfigError("constant_trials", constant_trials, "an integer ≥ 1")
    keys = list(CONTROLLERS) if controllers is None else list(controllers)
    plugins = {k: _plugin(k) for k in keys if k not in CONTROLLERS}
    if "law11_warm" in keys and "nn_tuned" not in keys:
        raise ConfigError(
            "controller", "law11_warm", "nn_tuned as well (it starts from its weights)"
        )
    gains_for = dict(baseline_gains or {})
    for k in gains_for:
        if k not in BASELINES:
            raise ConfigError("baseline_gains", k, "one of " + ", ".join(BASELINES))
    env = env if env is not None else make_environment(task)
    N = env.trajectory.N
    cfgs = {s: task.controller.for_scheme(s) for s in ("tuned", "paper")}
    omega_d = cfgs["tuned"].segments.omega_d
    out = ComparisonResult(task.name, iterations, omega_d, N)
    warm: dict[str, Any] = {}

    def keep_warm(report: Any, rec: IterationRecord, ctrl: Any) -> None:
        """nn_tuned's weights at its first trial that tracks the full horizon within Ω_D."""
        if "state" not in warm and any(ev.kind == "converged" for ev in report.events):
            warm["state"] = {k: np.array(v, copy=True) for k, v in ctrl.state_dict().items()}
            warm["at"], warm["modified"] = rec.iteration, rec.modified

    def say(run: ControllerRun, t0: float) -> None:
        if log is None:
            return
        f = run.final
        fig = (
            f"final RMS {f.rms_joint_error:.3g} rad"
            if f is not None and f.full
            else f"final trial reached {f.reached if f else 0}/{N}"
        )
        log(
            f"  {run.label:<34} {fig}, converged {run.result.converged_iteration}, "
            f"{time.perf_counter() - t0:.1f} s"
        )

    for key in keys:
        t0 = time.perf_counter()
        if key in plugins:
            name, scheme, label = plugins[key].name, "tuned", plugins[key].label
        else:
            name, scheme = _RUNS[key]
            label = CONTROLLERS[key]
        cfg = cfgs[scheme]
        if key == "nn_paper" and cfgs["paper"] == cfgs["tuned"] and "nn_tuned" in out.keys():
            src = out["nn_tuned"]
            result = TrainingResult(task.name, "paper", cfg.to_mapping(), omega_d)
            result.records = list(src.records)
            note = "the task's settings are the paper scheme: the same run as tuned"
            run = ControllerRun(key, label, result, True, 0, note, src.gains, src.knows)
            out.runs.append(run)
            say(run, t0)
            continue
        if key == "law11_warm" and "state" not in warm:
            note = "nn_tuned never tracked the full horizon within Ω_D: not run"
            empty = TrainingResult(task.name, key, {}, omega_d)
            knows = REGISTRY[name].knows
            out.runs.append(ControllerRun(key, label, empty, True, 0, note, knows=knows))
            continue
        learns = resolve(name).learns
        count = iterations if learns else min(constant_trials, iterations)
        summary = run_controller(
            task,
            name,
            cfg,
            seed,
            count,
            None
            if runs_dir is None
            else Path(runs_dir) / (plugins[key].slug if key in plugins else key),
            gains=gains_for.get(key),
            initial_state=warm["state"] if key == "law11_warm" else None,
            env=env,
            on_report=keep_warm if key == "nn_tuned" and "law11_warm" in keys else None,
        )
        result = _from_summary(key, summary, omega_d)
        measured = len(result.records)
        if not learns:
            if not all(_same_trial(result.records[0], r) for r in result.records):
                raise RuntimeError(f"{key}: trials of a constant controller differ")
            mean_wall = float(np.mean([r.wall_time for r in result.records]))
            last = result.records[-1]
            for i in range(measured, iterations):
                result.records.append(dataclasses.replace(last, iteration=i, wall_time=mean_wall))
        notes = []
        if key == "law11_warm":
            notes.append(
                f"from the weights of nn_tuned after trial {warm['at']}, in which "
                f"(25) modified {warm['modified']} of {N} steps"
            )
        if summary.get("note"):
            notes.append(summary["note"])
        run = ControllerRun(
            key,
            label,
            result,
            learns,
            measured,
            "; ".join(notes),
            _flat(summary["config"]),
            summary["knows"],
        )
        out.runs.append(run)
        say(run, t0)
    return out


# ------------------------------------------------------------------ command line
def cmd_compare(args: Any) -> int:
    task = load_task(args.task)
    out_dir = Path(args.out) if args.out else Path("runs") / "compare" / task.name
    keys = args.controllers.split(",") if args.controllers else None
    for k in keys or ():  # refused before any output (compare() checks them too)
        if k not in CONTROLLERS:
            _plugin(k, "--controllers")
    env = make_environment(task)  # plans the trajectory: its errors come before any output
    print(
        f"itnn compare: task {task.name} ({task.source}), {args.iterations} trials per "
        f"controller -> {out_dir}"
    )
    result = compare(
        task,
        args.iterations,
        controllers=keys,
        env=env,
        log=None if args.quiet else lambda s: print(s, flush=True),
    )
    paths = result.write(out_dir)
    print()
    print(result.table_markdown())
    print(f"\n  wrote {paths['markdown']}, {paths['plot']}, {paths['json']}")
    return 0


def add_compare_parser(subparsers: Any) -> Any:
    """Add ``itnn compare [TASK.toml] [--iterations N] [--out DIR]`` to the CLI."""
    c = subparsers.add_parser(
        "compare",
        help="the NN controller against every baseline on one task (table + plot)",
        description=(
            "Run the iterative NN controller (tuned and paper scheme, law (11)) and the "
            "baselines (PD + gravity, computed torque, Arimoto ILC, adaptive RBF) on the "
            "same task; write comparison.md, comparison.png and comparison.json."
        ),
    )
    c.add_argument("task", nargs="?", help="task file (TOML) or shipped task name")
    c.add_argument(
        "--iterations", type=int, default=150, help="trials per controller (default 150)"
    )
    c.add_argument("--out", help="output folder (default: runs/compare/TASK)")
    c.add_argument(
        "--controllers",
        help="comma-separated subset of: "
        + ", ".join(CONTROLLERS)
        + " (default: all), and controllers from outside the package: an installed "
        "plugin's name or an import path module:factory",
    )
    c.add_argument("--quiet", action="store_true", help="no per-controller lines")
    c.set_defaults(func=cmd_compare)
    return c
