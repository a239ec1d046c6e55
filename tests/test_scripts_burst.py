"""scripts/burst.py (the burst diagnosis of docs/algorithm.md §9), CI-sized."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest


def _script():
    path = Path(__file__).resolve().parents[1] / "scripts" / "burst.py"
    spec = importlib.util.spec_from_file_location("burst_script", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_burst_script_reports_a_run_without_a_burst(capsys):
    """Five two-link trials converge at 1 and do not burst: the script says so."""
    assert _script().main(["--task", "two_link", "--iterations", "5"]) == 0
    out = capsys.readouterr().out
    assert "converged at 1" in out
    assert "no burst after convergence in 5 trials" in out


def test_burst_script_refuses_an_unknown_cell():
    with pytest.raises(SystemExit, match="not a cell of suite"):
        _script().main(["--cell", "jaco-nonesuch-s0"])


def test_burst_script_refuses_a_malformed_hold():
    with pytest.raises(SystemExit, match="--hold 150-200: expected FROM:TO@TRIAL"):
        _script().main(["--task", "two_link", "--iterations", "1", "--hold", "150-200"])
