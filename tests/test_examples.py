"""The README's example runs and does what the README says (smoke test)."""

import importlib.util
import itertools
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


PD_ILC = Path(__file__).resolve().parents[1] / "examples" / "pd_ilc.py"


def test_the_pd_ilc_example_learns_through_the_import_path():
    """examples/pd_ilc.py named by its file, as a user does (docs/controllers.md): the
    D-type ILC lowers the two-link's RMS error trial over trial (its feedforward learns
    what PD feedback leaves; trial 0, with no feedforward yet, is PD alone)."""
    from itnn_mujoco.controllers.registry import resolve
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.runner import RunSettings, train

    task = load_task("two_link")
    settings = RunSettings(iterations=8, record=False, final_eval=False, plot=False)
    name = f"{PD_ILC}:pd_ilc"
    result = train(task, task.controller, settings, controller=name)
    rms = [r.rms_joint_error for r in result.records]
    assert all(r.full for r in result.records)
    assert rms[-1] < rms[0] / 2.5  # measured: 4.0e-3 → 1.4e-3 rad in 8 trials
    assert all(b < a for a, b in itertools.pairwise(rms))  # every trial lower
    kind = resolve(name)
    assert kind.learns and kind.label == "PD + D-type ILC (examples/pd_ilc.py)"
