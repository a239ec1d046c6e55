"""A CI-sized comparison of both shipped tasks: only orderings that hold by a wide margin."""

import json

import numpy as np
import pytest

from itnn_mujoco.cli import main
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.studies.compare import compare
from itnn_mujoco.studies.comparison import CONTROLLERS


@pytest.fixture(scope="module")
def jaco():
    return compare("jaco_pick_place", 30)


@pytest.fixture(scope="module")
def two_link():
    return compare("two_link", 30)


def final(result, key):
    return result.final_rms(key)


def tail_median(result, key, trials=10):
    recs = result[key].records[-trials:]
    assert all(r.full for r in recs), f"{key}: a trial of the last {trials} was not full"
    return float(np.median([r.rms_joint_error for r in recs]))


@pytest.mark.parametrize("name", ["jaco", "two_link"])
def test_every_controller_ran_the_same_number_of_trials(name, request):
    result = request.getfixturevalue(name)
    assert result.keys() == list(CONTROLLERS)
    for run in result.runs:
        if run.key != "law11_warm":
            assert len(run.records) == 30, run.key
        assert [r.iteration for r in run.records] == list(range(30 - len(run.records), 30)), run.key
    # non-learning: two simulated, identical trials, replicated
    for key in ("pd_gravity", "computed_torque"):
        run = result[key]
        assert run.measured_trials == 2 and not run.learns
        assert len({r.rms_joint_error for r in run.records}) == 1


@pytest.mark.parametrize("name", ["jaco", "two_link"])
def test_orderings_that_theory_and_the_runs_agree_on(name, request):
    r = request.getfixturevalue(name)
    pd = final(r, "pd_gravity")
    # the exact model beats feedback on it
    assert final(r, "computed_torque") < pd / 3
    # learning the feedforward beats a fixed feedback with the model's gravity
    assert final(r, "arimoto_ilc") < pd / 2
    assert tail_median(r, "arimoto_ilc") < pd / 2
    # the NN controller, tuned, tracks the whole horizon within Ω_D and ends below PD + g
    assert r["nn_tuned"].result.converged_iteration is not None
    assert tail_median(r, "nn_tuned") < pd / 2
    # and it learned: far below its own first trial
    first = r["nn_tuned"].records[0]
    assert first.full and tail_median(r, "nn_tuned") < first.rms_joint_error / 10


@pytest.mark.parametrize("name", ["jaco", "two_link"])
def test_law11_cannot_start_from_zero_weights(name, request):
    run = request.getfixturevalue(name)["law11"]
    assert all(r.fault == "singular coupling at k=0" and r.reached == 0 for r in run.records)
    assert run.result.converged_iteration is None
    assert "rank 0" in run.note


def test_adaptive_rbf_learns_along_the_trials(jaco, two_link):
    for r in (jaco, two_link):
        recs = r["adaptive_rbf"].records
        assert recs[-1].full and recs[-1].rms_joint_error < 0.3 * recs[0].rms_joint_error


def test_paper_scheme_is_slower_than_the_tuned_one(jaco):
    # after 30 trials the plain scheme still splits the Jaco trajectory
    assert jaco["nn_paper"].result.converged_iteration is None
    assert jaco["nn_tuned"].result.converged_iteration < 30


def test_table_plot_and_records(jaco, tmp_path):
    paths = jaco.write(tmp_path)
    md = paths["markdown"].read_text()
    for run in jaco.runs:
        assert f"| {run.label} |" in md
    assert "singular coupling at k=0" in md and "comparison.png" in md
    assert paths["plot"].stat().st_size > 20_000
    doc = json.loads(paths["json"].read_text())
    assert [row["key"] for row in doc["rows"]] == jaco.keys()
    assert doc["runs"][0]["result"]["records"][0]["iteration"] == 0


def test_unknown_controller_is_refused():
    with pytest.raises(ConfigError, match="nn_tuned, nn_paper"):
        compare("two_link", 2, controllers=["nn_tuned", "lqr"])
    with pytest.raises(ConfigError, match="law11_warm"):
        compare("two_link", 2, controllers=["law11_warm"])


def test_cli_compare(tmp_path, capsys):
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            "two_link",
            "--iterations",
            "3",
            "--out",
            str(out),
            "--controllers",
            "pd_gravity,arimoto_ilc,law11",
            "--quiet",
        ]
    )
    assert code == 0
    assert (out / "comparison.md").exists() and (out / "comparison.png").exists()
    text = capsys.readouterr().out
    assert "| Arimoto PD-type ILC |" in text
    assert main(["compare", "two_link", "--controllers", "lqr", "--out", str(out)]) == 2
