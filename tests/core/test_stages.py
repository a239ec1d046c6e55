"""The departures as stages (core/stages/): one interface, one build, checkpoints as before."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from itnn_mujoco.core import stages
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
from itnn_mujoco.core.stages import Stage

DATA = Path(__file__).parents[1] / "data" / "checkpoint_two_link_v1"
N = 120


def _controller(**settings) -> IterativeNNController:
    problem = TrackingProblem(np.zeros((N + 1, 3)), np.eye(3), 0.01, (0, 1, 2), np.full(3, 5.0))
    return IterativeNNController(problem, ControllerConfig(**settings), kernel=False)


def _hashes(ctrl: IterativeNNController) -> dict[str, str]:
    return {
        k: hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest()
        for k, v in ctrl.state_dict().items()
    }


class Nothing(Stage):
    """A departure that does nothing: it excludes no sample and changes nothing."""

    name = "nothing"

    def __init__(self) -> None:
        self.calls: set[str] = set()

    def start_trial(self, host, trial):
        self.calls.add("start_trial")

    def exclude(self, host, end):
        self.calls.add("exclude")
        return np.zeros(end.K, bool)

    def after_trial(self, host, end):
        self.calls.add("after_trial")


def _run(first_order, ctrl, trials=6):
    tap = {40: np.array([30.0, -20.0, 10.0])}  # trial 0 only: an event for the one-offs
    reports = [first_order.trial(ctrl, push=lambda k: tap.get(k, 0.0))]
    reports += [first_order.trial(ctrl) for _ in range(trials - 1)]
    return reports


@pytest.mark.parametrize("where", [0, -1])
def test_a_stage_that_does_nothing_leaves_a_run_bit_identical(first_order, monkeypatch, where):
    """Adding a departure is one module, one line where the stages are built and its
    field: a trivial stage put into the list (first or last) has its hooks called and
    changes no bit of the run (every other departure on, the one-offs too)."""
    settings = dict(one_off_ratio=6.0)
    plain = _controller(**settings)
    ref = _run(first_order, plain)
    build, nothing = stages.build, Nothing()

    def with_nothing(config, problem, rule):
        built = build(config, problem, rule)
        built.insert(len(built) if where == -1 else 0, nothing)
        return built

    monkeypatch.setattr(stages, "build", with_nothing)
    plugged = _controller(**settings)
    assert plugged.stages[where] is nothing and len(plugged.stages) == len(plain.stages) + 1
    got = _run(first_order, plugged)
    assert nothing.calls == {"start_trial", "exclude", "after_trial"}
    assert _hashes(plugged) == _hashes(plain)
    for a, b in zip(ref, got, strict=True):
        assert np.array_equal(a.u, b.u) and np.array_equal(a.dW, b.dW)


def test_build_encodes_the_dependencies():
    """Retraction and one-offs need the probe, the probe needs the floor."""
    names = lambda ctrl: [s.name for s in ctrl.stages]  # noqa: E731
    full = ["init", "probe", "one_off_ratio", "retraction", "error_weighting"]
    full += ["position_learning", "settle"]
    assert names(_controller(one_off_ratio=6.0)) == full
    no_probe = _controller(probe=0.0, one_off_ratio=6.0, retraction=6.0)
    assert names(no_probe) == ["init", "error_weighting", "position_learning", "settle"]
    paper = IterativeNNController(_controller().problem, ControllerConfig.paper())
    assert names(paper) == [] and paper.P is None and not paper.probing


def test_attributes_do_not_depend_on_the_configuration():
    """The same attributes whatever is on; the checkpoint is the union of the stages'."""
    tuned, paper = (
        _controller(),
        IterativeNNController(_controller().problem, ControllerConfig.paper()),
    )
    assert set(vars(tuned)) == set(vars(paper))
    keys = [set(s.state()) for s in tuned.stages]
    assert sum(len(k) for k in keys) == len(set().union(*keys))  # no key twice
    assert set(paper.state_dict()) < set(tuned.state_dict())


def test_a_checkpoint_of_the_code_before_the_stages_resumes_bit_identically(
    tmp_path, monkeypatch, script
):
    """tests/data/checkpoint_two_link_v1: trial 6 of a two_link run written by the code
    before the stages (commit 13fe4c4), and the sha256 of every array and the RMS of
    every trial of the same run continued to 10 trials without a stop. Resumed here,
    the run ends with the same bits (the numpy path; on the build it was made with)."""
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.checkpoint import load_checkpoint, save_checkpoint
    from itnn_mujoco.training.runner import RunSettings, train

    monkeypatch.setenv("ITNN_KERNEL", "0")
    want = json.loads((DATA / "expected.json").read_text())
    here = script("record_golden").environment()
    if here != want["environment"]:
        pytest.skip(f"made with another build: {want['environment']}, here {here}")
    task = load_task("two_link")
    arrays, meta = load_checkpoint(DATA / "checkpoint.npz")
    # the task's model path is absolute in a checkpoint's meta: the one of this checkout
    meta["task_spec"]["robot"]["model"] = task.to_mapping()["robot"]["model"]
    save_checkpoint(tmp_path / "checkpoint.npz", arrays, meta)
    settings = RunSettings(iterations=want["iterations"], record=False, plot=False)
    result = train(task, task.controller, settings, run_dir=tmp_path, resume=True)
    arrays, _ = load_checkpoint(tmp_path / "checkpoint.npz")
    got = {
        k: hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest() for k, v in arrays.items()
    }
    assert got == want["arrays"]
    assert [r.rms_joint_error for r in result.records] == want["rms"]
