"""scripts/burst.py (the burst diagnosis of docs/algorithm.md §9), CI-sized."""

from __future__ import annotations

import pytest


def test_burst_script_reports_a_run_without_a_burst(capsys, script):
    """Five two-link trials converge at 1 and do not burst: the script says so."""
    assert script("burst").main(["--task", "two_link", "--iterations", "5"]) == 0
    out = capsys.readouterr().out
    assert "converged at 1" in out
    assert "no burst after convergence in 5 trials" in out


def test_burst_script_refuses_an_unknown_cell(script):
    with pytest.raises(SystemExit, match="a cell of sweep 'suite'"):
        script("burst").main(["--cell", "jaco-nonesuch-s0"])


def test_burst_script_refuses_a_malformed_hold(script):
    with pytest.raises(SystemExit, match="--hold 150-200: expected FROM:TO@TRIAL"):
        script("burst").main(["--task", "two_link", "--iterations", "1", "--hold", "150-200"])


def test_clipped_step_script_refuses_a_baseline_cell(script):
    with pytest.raises(SystemExit, match=r"clipped_step\.py: .*does not learn"):
        script("clipped_step").main(["--cell", "jaco-computed_torque-s0"])


def _rms_lines(out: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith("trial ")]


def test_clipped_step_drop_of_every_sample_repeats_the_first_trial(capsys, script):
    """--drop keeps a trial's samples out of the update: with all of trial 0's dropped
    the networks stay at zero weights (no probe, no target correction), so trial 1 is
    trial 0 again; without --drop it is not."""
    base = ["--task", "two_link", "--iterations", "1"]
    base += ["--set", "controller.probe=0", "--set", "controller.position_learning=0"]
    assert script("clipped_step").main([*base, "--drop", "0:100000@0"]) == 0
    dropped = _rms_lines(capsys.readouterr().out)
    assert len(dropped) == 2
    assert dropped[0].split(":", 1)[1] == dropped[1].split(":", 1)[1]
    assert script("clipped_step").main(base) == 0
    learned = _rms_lines(capsys.readouterr().out)
    assert learned[0].split(":", 1)[1] != learned[1].split(":", 1)[1]


def test_clipped_step_refuses_a_malformed_drop(script):
    with pytest.raises(SystemExit, match="--drop 83-90: expected FROM:TO@TRIAL"):
        script("clipped_step").main(["--task", "two_link", "--iterations", "1", "--drop", "83-90"])


def test_clipped_step_lists_contacts_by_body_pair(script):
    """The contact listing names body pairs: before the reach the box rests on the table
    (the world body), and nothing touches the hand."""
    from itnn_mujoco.controllers.nn import make_controller
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.task import load_task

    env = make_environment(load_task("jaco_pick_place"))
    _, _, pairs = script("clipped_step")._trial(env, make_controller(env, env.spec.controller))
    assert ("box/", "world") in pairs[0]
    assert not any("finger" in a or "finger" in b for a, b in pairs[0])


def _clipped(out: str) -> list[str]:
    return [line.strip() for line in out.splitlines() if line.strip().startswith("clipped: k")]


def test_a_finger_tap_of_the_probed_trial_leaves_no_clipped_step_when_it_is_taken_out(
    capsys, script
):
    """The suite's Jaco variant v1: in trial 0 (zero weights, 110 mrad off there) a
    finger tip taps the table at k = 86–87, and no later trial touches it. Learned from
    (retraction = 0, one_off_ratio = 0), the tap ends in Ĝ and converged trial 2 asks
    1.44× a wrist's limit at k = 86. Retracted after trial 1 (the default), or kept out
    of every update as a one-off (one_off_ratio = 6), trial 2 clips nowhere."""
    base = ["--cell", "jaco_variants-v1-tuned-s0", "--iterations", "2"]
    assert script("clipped_step").main([*base, "--set", "controller.retraction=0"]) == 0
    learned = _clipped(capsys.readouterr().out)
    assert any(line.startswith("clipped: k = 86, joint 4") for line in learned)
    assert script("clipped_step").main(base) == 0
    out = capsys.readouterr().out
    assert "81–89" in out  # the instants around the tap, retracted at trial 1's end
    assert "trial 2: RMS" in out and not _clipped(out)
    one_off = ["--set", "controller.retraction=0", "--set", "controller.one_off_ratio=6"]
    assert script("clipped_step").main([*base, *one_off]) == 0
    out = capsys.readouterr().out
    assert "trial 2: RMS" in out and not _clipped(out)


def test_burst_hold_wraps_the_controllers_update_as_it_is_called(capsys, script):
    """--hold replaces the controller's batched update with one that undoes it for some
    instants; it must take the update's arguments as end_trial passes them (the
    samples kept out as one-offs among them), or every --hold run fails."""
    args = ["--task", "two_link", "--iterations", "3", "--hold", "0:100000@1"]
    assert script("burst").main(args) == 0
    assert "converged at" in capsys.readouterr().out


def test_clipped_step_per_joint_finds_the_light_arms_chattering_wrist(capsys, script):
    """Trial 0 of the light arm runs on the prior P₀ alone, and its one-step loop is
    unstable: the wrist (the smallest limit) jumps between its limits. --per-joint
    counts, per joint, the clipped steps and those beyond the opposite limit a step
    before; the two-link arm, whose trial 0 is a contraction, has none."""
    assert (
        script("clipped_step").main(["--task", "light_arm", "--iterations", "0", "--per-joint"])
        == 0
    )
    lines = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  joint ")]
    assert len(lines) == 4  # one per joint, no per-step listing
    counts = [[int(w) for w in ln.replace(":", " ").split() if w.isdigit()] for ln in lines]
    # "joint j: C of N steps clipped, A beyond ...": A ≤ C ≤ N
    assert all(a <= c <= n for _, c, n, a in counts)
    _, clipped, steps, alternating = counts[3]  # the wrist
    assert clipped > steps // 2 and alternating > 0.9 * clipped
    assert (
        script("clipped_step").main(["--task", "two_link", "--iterations", "0", "--per-joint"]) == 0
    )
    two = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("  joint ")]
    assert len(two) == 2 and all(" 0 of " in ln and " 0 beyond" in ln for ln in two)
