"""Sweeps: a real Ray cluster gives the rows of serial runs and of `itnn train`, bit for bit;
a killed sweep finishes with the same table; an unreachable variant is a row with its reason."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import re
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from itnn_mujoco.cli import main
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.studies.engine import cell_rows, run_sweep
from itnn_mujoco.studies.sweep import cell_row, learning_setup, load_sweep, result_figures
from itnn_mujoco.training.result import IterationRecord, TrainingResult

REPO = Path(__file__).resolve().parents[2]
PY = sys.executable
RAY = str(Path(PY).with_name("ray"))

SPEC = """
name = "tiny"
iterations = {iterations}
seeds = {seeds}
controllers = ["tuned", "paper", "computed_torque"]

[[cases]]
name = "two_link"
task = "two_link"
"""


def write_spec(folder: Path, iterations: int = 8, name: str = "tiny", seeds="[0, 1]") -> Path:
    p = folder / f"{name}.toml"
    p.write_text(SPEC.format(iterations=iterations, seeds=seeds).replace('"tiny"', f'"{name}"'))
    return p


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.setdefault("MUJOCO_GL", "egl")
    env["RAY_USAGE_STATS_ENABLED"] = "0"
    return env


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _session_processes(sid: int) -> list:
    import psutil

    out = []
    for proc in psutil.process_iter():
        try:
            if os.getsid(proc.pid) == sid and proc.status() != psutil.STATUS_ZOMBIE:
                out.append(proc)
        except (OSError, psutil.Error):
            pass
    return out


def _start_node(args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
    """``ray start ARGS --block`` in a session of its own (its processes: that session)."""
    with open(log, "w") as fh:
        return subprocess.Popen(
            [RAY, "start", *args, "--disable-usage-stats", "--block"],
            env=env,
            stdout=fh,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )


def _stop_node(proc: subprocess.Popen) -> None:
    """Stop exactly the processes of the node's session (``ray stop`` would stop every Ray
    process of the machine, other users' too): SIGTERM to its process group, then SIGKILL
    to each process left in the session (Ray puts its workers in groups of their own)."""
    sid = proc.pid
    with contextlib.suppress(ProcessLookupError):
        os.killpg(sid, signal.SIGTERM)
    deadline = time.time() + 10
    while _session_processes(sid) and time.time() < deadline:
        time.sleep(0.2)
    for left in _session_processes(sid):
        with contextlib.suppress(OSError):
            os.kill(left.pid, signal.SIGKILL)
    proc.wait(10)
    deadline = time.time() + 5
    while _session_processes(sid) and time.time() < deadline:
        time.sleep(0.1)
    assert not _session_processes(sid)


def _ray_folder() -> Path:
    """A new folder for Ray's files, short (its socket paths must stay < 108 characters)
    and named after this process, so that what it leaves behind can be told apart from
    other test runs on the machine."""
    return Path(tempfile.mkdtemp(prefix=f"ray-itnn-{os.getpid()}-"))


@pytest.fixture(scope="module", autouse=True)
def _no_ray_folder_left():
    """After the module: no folder of Ray's made by these tests is left in the temp dir
    (it starts no Ray: serial tests do not need it)."""
    yield
    left = sorted(Path(tempfile.gettempdir()).glob(f"ray-itnn-{os.getpid()}-*"))
    assert not left, f"left behind: {left}"


def _wait_for_port(address: str, proc: subprocess.Popen, log: Path, timeout: float = 120):
    host, port = address.rsplit(":", 1)
    deadline = time.time() + timeout
    while True:
        with contextlib.suppress(OSError), socket.create_connection((host, int(port)), 1):
            return
        if proc.poll() is not None or time.time() > deadline:
            raise RuntimeError(f"ray start failed:\n{log.read_text()}")
        time.sleep(0.2)


def _active_nodes(address: str, env: dict[str, str]) -> list[str] | None:
    """The ids of the cluster's active nodes (``ray status``), None while it does not answer."""
    r = subprocess.run(
        [RAY, "status", "--address", address], capture_output=True, text=True, env=env
    )
    if r.returncode != 0 or "Active:" not in r.stdout:  # not up, or no report yet
        return None
    active = r.stdout.split("Active:")[1].split("Pending:")[0]
    return [m.group(1) for m in re.finditer(r"\bnode_([0-9a-f]+)", active)]


