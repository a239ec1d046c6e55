"""Tests of itnn_mujoco.training.recording: read the .rrd back, crash, interrupt, resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest
from rerun.chunk import RrdReader

from itnn_mujoco.errors import RecordingError
from itnn_mujoco.training.recording import (
    Recorder,
    entity_part,
    iteration_color,
    mesh_arrays,
    read_rows,
    scene_geoms,
    should_log_trial,
)

XML = """
<mujoco>
  <asset>
    <mesh name="tet" vertex="0 0 0  0.1 0 0  0 0.1 0  0 0 0.1"/>
    <material name="red" rgba="1 0 0 1"/>
  </asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="base" pos="0 0 0.1">
      <geom name="base_box" type="box" size="0.05 0.05 0.05"/>
      <body name="arm/link1" pos="0 0 0.1">
        <joint name="j1" type="hinge" axis="0 0 1"/>
        <geom name="upper" type="capsule" fromto="0 0 0 0.3 0 0" size="0.02" material="red"/>
        <geom name="collision" type="box" size="0.1 0.1 0.1" group="3"/>
        <body name="arm/link2" pos="0.3 0 0">
          <joint name="j2" type="hinge" axis="0 1 0"/>
          <geom name="tet" type="mesh" mesh="tet"/>
          <geom name="ghost" type="sphere" size="0.01" rgba="0 0 0 0"/>
          <geom name="cyl" type="cylinder" size="0.01 0.05"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""
K = 60  # control instants per trial
TAU = 0.01
JOINTS = ("j1", "j2")


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(XML)


def fake_trial(model: mujoco.MjModel, i: int) -> dict:
    """Arrays of one trial: q follows q_des with an error that decays with i."""
    data = mujoco.MjData(model)
    k = np.arange(K)
    q_des = np.stack([np.sin(k / 10), np.cos(k / 15)], axis=1)
    q = q_des + np.exp(-i / 2) * 0.1 * np.sin(k / 5)[:, None]
    xpos = np.empty((K, model.nbody, 3))
    xquat = np.empty((K, model.nbody, 4))
    for s in range(K):
        data.qpos[:] = q[s]
        mujoco.mj_kinematics(model, data)
        xpos[s], xquat[s] = data.xpos, data.xquat
    sigma = 0.5 + 0.2 * np.sin(k / 7)
    return dict(
        i=i,
        t=None,
        q_des=q_des,
        q=q,
        torque=np.tanh(q - q_des),
        torque_limit=np.array([2.0, 1.0]),
        body_xpos=xpos,
        body_xquat=xquat,
        tool_pos=xpos[:, -1],
        tool_des=xpos[:, -1],
        target_pos=np.array([0.3, 0.0, 0.2]),
        sigma_min=sigma,
        threshold=0.4,
        bound=sigma**2,
        absdet=sigma**2 * 1.1,
        p=(sigma < 0.4).astype(float),
    )


def new_recorder(path: Path, model: mujoco.MjModel, **kw) -> Recorder:
    kw.setdefault("iterations", 6)
    return Recorder(path, run_name="test", joint_names=JOINTS, tau=TAU, model=model, **kw)


