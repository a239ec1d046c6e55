"""Training runs on the testbed: error decay, resume, summary, eval."""

import itertools
import json

import numpy as np
import pytest

from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.checkpoint import load_checkpoint
from itnn_mujoco.training.runner import RunSettings, make_controller, run_trial, train


@pytest.fixture(scope="module")
def two_link():
    return load_task("two_link")


def test_two_link_error_decays_below_one_percent_of_first_full_trial(two_link):
    """Regression test on error decay (tuned scheme, CI-sized)."""
    cfg = two_link.controller.for_scheme("tuned")
    res = train(two_link, cfg, RunSettings(iterations=60, record=False, final_eval=False))
    first = next(r for r in res.records if r.full)
    last = res.records[-1]
    assert last.full
    assert last.rms_joint_error < 0.01 * first.rms_joint_error, (
        first.rms_joint_error,
        last.rms_joint_error,
    )
    assert res.converged_iteration is not None and res.converged_iteration < 40
    # converged: every later trial is full and within Ω_D
    assert all(
        r.full and r.max_joint_error <= cfg.segments.omega_d
        for r in res.records[res.converged_iteration :]
    )


def test_paper_scheme_is_reachable_and_learns(two_link):
    """The plain scheme learns: each segment's error falls from outside Ω to within Ω_D,
    so the horizon extends, and the sample where a trial leaves Ω moves on."""
    # the paper's Ḡ = cγ I from zero weights needs γ chosen from this arm's M⁻¹ (σ 4.4 … 15;
    # the task file carries the library's γ, docs/algorithm.md §9)
    cfg = two_link.controller.for_scheme("paper").replace(gamma=10.0)
    assert (cfg.init, cfg.window, cfg.position_learning) == ("zero", 0, 0.0)
    res = train(
        two_link, cfg, RunSettings(iterations=25, record=False, final_eval=False, scheme="paper")
    )
    N = res.records[0].reached
    omega, omega_d = cfg.segments.omega, cfg.segments.omega_d
    assert res.records[0].full
    exits = [r.reached for r in res.records if r.horizon == N and not r.full]
    assert len(exits) >= 5, exits
    assert all(b > a for a, b in itertools.pairwise(exits)), exits  # the horizon extends
    assert exits[-1] >= 3 * exits[0], exits
    # within each segment [0, h): the error falls from outside Ω to within Ω_D
    segments = {}
    for r in res.records:
        if r.horizon < N:
            segments.setdefault(r.horizon, []).append(r.max_joint_error)
    split_error = {r.reached: r.max_joint_error for r in res.records if r.horizon == N}
    done = [h for h, errs in segments.items() if errs[-1] <= omega_d]
    assert len(done) >= 4, segments
    for h in done:
        assert split_error[h] > omega and segments[h][-1] < 0.1 * split_error[h]


def test_resume_continues_bit_for_bit(tmp_path, two_link):
    cfg = two_link.controller.for_scheme("tuned")
    straight = tmp_path / "straight"
    train(
        two_link, cfg, RunSettings(iterations=12, record=False, final_eval=False), run_dir=straight
    )
    split = tmp_path / "split"
    train(two_link, cfg, RunSettings(iterations=7, record=False, final_eval=False), run_dir=split)
    res = train(
        two_link,
        cfg,
        RunSettings(iterations=12, record=False, final_eval=False),
        run_dir=split,
        resume=True,
    )
    a, _ = load_checkpoint(straight / "checkpoint.npz")
    b, meta = load_checkpoint(split / "checkpoint.npz")
    for key in ("W", "F", "e_prev", "z_offset", "trained"):
        np.testing.assert_array_equal(a[key], b[key])
    assert int(b["iteration"]) == 12 and len(res.records) == 12
    assert meta["result"]["records"][6]["iteration"] == 6


