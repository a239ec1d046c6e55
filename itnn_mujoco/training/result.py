"""The result of a training run: one record per trial, and what follows from them.

:class:`TrainingResult` holds every iteration's figures, computes
``converged_iteration`` and the ``summary.json`` document, and plots itself
(the plotting belongs to the result, not to the loop).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.training.figures import bursts, converged_iteration, late_error

__all__ = [
    "TRIAL_COLUMNS",
    "IterationRecord",
    "TrainingResult",
    "converged_iteration",
    "json_safe",
]

TRIAL_COLUMNS: tuple[tuple[str, str], ...] = (
    ("iteration", "trial index i (0-based)"),
    ("horizon", "instants the trial was allowed to run"),
    ("reached", "last sample reached"),
    ("full", "the whole trajectory was run (1) or not (0)"),
    ("rms_joint_error", "rad, RMS of q_d − q over the samples reached"),
    ("max_joint_error", "rad, max |q_d − q|"),
    ("tool_error", "m, max distance of the tool from its desired position"),
    ("box_error", "m, box-to-target distance at the end (empty unless full)"),
    ("requested_torque_ratio", "max |u_j| / τ_j,max asked for by the controller"),
    ("peak_torque_ratio", "max |u_j| / τ_j,max applied (after clipping)"),
    ("saturated", "steps at which some torque was clipped"),
    ("updated", "instants the batched update moved"),
    ("modified", "steps at which the SVD modification was active"),
    ("fault", "empty or why the trial was cut"),
    ("wall_time", "s of wall-clock time of the trial incl. update"),
)
"""The columns of ``trials.csv`` (every run folder holds one), with their meaning."""


def json_safe(v: Any) -> Any:
    """``v`` with NaN/inf as None and numpy scalars as Python numbers, for strict JSON."""
    if isinstance(v, dict):
        return {k: json_safe(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [json_safe(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if hasattr(v, "item"):  # numpy scalars
        return json_safe(v.item())
    return v


@dataclasses.dataclass(frozen=True)
class IterationRecord:
    """Figures of one trial (units: rad, m, s).

    Attributes:
        iteration: trial index i (0-based).
        horizon: instants the trial was allowed to run.
        reached: last sample reached.
        full: the trial ran the whole trajectory (reached = N, no stop).
        rms_joint_error: RMS of q_d − q over the samples reached and all joints.
        max_joint_error: max |q_d − q|.
        tool_error: max distance between desired and actual tool position.
        box_error: box-to-target distance at the trial's end (NaN unless full).
        peak_torque_ratio: max |τ_j| / τ_j,max over the trial.
        saturated: steps at which some torque was clipped to its limit.
        updated: instants the batched update moved (outside the dead zone).
        modified: steps at which the SVD modification was active (p < n).
        fault: "" or the reason the trial was cut (NaN state, instability).
        wall_time: seconds of wall-clock time of the trial incl. update.
        sim_time: simulated seconds.
        events: descriptions of the segmentation events.
        requested_torque_ratio: max |u_j| / τ_j,max of the torque the controller asked
            for, before clipping (> 1: it saturated; NaN in records older than this field).
        saturated_per_joint: (n,) steps at which joint j's request was clipped
            (empty in records older than this field).
    """

    iteration: int
    horizon: int
    reached: int
    full: bool
    rms_joint_error: float
    max_joint_error: float
    tool_error: float
    box_error: float
    peak_torque_ratio: float
    saturated: int
    updated: int
    modified: int
    fault: str
    wall_time: float
    sim_time: float
    events: tuple[str, ...] = ()
    requested_torque_ratio: float = math.nan
    saturated_per_joint: tuple[int, ...] = ()

    def to_mapping(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["events"] = list(self.events)
        d["saturated_per_joint"] = list(self.saturated_per_joint)
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in d.items()}

    @classmethod
    def from_mapping(cls, d: dict[str, Any]) -> IterationRecord:
        d = dict(d)
        d["events"] = tuple(d.get("events", ()))
        d["saturated_per_joint"] = tuple(d.get("saturated_per_joint", ()))
        for k in (
            "box_error",
            "tool_error",
            "rms_joint_error",
            "max_joint_error",
            "requested_torque_ratio",
        ):
            if d.get(k) is None:
                d[k] = float("nan")
        return cls(**d)


@dataclasses.dataclass
class TrainingResult:
    """Every iteration of a run, plus its identity.

    Attributes:
        task: task name.
        scheme: "tuned" or "paper" (or a baseline's name).
        config: the controller configuration as a mapping.
        omega_d: Ω_D (rad) for ``converged_iteration``.
        records: one :class:`IterationRecord` per trial.
        final_eval: figures of the frozen evaluation trial, if one was run.
        controller: what ran (``controller``, ``controller_label``, ``knows``,
            ``learns``, ``note``), for the summary.
    """

    task: str
    scheme: str
    config: dict[str, Any]
    omega_d: float
    records: list[IterationRecord] = dataclasses.field(default_factory=list)
    final_eval: IterationRecord | None = None
    controller: dict[str, Any] = dataclasses.field(default_factory=dict)

    @property
    def converged_iteration(self) -> int | None:
        return converged_iteration(self.records, self.omega_d)

    def array(self, name: str) -> np.ndarray:
        """One figure over all iterations, e.g. ``result.array("rms_joint_error")``."""
        return np.array([getattr(r, name) for r in self.records], dtype=float)

    def summary(self) -> dict[str, Any]:
        """The ``summary.json`` document."""
        last = self.records[-1] if self.records else None
        full = [r for r in self.records if r.full]
        final = last if last is not None and last.full else (full[-1] if full else last)
        late = late_error(self.records)

        def fig(name: str) -> float | None:
            if final is None:
                return None
            v = getattr(final, name)
            return None if isinstance(v, float) and math.isnan(v) else v

        return {
            "task": self.task,
            "scheme": self.scheme,
            "iterations": len(self.records),
            "converged_iteration": self.converged_iteration,
            "final_iteration": None if final is None else final.iteration,
            "final_full_horizon": bool(final.full) if final else False,
            "final_rms_joint_error_rad": fig("rms_joint_error"),
            "final_max_joint_error_rad": fig("max_joint_error"),
            "final_tool_error_m": fig("tool_error"),
            "box_to_target_error_m": fig("box_error"),
            "peak_torque_ratio": fig("peak_torque_ratio"),
            "requested_torque_ratio": fig("requested_torque_ratio"),
            "late_rms_joint_error_rad": late.median,  # median of the full ones among:
            "late_trials": late.trials,  # the last LATE_TRIALS trials
            "bursts": bursts(self.records),
            "faults": sum(1 for r in self.records if r.fault),
            "saturated_steps": int(sum(r.saturated for r in self.records)),
            "saturated_steps_per_joint": self._saturated_per_joint(),
            "wall_time_s": float(sum(r.wall_time for r in self.records)),
            "simulated_time_s": float(sum(r.sim_time for r in self.records)),
            "config": self.config,
            **self.controller,
            "records": [r.to_mapping() for r in self.records],
        }

    def _saturated_per_joint(self) -> list[int]:
        """Steps at which joint j's torque was clipped, summed over all trials."""
        rows = [r.saturated_per_joint for r in self.records if r.saturated_per_joint]
        return [int(v) for v in np.sum(rows, axis=0)] if rows else []

    def to_mapping(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "scheme": self.scheme,
            "config": self.config,
            "omega_d": self.omega_d,
            "records": [r.to_mapping() for r in self.records],
        }

    @classmethod
    def from_mapping(cls, d: dict[str, Any]) -> TrainingResult:
        return cls(
            d["task"],
            d["scheme"],
            d["config"],
            d["omega_d"],
            [IterationRecord.from_mapping(r) for r in d["records"]],
        )

    def write_trials(self, path: str | Path) -> Path:
        """``trials.csv``: one row per trial, the columns of :data:`TRIAL_COLUMNS`.

        Floats are written with ``repr`` (they read back bit-identical); a NaN is
        an empty field. Written to a temporary file and renamed (never half a table).
        """
        import csv

        from itnn_mujoco.atomic import atomic_open

        path = Path(path)
        names = [c for c, _ in TRIAL_COLUMNS]
        with atomic_open(path, newline="") as fh:
            w = csv.writer(fh)
            w.writerow(names)
            for r in self.records:
                row = []
                for c in names:
                    v = getattr(r, c)
                    if isinstance(v, bool):
                        v = int(v)
                    elif isinstance(v, float):
                        v = "" if math.isnan(v) else repr(v)
                    row.append(v)
                w.writerow(row)
        return path

    def plot(self, path: str | Path, *, title: str | None = None) -> Path:
        """Error-decay figure (RMS and max joint error, horizon) as a PNG."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        it = self.array("iteration")
        fig, (ax, axh) = plt.subplots(
            2, 1, figsize=(8, 5.5), sharex=True, height_ratios=(3, 1), constrained_layout=True
        )
        full = np.array([r.full for r in self.records])
        rms, mx = self.array("rms_joint_error"), self.array("max_joint_error")
        ax.set_yscale("log")
        # a log axis shows only positive errors (a trial cut at k = 0 has none; a run
        # may have no full-horizon trial): what is not positive is left out, not warned on
        shown = mx > 0
        ax.plot(it[shown], mx[shown], color="tab:orange", lw=1, label="max |q_d − q| (all trials)")
        good = full & (rms > 0)
        ax.plot(
            it[good],
            rms[good],
            "o-",
            ms=2.5,
            color="tab:blue",
            label="RMS joint error (full-horizon trials)",
        )
        ax.axhline(self.omega_d, color="k", ls="--", lw=0.8, label="Ω_D")
        conv = self.converged_iteration
        if conv is not None:
            ax.axvline(conv, color="tab:green", lw=0.8, label=f"converged (i = {conv})")
        ax.set_ylabel("joint error (rad)")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, which="both", alpha=0.3)
        ax.set_title(title or f"{self.task}: {self.scheme} scheme")
        axh.step(it, self.array("reached"), where="post", color="tab:purple")
        axh.set_ylabel("samples\nreached")
        axh.set_xlabel("iteration")
        axh.grid(True, alpha=0.3)
        path = Path(path)
        fig.savefig(path, dpi=120)
        plt.close(fig)
        return path