def has_footer(path: Path) -> bool:
    """A complete recording: RrdReader.store() needs the footer."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # "no footer" is the answer, not a problem
        try:
            RrdReader(path).store()
        except (RuntimeError, ValueError):
            return False
    return True


def trials_in(rows: dict[str, int]) -> list[int]:
    return sorted(int(p.rsplit("/it", 1)[1]) for p in rows if p.startswith("/trial/q/j1/it"))


# --------------------------------------------------------------------------- helpers


def test_should_log_trial() -> None:
    picked = [i for i in range(25) if should_log_trial(i, every=10, last=24)]
    assert picked == [0, 10, 20, 24]
    assert [i for i in range(5) if should_log_trial(i, every=None, last=4)] == [0, 4]


def test_entity_part_flattens_composer_names() -> None:
    assert entity_part("jaco_arm/jaco_hand/pinch", "x") == "jaco_arm.jaco_hand.pinch"
    assert entity_part("jaco_hand/", "x") == "jaco_hand"
    assert entity_part("", "body3") == "body3"
    assert entity_part("a b", "x") == "a_b"


def test_iteration_color_ramps_within_bounds() -> None:
    first, last = iteration_color(0, 10), iteration_color(9, 10)
    assert first != last
    assert iteration_color(1000, 10) == last  # clamped
    assert all(0 <= c <= 255 for c in iteration_color(3, None, "red"))


def test_mesh_arrays_and_scene_geoms(model: mujoco.MjModel) -> None:
    verts, faces, normals = mesh_arrays(model, 0)
    assert verts.shape == (4, 3) and faces.shape == (4, 3)
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, rtol=1e-5)
    geoms = {g.entity: g for g in scene_geoms(model)}
    assert set(geoms) == {
        "scene/world/floor",
        "scene/base/base_box",
        "scene/arm.link1/upper",
        "scene/arm.link2/tet",
        "scene/arm.link2/cyl",
    }  # the group-3 collision box and the transparent sphere are skipped
    assert geoms["scene/arm.link1/upper"].rgba == (255, 0, 0, 255)  # material colour


def test_bad_input_names_the_array(tmp_path: Path, model: mujoco.MjModel) -> None:
    with new_recorder(tmp_path / "recording.rrd", model) as rec:
        trial = fake_trial(model, 0)
        trial["torque"] = trial["torque"][:, :1]
        with pytest.raises(RecordingError, match=r"torque has shape \(60, 1\): expected \(60, 2\)"):
            rec.log_trial(**trial)
    with pytest.raises(RecordingError, match="closed"):
        rec.log_iteration(1, {"rms_joint_error": 0.1})
    with pytest.raises(RecordingError, match="distinct"):
        Recorder(tmp_path / "x.rrd", run_name="x", joint_names=["a", "a"], tau=0.1)


# --------------------------------------------------------------------------- read back


def test_recording_reads_back(tmp_path: Path, model: mujoco.MjModel) -> None:
    path = tmp_path / "recording.rrd"
    with new_recorder(path, model, log_every=2) as rec:
        for i in range(6):
            rec.log_iteration(i, {"rms_joint_error": 0.1 / (i + 1), "horizon": K})
            if i == 3:
                rec.log_event(i, 20, "split", "segment split at 20")
            if rec.wants_trial(i):
                rec.log_trial(**fake_trial(model, i))
            if i == 2:  # complete and readable in the middle of the run
                assert trials_in(read_rows(path)) == [0, 2]
    assert not path.with_name("recording.rrd.work").exists()
    assert has_footer(path)

    reader = RrdReader(path)
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1
    store = reader.store()
    paths = set(store.schema().entity_paths())
    for expected in (
        "/scene/arm.link2/tet",
        "/scene/arm.link1",
        "/metrics/rms_joint_error",
        "/metrics/markers/split",
        "/events/split",
        "/trial/q/j1/reference",
        "/trial/q/j2/it4",
        "/trial/torque/j1/limit",
        "/trial/modification/sigma_min/it0",
        "/trial/modification/threshold",
        "/scene/paths/tool",
    ):
        assert expected in paths, expected

    temporal: dict[str, int] = {}
    static: set[str] = set()
    for chunk in store.stream():
        if chunk.is_static:
            static.add(chunk.entity_path)
        else:
            temporal[chunk.entity_path] = temporal.get(chunk.entity_path, 0) + chunk.num_rows
    assert trials_in(temporal) == [0, 2, 4, 5]
    assert temporal["/trial/q/j1/it2"] == K
    assert temporal["/trial/q/j1/reference"] == K  # logged once
    assert temporal["/metrics/rms_joint_error"] == 6
    assert temporal["/scene/arm.link1"] == 1 + 4 * K  # initial pose + four trials
    assert "/scene/base" in static and "/scene/base" not in temporal  # welded: static pose
    assert "/scene/arm.link2/tet" in static
    assert not any(p.startswith("/scene/arm.link2/") for p in temporal)  # meshes only static


# --------------------------------------------------------------------------- crash, Ctrl-C

CHILD = """
import sys, time
import mujoco
sys.path.insert(0, {tests!r})
from test_recording import XML, fake_trial, new_recorder
from pathlib import Path
model = mujoco.MjModel.from_xml_string(XML)
resume = {resume}
rec = new_recorder(
    Path({path!r}), model, iterations=1000, resume=resume is not None, drop_from=resume
)
mode = {mode!r}
start = {start}
try:
    for i in range(start, start + {n}):
        rec.log_iteration(i, {{"rms_joint_error": 1.0 / (i + 1)}})
        rec.log_trial(**fake_trial(model, i))
        print(i, flush=True)
    print("ready", flush=True)
    if mode == "sigint":
        import os, signal
        os.kill(os.getpid(), signal.SIGINT)  # Ctrl-C in the middle of the next trial
    while mode != "done":
        time.sleep(0.05)  # "simulating" the next trial until killed
