"""The project's error decay, guarded by the tool users get (``itnn_mujoco.testing``).

One short run of every shipped task against its reference in
``tests/data/decay/<task>.toml`` (made by this very test with
``ITNN_UPDATE_REFERENCES=1``); beside ``tests/training/test_golden.py``, which
is bit-identical, these pass on another CPU, BLAS or MuJoCo patch version and
fail when learning gets slower or stops lower (docs/regression.md).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from itnn_mujoco.testbed.task import shipped_tasks
from itnn_mujoco.testing import UPDATE_ENV, check_decay
from itnn_mujoco.training.reference import load_reference

DECAY = Path(__file__).resolve().parent / "data" / "decay"

TRIALS = {  # short runs: the whole file takes ≈ 1 min on 2 cores
    "two_link": 30,
    "three_dof": 20,
    "light_arm": 30,
    "jaco_pick_place": 8,
    "panda_pick_place": 8,
}


def test_every_shipped_task_has_a_reference():
    assert set(TRIALS) == set(shipped_tasks())


@pytest.mark.parametrize("task", sorted(TRIALS))
def test_shipped_task_still_decays_as_its_reference(task, decay_check):
    decay_check(task, DECAY / f"{task}.toml", iterations=TRIALS[task])


def test_a_slower_learning_setting_fails_naming_figure_band_and_trial(tmp_path):
    """Λ = 3 1/s instead of 10 (the NN's output z = q̇ + Λq weighs the position less):
    the two-link converges at trial 5 instead of 1 and stops 4× higher."""
    with pytest.raises(AssertionError) as info:
        check_decay(
            "two_link",
            DECAY / "two_link.toml",
            overrides=["controller.Lambda=3.0"],
            update=False,
            report_dir=tmp_path,
        )
    text = str(info.value)
    assert "converged_trial at run" in text and "converged_within" in text
    assert "late_rms" in text and "OUTSIDE" in text
    assert "rms at trial" in text and "curve_factor × ref + curve_floor" in text
    assert (tmp_path / "decay_check-two_link.png").stat().st_size > 10_000
    assert f"{UPDATE_ENV}=1 rewrites" in text


def test_update_writes_the_reference_then_the_same_run_passes(tmp_path, monkeypatch):
    path = tmp_path / "sub" / "two_link.toml"
    with pytest.raises(AssertionError, match=f"no reference; run the test with {UPDATE_ENV}=1"):
        check_decay("two_link", path, iterations=4)
    assert not path.exists()
    monkeypatch.setenv(UPDATE_ENV, "1")
    assert check_decay("two_link", path, iterations=4) is None
    ref = load_reference(path)
    assert ref.curve.trials == 4 and ref.curve.task == "two_link"
    monkeypatch.delenv(UPDATE_ENV)
    assert check_decay("two_link", path).passed  # its trial count from the reference
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["sub", "two_link.toml"]
