"""training/result.py: the error-decay figure of a run."""

from __future__ import annotations

import math
import warnings

from itnn_mujoco.training.result import IterationRecord, TrainingResult


def _record(i: int, reached: int, full: bool, rms: float, mx: float) -> IterationRecord:
    return IterationRecord(
        iteration=i, horizon=10, reached=reached, full=full, rms_joint_error=rms,
        max_joint_error=mx, tool_error=0.0, box_error=math.nan, peak_torque_ratio=0.0,
        saturated=0, updated=0, modified=0, fault="" if reached else "non-finite state at k=0",
        wall_time=0.0, sim_time=0.0,
    )  # fmt: skip


def test_the_figure_leaves_out_errors_a_log_axis_cannot_show(tmp_path):
    """A trial cut at k = 0 has no error at all (0), a run may have no full trial, and
    one whose every trial faults at k = 0 (law (11) from zero weights) has no error to
    show: the figure is still written, without matplotlib's warning about a log axis."""
    runs = {
        "every trial cut at k = 0": [
            _record(0, 0, False, 0.0, 0.0),
            _record(1, 0, False, 0.0, 0.0),
        ],
        "no full trial": [_record(0, 0, False, 0.0, 0.0), _record(1, 4, False, 0.1, 0.3)],
        "one cut at k = 0": [_record(0, 10, True, 1e-3, 3e-3), _record(1, 0, False, 0.0, 0.0)],
    }
    for j, (name, records) in enumerate(runs.items()):
        result = TrainingResult("t", "tuned", {}, 0.005, records)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            path = result.plot(tmp_path / f"{j}.png")
        assert path.stat().st_size > 1000, name
