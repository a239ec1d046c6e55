"""The ``itnn`` command line.

    itnn train [TASK.toml] [--iterations N] [--scheme tuned|paper] [--name NAME]
               [--set controller.c=0.4 ...] [--resume runs/NAME] [--live]
    itnn eval runs/NAME
    itnn view runs/NAME [--web]    (a run folder, or a folder of runs side by side)
    itnn compare [TASK.toml] [--iterations N]
    itnn demo                      (the synthetic plant, no MuJoCo)

Bad input (a task file, an option, a checkpoint) prints one message naming
the file, the key, the value and what was expected, and exits with 2
(:data:`~itnn_mujoco.errors.EXIT_BAD_INPUT`); a failure of the program exits
with 1 (an internal error prints its traceback, to be reported); Ctrl-C exits
with 130 after saving what the finished trials produced. A fault during
training (NaN, MuJoCo instability) is not an error: the trial is cut, a line
on stderr says so, and the run goes on.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import re
import signal
import sys
import tomllib
import traceback
from pathlib import Path
from typing import Any

from itnn_mujoco.errors import (
    EXIT_BAD_INPUT,
    EXIT_FAILURE,
    CheckpointError,
    ConfigError,
    ItnnError,
)

__all__ = ["EXIT_INTERRUPTED", "main"]

EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT)."""


def _parse_value(text: str) -> Any:
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


_KEY_PART = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


def _key_steps(key: str, value: str) -> list[str | int]:
    """``waypoints[1].hold`` → ``["waypoints", 1, "hold"]``."""
    steps: list[str | int] = []
    for part in key.split("."):
        m = _KEY_PART.match(part.strip())
        if m is None:
            raise ConfigError(
                f"--set {key}", value, "KEY=VALUE with a KEY like controller.c or waypoints[1].hold"
            )
        steps.append(m[1])
        steps += [int(i) for i in re.findall(r"\[(\d+)\]", m[2])]
    return steps


def apply_overrides(task: Any, overrides: list[str]) -> Any:
    """``key.sub=value`` overrides of a task (``waypoints[1].hold=0.2`` for an array of
    tables), validated like the task file."""
    if not overrides:
        return task
    from itnn_mujoco.testbed.task import task_from_mapping

    data = task.to_mapping()
    for item in overrides:
        if "=" not in item:
            raise ConfigError("--set", item, "KEY=VALUE, e.g. controller.c=0.4")
        key, value = item.split("=", 1)
        key, value = key.strip(), value.strip()
        steps = _key_steps(key, value)
        node: Any = data
        for j, step in enumerate(steps):
            last = j == len(steps) - 1
            if isinstance(step, int):
                if not isinstance(node, list):
                    raise ConfigError(f"--set {key}", value, "an index only into an array")
                if step >= len(node):
                    raise ConfigError(
                        f"--set {key}", value, f"an index below {len(node)} (the array's length)"
                    )
            elif not isinstance(node, dict):
                raise ConfigError(f"--set {key}", value, "a key inside a table")
            if last:
                node[step] = _parse_value(value)
            elif isinstance(step, int):
                node = node[step]
            else:
                node = node.setdefault(step, {})
    src = f"{task.source} with --set {' '.join(overrides)}" if task.source else "--set"
    return task_from_mapping(data, source=src)


