"""The ``itnn`` command line.

    itnn train [TASK.toml] [--iterations N] [--scheme tuned|paper] [--name NAME]
               [--controller nn|pd_gravity|computed_torque|ilc|adaptive_rbf|law11|mod:factory]
               [--set controller.c=0.4 ...] [--resume runs/NAME] [--live]
    itnn eval runs/NAME
    itnn view runs/NAME [--web]    (a run folder, or a folder of runs side by side)
    itnn compare [TASK.toml] [--iterations N] [--controllers nn_tuned,mypkg.mod:factory]
    itnn reference runs/NAME -o decay.toml
    itnn check runs/NAME decay.toml [--plot check.png]
    itnn demo                      (the synthetic plant, no MuJoCo)
    itnn sweep SPEC.toml|suite [--address HOST:PORT] [--workers N] [--iterations N]

Bad input (a task file, an option, a checkpoint) prints one message naming
the file, the key, the value and what was expected, and exits with 2
(:data:`~itnn_mujoco.errors.EXIT_BAD_INPUT`); a failure of the program exits
with 1 (an internal error prints its traceback, to be reported); Ctrl-C exits
with 130 after saving what the finished trials produced. A fault during
training (NaN, MuJoCo instability) is not an error: the trial is cut, a line
on stderr says so, and the run goes on. ``itnn check`` exits with 1 when the
run falls outside a band of the reference (a test that failed).

Size: the ``itnn`` command (about 950 lines): one parser and one handler
per subcommand (train, eval, compare, sweep, view, reference, check, …); each
handler only calls the library.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import os
import signal
import subprocess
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

__all__ = ["EXIT_INTERRUPTED", "apply_overrides", "main"]

EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT)."""


def _parse_value(text: str) -> Any:
    from itnn_mujoco.testbed.overrides import _parse_value as parse

    return parse(text)


def apply_overrides(task: Any, overrides: list[str]) -> Any:
    """:func:`itnn_mujoco.testbed.overrides.apply_overrides` (imported when called)."""
    from itnn_mujoco.testbed.overrides import apply_overrides as apply

    return apply(task, overrides)


