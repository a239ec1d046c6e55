"""Better than what? The result of a comparison: every controller's trials on one task.

:class:`ComparisonResult` holds a :class:`ControllerRun` (a
:class:`~itnn_mujoco.training.result.TrainingResult`, what the controller knows
of the model, its gains) per controller, and writes itself as a markdown table
(``comparison.md``), a figure (``comparison.png``) and the records
(``comparison.json``). :mod:`itnn_mujoco.studies.compare` runs the controllers
(``itnn compare``).

The non-learning controllers give the same trial every time (the reset is
identical and MuJoCo deterministic): they run ``constant_trials`` trials,
checked equal, and the last is replicated to the full count; their wall time
is the measured mean times the count. The table says so.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.training.figures import LATE_TRIALS, late_error
from itnn_mujoco.training.result import IterationRecord, TrainingResult, json_safe

__all__ = ["CONTROLLERS", "ComparisonResult", "ControllerRun"]

CONTROLLERS: dict[str, str] = {
    "nn_tuned": "NN, law (25), tuned",
    "nn_paper": "NN, law (25), paper scheme",
    "law11": "NN, law (11), zero weights",
    "law11_warm": "NN, law (11), from trained (25)",
    "pd_gravity": "PD + gravity",
    "computed_torque": "computed torque (exact model)",
    "arimoto_ilc": "Arimoto PD-type ILC",
    "adaptive_rbf": "adaptive RBF (Slotine–Li)",
}
"""The controllers :func:`compare` knows, by key, with their labels."""


@dataclasses.dataclass
class ControllerRun:
    """One controller's trials in a comparison.

    Attributes:
        key: the controller's key (see :data:`CONTROLLERS`).
        label: its name in tables and plots.
        result: every trial's figures.
        learns: it changes from trial to trial.
        measured_trials: trials actually simulated (the rest replicated).
        note: how it was run, what went wrong.
        gains: its gains or configuration (a plain mapping).
        knows: what of the plant's model it is given.
    """

    key: str
    label: str
    result: TrainingResult
    learns: bool
    measured_trials: int
    note: str = ""
    gains: dict[str, Any] = dataclasses.field(default_factory=dict)
    knows: str = ""

    @property
    def records(self) -> list[IterationRecord]:
        return self.result.records

    @property
    def final(self) -> IterationRecord | None:
        return self.records[-1] if self.records else None

    @property
    def wall_time(self) -> float:
        """s, simulated and replicated trials (replicated ones at the measured mean)."""
        return float(sum(r.wall_time for r in self.records))

    def to_mapping(self) -> dict[str, Any]:
        return {
            "key": self.key,
            "label": self.label,
            "learns": self.learns,
            "measured_trials": self.measured_trials,
            "note": self.note,
            "gains": self.gains,
            "knows": self.knows,
            "result": self.result.to_mapping(),
        }


_STYLE: dict[str, dict[str, str]] = {
    "nn_tuned": {"color": "tab:blue", "marker": "o"},
    "nn_paper": {"color": "tab:cyan", "marker": "o"},
    "law11": {"color": "tab:gray"},
    "law11_warm": {"color": "tab:purple"},
    "pd_gravity": {"color": "tab:red"},
    "computed_torque": {"color": "black"},
    "arimoto_ilc": {"color": "tab:green", "marker": "s"},
    "adaptive_rbf": {"color": "tab:orange", "marker": "^"},
}


def _fmt(v: float | None, spec: str = ".3g") -> str:
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "—"
    return format(v, spec)


@dataclasses.dataclass
class ComparisonResult:
    """Every controller's trials on one task (same trajectory, same reset).

    Attributes:
        task: task name.
        iterations: trials per controller.
        omega_d: Ω_D (rad), the precision of ``converged_iteration``.
        N: instants of the trajectory.
        runs: one :class:`ControllerRun` per controller, in run order.
    """

    task: str
    iterations: int
    omega_d: float
    N: int
    runs: list[ControllerRun] = dataclasses.field(default_factory=list)

    @property
    def tail_trials(self) -> int:
        """Trials of the late error (:func:`~itnn_mujoco.training.figures.late_error`)."""
        return min(LATE_TRIALS, self.iterations)

    def __getitem__(self, key: str) -> ControllerRun:
        for r in self.runs:
            if r.key == key:
                return r
        raise KeyError(f"{key!r}: not in this comparison ({', '.join(self.keys())})")

    def keys(self) -> list[str]:
        return [r.key for r in self.runs]

    def final_rms(self, key: str) -> float:
        """RMS joint error (rad) of the last trial; NaN unless it ran the full horizon."""
        f = self[key].final
        return f.rms_joint_error if f is not None and f.full else float("nan")

    # ------------------------------------------------------------ table
    def rows(self) -> list[dict[str, Any]]:
        """One mapping of figures per controller (the table's content)."""
        out = []
        for run in self.runs:
            f = run.final
            full = f is not None and f.full
            first = run.records[0] if run.records else None
            late = late_error(run.records)
            out.append(
                {
                    "key": run.key,
                    "controller": run.label,
                    "knows": run.knows,
                    "trials": len(run.records),
                    "rms_trial0": first.rms_joint_error if first and first.full else None,
                    "final_rms": f.rms_joint_error if full else None,
                    "final_max": f.max_joint_error if full else None,
                    "tail_median_rms": late.median,
                    "tail_max_rms": late.max,
                    "tail_not_full": late.not_full,
                    "final_reached": f.reached if f else 0,
                    "converged_iteration": run.result.converged_iteration,
                    "peak_torque_ratio": f.peak_torque_ratio if full else None,
                    "box_error": f.box_error if full else None,
                    "saturated_steps": int(sum(r.saturated for r in run.records)),
                    "faults": sum(1 for r in run.records if r.fault),
                    "wall_time": run.wall_time,
                    "learns": run.learns,
                    "measured_trials": run.measured_trials,
                    "note": run.note,
                }
            )
        return out

    def table_markdown(self) -> str:
        """The comparison table alone (GitHub markdown)."""
        head = (
            "| controller | knows of the model | RMS trial 0 (rad) | final RMS (rad) | "
            "final max (rad) | "
            f"RMS last {self.tail_trials} trials: median [max] (rad) | "
            "converged_iteration | peak torque ratio | box-to-target (m) | "
            "saturated steps | wall time (s) | notes |"
        )
        lines = [head, "|" + "---|" * 12]
        for row in self.rows():
            conv = row["converged_iteration"]
            if conv is None:
                conv_s = "never"
            else:
                conv_s = str(conv) + ("" if row["learns"] else " †")
            final_rms = _fmt(row["final_rms"])
            if row["final_rms"] is None:
                final_rms = f"— (reached {row['final_reached']}/{self.N})"
            wall = _fmt(row["wall_time"], ".1f")
            if not row["learns"] and row["measured_trials"] < row["trials"]:
                wall += " ‡"
            tail = "—"
            if row["tail_median_rms"] is not None:
                tail = f"{_fmt(row['tail_median_rms'])} [{_fmt(row['tail_max_rms'])}]"
            if row["tail_not_full"]:
                tail += f" ({row['tail_not_full']} not full)"
            notes = row["note"]
            if row["faults"]:
                notes = (notes + "; " if notes else "") + f"{row['faults']} faulted trials"
            lines.append(
                f"| {row['controller']} | {row['knows']} | {_fmt(row['rms_trial0'])} | "
                f"{final_rms} | "
                f"{_fmt(row['final_max'])} | {tail} | {conv_s} | "
                f"{_fmt(row['peak_torque_ratio'], '.2f')} | "
                f"{_fmt(row['box_error'], '.2g')} | {row['saturated_steps']} | {wall} | {notes} |"
            )
        return "\n".join(lines) + "\n"

    def to_markdown(self) -> str:
        """The comparison table (GitHub markdown) with its explanation and notes."""
        lines = [
            f"# Comparison on `{self.task}`",
            "",
            f"{self.iterations} trials per controller, the same trajectory ({self.N} "
            "instants) and the same identical reset. *final* = the last trial; `—` where it "
            "did not run the full horizon. converged_iteration: the first trial i ≥ 1 from "
            f"which every trial runs the full horizon with max |q_d − q| ≤ Ω_D = "
            f"{self.omega_d:g} rad (`never`: not reached). Peak torque ratio: "
            "max_j |u_j| / u_j,max in the last trial; saturated steps: over all trials. "
            f"The median and max of the RMS over the last {self.tail_trials} trials show "
            "whether the last trial is typical.",
            "",
            self.table_markdown(),
            "",
            "† non-learning: every trial equals trial 0, so 1 (the earliest the definition "
            "counts) means trial 0 is already within Ω_D.",
        ]
        replicated = [r for r in self.runs if not r.learns and r.measured_trials < len(r.records)]
        if replicated:
            lines.append("")
            lines.append(
                "‡ "
                + ", ".join(f"{r.label}: {r.measured_trials} trials simulated" for r in replicated)
                + " (checked identical), the rest replicated; wall time = the measured mean "
                "per trial × the trials."
            )
        lines += [
            "",
            "Gains and settings:",
            "",
        ]
        for run in self.runs:
            if run.gains:
                g = ", ".join(f"{k} = {v}" for k, v in run.gains.items())
                lines.append(f"- {run.label}: {g}")
        return "\n".join(lines) + "\n"

    # ------------------------------------------------------------ plot
    def plot(self, path: str | Path, *, title: str | None = None) -> Path:
        """RMS joint error against iteration for every controller (log y), and horizon reached."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, (ax, axh) = plt.subplots(
            2, 1, figsize=(13, 7.5), sharex=True, height_ratios=(3, 1), constrained_layout=True
        )
        for run in self.runs:
            res = run.result
            if not res.records:
                continue
            style = _STYLE.get(run.key, {"color": None})
            c = style["color"]
            # law (11) from trained weights can coincide with (25): draw it wide, beneath
            lw, z = (4.0, 2) if run.key == "law11_warm" else (1.6, 3)
            alpha = 0.45 if run.key == "law11_warm" else 1.0
            it = res.array("iteration")
            rms = res.array("rms_joint_error")
            full = np.array([r.full for r in res.records])
            label = run.label
            if not full.any():
                reason = next((r.fault for r in res.records if r.fault), "")
                label += f": {reason or 'never ran the full horizon'}"
                ax.plot([], [], color=c, lw=lw, label=label)
            else:
                ax.semilogy(
                    it,
                    np.where(full, rms, np.nan),
                    ls="-" if run.learns else "--",
                    marker=style.get("marker", "") if run.learns else "",
                    markevery=max(1, len(it) // 40),
                    ms=3.5,
                    color=c,
                    lw=lw,
                    alpha=alpha,
                    zorder=z,
                    label=label,
                )
                part = (~full) & (res.array("reached") > 0)
                if part.any():
                    ax.semilogy(it[part], rms[part], "x", ms=4, color=c, alpha=0.4, zorder=z)
            axh.step(
                it,
                res.array("reached") / self.N,
                where="post",
                color=c,
                lw=lw,
                alpha=alpha,
                zorder=z,
            )
        ax.axhline(self.omega_d, color="k", ls=":", lw=0.9)
        ax.annotate(
            "Ω_D (bound on the max error)",
            (0.995, self.omega_d),
            xycoords=("axes fraction", "data"),
            ha="right",
            va="bottom",
            fontsize=9,
        )
        ax.set_yscale("log")
        ax.set_ylabel("RMS joint error of q_d − q (rad)")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, framealpha=0.9)
        ax.set_title(
            title
            or f"{self.task}: RMS joint error per trial, {self.iterations} trials per controller",
            fontsize=12,
        )
        ax.text(
            0.0,
            -0.02,
            "lines: full-horizon trials (dashed: non-learning);  ×: trials stopped early "
            "(segmented training), RMS over the part they ran",
            transform=ax.transAxes,
            fontsize=8,
            va="top",
        )
        axh.set_ylabel("horizon\nreached (÷ N)")
        axh.set_ylim(-0.05, 1.1)
        axh.set_xlabel("iteration (trial)")
        axh.grid(True, alpha=0.3)
        path = Path(path)
        fig.savefig(path, dpi=130)
        plt.close(fig)
        return path

    # ------------------------------------------------------------ files
    def to_mapping(self) -> dict[str, Any]:
        return {
            "task": self.task,
            "iterations": self.iterations,
            "omega_d": self.omega_d,
            "N": self.N,
            "rows": self.rows(),
            "runs": [r.to_mapping() for r in self.runs],
        }

    def write(self, out_dir: str | Path) -> dict[str, Path]:
        """Write ``comparison.md``, ``comparison.png`` and ``comparison.json`` into ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        md = out / "comparison.md"
        png = out / "comparison.png"
        js = out / "comparison.json"
        body = self.to_markdown()
        body = body.replace(
            "Gains and settings:",
            "![RMS joint error against iteration](comparison.png)\n\nGains and settings:",
        )
        md.write_text(body)
        self.plot(png)
        js.write_text(json.dumps(json_safe(self.to_mapping()), allow_nan=False) + "\n")
        return {"markdown": md, "plot": png, "json": js}