def _print_summary(summary: dict, run_dir: Path | None) -> None:
    rows = [
        ("iterations", summary["iterations"]),
        ("converged_iteration", summary["converged_iteration"]),
        ("final RMS joint error (rad)", summary["final_rms_joint_error_rad"]),
        ("final max joint error (rad)", summary["final_max_joint_error_rad"]),
        ("final tool error (m)", summary["final_tool_error_m"]),
        ("box-to-target error (m)", summary["box_to_target_error_m"]),
        ("peak torque ratio", summary["peak_torque_ratio"]),
        ("faults", summary["faults"]),
        ("wall time (s)", summary["wall_time_s"]),
        ("simulated time (s)", summary["simulated_time_s"]),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        if isinstance(value, float):
            value = f"{value:.4g}"
        print(f"  {name:<{width}}  {value}")
    if run_dir is not None:
        print(f"  run folder: {run_dir}  (open its recording with `itnn view {run_dir}`)")


def _load_run(run_dir: Path) -> tuple[dict, dict, Any, Any]:
    """(arrays, meta, task, controller config) of a run folder's checkpoint.

    Raises:
        CheckpointError: no checkpoint, or one that lacks what a run needs.
    """
    from itnn_mujoco.core.config import ControllerConfig
    from itnn_mujoco.testbed.task import task_from_mapping
    from itnn_mujoco.training.checkpoint import load_checkpoint

    ckpt = run_dir / "checkpoint.npz"
    if run_dir.exists() and not run_dir.is_dir():
        raise ConfigError("run folder", str(run_dir), "a folder written by itnn train")
    arrays, meta = load_checkpoint(ckpt)
    try:
        task = task_from_mapping(meta["task_spec"], source=meta.get("task_source"))
        cfg = ControllerConfig.from_mapping(meta["config"], source=ckpt)
    except (KeyError, TypeError, AttributeError) as exc:
        raise CheckpointError(f"{ckpt}: incomplete checkpoint (no {exc})") from None
    return arrays, meta, task, cfg


def _fault_logger(quiet: bool) -> Any:
    """``on_trial`` callback: one line on stderr for each trial cut by a fault."""

    def on_trial(rec: Any) -> None:
        if not rec.fault:
            return
        msg = (
            f"itnn train: trial {rec.iteration}: fault at k={rec.reached}: {rec.fault}; "
            f"its samples from k={rec.reached} on are not learned, the run goes on"
        )
        if quiet:
            print(msg, file=sys.stderr)
        else:
            from tqdm import tqdm

            tqdm.write(msg, file=sys.stderr)

    return on_trial


def _check_run_name(name: str) -> None:
    if not name or name in (".", "..") or Path(name).name != name or "\\" in name:
        raise ConfigError("--name", name, "a folder name (no '/', not '.' or '..')")


def cmd_train(args: argparse.Namespace) -> int:
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.runner import RunSettings, train

    if args.resume:
        given = [
            opt
            for opt, value in (
                ("TASK", args.task),
                ("--set", args.set),
                ("--scheme", args.scheme),
                ("--seed", args.seed),
                ("--name", args.name),
                ("--record-every", args.record_every),
                ("--no-record", args.no_record or None),
                ("--overwrite", args.overwrite or None),
            )
            if value is not None
        ]
        if given:
            raise ConfigError(
                "--resume",
                args.resume,
                f"no {', '.join(given)}: a resumed run keeps the task and settings of its "
                "checkpoint (only --iterations may change)",
            )
        run_dir = Path(args.resume)
        _, meta, task, cfg = _load_run(run_dir)
        try:
            saved = dict(meta["settings"])
            if args.iterations is not None:
                saved["iterations"] = args.iterations
            settings = RunSettings(**saved)
        except (KeyError, TypeError) as exc:
            raise CheckpointError(
                f"{run_dir / 'checkpoint.npz'}: unreadable run settings ({exc})"
            ) from None
    else:
        scheme = args.scheme or "tuned"
        task = apply_overrides(load_task(args.task), args.set or [])
        settings = RunSettings(
            iterations=args.iterations if args.iterations is not None else 150,
            scheme=scheme,
            seed=args.seed if args.seed is not None else 0,
            record=not args.no_record,
            record_every=args.record_every if args.record_every is not None else 10,
        )
        cfg = task.controller.for_scheme(scheme)
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        name = args.name or f"{task.name}-{scheme}-{stamp}"
        _check_run_name(name)
        runs = Path(args.runs)
        if runs.exists() and not runs.is_dir():
            raise ConfigError("--runs", args.runs, "a folder for the run folders (this is a file)")
        run_dir = runs / name
        if run_dir.exists() and not run_dir.is_dir():
            raise ConfigError("--name", name, f"a new run name ({run_dir} is a file)")
        if (run_dir / "checkpoint.npz").exists() and not args.overwrite:
            raise ConfigError(
                "--name",
                name,
                f"a new run name ({run_dir} exists: use "
                f"--resume {run_dir} to continue it, or --overwrite)",
            )
    print(
        f"itnn train: task {task.name} ({task.source}), scheme {settings.scheme}, "
        f"{settings.iterations} trials -> {run_dir}"
    )
    if task.disturbances.active:
        print(f"  disturbances: {task.disturbances.describe()}")

    def _terminate(signum: int, frame: Any) -> None:  # SIGTERM: stop like Ctrl-C
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _terminate)
    web_viewer = None
    try:
        factory, web_viewer = _live(args, settings.record)
        result = train(
            task,
            cfg,
            settings,
            run_dir=run_dir,
            resume=bool(args.resume),
            progress=not args.quiet,
            on_trial=_fault_logger(args.quiet),
            recorder_factory=factory,
        )
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished trials are saved in {run_dir}; continue with "
            f"`itnn train --resume {run_dir}`",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        if web_viewer is not None:
            from itnn_mujoco.training.recording.viewer import stop_viewer

            stop_viewer(web_viewer)
    summary = json.loads((run_dir / "summary.json").read_text())
    _print_summary(summary, run_dir)
    del result
    return 0


# ------------------------------------------------------------------ live, view


def _check_port(option: str, port: int) -> None:
    if not 0 < port < 65536:
        raise ConfigError(option, port, "a TCP port in 1 … 65535")


