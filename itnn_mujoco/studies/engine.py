"""The sweep engine: run a sweep's cells on Ray (or in this process), resumably.

    table = run_sweep(load_sweep("suite"))                  # local Ray, every core
    table = run_sweep(spec, address="10.0.0.5:6379")        # an existing cluster
    table = run_sweep(spec, workers=1)                      # serially, no Ray

Everything lands in ``runs/sweeps/<name>/``: one folder per cell (the run
folder ``train`` writes: ``summary.json``, ``trials.csv``, ``checkpoint.npz``,
``error_decay.png``), ``cells/<cell>.json`` (the cell's row, written
atomically by the driver when the cell ends), and the assembled
``table.csv``, ``table.parquet`` and ``summary.md``.

Resumable: a cell whose row file exists with the same key (a digest of its
task, controller, seed and iterations, the arm's model file, this package's
code and the MuJoCo and numpy versions: ``Cell.key``) is not run again; a
changed cell is.
Fault-tolerant: a cell that raises, or whose worker dies, gets a row with
``status = failed`` and the message; it does not stop the others (run again
with ``retry_failed`` to retry them). Ctrl-C cancels the running cells,
writes the table of the finished ones and raises ``KeyboardInterrupt``; a
killed driver loses only the running cells (their rows are not written).

Why Ray core tasks and not Ray Tune: a cell is a whole training run whose
unit of resume is the cell itself (its row file), and whose result is one
row computed at its end, not a stream of reported metrics. Tune's resume
(``Tuner.restore``) keeps its own experiment state beside ours and re-runs
unfinished trials from its checkpoints, its result table is the last
reported metrics of each trial, and each trial is an actor with its own
session and storage syncing: more machinery, a second source of truth and
seconds of overhead per cell, for nothing a cell needs (there is no search:
the cells are listed up front). ``ray.remote`` tasks with ``num_cpus=1``
give exactly the scheduling needed, locally and on a cluster, and the same
function runs serially without Ray.

On a cluster the rows come back to the driver (the table is complete on the
driver's machine); the run folders are written where each cell ran: give
every node the same ``root`` on a shared file system to have them in one place.
"""

from __future__ import annotations

import json
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from itnn_mujoco.atomic import atomic_open, atomic_path
from itnn_mujoco.studies.sweep import Cell, SweepSpec, run_cell
from itnn_mujoco.training.result import json_safe

__all__ = ["assemble", "cell_rows", "read_table", "run_sweep", "sweep_dir"]

DEFAULT_ROOT = Path("runs") / "sweeps"


def sweep_dir(spec: SweepSpec, root: str | Path = DEFAULT_ROOT) -> Path:
    return Path(root) / spec.name