def test_requested_torque_and_saturation_per_joint(two_link):
    """The requested peak exceeds the limit where the applied one is clipped to it, and the
    per-joint saturation counts are the steps at which that joint's applied torque sits at
    its limit (counted here from the captured torques, not from the runner's counter)."""
    env = make_environment(two_link)
    # the identity floor at the library's γ: cγ = 0.3 far below this arm's M⁻¹ (4.4 … 15), a
    # stiff feedback whose first trials saturate
    ctrl = make_controller(env, two_link.controller.for_scheme("tuned").replace(probe=0.0))
    lim = np.asarray(env.torque_limits)
    saturated_trials = 0
    for _ in range(3):
        _, rec, cap = run_trial(env, ctrl, capture=True)
        at_limit = np.isclose(np.abs(cap.torque), lim, rtol=0, atol=1e-12)  # (K, n)
        assert rec.saturated_per_joint == tuple(int(v) for v in at_limit.sum(axis=0))
        assert rec.saturated == int(at_limit.any(axis=1).sum())
        assert rec.peak_torque_ratio <= 1.0
        if rec.saturated:
            saturated_trials += 1
            assert rec.peak_torque_ratio == 1.0 and rec.requested_torque_ratio > 1.0
        else:
            assert rec.requested_torque_ratio == rec.peak_torque_ratio
    assert saturated_trials >= 1


def test_summary_json_has_the_figures(tmp_path, two_link):
    cfg = two_link.controller.for_scheme("tuned")
    train(two_link, cfg, RunSettings(iterations=3, record=False), run_dir=tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text())
    for key in (
        "task",
        "iterations",
        "converged_iteration",
        "final_rms_joint_error_rad",
        "final_max_joint_error_rad",
        "final_tool_error_m",
        "box_to_target_error_m",
        "peak_torque_ratio",
        "requested_torque_ratio",
        "saturated_steps",
        "saturated_steps_per_joint",
        "departures",
        "final_iteration",
        "final_full_horizon",
        "wall_time_s",
        "simulated_time_s",
    ):
        assert key in summary
    assert summary["iterations"] == 3 and summary["task"] == "two_link"


def test_frozen_eval_does_not_change_weights(two_link):
    cfg = two_link.controller.for_scheme("tuned")
    env = make_environment(two_link)
    ctrl = make_controller(env, cfg)
    run_trial(env, ctrl)
    W = ctrl.networks.W.copy()
    _, rec_a, _ = run_trial(env, ctrl, learn=False)
    _, rec_b, _ = run_trial(env, ctrl, learn=False)
    np.testing.assert_array_equal(W, ctrl.networks.W)
    assert rec_a.rms_joint_error == rec_b.rms_joint_error  # identical reset, same weights


def test_jaco_pick_place_learns_from_zero_weights():
    """Regression test on error decay for the main task (CI-sized: 40 trials).

    Full-size figures (150 trials) are in the README; this guards the decay:
    converged by trial 20, RMS joint error of the last 5 trials below 0.1 mrad
    (the issue's figure for trial 150), box placed by the fingers within 5 mm.
    """
    task = load_task("jaco_pick_place")
    cfg = task.controller.for_scheme("tuned")
    assert cfg.segments.omega <= 0.2 and cfg.segments.omega_d <= 0.005
    res = train(task, cfg, RunSettings(iterations=40, record=False, final_eval=False))
    assert res.converged_iteration is not None and 1 <= res.converged_iteration <= 20
    last = res.records[-1]
    tail = [r.rms_joint_error for r in res.records[-5:]]
    assert all(r.full for r in res.records[-5:]) and np.median(tail) < 1e-4, tail
    assert last.box_error < 0.005
    # saturation dies out as it learns (with the floor there is none from trial 10 on)
    N = last.reached
    early = sum(r.saturated for r in res.records[10:20])
    late = sum(r.saturated for r in res.records[-10:])
    assert late < 0.01 * 10 * N and late <= 0.1 * early, (early, late)
    first_full_after_learning = next(r for r in res.records[1:] if r.full)
    assert last.rms_joint_error < 0.2 * first_full_after_learning.rms_joint_error