@dataclasses.dataclass(frozen=True)
class Cluster:
    address: str
    token: Path  # the file every node was started with (RAY_AUTH_TOKEN_PATH)
    nodes: frozenset[str]  # the Ray node ids


@pytest.fixture(scope="module")
def ray_cluster():
    """A real two-node Ray cluster on 127.0.0.1 with token authentication on (Ray's
    default): a head and a second node joined with ``ray start --address``, 1 CPU each,
    each in its own temporary folder (``--temp-dir``), both given one token made for the
    test (``RAY_AUTH_TOKEN_PATH``: nothing in ``~`` is read or written). Exactly the
    processes started are stopped at the end and the folder removed.
    """
    port = _free_port()
    tmp = _ray_folder()
    token = tmp / "token"
    token.write_text(secrets.token_hex(32))
    token.chmod(0o600)
    env = {k: v for k, v in _env().items() if k != "RAY_AUTH_TOKEN"}
    env["RAY_AUTH_TOKEN_PATH"] = str(token)
    address = f"127.0.0.1:{port}"
    common = ["--node-ip-address", "127.0.0.1", "--num-cpus", "1"]
    nodes: list[subprocess.Popen] = []
    try:
        head = ["--head", "--port", str(port), "--include-dashboard=false"]
        nodes.append(
            _start_node([*head, "--temp-dir", str(tmp / "h"), *common], env, tmp / "h.log")
        )
        _wait_for_port(address, nodes[0], tmp / "h.log")  # the head's GCS listens
        join = ["--address", address, "--temp-dir", str(tmp / "w"), *common]
        nodes.append(_start_node(join, env, tmp / "w.log"))
        deadline = time.time() + 120
        while (ids := _active_nodes(address, env)) is None or len(ids) < 2:
            if any(p.poll() is not None for p in nodes) or time.time() > deadline:
                logs = "".join(p.read_text() for p in sorted(tmp.glob("*.log")))
                raise RuntimeError(f"the cluster did not come up with 2 nodes:\n{logs}")
            time.sleep(0.5)
        yield Cluster(address, token, frozenset(ids))
    finally:
        for proc in reversed(nodes):
            _stop_node(proc)
        shutil.rmtree(tmp)


@pytest.fixture
def ray_tmpdir(monkeypatch):
    """A local Ray instance's files (Ray's default: /tmp/ray) in a folder of the test's
    own (``RAY_TMPDIR``), removed at the end."""
    tmp = _ray_folder()
    monkeypatch.setenv("RAY_TMPDIR", str(tmp))
    yield tmp
    shutil.rmtree(tmp)


@pytest.fixture
def cluster(ray_cluster, monkeypatch):
    """The cluster, with this process (the driver ``main([...])`` runs in, and the
    environment its subprocesses get) holding the cluster's token."""
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(ray_cluster.token))
    return ray_cluster


def _rows(folder: Path, nodes: dict | None = None) -> dict[str, dict]:
    """Every row file, without the wall time and the node (the columns that may differ);
    ``nodes`` gets each cell's node."""
    out = {}
    for p in sorted((folder / "cells").glob("*.json")):
        row = json.loads(p.read_text())
        row.pop("wall_time")
        node = row.pop("node")
        if nodes is not None:
            nodes[row["cell"]] = node
        out[row["cell"]] = row
    return out


def _table(folder: Path) -> pd.DataFrame:
    return pd.read_parquet(folder / "table.parquet").drop(columns=["wall_time", "node"])


