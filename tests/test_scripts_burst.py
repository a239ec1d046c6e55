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
