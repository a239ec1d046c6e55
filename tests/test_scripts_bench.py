"""scripts/bench_trial.py, CI-sized: its figures are consistent (no timing target here)."""

from __future__ import annotations

import json

import pytest


def test_bench_trial_splits_the_frozen_trial_into_physics_and_the_rest(script, tmp_path):
    """The physics inside the frozen trial is part of it: positive and below the whole;
    the ratios are the times over the raw replay's."""
    out = tmp_path / "bench.json"
    argv = ["--task", "two_link", "--warmup", "3", "--repeat", "1", "--no-compile"]
    assert script("bench_trial").main([*argv, "--json", str(out)]) == 0
    printed = json.loads(out.read_text())
    assert printed["cores"] >= 1 and printed["cpu_model"] and printed["command"]
    res = printed["tasks"]["two_link"]
    assert 0 < res["physics_in_trial_ms"] < res["frozen_ms"]
    assert res["ratio_physics"] == pytest.approx(res["physics_in_trial_ms"] / res["raw_ms"])
    assert res["ratio_frozen"] == pytest.approx(res["frozen_ms"] / res["raw_ms"])
    # the breakdown's parts add up to the recorded trial, per step and against raw
    parts = res["breakdown_us_per_step"]
    assert sum(parts.values()) == pytest.approx(res["recorded_ms"] * 1e3 / res["N"])
    assert sum(res["breakdown_x_raw"].values()) == pytest.approx(res["ratio_recorded"])