@pytest.mark.slow
def test_cluster_rows_equal_serial_rows_and_itnn_train(cluster, tmp_path):
    """Two nodes, token authentication on: the cells ran on both, and every row is the
    serial run's bit for bit (the JSON floats round-trip exactly), wall time and node aside."""
    spec_file = write_spec(tmp_path)
    spec = load_sweep(spec_file)
    assert len(spec.cells) == 6
    argv = ["sweep", str(spec_file), "--address", cluster.address, "--root", str(tmp_path / "ray")]
    assert main(argv) == 0
    run_sweep(spec, root=tmp_path / "serial", workers=1, progress=False)
    where, here = {}, {}
    on_ray = _rows(tmp_path / "ray" / "tiny", where)
    serial = _rows(tmp_path / "serial" / "tiny", here)
    assert on_ray == serial
    assert set(where.values()) == cluster.nodes and len(cluster.nodes) == 2  # both nodes
    assert set(here.values()) == {None}  # run in this process, on no Ray node
    assert set(pd.read_parquet(tmp_path / "ray" / "tiny" / "table.parquet")["node"]) == set(
        cluster.nodes
    )
    assert all(r["status"] == "ok" for r in on_ray.values())
    pd.testing.assert_frame_equal(
        _table(tmp_path / "ray" / "tiny"), _table(tmp_path / "serial/tiny")
    )
    # the same cells by `itnn train` (--scheme, --controller): rows from its summary.json
    # (seed 0: the two-link task has no random draw, seed 1 would repeat it)
    for cell in (c for c in spec.cells if c.seed == 0):
        how = (
            ["--controller", cell.controller]
            if cell.controller == "computed_torque"
            else ["--scheme", cell.controller]
        )
        argv = ["train", "two_link", "--iterations", "8", "--seed", str(cell.seed), *how]
        rc = main([*argv, "--no-record", "--quiet", "--runs", str(tmp_path), "--name", cell.id])
        assert rc == 0
        run = tmp_path / cell.id
        summary = json.loads((run / "summary.json").read_text())
        result = TrainingResult(
            summary["task"],
            summary["scheme"],
            summary["config"],
            cell.task.controller.segments.omega_d,
            [IterationRecord.from_mapping(r) for r in summary["records"]],
            IterationRecord.from_mapping(summary["final_eval"]),
        )
        row = json.loads(json.dumps(cell_row(cell, result)))
        row.pop("wall_time")
        row.pop("node", None)
        assert row == on_ray[cell.id], cell.id
        # and the run folders hold the same per-trial table, wall time aside
        a = pd.read_csv(run / "trials.csv").drop(columns="wall_time")
        b = pd.read_csv(tmp_path / "ray" / "tiny" / cell.id / "trials.csv")
        pd.testing.assert_frame_equal(a, b.drop(columns="wall_time"))
    # the seeds differ only through random draws: the two-link task has none, so equal rows
    # across seeds would not tell a seed from another: the identity columns do
    assert on_ray["two_link-tuned-s0"]["seed"] == 0 and on_ray["two_link-tuned-s1"]["seed"] == 1


def _run_and_kill(args: list[str], folder: Path, sig: int, total: int) -> tuple[int, int]:
    p = subprocess.Popen(
        [PY, "-m", "itnn_mujoco.cli", "sweep", *args],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    deadline = time.time() + 120
    cells = folder / "cells"
    while time.time() < deadline:
        n = len([p for p in cells.glob("*.json") if not p.name.startswith(".")])
        if n >= 1:
            break
        time.sleep(0.02)
    assert n < total, "the sweep finished before it could be interrupted"
    p.send_signal(sig)
    p.communicate(timeout=60)
    return n, p.returncode


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The kill tests' sweep (3 cells of 30 trials), run straight through."""
    folder = tmp_path_factory.mktemp("straight")
    spec_file = write_spec(folder, iterations=30, name="kill", seeds="[0]")
    run_sweep(load_sweep(spec_file), root=folder, workers=1, progress=False)
    return spec_file, _table(folder / "kill")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("sig", "mode"),
    [(signal.SIGINT, "ray"), (signal.SIGKILL, "ray"), (signal.SIGKILL, "serial")],
)
def test_a_killed_sweep_finishes_with_the_same_table(request, uninterrupted, tmp_path, sig, mode):
    spec_file, straight = uninterrupted
    spec = load_sweep(spec_file)
    if mode == "ray":  # the serial run needs no Ray: no cluster is started for it
        where = ["--address", request.getfixturevalue("cluster").address]
    else:
        where = ["--workers", "1"]
    args = [str(spec_file), "--root", str(tmp_path / "killed"), "--quiet", *where]
    folder = tmp_path / "killed" / "kill"
    saved, rc = _run_and_kill(args, folder, sig, len(spec.cells))
    assert rc == (130 if sig == signal.SIGINT else -signal.SIGKILL)
    kept = cell_rows(spec, tmp_path / "killed")
    assert len(kept) >= saved  # every finished cell is saved
    assert main(["sweep", *args]) == 0
    pd.testing.assert_frame_equal(_table(folder), straight)


