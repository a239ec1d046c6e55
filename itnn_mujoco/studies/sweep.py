"""Sweeps: a spec file, the cells it expands to, and what one cell computes.

A sweep spec (TOML) names cases — a task file or a seeded family of task
variants (:mod:`itnn_mujoco.testbed.variant`), ``--set``-style overrides and
an optional grid of them — and the controllers, seeds and iteration counts
to run each with::

    name = "mine"
    iterations = 150            # trials per cell (a case may override)
    seeds = [0, 1]
    controllers = ["tuned", "paper", "computed_torque", "mypkg.pd:make"]

    [[cases]]
    name = "jaco"
    task = "jaco_pick_place"    # a shipped name or a path relative to this file
    set = ["controller.c=0.4"]  # overrides, as `itnn train --set`
    grid = { "controller.threshold" = [0.1, 0.2] }   # one cell per value (product)
    variants = { count = 8, seed = 1, mass = [0.1, 0.6], speed = [1.0, 1.3] }

The cells are the product case × variant × grid point × controller × seed.
A cell is one training run exactly as ``itnn train`` does it: a pure function
of (task, controller configuration, seed), :func:`run_cell` calls
:func:`~itnn_mujoco.training.runner.train` with ``RunSettings(seed,
iterations)`` into the cell's run folder. ``computed_torque`` and the other
other baselines run as ``itnn train --controller NAME`` does
(:func:`run_controller`), and so does a controller from outside the package:
an installed plugin's name or an import path ``module:factory`` (a path
``file.py:factory`` is relative to the spec's folder; docs/controllers.md).
Its rows name it as the spec does; its cell ids use its short form
(``factory``, ``file.factory``). A non-learning controller gives the same trial every
time (identical reset, deterministic physics): ``controller_iterations = {
computed_torque = 20 }`` gives it fewer trials than the learning cells.

A cell's row (:func:`cell_row`) holds its identity (case, task, variant
parameters, overrides, controller, seed, iterations) and its figures:

* ``converged_iteration``: first trial from which every trial is full and
  within Ω_D (empty if none);
* ``final_rms``: the RMS joint error of the run's final trial (as
  ``summary.json``'s ``final_rms_joint_error_rad``); ``late_rms``: the median
  RMS of the full trials among the last 15, ``late_full`` how many of them were
  full (:func:`~itnn_mujoco.training.figures.late_error`);
* ``worst_after``: the largest max joint error of the trials from
  ``converged_iteration`` on;
* ``saturated_before`` / ``saturated_after``: steps with a clipped torque
  in the trials before / from ``converged_iteration`` (never converged: all
  before, none after);
* ``bursts``: full trials whose RMS exceeds 3× the lowest RMS of the full
  trials among the 10 before them (:func:`~itnn_mujoco.training.figures.bursts`);
* ``faults``, ``first_fault``; ``wall_time`` (s);
* ``eval_full``, ``eval_rms``, ``eval_max``, ``eval_box_error``: the frozen
  evaluation trial after training (``itnn train``'s ``final_eval``);
* ``status``: ``ok``, ``infeasible`` (the variant's waypoints cannot be
  reached or its motion planned: ``message`` gives the planner's reason)
  or ``failed`` (the run raised: ``message`` gives the exception).

Size: the spec, its validation and the cell function (about 730 lines):
the spec's error messages need the same tables the cells are built from.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import json
import math
import re
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.errors import ConfigError, ItnnError, PlanningError
from itnn_mujoco.training.figures import LATE_TRIALS, bursts, late_error

__all__ = [
    "BASELINE_CONTROLLERS",
    "LATE",
    "NN_CONTROLLERS",
    "SPECS_DIR",
    "Cell",
    "SweepSpec",
    "cell_row",
    "expand",
    "load_sweep",
    "result_figures",
    "run_cell",
    "run_controller",
    "shipped_sweeps",
]

SPECS_DIR = Path(__file__).resolve().parent / "specs"
"""The shipped sweep specs (``itnn sweep suite`` finds ``specs/suite.toml``)."""
NN_CONTROLLERS = ("tuned", "paper")
"""The iterative NN controller: the task's settings, or their plain-paper counterpart."""
BASELINE_CONTROLLERS = ("computed_torque", "pd_gravity", "arimoto_ilc", "adaptive_rbf")
"""The baselines a cell can run instead (:mod:`itnn_mujoco.controllers.baselines`)."""
LATE = LATE_TRIALS
"""late_rms: the median RMS of the full trials among this many last trials."""

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+=-]*$")
_SPEC_KEYS = {
    "name",
    "description",
    "iterations",
    "seeds",
    "controllers",
    "record",
    "plot",
    "controller_iterations",
    "cases",
}
_CASE_KEYS = {
    "name",
    "label",
    "task",
    "set",
    "grid",
    "variants",
    "iterations",
    "seeds",
    "controllers",
    "note",
    "level",
    "unit",
}


