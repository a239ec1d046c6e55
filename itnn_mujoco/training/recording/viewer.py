"""Looking at recordings: the viewer, the web viewer, several runs side by side.

``itnn view`` and ``itnn train --live`` come here. The viewer is the
``rerun`` binary that ships with rerun-sdk, started as a child process:

- native: ``rerun FILE…`` (needs a display);
- web: ``rerun FILE… --serve-web --bind HOST --port P --web-viewer-port W``
  serves the recordings over gRPC and the web viewer over HTTP, for a
  machine without a display (open the printed URL in a browser, through an
  SSH tunnel if need be);
- live: the training process serves its recording itself (a gRPC server
  sink beside the file sink, see :class:`~.recorder.LiveServer`) and a child
  ``rerun URL --serve-web`` serves the web viewer pointed at it.

A folder of runs (a comparison, a sweep) opens as one recording per run, all
with the runs' own blueprint, plus a combined recording of their
error-decay curves (:func:`write_comparison`), one line per run.
"""

from __future__ import annotations

import errno
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.parse
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from itnn_mujoco.errors import ConfigError, RecordingError

__all__ = [
    "COMPARED_METRICS",
    "check_bindable",
    "find_recordings",
    "rerun_executable",
    "start_viewer",
    "stop_viewer",
    "wait_for_port",
    "web_url",
    "write_comparison",
]

COMPARED_METRICS = (
    ("log10/rms_joint_error", "log10 RMS joint error [rad]"),
    ("log10/max_joint_error", "log10 max joint error [rad]"),
    ("log10/tool_error", "log10 tool error [m]"),
    ("horizon", "horizon [instants]"),
)
"""The metrics a combined recording compares (``metrics/<path>`` of each run), with titles."""


def rerun_executable() -> str:
    """The viewer binary itself: the ``rerun`` script on PATH is a Python wrapper
    that starts it as a child, which stopping the wrapper would leave behind."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.is_file():
            return str(binary)
    except ImportError:
        pass
    here = Path(sys.executable).with_name("rerun")
    return str(here) if here.exists() else (shutil.which("rerun") or "rerun")


def web_url(host: str, web_port: int, grpc_url: str) -> str:
    """The address a browser opens: the web viewer, told where the data is."""
    return f"http://{host}:{web_port}/?url={urllib.parse.quote(grpc_url, safe='')}"


def check_bindable(host: str, ports: Mapping[str, int], *, bind_option: str = "--bind") -> None:
    """Refuse, before anything is started or written, a server address that cannot serve.

    Binds (and at once closes) a socket on ``host:port`` for each port, as the
    servers will; nothing is sent anywhere. ``ports`` maps the option that sets
    a port (``"--live-port"``) to its value, so the message names the option
    that changes it.

    Raises:
        ConfigError: ``host`` is not an address of this machine (``bind_option``),
            a port is in use or not allowed (its option), or two ports are equal.
    """
    seen: dict[int, str] = {}
    for option, port in ports.items():
        if port in seen:
            raise ConfigError(option, port, f"another port than {seen[port]} {port}")
        seen[port] = option
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM, flags=socket.AI_PASSIVE)
    except (socket.gaierror, UnicodeError, ValueError) as exc:
        raise ConfigError(
            bind_option, host, f"an address of this machine, e.g. 127.0.0.1 or 0.0.0.0 ({exc})"
        ) from None
    family, _, _, _, sockaddr = infos[0]
    for option, port in ports.items():
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the servers do
            try:
                sock.bind((sockaddr[0], port, *sockaddr[2:]))
            except OSError as exc:
                if exc.errno == errno.EADDRINUSE:
                    raise ConfigError(
                        option,
                        port,
                        f"a free port: {host}:{port} is in use (another `itnn view --web` or "
                        f"`itnn train --live`?); choose another with {option}",
                    ) from None
                if exc.errno == errno.EACCES:
                    raise ConfigError(
                        option,
                        port,
                        f"a port this user may listen on ({host}:{port}: permission denied; "
                        f"ports below 1024 need privileges); choose another with {option}",
                    ) from None
                raise ConfigError(
                    bind_option,
                    host,
                    f"an address of this machine ({host}:{port} cannot be bound: "
                    f"{exc.strerror or exc}); 127.0.0.1 serves this machine only, "
                    "0.0.0.0 every interface",
                ) from None


def wait_for_port(
    host: str, port: int, timeout: float, proc: subprocess.Popen | None = None
) -> None:
    """Wait until ``host:port`` accepts connections.

    Raises:
        RecordingError: not within ``timeout`` s, or ``proc`` exited first.
    """
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc is not None and proc.poll() is not None:
            raise RecordingError(f"the viewer exited with {proc.returncode} before serving")
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return
        except OSError:
            time.sleep(0.1)
    raise RecordingError(f"{host}:{port}: nothing listens after {timeout:.0f} s")


def start_viewer(
    sources: Sequence[str | Path],
    *,
    web: bool,
    host: str = "127.0.0.1",
    port: int | None = None,
    web_port: int | None = None,
) -> subprocess.Popen:
    """Start ``rerun`` on ``sources`` (files or a gRPC URL): natively, or serving the web viewer.

    With ``web`` and files, ``port`` is the gRPC server's; with a URL, only the
    web viewer is served (on ``web_port``). The child runs in its own session:
    stop it with :func:`stop_viewer`. Its messages go to stderr.

    Raises:
        RecordingError: no display for the native viewer.
    """
    cmd = [rerun_executable(), *(str(s) for s in sources)]
    if web:
        cmd += ["--serve-web", "--bind", host, "--web-viewer-port", str(web_port or 9090)]
        if port is not None:
            cmd += ["--port", str(port)]
    elif sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise RecordingError(
            "no display (DISPLAY and WAYLAND_DISPLAY are unset): expected --web, "
            "which serves the viewer to a browser"
        )
    env = dict(os.environ, RUST_LOG=os.environ.get("RUST_LOG", "warn"))
    return subprocess.Popen(
        cmd, env=env, start_new_session=True, stdout=sys.stderr, preexec_fn=_die_with_parent
    )


def _die_with_parent() -> None:
    """In the child, on Linux: end when the process that started it ends, even by kill -9."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def stop_viewer(proc: subprocess.Popen, timeout: float = 5.0) -> None:
    """Stop a viewer started by :func:`start_viewer` (its whole session)."""
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            return
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            continue


