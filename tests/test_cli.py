"""The ``itnn`` command line: bad input is one message and exit 2, never a traceback.

Exit codes: 0 done, 2 bad input (task file, option, checkpoint; argparse's
usage errors too), 1 a failure of the program, 130 Ctrl-C. Messages name
the file, the key, the value and what was expected.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import itnn_mujoco
from itnn_mujoco import cli
from itnn_mujoco.cli import EXIT_INTERRUPTED, main
from itnn_mujoco.errors import EXIT_BAD_INPUT, EXIT_FAILURE
from itnn_mujoco.testbed.task import MODELS_DIR, shipped_tasks
from itnn_mujoco.training.checkpoint import save_checkpoint

TWO_LINK = shipped_tasks()["two_link"].read_text()


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def bad_input(capsys, *argv: str) -> str:
    """Run, check exit 2 and no traceback, return stderr."""
    code, _, err = run(capsys, *argv)
    assert code == EXIT_BAD_INPUT, err
    assert "Traceback" not in err
    return err


def write(tmp_path: Path, text: str, name: str = "mine.toml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


# -- task files -------------------------------------------------------------------
@pytest.mark.parametrize(
    "change,message",
    [
        (
            ("[controller]\n", "[controller]\nc = 1.5\n"),
            "controller.c = 1.5: expected a number in (0, 1)",
        ),
        (
            ("[controller]\n", "[controller]\nthreshold = 0\n"),
            "controller.threshold = 0.0: expected a positive number (T > 0)",
        ),
        (
            ("[controller]\n", "[controller]\nsegments = { omega = 0.1, omega_d = 0.2 }\n"),
            "controller.segments.omega_d = 0.2: expected a number in (0, omega = 0.1)",
        ),
        (
            ("tau = 0.01 ", "tau = 0.015 "),
            "tau = 0.015: expected a multiple of physics_step = 0.002 s",
        ),
        (
            ('tool_site = "tip"', 'tool_site = "tip"\ncolour = "red"'),
            "robot.colour = 'red': expected one of the keys: assets, base, fingers, joints, kind,",
        ),
        (
            ("[controller]\n", '[controller]\ngamma = "big"\n'),
            "controller.gamma = 'big': expected a number",
        ),
        (
            ('model = "two_link.xml"', 'model = "no_such_arm.xml"'),
            "robot.model = 'no_such_arm.xml': expected an existing MJCF file",
        ),
        (("tau = 0.01 ", "tau = = 0.01 "), "line 5 = 'tau = = 0.01"),
    ],
)
def test_bad_task_file(tmp_path, capsys, change, message):
    assert change[0] in TWO_LINK
    p = write(tmp_path, TWO_LINK.replace(*change, 1))
    err = bad_input(capsys, "train", p, "--runs", tmp_path / "runs", "--quiet")
    assert err.startswith(f"itnn train: error: {p}: {message}"), err
    assert not (tmp_path / "runs").exists()  # nothing written for bad input


def test_negative_payload_mass(tmp_path, capsys):
    text = shipped_tasks()["jaco_pick_place"].read_text().replace("mass = 0.3", "mass = -0.3")
    p = write(tmp_path, text)
    err = bad_input(capsys, "train", p, "--quiet")
    assert f"{p}: payload.mass = -0.3: expected a mass in (0, 2] kg" in err


def test_missing_task_file(tmp_path, capsys):
    err = bad_input(capsys, "train", tmp_path / "nowhere.toml")
    assert f"task = '{tmp_path / 'nowhere.toml'}': expected an existing task file" in err
    shipped = sorted(
        p.stem for p in (Path(itnn_mujoco.__file__).parent / "testbed" / "tasks").glob("*.toml")
    )
    assert ", ".join(shipped) in err and "two_link" in shipped  # every shipped task, named


def test_task_file_that_is_a_folder(tmp_path, capsys):
    err = bad_input(capsys, "train", tmp_path)
    assert "expected a task file (TOML), not a folder" in err


def _mjcf_task(tmp_path: Path, xml: str) -> Path:
    (tmp_path / "arm.xml").write_text(xml)
    return write(tmp_path, TWO_LINK.replace('model = "two_link.xml"', 'model = "arm.xml"'))


def test_mjcf_that_does_not_compile(tmp_path, capsys):
    xml = (MODELS_DIR / "two_link.xml").read_text()
    xml = xml.replace("<worldbody>", '<worldbody><geom type="mesh" mesh="no_such_mesh"/>', 1)
    p = _mjcf_task(tmp_path, xml)
    err = bad_input(capsys, "train", p, "--runs", tmp_path / "runs", "--quiet")
    assert f"{p}: robot.model = '{tmp_path / 'arm.xml'}': the model does not compile: " in err
    assert "no_such_mesh' not found" in err


def test_mjcf_that_is_not_xml(tmp_path, capsys):
    p = _mjcf_task(tmp_path, "<mujoco><worldbody>")
    err = bad_input(capsys, "train", p, "--quiet")
    assert f"{p}: robot.model = '{tmp_path / 'arm.xml'}': expected a valid MJCF file" in err


# -- command-line options -------------------------------------------------------------
@pytest.mark.parametrize(
    "sets,message",
    [
        (["controller.c=1.5"], "controller.c = 1.5: expected a number in (0, 1)"),
        (["controller.c=0"], "controller.c = 0.0: expected a number in (0, 1)"),
        (["controller.threshold=-1"], "controller.threshold = -1.0: expected a positive number"),
        (["controller.segments.omega_d=0.3"], "controller.segments.omega_d = 0.3: expected a"),
        (["tau=0.015"], "tau = 0.015: expected a multiple of physics_step = 0.002 s"),
        (["tau=0"], "tau = 0.0: expected a positive period (s)"),
        (["controller.colour=3"], "controller.colour = 3: expected one of the keys:"),
        (["controller.gamma=big"], "controller.gamma = 'big': expected a number"),
        (["disturbances.torque.kind=pink"], "disturbances.torque.kind = 'pink': expected one of"),
        (["disturbances.sensor.q_std=-1"], "disturbances.sensor.q_std = (-1.0,): expected"),
        (["waypoints[1].hold=-1"], "waypoints[1].hold = -1.0: expected a duration ≥ 0 (s)"),
        (["controller.c=0.4", "tau=-1"], "tau = -1.0: expected a positive period (s)"),
    ],
)
def test_bad_set_option(capsys, sets, message):
    argv = ["train", "two_link", "--quiet"]
    for s in sets:
        argv += ["--set", s]
    err = bad_input(capsys, *argv)
    assert f"with --set {' '.join(sets)}: {message}" in err, err


def test_set_payload_mass_negative(capsys):
    err = bad_input(capsys, "train", "--set", "payload.mass=-1", "--quiet")
    assert "payload.mass = -1.0: expected a mass in (0, 2] kg" in err


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--set", "controller.c"], "--set = 'controller.c': expected KEY=VALUE"),
        (["--set", "tau.x=1"], "--set tau.x = '1': expected a key inside a table"),
        (["--set", "waypoints[9].hold=1"], "--set waypoints[9].hold = '1': expected an index"),
        (["--set", "tau[0]=1"], "--set tau[0] = '1': expected an index only into an array"),
        (["--set", "a-b=1"], "--set a-b = '1': expected KEY=VALUE with a KEY like controller.c"),
        (["--name", "a/b"], "--name = 'a/b': expected a folder name (no '/', not '.' or '..')"),
        (["--name", ".."], "--name = '..': expected a folder name"),
    ],
)
def test_bad_train_option(capsys, argv, message):
    err = bad_input(capsys, "train", "two_link", "--quiet", *argv)
    assert f"itnn train: error: {message}" in err, err


@pytest.mark.parametrize(
    "argv,message",
    [
        (["train", "--iterations", "0"], "--iterations 0: expected an integer ≥ 1"),
        (["train", "--record-every", "0"], "--record-every 0: expected an integer ≥ 1"),
        (["train", "--seed", "-1"], "--seed -1: expected an integer ≥ 0"),
        (["train", "--iterations", "many"], "argument --iterations: invalid int value: 'many'"),
        (["train", "--scheme", "fast"], "argument --scheme: invalid choice: 'fast'"),
        (["juggle"], "argument command: invalid choice: 'juggle'"),
        ([], "the following arguments are required: command"),
    ],
)
def test_usage_errors_exit_2(capsys, argv, message):
    """One line, ``itnn CMD: error: …`` as the README promises: no argparse usage block."""
    err = bad_input(capsys, *argv)
    assert message in err, err
    assert "usage:" not in err and err.count("\n") == 1, err
    prog = "itnn train" if argv and argv[0] == "train" else "itnn"
    assert err.startswith(f"{prog}: error: "), err


def test_help_exits_0(capsys):
    code, out, _ = run(capsys, "train", "--help")
    assert code == 0 and "--resume" in out


def test_runs_folder_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "runs"
    f.write_text("")
    err = bad_input(capsys, "train", "two_link", "--runs", f, "--quiet")
    assert f"--runs = '{f}': expected a folder for the run folders (this is a file)" in err


# -- run folders and checkpoints --------------------------------------------------------
@pytest.fixture(scope="module")
def done_run(tmp_path_factory) -> Path:
    """A finished 2-trial run (no recording)."""
    runs = tmp_path_factory.mktemp("runs")
    argv = ["train", "two_link", "--runs", str(runs), "--name", "a", "--iterations", "2"]
    assert main([*argv, "--quiet", "--no-record"]) == 0
    return runs / "a"


def test_existing_run_name(capsys, done_run):
    err = bad_input(capsys, "train", "two_link", "--runs", done_run.parent, "--name", "a")
    assert f"--name = 'a': expected a new run name ({done_run} exists: use --resume" in err


def test_resume_refuses_a_task_or_settings(capsys, done_run):
    err = bad_input(capsys, "train", "two_link", "--resume", done_run, "--set", "tau=0.02")
    assert f"--resume = '{done_run}': expected no TASK, --set: a resumed run keeps" in err
    err = bad_input(capsys, "train", "--resume", done_run, "--seed", "3")
    assert "expected no --seed:" in err


def test_resume_or_eval_without_a_checkpoint(tmp_path, capsys):
    for argv in (["train", "--resume", tmp_path / "nope"], ["eval", tmp_path / "nope"]):
        err = bad_input(capsys, *argv)
        assert f"{tmp_path / 'nope' / 'checkpoint.npz'}: no checkpoint here" in err


def test_corrupt_and_incomplete_checkpoints(tmp_path, capsys):
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    (run_dir / "checkpoint.npz").write_bytes(b"not a zip file")
    err = bad_input(capsys, "eval", run_dir)
    assert f"{run_dir / 'checkpoint.npz'}: not a checkpoint (not an .npz archive" in err
    assert "allow_pickle" not in err
    with open(run_dir / "checkpoint.npz", "wb") as fh:  # an .npz of Python objects
        np.savez(fh, a=np.array([object()], dtype=object))
    err = bad_input(capsys, "eval", run_dir)
    assert "not a checkpoint (it holds Python objects" in err and "allow_pickle" not in err
    save_checkpoint(run_dir / "checkpoint.npz", {"W": np.zeros(1)}, {"task": "x"})
    for argv in (["eval", run_dir], ["train", "--resume", run_dir]):
        err = bad_input(capsys, *argv)
        assert f"{run_dir / 'checkpoint.npz'}: incomplete checkpoint (no 'task_spec')" in err


def test_checkpoint_of_another_shape(capsys, done_run, tmp_path):
    from itnn_mujoco.training.checkpoint import load_checkpoint

    arrays, meta = load_checkpoint(done_run / "checkpoint.npz")
    arrays["W"] = arrays["W"][:5]
    bad = tmp_path / "bad"
    bad.mkdir()
    save_checkpoint(bad / "checkpoint.npz", arrays, meta)
    err = bad_input(capsys, "eval", bad)
    assert "does not fit its task (W: shape" in err


def test_eval_of_a_run(capsys, done_run):
    code, out, _ = run(capsys, "eval", done_run)
    assert code == 0 and "networks after 2 trials, frozen" in out
    lines = {ln.split()[0]: ln for ln in out.splitlines()[1:]}
    assert lines["rms_joint_error"].endswith(" rad") and lines["tool_error"].endswith(" m")
    assert "of 350 samples" in lines["reached"]
    assert "fault" not in lines  # no fault: no empty fault line


def test_resume_of_a_finished_run_changes_nothing_and_says_so(capsys, done_run):
    files = {p.name: p.read_bytes() for p in done_run.iterdir()}
    code, out, _ = run(capsys, "train", "--resume", done_run, "--quiet")
    assert code == 0
    assert f"{done_run} is complete (2 of 2 trials" in out and "no file changed" in out
    assert {p.name: p.read_bytes() for p in done_run.iterdir()} == files


def test_resume_cannot_shorten_a_run(capsys, done_run):
    err = bad_input(capsys, "train", "--resume", done_run, "--iterations", "1")
    assert "--iterations = 1: expected at least the 2 trials" in err


def test_resume_extends_a_run_and_says_from_where(capsys, tmp_path):
    argv = ["train", "two_link", "--runs", tmp_path, "--name", "x", "--quiet", "--no-record"]
    assert run(capsys, *argv, "--iterations", "2")[0] == 0
    code, out, _ = run(capsys, "train", "--resume", tmp_path / "x", "--iterations", "3", "--quiet")
    assert code == 0 and "resuming at trial 2 of 3" in out
    summary = json.loads((tmp_path / "x" / "summary.json").read_text())
    assert summary["iterations"] == 3


def test_printed_summary(capsys, tmp_path):
    argv = ["train", "two_link", "--runs", tmp_path, "--name", "s", "--quiet", "--no-record"]
    code, out, _ = run(capsys, *argv, "--iterations", "2")
    assert code == 0
    summary = json.loads((tmp_path / "s" / "summary.json").read_text())
    assert f"saturated steps, all trials  {summary['saturated_steps']}" in out
    assert "converged_iteration" in out and "None" not in out
    if summary["converged_iteration"] is None:
        assert "not converged" in out
    i = summary["final_iteration"]
    assert f"final figures from           trial {i}" in out
    assert "recording.rrd" not in out  # --no-record: no recording to open


# -- the scheme rule: file (scheme, then keys), then the command line (scheme, then --set) ------
def _trained(capsys, tmp_path, *argv):
    code, out, err = run(
        capsys, "train", *argv, "--runs", tmp_path, "--name", "s", "--iterations", "1",
        "--quiet", "--no-record", "--overwrite",
    )  # fmt: skip
    assert code == 0, err
    return json.loads((tmp_path / "s" / "summary.json").read_text()), out


def test_scheme_paper_keeps_the_set_overrides(capsys, tmp_path):
    summary, out = _trained(
        capsys, tmp_path, "two_link", "--scheme", "paper",
        "--set", 'controller.init="neighbour"', "--set", "controller.window=5",
    )  # fmt: skip
    cfg = summary["config"]
    assert cfg["init"] == "neighbour" and cfg["window"] == 5
    assert cfg["position_learning"] == 0.0  # the other departures are off
    assert summary["scheme"] == "paper" and summary["departures"] == ["init", "window"]
    assert "scheme paper + init, window" in out


def test_set_controller_scheme_paper_labels_the_run_paper(capsys, tmp_path):
    summary, _ = _trained(capsys, tmp_path, "two_link", "--set", 'controller.scheme="paper"')
    assert summary["scheme"] == "paper" and summary["departures"] == []
    assert summary["config"]["init"] == "zero" and summary["config"]["window"] == 0


def test_scheme_paper_in_a_task_file(capsys, tmp_path):
    plain = write(tmp_path, TWO_LINK.replace("[controller]", '[controller]\nscheme = "paper"', 1))
    summary, _ = _trained(capsys, tmp_path, plain)
    assert summary["scheme"] == "paper" and summary["departures"] == []  # every departure off
    named = write(
        tmp_path,
        TWO_LINK.replace("[controller]", '[controller]\nscheme = "paper"\nwindow = 3', 1),
        "named.toml",
    )
    summary, _ = _trained(capsys, tmp_path, named)
    assert summary["scheme"] == "paper" and summary["departures"] == ["window"]
    assert summary["config"]["window"] == 3
    summary, _ = _trained(capsys, tmp_path, named, "--set", "controller.c=0.4")
    assert summary["scheme"] == "paper" and summary["departures"] == ["window"]
    # the command line comes after the file: --scheme paper turns the file's window off
    summary, _ = _trained(capsys, tmp_path, named, "--scheme", "paper")
    assert summary["departures"] == [] and summary["config"]["window"] == 0
    summary, _ = _trained(capsys, tmp_path, named, "--scheme", "tuned")
    assert summary["scheme"] == "tuned" and summary["config"]["window"] == 2


def test_a_probe_setting_while_the_probe_is_off_is_refused_not_ignored(capsys, tmp_path):
    """probe_trials, probe_axis and probe_run_floor do nothing with probe = 0: naming one
    (in --set or in the file) with another value than its off one is an error that names
    the key and the value; probe = 0 alone, and the off values, run."""
    off = "no probe setting while the probe is off (controller.probe = 0"
    err = bad_input(
        capsys, "train", "two_link", "--set", "controller.probe=0",
        "--set", "controller.probe_trials=3",
    )  # fmt: skip
    assert f"--set controller.probe_trials = 3: expected {off}" in err
    err = bad_input(
        capsys, "train", "two_link", "--scheme", "paper", "--set", "controller.probe_run_floor=0.5"
    )
    assert f"--set controller.probe_run_floor = 0.5: expected {off}" in err
    bad = write(
        tmp_path,
        TWO_LINK.replace("[controller]", '[controller]\nscheme = "paper"\nprobe_run_floor = 0.5'),
    )
    err = bad_input(capsys, "train", str(bad))
    assert f"{bad}: controller.probe_run_floor = 0.5: expected {off}" in err
    # a paper table is validated as the paper scheme (the probe off), not as the tuned one
    axis = write(
        tmp_path,
        TWO_LINK.replace(
            "[controller]", '[controller]\nscheme = "paper"\nprobe_axis = "iteration"'
        ),
        "axis.toml",
    )
    err = bad_input(capsys, "train", str(axis))
    assert f"{axis}: controller.probe_axis = 'iteration': expected {off}" in err
    summary, _ = _trained(capsys, tmp_path, "two_link", "--set", "controller.probe=0")
    assert summary["config"]["probe"] == 0.0
    fine = write(
        tmp_path,
        TWO_LINK.replace("[controller]", "[controller]\nprobe = 0\nprobe_trials = 1"),
        "fine.toml",
    )
    summary, _ = _trained(capsys, tmp_path, fine)
    assert summary["config"]["probe"] == 0.0


def test_two_different_schemes_on_the_command_line_are_refused(capsys):
    err = bad_input(
        capsys, "train", "two_link", "--scheme", "tuned", "--set", 'controller.scheme="paper"'
    )
    assert "--set controller.scheme = 'paper': expected the same scheme as --scheme tuned" in err
    err = bad_input(capsys, "train", "two_link", "--set", 'controller.scheme="fast"')
    assert "--set controller.scheme = 'fast': expected 'tuned' or 'paper'" in err


# -- nothing printed before a refusal -------------------------------------------------------
def test_an_unreachable_place_prints_no_header(capsys, tmp_path):
    from itnn_mujoco.testbed.task import default_task_path

    text = default_task_path().read_text()
    text = text.replace("position = [0.45, -0.15]", "position = [2.5, -0.15]", 1)
    p = write(tmp_path, text, "far.toml")
    code, out, err = run(capsys, "train", p, "--runs", tmp_path / "runs", "--quiet")
    assert code == EXIT_BAD_INPUT and out == "", out
    assert "place.position = [2.5, -0.15]: expected a tool pose" in err
    assert not (tmp_path / "runs").exists()  # nothing created


def test_compare_with_an_unknown_controller_prints_no_header(capsys, tmp_path):
    code, out, err = run(capsys, "compare", "two_link", "--controllers", "foo", "--out", tmp_path)
    assert code == EXIT_BAD_INPUT and out == "", out
    assert "itnn compare: error: --controllers = 'foo': expected one of" in err


def test_help_texts(capsys):
    code, out, _ = run(capsys, "demo", "--help")
    assert code == 0 and "synthetic" in out and "Ω_D" in out
    code, out, _ = run(capsys, "train", "--help")
    assert code == 0 and "default: jaco_pick_place" in " ".join(out.split())


# -- failures, Ctrl-C, faults ---------------------------------------------------------------
def test_a_bug_exits_1_with_its_traceback(capsys, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr("itnn_mujoco.training.runner.train", broken)
    code, _, err = run(capsys, "train", "two_link", "--quiet", "--runs", "/nonexistent-unused")
    assert code == EXIT_FAILURE
    assert "itnn train: internal error (a bug" in err and "RuntimeError: boom" in err


def test_an_os_failure_exits_1_without_traceback(capsys, monkeypatch):
    def full(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr("itnn_mujoco.training.runner.train", full)
    code, _, err = run(capsys, "train", "two_link", "--quiet")
    assert code == EXIT_FAILURE and "Traceback" not in err
    assert "itnn train: failed: [Errno 28] No space left on device" in err


def test_ctrl_c_exits_130(capsys, monkeypatch, tmp_path):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr("itnn_mujoco.training.runner.train", interrupted)
    code, _, err = run(capsys, "train", "two_link", "--quiet", "--runs", tmp_path)
    assert code == EXIT_INTERRUPTED and "continue with `itnn train --resume" in err
    monkeypatch.setattr("itnn_mujoco.testbed.task.load_task", interrupted)
    code, _, err = run(capsys, "train", "two_link", "--quiet")
    assert code == EXIT_INTERRUPTED and "interrupted" in err


def test_faults_are_reported_on_stderr_and_the_run_goes_on(capsys, monkeypatch, tmp_path):
    from itnn_mujoco.training import runner

    real_train = runner.train

    def train_with_a_fault(*args, on_trial=None, **kwargs):
        def hook(rec):
            if rec.iteration == 1:
                rec = dataclasses.replace(rec, fault="non-finite torque at k=7")
            on_trial(rec)

        return real_train(*args, on_trial=hook, **kwargs)

    monkeypatch.setattr(runner, "train", train_with_a_fault)
    code, _, err = run(
        capsys, "train", "two_link", "--runs", tmp_path, "--iterations", "3", "--quiet"
    )
    assert code == 0
    assert "itnn train: trial 1: fault at k=" in err and "non-finite torque at k=7" in err
    assert "the run goes on" in err


def test_disturbances_are_announced(capsys, tmp_path):
    code, out, _ = run(
        capsys,
        "train",
        "two_link",
        "--runs",
        tmp_path,
        "--iterations",
        "1",
        "--quiet",
        "--no-record",
        "--set",
        "disturbances.sensor.q_std=0.001",
    )
    assert code == 0
    assert "disturbances: sensor noise std q [0.001] rad" in out


# -- a real process ---------------------------------------------------------------------------
def test_subprocess_bad_input_exit_2_no_traceback(tmp_path):
    p = write(tmp_path, TWO_LINK.replace("[controller]\n", "[controller]\nc = 1.5\n", 1))
    env = dict(os.environ, MUJOCO_GL="egl")
    for argv in (["train", str(p)], ["train", "two_link", "--iterations", "0"]):
        proc = subprocess.run(
            [sys.executable, "-m", "itnn_mujoco.cli", *argv],
            capture_output=True,
            text=True,
            env=env,
            timeout=120,
            cwd=tmp_path,
        )
        assert proc.returncode == EXIT_BAD_INPUT, proc.stderr
        assert "Traceback" not in proc.stderr
    assert "expected an integer ≥ 1" in proc.stderr


def test_module_exports():
    assert cli.EXIT_INTERRUPTED == 130


def test_set_reaches_into_arrays_of_tables():
    from itnn_mujoco.testbed.task import load_task

    task = cli.apply_overrides(load_task("two_link"), ["waypoints[1].hold=0.3", "controller.c=0.4"])
    assert task.waypoints[1].hold == 0.3 and task.controller.c == 0.4


def test_demo_learns_the_synthetic_plant(capsys):
    """`itnn demo` (no MuJoCo, no input limits: the tuned scheme without the probe) runs both
    schemes from zero weights; the tuned one tracks the whole horizon within Ω_D quickly."""
    code, out, _ = run(capsys, "demo", "--iterations", "12")
    assert code == 0
    paper, tuned = out.strip().splitlines()[-2:]
    assert paper.startswith("paper:") and tuned.startswith("tuned:")
    assert "within Ω_D at trial 1;" in tuned or "within Ω_D at trial 2;" in tuned


def test_train_warns_when_the_planned_motion_needs_more_than_the_torque_limits(tmp_path, capsys):
    """The two-link's moves made 20× more aggressive (200 rad/s²) ask the motors for
    more than their limits (contact-free inverse dynamics): one warning line on stderr,
    naming the joint, and the run goes on; the shipped task asks for less and gets none."""
    fast = ["--set", "robot.max_acceleration=[200]", "--set", "robot.max_velocity=[10]"]
    base = ["train", "two_link", "--iterations", "1", "--no-record", "--quiet"]
    code, _, err = run(capsys, *base, "--runs", tmp_path / "fast", *fast)
    assert code == 0
    (line,) = [ln for ln in err.splitlines() if ln.startswith("itnn train: warning:")]
    assert "× the torque limit of" in line and "robot.max_velocity" in line
    code, _, err = run(capsys, *base, "--runs", tmp_path / "shipped")
    assert code == 0 and "warning" not in err


# -- --scheme equals the scheme, field by field (issue 31) ------------------------------------
def _fields(cfg, prefix: str = "") -> dict:
    """Every field of a config, nested ones as ``segments.omega_d``."""
    out = {}
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_fields(value, f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


def _differ(a, b) -> list[str]:
    fa, fb = _fields(a), _fields(b)
    assert fa.keys() == fb.keys()
    return sorted(k for k in fa if fa[k] != fb[k])


@pytest.mark.parametrize("scheme", ["tuned", "paper"])
def test_scheme_option_is_the_scheme_field_by_field(capsys, tmp_path, scheme):
    """`--scheme tuned` is the default tuned config and `--scheme paper` is
    ControllerConfig.paper(), every field, nested ones included (the two-link's file
    sets only Λ = 10, the default); summary.json lists every field that is off the
    paper's value. (--scheme tuned once left segments.reset_allowance off, unlisted.)"""
    from itnn_mujoco.core.config import ControllerConfig

    expected = ControllerConfig() if scheme == "tuned" else ControllerConfig.paper()
    for argv in (["--scheme", scheme], ["--set", f'controller.scheme="{scheme}"']):
        summary, _ = _trained(capsys, tmp_path, "two_link", *argv)
        got = ControllerConfig.from_mapping(summary["config"])
        assert _differ(got, expected) == [], _differ(got, expected)
        assert summary["scheme"] == scheme
        on = _differ(got, ControllerConfig.paper())  # what departs from the paper
        assert sorted(summary["departures"]) == on
    if scheme == "tuned":
        assert "segments.reset_allowance" in on and "init" in on
        # and the file's own default (no --scheme) is the same run
        summary, _ = _trained(capsys, tmp_path, "two_link")
        assert _differ(ControllerConfig.from_mapping(summary["config"]), expected) == []
    else:
        assert on == []