class UsageError(ItnnError):
    """A command-line usage error (argparse's own): printed as one line, exit 2.

    Attributes:
        prog: the (sub)command, e.g. ``"itnn train"``.
    """

    def __init__(self, prog: str, message: str) -> None:
        self.prog = prog
        super().__init__(message)


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line ``itnn train: error: …`` (no usage block).

    ``--help`` still prints the usage; sub-parsers are of this class too.
    """

    def error(self, message: str) -> Any:  # argparse calls this and expects no return
        hint = " (itnn --help lists the commands)" if self.prog == "itnn" else ""
        raise UsageError(self.prog, f"{message}{hint}")


def _fmt(value: Any, unit: str = "") -> str:
    if value is None:
        return "—"
    if isinstance(value, float):
        return f"{value:.4g}{unit}"
    return f"{value}{unit}"


def _peak(summary: dict) -> str:
    """Applied (≤ 1: clipped) and requested peak torque ratio of the final trial."""
    text = f"{_fmt(summary['peak_torque_ratio'])} applied"
    req = summary.get("requested_torque_ratio")
    return text + (f", {_fmt(req)} requested" if req is not None else "")


def _saturation(summary: dict) -> str:
    total = summary.get("saturated_steps")
    per = summary.get("saturated_steps_per_joint") or []
    if total is None:
        return "—"
    return f"{total}" + (f" (per joint: {' '.join(str(v) for v in per)})" if per else "")


def _print_summary(summary: dict, run_dir: Path | None, *, recorded: bool = True) -> None:
    """The figures of ``summary.json``, with units, and which trial they come from."""
    conv = summary["converged_iteration"]
    final_i = summary.get("final_iteration")
    full = summary.get("final_full_horizon", False)
    if final_i is None:
        source = "—"
    elif full and final_i == 0:
        source = "trial 0, before any learning (the only full-horizon trial)"
    elif full:
        source = f"trial {final_i} (the last full-horizon trial)"
    else:
        source = f"trial {final_i}, partial: no trial ran the full horizon"
    rows = [
        ("iterations", summary["iterations"]),
        ("converged_iteration", "not converged" if conv is None else conv),
        ("final figures from", source),
        ("final RMS joint error", _fmt(summary["final_rms_joint_error_rad"], " rad")),
        ("final max joint error", _fmt(summary["final_max_joint_error_rad"], " rad")),
        ("final tool error", _fmt(summary["final_tool_error_m"], " m")),
        ("box-to-target error", _fmt(summary["box_to_target_error_m"], " m")),
        ("peak torque ratio", _peak(summary)),
        ("saturated steps, all trials", _saturation(summary)),
        ("faults", summary["faults"]),
        ("wall time", _fmt(summary["wall_time_s"], " s")),
        ("simulated time", _fmt(summary["simulated_time_s"], " s")),
    ]
    width = max(len(r[0]) for r in rows)
    for name, value in rows:
        print(f"  {name:<{width}}  {value}")
    if run_dir is not None:
        hint = f"  (open its recording with `itnn view {run_dir}`)" if recorded else ""
        print(f"  run folder: {run_dir}{hint}")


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


def _split_scheme(sets: list[str], scheme: str | None) -> tuple[str | None, list[str]]:
    """``--set controller.scheme=…`` is ``--scheme …``: take it out of the overrides.

    Returns (the command line's scheme or None, the other overrides).
    """
    rest, found = [], []
    for item in sets:
        key, _, value = item.partition("=")
        if key.strip() == "controller.scheme":
            found.append(_parse_value(value.strip()))
        else:
            rest.append(item)
    for v in found:
        if v not in ("tuned", "paper"):
            raise ConfigError("--set controller.scheme", v, "'tuned' or 'paper'")
    given = ([scheme] if scheme else []) + found
    if len(set(given)) > 1:
        raise ConfigError(
            "--set controller.scheme",
            found[-1],
            f"the same scheme as --scheme {scheme} (or only one of the two)",
        )
    return (given[0] if given else None), rest


def _file_scheme(task: Any) -> str:
    """The ``[controller] scheme`` the task file names (``"tuned"`` when it names none)."""
    if task.source is None:
        return "tuned"
    try:
        raw = tomllib.loads(Path(task.source).read_text())
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError):
        return "tuned"
    table = raw.get("controller", {})
    scheme = table.get("scheme", "tuned") if isinstance(table, dict) else "tuned"
    return scheme if scheme in ("tuned", "paper") else "tuned"


def _resume_settings(args: argparse.Namespace) -> tuple[Path, Any, Any, Any, int, str]:
    """(run folder, task, config, settings, trials done, controller) of ``--resume``."""
    from itnn_mujoco.training.runner import RunSettings

    given = [
        opt
        for opt, value in (
            ("TASK", args.task),
            ("--set", args.set),
            ("--scheme", args.scheme),
            ("--controller", args.controller),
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
    from itnn_mujoco.training.run_folder import check_continuation, load_run

    run = load_run(Path(args.resume))
    saved = run.settings
    if args.iterations is not None:
        check_continuation(run.run_dir, run.done, args.iterations)
        saved["iterations"] = args.iterations
    try:
        settings = RunSettings(**saved)
    except TypeError as exc:
        raise CheckpointError(
            f"{run.run_dir / 'checkpoint.npz'}: unreadable run settings ({exc})"
        ) from None
    return run.run_dir, run.task, run.config, settings, run.done, run.controller


def _refuse_config_options(controller: str, scheme: str | None, sets: list[str]) -> None:
    """A controller that takes no ControllerConfig ignores --scheme and --set controller.*:
    refuse them, naming the option and the controller (its registry entry says so)."""
    why = f"with --controller {controller} (it takes no ControllerConfig: its gains are its own"
    if scheme is not None:
        raise ConfigError("--scheme", scheme, f"no --scheme {why})")
    for item in sets:
        key, _, value = item.partition("=")
        key = key.strip()
        if key.startswith("controller.") and key != "controller.segments.omega_d":
            raise ConfigError(
                f"--set {key}",
                _parse_value(value.strip()),
                f"no controller.* setting {why}; only controller.segments.omega_d, the "
                "precision of converged_iteration, applies to it)",
            )


def cmd_train(args: argparse.Namespace) -> int:
    from itnn_mujoco.controllers.registry import resolve
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.run_folder import check_run_name, finished_summary, new_run_dir
    from itnn_mujoco.training.runner import RunSettings, train

    done = 0
    if args.resume:
        run_dir, task, cfg, settings, done, controller = _resume_settings(args)
        summary = finished_summary(run_dir, settings.iterations, done, settings.final_eval)
        if summary is not None:
            _refuse_live_options(args)
            print(
                f"itnn train: {run_dir} is complete ({done} of {settings.iterations} trials and "
                f"its evaluation trial): nothing to do, no file changed. To train on, resume "
                f"with --iterations M, M > {done}. Its summary:"
            )
            _print_summary(summary, run_dir, recorded=settings.record)
            return 0
        kind = resolve(controller)
    else:
        kind = resolve(args.controller or "nn")
        controller = kind.name
        if args.name is not None:
            check_run_name(args.name)  # "" is refused, not replaced by the default name
        if not kind.takes_config:
            _refuse_config_options(controller, args.scheme, args.set or [])
        # the scheme rule (README, "Bring your own task and arm"): the task file's
        # [controller] table (its scheme, then its keys), then the command line (--scheme or
        # --set controller.scheme, then every other --set); a scheme sets every departure
        # (ControllerConfig.with_scheme), a key named after it is kept
        cli_scheme, sets = _split_scheme(args.set or [], args.scheme)
        task = load_task(args.task)
        file_scheme = _file_scheme(task)  # before --set renames the source
        if cli_scheme is not None:
            task = task.replace(controller=task.controller.with_scheme(cli_scheme))
        task = apply_overrides(task, sets)
        scheme = cli_scheme or file_scheme
        settings = RunSettings(
            iterations=args.iterations if args.iterations is not None else 150,
            scheme=scheme,
            seed=args.seed if args.seed is not None else 0,
            record=not args.no_record,
            record_every=args.record_every if args.record_every is not None else 10,
        )
        cfg = task.controller
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        label = scheme if kind.takes_config else kind.slug
        if kind.takes_config and controller != "nn":
            label = f"{kind.slug}-{scheme}"
        name = args.name if args.name is not None else f"{task.name}-{label}-{stamp}"
        run_dir = new_run_dir(args.runs, name, overwrite=args.overwrite)
    live = _live_plan(args, settings.record)  # its ports, before anything is started or written
    env = make_environment(task)  # plans the trajectory: its errors come before any output
    extra = ""
    if settings.scheme == "paper" and cfg.departures:
        extra = f" + {', '.join(cfg.departures)}"
    what = f"scheme {settings.scheme}{extra}"
    if kind.takes_config and controller != "nn":
        what = f"controller {controller} ({what})"
    elif not kind.takes_config:
        what = f"controller {controller}"
    trials = (
        f"resuming at trial {done} of {settings.iterations}"
        if args.resume
        else f"{settings.iterations} trials"
    )
    print(f"itnn train: task {task.name} ({task.source}), {what}, {trials} -> {run_dir}")
    if task.disturbances.active:
        print(f"  disturbances: {task.disturbances.describe()}")
    from itnn_mujoco.training.preflight import preflight  # the torque demand, one exact CT trial

    check = preflight(env, task.controller.segments.omega_d)
    if check is not None and check.message():
        print(f"itnn train: warning: {check.message()}", file=sys.stderr)

    def _terminate(signum: int, frame: Any) -> None:  # SIGTERM: stop like Ctrl-C
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        factory = live.start() if live is not None else None
        result = train(
            task,
            cfg,
            settings,
            controller=controller,
            run_dir=run_dir,
            resume=bool(args.resume),
            progress=not args.quiet,
            on_trial=_fault_logger(args.quiet),
            recorder_factory=factory,
            env=env,
        )
        del result
        summary = json.loads((run_dir / "summary.json").read_text())
        _print_summary(summary, run_dir, recorded=settings.record)
        if live is not None:
            live.after_run(run_dir / "recording.rrd")
    except KeyboardInterrupt:
        if live is not None and live.finished:  # Ctrl-C ends the serving of a finished run
            print("\nitnn train: stopped serving", file=sys.stderr)
            return 0
        print(
            f"\ninterrupted: the finished trials are saved in {run_dir}; continue with "
            f"`itnn train --resume {run_dir}`",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    finally:
        signal.signal(signal.SIGTERM, previous)
        if live is not None:
            live.stop()
    return 0


# ------------------------------------------------------------------ live, view


def _check_port(option: str, port: int) -> None:
    if not 0 < port < 65536:
        raise ConfigError(option, port, "a TCP port in 1 … 65535")


_LIVE_OPTIONS = (
    ("--live-port", "live_port"),
    ("--web-port", "web_port"),
    ("--bind", "bind"),
    ("--live-linger", "live_linger"),
)


def _refuse_live_options(args: argparse.Namespace) -> None:
    """--live-port, --web-port, --bind, --live-linger do nothing without a live run."""
    for option, attr in _LIVE_OPTIONS:
        value = getattr(args, attr, None)
        if value is not None:
            raise ConfigError(option, value, "--live as well (it sets where --live serves)")


class _Live:
    """``itnn train --live``: its addresses, checked before anything starts; its servers.

    The training process serves its recording over gRPC (beside the file) on
    ``--bind``:``--live-port``; a child ``rerun`` serves the web viewer on
    ``--web-port``, pointed at it. After the run, :meth:`after_run` keeps a
    server of the finished recording on the same two ports for ``linger``
    seconds (None: until Ctrl-C), so the printed URL stays valid.
    """

    def __init__(self, host: str, port: int, web_port: int, linger: float | None) -> None:
        self.host, self.port, self.web_port, self.linger = host, port, web_port, linger
        self.viewer: Any = None
        self.finished = False

    @property
    def grpc_url(self) -> str:
        from itnn_mujoco.training.recording import LiveServer

        return LiveServer(self.host, self.port).url

    @property
    def url(self) -> str:
        from itnn_mujoco.training.recording.viewer import web_url

        return web_url(self.host, self.web_port, self.grpc_url)

    def start(self) -> Any:
        """Start the web viewer (now) and return the recorder factory (its gRPC server)."""
        from itnn_mujoco.training.recording import LiveServer, open_run_recording
        from itnn_mujoco.training.recording.viewer import start_viewer, wait_for_port

        server = LiveServer(self.host, self.port)
        self.viewer = start_viewer([server.url], web=True, host=self.host, web_port=self.web_port)
        wait_for_port(self.host, self.web_port, 30.0, self.viewer)

        def factory(*a: Any, **kw: Any) -> Any:
            run = open_run_recording(*a, live=server, **kw)  # the gRPC server starts here
            print(f"  live: a viewer connects with `rerun --connect {server.url}`")
            print(f"  live: or open {self.url} in a browser")
            after = (
                "the server stops with the run"
                if self.linger == 0
                else "after the run a server of its recording takes over at the same URL"
            )
            print(f"  live: {after} (Ctrl-C saves and stops)", flush=True)
            return run

        return factory

    def after_run(self, recording: Path) -> None:
        """The run is over: serve its recording on the same ports, or say it stopped."""
        from itnn_mujoco.training.recording.viewer import start_viewer, stop_viewer, wait_for_port

        self.finished = True
        if self.viewer is not None:
            stop_viewer(self.viewer)
            self.viewer = None
        if self.linger == 0:
            print(
                f"  live: the run finished and the live server stopped; the recording is at "
                f"{recording} (`itnn view {recording.parent} --web` serves it)",
                flush=True,
            )
            return
        self.viewer = start_viewer(
            [recording], web=True, host=self.host, port=self.port, web_port=self.web_port
        )
        wait_for_port(self.host, self.port, 30.0, self.viewer)
        wait_for_port(self.host, self.web_port, 30.0, self.viewer)
        until = "Ctrl-C to stop" if self.linger is None else f"for {self.linger:g} s"
        print(
            f"  live: run finished; still serving at {self.url}, {until}; "
            f"the recording is at {recording}",
            flush=True,
        )
        try:
            self.viewer.wait(timeout=self.linger)
        except subprocess.TimeoutExpired:
            pass

    def stop(self) -> None:
        if self.viewer is not None:
            from itnn_mujoco.training.recording.viewer import stop_viewer

            stop_viewer(self.viewer)
            self.viewer = None


def _live_plan(args: argparse.Namespace, record: bool) -> _Live | None:
    """The checked plan of ``--live`` (None without it); refuses what cannot serve.

    Nothing is started or written here: ports and address are checked by
    binding a socket and closing it, so a busy port or an address the machine
    does not have is one line, before the run folder exists.
    """
    if not getattr(args, "live", False):
        _refuse_live_options(args)
        return None
    if not record:
        raise ConfigError("--live", "--no-record", "a recorded run (drop --no-record)")
    port = args.live_port if args.live_port is not None else 9876
    web_port = args.web_port if args.web_port is not None else 9090
    host = args.bind if args.bind is not None else "127.0.0.1"
    _check_port("--live-port", port)
    _check_port("--web-port", web_port)
    linger = args.live_linger
    if linger is None:  # a terminal: until Ctrl-C; a script, CI, a pipe: stop with the run
        linger = None if sys.stdin.isatty() and sys.stdout.isatty() else 0.0
    elif not linger >= 0:  # NaN too
        raise ConfigError("--live-linger", linger, "a number of seconds ≥ 0 (inf: until Ctrl-C)")
    elif linger == float("inf"):
        linger = None
    from itnn_mujoco.training.recording.viewer import check_bindable

    check_bindable(host, {"--live-port": port, "--web-port": web_port})
    return _Live(host, port, web_port, linger)


def cmd_view(args: argparse.Namespace) -> int:
    import tempfile

    from itnn_mujoco.training.recording.viewer import (
        check_bindable,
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
    if not args.web:
        for option, value in (("--port", args.port), ("--web-port", args.web_port)):
            if value is not None:
                raise ConfigError(option, value, "--web as well (it sets where --web serves)")
        if args.bind is not None:
            raise ConfigError("--bind", args.bind, "--web as well (it sets where --web serves)")
    port = args.port if args.port is not None else 9876
    web_port = args.web_port if args.web_port is not None else 9090
    host = args.bind if args.bind is not None else "127.0.0.1"
    _check_port("--port", port)
    _check_port("--web-port", web_port)
    recordings = find_recordings(folder)
    if args.web:  # a busy port is one line, not a URL that shows another server
        check_bindable(host, {"--port": port, "--web-port": web_port})
    sources: list[Path] = list(recordings)
    tmp = None
    if len(recordings) > 1:  # a comparison or a sweep: their curves side by side, then each run
        tmp = Path(tempfile.mkdtemp(prefix="itnn-view-"))
        sources.insert(0, write_comparison(recordings, tmp / "comparison.rrd", root=folder))
    proc = None
    try:
        proc = start_viewer(sources, web=args.web, host=host, port=port, web_port=web_port)
        print(f"itnn view: {len(recordings)} recording(s) in {folder}")
        if args.web:
            wait_for_port(host, port, 30.0, proc)
            wait_for_port(host, web_port, 30.0, proc)
            grpc = f"rerun+http://{host}:{port}/proxy"
            print(f"  open {web_url(host, web_port, grpc)} in a browser")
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
    from itnn_mujoco.controllers.registry import resolve
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.training.loop import run_trial
    from itnn_mujoco.training.run_folder import load_run

    run = load_run(Path(args.run), summary_ok=True)
    run_dir, arrays, task, controller = run.run_dir, run.arrays, run.task, run.controller
    kind = resolve(controller)
    if not kind.evaluable:
        raise ConfigError(
            "RUN_DIR",
            str(run_dir),
            f"a run of a controller itnn eval can rebuild ({controller} cannot be)",
        )
    env = make_environment(task)
    if kind.takes_config:  # its settings are the checkpoint's config
        ctrl = kind.build(env, run.config)
    else:  # its gains are the config
        ctrl = kind.build(env, run.config, **kind.rebuild_gains(run.meta.get("config") or {}))
    if (run_dir / "checkpoint.npz").exists():  # it learns: the state it learned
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
        what = "networks" if kind.takes_config else f"controller {controller}"
        print(f"itnn eval: {task.name}, {what} after {doc['trained_iterations']} trials, frozen")
        rows = [
            ("reached", f"{doc['reached']} of {env.trajectory.N} samples"),
            ("full", doc["full"]),
            ("rms_joint_error", _fmt(doc["rms_joint_error"], " rad")),
            ("max_joint_error", _fmt(doc["max_joint_error"], " rad")),
            ("tool_error", _fmt(doc["tool_error"], " m")),
            ("box_error", _fmt(doc["box_error"], " m")),
            ("peak_torque_ratio", _fmt(doc["peak_torque_ratio"])),
            ("saturated", f"{doc['saturated']} steps"),
        ]
        if doc["fault"]:
            rows.append(("fault", doc["fault"]))
        for key, v in rows:
            print(f"  {key:<18} {v}")
    return 0


def cmd_reference(args: argparse.Namespace) -> int:
    from itnn_mujoco.training.reference import (
        Bands,
        DecayCurve,
        Reference,
        load_reference,
        write_reference,
    )

    curve = DecayCurve.from_run(args.run)
    out = Path(args.output)
    if out.exists() and not out.is_file():
        raise ConfigError("-o", args.output, "a file name for the reference (this is a folder)")
    bands = Bands()
    if out.is_file():  # refreshing a reference keeps the bands someone may have edited
        bands = load_reference(out).bands
    write_reference(
        Reference(curve, bands), out, made_from=f"`itnn reference {args.run} -o {args.output}`"
    )
    conv = "never" if curve.converged is None else f"at trial {curve.converged}"
    print(
        f"itnn reference: {curve.task} ({curve.controller}, {curve.trials} trials, converged "
        f"{conv}, late RMS {curve.late_rms:.3g} rad) -> {out}"
    )
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from itnn_mujoco.training.decay_check import check
    from itnn_mujoco.training.reference import DecayCurve, load_reference

    ref = load_reference(args.reference)
    run = DecayCurve.from_run(args.run)
    result = check(run, ref)
    png = Path(args.plot) if args.plot else Path(args.run) / "decay_check.png"
    if result.passed and not args.plot:
        png = None
    print(f"itnn check: {args.run} against {args.reference} ({ref.curve.trials} trials)")
    print(result.table())
    if png is not None:
        result.plot(png)
    if result.passed:
        print(f"  passed{f'; picture: {png}' if png else ''}")
        return 0
    for v in result.violations[: args.show]:
        print(f"  outside: {v.describe()}, {v.ratio:.2f}× the limit")
    if len(result.violations) > args.show:
        print(f"  … and {len(result.violations) - args.show} more trials outside")
    print(f"itnn check: failed: {result.summary()}; picture: {png}", file=sys.stderr)
    return EXIT_FAILURE


def cmd_demo(args: argparse.Namespace) -> int:
    from itnn_mujoco.core.config import ControllerConfig, SegmentConfig
    from itnn_mujoco.core.controller import IterativeNNController
    from itnn_mujoco.testbed.synthetic import SyntheticPlant
    from itnn_mujoco.training.loop import run_trial

    plant = SyntheticPlant(n=2, N=200)
    seg = SegmentConfig(omega=0.2, omega_d=0.01)
    for scheme, cfg in (
        ("paper", ControllerConfig.paper(gamma=4.0, threshold=0.2, segments=seg)),
        (
            "tuned",
            # the synthetic plant declares no input limits: no probe, the identity floor
            ControllerConfig(
                gamma=4.0, threshold=0.2, init="neighbour", window=2, probe=0.0, segments=seg
            ),
        ),
    ):
        ctrl = IterativeNNController(plant.problem(), cfg)
        reports = [run_trial(plant, ctrl)[0] for _ in range(args.iterations)]
        conv = next(
            (r.iteration for r in reports if any(e.kind == "converged" for e in r.events)), None
        )
        print(
            f"{scheme}: first full horizon within Ω_D at trial {conv}; final max error "
            f"{reports[-1].max_error:.3g} (reached {reports[-1].reached}/{plant.N})"
        )
    return 0


def _shipped_names() -> list[str]:
    """The shipped tasks' names (testbed.task.shipped_tasks without importing the testbed)."""
    return sorted(p.stem for p in (Path(__file__).parent / "testbed" / "tasks").glob("*.toml"))


# subcommands whose parsers live in their (heavy) modules: imported only when chosen
_LAZY_COMMANDS = {
    "compare": (
        "itnn_mujoco.studies.compare",
        "add_compare_parser",
        "the NN controller against every baseline on one task (table + plot)",
    ),
    "sweep": (
        "itnn_mujoco.studies.engine",
        "add_sweep_parser",
        "run a sweep spec (tasks × variants × controllers × seeds) on Ray",
    ),
}


def _command_of(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is not an option), if any."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(command: str | None = "") -> argparse.ArgumentParser:
    """The ``itnn`` parser. ``command``: the subcommand about to run; the parsers of
    ``compare`` and ``sweep`` (in their modules, which import the whole stack) are
    built only for it ("" builds every one; another name leaves them as stubs that
    show their one-line help)."""
    ap = _Parser(
        prog="itnn",
        description=(
            "Train, evaluate and compare the singularity-free iterative-training NN "
            "controller on MuJoCo tasks."
        ),
    )
    sub = ap.add_subparsers(dest="command", required=True)

    t = sub.add_parser(
        "train",
        help="train from zero weights (default: the Jaco pick-and-place)",
        description=(
            "Train a controller on a task (default: the iterative NN controller, from zero "
            "weights) and write "
            "runs/NAME/ (checkpoint.npz, summary.json, error_decay.png, recording.rrd)."
        ),
    )
    t.add_argument(
        "task",
        nargs="?",
        help="task file (TOML) or shipped task name (default: jaco_pick_place; shipped: "
        + ", ".join(_shipped_names())
        + ")",
    )
    t.add_argument("--iterations", type=int, help="number of trials (default 150)")
    t.add_argument(
        "--scheme",
        choices=("tuned", "paper"),
        help="tuned defaults (the default) or the paper's plain scheme; applied before "
        "--set, so --set controller.window=2 after --scheme paper is kept",
    )
    t.add_argument(
        "--controller",
        metavar="NAME",
        help="the NN controller (nn, the default), law11, a baseline (pd_gravity, "
        "computed_torque, ilc, adaptive_rbf), an installed plugin's name or an import path "
        "mypkg.module:factory (docs/controllers.md); all through the same trial loop",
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
    t.add_argument("--live-port", type=int, help="--live gRPC port (default 9876)")
    t.add_argument("--web-port", type=int, help="--live web viewer port (default 9090)")
    t.add_argument("--bind", help="--live address (default 127.0.0.1)")
    t.add_argument(
        "--live-linger",
        type=float,
        metavar="SECONDS",
        help="--live: after the run, keep serving its recording at the same URL for SECONDS "
        "(inf: until Ctrl-C; default: until Ctrl-C in a terminal, 0 when stdin or stdout "
        "is not one, e.g. a script or CI)",
    )
    t.set_defaults(func=cmd_train)

    v = sub.add_parser(
        "view", help="open a run's recording (or a folder of runs) in the viewer or a browser"
    )
    v.add_argument("run", help="run folder (runs/NAME), or a folder of run folders")
    v.add_argument(
        "--web", action="store_true", help="serve the web viewer (a machine without a display)"
    )
    v.add_argument("--port", type=int, help="--web gRPC port (default 9876)")
    v.add_argument("--web-port", type=int, help="--web HTTP port (default 9090)")
    v.add_argument("--bind", help="--web address (default 127.0.0.1)")
    v.set_defaults(func=cmd_view)

    e = sub.add_parser(
        "eval",
        help="one trial with the learned networks frozen",
        description="One trial of a run folder's checkpoint with the networks frozen "
        "(no update); prints its figures (rad, m).",
    )
    e.add_argument("run", help="run folder (runs/NAME)")
    e.add_argument("--json", action="store_true", help="print the figures as JSON")
    e.set_defaults(func=cmd_eval)

    r = sub.add_parser(
        "reference",
        help="record a run's error decay as a reference file (TOML)",
        description="Write a run's per-trial RMS and max joint error, its converged trial, "
        "late figures and task identity, with the default bands, to a small TOML file that "
        "`itnn check` compares later runs with (docs/regression.md). Refreshing an existing "
        "file keeps its [bands].",
    )
    r.add_argument("run", help="run folder (runs/NAME, or a sweep's cell folder)")
    r.add_argument("-o", "--output", required=True, help="reference file to write (TOML)")
    r.set_defaults(func=cmd_reference)

    k = sub.add_parser(
        "check",
        help="check a run's error decay against a reference (exit 1 when outside a band)",
        description="Check a run against a reference made by `itnn reference`: converged "
        "trial, late RMS and the per-trial curves within the reference's bands. Prints a "
        "table; outside a band it writes a picture (RUN/decay_check.png) and exits with 1.",
    )
    k.add_argument("run", help="run folder (runs/NAME)")
    k.add_argument("reference", help="reference file (TOML) written by itnn reference")
    k.add_argument("--plot", help="write the picture here (also when the run passes)")
    k.add_argument("--show", type=int, default=5, help="trials outside a band listed (default 5)")
    k.set_defaults(func=cmd_check)

    d = sub.add_parser(
        "demo",
        help="the synthetic 2-state plant: paper vs tuned scheme",
        description=(
            "Train the controller on itnn_mujoco.testbed.synthetic's nonlinear 2-state plant "
            "(no MuJoCo) from zero weights, once with the paper's plain scheme and once with "
            "the tuned one, and print for each the first trial from which the whole horizon "
            "stays within Ω_D and the last trial's max error."
        ),
    )
    d.add_argument("--iterations", type=int, default=60, help="trials per scheme (default 60)")
    d.set_defaults(func=cmd_demo)

    for name, (module, adder, summary) in _LAZY_COMMANDS.items():
        if command in ("", name):
            import importlib

            getattr(importlib.import_module(module), adder)(sub)
        else:
            sub.add_parser(name, help=summary, add_help=False)
    return ap


def _parse(parser: argparse.ArgumentParser, argv: list[str] | None) -> argparse.Namespace:
    args = parser.parse_args(argv)
    prog = f"itnn {args.command}"
    for name in ("iterations", "record_every"):
        v = getattr(args, name, None)
        if v is not None and v < 1:
            raise UsageError(prog, f"--{name.replace('_', '-')} {v}: expected an integer ≥ 1")
    seed = getattr(args, "seed", None)
    if seed is not None and seed < 0:
        raise UsageError(prog, f"--seed {seed}: expected an integer ≥ 0")
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0, 1, 2 or 130), never raises.

    Exit codes: 0 done; 2 bad input (argparse's own usage errors too, as one line
    ``itnn CMD: error: …``); 1 a
    failure of the program; 130 interrupted by Ctrl-C.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    command = "itnn"
    try:
        parser = build_parser(_command_of(sys.argv[1:] if argv is None else argv))
        try:
            args = _parse(parser, argv)
        except SystemExit as exc:  # argparse: --help or --version (0)
            return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
        command = f"itnn {args.command}"
        return int(args.func(args) or 0)
    except UsageError as exc:
        print(f"{exc.prog}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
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
