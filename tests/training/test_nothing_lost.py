"""Nothing lost: a run killed at any instant resumes to the very weights of an uninterrupted one.

The guarantee (checkpoint.py, runner.train, recording.py): after every trial
the controller's state and every iteration's figures are written atomically
to ``checkpoint.npz``, and the recording publishes a readable
``recording.rrd`` after every commit. A ``kill -9`` therefore loses at most
the trial in flight; ``itnn train --resume`` re-runs that trial from the
identical reset with the saved state, so the resumed run's weights, and every
iteration's figures but the wall time, equal those of an uninterrupted run
bit for bit: nothing but wall time is lost. Ctrl-C (SIGINT) stops after the
trial in flight is dropped, closes the recording (with its footer) and exits
with 130; resuming it gives the same weights too.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from itnn_mujoco.cli import EXIT_INTERRUPTED, main
from itnn_mujoco.errors import CheckpointError
from itnn_mujoco.training.checkpoint import load_checkpoint
from itnn_mujoco.training.recording import read_rows

ITERATIONS = 30
KILL_AFTER = 10  # kill once the checkpoint holds this many trials
# every trial recorded in full: the recording has something to lose, and the
# run is slow enough (~1 s of trials) to be caught in the middle
TRAIN = ["--iterations", str(ITERATIONS), "--quiet", "--record-every", "1"]
STATE = ("W", "F", "trained", "e_prev", "z_offset", "iteration", "horizon", "splits")


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted run of 30 trials (in-process: the same code path)."""
    runs = tmp_path_factory.mktemp("runs")
    assert main(["train", "two_link", "--name", "ref", "--runs", str(runs), *TRAIN]) == 0
    return runs / "ref"