def _write_row(path: Path, row: dict[str, Any]) -> None:
    """Write a row file atomically; Ctrl-C and SIGTERM wait until it is written."""
    import signal
    import threading

    text = json.dumps(json_safe(row), indent=1, allow_nan=False) + "\n"
    path.parent.mkdir(parents=True, exist_ok=True)
    main = threading.current_thread() is threading.main_thread()
    if main:
        old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        with atomic_open(path) as fh:
            fh.write(text)
    finally:
        if main:
            signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _read_row(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def cell_rows(spec: SweepSpec, root: str | Path = DEFAULT_ROOT) -> dict[str, dict[str, Any]]:
    """The finished rows of ``spec`` on disk, by cell id (stale or unreadable ones left out)."""
    out = {}
    cells_dir = sweep_dir(spec, root) / "cells"
    for cell in spec.cells:
        row = _read_row(cells_dir / f"{cell.id}.json")
        if row is not None and row.get("key") == cell.key:
            out[cell.id] = row
    return out


def assemble(spec: SweepSpec, root: str | Path = DEFAULT_ROOT) -> Any:
    """Write ``table.csv``, ``table.parquet`` and ``summary.md`` from the row files.

    Returns the table (a pandas DataFrame, one row per finished cell, in the
    spec's order).
    """
    import pandas as pd

    from itnn_mujoco.studies.report import summary_markdown

    folder = sweep_dir(spec, root)
    folder.mkdir(parents=True, exist_ok=True)
    rows = cell_rows(spec, root)
    # the label is the spec's name for the case, not a figure: a relabelled case
    # keeps its finished rows and shows its new label
    ordered = [dict(rows[c.id], label=c.label) for c in spec.cells if c.id in rows]
    table = _typed(pd.DataFrame(ordered))
    for name, write in (
        ("table.csv", lambda p: table.to_csv(p, index=False)),
        ("table.parquet", lambda p: table.to_parquet(p, index=False)),
        ("summary.md", lambda p: Path(p).write_text(summary_markdown(spec, table))),
    ):
        with atomic_path(folder / name) as tmp:
            write(tmp)
    return table


_INT_COLUMNS = (
    "variant",
    "seed",
    "iterations",
    "trials",
    "converged_iteration",
    "late_full",
    "saturated_before",
    "saturated_after",
    "bursts",
    "faults",
)
_FLOAT_COLUMNS = (
    "pick_x",
    "pick_y",
    "place_x",
    "place_y",
    "shift_x",
    "shift_y",
    "shift_z",
    "mass",
    "speed",
    "final_rms",
    "final_max",
    "late_rms",
    "worst_after",
    "box_error",
    "peak_torque_ratio",
    "eval_rms",
    "eval_max",
    "eval_box_error",
    "level",
    "wall_time",
)


def _typed(table: Any) -> Any:
    """Columns with one dtype each (nullable integers, floats with NaN for empty)."""
    import pandas as pd

    for c in _INT_COLUMNS:
        if c in table:
            table[c] = pd.array(
                [None if v is None or v != v else int(v) for v in table[c]], dtype="Int64"
            )
    for c in _FLOAT_COLUMNS:
        if c in table:
            table[c] = pd.to_numeric(table[c], errors="coerce").astype("float64")
    return table


def read_table(folder: str | Path) -> Any:
    """A sweep's table (pandas), from its folder."""
    import pandas as pd

    return pd.read_parquet(Path(folder) / "table.parquet")


def _cell_worker(cell: Cell, run_dir: str) -> dict[str, Any]:
    """What a Ray worker runs (its own process: models built here, never shipped)."""
    return run_cell(cell, Path(run_dir))


def run_sweep(
    spec: SweepSpec,
    *,
    root: str | Path = DEFAULT_ROOT,
    workers: int | None = None,
    address: str | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    only: Sequence[str] | None = None,
    log: Callable[[str], None] | None = None,
) -> Any:
    """Run every unfinished cell of ``spec`` and return the assembled table.

    Args:
        spec: the sweep (:func:`~itnn_mujoco.studies.sweep.load_sweep`).
        root: folder of sweep folders (the sweep goes to ``root/<name>``).
        workers: parallel cells on a local Ray instance (default: every core);
            1 runs the cells one after the other in this process, without Ray.
        address: join this Ray cluster (``HOST:PORT``) instead of starting one.
        retry_failed: run the cells whose row says ``failed`` again.
        progress: a progress bar (cells done / running / failed).
        only: run only these cell ids (the table still holds every finished row).
        log: called with one line per finished cell.

    Raises:
        KeyboardInterrupt: after Ctrl-C, once the finished cells are saved.
    """
    folder = sweep_dir(spec, root)
    cells_dir = folder / "cells"
    cells_dir.mkdir(parents=True, exist_ok=True)
    done = cell_rows(spec, root)
    todo = [
        c
        for c in spec.cells
        if (c.id not in done or (retry_failed and done[c.id].get("status") == "failed"))
        and (only is None or c.id in only)
    ]
    failed = sum(1 for r in done.values() if r.get("status") == "failed")
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(
            total=len(spec.cells),
            initial=len(spec.cells) - len(todo),
            unit="cell",
            dynamic_ncols=True,
            file=sys.stderr,
        )
    state = {"running": 0, "failed": failed}

    def show() -> None:
        if bar is not None:
            bar.set_postfix_str(f"running {state['running']}, failed {state['failed']}")

    def finished(cell: Cell, row: dict[str, Any]) -> None:
        # the key this process asked for (its code digest, taken once: a worker started
        # later, or on another machine, must not stamp the row with another one)
        row = {**row, "key": cell.key}
        _write_row(cells_dir / f"{cell.id}.json", row)
        if row.get("status") != "ok":
            state["failed"] += row.get("status") == "failed"
        if log is not None:
            log(_line(row))
        if bar is not None:
            bar.update(1)
        show()

    try:
        if not todo:
            pass
        elif address is None and (workers == 1 or (workers is None and len(todo) == 1)):
            for cell in todo:
                state["running"] = 1
                show()
                finished(cell, run_cell(cell, folder / cell.id))
        else:
            _run_on_ray(todo, folder, workers, address, finished, state, show)
    finally:
        if bar is not None:
            bar.close()
        table = assemble(spec, root)
    return table


def _line(row: dict[str, Any]) -> str:
    if row.get("status") != "ok":
        return f"{row['cell']}: {row['status']}: {row.get('message', '')}"
    late = row.get("late_rms")
    late = f"{late:.3g} rad" if late is not None else "— (no full trial among the last ones)"
    return (
        f"{row['cell']}: converged {row.get('converged_iteration')}, late RMS {late}, "
        f"{row.get('wall_time') or 0:.1f} s"
    )


def _ray_runtime_env() -> dict[str, Any]:
    """Workers import this very package (the driver's), with MuJoCo set up headless."""
    import itnn_mujoco

    pkg_parent = str(Path(itnn_mujoco.__file__).resolve().parents[1])
    path = os.environ.get("PYTHONPATH", "")
    parts = [pkg_parent] + [p for p in path.split(os.pathsep) if p and p != pkg_parent]
    return {
        "env_vars": {
            "PYTHONPATH": os.pathsep.join(parts),
            "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        }
    }


def _run_on_ray(
    todo: list[Cell],
    folder: Path,
    workers: int | None,
    address: str | None,
    finished: Callable[[Cell, dict[str, Any]], None],
    state: dict[str, int],
    show: Callable[[], None],
) -> None:
    import ray

    started = not ray.is_initialized()
    if started:
        kw: dict[str, Any] = dict(
            include_dashboard=False,
            log_to_driver=False,
            runtime_env=_ray_runtime_env(),
            configure_logging=True,
            logging_level="ERROR",
        )
        if address is None:
            # Ray lowers its workers' priority (niceness 15) by default: a sweep's cells then
            # starve beside any other work. Workers keep the driver's priority here (start
            # the sweep with `nice` to lower it); a cluster sets it at `ray start`.
            ray.init(
                address="local",
                num_cpus=workers or os.cpu_count(),
                _system_config={"worker_niceness": 0},
                **kw,
            )
        else:
            ray.init(address=address, **kw)
    pending: dict[Any, Cell] = {}
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_cell_worker)
        pending = {remote.remote(c, str((folder / c.id).resolve())): c for c in todo}
        cpus = int(ray.cluster_resources().get("CPU", 1))
        while pending:
            running = min(len(pending), cpus)
            if running != state["running"]:
                state["running"] = running
                show()
            # a short timeout: Ctrl-C is seen within a second, not when a cell ends
            ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
            if not ready:
                continue
            ref = ready[0]
            cell = pending.pop(ref)
            try:
                row = ray.get(ref)
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # a worker that died, an error outside run_cell
                row = cell.identity()
                from itnn_mujoco.studies.sweep import FIGURES

                row.update({k: None for k in FIGURES})
                row.update(
                    status="failed",
                    message=f"{type(exc).__name__}: {str(exc).splitlines()[0][:500]}",
                    wall_time=None,
                )
            finished(cell, row)
    except KeyboardInterrupt:
        # no ray.cancel(force=True) here: racing a task that completes at that moment it
        # aborts the driver inside Ray's core worker (a failed check, "Tried to complete
        # task that was not pending", seen with Ray 2.61), exit status 1 instead of 130.
        # The driver's exit ends the tasks it owns; the finished cells are on disk.
        raise
    finally:
        if started:
            ray.shutdown()


# ------------------------------------------------------------------ command line
def cmd_sweep(args: Any) -> int:
    from itnn_mujoco.studies.sweep import load_sweep

    spec = load_sweep(
        args.spec, iterations=args.iterations, controllers=getattr(args, "controller", None)
    )
    if args.workers is not None and args.workers < 1:
        from itnn_mujoco.errors import ConfigError

        raise ConfigError("--workers", args.workers, "an integer ≥ 1")
    folder = sweep_dir(spec, args.root)
    where = (
        f"Ray cluster {args.address}"
        if args.address
        else (
            "this process"
            if args.workers == 1
            else f"local Ray, {args.workers or os.cpu_count()} workers"
        )
    )
    print(f"itnn sweep: {spec.name}, {len(spec.cells)} cells on {where} -> {folder}")

    def _terminate(signum: int, frame: Any) -> None:  # SIGTERM: stop like Ctrl-C
        raise KeyboardInterrupt

    import signal

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        table = run_sweep(
            spec,
            root=args.root,
            workers=args.workers,
            address=args.address,
            retry_failed=args.retry_failed,
            progress=not args.quiet,
            log=None if args.quiet else _tqdm_write,
        )
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished cells are saved in {folder}; run the same command "
            "again to finish the sweep",
            file=sys.stderr,
        )
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    counts = table["status"].value_counts().to_dict() if len(table) else {}
    print(
        f"  {len(table)} of {len(spec.cells)} cells: "
        + ", ".join(f"{v} {k}" for k, v in counts.items())
    )
    print(f"  wrote {folder / 'table.csv'}, {folder / 'table.parquet'}, {folder / 'summary.md'}")
    return 0


