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


# -- busy ports and foreign addresses: one line, exit 2, nothing left -------------------------
@pytest.fixture
def busy_port():
    """A port this test holds: a socket listening on 127.0.0.1, closed afterwards."""
    sock = socket.socket()
    sock.bind(("127.0.0.1", 0))
    sock.listen()
    try:
        yield int(sock.getsockname()[1])
    finally:
        sock.close()


def _refused(capsys, argv: list[str]) -> tuple[str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return out, err


@pytest.mark.parametrize("which", ["--live-port", "--web-port"])
def test_train_live_with_a_busy_port_names_it_and_leaves_nothing(
    capsys, tmp_path, busy_port, which
):
    ports = {"--live-port": free_port(), "--web-port": free_port(), which: busy_port}
    argv = ["train", "two_link", "--iterations", "2", "--quiet", "--live", "--name", "x"]
    argv += ["--runs", str(tmp_path)] + [str(a) for kv in ports.items() for a in kv]
    out, err = _refused(capsys, argv)
    assert err.startswith(f"itnn train: error: {which} = {busy_port}: expected a free port: "), err
    assert f"127.0.0.1:{busy_port} is in use" in err and f"choose another with {which}" in err
    assert list(tmp_path.iterdir()) == []  # no run folder, no recording.rrd.work
    assert "http://" not in out


@pytest.mark.parametrize("address", ["192.0.2.1", "no-such-host.invalid"])
def test_train_live_on_an_address_the_machine_lacks(capsys, tmp_path, address):
    """192.0.2.1 is TEST-NET-1 (RFC 5737), on no interface: binding fails (nothing is sent)."""
    argv = ["train", "two_link", "--quiet", "--live", "--bind", address, "--runs", str(tmp_path)]
    argv += ["--live-port", str(free_port()), "--web-port", str(free_port())]
    out, err = _refused(capsys, argv)
    assert err.startswith(
        f"itnn train: error: --bind = '{address}': expected an address of this machine"
    ), err
    assert list(tmp_path.iterdir()) == [] and "http://" not in out


def test_train_live_with_twice_the_same_port(capsys, tmp_path):
    port = str(free_port())
    argv = ["train", "two_link", "--quiet", "--live", "--live-port", port, "--web-port", port]
    _, err = _refused(capsys, [*argv, "--runs", str(tmp_path)])
    assert f"--web-port = {port}: expected another port than --live-port {port}" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("which", ["--port", "--web-port"])
def test_view_web_with_a_busy_port_reports_it_instead_of_a_url(capsys, run, busy_port, which):
    ports = {"--port": free_port(), "--web-port": free_port(), which: busy_port}
    argv = ["view", str(run), "--web"] + [str(a) for kv in ports.items() for a in kv]
    before = sorted(p.name for p in run.iterdir())
    out, err = _refused(capsys, argv)
    assert err.startswith(f"itnn view: error: {which} = {busy_port}: expected a free port"), err
    assert "http://" not in out and out == ""
    assert sorted(p.name for p in run.iterdir()) == before


# -- after the run: still serving, or a plain word that it stopped ---------------------------
def test_train_live_keeps_serving_the_finished_run_until_ctrl_c(tmp_path) -> None:
    """--live-linger (what a terminal gets by default, until Ctrl-C): the URL printed during
    the run serves the whole recording after it ends; Ctrl-C then stops it, exit 0."""
    port, web = free_port(), free_port()
    proc = itnn(
        "train", "two_link", "--iterations", "3", "--quiet", "--name", "l",
        "--runs", str(tmp_path), "--live", "--live-port", str(port), "--web-port", str(web),
        "--live-linger", "120",
    )  # fmt: skip
    try:
        lines = read_until(proc, "still serving at", timeout=120)
        (line,) = [ln for ln in lines if "still serving at" in ln]
        rrd = tmp_path / "l" / "recording.rrd"
        url = f"http://127.0.0.1:{web}/?url=rerun%2Bhttp"
        assert "run finished; still serving at " + url in line and "for 120 s" in line
        assert f"the recording is at {rrd}" in line
        page_url = next(w for w in line.split() if w.startswith("http://")).rstrip(",")
        with urllib.request.urlopen(page_url, timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        rows = download(
            f"rerun+http://127.0.0.1:{port}/proxy",
            tmp_path / "dl",
            lambda r: r.get("/metrics/rms_joint_error", 0) >= 3,
        )
        assert rows["/metrics/rms_joint_error"] == entities(rrd)["/metrics/rms_joint_error"]
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 0  # the run was complete: stopping the server is no error
    finally:
        proc.kill()
    assert "Traceback" not in proc.stderr.read()
    assert no_listener(port) and no_listener(web)
    RrdReader(tmp_path / "l" / "recording.rrd").store()  # whole, with its footer
    assert not (tmp_path / "l" / "recording.rrd.work").exists()


def test_train_live_without_a_terminal_stops_with_the_run_and_says_so(tmp_path) -> None:
    """No terminal on stdin (CI, a script): no lingering by default; the last line says
    the server stopped and where the recording is."""
    port, web = free_port(), free_port()
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONWARNINGS="ignore")
    proc = subprocess.run(
        [sys.executable, "-m", "itnn_mujoco.cli", "train", "two_link", "--iterations", "2",
         "--quiet", "--name", "l", "--runs", str(tmp_path), "--live",
         "--live-port", str(port), "--web-port", str(web)],
        stdin=subprocess.DEVNULL, capture_output=True, text=True, env=env, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    rrd = tmp_path / "l" / "recording.rrd"
    assert f"the run finished and the live server stopped; the recording is at {rrd}" in (
        proc.stdout
    )
    assert no_listener(port) and no_listener(web)
    RrdReader(rrd).store()