@functools.cache
def code_digest() -> str:
    """A digest of what a cell's figures depend on besides its settings: the source of
    every module of this package, and the versions of MuJoCo and numpy (16 hex digits).

    Taken once per process, when first asked: the code this process runs. A file edited
    while a sweep runs does not change the keys of the cells that sweep writes (its
    finished cells stay its own); the next process sees the edit. The sweep specs
    (``studies/specs``) are left out: they list cells, and a cell's own settings are in
    its key already.
    """
    import mujoco

    root = Path(__file__).resolve().parents[1]  # the itnn_mujoco package
    specs = SPECS_DIR.resolve()
    h = hashlib.sha256(f"mujoco {mujoco.__version__} numpy {np.__version__}".encode())
    for path in sorted(root.rglob("*")):
        if path.is_relative_to(specs):
            continue
        if path.is_file() and path.suffix in (".py", ".toml", ".xml"):
            h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:16]


def _controller_digest(name: str) -> str | None:
    """A digest of a plugin controller's module file (None for the package's own: their
    code is in :func:`code_digest`), so that a cell of an edited plugin runs again."""
    if name in NN_CONTROLLERS or name in BASELINE_CONTROLLERS:
        return None
    from itnn_mujoco.controllers.registry import resolve

    file = resolve(name).origin
    return _file_digest(Path(file)) if file and Path(file).is_file() else None