def test_scheme_tuned_after_a_paper_file_turns_every_departure_on(capsys, tmp_path):
    """A paper task file with --scheme tuned: every departure at its tuned value,
    the file's open values (here γ, Ω_D) kept."""
    from itnn_mujoco.core.config import ControllerConfig, SegmentConfig

    text = TWO_LINK.replace("[controller]", '[controller]\nscheme = "paper"\ngamma = 2.0', 1)
    plain = write(tmp_path, text)
    summary, _ = _trained(capsys, tmp_path, plain, "--scheme", "tuned")
    got = ControllerConfig.from_mapping(summary["config"])
    assert _differ(got, ControllerConfig(gamma=2.0, segments=SegmentConfig())) == []


# -- options a controller would ignore are refused --------------------------------------------
def _one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


BASELINE_NAMES = ["pd_gravity", "computed_torque", "arimoto_ilc", "adaptive_rbf"]


def test_the_registry_says_which_controllers_take_a_config():
    from itnn_mujoco.controllers.registry import CONTROLLERS

    assert {k for k, v in CONTROLLERS.items() if v.takes_config} == {"nn", "law11"}
    assert {k for k, v in CONTROLLERS.items() if not v.takes_config} == set(BASELINE_NAMES)


@pytest.mark.parametrize("controller", BASELINE_NAMES)
def test_scheme_and_controller_settings_on_a_baseline_are_refused(capsys, tmp_path, controller):
    runs = tmp_path / "runs"
    base = ["train", "two_link", "--controller", controller, "--runs", runs, "--quiet"]
    err = _one_line(bad_input(capsys, *base, "--scheme", "paper"))
    assert err.startswith(
        f"itnn train: error: --scheme = 'paper': expected no --scheme with --controller "
        f"{controller} (it takes no ControllerConfig"
    ), err
    err = _one_line(bad_input(capsys, *base, "--set", "controller.gamma=3"))
    assert (
        f"--set controller.gamma = 3: expected no controller.* setting with --controller "
        f"{controller}" in err
    ), err
    err = _one_line(bad_input(capsys, *base, "--set", 'controller.scheme="paper"'))
    assert "--set controller.scheme = 'paper': expected no controller.* setting" in err
    assert not runs.exists()


