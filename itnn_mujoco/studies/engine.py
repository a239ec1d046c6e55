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

Why Ray core (actors) and not Ray Tune: a cell is a whole training run whose
unit of resume is the cell itself (its row file), and whose result is one
row computed at its end, not a stream of reported metrics. Tune's resume
(``Tuner.restore``) keeps its own experiment state beside ours and re-runs
unfinished trials from its checkpoints, its result table is the last
reported metrics of each trial, and each trial is an actor with its own
session and storage syncing: more machinery, a second source of truth and
seconds of overhead per cell, for nothing a cell needs (there is no search:
the cells are listed up front). The cells run on Ray actors, one per slot
(``num_cpus=1``: one per CPU of the local instance or of the cluster), each
given the next cell when it finishes one: a worker starts, imports MuJoCo and
loads the compiled kernel once per sweep, not once per cell, which on short
cells (seconds) is what parallel efficiency hinges on. The same function runs
serially without Ray.

Each row says where its cell ran: ``node``, the Ray node id (None for a cell
run in this process). On a cluster the rows come back to the driver (the table
is complete on the driver's machine, under its ``root``); the run folders are
written where each cell ran: give every node the same ``root`` on a shared file
system to have them in one place.

Token authentication (on by default since Ray 2.61): joining a cluster needs
its token on the driver, from any of Ray's sources (``RAY_AUTH_TOKEN``,
``RAY_AUTH_TOKEN_PATH``, ``~/.ray/auth_token``; docs/cluster.md). A local
instance gets a token made for it, held in this process's environment for the
instance's lifetime, unless one is set up: nothing is written to the home folder.

Size: about 760 lines: the resumable table, the serial path, the warm Ray actors and
the cluster checks (address, token) share the cell's key and row; apart, each would
re-derive them.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import sys
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from itnn_mujoco.atomic import atomic_open, atomic_path
from itnn_mujoco.errors import ClusterError, ConfigError
from itnn_mujoco.studies.sweep import Cell, SweepSpec, run_cell
from itnn_mujoco.training.result import json_safe

