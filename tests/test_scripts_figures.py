"""The scripts behind the README's figures: they compute what they say (docs/claims.md)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _records(errors, full=None, omega_d=1.0):
    full = [True] * len(errors) if full is None else full
    return [
        {
            "iteration": i,
            "full": f,
            "rms_joint_error": e,
            "max_joint_error": e,
            "box_error": None,
            "saturated": 0,
        }
        for i, (e, f) in enumerate(zip(errors, full, strict=True))
    ]


@pytest.mark.parametrize("power", [-1.0, -0.5, -2.0])
def test_error_decay_slope_of_a_power_law(power, script):
    mod = script("error_decay")
    i = np.arange(1, 101, dtype=float)
    errors = [1.0, *(0.5 * i**power)]  # trial 0, then e ∝ i^power
    d = mod.figures("synthetic", _records(errors), omega_d=1.0)
    assert d["converged_iteration"] == 1
    assert d["slope_after_convergence"] == pytest.approx(power, abs=1e-9)
    assert d["slope_all_full_trials"] == pytest.approx(power, abs=1e-9)


def test_error_decay_counts_convergence_and_saturation(script):
    mod = script("error_decay")
    errors = [0.5, 2.0, 0.9, 0.8, 3.0, 0.7, 0.6, 0.5]
    recs = _records(errors)
    recs[6]["saturated"] = 4
    d = mod.figures("x", recs, omega_d=1.0)
    assert d["converged_iteration"] == 5  # trial 4 is outside Ω_D
    assert d["trials_after_convergence"] == 3
    assert d["saturated_trials_after_convergence"] == 1
    assert d["saturated_steps_after_convergence"] == 4
    assert d["rms_after_convergence_max"] == 0.7


def test_error_decay_reproduces_the_committed_comparison(script):
    """The README's figures from docs/compare/jaco_pick_place/comparison.json."""
    mod = script("error_decay")
    docs = {
        name: mod.figures(name, recs, od)
        for name, recs, od in mod.runs_of(ROOT / "docs/compare/jaco_pick_place/comparison.json")
    }
    tuned, paper = docs["jaco_pick_place nn_tuned"], docs["jaco_pick_place nn_paper"]
    assert (tuned["converged_iteration"], paper["converged_iteration"]) == (2, 96)
    assert (tuned["full_trials"], paper["full_trials"]) == (150, 61)
    # the tuned run clips torque only in trial 1, before it converges
    assert (tuned["saturated_steps"], tuned["saturated_steps_first_30"]) == (11, 11)
    assert tuned["saturated_steps_after_convergence"] == 0
    assert paper["slope_after_convergence"] == pytest.approx(-2.13, abs=0.01)


def test_g_vs_minv_on_the_two_link_arm(tmp_path, script):
    """Smoke test, and one fact: from zero weights Ĝ = 0, so Ĝ(0) has rank 0."""
    mod = script("g_vs_minv")
    out, js = tmp_path / "g.png", tmp_path / "g.json"
    argv = ["--task", "two_link", "--iterations", "0", "--out", str(out), "--json", str(js)]
    assert mod.main(argv) == 0
    doc = json.loads(js.read_text())
    assert out.stat().st_size > 0
    assert doc["rank_G_hat_k0"] == 0 and doc["sigma_G_hat_max"][2] == 0.0
    # M⁻¹ of this arm: σ ≈ 4.4 … 15 (tasks/two_link.toml)
    assert 3.0 < doc["sigma_M_inv_min"][0] and doc["sigma_M_inv_max"][2] < 20.0
    assert doc["modified_steps"] == doc["instants"]  # Ĝ = 0: modified at every step
