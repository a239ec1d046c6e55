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
    lines = out.strip().splitlines()
    assert "(outside Ω_D)" in lines[0]  # trial 0, zero weights: Ḡ = cγ‖φ‖I, no model yet
    assert "within Ω_D" in out  # then the whole horizon within Ω_D (split first or not)
    assert final_max_error < 0.01  # within Ω_D after 25 trials from zero weights
    # each trial's status is what its figures say
    for line in lines[:-1]:
        err = float(line.split("max error ")[1].split()[0])
        if "(within Ω_D)" in line:
            assert "reached 200/200" in line and err <= 0.01, line
        if "(outside Ω_D)" in line:
            assert err > 0.01, line
    assert lines[-1].startswith("summary: 25 trials; from trial "), lines[-1]
