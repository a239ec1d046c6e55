"""The check of a run's error decay against a reference: bands, violations, table, picture.

:func:`check` compares a :class:`~itnn_mujoco.training.reference.DecayCurve`
(a later run) with a :class:`~itnn_mujoco.training.reference.Reference` (the
file ``itnn reference`` wrote) band by band (the bands are described in
:mod:`itnn_mujoco.training.reference` and docs/regression.md) and returns a
:class:`CheckResult`: every :class:`Violation` (figure, band, trial, value,
limit), a plain-text table (:meth:`CheckResult.table`) and a picture
(:meth:`CheckResult.plot`). ``itnn check`` and :mod:`itnn_mujoco.testing`
print and raise from it.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from itnn_mujoco.atomic import atomic_open
from itnn_mujoco.errors import ConfigError
from itnn_mujoco.training.reference import DecayCurve, Reference, fmt

__all__ = ["CheckResult", "Violation", "check", "envelope", "running_min"]


@dataclasses.dataclass(frozen=True)
class Violation:
    """Where a run fell outside a band: the figure, the band, the trial, by how much."""

    figure: str  # "converged_trial", "late_rms", "rms", "max"
    band: str  # e.g. "curve_factor × ref + curve_floor"
    trial: int | None  # None: a figure of the whole run
    value: float
    limit: float

    @property
    def ratio(self) -> float:
        """value / limit (> 1: outside)."""
        if self.limit == 0:
            return math.inf
        return self.value / self.limit

    def describe(self) -> str:
        where = f"trial {self.trial}" if self.trial is not None else "run"
        return f"{self.figure} at {where}: {fmt(self.value)} > {fmt(self.limit)} ({self.band})"


def running_min(values: np.ndarray, window: int) -> np.ndarray:
    """Running minimum over the last ``window`` trials (each trial and the ``window − 1``
    before it)."""
    out = np.empty_like(values, dtype=float)
    for i in range(values.shape[0]):
        out[i] = np.min(values[max(0, i - window + 1) : i + 1])
    return out


def envelope(ref: np.ndarray, factor: float, floor: float, lag: int, window: int) -> np.ndarray:
    """The limit per trial: factor × (the reference's running minimum, worst over the
    trials i − lag … i) + floor."""
    sm = running_min(ref, window)
    worst = np.array([np.max(sm[max(0, i - lag) : i + 1]) for i in range(sm.shape[0])])
    return factor * worst + floor


@dataclasses.dataclass(frozen=True)
class CheckResult:
    """A check of a run against a reference."""

    reference: Reference
    run: DecayCurve  # the run's first reference.trials trials
    violations: tuple[Violation, ...]
    envelopes: dict[str, np.ndarray]  # "rms", "max": the limit per trial
    smoothed: dict[str, np.ndarray]  # "rms", "max": the run's running minimum

    @property
    def passed(self) -> bool:
        return not self.violations

    def table(self) -> str:
        """A plain-text table: every band, the reference, the run and the limit."""
        ref, run, b = self.reference.curve, self.run, self.reference.bands
        rows = [("figure", "band", "reference", "run", "limit", "")]

        def mark(ok: bool) -> str:
            return "ok" if ok else "OUTSIDE"

        conv_lim = None if ref.converged is None else ref.converged + b.converged_within
        conv_ok = conv_lim is None or (run.converged is not None and run.converged <= conv_lim)
        rows.append(
            (
                "converged_trial",
                f"≤ ref + converged_within ({b.converged_within})",
                str(ref.converged),
                str(run.converged),
                "—" if conv_lim is None else str(conv_lim),
                mark(conv_ok),
            )
        )
        late_lim = b.late_factor * ref.late_rms
        late_ok = not _outside(run.late_rms, late_lim)
        rows.append(
            (
                "late_rms (rad)",
                f"≤ late_factor ({fmt(b.late_factor)}) × ref",
                fmt(ref.late_rms),
                fmt(run.late_rms),
                fmt(late_lim),
                mark(late_ok),
            )
        )
        for fig, fac, floor in (
            ("rms", b.curve_factor, b.curve_floor),
            ("max", b.max_factor, b.max_floor),
        ):
            bad = [v for v in self.violations if v.figure == fig]
            worst = max(bad, key=lambda v: v.ratio) if bad else None
            env, sm = self.envelopes[fig], self.smoothed[fig]
            margin = float(np.max(sm / env)) if env.size else 0.0
            rows.append(
                (
                    f"{fig} curve (rad)",
                    f"≤ {fmt(fac)} × ref + {fmt(floor)} (lag {b.curve_lag}, min of {b.smoothing})",
                    "per trial",
                    f"worst trial {worst.trial}: {fmt(worst.value)}"
                    if worst
                    else f"max run/limit {margin:.2f}",
                    fmt(worst.limit) if worst else "—",
                    mark(worst is None) + (f" ({len(bad)} trials)" if bad else ""),
                )
            )
        widths = [max(len(r[i]) for r in rows) for i in range(6)]
        return "\n".join(
            "  " + "  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)).rstrip()
            for r in rows
        )

    def summary(self) -> str:
        """One line: passed, or the first violation and how many there are."""
        if self.passed:
            return f"{self.run.source or 'run'}: within every band of {self.reference.source}"
        first = self.violations[0]
        more = f" (and {len(self.violations) - 1} more)" if len(self.violations) > 1 else ""
        return f"outside the reference {self.reference.source}: {first.describe()}{more}"

    def plot(self, path: str | Path) -> Path:
        """The picture: both curves, the envelopes and every trial outside them."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        ref, run = self.reference.curve, self.run
        trials = np.arange(run.trials)
        fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), constrained_layout=True)
        for ax, key, label in zip(
            axes, ("rms", "max"), ("RMS joint error", "max joint error"), strict=True
        ):
            ax.semilogy(trials, getattr(ref, key), color="0.55", lw=1, label="reference")
            ax.semilogy(trials, self.envelopes[key], color="0.3", ls="--", lw=1, label="limit")
            ax.semilogy(trials, getattr(run, key), color="C0", lw=0.8, alpha=0.5, label="run")
            ax.semilogy(trials, self.smoothed[key], color="C0", lw=1.6, label="run, running min")
            bad = [v for v in self.violations if v.figure == key]
            if bad:
                ax.scatter(
                    [v.trial for v in bad],
                    [min(v.value, 1e3) for v in bad],
                    color="C3",
                    zorder=5,
                    s=18,
                    label=f"outside ({len(bad)})",
                )
            if key == "rms" and ref.converged is not None:
                ax.axvline(ref.converged, color="0.55", ls=":", lw=1)
                ax.axvline(
                    ref.converged + self.reference.bands.converged_within,
                    color="C3",
                    ls=":",
                    lw=1,
                    label="converged_trial limit",
                )
            if key == "rms" and run.converged is not None:
                ax.axvline(run.converged, color="C0", ls=":", lw=1)
            ax.set_xlabel("trial")
            ax.set_ylabel(f"{label} (rad)")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
        verdict = "within every band" if self.passed else self.violations[0].describe()
        fig.suptitle(f"{ref.task}: {verdict}", fontsize=9)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            with atomic_open(path, "wb") as fh:
                fig.savefig(fh, format="png", dpi=110)
        finally:
            plt.close(fig)
        return path


