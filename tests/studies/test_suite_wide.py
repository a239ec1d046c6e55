"""The widened suite (issue 32): the suite's cases unchanged, the new arms on their shipped
tasks with nothing set per arm, the payload changes against their from-the-start references,
and a held-out set of new draws with a fresh seed."""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.studies.sweep import load_sweep

NEW_ARMS = {"ur5e", "ur3e", "gen3", "panda_no_armature"}


def _by_case(spec, controller="tuned"):
    out: dict[str, list] = {}
    for c in spec.cells:
        if c.controller == controller:
            out.setdefault(c.case, []).append(c)
    return out


def test_the_widened_suite_holds_the_suite_and_the_new_arms_with_shipped_defaults():
    suite, wide = load_sweep("suite"), load_sweep("suite-wide")
    old, new = _by_case(suite), _by_case(wide)
    assert set(old) < set(new)
    for case, cells in old.items():  # the suite's cases, the same tasks and draws
        assert [c.task for c in new[case]] == [c.task for c in cells], case
    for case in NEW_ARMS:
        (cell,) = new[case]
        assert cell.overrides == () and cell.iterations == 300  # nothing set per arm
        # the shipped defaults: the library's ControllerConfig, only Λ written in the file
        assert cell.task.controller == ControllerConfig(Lambda=(10.0,))
        assert {c.controller for c in wide.cells if c.case == case} == {
            "tuned", "paper", "computed_torque",
        }  # fmt: skip


def test_the_payload_changes_happen_at_trial_40_against_a_run_with_the_new_mass():
    new = _by_case(load_sweep("suite-wide"))
    for arm, before, after in (("jaco", 0.3, 0.6), ("panda", 0.2, 0.4)):
        (change,) = new[f"{arm}_payload_change"]
        (ref,) = new[f"{arm}_payload_{after}"]
        pay = change.task.disturbances.payload
        assert change.task.payload.mass == before
        assert (pay.mass, pay.from_iteration) == (after, 40)
        assert pay.mass_at(before, 39) == before and pay.mass_at(before, 40) == after
        assert ref.task.payload.mass == after and not ref.task.disturbances.payload.active
        assert change.iterations == ref.iterations == 150


def test_the_held_out_set_is_new_motions_of_the_new_arms_with_a_fresh_seed():
    held = load_sweep("suite-wide-heldout")
    cases = _by_case(held)
    assert set(cases) == {f"{a}_heldout" for a in NEW_ARMS}
    assert {c.seed for c in held.cells} == {1}  # the suite's runs use seed 0
    for case, cells in cases.items():
        assert len(cells) == 3 and all(c.iterations == 300 for c in cells)
        for c in cells:
            assert 1.0 <= c.params["speed"] <= 1.3
            if case != "panda_no_armature_heldout":
                shift = np.array([c.params[k] for k in ("shift_x", "shift_y", "shift_z")])
                assert np.all(np.abs(shift) <= 0.04) and np.any(shift != 0), c.id
    assert {c.controller for c in held.cells} == {"tuned", "computed_torque"}