def _tqdm_write(line: str) -> None:
    from tqdm import tqdm

    tqdm.write(line, file=sys.stderr)


def add_sweep_parser(subparsers: Any) -> Any:
    """Add ``itnn sweep SPEC.toml [--address HOST:PORT] [--workers N]`` to the CLI."""
    s = subparsers.add_parser(
        "sweep",
        help="run a sweep spec (tasks × variants × controllers × seeds) on Ray",
        description=(
            "Run every cell of a sweep spec (each one training run exactly as `itnn train`) "
            "on a local Ray instance using every core, or on a cluster with --address; "
            "finished cells are skipped when run again. Results in ROOT/NAME/: table.csv, "
            "table.parquet, summary.md and one run folder per cell."
        ),
    )
    s.add_argument("spec", help="sweep spec (TOML) or shipped spec name (suite, suite-short, …)")
    s.add_argument("--address", help="join this Ray cluster (HOST:PORT) instead of starting one")
    s.add_argument(
        "--workers",
        type=int,
        help="parallel cells on this machine (default: every core; 1: no Ray)",
    )
    s.add_argument("--iterations", type=int, help="trials per cell for every case (a quick look)")
    s.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="add a controller to every case (a plugin's name or an import path "
        "mypkg.module:factory; repeatable); the sweep is named SPEC+NAME",
    )
    s.add_argument("--root", default=str(DEFAULT_ROOT), help="folder of sweep folders")
    s.add_argument("--retry-failed", action="store_true", help="run failed cells again")
    s.add_argument("--quiet", action="store_true", help="no progress bar, no per-cell lines")
    s.set_defaults(func=cmd_sweep)
    return s
