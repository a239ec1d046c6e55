"""Error-decay references: the file, the bands, the check's verdicts and its one-line errors."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from itnn_mujoco.cli import main
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.training.decay_check import check, envelope, running_min
from itnn_mujoco.training.reference import (
    Bands,
    DecayCurve,
    Reference,
    load_reference,
    reference_text,
    task_identity,
    write_reference,
)

TRIALS = 30


def curve(scale=1.0, *, start=0, trials=TRIALS, task="two_link", identity="sha256:abc"):
    """A decaying curve: 1e-2 · 0.7^i down to a floor of 5e-5 rad, ``scale``× from ``start``."""
    i = np.arange(trials)
    rms = np.maximum(1e-2 * 0.7**i, 5e-5)
    rms[start:] *= scale
    mx = 2.5 * rms
    conv = next((int(k) for k in range(1, trials) if (mx[k:] <= 5e-3).all()), None)
    return DecayCurve(task, identity, "nn", "tuned", rms, mx, np.ones(trials, bool), conv, 5e-3)


def ref_of(c, **bands):
    return Reference(c, Bands(**bands), "decay.toml")


def test_a_run_passes_against_its_own_reference_and_a_tiny_change():
    ref = ref_of(curve())
    assert check(curve(), ref).passed
    assert check(curve(1 + 1e-9), ref).passed


def test_a_worse_late_error_fails_naming_figure_band_and_trial():
    ref = ref_of(curve())
    result = check(curve(4.0, start=20), ref)
    assert not result.passed
    figures = {v.figure for v in result.violations}
    assert {"late_rms", "rms"} <= figures
    first_rms = next(v for v in result.violations if v.figure == "rms")
    assert first_rms.trial == 20 + 2  # the running minimum over 3 trials sees it at 22
    assert first_rms.band == "curve_factor × ref + curve_floor"
    assert first_rms.value == pytest.approx(4 * 5e-5) and first_rms.ratio > 1
    assert "rms at trial 22" in first_rms.describe()
    table = result.table()
    assert "OUTSIDE" in table and "late_rms" in table


def later(c, by):
    """``c`` with trials up to its converged trial + ``by`` above Ω_D (it converges later)."""
    mx = c.max.copy()
    mx[: c.converged + by] = np.maximum(mx[: c.converged + by], 2 * c.omega_d)
    return dataclasses.replace(c, max=mx)


def test_slower_convergence_fails_the_converged_band_only_beyond_k():
    base = curve()
    conv = [
        v for v in check(later(base, 3), ref_of(base)).violations if v.figure == "converged_trial"
    ]
    assert conv == []  # 3 trials later: within converged_within = 3
    run = later(base, 4)
    bad = [v for v in check(run, ref_of(base)).violations if v.figure == "converged_trial"]
    assert len(bad) == 1 and bad[0].value == base.converged + 4
    assert bad[0].limit == base.converged + 3 and bad[0].trial is None
    assert "converged_within 3" in bad[0].band


def test_a_trial_cut_short_is_outside_where_the_reference_ran_full():
    run = curve()
    full = run.full.copy()
    full[25] = False
    run = dataclasses.replace(run, full=full)
    # it converges again only after it: the converged band sees it
    result = check(run, ref_of(curve()))
    assert [(v.figure, v.value) for v in result.violations if v.trial is None] == [
        ("converged_trial", 26)
    ]
    # the curve: a running minimum of 3 hides one cut trial, smoothing = 1 shows it
    assert not [v for v in result.violations if v.figure == "rms"]
    bad = check(run, ref_of(curve(), smoothing=1)).violations
    assert [v.trial for v in bad if v.figure == "rms"] == [25]


def test_envelope_follows_a_lag_and_a_floor():
    ref = np.array([8.0, 4.0, 2.0, 1.0])
    assert running_min(np.array([3.0, 1.0, 2.0, 5.0]), 2).tolist() == [3.0, 1.0, 1.0, 2.0]
    assert envelope(ref, 2.0, 0.5, 1, 1).tolist() == [16.5, 16.5, 8.5, 4.5]
    assert envelope(ref, 1.0, 0.0, 0, 1).tolist() == ref.tolist()


def test_the_file_round_trips_and_keeps_its_bands(tmp_path):
    c = curve()
    path = write_reference(ref_of(c, late_factor=1.7), tmp_path / "decay.toml")
    back = load_reference(path)
    assert back.bands == Bands(late_factor=1.7)
    assert back.curve.task == c.task and back.curve.trials == TRIALS
    assert back.curve.converged == c.converged
    np.testing.assert_allclose(back.curve.rms, c.rms, rtol=1e-5)
    assert check(c, back).passed
    assert [p.name for p in tmp_path.iterdir()] == ["decay.toml"]  # no temporary left


def test_fewer_trials_another_task_or_controller_are_one_line_errors():
    ref = ref_of(curve())
    cases = [
        (curve(trials=20), "task.trials = 20: expected a run with at least the reference's 30"),
        (curve(task="three_dof"), "expected a run of the task this reference was made from"),
        (curve(identity="sha256:other"), "a changed two_link"),
        (dataclasses.replace(curve(), controller="pd_gravity"), "a run of controller 'nn'"),
    ]
    for run, text in cases:
        with pytest.raises(ConfigError) as info:
            check(run, ref)
        msg = str(info.value)
        assert text in msg and "\n" not in msg and msg.startswith("decay.toml: ")


def _bad(tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_reference(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{path}: ")
    return msg


def test_bad_reference_files_name_the_file_key_value_and_expected(tmp_path):
    good = reference_text(ref_of(curve()))
    assert "valid TOML" in _bad(tmp_path, "format = [")
    assert "task.trials is missing: expected an integer ≥ 1" in _bad(
        tmp_path, good.replace("trials = 30\n", "")
    )
    assert "task.trials = '30': expected an integer ≥ 1" in _bad(
        tmp_path, good.replace("trials = 30\n", 'trials = "30"\n')
    )
    assert "bands.late_factor = 0.5: expected a number ≥ 1" in _bad(
        tmp_path, good.replace("late_factor = 2.0", "late_factor = 0.5")
    )
    assert "bands.wiggle = 1: expected one of" in _bad(
        tmp_path, good.replace("[bands]", "[bands]\nwiggle = 1")
    )
    assert "curve.rms" in _bad(tmp_path, good.replace("rms = [", "rms = [0.1, "))
    with pytest.raises(ConfigError, match="an existing reference file"):
        load_reference(tmp_path / "none.toml")


# ------------------------------------------------------------------ the commands, on real runs
@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    base = ["train", "two_link", "--iterations", "8", "--quiet", "--no-record", "--runs", root]
    assert main([*map(str, base), "--name", "a"]) == 0
    assert main([*map(str, base), "--name", "slow", "--set", "controller.Lambda=3.0"]) == 0
    assert main([*map(str, base[:3]), "6", *map(str, base[4:]), "--name", "short"]) == 0
    return root


def test_reference_then_check_of_the_same_run_passes(runs, tmp_path, capsys):
    ref = tmp_path / "decay.toml"
    assert main(["reference", str(runs / "a"), "-o", str(ref)]) == 0
    assert "converged at trial" in capsys.readouterr().out
    doc = load_reference(ref)
    summary = json.loads((runs / "a" / "summary.json").read_text())
    assert doc.curve.trials == 8 and doc.curve.converged == summary["converged_iteration"]
    assert main(["check", str(runs / "a"), str(ref)]) == 0
    out = capsys.readouterr().out
    assert "passed" in out and not (runs / "a" / "decay_check.png").exists()


def test_check_of_a_slower_run_fails_with_a_table_and_a_picture(runs, tmp_path, capsys):
    ref = tmp_path / "decay.toml"
    assert main(["reference", str(runs / "a"), "-o", str(ref)]) == 0
    capsys.readouterr()
    assert main(["check", str(runs / "slow"), str(ref)]) == 1
    out, err = capsys.readouterr()
    assert "OUTSIDE" in out and "outside: rms at trial" in out
    assert "(curve_factor × ref + curve_floor)" in out  # the figure, the trial, the band
    assert "itnn check: failed:" in err and str(runs / "slow" / "decay_check.png") in err
    assert (runs / "slow" / "decay_check.png").stat().st_size > 10_000


def test_check_refuses_a_shorter_run_and_a_bad_file_in_one_line(runs, tmp_path, capsys):
    ref = tmp_path / "decay.toml"
    assert main(["reference", str(runs / "a"), "-o", str(ref)]) == 0
    capsys.readouterr()
    assert main(["check", str(runs / "short"), str(ref)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "task.trials = 6: expected a run with at least" in err
    good = ref.read_text()
    other = good.replace('name = "two_link"', 'name = "three_dof"')  # another task's file
    ref.write_text(other.replace("identity = ", 'identity = "sha256:0123456789abcdef"  # '))
    assert main(["check", str(runs / "a"), str(ref)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "expected a run of the task this reference was made from" in err
    assert "(three_dof sha256:0123456789abcdef)" in err and "is of task 'two_link'" in err
    ref.write_text(good.replace('name = "two_link"', "name = 3"))
    assert main(["check", str(runs / "a"), str(ref)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"itnn check: error: {ref}: task.name = 3: expected the task's name (a string)")


def test_a_task_identity_holds_no_absolute_path(tmp_path):
    """Two clones (or venvs) at different paths give the same identity for a task whose
    files and asset folder hold the same bytes; a changed byte in the folder changes it."""
    specs = []
    for where in ("a", "b"):
        assets = tmp_path / where / "assets"
        (assets / "meshes").mkdir(parents=True)
        (assets / "meshes" / "link.stl").write_bytes(b"solid link")
        (tmp_path / where / "arm.xml").write_text("<mujoco/>")
        specs.append({"robot": {"model": str(tmp_path / where / "arm.xml"), "assets": str(assets)}})
    assert task_identity(specs[0]) == task_identity(specs[1])
    (tmp_path / "b" / "assets" / "meshes" / "link.stl").write_bytes(b"solid link2")
    assert task_identity(specs[0]) != task_identity(specs[1])