def _one_error_line(capsys) -> str:
    _, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("itnn sweep: error: "), err
    return lines[0]


def test_an_address_where_nothing_listens_fails_at_once_naming_it(tmp_path):
    port = _free_port()  # bound, then released: nothing listens there
    root = tmp_path / "runs"
    # in a subprocess: a hang (Ray's own connect retries for minutes) fails the test
    r = subprocess.run(
        [
            PY,
            "-m",
            "itnn_mujoco.cli",
            "sweep",
            "suite-short",
            "--root",
            str(root),
            "--address",
            f"127.0.0.1:{port}",
        ],
        env=_env(),
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert f"--address 127.0.0.1:{port}: no Ray head listens there" in lines[0]
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert sorted(tmp_path.iterdir()) == []  # no folder, no file, in --root or here


def test_an_address_where_something_else_listens_is_not_taken_for_a_head():
    """An HTTP server (the dashboard's port, say) and a listener that never answers: Ray's
    own connect would retry for minutes; the check names the address at once."""
    import http.server
    import threading

    from itnn_mujoco.errors import ClusterError
    from itnn_mujoco.studies.engine import check_address

    web = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    web.RequestHandlerClass.log_message = lambda *a: None
    threading.Thread(target=web.serve_forever, daemon=True).start()
    try:
        address = f"127.0.0.1:{web.server_port}"
        with pytest.raises(ClusterError, match=f"^--address {address}: what listens there is not"):
            check_address(address)
    finally:
        web.shutdown()
        web.server_close()
    with socket.socket() as silent:
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        address = f"127.0.0.1:{silent.getsockname()[1]}"
        t0 = time.perf_counter()
        with pytest.raises(ClusterError, match=f"^--address {address}: no answer within 1 s"):
            check_address(address, timeout=1.0)
        assert time.perf_counter() - t0 < 5


@pytest.mark.parametrize(
    ("address", "shown"),
    [("foo", "'foo'"), ("127.0.0.1", "'127.0.0.1'"), ("10.0.0.5:99999", "'10.0.0.5:99999'")],
)
def test_a_malformed_address_is_one_line(tmp_path, capsys, address, shown):
    root = tmp_path / "runs"
    assert main(["sweep", "suite-short", "--address", address, "--root", str(root)]) == 2
    line = _one_error_line(capsys)
    assert f"--address = {shown}: expected HOST:PORT of a Ray head" in line
    assert not root.exists()


@pytest.mark.parametrize("where", ["root", "under"])
def test_a_root_that_is_a_file_is_one_line(tmp_path, capsys, where):
    file = tmp_path / "notes.txt"
    file.write_text("mine\n")
    root = file if where == "root" else file / "runs"
    assert main(["sweep", "suite-short", "--workers", "1", "--root", str(root)]) == 2
    line = _one_error_line(capsys)
    what = "it is a file" if where == "root" else f"{file} is a file"
    assert line.endswith(
        f"--root = {str(root)!r}: expected a folder for the sweep's results ({what})"
    )
    assert file.read_text() == "mine\n" and sorted(tmp_path.iterdir()) == [file]


def test_a_token_path_that_cannot_be_read_is_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(tmp_path / "nonesuch"))
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)
    with socket.socket() as s:  # something listens: the check gets to the token
        s.bind(("127.0.0.1", 0))
        s.listen()
        address = f"127.0.0.1:{s.getsockname()[1]}"
        assert main(["sweep", "suite-short", "--address", address, "--root", str(tmp_path)]) == 2
    line = _one_error_line(capsys)
    assert f"RAY_AUTH_TOKEN_PATH = '{tmp_path / 'nonesuch'}': expected a readable file" in line
    assert sorted(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize("token", ["another", "none"])
def test_a_cluster_that_refuses_the_drivers_token_is_one_line(
    ray_cluster, tmp_path, capsys, monkeypatch, token
):
    monkeypatch.delenv("RAY_AUTH_TOKEN", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))  # no ~/.ray/auth_token either
    if token == "another":
        other = tmp_path / "other_token"
        other.write_text(secrets.token_hex(32))
        monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(other))
    else:
        monkeypatch.delenv("RAY_AUTH_TOKEN_PATH", raising=False)
    root = tmp_path / "runs"
    spec_file = write_spec(tmp_path, iterations=2, seeds="[0]")
    argv = ["sweep", str(spec_file), "--address", ray_cluster.address, "--root", str(root)]
    assert main([*argv, "--quiet"]) == 2
    line = _one_error_line(capsys)
    if token == "another":
        assert f"--address {ray_cluster.address}: the cluster refused this machine's Ray" in line
        assert f"(from RAY_AUTH_TOKEN_PATH={other})" in line
    else:
        assert f"--address {ray_cluster.address}: this machine has no Ray token" in line
    assert not root.exists()
    assert not (tmp_path / "home").exists()