finally:
    if mode != "sigkill":
        rec.close()
"""


def run_child(path: Path, mode: str, n: int, *, start: int = 0, resume=None):
    code = CHILD.format(
        tests=str(Path(__file__).parent),
        path=str(path),
        mode=mode,
        n=n,
        start=start,
        resume=resume,
    )
    return subprocess.Popen(
        [sys.executable, "-c", textwrap.dedent(code)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(proc: subprocess.Popen, line: str, timeout: float = 20.0) -> list[str]:
    seen = []
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        out = proc.stdout.readline().strip()
        if not out and proc.poll() is not None:
            break
        seen.append(out)
        if out == line:
            return seen
    proc.kill()
    raise AssertionError(f"child never printed {line!r}: {seen} {proc.stderr.read()}")


def test_sigkill_mid_trial_leaves_finished_trials_then_resume(tmp_path: Path) -> None:
    path = tmp_path / "recording.rrd"
    proc = run_child(path, "sigkill", 3)
    wait_for(proc, "ready")
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)

    rows = read_rows(path)  # no footer, but readable
    assert trials_in(rows) == [0, 1, 2]
    assert rows["/trial/q/j2/it2"] == K
    assert rows["/metrics/rms_joint_error"] == 3
    assert not has_footer(path)

    # the run resumes from a checkpoint of iteration 2: iteration 2 is redone
    proc = run_child(path, "done", 2, start=2, resume=2)
    wait_for(proc, "ready")
    assert proc.wait(timeout=20) == 0, proc.stderr.read()
    assert has_footer(path)
    rows = read_rows(path)
    assert trials_in(rows) == [0, 1, 2, 3]
    assert rows["/trial/q/j2/it2"] == K  # not twice
    assert rows["/metrics/rms_joint_error"] == 4
    assert rows["/trial/q/j1/reference"] == K


def test_sigkill_while_logging_never_corrupts(tmp_path: Path) -> None:
    """Kill at arbitrary moments, also inside a commit: recording.rrd stays readable."""
    for delay in (0.05, 0.23):
        path = tmp_path / f"run{delay}" / "recording.rrd"
        proc = run_child(path, "sigkill", 400)
        done = wait_for(proc, "0")
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        rest = proc.stdout.read().split()
        finished = len(done) + len(rest)  # trials reported as logged before the kill
        logged = trials_in(read_rows(path))
        assert logged == list(range(len(logged)))
        assert len(logged) >= finished >= 1


def test_ctrl_c_closes_the_recording(tmp_path: Path) -> None:
    path = tmp_path / "recording.rrd"
    proc = run_child(path, "sigint", 2)
    wait_for(proc, "ready")
    assert proc.wait(timeout=20) != 0
    assert "KeyboardInterrupt" in proc.stderr.read()
    assert has_footer(path)
    assert trials_in(read_rows(path)) == [0, 1]
    assert not path.with_name("recording.rrd.work").exists()


def test_keyboard_interrupt_in_with_block(tmp_path: Path, model: mujoco.MjModel) -> None:
    path = tmp_path / "recording.rrd"
    with pytest.raises(KeyboardInterrupt), new_recorder(path, model) as rec:
        rec.log_trial(**fake_trial(model, 0))
        raise KeyboardInterrupt
    assert has_footer(path)
    assert trials_in(read_rows(path)) == [0]


def test_resume_drops_what_follows_the_checkpoint(tmp_path: Path, model: mujoco.MjModel) -> None:
    path = tmp_path / "recording.rrd"
    with new_recorder(path, model, log_every=2) as rec:
        for i in range(6):
            rec.log_iteration(i, {"rms_joint_error": 1.0})
            if rec.wants_trial(i):
                rec.log_trial(**fake_trial(model, i))
    with new_recorder(path, model, log_every=2, resume=True, drop_from=3) as rec:
        assert rec.logged_iterations == {0, 1, 2}
        rec.log_iteration(3, {"rms_joint_error": 0.5})
        rec.log_trial(**fake_trial(model, 3))
    assert has_footer(path)
    rows = read_rows(path)
    assert trials_in(rows) == [0, 2, 3]
    assert rows["/metrics/rms_joint_error"] == 4
    assert rows["/scene/arm.link1"] == 1 + 3 * K + 1  # two initial poses: new + resumed
    static = read_rows(path, static=True)
    assert static["/scene/arm.link2/tet"] == 2  # geometry not logged again (transform + mesh)


def test_one_writer_per_recording(tmp_path: Path) -> None:
    path = tmp_path / "recording.rrd"
    with Recorder(path, run_name="a", joint_names=JOINTS, tau=TAU):
        with pytest.raises(RecordingError, match="another process is writing"):
            Recorder(path, run_name="b", joint_names=JOINTS, tau=TAU, resume=True)
    Recorder(path, run_name="c", joint_names=JOINTS, tau=TAU, resume=True).close()  # free again


def test_recorder_without_model_or_trials(tmp_path: Path) -> None:
    path = tmp_path / "nested" / "recording.rrd"
    rec = Recorder(path, run_name="bare", joint_names=JOINTS, tau=TAU, commit_interval=0.0)
    rec.log_iteration(0, {"something": 1.0})
    assert read_rows(path)["/metrics/something"] == 1  # committed at once
    rec.close()
    rec.close()  # idempotent
    assert has_footer(path)
    assert os.listdir(path.parent) == ["recording.rrd"]


# --------------------------------------------------------------------------- the runner's adapter


class FakeEvent:
    def __init__(self, kind: str, at: int) -> None:
        self.kind, self.at = kind, at

    def describe(self) -> str:
        return f"{self.kind} at {self.at}"


def fake_run_objects(model: mujoco.MjModel):
    """Duck-typed env, task and config with what open_run_recording reads."""
    from types import SimpleNamespace

    traj = SimpleNamespace(joint_names=("arm/j1", "arm/j2"), tau=TAU)
    env = SimpleNamespace(
        model=model,
        trajectory=traj,
        torque_limits=np.array([2.0, 1.0]),
        target_position=lambda: np.array([0.3, 0.0, 0.2]),
    )
    return env, SimpleNamespace(name="fake"), SimpleNamespace(threshold=0.4, modification=True)


def fake_result(model: mujoco.MjModel, i: int, *, capture: bool, events=()):
    from types import SimpleNamespace

    from itnn_mujoco.training.result import IterationRecord

    t = fake_trial(model, i)
    record = IterationRecord(
        iteration=i, horizon=K - 1, reached=K - 1, full=True, rms_joint_error=0.1 / (i + 1),
        max_joint_error=0.2 / (i + 1), tool_error=0.01, box_error=float("nan"),
        peak_torque_ratio=0.5, saturated=0, updated=10, modified=3, fault="", wall_time=0.1,
        sim_time=K * TAU,
    )  # fmt: skip
    report = SimpleNamespace(
        events=list(events),
        sigma_min=t["sigma_min"][:-1],
        bound=t["bound"][:-1],
        absdet=t["absdet"][:-1],
        p=np.full(K - 1, 2.0),
    )
    cap = None
    if capture:
        cap = SimpleNamespace(
            t=np.arange(K) * TAU, q_des=t["q_des"], q=t["q"], torque=t["torque"][:-1],
            tool=t["tool_pos"], tool_des=t["tool_des"], box=np.full((K, 3), np.nan),
            xpos=t["body_xpos"], xquat=t["body_xquat"],
        )  # fmt: skip
    return record, report, cap


def test_run_recording_and_resume_backfill(tmp_path: Path, model: mujoco.MjModel) -> None:
    from itnn_mujoco.training.checkpoint import save_checkpoint
    from itnn_mujoco.training.recording import open_run_recording
    from itnn_mujoco.training.result import TrainingResult

    path = tmp_path / "run" / "recording.rrd"
    path.parent.mkdir()
    env, task, config = fake_run_objects(model)
    result = TrainingResult("fake", "tuned", {}, 0.005)
    with open_run_recording(path, env=env, task=task, threshold=config.threshold) as run:
        for i in range(4):
            events = [FakeEvent("split", 20)] if i == 1 else [FakeEvent("converged", K - 1)]
            record, report, cap = fake_result(model, i, capture=i in (0, 3), events=events)
            result.records.append(record)
            run.log_trial_result(record, report, cap)
    rows = read_rows(path)
    assert trials_in(rows) == [0, 3]
    assert rows["/trial/q/j1/it3"] == K and rows["/trial/torque/j1/it3"] == K  # NaN-padded
    assert "/metrics/box_error" not in rows  # NaN figures are left out
    assert rows["/metrics/log10/rms_joint_error"] == 4
    assert rows["/events/converged"] == 2  # trial 0 and trial 2 (after the split of trial 1)
    assert "/scene/paths/box" not in rows  # no box in this task

    # a crash lost iteration 4's metrics but its checkpoint was written: resume fills it in
    record, _, _ = fake_result(model, 4, capture=False)
    result.records.append(record)
    save_checkpoint(path.with_name("checkpoint.npz"), {}, {"result": result.to_mapping()})
    records = TrainingResult.from_mapping(result.to_mapping()).records  # as train() resumes
    with open_run_recording(
        path, env=env, task=task, threshold=config.threshold, resume=True, records=records
    ) as run:
        assert run.recorder.logged_iterations == {0, 1, 2, 3, 4}
        record, report, cap = fake_result(model, 5, capture=True)
        run.log_trial_result(record, report, cap)
    rows = read_rows(path)
    assert rows["/metrics/rms_joint_error"] == 6
    assert trials_in(rows) == [0, 3, 5]


def test_a_retraction_is_an_event_naming_its_instants(
    tmp_path: Path, model: mujoco.MjModel
) -> None:
    """A trial whose end replaced estimates (controller.retraction) logs one event at
    its first instant that names every run of instants; a trial without logs none."""
    from itnn_mujoco.training.recording import open_run_recording

    path = tmp_path / "recording.rrd"
    env, task, config = fake_run_objects(model)
    with open_run_recording(path, env=env, task=task, threshold=config.threshold) as run:
        for i in range(3):
            record, report, cap = fake_result(model, i, capture=False)
            report.retracted = np.isin(np.arange(K - 1), [5, 6, 7, 12]) if i == 1 else None
            run.log_trial_result(record, report, cap)
    assert read_rows(path)["/events/retraction"] == 1