def test_training_run_writes_a_readable_recording(tmp_path, two_link):
    """`itnn train`'s recording of a real run, read back with rerun.chunk.RrdReader."""
    from rerun.chunk import RrdReader

    from itnn_mujoco.training.recording import read_rows

    cfg = two_link.controller.for_scheme("tuned")
    res = train(
        two_link, cfg, RunSettings(iterations=6, record_every=5, final_eval=False), run_dir=tmp_path
    )
    path = tmp_path / "recording.rrd"
    store = RrdReader(path).store()  # a closed recording has its footer
    paths = set(store.schema().entity_paths())
    joints = ("shoulder", "elbow")
    for i in (0, 5):  # first, every 5th, last
        for j in joints:
            assert any(
                p.startswith("/trial/q/") and p.endswith(f"/it{i}") and j in p for p in paths
            ), (i, j, sorted(paths)[:20])
    assert not any(p.endswith("/it3") for p in paths)  # not logged in full
    rows = read_rows(path)
    reached = res.records[0].reached
    q_rows = {p: r for p, r in rows.items() if p.startswith("/trial/q/") and p.endswith("/it0")}
    assert q_rows and all(r == reached + 1 for r in q_rows.values())
    metric = next(p for p in rows if p.endswith("rms_joint_error") and "log10" not in p)
    assert rows[metric] >= len(res.records)  # one row per iteration (also stamped on `step`)
    static = read_rows(path, static=True)
    assert any(p.startswith("/scene/") for p in static)  # the arm's geoms, logged once


def test_cli_eval_prints_the_frozen_trial(tmp_path, two_link, capsys):
    from itnn_mujoco.cli import main

    cfg = two_link.controller.for_scheme("tuned")
    train(
        two_link,
        cfg,
        RunSettings(iterations=4, record=False, final_eval=False),
        run_dir=tmp_path / "run",
    )
    assert main(["eval", str(tmp_path / "run"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["trained_iterations"] == 4 and doc["reached"] >= 1
    assert set(doc) >= {"rms_joint_error", "max_joint_error", "box_error", "peak_torque_ratio"}


def test_disturbed_run_is_a_function_of_the_seed_and_resumes_bit_for_bit(tmp_path, two_link):
    """`itnn train` with [disturbances]: the seed decides every draw, the checkpoint keeps
    the generator, so a resumed run ends with the weights of an uninterrupted one."""
    from itnn_mujoco.cli import apply_overrides

    task = apply_overrides(
        two_link, ["disturbances.sensor.q_std=2e-4", "disturbances.torque.std=0.05"]
    )
    assert task.disturbances.active
    cfg = task.controller.for_scheme("tuned")

    def run(name, iterations, seed=0, resume=False):
        return train(
            task,
            cfg,
            RunSettings(iterations=iterations, seed=seed, record=False, final_eval=False),
            run_dir=tmp_path / name,
            resume=resume,
        )

    a = run("a", 8)
    run("b", 4)
    b = run("b", 8, resume=True)
    run("c", 8, seed=1)
    wa, _ = load_checkpoint(tmp_path / "a" / "checkpoint.npz")
    wb, _ = load_checkpoint(tmp_path / "b" / "checkpoint.npz")
    wc, _ = load_checkpoint(tmp_path / "c" / "checkpoint.npz")
    np.testing.assert_array_equal(wa["W"], wb["W"])
    assert [r.rms_joint_error for r in a.records] == [r.rms_joint_error for r in b.records]
    assert not np.array_equal(wa["W"], wc["W"])  # another seed, other draws
    clean = train(two_link, cfg, RunSettings(iterations=8, record=False, final_eval=False))
    assert clean.records[-1].rms_joint_error != a.records[-1].rms_joint_error
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert "sensor" in summary["disturbances"]


def test_set_scheme_paper_turns_the_departures_off(two_link):
    from itnn_mujoco.cli import apply_overrides

    task = apply_overrides(two_link, ['controller.scheme="paper"'])
    assert task.controller.departures == ()
    assert task.controller.gamma == two_link.controller.gamma  # the task's own values stay
    task = apply_overrides(two_link, ['controller.scheme="paper"', "controller.window=3"])
    assert task.controller.departures == ("window",)