def _live(args: argparse.Namespace, record: bool) -> tuple[Any, Any]:
    """``itnn train --live``: (recorder factory serving the recording, web-viewer process).

    The training process serves its recording over gRPC (beside the file) on
    ``--bind``:``--live-port``; a child ``rerun`` serves the web viewer on
    ``--web-port``, pointed at it. Without ``--live``: (None, None).
    """
    if not getattr(args, "live", False):
        return None, None
    if not record:
        raise ConfigError("--live", "--no-record", "a recorded run (drop --no-record)")
    _check_port("--live-port", args.live_port)
    _check_port("--web-port", args.web_port)
    from itnn_mujoco.training.recording import LiveServer, open_run_recording
    from itnn_mujoco.training.recording.viewer import start_viewer, wait_for_port, web_url

    live = LiveServer(args.bind, args.live_port)
    viewer = start_viewer([live.url], web=True, host=args.bind, web_port=args.web_port)

    def factory(*a: Any, **kw: Any) -> Any:
        run = open_run_recording(*a, live=live, **kw)  # the gRPC server starts here
        wait_for_port(args.bind, args.web_port, 30.0, viewer)
        print(f"  live: a viewer connects with `rerun --connect {live.url}`")
        print(f"  live: or open {web_url(args.bind, args.web_port, live.url)} in a browser")
        print("  live: the server stops with the run (Ctrl-C saves and stops)", flush=True)
        return run

    return factory, viewer


def cmd_view(args: argparse.Namespace) -> int:
    import tempfile

    from itnn_mujoco.training.recording.viewer import (
        find_recordings,
        start_viewer,
        stop_viewer,
        wait_for_port,
        web_url,
        write_comparison,
    )

    folder = Path(args.run)
    if not folder.exists():
        raise ConfigError("RUN_DIR", args.run, "a run folder (runs/NAME) or a folder of runs")
    _check_port("--port", args.port)
    _check_port("--web-port", args.web_port)
    recordings = find_recordings(folder)
    sources: list[Path] = list(recordings)
    tmp = None
    if len(recordings) > 1:  # a comparison or a sweep: their curves side by side, then each run
        tmp = Path(tempfile.mkdtemp(prefix="itnn-view-"))
        sources.insert(0, write_comparison(recordings, tmp / "comparison.rrd", root=folder))
    proc = None
    try:
        proc = start_viewer(
            sources, web=args.web, host=args.bind, port=args.port, web_port=args.web_port
        )
        print(f"itnn view: {len(recordings)} recording(s) in {folder}")
        if args.web:
            wait_for_port(args.bind, args.port, 30.0, proc)
            wait_for_port(args.bind, args.web_port, 30.0, proc)
            grpc = f"rerun+http://{args.bind}:{args.port}/proxy"
            print(f"  open {web_url(args.bind, args.web_port, grpc)} in a browser")
            print(f"  (or `rerun --connect {grpc}`); Ctrl-C stops the server", flush=True)
        return proc.wait()
    except KeyboardInterrupt:
        print("\nitnn view: stopped", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        if proc is not None:
            stop_viewer(proc)
        if tmp is not None:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)


