"""The figures of a run mean what their docs say, on records whose answer is known."""

from __future__ import annotations

import math

from itnn_mujoco.training.figures import LATE_TRIALS, bursts, converged_iteration, late_error
from itnn_mujoco.training.result import IterationRecord


def rec(i: int, rms: float, *, full: bool = True, max_err: float | None = None) -> IterationRecord:
    return IterationRecord(
        iteration=i, horizon=100, reached=100 if full else 40, full=full, rms_joint_error=rms,
        max_joint_error=3 * rms if max_err is None else max_err, tool_error=0.0,
        box_error=math.nan, peak_torque_ratio=0.5, saturated=0, updated=0, modified=0,
        fault="", wall_time=0.0, sim_time=1.0,
    )  # fmt: skip


def test_late_error_is_the_median_of_the_full_trials_among_the_last_15():
    records = [rec(i, 1.0) for i in range(20)]  # early trials do not count
    tail = [rec(20 + j, 1e-3 * (j + 1)) for j in range(LATE_TRIALS)]
    tail[3] = rec(23, 5.0, full=False)  # a partial trial is left out, and counted
    late = late_error(records + tail)
    full = sorted(1e-3 * (j + 1) for j in range(LATE_TRIALS) if j != 3)
    assert late.median == (full[6] + full[7]) / 2 and late.max == full[-1]
    assert late.not_full == 1 and late.trials == LATE_TRIALS
    assert late_error([rec(0, 1.0, full=False)]).median is None


def test_bursts_are_jumps_above_three_times_the_recent_best_not_slow_drifts():
    rms = [1e-3 * 0.9**i for i in range(30)]  # learning: falling
    rms[20] = 4 * min(rms[10:20])  # a burst
    rms[25] = 2.5 * min(rms[15:25])  # a bump, not a burst
    drift = [1e-4 * 1.1**i for i in range(30)]  # slow growth: never 3× within 10 trials
    assert bursts([rec(i, r) for i, r in enumerate(rms)]) == [20]
    assert bursts([rec(i, r) for i, r in enumerate(drift)]) == []
    # a stopped (partial) trial is neither a burst nor a reference
    assert bursts([rec(0, 1e-3), rec(1, 1e-6, full=False), rec(2, 2e-3)]) == []


def test_converged_iteration_is_the_start_of_the_last_streak_within_omega_d():
    ok, bad = 1e-3, 1e-1
    records = [rec(0, ok), rec(1, bad), rec(2, ok), rec(3, ok, full=False), rec(4, ok), rec(5, ok)]
    assert converged_iteration(records, omega_d=0.005) == 4
    assert converged_iteration([rec(0, ok)], omega_d=0.005) is None  # trial 0 alone never counts
    assert converged_iteration(records[:4], omega_d=0.005) is None  # ends outside
