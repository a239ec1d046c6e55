"""Behaviour is unchanged by refactoring: 30 trials of each shipped task, both schemes.

``tests/data/golden_30_trials.json`` holds the sha256 of every checkpoint array
and the RMS joint error of every trial, made by ``python scripts/record_golden.py``
(which re-records it, in a commit of its own, when a change is meant to move the
figures). A change of any array by one bit fails here.

Bit-identity is a property of one build: another MuJoCo moves the physics (4.0.1 →
4.2.0 changed trial 0's RMS by 0.8 %) and another LAPACK the last bits, which the
learning amplifies. The file records the versions it was made with and the test
runs where they are the same; elsewhere it is skipped and says which differ.

The figures are those of the numpy reference path (``ITNN_KERNEL=0``): the
compiled kernel (``core/kernel.py``, the default) agrees with it to round-off
per step, and the learning amplifies round-off as a one-ulp change of the
input does (``tests/core/test_kernel.py``), so its runs are not bit-identical to these.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[2]
GOLDEN = json.loads((ROOT / "tests" / "data" / "golden_30_trials.json").read_text())


def test_the_golden_file_names_its_build(script):
    assert set(GOLDEN["environment"]) == {"mujoco", "numpy", "blas"}
    assert set(GOLDEN["cases"]) == set(script("record_golden").CASES)


@pytest.mark.parametrize("case", sorted(GOLDEN["cases"]))
def test_thirty_trials_bit_identical(case, monkeypatch, script):
    monkeypatch.setenv("ITNN_KERNEL", "0")  # the numpy reference path
    rec = script("record_golden")
    here = rec.environment()
    differ = {k: (v, here[k]) for k, v in GOLDEN["environment"].items() if here[k] != v}
    if differ:
        pytest.skip(f"golden recorded with another build (recorded, here): {differ}")
    got = rec.run(case)
    want = GOLDEN["cases"][case]
    assert got["rms"] == want["rms"]
    assert got["converged_iteration"] == want["converged_iteration"]
    assert got["arrays"] == want["arrays"]
