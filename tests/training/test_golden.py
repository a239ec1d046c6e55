"""Behaviour is unchanged by refactoring: 30 trials of each shipped task, both schemes.

``tests/data/golden_30_trials.json`` holds the sha256 of every checkpoint array
and the RMS joint error of every trial, recorded before the package was laid
out by layer (commit "Layout: package by layer"). A change of any array by one
bit fails here. The figures are those of this machine kind (x86_64, numpy's
OpenBLAS): another LAPACK build may legitimately differ in the last bits.

The figures are those of the numpy reference path (``ITNN_KERNEL=0``): the
compiled kernel (``core/kernel.py``, the default) agrees with it to round-off
per step, and the learning amplifies round-off as a one-ulp change of the
input does (``tests/core/test_kernel.py``), so its runs are not bit-identical to these.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training import runner
from itnn_mujoco.training.runner import RunSettings, train

GOLDEN = json.loads((Path(__file__).parents[1] / "data" / "golden_30_trials.json").read_text())


@pytest.mark.parametrize("case", sorted(GOLDEN))
def test_thirty_trials_bit_identical(case, monkeypatch):
    monkeypatch.setenv("ITNN_KERNEL", "0")  # the numpy reference path
    task_name, scheme = case.split("/")
    task = load_task(task_name)
    made = {}
    make = runner.make_controller

    def spy(env, config):
        made["ctrl"] = make(env, config)
        return made["ctrl"]

    monkeypatch.setattr(runner, "make_controller", spy)
    result = train(
        task,
        task.controller.for_scheme(scheme),
        RunSettings(iterations=30, record=False, scheme=scheme),
    )
    want = GOLDEN[case]
    assert [r.rms_joint_error for r in result.records] == want["rms"]
    assert result.summary().get("converged_iteration") == want["converged_iteration"]
    state = made["ctrl"].state_dict()
    got = {
        k: hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest()
        for k, v in state.items()
        if isinstance(v, np.ndarray)
    }
    assert got == want["arrays"]
