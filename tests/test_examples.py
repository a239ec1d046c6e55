"""The README's example runs and does what the README says (smoke test)."""

import importlib.util
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "own_plant.py"


def test_own_plant_example_learns_from_zero_weights(capsys):
    spec = importlib.util.spec_from_file_location("own_plant", EXAMPLE)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    final_max_error = mod.main(25)
    out = capsys.readouterr().out
    assert "split" in out and "converged" in out  # segmented training, then the whole horizon
    assert final_max_error < 0.01  # within Ω_D after 25 trials from zero weights
