"""scripts/sensitivity.py (one setting over the suite's cases), CI-sized."""

from __future__ import annotations

import pytest

from itnn_mujoco.errors import ConfigError


def test_every_case_once_per_value_and_the_value_replaces_the_task_files(script):
    """The Jaco task file sets μ' = 0.01: the sweep's μ' = 0 cells must run with 0."""
    spec = script("sensitivity").spec_for("controller.mu", ["0", "0.05"], 1)
    by_case = {}
    for cell in spec.cells:
        by_case.setdefault(cell.case.rsplit("+", 1)[0], []).append(cell)
    assert set(by_case) == {"jaco", "jaco_variants", "two_link", "three_dof", "light_arm", "panda"}
    assert len(by_case["jaco_variants"]) == 16  # 8 variants × 2 values
    assert {c.controller for c in spec.cells} == {"tuned"}
    for cell in spec.cells:
        want = 0.0 if cell.case.endswith("=0") else 0.05
        assert cell.task.controller.mu == want, cell.id
        assert cell.iterations == 1
    shipped = next(c for c in by_case["jaco"] if c.case.endswith("=0"))
    assert shipped.task.payload.mass == 0.3  # the rest of the task file is kept


def test_an_unknown_setting_is_refused_with_its_name(script):
    with pytest.raises(ConfigError, match=r"controller\.nonesuch"):
        script("sensitivity").spec_for("controller.nonesuch", ["1"], 1)


def test_a_repeated_value_is_refused(capsys, script):
    with pytest.raises(SystemExit):
        script("sensitivity").main(["--key", "controller.mu", "--values", "0", "0"])
    assert "each value once" in capsys.readouterr().err


def test_a_short_run_writes_one_row_per_case_and_value(tmp_path, script):
    out = tmp_path / "s.md"
    argv = ["--key", "controller.window", "--values", "0", "2", "--spec", "suite-short"]
    argv += ["--iterations", "2", "--workers", "1", "--root", str(tmp_path), "--out", str(out)]
    assert script("sensitivity").main(argv) == 0
    text = out.read_text()
    for v in ("0", "2"):
        assert f"| {v} | two-link arm |" in text
        assert f"| {v} | Jaco, variants |" in text
        assert f"| {v} | 2 of 2 |" in text
    assert "--key controller.window --values 0 2 --iterations 2" in text


def test_a_sweep_whose_every_cell_failed_is_named_and_writes_nothing(tmp_path, monkeypatch, script):
    """A sweep run with a package that does not import (e.g. edited while it ran) has
    every cell failed: one line naming the sweep and the first cell's error, no page."""
    import pandas as pd

    mod = script("sensitivity")
    failed = pd.DataFrame(
        {
            "cell": ["two_link+window=0-tuned-s0", "two_link+window=2-tuned-s0"],
            "case": ["two_link+window=0", "two_link+window=2"],
            "status": ["failed", "failed"],
            "message": ["AttributeError: no attribute 'x'"] * 2,
            "trials": pd.array([None, None], dtype="Int64"),
        }
    )
    monkeypatch.setattr(mod, "run_sweep", lambda *a, **kw: failed)
    out = tmp_path / "s.md"
    argv = ["--key", "controller.window", "--values", "0", "2", "--spec", "suite-short"]
    with pytest.raises(
        SystemExit,
        match=r"no cell of sweep .* finished \(2 failed; "
        r"two_link\+window=0-tuned-s0: AttributeError",
    ):
        mod.main([*argv, "--iterations", "2", "--root", str(tmp_path), "--out", str(out)])
    assert not out.exists()