def test_a_baseline_takes_its_precision_and_task_settings(capsys, tmp_path):
    """What does apply to a baseline is accepted: Ω_D (converged_iteration's precision)
    and the task's own settings."""
    code, _, err = run(
        capsys, "train", "two_link", "--controller", "pd_gravity", "--runs", tmp_path,
        "--name", "pd", "--iterations", "1", "--quiet", "--no-record",
        "--set", "controller.segments.omega_d=0.01", "--set", "tau=0.02",
    )  # fmt: skip
    assert code == 0, err
    summary = json.loads((tmp_path / "pd" / "summary.json").read_text())
    assert summary["controller"] == "pd_gravity"


def test_an_empty_run_name_is_refused_not_replaced(capsys, tmp_path):
    err = _one_line(bad_input(capsys, "train", "two_link", "--name", "", "--runs", tmp_path))
    assert "itnn train: error: --name = '': expected a folder name" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "argv,option",
    [
        (["--live-port", "9999"], "--live-port = 9999"),
        (["--web-port", "9999"], "--web-port = 9999"),
        (["--bind", "0.0.0.0"], "--bind = '0.0.0.0'"),
        (["--live-linger", "5"], "--live-linger = 5.0"),
    ],
)
def test_live_options_without_live_are_refused(capsys, tmp_path, argv, option):
    err = _one_line(bad_input(capsys, "train", "two_link", "--runs", tmp_path, *argv))
    assert f"itnn train: error: {option}: expected --live as well" in err
    assert list(tmp_path.iterdir()) == []