def cmd_eval(args: argparse.Namespace) -> int:
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.training.runner import make_controller, run_trial

    run_dir = Path(args.run)
    arrays, _, task, cfg = _load_run(run_dir)
    env = make_environment(task)
    ctrl = make_controller(env, cfg)
    try:
        ctrl.load_state_dict(arrays)
    except (KeyError, ValueError) as exc:
        raise CheckpointError(
            f"{run_dir / 'checkpoint.npz'}: does not fit its task ({exc})"
        ) from None
    _, rec, _ = run_trial(env, ctrl, learn=False)
    doc = rec.to_mapping()
    doc["trained_iterations"] = int(arrays["iteration"])
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"itnn eval: {task.name}, networks after {doc['trained_iterations']} trials, frozen")
        for key in (
            "reached",
            "full",
            "rms_joint_error",
            "max_joint_error",
            "tool_error",
            "box_error",
            "peak_torque_ratio",
            "saturated",
            "fault",
        ):
            v = doc[key]
            print(f"  {key:<18} {v:.4g}" if isinstance(v, float) else f"  {key:<18} {v}")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    from itnn_mujoco.core.config import ControllerConfig, SegmentConfig
    from itnn_mujoco.core.controller import IterativeNNController
    from itnn_mujoco.testbed.synthetic import SyntheticPlant, run_trial

    plant = SyntheticPlant(n=2, N=200)
    seg = SegmentConfig(omega=0.2, omega_d=0.01)
    for scheme, cfg in (
        ("paper", ControllerConfig.paper(gamma=4.0, threshold=0.2, segments=seg)),
        (
            "tuned",
            ControllerConfig(gamma=4.0, threshold=0.2, init="neighbour", window=2, segments=seg),
        ),
    ):
        ctrl = IterativeNNController(plant.problem(), cfg)
        reports = [run_trial(plant, ctrl) for _ in range(args.iterations)]
        conv = next(
            (r.iteration for r in reports if any(e.kind == "converged" for e in r.events)), None
        )
        print(
            f"{scheme}: first full horizon within Ω_D at trial {conv}; final max error "
            f"{reports[-1].max_error:.3g} (reached {reports[-1].reached}/{plant.N})"
        )
    return 0


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="itnn",
        description=(
            "Train, evaluate and compare the singularity-free iterative-training NN "
            "controller on MuJoCo tasks."
        ),
    )
    sub = ap.add_subparsers(dest="command", required=True)

    t = sub.add_parser("train", help="train from zero weights (default: the Jaco pick-and-place)")
    t.add_argument("task", nargs="?", help="task file (TOML) or shipped task name")
    t.add_argument("--iterations", type=int, help="number of trials (default 150)")
    t.add_argument(
        "--scheme",
        choices=("tuned", "paper"),
        help="tuned defaults (the default) or the paper's plain scheme",
    )
    t.add_argument("--name", help="run folder name (default: TASK-SCHEME-TIME)")
    t.add_argument("--runs", default="runs", help="folder of run folders (default: runs)")
    t.add_argument(
        "--set",
        action="append",
        metavar="KEY=VALUE",
        help="override a task setting, e.g. controller.c=0.4 (repeatable)",
    )
    t.add_argument(
        "--seed", type=int, help="seed of the run's random draws (disturbances; default 0)"
    )
    t.add_argument("--resume", metavar="RUN_DIR", help="continue a run bit-for-bit")
    t.add_argument("--no-record", action="store_true", help="no Rerun recording")
    t.add_argument(
        "--record-every",
        type=int,
        help="record every m-th trial in full (and the first and last; default 10)",
    )
    t.add_argument("--overwrite", action="store_true", help="replace an existing run folder")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.add_argument(
        "--live",
        action="store_true",
        help="stream the recording to viewers while training (gRPC + web viewer; file as usual)",
    )
    t.add_argument("--live-port", type=int, default=9876, help="--live gRPC port (default 9876)")
    t.add_argument("--web-port", type=int, default=9090, help="--live web viewer port (9090)")
    t.add_argument("--bind", default="127.0.0.1", help="--live address (default 127.0.0.1)")
    t.set_defaults(func=cmd_train)

    v = sub.add_parser(
        "view", help="open a run's recording (or a folder of runs) in the viewer or a browser"
    )
    v.add_argument("run", help="run folder (runs/NAME), or a folder of run folders")
    v.add_argument(
        "--web", action="store_true", help="serve the web viewer (a machine without a display)"
    )
    v.add_argument("--port", type=int, default=9876, help="--web gRPC port (default 9876)")
    v.add_argument("--web-port", type=int, default=9090, help="--web HTTP port (default 9090)")
    v.add_argument("--bind", default="127.0.0.1", help="--web address (default 127.0.0.1)")
    v.set_defaults(func=cmd_view)

    e = sub.add_parser("eval", help="one trial with the learned networks frozen")
    e.add_argument("run", help="run folder (runs/NAME)")
    e.add_argument("--json", action="store_true", help="print the figures as JSON")
    e.set_defaults(func=cmd_eval)

    d = sub.add_parser("demo", help="the synthetic 2-state plant: paper vs tuned scheme")
    d.add_argument("--iterations", type=int, default=60)
    d.set_defaults(func=cmd_demo)

    try:
        from itnn_mujoco.studies.comparison import add_compare_parser
    except ImportError:
        pass
    else:
        add_compare_parser(sub)
    return ap


def _parse(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    args = parser.parse_args(argv)
    for name in ("iterations", "record_every"):
        v = getattr(args, name, None)
        if v is not None and v < 1:
            parser.error(f"--{name.replace('_', '-')} {v}: expected an integer ≥ 1")
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        parser.error(f"--seed {seed}: expected an integer ≥ 0")
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0, 1, 2 or 130), never raises.

    Exit codes: 0 done; 2 bad input (argparse's own usage errors too); 1 a
    failure of the program; 130 interrupted by Ctrl-C.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    command = "itnn"
    try:
        parser = build_parser()
        try:
            args = _parse(parser, argv)
        except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
            return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
        command = f"itnn {args.command}"
        return int(args.func(args) or 0)
    except ItnnError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as exc:  # disk full, permissions: not the input, not a bug
        print(f"{command}: failed: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except Exception:
        print(
            f"{command}: internal error (a bug: please report it with this traceback)",
            file=sys.stderr,
        )
        traceback.print_exc()
        return EXIT_FAILURE


if __name__ == "__main__":
    sys.exit(main())
