"""The project's error decay, guarded by the tool users get (``itnn_mujoco.testing``).

One short run of every shipped task (tuned scheme, zero weights, seed 0) against
its reference in ``tests/data/decay/<task>.toml``, written by this very test with
``ITNN_UPDATE_REFERENCES=1``. Beside ``test_golden.py`` (bit identity, skipped
on another build): these bands pass on another CPU, BLAS or MuJoCo patch
version and fail when the learning gets slower or stops higher
(docs/regression.md says what each band tolerates and catches).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from itnn_mujoco.testbed.task import shipped_tasks

DECAY = Path(__file__).resolve().parents[1] / "data" / "decay"

TRIALS = {  # short runs (docs/regression.md: the measured time of this file)
    "two_link": 30,
    "three_dof": 30,
    "light_arm": 30,
    "jaco_pick_place": 10,
    "panda_pick_place": 10,
    # the arms never seen (issue 32): they do not converge yet; the reference guards
    # that their early training gets no worse
    "ur5e_loop": 10,
    "ur3e_loop": 10,
    "gen3_loop": 10,
    "panda_no_armature": 10,
}


def test_every_shipped_task_has_a_reference():
    assert set(TRIALS) == set(shipped_tasks())
    assert sorted(p.stem for p in DECAY.glob("*.toml")) == sorted(TRIALS)


@pytest.mark.parametrize("task", sorted(TRIALS))
def test_shipped_task_still_decays_as_its_reference(task, decay_check):
    decay_check(task, DECAY / f"{task}.toml", iterations=TRIALS[task])
