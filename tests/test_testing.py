"""``itnn_mujoco.testing``: a run outside a band fails naming the figure, the band and
the trial; ``ITNN_UPDATE_REFERENCES=1`` writes a reference the same run then passes.
(The shipped tasks' own references: tests/training/test_decay_references.py.)"""

from __future__ import annotations

from pathlib import Path

import pytest

from itnn_mujoco.testing import UPDATE_ENV, check_decay
from itnn_mujoco.training.reference import load_reference

DECAY = Path(__file__).resolve().parent / "data" / "decay"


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