@pytest.mark.slow
def test_a_local_ray_sweep_needs_nothing_in_home_and_leaves_nothing_there(
    tmp_path, monkeypatch, ray_tmpdir
):
    """``--workers 2``: a local Ray instance with token authentication on, in an empty home:
    it gets a token of its own (nothing written to ``~/.ray``), rows as the serial run's."""
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    for var in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH"):
        monkeypatch.delenv(var, raising=False)
    spec_file = write_spec(tmp_path, iterations=4, seeds="[0]")
    argv = ["sweep", str(spec_file), "--workers", "2", "--quiet", "--root", str(tmp_path / "ray")]
    assert main(argv) == 0
    assert sorted(home.iterdir()) == []
    assert [p.name for p in ray_tmpdir.iterdir()] == ["ray"]  # its files: in RAY_TMPDIR
    assert "RAY_AUTH_TOKEN" not in os.environ  # the instance's token went with it
    run_sweep(load_sweep(spec_file), root=tmp_path / "serial", workers=1, progress=False)
    where = {}
    assert _rows(tmp_path / "ray" / "tiny", where) == _rows(tmp_path / "serial" / "tiny")
    assert len(set(where.values())) == 1 and None not in where.values()  # one local node


def test_an_unreachable_variant_is_a_row_with_its_reason(tmp_path):
    spec_file = tmp_path / "far.toml"
    spec_file.write_text(
        """
name = "far"
iterations = 2
[[cases]]
name = "two_link_far"
task = "two_link"
# every waypoint 1 m further out: the 0.7 m arm cannot reach them
variants = { count = 2, seed = 0, shift_box = [[1.0, 0.0, 0.0], [1.2, 0.0, 0.0]] }
[[cases]]
name = "two_link"
task = "two_link"
"""
    )
    table = run_sweep(load_sweep(spec_file), root=tmp_path, workers=1, progress=False)
    far = table[table["case"] == "two_link_far"]
    assert list(far["status"]) == ["infeasible", "infeasible"]
    assert all("unreachable" in m and "waypoints[0].offset" in m for m in far["message"])
    assert far["shift_x"].between(1.0, 1.2).all()
    assert list(table[table["case"] == "two_link"]["status"]) == ["ok"]
    assert "infeasible: " in (tmp_path / "far" / "summary.md").read_text()


def test_a_cell_that_raises_is_recorded_and_the_sweep_goes_on(tmp_path, monkeypatch):
    from itnn_mujoco.studies import sweep

    spec = load_sweep(write_spec(tmp_path, iterations=2))
    real = sweep.run_controller

    def broken(task, controller, settings, **kw):
        if controller == "paper" and settings.seed == 1:
            raise RuntimeError("boom")
        return real(task, controller, settings, **kw)

    monkeypatch.setattr(sweep, "run_controller", broken)
    table = run_sweep(spec, root=tmp_path, workers=1, progress=False)
    bad = table[table["status"] != "ok"]
    assert list(bad["cell"]) == ["two_link-paper-s1"]
    assert bad["message"].iloc[0] == "RuntimeError: boom"
    assert (table["status"] == "ok").sum() == 5
    # run again: the finished cells are kept, the failed one is retried on request
    monkeypatch.setattr(sweep, "run_controller", real)
    again = run_sweep(spec, root=tmp_path, workers=1, progress=False)
    assert (again["status"] == "ok").sum() == 5
    again = run_sweep(spec, root=tmp_path, workers=1, progress=False, retry_failed=True)
    assert (again["status"] == "ok").all()


