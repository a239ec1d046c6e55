"""`itnn train --live` and `itnn view --web`, end to end on 127.0.0.1.

Real servers on free loopback ports, a real client: ``rerun download``
(rerun's own gRPC client) saves what the server streams to an .rrd, read
back with :class:`rerun.chunk.RrdReader`. Then Ctrl-C (SIGINT): the process
exits with 130, its viewer child is gone and the run's file is whole.
"""

from __future__ import annotations

import hashlib
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import warnings
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from itnn_mujoco.cli import EXIT_INTERRUPTED, main
from itnn_mujoco.training.recording.viewer import find_recordings, rerun_executable


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def itnn(*argv: str) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONWARNINGS="ignore")
    return subprocess.Popen(
        [sys.executable, "-m", "itnn_mujoco.cli", *argv],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def read_until(proc: subprocess.Popen, text: str, timeout: float = 60.0) -> list[str]:
    lines, end = [], time.monotonic() + timeout
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if not line and proc.poll() is not None:
            break
        lines.append(line)
        if text in line:
            return lines
    proc.kill()
    pytest.fail(f"never printed {text!r}: {lines} {proc.stderr.read()[-2000:]}")


def entities(path: Path) -> dict[str, int]:
    rows: dict[str, int] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a streamed download has no footer
        for chunk in RrdReader(path).stream():
            if not chunk.is_static:
                rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


def download(url: str, out: Path, until, timeout: float = 60.0) -> dict[str, int]:
    """Stream ``url`` to ``out`` with rerun's client until ``until(rows)`` holds."""
    client = subprocess.Popen(
        [rerun_executable(), "download", url, "-o", str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    end, rows = time.monotonic() + timeout, {}
    try:
        while time.monotonic() < end:
            files = list(out.glob("*.rrd"))
            if files:
                try:
                    rows = entities(files[0])
                except (OSError, RuntimeError, ValueError):
                    rows = {}  # a message half written
                if until(rows):
                    return rows
            time.sleep(0.2)
    finally:
        client.kill()
        client.wait()
    pytest.fail(f"the client did not receive the data in time: {sorted(rows)[:20]}")


def no_listener(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) != 0


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    runs = tmp_path_factory.mktemp("runs")
    argv = ["train", "two_link", "--iterations", "6", "--record-every", "5", "--quiet"]
    assert main([*argv, "--name", "r", "--runs", str(runs)]) == 0
    return runs / "r"


def test_view_web_serves_the_run_and_stops_on_ctrl_c(run, tmp_path) -> None:
    rrd = run / "recording.rrd"
    before = hashlib.sha256(rrd.read_bytes()).hexdigest()
    port, web = free_port(), free_port()
    proc = itnn("view", str(run), "--web", "--port", str(port), "--web-port", str(web))
    try:
        lines = read_until(proc, "Ctrl-C")
        url = next(w for line in lines for w in line.split() if w.startswith("http://"))
        assert url.startswith(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp")
        with urllib.request.urlopen(url, timeout=10) as page:  # the web viewer's page
            assert page.status == 200 and b"<html" in page.read().lower()
        rows = download(
            f"rerun+http://127.0.0.1:{port}/proxy",
            tmp_path / "dl",
            lambda r: "/heatmap/error/trial5" in r,
        )
        assert rows.get("/metrics/rms_joint_error", 0) >= 6
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == EXIT_INTERRUPTED
    finally:
        proc.kill()
    assert "Traceback" not in proc.stderr.read()
    assert no_listener(port) and no_listener(web)  # the viewer child went with it
    assert hashlib.sha256(rrd.read_bytes()).hexdigest() == before


def test_train_live_streams_while_training_and_stops_on_ctrl_c(tmp_path) -> None:
    port, web = free_port(), free_port()
    proc = itnn(
        "train", "two_link", "--iterations", "400", "--record-every", "50", "--quiet",
        "--name", "live", "--runs", str(tmp_path),
        "--live", "--live-port", str(port), "--web-port", str(web),
    )  # fmt: skip
    try:
        lines = read_until(proc, "in a browser")
        assert any(f"rerun+http://127.0.0.1:{port}/proxy" in line for line in lines)
        # a client receives the trials while the run goes on
        rows = download(
            f"rerun+http://127.0.0.1:{port}/proxy",
            tmp_path / "dl",
            lambda r: r.get("/metrics/rms_joint_error", 0) >= 3,
        )
        assert "/heatmap/error/trial0" in rows
        assert proc.poll() is None, "the run ended before Ctrl-C"
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == EXIT_INTERRUPTED
    finally:
        proc.kill()
    err = proc.stderr.read()
    assert "Traceback" not in err, err[-2000:]
    rrd = tmp_path / "live" / "recording.rrd"
    RrdReader(rrd).store()  # closed: the footer is there
    saved = entities(rrd)
    assert saved["/metrics/rms_joint_error"] >= rows["/metrics/rms_joint_error"]
    assert no_listener(port) and no_listener(web)


def test_find_recordings_of_a_folder_of_runs(run, tmp_path) -> None:
    from itnn_mujoco.errors import RecordingError
    from itnn_mujoco.training.recording.viewer import write_comparison

    assert find_recordings(run) == [run / "recording.rrd"]
    sweep = tmp_path / "sweep"
    for name in ("a", "b"):
        (sweep / name).mkdir(parents=True)
        (sweep / name / "recording.rrd").write_bytes((run / "recording.rrd").read_bytes())
    found = find_recordings(sweep)
    assert found == [sweep / "a" / "recording.rrd", sweep / "b" / "recording.rrd"]
    out = write_comparison(found, tmp_path / "comparison.rrd", root=sweep)
    rows = entities(out)
    for name in ("a", "b"):
        assert rows[f"/compare/log10/rms_joint_error/{name}"] == 6  # one per trial
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match=r"no recording\.rrd"):
        find_recordings(tmp_path / "empty")