def _outside(value: float, limit: float) -> bool:
    return not (value <= limit)  # NaN (no full late trial) is outside


def check(run: DecayCurve, reference: Reference) -> CheckResult:
    """Check ``run`` against ``reference`` (its first ``reference.curve.trials`` trials).

    Raises:
        ConfigError: a reference of another task or controller, or a run with
            fewer trials than the reference.
    """
    ref, b, src = reference.curve, reference.bands, reference.source or None
    where = f" ({run.source})" if run.source else ""
    if run.task != ref.task or run.identity != ref.identity:
        what = (
            f"task {run.task!r}"
            if run.task != ref.task
            else f"a changed {ref.task} (its task file or a file it names differs)"
        )
        raise ConfigError(
            "task",
            f"{run.task} {run.identity}",
            f"a run of the task this reference was made from ({ref.task} {ref.identity}); "
            f"the run{where} is of {what}",
            src,
        )
    if run.controller != ref.controller:
        raise ConfigError(
            "task.controller",
            run.controller,
            f"a run of controller {ref.controller!r}, the reference's{where}",
            src,
        )
    if run.trials < ref.trials:
        raise ConfigError(
            "task.trials",
            run.trials,
            f"a run with at least the reference's {ref.trials} trials (the run{where} has "
            f"{run.trials})",
            src,
        )
    run = run.head(ref.trials)
    out: list[Violation] = []
    if ref.converged is not None:
        limit = ref.converged + b.converged_within
        if run.converged is None or run.converged > limit:
            out.append(
                Violation(
                    "converged_trial",
                    f"reference's {ref.converged} + converged_within {b.converged_within}",
                    None,
                    math.inf if run.converged is None else float(run.converged),
                    float(limit),
                )
            )
    late_lim = b.late_factor * ref.late_rms
    if _outside(run.late_rms, late_lim) and not math.isnan(ref.late_rms):
        out.append(
            Violation(
                "late_rms",
                f"late_factor {fmt(b.late_factor)} × reference {fmt(ref.late_rms)}",
                None,
                run.late_rms,
                late_lim,
            )
        )
    envs, sms = {}, {}
    for fig, fac, floor, names in (
        ("rms", b.curve_factor, b.curve_floor, "curve_factor × ref + curve_floor"),
        ("max", b.max_factor, b.max_floor, "max_factor × ref + max_floor"),
    ):
        ref_v = np.where(ref.full, getattr(ref, fig), np.inf)
        run_v = np.where(run.full, getattr(run, fig), np.inf)
        env = envelope(ref_v, fac, floor, b.curve_lag, b.smoothing)
        sm = running_min(run_v, b.smoothing)
        envs[fig], sms[fig] = env, sm
        for i in np.flatnonzero(sm > env):
            out.append(Violation(fig, names, int(i), float(sm[i]), float(env[i])))
    return CheckResult(reference, run, tuple(out), envs, sms)