def test_a_changed_cell_runs_again(tmp_path):
    spec = load_sweep(write_spec(tmp_path, iterations=2))
    run_sweep(spec, root=tmp_path, workers=1, progress=False)
    longer = load_sweep(write_spec(tmp_path, iterations=3))
    assert cell_rows(longer, tmp_path) == {}  # other keys: nothing to reuse
    table = run_sweep(longer, root=tmp_path, workers=1, progress=False)
    assert (table["trials"] == 3).all()


def test_a_relabelled_case_keeps_its_rows_and_shows_the_new_label(tmp_path):
    spec_file = write_spec(tmp_path, iterations=2, seeds="[0]")
    first = run_sweep(load_sweep(spec_file), root=tmp_path, workers=1, progress=False)
    spec_file.write_text(spec_file.read_text() + 'label = "two-link, renamed"\n')
    spec = load_sweep(spec_file)
    assert set(cell_rows(spec, tmp_path)) == set(first["cell"])  # nothing to run again
    table = run_sweep(spec, root=tmp_path, workers=1, progress=False)
    assert (table["label"] == "two-link, renamed").all()
    pd.testing.assert_frame_equal(
        table.drop(columns="label"), first.drop(columns="label"), check_like=True
    )
    assert "| two-link, renamed | tuned |" in (tmp_path / "tiny" / "summary.md").read_text()


def _records(**figs) -> list[IterationRecord]:
    base = dict(
        horizon=10,
        reached=10,
        full=True,
        max_joint_error=1e-3,
        tool_error=0.0,
        box_error=0.0,
        peak_torque_ratio=0.5,
        saturated=0,
        updated=0,
        modified=0,
        fault="",
        wall_time=0.0,
        sim_time=0.1,
    )
    rms = figs.pop("rms")
    return [
        IterationRecord(iteration=i, rms_joint_error=float(v), **{**base, **figs})
        for i, v in enumerate(rms)
    ]


def test_bursts_and_late_figures_by_their_definitions():
    # 20 steady trials at 1e-5, one at 3.5e-5 (a burst: > 3 × the lowest of the 10 before),
    # one at 2.9e-5 right after (not a burst: 3 × 1e-5 = 3e-5 > 2.9e-5), then steady again
    rms = [1e-5] * 20 + [3.5e-5, 2.9e-5] + [1e-5] * 8
    result = TrainingResult("t", "tuned", {}, 0.005, _records(rms=rms))
    f = result_figures(result)
    assert f["bursts"] == 1
    assert f["converged_iteration"] == 1
    assert f["late_rms"] == float(np.median(rms[-15:]))
    assert f["worst_after"] == 1e-3
    assert f["saturated_after"] == 0 and f["saturated_before"] == 0


def test_the_suite_spec_covers_what_it_claims():
    spec = load_sweep("suite")
    cases = {c.case for c in spec.cells}
    assert {"jaco", "jaco_variants", "two_link", "three_dof", "light_arm", "panda"} <= cases
    variants = [c for c in spec.cells if c.case == "jaco_variants" and c.controller == "tuned"]
    assert len(variants) >= 8
    mass = [c.params["mass"] for c in variants]
    speed = [c.params["speed"] for c in variants]
    assert 0.1 <= min(mass) and max(mass) <= 0.6 and max(mass) - min(mass) > 0.25
    assert 1.0 <= min(speed) and max(speed) <= 1.3 and max(speed) - min(speed) > 0.15
    for case in cases:  # every case with the tuned and paper scheme and computed torque
        ctrls = {c.controller for c in spec.cells if c.case == case}
        assert ctrls == {"tuned", "paper", "computed_torque"}, case
    assert all(c.iterations == 300 for c in spec.cells if c.controller != "computed_torque")


def test_the_held_out_variants_are_new_draws_from_the_suites_ranges():
    suite, held = load_sweep("suite"), load_sweep("suite-heldout")
    tuned = lambda spec, case: [  # noqa: E731
        c for c in spec.cells if c.case == case and c.controller == "tuned"
    ]
    seen, new = tuned(suite, "jaco_variants"), tuned(held, "jaco_heldout")
    assert len(new) == 8 and all(c.iterations == 300 for c in new)
    for key, (lo, hi) in (("mass", (0.1, 0.6)), ("speed", (1.0, 1.3))):  # the suite's ranges
        assert all(lo <= c.params[key] <= hi for c in seen + new), key
    # no held-out motion is one of the suite's
    assert not {c.params["mass"] for c in new} & {c.params["mass"] for c in seen}
    assert {c.controller for c in held.cells} == {"tuned", "computed_torque"}