def find_recordings(folder: Path) -> list[Path]:
    """The recordings of a run folder (its ``recording.rrd``), or of a folder of runs
    (every ``*/recording.rrd`` up to three levels down, sorted).

    Raises:
        RecordingError: none there.
    """
    folder = Path(folder)
    if folder.is_file() and folder.suffix == ".rrd":
        return [folder]
    if (folder / "recording.rrd").is_file():
        return [folder / "recording.rrd"]
    found = sorted(
        p
        for pattern in ("*/recording.rrd", "*/*/recording.rrd", "*/*/*/recording.rrd")
        for p in folder.glob(pattern)
    )
    if not found:
        raise RecordingError(
            f"{folder}: no recording.rrd in it or in its subfolders: expected a run folder "
            "written by `itnn train`, or a folder of them"
        )
    return found


def _run_name(path: Path, root: Path) -> str:
    rel = path.parent.relative_to(root) if path.parent != root else Path(path.parent.name)
    return str(rel).replace("/", ".") or path.parent.name


def write_comparison(recordings: Sequence[Path], out: Path, *, root: Path | None = None) -> Path:
    """A recording of the runs' error-decay curves side by side: ``compare/<metric>/<run>``.

    Read from each run's recording (``metrics/…`` on ``iteration``); the
    blueprint has one view per metric of :data:`COMPARED_METRICS`.

    Raises:
        RecordingError: a recording cannot be read.
    """
    from rerun.chunk import RrdReader

    root = (
        Path(root) if root is not None else Path(os.path.commonpath([p.parent for p in recordings]))
    )
    rec = rr.RecordingStream("itnn_mujoco_comparison", recording_id=f"compare-{root.name}")
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    rec.save(out)
    rec.send_recording_name(f"comparison of {len(recordings)} runs in {root}")
    wanted = {f"/metrics/{m}": m for m, _ in COMPARED_METRICS}
    for path in recordings:
        name = _run_name(path, root)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # a run cut by a crash has no footer
                for chunk in RrdReader(path).stream():
                    metric = wanted.get(chunk.entity_path)
                    if metric is None or chunk.is_static:
                        continue
                    b = chunk.to_record_batch()
                    its = np.asarray(b.column("iteration").to_pylist(), dtype=np.int64)
                    vals = np.asarray([v[0] for v in b.column("Scalars:scalars").to_pylist()])
                    target = f"compare/{metric}/{name}"
                    rec.log(target, rr.SeriesLines(names=name, widths=2.0), static=True)
                    rec.send_columns(
                        target,
                        indexes=[rr.TimeColumn("iteration", sequence=its)],
                        columns=rr.Scalars.columns(scalars=vals),
                    )
        except (OSError, RuntimeError, ValueError) as exc:
            rec.disconnect()
            raise RecordingError(f"{path}: cannot read the recording: {exc}") from exc
    views = [
        rrb.TimeSeriesView(
            name=title,
            origin=f"compare/{metric}",
            plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop, visible=True),
        )
        for metric, title in COMPARED_METRICS
    ]
    rec.send_blueprint(
        rrb.Blueprint(
            rrb.Grid(*views, grid_columns=2),
            rrb.TimePanel(timeline="iteration", state="collapsed"),
            auto_layout=False,
            auto_views=False,
        ),
        make_active=True,
        make_default=True,
    )
    rec.disconnect()
    return out