def _file_digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class Cell:
    """One training run of a sweep.

    Attributes:
        id: the cell's folder name, ``CASE[-vI][-gJ]-CONTROLLER-sSEED``.
        case: the case's name; ``label`` its longer name (tables).
        task: the task, variant drawn and overrides applied.
        controller: ``tuned``, ``paper`` or a baseline's name.
        seed, iterations, record, plot: the run's settings.
        overrides: the ``--set`` items applied (case and grid point).
        variant: the variant's index (None: the base task), ``params`` its draws.
    """

    id: str
    case: str
    label: str
    task: Any
    controller: str
    seed: int
    iterations: int
    record: bool
    overrides: tuple[str, ...] = ()
    variant: int | None = None
    params: dict[str, float] = dataclasses.field(default_factory=dict)
    plot: bool = False  # error_decay.png in the run folder (no figure depends on it)
    level: float | None = None  # the case's size in a study (e.g. a noise level), `unit`
    unit: str = ""

    @property
    def key(self) -> str:
        """A digest of everything the cell's figures depend on (resume checks it).

        The controller settings enter in full, defaults included: a change of a
        default makes every cell stale, not only those whose task names the key.
        So does a change of the code that computes it (:func:`code_digest`): a
        cell finished by other code, or on another MuJoCo or numpy, runs again.
        """
        model = Path(self.task.robot.model) if self.task.robot.model else None
        doc = {
            "code": code_digest(),
            # the arm's model file itself (the task names only its path)
            "model": _file_digest(model) if model is not None and model.is_file() else None,
            "task": self.task.to_mapping(),
            "settings": self.task.controller.to_mapping(),
            "controller": self.controller,
            "controller_code": _controller_digest(self.controller),
            "seed": self.seed,
            "iterations": self.iterations,
            "record": self.record,
        }
        text = json.dumps(doc, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def identity(self) -> dict[str, Any]:
        """The row's identity columns."""
        out: dict[str, Any] = {
            "cell": self.id,
            "case": self.case,
            "label": self.label,
            "task": self.task.name,
            "variant": self.variant,
            "controller": self.controller,
            "seed": self.seed,
            "iterations": self.iterations,
            "overrides": " ".join(self.overrides),
        }
        for k in ("pick_x", "pick_y", "place_x", "place_y", "shift_x", "shift_y", "shift_z"):
            out[k] = self.params.get(k)
        out["mass"] = self.params.get("mass")
        out["speed"] = self.params.get("speed")
        out["level"] = self.level
        out["unit"] = self.unit
        out["key"] = self.key
        return out


@dataclasses.dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep spec: its name, source file and cells."""

    name: str
    description: str
    source: Path | None
    cells: tuple[Cell, ...]
    cases: tuple[dict[str, Any], ...]

    def cell(self, cell_id: str, *, learning: bool = False) -> Cell:
        """The cell named ``cell_id`` (``learning``: it must be a tuned or paper cell).

        Raises:
            ConfigError: no such cell, or a baseline's where a learning one is asked for.
        """
        cells = {c.id: c for c in self.cells}
        if cell_id not in cells:
            first = next(iter(cells), "none")
            raise ConfigError("cell", cell_id, f"a cell of sweep {self.name!r} (e.g. {first})")
        cell = cells[cell_id]
        if learning and cell.controller not in NN_CONTROLLERS:
            raise ConfigError(
                "cell", cell_id, f"a tuned or paper cell (a {cell.controller} cell does not learn)"
            )
        return cell


def shipped_sweeps() -> dict[str, Path]:
    """The sweep specs that ship with the package, by name."""
    return {p.stem: p for p in sorted(SPECS_DIR.glob("*.toml"))}


def _find_spec(path: str | Path) -> Path:
    p = Path(path).expanduser()
    if p.is_file():
        return p
    shipped = shipped_sweeps()
    if p.suffix == "" and len(p.parts) == 1 and p.name in shipped:
        return shipped[p.name]
    raise ConfigError(
        "sweep", str(path), "an existing sweep spec (TOML) or a shipped one: " + ", ".join(shipped)
    )


def load_sweep(
    path: str | Path, *, iterations: int | None = None, controllers: Any = ()
) -> SweepSpec:
    """Read a sweep spec and expand it into cells (tasks loaded, variants drawn).

    Args:
        path: a spec file or the name of a shipped spec (``"suite"``).
        iterations: overrides every case's iteration count (a quick look); the
            sweep is then named ``<name>-i<iterations>`` (its own folder).
        controllers: controllers added to every case (``itnn sweep --controller``: a
            plugin's name or an import path, relative to the working directory);
            the sweep is then named ``<name>+<short name>…`` (its own folder).

    Raises:
        ConfigError: a bad key or value (the message names the file and key), a
            task that does not load, a variant the task refuses.
    """
    file = _find_spec(path)
    try:
        data = tomllib.loads(file.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("<file>", str(file), f"a readable TOML file ({exc})", file) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("<file>", str(file), f"valid TOML ({exc})", file) from None
    added = []
    for c in controllers or ():
        where, colon, attr = c.rpartition(":")
        if colon and where.endswith(".py"):  # relative to where the command runs
            c = f"{Path(where).expanduser().resolve()}:{attr}"
        added.append(_controller_name(c, "--controller", Path.cwd(), None))
    if added:
        data = dict(data)
        top = data.get("controllers", ["tuned"])
        top = [top] if isinstance(top, str) else list(top)
        data["controllers"] = top + [c for c in added if c not in top]
        cases = []
        for case in data.get("cases") or []:
            if isinstance(case, dict) and "controllers" in case:
                own = case["controllers"]
                own = [own] if isinstance(own, str) else list(own)
                case = dict(case, controllers=own + [c for c in added if c not in own])
            cases.append(case)
        if isinstance(data.get("cases"), list):
            data["cases"] = cases
    spec = expand(data, source=file, iterations=iterations)
    if added:
        suffix = "".join(f"+{_controller_slug(c)}" for c in added)
        spec = dataclasses.replace(spec, name=f"{spec.name}{suffix}")
    if iterations is not None:
        spec = dataclasses.replace(spec, name=f"{spec.name}-i{iterations}")
    return spec


def _list(value: Any, key: str, kind: type, src: Path | None) -> list:
    if isinstance(value, kind):
        value = [value]
    if not isinstance(value, list) or not value or not all(isinstance(v, kind) for v in value):
        raise ConfigError(key, value, f"a non-empty list of {kind.__name__}", src)
    return value


def expand(
    data: dict[str, Any], *, source: Path | None = None, iterations: int | None = None
) -> SweepSpec:
    """The cells of a parsed spec (see the module docstring)."""
    from itnn_mujoco.testbed.overrides import apply_overrides
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.testbed.variant import VariantSpec, draw_variant

    src = source
    unknown = set(data) - _SPEC_KEYS
    if unknown:
        raise ConfigError(sorted(unknown)[0], "…", "one of " + ", ".join(sorted(_SPEC_KEYS)), src)
    name = data.get("name") or (src.stem if src else "")
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError("name", name, "a folder name (letters, digits, _ . - + =)", src)
    top_iter = data.get("iterations", 150)
    top_seeds = data.get("seeds", [0])
    top_ctrl = data.get("controllers", ["tuned"])
    record = data.get("record", False)
    plot = data.get("plot", False)
    for k, v in (("record", record), ("plot", plot)):
        if not isinstance(v, bool):
            raise ConfigError(k, v, "true or false", src)
    here = src.parent if src else Path.cwd()
    ctrl_iter = data.get("controller_iterations", {})
    if not isinstance(ctrl_iter, dict) or not all(
        k not in NN_CONTROLLERS and isinstance(v, int) and not isinstance(v, bool) and v >= 1
        for k, v in ctrl_iter.items()
    ):
        raise ConfigError(
            "controller_iterations",
            ctrl_iter,
            "a table of baseline = trials ≥ 1 (" + ", ".join(BASELINE_CONTROLLERS) + ", or a "
            "plugin controller's name)",
            src,
        )
    ctrl_iter = {
        _controller_name(k, "controller_iterations", here, src): v for k, v in ctrl_iter.items()
    }
    cases = data.get("cases")
    if not isinstance(cases, list) or not cases:
        raise ConfigError("cases", cases, "a non-empty array of [[cases]] tables", src)
    cells: list[Cell] = []
    seen: set[str] = set()
    slugs: dict[str, str] = {}  # a cell id's controller part → the controller
    for ci, case in enumerate(cases):
        key = f"cases[{ci}]"
        if not isinstance(case, dict):
            raise ConfigError(key, case, "a table", src)
        bad = set(case) - _CASE_KEYS
        if bad:
            raise ConfigError(
                f"{key}.{sorted(bad)[0]}", "…", "one of " + ", ".join(sorted(_CASE_KEYS)), src
            )
        cname = case.get("name")
        if not isinstance(cname, str) or not _NAME.match(cname):
            raise ConfigError(f"{key}.name", cname, "a case name (letters, digits, _ . - + =)", src)
        if cname in seen:
            raise ConfigError(f"{key}.name", cname, "a name no other case has", src)
        seen.add(cname)
        label = case.get("label", cname)
        task_ref = case.get("task")
        if not isinstance(task_ref, str):
            raise ConfigError(f"{key}.task", task_ref, "a task file or shipped task name", src)
        cand = here / task_ref
        base = load_task(cand if cand.is_file() else task_ref)
        sets = [str(s) for s in _list(case.get("set", []) or [""], f"{key}.set", str, src) if s]
        n_iter = iterations if iterations is not None else case.get("iterations", top_iter)
        if not isinstance(n_iter, int) or isinstance(n_iter, bool) or n_iter < 1:
            raise ConfigError(f"{key}.iterations", n_iter, "an integer ≥ 1", src)
        seeds = _list(case.get("seeds", top_seeds), f"{key}.seeds", int, src)
        if any(s < 0 for s in seeds):
            raise ConfigError(f"{key}.seeds", seeds, "integers ≥ 0", src)
        given = _list(case.get("controllers", top_ctrl), f"{key}.controllers", str, src)
        ctrls = [_controller_name(c, f"{key}.controllers", here, src) for c in given]
        for c in ctrls:
            slug = _controller_slug(c)
            if slugs.setdefault(slug, c) != c:
                raise ConfigError(
                    f"{key}.controllers",
                    c,
                    f"a controller whose short name {slug!r} no other one has "
                    f"({slugs[slug]!r} has it)",
                    src,
                )
        grid = case.get("grid", {})
        if not isinstance(grid, dict):
            raise ConfigError(f"{key}.grid", grid, "a table of KEY = [values]", src)
        axes = [
            [f"{k}={_toml_value(v)}" for v in _list(vals, f"{key}.grid.{k}", object, src)]
            for k, vals in grid.items()
        ]
        points = list(itertools.product(*axes)) if axes else [()]
        level, unit = case.get("level"), case.get("unit", "")
        if level is not None and (isinstance(level, bool) or not isinstance(level, int | float)):
            raise ConfigError(f"{key}.level", level, "a number (the case's size)", src)
        if not isinstance(unit, str):
            raise ConfigError(f"{key}.unit", unit, "a string", src)
        vtable = case.get("variants")
        if vtable is not None:
            if not isinstance(vtable, dict):
                raise ConfigError(f"{key}.variants", vtable, "a table", src)
            vspec = VariantSpec.from_mapping(vtable, source=src, prefix=f"{key}.variants")
            indices: list[int | None] = list(range(vspec.first, vspec.first + vspec.count))
        else:
            vspec, indices = None, [None]
        for vi in indices:
            if vi is None:
                vtask, params = base, {}
            else:
                try:
                    v = draw_variant(base, vspec, vi, where=f"{key} ({cname})")
                except ConfigError as exc:
                    if exc.source is not None:
                        raise
                    raise ConfigError(exc.key, exc.value, exc.expected, src) from None
                vtask, params = v.task, v.params
            for gi, point in enumerate(points):
                over = (*sets, *point)
                task = apply_overrides(vtask, list(over))
                if vi is not None:
                    task = task.replace(name=vtask.name)
                for ctrl in ctrls:
                    for seed in seeds:
                        cid = cname
                        cid += f"-v{vi}" if vi is not None else ""
                        cid += f"-g{gi}" if len(points) > 1 else ""
                        cid += f"-{_controller_slug(ctrl)}-s{seed}"
                        cells.append(
                            Cell(
                                cid,
                                cname,
                                label,
                                task,
                                ctrl,
                                seed,
                                min(n_iter, ctrl_iter.get(ctrl, n_iter)),
                                record,
                                tuple(over),
                                vi,
                                params,
                                plot,
                                None if level is None else float(level),
                                unit,
                            )
                        )
    return SweepSpec(name, str(data.get("description", "")), src, tuple(cells), tuple(cases))


def _controller_name(value: str, key: str, here: Path, src: Path | None) -> str:
    """A spec's controller as a cell holds it: ``tuned``, ``paper``, a registry name, an
    installed plugin's name or ``module:factory`` (a ``file.py:factory`` made absolute,
    relative to the spec's folder, so that a worker anywhere finds it)."""
    from itnn_mujoco.controllers.registry import resolve

    if value in NN_CONTROLLERS:
        return value
    where, colon, attr = value.rpartition(":")
    if colon and where.endswith(".py") and not Path(where).is_absolute():
        value = f"{(here / where).resolve()}:{attr}"
    try:
        kind = resolve(value)
    except ConfigError as exc:
        expected = (
            "tuned, paper, " + exc.expected.removeprefix("one of ")
            if exc.expected.startswith("one of ")
            else exc.expected
        )
        raise ConfigError(key, value, expected, src) from None
    if kind.takes_config:  # nn, law11: the spec says tuned or paper
        raise ConfigError(key, value, "tuned or paper for the NN controller", src)
    return kind.name


def _controller_slug(name: str) -> str:
    if name in NN_CONTROLLERS:
        return name
    from itnn_mujoco.controllers.registry import resolve

    return resolve(name).slug


def _toml_value(v: Any) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return repr(v)


# ------------------------------------------------------------------ one cell
def run_controller(
    task: Any,
    controller: str,
    settings: Any,
    *,
    run_dir: Path | None,
    env: Any = None,
) -> Any:
    """One run of ``controller`` on ``task``, exactly as ``itnn train`` makes it.

    ``tuned`` / ``paper``: ``itnn train --scheme``; a baseline: ``itnn train
    --controller NAME`` (:func:`~itnn_mujoco.training.runner.train` with
    ``controller=``).
    """
    from itnn_mujoco.training.runner import train

    if controller in NN_CONTROLLERS:
        cfg = task.controller.for_scheme(controller)
        return train(task, cfg, settings, run_dir=run_dir, env=env)
    return train(task, task.controller, settings, controller=controller, run_dir=run_dir, env=env)


def learning_setup(
    *, task: str, cell: str | None = None, spec: str = "suite", overrides: Any = ()
) -> tuple[Any, Any]:
    """The task and controller settings a diagnosis script trains: ``task`` (a file or
    shipped name), or, when given, the tuned or paper ``cell`` of the sweep ``spec``
    (a spec file or a shipped spec's name, as ``itnn sweep`` takes it); ``overrides``
    (``--set`` items) applied on top.

    Raises:
        ItnnError: an unknown task, cell or override, or a baseline's cell.
    """
    from itnn_mujoco.testbed.overrides import apply_overrides
    from itnn_mujoco.testbed.task import load_task

    if cell is None:
        loaded = apply_overrides(load_task(task), list(overrides))
        return loaded, loaded.controller
    found = load_sweep(spec).cell(cell, learning=True)
    loaded = apply_overrides(found.task, list(overrides))
    return loaded, loaded.controller.for_scheme(found.controller)


def instant_span(text: str, option: str, example: str) -> tuple[int, int, int]:
    """``FROM:TO@TRIAL`` of a diagnosis script's experiment option (``burst.py --hold``,
    ``clipped_step.py --drop``) as (FROM, TO, TRIAL).

    Raises:
        SystemExit: any other text, naming ``option`` and showing ``example``.
    """
    try:
        span, trial = text.split("@")
        lo, hi = (int(v) for v in span.split(":"))
        return lo, hi, int(trial)
    except ValueError:
        raise SystemExit(f"{option} {text}: expected FROM:TO@TRIAL, e.g. {example}") from None


def _infeasible(exc: ItnnError) -> bool:
    if isinstance(exc, PlanningError):
        return True
    return isinstance(exc, ConfigError) and (
        exc.key.startswith("waypoints") or exc.key.startswith("robot.max_")
    )


def run_cell(cell: Cell, run_dir: Path | None) -> dict[str, Any]:
    """Run one cell and return its row (identity + figures); never raises but on Ctrl-C.

    The row's figures depend only on (task, controller, seed, iterations): not on
    where or in which process it ran.
    """
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.training.runner import RunSettings

    t0 = time.perf_counter()
    row = cell.identity()
    settings = RunSettings(
        iterations=cell.iterations,
        scheme="paper" if cell.controller == "paper" else "tuned",
        seed=cell.seed,
        record=cell.record,
        plot=cell.plot,
    )
    try:
        env = make_environment(cell.task)
    except ItnnError as exc:
        row.update(_empty_figures())
        row["status"] = "infeasible" if _infeasible(exc) else "failed"
        row["message"] = str(exc)
        row["wall_time"] = time.perf_counter() - t0
        return row
    try:
        result = run_controller(cell.task, cell.controller, settings, run_dir=run_dir, env=env)
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        row.update(_empty_figures())
        row["status"] = "failed"
        row["message"] = f"{type(exc).__name__}: {exc}"
        row["wall_time"] = time.perf_counter() - t0
        return row
    row.update(result_figures(result))
    row["status"] = "ok"
    row["message"] = ""
    row["wall_time"] = time.perf_counter() - t0
    return row


FIGURES = (
    "trials",
    "converged_iteration",
    "final_rms",
    "final_max",
    "late_rms",
    "late_full",
    "worst_after",
    "saturated_before",
    "saturated_after",
    "bursts",
    "faults",
    "first_fault",
    "box_error",
    "peak_torque_ratio",
    "eval_full",
    "eval_rms",
    "eval_max",
    "eval_box_error",
)
"""The figure columns of a row (besides status, message, wall_time)."""


def _empty_figures() -> dict[str, Any]:
    return {k: None for k in FIGURES}


def _nan_none(v: float) -> float | None:
    return None if v is None or (isinstance(v, float) and math.isnan(v)) else float(v)


def result_figures(result: Any) -> dict[str, Any]:
    """The figure columns of a :class:`~itnn_mujoco.training.result.TrainingResult`."""
    recs = result.records
    summary = result.summary()
    conv = result.converged_iteration
    late = late_error(recs, LATE)
    after = recs[conv:] if conv is not None else []
    before = recs[:conv] if conv is not None else recs
    faults = [r for r in recs if r.fault]
    ev = result.final_eval
    return {
        "trials": len(recs),
        "converged_iteration": conv,
        "final_rms": summary["final_rms_joint_error_rad"],
        "final_max": summary["final_max_joint_error_rad"],
        "late_rms": late.median,
        "late_full": late.trials - late.not_full,
        "worst_after": max((r.max_joint_error for r in after), default=None),
        "saturated_before": int(sum(r.saturated for r in before)),
        "saturated_after": int(sum(r.saturated for r in after)) if conv is not None else None,
        "bursts": len(bursts(recs)),
        "faults": len(faults),
        "first_fault": f"trial {faults[0].iteration}: {faults[0].fault}" if faults else "",
        "box_error": _nan_none(summary["box_to_target_error_m"]),
        "peak_torque_ratio": _nan_none(summary["peak_torque_ratio"]),
        # the frozen evaluation trial train() runs after training (None without one)
        "eval_full": None if ev is None else bool(ev.full),
        "eval_rms": None if ev is None else _nan_none(ev.rms_joint_error),
        "eval_max": None if ev is None else _nan_none(ev.max_joint_error),
        "eval_box_error": None if ev is None else _nan_none(ev.box_error),
    }


def cell_row(cell: Cell, result: Any, wall_time: float = math.nan) -> dict[str, Any]:
    """The row of a cell whose run is ``result`` (e.g. read back from ``itnn train``)."""
    row = cell.identity()
    row.update(result_figures(result))
    row.update(status="ok", message="", wall_time=wall_time)
    return row