def test_the_second_held_out_set_is_new_to_both_and_has_a_second_arm():
    suite, first, second = (load_sweep(n) for n in ("suite", "suite-heldout", "suite-heldout-3"))
    tuned = lambda spec, case: [  # noqa: E731
        c for c in spec.cells if c.case == case and c.controller == "tuned"
    ]
    jaco, panda = tuned(second, "jaco_heldout3"), tuned(second, "panda_heldout3")
    assert len(jaco) == 6 and len(panda) == 6
    assert all(c.iterations == 300 for c in jaco + panda)
    assert {c.task.robot.kind for c in panda} == {"mjcf"}  # the Panda, not the Jaco
    for c in jaco + panda:
        assert 1.0 <= c.params["speed"] <= 1.3
    assert all(0.1 <= c.params["mass"] <= 0.6 for c in jaco)
    assert all(0.1 <= c.params["mass"] <= 0.4 for c in panda)
    # no Jaco motion of this set is one of the suite's or of the first held-out set's
    seen = tuned(suite, "jaco_variants") + tuned(first, "jaco_heldout")
    assert not {c.params["mass"] for c in jaco} & {c.params["mass"] for c in seen}
    assert {c.controller for c in second.cells} == {"tuned", "computed_torque"}


def test_the_other_arms_held_out_motions_are_shifted_draws_of_their_tasks():
    spec = load_sweep("suite-heldout-arms")
    tuned = [c for c in spec.cells if c.controller == "tuned"]
    by_case = {}
    for c in tuned:
        by_case.setdefault(c.case, []).append(c)
    assert set(by_case) == {"two_link_heldout", "three_dof_heldout", "light_arm_heldout"}
    bound = {"two_link_heldout": 0.06, "three_dof_heldout": 0.06, "light_arm_heldout": 0.04}
    for case, cells in by_case.items():
        assert len(cells) == 4 and all(c.iterations == 300 for c in cells)
        for c in cells:
            shift = np.array([c.params[k] for k in ("shift_x", "shift_y", "shift_z")])
            assert np.all(np.abs(shift) <= bound[case]) and np.any(shift != 0), c.id
            assert 1.0 <= c.params["speed"] <= 1.3
    # the planar arm moves in its plane
    assert all(c.params["shift_y"] == 0.0 for c in by_case["two_link_heldout"])
    assert {c.controller for c in spec.cells} == {"tuned", "computed_torque"}


def test_a_cell_is_found_by_its_id_and_a_wrong_one_is_named():
    spec = load_sweep("suite")
    cell = spec.cell("jaco_variants-v2-tuned-s0", learning=True)
    assert (cell.id, cell.case, cell.variant, cell.controller) == (
        "jaco_variants-v2-tuned-s0", "jaco_variants", 2, "tuned",
    )  # fmt: skip
    assert cell.task.name.endswith("~v2")
    with pytest.raises(ConfigError, match=r"'jaco-nonesuch-s0'.*a cell of sweep 'suite'"):
        spec.cell("jaco-nonesuch-s0")
    assert spec.cell("jaco-computed_torque-s0").controller == "computed_torque"
    with pytest.raises(ConfigError, match="a computed_torque cell does not learn"):
        spec.cell("jaco-computed_torque-s0", learning=True)


def test_a_diagnosis_script_finds_a_cell_of_a_spec_file_as_of_a_shipped_spec(tmp_path):
    spec_file = write_spec(tmp_path, seeds="[3]")
    task, cfg = learning_setup(task="unused", cell="two_link-paper-s3", spec=str(spec_file))
    assert task.name == "two_link" and cfg == task.controller.for_scheme("paper")
    assert cfg.floor == 0 and cfg.probe == 0  # the plain scheme: no departure
    task, cfg = learning_setup(
        task="unused", cell="jaco_variants-v2-tuned-s0", overrides=["controller.gamma=0.5"]
    )
    assert task.name.endswith("~v2") and cfg.gamma == 0.5
    with pytest.raises(ConfigError, match=r"'nonesuch'.*an existing sweep spec"):
        learning_setup(task="unused", cell="two_link-paper-s3", spec="nonesuch")