def start(runs: Path) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONWARNINGS="ignore")
    cmd = [sys.executable, "-m", "itnn_mujoco.cli", "train", "two_link", "--name", "X"]
    return subprocess.Popen(
        [*cmd, "--runs", str(runs), *TRAIN],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def wait_for_trials(proc: subprocess.Popen, ckpt: Path, trials: int, timeout: float = 120) -> int:
    """Poll the checkpoint until it holds ``trials`` trials; returns the count seen."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            _, err = proc.communicate()
            pytest.fail(f"the run ended before it could be stopped (rc {proc.returncode}):\n{err}")
        try:
            arrays, _ = load_checkpoint(ckpt)
        except CheckpointError:  # not written yet
            time.sleep(0.005)
            continue
        if int(arrays["iteration"]) >= trials:
            return int(arrays["iteration"])
        time.sleep(0.005)
    proc.kill()
    pytest.fail("the run did not reach the trials in time")


def assert_same_run(run: Path, reference: Path) -> None:
    a, meta_a = load_checkpoint(run / "checkpoint.npz")
    b, meta_b = load_checkpoint(reference / "checkpoint.npz")
    for key in STATE:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert int(a["iteration"]) == ITERATIONS
    recs_a, recs_b = meta_a["result"]["records"], meta_b["result"]["records"]
    assert len(recs_a) == len(recs_b) == ITERATIONS
    for ra, rb in zip(recs_a, recs_b, strict=True):
        ra, rb = dict(ra), dict(rb)
        ra.pop("wall_time"), rb.pop("wall_time")
        assert ra == rb


def metric_iterations(path: Path) -> dict[str, list[int]]:
    """The iterations logged per metric entity, sorted (a duplicate shows twice)."""
    import warnings

    from rerun.chunk import RrdReader

    out: dict[str, list[int]] = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no footer after a crash
        for chunk in RrdReader(path).stream():
            if chunk.is_static or not chunk.entity_path.startswith("/metrics/"):
                continue
            its = chunk.to_record_batch().column("iteration").to_pylist()
            out.setdefault(chunk.entity_path, []).extend(its)
    return {k: sorted(v) for k, v in out.items()}


def resume(run: Path, capsys) -> None:
    assert main(["train", "--resume", str(run), "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "resuming at trial " in out and f" of {ITERATIONS} -> {run}" in out


def test_sigkill_mid_run_loses_nothing(tmp_path, reference, capsys):
    run = tmp_path / "X"
    proc = start(tmp_path)
    seen = wait_for_trials(proc, run / "checkpoint.npz", KILL_AFTER)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    arrays, meta = load_checkpoint(run / "checkpoint.npz")  # whole, not torn
    done = int(arrays["iteration"])
    assert seen <= done < ITERATIONS, "killed before the end"
    assert len(meta["result"]["records"]) == done
    rows = read_rows(run / "recording.rrd")  # readable: the last published commit
    assert rows.get("/metrics/rms_joint_error", 0) >= 1
    resume(run, capsys)
    assert_same_run(run, reference)
    # every iteration's figures, once each: a kill leaves no half-sent commit behind
    assert metric_iterations(run / "recording.rrd") == metric_iterations(
        reference / "recording.rrd"
    )


# a commit sends the new styles, then one batch per index: the metrics (on
# iteration and step), then the trial views' per-iteration series (iteration only)
@pytest.mark.parametrize("at_call", [1])  # the commit's one call: before any row is sent
def test_ctrl_c_during_a_commit_duplicates_no_rows(tmp_path, monkeypatch, at_call):
    """Ctrl-C can land inside a commit; the closed recording must hold each row once."""
    from itnn_mujoco.training.recording import Recorder

    rec = Recorder(tmp_path / "r.rrd", run_name="t", joint_names=["a"], tau=0.01)
    rec.log_iteration(0, {"rms_joint_error": 1.0, "max_joint_error": 2.0})
    rec.log_trial_scalars(0, {"trial/q/a/per_iteration": [("RMS e_j [rad]", 1.0)]})
    send, calls = rec._rec.send_chunks, []

    def interrupted_send(*args, **kwargs):
        calls.append(args[0])
        if len(calls) == at_call:
            raise KeyboardInterrupt
        return send(*args, **kwargs)

    monkeypatch.setattr(rec._rec, "send_chunks", interrupted_send)
    with pytest.raises(KeyboardInterrupt):
        rec.commit()
    assert len(calls) == 1  # the styles and both batches (metrics, trial series) in one call
    monkeypatch.setattr(rec._rec, "send_chunks", send)
    rec.close()  # as train's `finally` does
    its = metric_iterations(tmp_path / "r.rrd")
    for name in ("rms_joint_error", "max_joint_error"):
        assert its[f"/metrics/{name}"] == [0], its
        assert its[f"/metrics/log10/{name}"] == [0], its
    rows = read_rows(tmp_path / "r.rrd")
    assert rows["/trial/q/a/per_iteration"] == 1, rows


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_sigint_saves_closes_the_recording_and_exits_130(tmp_path, reference, capsys, signum):
    """Ctrl-C, and SIGTERM (what `kill` and job schedulers send), stop the same way."""
    from rerun.chunk import RrdReader

    run = tmp_path / "X"
    proc = start(tmp_path)
    wait_for_trials(proc, run / "checkpoint.npz", KILL_AFTER)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "Traceback" not in err
    assert f"continue with `itnn train --resume {run}`" in err
    arrays, _ = load_checkpoint(run / "checkpoint.npz")
    done = int(arrays["iteration"])
    assert KILL_AFTER <= done < ITERATIONS
    # the recording is closed: it has its footer (store() needs it) and every trial saved
    RrdReader(run / "recording.rrd").store()
    # no saved trial is missing from it (the last one may have been in flight)
    its = set(metric_iterations(run / "recording.rrd")["/metrics/rms_joint_error"])
    assert set(range(done - 1)) <= its <= set(range(done)), (sorted(its), done)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["interrupted"] is True
    resume(run, capsys)
    assert_same_run(run, reference)
    # every iteration is in the recording (rows are not duplicated either: see
    # test_ctrl_c_during_a_commit_duplicates_no_rows)
    got = {k: sorted(set(v)) for k, v in metric_iterations(run / "recording.rrd").items()}
    want = {k: sorted(set(v)) for k, v in metric_iterations(reference / "recording.rrd").items()}
    assert got == want