def test_web_options_without_web_are_refused(capsys, tmp_path):
    err = _one_line(bad_input(capsys, "view", tmp_path, "--port", "9999"))
    assert "itnn view: error: --port = 9999: expected --web as well" in err


def test_bad_live_linger(capsys, tmp_path):
    err = _one_line(bad_input(capsys, "train", "two_link", "--live", "--live-linger", "-1"))
    assert "--live-linger = -1.0: expected a number of seconds ≥ 0" in err


# -- the command line answers before it imports the stack ------------------------------------
HEAVY = ("mujoco", "dm_control", "mink", "numba", "ray", "rerun", "pandas", "matplotlib", "numpy")

IMPORTS = """
import contextlib, io, sys
from itnn_mujoco.cli import main
with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
    codes = [main(argv) for argv in ARGVS]
heavy = sorted({m.split(".")[0] for m in sys.modules} & set(HEAVY))
print(codes, heavy)
"""


@pytest.mark.parametrize(
    "argvs,codes",
    [
        ([], []),
        ([["--help"], ["train", "--help"], ["view", "--help"]], [0, 0, 0]),
        ([["train", "--iterations", "0"], ["juggle"], ["train", "--scheme", "x"]], [2, 2, 2]),
    ],
)
def test_help_and_usage_errors_import_no_simulator(argvs, codes):
    """`import itnn_mujoco.cli`, `itnn --help`, `itnn train --help` and argument errors
    import none of MuJoCo, numba, Ray, Rerun, pandas, matplotlib, numpy (what made --help take
    3 s; scripts/bench_cli.py measures the time)."""
    code = f"ARGVS = {argvs!r}\nHEAVY = {HEAVY!r}\n" + IMPORTS
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"{codes} []", proc.stdout


def test_lazy_subcommands_keep_their_help(capsys):
    """compare and sweep, whose parsers load with their modules, are listed by
    `itnn --help` and give their full help when asked."""
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "compare" in out and "sweep" in out
    for name in cli._LAZY_COMMANDS:
        code, out, _ = run(capsys, name, "--help")
        assert code == 0 and f"usage: itnn {name}" in out and "--" in out


def test_shipped_names_without_the_testbed():
    assert cli._shipped_names() == list(shipped_tasks())
