"""The figures of a run, defined once: train, compare, the scripts and the docs use these.

Over a run's :class:`~itnn_mujoco.training.result.IterationRecord` list:

* :func:`converged_iteration` — the first trial i ≥ 1 from which every later
  trial runs the full horizon with max |q_d − q| ≤ Ω_D (None: not reached);
* :func:`late_error` — the median RMS joint error (rad) of the full-horizon
  trials among the last :data:`LATE_TRIALS` (= 15) trials, with their max
  and how many of those trials were not full;
* :func:`bursts` — the trials whose RMS joint error exceeds
  :data:`BURST_FACTOR` (= 3) times the lowest RMS of the
  :data:`BURST_WINDOW` (= 10) full trials before it: a learned controller
  that suddenly loses what it had learned.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np

__all__ = [
    "BURST_FACTOR",
    "BURST_WINDOW",
    "LATE_TRIALS",
    "LateError",
    "bursts",
    "converged_iteration",
    "late_error",
]

LATE_TRIALS = 15
"""Trials of the late error: the last 15 (the last 10 % of a 150-trial run)."""

BURST_FACTOR = 3.0
"""A burst: RMS above this multiple of the lowest RMS of the window before it."""

BURST_WINDOW = 10
"""Trials before a trial that its burst test looks at."""


def converged_iteration(records: Sequence[Any], omega_d: float) -> int | None:
    """First iteration i ≥ 1 from which every later trial is full and within Ω_D.

    Trial 0 alone does not count: a stiff first trial can be within Ω_D
    before any learning.
    """
    result = None
    for r in reversed(records):
        if r.full and r.max_joint_error <= omega_d and r.iteration >= 1:
            result = r.iteration
        else:
            break
    return result


class LateError(NamedTuple):
    """The late error of a run.

    Attributes:
        median: rad, median RMS joint error of the full trials among the last ones
            (None: none of them was full).
        max: rad, their largest RMS (None likewise).
        not_full: how many of the last trials did not run the full horizon.
        trials: how many trials were looked at (fewer than asked in a short run).
    """

    median: float | None
    max: float | None
    not_full: int
    trials: int


def late_error(records: Sequence[Any], last: int = LATE_TRIALS) -> LateError:
    """The median (and max) RMS joint error of the full trials among the last ``last``."""
    tail = list(records[-last:]) if last > 0 else []
    rms = [r.rms_joint_error for r in tail if r.full]
    if not rms:
        return LateError(None, None, len(tail), len(tail))
    return LateError(float(np.median(rms)), float(max(rms)), len(tail) - len(rms), len(tail))


def bursts(
    records: Sequence[Any], factor: float = BURST_FACTOR, window: int = BURST_WINDOW
) -> list[int]:
    """Iterations whose RMS exceeds ``factor`` × the lowest RMS of the ``window`` trials before.

    Only full trials count, both as candidates and in the window (a trial
    stopped early by segmentation is not a burst); a trial needs at least
    one full trial in its window.
    """
    out = []
    for j, r in enumerate(records):
        if not r.full:
            continue
        before = [p.rms_joint_error for p in records[max(0, j - window) : j] if p.full]
        if before and r.rms_joint_error > factor * min(before):
            out.append(int(r.iteration))
    return out