def test_suite_short_runs_and_writes_its_page(tmp_path):
    from itnn_mujoco.studies.report import write_doc

    spec = load_sweep("suite-short")
    table = run_sweep(spec, root=tmp_path, workers=1, progress=False)
    assert len(table) == 6 and (table["status"] == "ok").all()
    page = write_doc(
        spec, table, tmp_path / spec.name, tmp_path / "doc" / "suite.md", command="(test)"
    )
    text = page.read_text()
    assert "| two-link arm | computed_torque |" in text and "    (test)" in text
    for name in ("distributions.png", "two_link_decay.png", "jaco_variants_decay.png"):
        assert (tmp_path / "doc" / "suite" / name).stat().st_size > 10_000


def test_a_cell_finished_by_other_code_or_another_model_file_runs_again(tmp_path, monkeypatch):
    """A cell's key covers what its figures depend on beyond the settings: the package's
    code and the arm's model file. A finished cell is not reused once either changed."""
    from itnn_mujoco.studies import sweep
    from itnn_mujoco.testbed.task import MODELS_DIR, shipped_tasks

    (tmp_path / "two_link.xml").write_text((MODELS_DIR / "two_link.xml").read_text())
    (tmp_path / "mine.toml").write_text(shipped_tasks()["two_link"].read_text())
    spec_file = tmp_path / "own.toml"
    spec_file.write_text(
        SPEC.format(iterations=2, seeds="[0]")
        .replace('"tiny"', '"own"')
        .replace('task = "two_link"', 'task = "mine.toml"')
    )
    spec = load_sweep(spec_file)
    run_sweep(spec, root=tmp_path / "runs", workers=1, progress=False)
    assert len(cell_rows(spec, tmp_path / "runs")) == 3  # reused as they are
    # the arm's model file edited (a comment is enough: the bytes the run read changed)
    xml = tmp_path / "two_link.xml"
    xml.write_text(xml.read_text() + "\n<!-- edited -->\n")
    assert cell_rows(load_sweep(spec_file), tmp_path / "runs") == {}
    again = run_sweep(load_sweep(spec_file), root=tmp_path / "runs", workers=1, progress=False)
    assert (again["status"] == "ok").all()
    # other code: nothing finished is reused
    monkeypatch.setattr(sweep, "code_digest", lambda: "another-build")
    assert cell_rows(load_sweep(spec_file), tmp_path / "runs") == {}


def test_a_sweep_keeps_its_cells_when_the_code_changes_while_it_runs(tmp_path, monkeypatch):
    """The code digest is this process's (taken once): a cell that finishes after the
    package's files changed is still stamped with the key the sweep asked for, and the
    sweep's table holds it. A new process (here: the digest cleared) sees the change."""
    from itnn_mujoco.studies import engine, sweep

    spec = load_sweep(write_spec(tmp_path, iterations=2, seeds="[0]"))
    first = sweep.code_digest()
    real = engine.run_cell

    def edited_meanwhile(cell, folder):
        row = real(cell, folder)
        # what a worker started after an edit would stamp
        return {**row, "key": "a digest of other code"}

    monkeypatch.setattr(engine, "run_cell", edited_meanwhile)
    table = run_sweep(spec, root=tmp_path, workers=1, progress=False)
    assert len(table) == 3 and sweep.code_digest() == first
    assert len(cell_rows(spec, tmp_path)) == 3
    monkeypatch.setattr(sweep, "code_digest", lambda: "the code after the edit")
    assert cell_rows(load_sweep(spec.source), tmp_path) == {}


def test_a_page_of_no_finished_cell_is_refused_and_the_old_page_kept(tmp_path):
    from itnn_mujoco.errors import ItnnError
    from itnn_mujoco.studies.report import write_doc

    spec = load_sweep(write_spec(tmp_path, iterations=2, seeds="[0]"))
    page = tmp_path / "suite.md"
    page.write_text("the last page\n")
    with pytest.raises(ItnnError, match="sweep 'tiny' has no finished cell of this code"):
        write_doc(spec, pd.DataFrame(), tmp_path / "tiny", page, command="(test)")
    assert page.read_text() == "the last page\n"
