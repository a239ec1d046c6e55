"""Baselines are first-class runs: ``itnn train --controller X`` writes the run folder an NN run
writes, through the same loop, and its recording has the NN run's entities (less the NN's own
modification diagnostics)."""

from __future__ import annotations

import json
import warnings

import pytest
from rerun.chunk import RrdReader

from itnn_mujoco.cli import main
from itnn_mujoco.controllers.registry import CONTROLLERS

ARGS = ["train", "two_link", "--iterations", "3", "--record-every", "2", "--quiet"]


def entity_paths(path) -> set[str]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {chunk.entity_path for chunk in RrdReader(path).stream()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    out = {}
    for controller in ("nn", "pd_gravity", "computed_torque", "ilc", "adaptive_rbf", "law11"):
        code = main([*ARGS, "--controller", controller, "--runs", str(root), "--name", controller])
        assert code == 0, controller
        out[controller] = root / controller
    return out


def test_nn_run_has_the_modification_diagnostics(runs):
    paths = entity_paths(runs["nn"] / "recording.rrd")
    assert {"/trial/modification/sigma_min/it0", "/trial/modification/p/it2"} <= paths


@pytest.mark.parametrize("controller", ["pd_gravity", "computed_torque", "ilc", "adaptive_rbf"])
def test_baseline_run_folder_and_recording(runs, controller):
    run = runs[controller]
    summary = json.loads((run / "summary.json").read_text())
    canonical = "arimoto_ilc" if controller == "ilc" else controller
    assert summary["controller"] == canonical and summary["iterations"] == 3
    assert summary["knows"] and len(summary["records"]) == 3
    assert summary["final_full_horizon"] and summary["faults"] == 0
    learns = controller in ("ilc", "adaptive_rbf")
    assert summary["learns"] == learns
    assert (run / "checkpoint.npz").exists() == learns  # a checkpoint only where it learns
    assert (run / "error_decay.png").exists()
    nn = entity_paths(runs["nn"] / "recording.rrd")
    got = entity_paths(run / "recording.rrd")
    # the NN's own: its modification diagnostics and its segmentation events
    # and its learning panel (the update ‖ΔŴ‖ and the gains tr F of its networks)
    # (split / extend / converged: the baselines have no segmentation, no events here)
    own = ("/trial/modification", "/trial/learning", "/events/", "/metrics/markers/")
    nn_only = {p for p in nn if p.startswith(own)}
    # "converged" appears where a run converged (the tuned NN does within 3 trials)
    conv = ("/events/converged", "/metrics/markers/converged")
    assert nn_only and {p for p in got if not p.startswith(conv)} == {
        p for p in nn - nn_only if not p.startswith(conv)
    }


def test_a_learning_baseline_resumes(runs, capsys):
    run = runs["ilc"]
    assert main(["train", "--resume", str(run), "--iterations", "4", "--quiet"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["iterations"] == 4 and summary["controller"] == "arimoto_ilc"


def test_law11_run_says_why_it_cannot_start(runs):
    summary = json.loads((runs["law11"] / "summary.json").read_text())
    assert summary["faults"] == 3 and "rank 0 of 2" in summary["note"]


@pytest.mark.parametrize("name", sorted(CONTROLLERS))
def test_eval_rebuilds_a_run_of_every_registry_controller(runs, name, capsys):
    """``itnn eval RUN`` on a run of each registry entry gives the run's own frozen final
    trial back (the same controller, settings and learned state), figure for figure."""
    controller = {"arimoto_ilc": "ilc"}.get(name, name)
    capsys.readouterr()
    code = main(["eval", str(runs[controller]), "--json"])
    out = capsys.readouterr()
    assert code == 0, out.err
    got = json.loads(out.out)
    summary = json.loads((runs[controller] / "summary.json").read_text())
    final = summary["final_eval"]
    for key in ("reached", "full", "rms_joint_error", "max_joint_error", "fault"):
        assert got[key] == final[key], (name, key)
    assert got["trained_iterations"] == summary["iterations"]  # a test above resumes one
    if name == "law11":  # from zero weights it cannot start: the fault, not an error
        assert got["reached"] == 0 and "singular coupling" in got["fault"]
    else:
        assert got["full"] and not got["fault"]