__all__ = [
    "assemble",
    "cell_rows",
    "check_address",
    "check_root",
    "read_table",
    "run_sweep",
    "sweep_dir",
    "token_source",
]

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
            With ``address``: at most this many cells at once (default: one per
            CPU of the cluster).
        address: join this Ray cluster (``HOST:PORT``) instead of starting one.
        retry_failed: run the cells whose row says ``failed`` again.
        progress: a progress bar (cells done / running / failed).
        only: run only these cell ids (the table still holds every finished row).
        log: called with one line per finished cell.

    Raises:
        ConfigError: ``root`` is (or lies under) a file; ``address`` is not HOST:PORT.
        ClusterError: nothing answers at ``address``, or the cluster refuses this
            machine's token. Nothing is written then.
        KeyboardInterrupt: after Ctrl-C, once the finished cells are saved.
    """
    folder = sweep_dir(spec, root)
    check_root(folder, root)
    if address is not None:
        check_address(address)
    cells_dir = folder / "cells"
    done = cell_rows(spec, root)
    todo = [
        c
        for c in spec.cells
        if (c.id not in done or (retry_failed and done[c.id].get("status") == "failed"))
        and (only is None or c.id in only)
    ]
    serial = address is None and (workers == 1 or (workers is None and len(todo) == 1))
    with contextlib.ExitStack() as stack:
        slots = 0
        if todo and not serial:
            # connect (or start Ray) before anything is written: a cluster that cannot be
            # reached, or refuses the token, leaves no folder behind
            slots = stack.enter_context(_ray_session(workers, address))
        cells_dir.mkdir(parents=True, exist_ok=True)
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
            elif serial:
                for cell in todo:
                    state["running"] = 1
                    show()
                    finished(cell, {**run_cell(cell, folder / cell.id), "node": None})
            else:
                _run_on_ray(todo, folder, slots, finished, state, show)
        finally:
            if bar is not None:
                bar.close()
            table = assemble(spec, root)
    return table


def check_root(folder: str | Path, root: str | Path, option: str = "--root") -> None:
    """``folder`` (under ``root``) is a folder or can be made one by this user.

    Raises:
        ConfigError: a part of it is a file, or the first existing part is not writable.
    """
    p = Path(folder)
    for q in (p, *p.parents):
        if not q.exists():
            continue
        if not q.is_dir():
            where = "it is a file" if q == Path(root) else f"{q} is a file"
            raise ConfigError(option, str(root), f"a folder for the sweep's results ({where})")
        if q != p and not os.access(q, os.W_OK | os.X_OK):
            raise ConfigError(
                option, str(root), f"a folder this user can write in ({q} is not writable)"
            )
        return


_ADDRESS = re.compile(
    r"^(?P<host>[A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?):(?P<port>[0-9]{1,5})$"
)


def check_address(address: str, *, timeout: float = 10.0) -> tuple[str, int]:
    """``address`` is HOST:PORT and a Ray head's GCS answers there within ``timeout``
    seconds: a TCP connect, then the first frame of its gRPC (HTTP/2) server. Ray's own
    connect retries for minutes before it gives up, on a closed port as on one where
    something else listens (the dashboard's port, say).

    Raises:
        ConfigError: not HOST:PORT.
        ClusterError: an unknown host, a refused connection, no answer in time, or an
            answer that is not a gRPC server's.
    """
    import socket

    m = _ADDRESS.match(address) if isinstance(address, str) else None
    if m is None or not 1 <= int(m["port"]) <= 65535:
        raise ConfigError(
            "--address", address, "HOST:PORT of a Ray head (its GCS port), e.g. 10.0.0.5:6379"
        )
    host, port = m["host"], int(m["port"])
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            # TLS (RAY_USE_TLS) starts with the client's hello: no plain HTTP/2 to look for
            if os.environ.get("RAY_USE_TLS", "0").lower() not in ("1", "true"):
                _expect_http2(sock, address, timeout)
    except socket.gaierror as exc:
        raise ClusterError(f"--address {address}: unknown host {host!r} ({exc.strerror})") from None
    except TimeoutError:
        raise ClusterError(
            f"--address {address}: no answer within {timeout:.0f} s: is a Ray head running there "
            "and the port open to this machine? (docs/cluster.md)"
        ) from None
    except OSError as exc:
        raise ClusterError(
            f"--address {address}: no Ray head listens there ({exc.strerror or exc}): start one "
            f"with `ray start --head --port {port}` or give its address (docs/cluster.md)"
        ) from None
    return host, port


# an HTTP/2 client's connection preface and an empty SETTINGS frame (RFC 9113, 3.4)
_H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"


def _expect_http2(sock: Any, address: str, timeout: float) -> None:
    """The server at ``sock`` opens with an HTTP/2 SETTINGS frame, as a gRPC server (the
    GCS) does: a frame header of 9 bytes whose fourth byte, the type, is 4."""
    sock.settimeout(timeout)
    sock.sendall(_H2_PREFACE)
    head = b""
    while len(head) < 9:
        chunk = sock.recv(9 - len(head))
        if not chunk:
            break
        head += chunk
    if len(head) < 9 or head[3] != 4:
        if head:  # the rest of its first line, to show it
            with contextlib.suppress(OSError):
                sock.settimeout(1.0)
                head += sock.recv(64)
        said = (
            f"it answered {head.splitlines()[0][:40].decode('ascii', 'replace')!r}"
            if head
            else "it closed the connection"
        )
        raise ClusterError(
            f"--address {address}: what listens there is not a Ray head's GCS port ({said}): "
            "give the port of `ray start --head --port` (6379 by default; docs/cluster.md)"
        )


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


# ------------------------------------------------------------------ Ray: token, session
_DEFAULT_TOKEN = Path(".ray") / "auth_token"


def token_source() -> str | None:
    """Where this process's Ray token comes from, in Ray's order (``RAY_AUTH_TOKEN``,
    the file ``RAY_AUTH_TOKEN_PATH`` names, ``~/.ray/auth_token``); None: no token.

    Raises:
        ConfigError: ``RAY_AUTH_TOKEN_PATH`` names a file that cannot be read or is empty
            (Ray itself aborts the process then).
    """
    if os.environ.get("RAY_AUTH_TOKEN"):
        return "RAY_AUTH_TOKEN"
    path = os.environ.get("RAY_AUTH_TOKEN_PATH")
    if path:
        try:
            ok = bool(Path(path).read_text().strip())
        except (OSError, UnicodeDecodeError) as exc:
            reason = exc.strerror if isinstance(exc, OSError) else "not text"
            raise ConfigError(
                "RAY_AUTH_TOKEN_PATH", path, f"a readable file holding the Ray token ({reason})"
            ) from None
        if not ok:
            raise ConfigError("RAY_AUTH_TOKEN_PATH", path, "a file holding the Ray token (empty)")
        return f"RAY_AUTH_TOKEN_PATH={path}"
    home = Path(os.path.expanduser("~"))
    return str(home / _DEFAULT_TOKEN) if (home / _DEFAULT_TOKEN).is_file() else None


def _forget_cached_token() -> None:
    """Ray's token loader keeps the first token a process read: a second ``ray.init`` in
    the same process (another sweep, another cluster, another token) must read it again.
    Only ever called while Ray is not initialized."""
    try:
        from ray._raylet import AuthenticationTokenLoader
    except ImportError:  # a Ray without token authentication
        return
    AuthenticationTokenLoader.instance().reset_cache()


@contextlib.contextmanager
def _local_token() -> Iterator[None]:
    """A token for a local Ray instance that lives as long as it, in this process's
    environment (which the instance's processes inherit), when no token is set up.

    Without it ``ray.init()`` writes a token to ``~/.ray/auth_token``, silently, and
    leaves it there. A token set up by the user (any of Ray's sources) is used as is.
    """
    if os.environ.get("RAY_AUTH_MODE", "token") != "token" or token_source() is not None:
        yield
        return
    import secrets

    os.environ["RAY_AUTH_TOKEN"] = secrets.token_hex(32)
    try:
        yield
    finally:
        os.environ.pop("RAY_AUTH_TOKEN", None)


@contextlib.contextmanager
def _environment(values: dict[str, str]) -> Iterator[None]:
    """``values`` set in this process's environment for the block, then restored."""
    before = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


@contextlib.contextmanager
def _ray_session(workers: int | None, address: str | None) -> Iterator[int]:
    """Ray, started locally (``workers`` CPUs) or joined at ``address``, for one sweep;
    yields how many cells may run at once. Shut down at the end if started here.

    Raises:
        ClusterError: the cluster refuses this machine's token (or it has none), or
            cannot be joined, or has no CPU.
    """
    import ray

    if ray.is_initialized():  # a caller's own Ray session (a script, a notebook): use it
        yield _slots(ray, workers, address)
        return
    kw: dict[str, Any] = dict(
        include_dashboard=False,
        log_to_driver=False,
        configure_logging=True,
        logging_level="ERROR",
    )
    with contextlib.ExitStack() as stack:
        _forget_cached_token()
        if address is None:
            stack.enter_context(_local_token())
            # a local instance's workers inherit this environment: no runtime_env, whose
            # per-worker set-up made each worker ready ≈ 8 s later on a loaded 2-core machine
            stack.enter_context(_environment(_ray_runtime_env()["env_vars"]))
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
            source = token_source()
            try:
                ray.init(address=address, runtime_env=_ray_runtime_env(), **kw)
            except getattr(ray.exceptions, "AuthenticationError", ()) as exc:
                raise ClusterError(_refused(address, source, exc)) from None
            except ConnectionError as exc:
                raise ClusterError(
                    f"--address {address}: cannot join the Ray cluster ({exc})"
                ) from None
        stack.callback(ray.shutdown)
        yield _slots(ray, workers, address)


def _refused(address: str, source: str | None, exc: Exception) -> str:
    if source is None:
        return (
            f"--address {address}: this machine has no Ray token, and the cluster requires one: "
            "copy the head's token (`ray get-auth-token` on the head) to a file and set "
            "RAY_AUTH_TOKEN_PATH to it, or to ~/.ray/auth_token (docs/cluster.md)"
        )
    return (
        f"--address {address}: the cluster refused this machine's Ray token (from {source}): "
        "give the driver the token the head was started with (`ray get-auth-token` on the "
        "head; docs/cluster.md)"
    )


def _slots(ray: Any, workers: int | None, address: str | None) -> int:
    cpus = int(ray.cluster_resources().get("CPU", 0))
    if cpus < 1:
        raise ClusterError(
            f"--address {address}: the Ray cluster has no CPU to run a cell on: join a node "
            f"with `ray start --address {address}` (docs/cluster.md)"
        )
    return min(cpus, workers) if workers else cpus


class _CellRunner:
    """A sweep's worker on Ray: an actor that runs one cell after another.

    One per slot, kept for the whole sweep: its process imports the package, MuJoCo and
    the compiled kernel once, not once per cell (a two-link cell of 150 trials lasts
    seconds, about what a fresh worker takes to start). A cell's row does not depend
    on the process it ran in: the serial path runs every cell in one process too.
    """

    def __init__(self) -> None:
        import ray

        # the modules every cell needs, imported while the driver is still submitting
        import itnn_mujoco.testbed.environment
        import itnn_mujoco.training.runner  # noqa: F401

        self.node = ray.get_runtime_context().get_node_id()

    def run(self, cell: Cell, run_dir: str) -> dict[str, Any]:
        """The cell's row, with the id of the Ray node it ran on (``node``)."""
        return {**run_cell(cell, Path(run_dir)), "node": self.node}


def _failed_row(cell: Cell, exc: Exception) -> dict[str, Any]:
    from itnn_mujoco.studies.sweep import FIGURES

    row = cell.identity()
    row.update({k: None for k in FIGURES})
    row.update(
        status="failed",
        message=f"{type(exc).__name__}: {str(exc).splitlines()[0][:500] if str(exc) else ''}",
        wall_time=None,
        node=None,
    )
    return row


def _run_on_ray(
    todo: list[Cell],
    folder: Path,
    slots: int,
    finished: Callable[[Cell, dict[str, Any]], None],
    state: dict[str, int],
    show: Callable[[], None],
) -> None:
    """Run ``todo`` on ``slots`` warm actors (:class:`_CellRunner`), a cell to each idle one.

    An actor whose process dies fails the cell it ran (a ``failed`` row); Ray restarts
    it for the next cell (``max_restarts``). Ctrl-C returns at once: the actors belong to
    this driver and end with it (no ``ray.cancel(force=True)``: racing a task that
    completes at that moment aborts the driver inside Ray's core worker, "Tried to
    complete task that was not pending", seen with Ray 2.61).
    """
    import collections

    import ray

    runner = ray.remote(num_cpus=1, max_restarts=-1, max_task_retries=0)(_CellRunner)
    idle = [runner.remote() for _ in range(min(slots, len(todo)))]
    queue = collections.deque(todo)
    pending: dict[Any, tuple[Any, Cell]] = {}
    while queue or pending:
        while idle and queue:
            actor, cell = idle.pop(), queue.popleft()
            ref = actor.run.remote(cell, str((folder / cell.id).resolve()))
            pending[ref] = (actor, cell)
        if len(pending) != state["running"]:
            state["running"] = len(pending)
            show()
        # a short timeout: Ctrl-C is seen within a second, not when a cell ends
        ready, _ = ray.wait(list(pending), num_returns=1, timeout=0.5)
        for ref in ready:
            actor, cell = pending.pop(ref)
            idle.append(actor)
            try:
                row = ray.get(ref)
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # the actor's process died, an error outside run_cell
                row = _failed_row(cell, exc)
            finished(cell, row)


# ------------------------------------------------------------------ command line
def cmd_sweep(args: Any) -> int:
    from itnn_mujoco.studies.sweep import load_sweep

    spec = load_sweep(
        args.spec, iterations=args.iterations, controllers=getattr(args, "controller", None)
    )
    if args.workers is not None and args.workers < 1:
        raise ConfigError("--workers", args.workers, "an integer ≥ 1")
    folder = sweep_dir(spec, args.root)
    # the cheap checks before the first line: a bad --root or --address is one error line
    check_root(folder, args.root)
    if args.address:
        token_source()
        check_address(args.address)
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
    s.add_argument(
        "--address",
        help="join this Ray cluster (HOST:PORT of its head) instead of starting one; "
        "the driver needs the cluster's token (RAY_AUTH_TOKEN_PATH, docs/cluster.md)",
    )
    s.add_argument(
        "--workers",
        type=int,
        help="parallel cells on this machine (default: every core; 1: no Ray); "
        "with --address: at most N cells at once (default: one per CPU of the cluster)",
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
