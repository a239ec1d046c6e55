"""Robustness table: train from zero weights under each disturbance, see what the error becomes.

For each disturbance of a task's ``[disturbances]`` tables (sensor noise,
white / low-pass / per-trial-constant torques, a random or fixed
initial-state error, a test payload mass, a payload change during training)
at 2–3 levels, the tuned scheme trains from zero weights for ``--iterations``
trials with fresh draws every trial (one seeded generator per case), then
the run's frozen evaluation trial runs with the same disturbance (the test
mass for the payload cases). The table gives the late error (the median
RMS of the full trials among the last 15: itnn_mujoco.training.figures.late_error),
the iteration from which every trial is full and within Ω_D
(``converged``), the frozen figures and the box's distance to the target.

The paper's eq. (31) bounds the limit error by a quantity proportional to
the modelling error σ(η, μ) (C₁ + C₂ d); a disturbance adds to that error,
so the bound should grow in proportion to its level: the second table fits
the log-log slope of the late error's excess over the undisturbed run
against the level (1 = proportional).

    python scripts/robustness.py [--task jaco_pick_place] [--iterations 80] [--eval 1]
                                 [--seed 0] [--out docs/robustness.md] [--only sensor,torque]

The cases are the shipped sweep spec ``robustness``
(itnn_mujoco/studies/specs/robustness.toml); the sweep engine runs them (each
case one ``itnn train`` run: local Ray, every core, finished cells reused) and
this script only writes the tables from the sweep's rows and the cells'
``trials.csv``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tomllib
from pathlib import Path
from typing import Any, NamedTuple

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pandas as pd

from itnn_mujoco.studies.engine import DEFAULT_ROOT, run_sweep, sweep_dir
from itnn_mujoco.studies.sweep import SPECS_DIR, expand
from itnn_mujoco.testbed.task import TaskSpec, load_task
from itnn_mujoco.training.figures import LATE_TRIALS, late_error

REPO = Path(__file__).resolve().parents[1]
LAST = LATE_TRIALS  # late error: the last LAST training trials


class Case(NamedTuple):
    kind: str  # the row group, e.g. "sensor noise"
    level: float  # the size, in `unit` (0: undisturbed)
    unit: str


class Outcome(NamedTuple):
    """One case's run: its row in the sweep table and its per-trial table."""

    case: Case
    row: Any  # pandas Series
    trials: pd.DataFrame
    omega_d: float

    @property
    def converged(self) -> int | None:
        v = self.row["converged_iteration"]
        return None if pd.isna(v) else int(v)

    @property
    def wall(self) -> float:
        return float(self.row["wall_time"])


def spec_for(task: TaskSpec, task_ref: str, iterations: int, seed: int, change_at: int, only):
    """The shipped robustness spec on ``task`` (payload cases only if it has a payload)."""
    data = tomllib.loads((SPECS_DIR / "robustness.toml").read_text())
    data["name"] = f"robustness-{task.name}-i{iterations}-s{seed}"
    data["iterations"] = iterations
    data["seeds"] = [seed]
    cases = []
    for c in data["cases"]:
        sets = [x.replace("from_iteration=40", f"from_iteration={change_at}") for x in c["set"]]
        if any("payload" in x for x in sets) and task.payload is None:
            continue
        if c["name"] != "none" and only and not any(w in c["label"] for w in only):
            continue
        c = dict(c, task=task_ref, set=sets)
        c["label"] = c["label"].replace("trial 40", f"trial {change_at}")
        if "trained 0.3 kg" in c["label"] and task.payload is not None:
            c["label"] = c["label"].replace("0.3 kg", f"{task.payload.mass:g} kg")
        cases.append(c)
    data["cases"] = cases
    return expand(data, source=SPECS_DIR / "robustness.toml")


# -- figures ----------------------------------------------------------------------------
def late(o: Outcome) -> dict[str, float]:
    recs = o.trials.tail(LAST)
    le = late_error(list(o.trials.itertuples()), LAST)
    return {
        "full": le.trials - le.not_full,
        "rms": math.nan if le.median is None else le.median,
        "max": float(recs["max_joint_error"].max()),
        "reached": float(recs["reached"].mean()),
    }


def frozen(o: Outcome) -> dict[str, float]:
    r = o.row
    full = bool(r["eval_full"]) if not pd.isna(r["eval_full"]) else False
    box = r["eval_box_error"]
    return {
        "full": int(full),
        "n": 0 if pd.isna(r["eval_full"]) else 1,
        "rms": float(r["eval_rms"]) if not pd.isna(r["eval_rms"]) else math.nan,
        "max": float(r["eval_max"]) if not pd.isna(r["eval_max"]) else math.nan,
        "box": float(box) if full and not pd.isna(box) else math.nan,
    }


def _f(x: float, digits: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}e}"


def _level(c: Case) -> str:
    return "—" if c.kind == "none" else f"{c.level:g} {c.unit}"


def markdown(outcomes: list[Outcome], args, task: TaskSpec, N: int) -> str:
    omega_d = outcomes[0].omega_d
    lines = [
        "# Robustness: the tuned scheme under disturbances",
        "",
        f"Task `{task.name}` (N = {N} control steps of τ = {task.tau:g} s), tuned scheme, "
        f"zero initial weights, {args.iterations} training trials per case, then "
        "the run's frozen evaluation trial with the same disturbance (a new draw; the "
        f"test mass for the test-payload rows); seed {args.seed}; Ω_D = {omega_d:g} rad. "
        "Each case is one cell of the sweep spec `itnn_mujoco/studies/specs/robustness.toml`.",
        "Made by",
        "",
        "    " + " ".join(["python", "scripts/robustness.py", *args.argv]),
        "",
        "Columns: *converged* is the first trial from which every trial is full and within "
        "Ω_D (— if none); *full* counts the full-horizon trials among the last "
        f"{LAST} training trials and among the frozen ones; RMS and max are the joint error "
        "q_d − q of the true state (rad) over the last "
        f"{LAST} training trials (the late error: median RMS of the full ones; max of max) "
        "and over the frozen trial; *box* is "
        "the box's distance to the place target after a frozen full trial (mm); *reached* is "
        "the mean last sample reached (the errors cover those samples only). The noise "
        "does not repeat from trial to trial, so iterative learning cannot learn it away: "
        "its effect stays in the error. Segmented training extends the horizon past a split "
        "only after a trial within Ω_D: a disturbance that keeps the error above Ω_D keeps "
        "the horizon where the first trials split it (reached < N).",
        "",
        f"| disturbance | level | converged | full, last {LAST} | reached, last {LAST} | "
        f"RMS, last {LAST} | max, last {LAST} | full, frozen | RMS, frozen | max, frozen | "
        "box (mm) | faults |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        lt, fz = late(o), frozen(o)
        conv = o.converged
        faults = int(o.row["faults"])
        box = "—" if math.isnan(fz["box"]) else f"{1000 * fz['box']:.1f}"
        lines.append(
            f"| {o.case.kind} | {_level(o.case)} | {'—' if conv is None else conv} | "
            f"{lt['full']}/{min(LAST, len(o.trials))} | {lt['reached']:.0f}/{N} | "
            f"{_f(lt['rms'])} | "
            f"{_f(lt['max'])} | {fz['full']}/{fz['n']} | {_f(fz['rms'])} | "
            f"{_f(fz['max'])} | {box} | {faults} |"
        )
    lines += ["", *growth(outcomes, args.change_at), ""]
    return "\n".join(lines)


def growth(outcomes: list[Outcome], change_at: int) -> list[str]:
    """The error against the level: log-log slope of the excess over no disturbance."""
    base, base_frozen = late(outcomes[0]), frozen(outcomes[0])
    lines = [
        "## How the error grows with the level",
        "",
        "Eq. (31) of the paper bounds lim sup ‖e‖ by a multiple of the modelling error, so a "
        "disturbance that adds to it should raise the error in proportion to its level. "
        "Slope: least-squares fit of log(excess) against log(level), where excess is the "
        f"late error (median RMS of the full trials among the last {LAST}) minus that of the "
        f"undisturbed run ({_f(base['rms'])} rad); for a test payload, the frozen RMS error "
        f"minus the undisturbed one ({_f(base_frozen['rms'])} rad) against the size of "
        "Δm = m − m_trained. "
        "1 means proportional; — where fewer than two levels raise the error above it, "
        "or where the late trials do not all reach the full horizon at every level (their "
        "errors cover different samples).",
        "",
        "| disturbance | levels | error (rad) | excess (rad) | slope |",
        "|---|---|---|---|---|",
    ]
    groups: dict[str, list[Outcome]] = {}
    for o in outcomes[1:]:
        groups.setdefault(o.case.kind, []).append(o)
    transients = []
    for kind, group in groups.items():
        if kind.startswith("payload change"):
            transients.append(group)
            continue
        unit = group[0].case.unit
        if kind.startswith("test payload"):
            m0 = float(kind.split("trained ")[1].split(" kg")[0])
            levels = np.array([abs(o.case.level - m0) for o in group])
            err = np.array([frozen(o)["rms"] for o in group])
            excess = err - base_frozen["rms"]
            comparable = all(frozen(o)["full"] == frozen(o)["n"] for o in group)
            signed = ", ".join(f"{o.case.level - m0:+g}" for o in group)
            label = f"Δm = {signed} {unit}"
        else:
            levels = np.array([o.case.level for o in group])
            err = np.array([late(o)["rms"] for o in group])
            excess = err - base["rms"]
            comparable = all(late(o)["full"] == min(LAST, len(o.trials)) for o in group)
            label = f"{', '.join(f'{v:g}' for v in levels)} {unit}"
        ok = excess > 0
        slope = (
            f"{np.polyfit(np.log(levels[ok]), np.log(excess[ok]), 1)[0]:.2f}"
            if ok.sum() >= 2 and comparable
            else "—"
        )
        lines.append(
            f"| {kind} | {label} | {', '.join(_f(v) for v in err)} | "
            f"{', '.join(_f(v) for v in excess)} | {slope} |"
        )
    for group in transients:
        lines += [
            "",
            f"### {group[0].case.kind}: the transient",
            "",
            "A repeatable change: iterative learning removes it again. Peak max joint error "
            f"of the trials from trial {change_at} on, and the first trial from which every "
            "trial is full and within Ω_D (again).",
            "",
            "| new mass | peak max error after the change (rad) | every trial within Ω_D from |",
            "|---|---|---|",
        ]
        for o in group:
            after = o.trials["max_joint_error"].iloc[change_at:]
            peak = float(after.max()) if len(after) else math.nan
            conv = o.converged
            if conv is None:
                again = "— (not by the last trial)"
            elif conv < change_at:
                again = f"trial {conv}: the change never took the error out of Ω_D"
            else:
                again = f"trial {conv}"
            lines.append(f"| {o.case.level:g} kg | {_f(peak)} | {again} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=None, help="task file or shipped name (default: the Jaco)")
    ap.add_argument("--iterations", type=int, default=80, help="training trials per case")
    ap.add_argument(
        "--eval", type=int, default=1, help="frozen trials per case: 1 (the run's final_eval)"
    )
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--change-at", type=int, default=40, help="trial of the payload change")
    ap.add_argument("--only", default="", help="comma-separated words: rows whose kind has one")
    ap.add_argument("--out", default=str(REPO / "docs" / "robustness.md"), help="'' for none")
    ap.add_argument("--workers", type=int, help="parallel cases (default: every core)")
    ap.add_argument("--address", help="a Ray cluster to run on")
    ap.add_argument("--root", default=str(DEFAULT_ROOT))
    args = ap.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)
    if args.eval != 1:
        ap.error(f"--eval {args.eval}: expected 1 (each case's run has one frozen trial)")
    task = load_task(args.task)
    only = [w.strip() for w in args.only.split(",") if w.strip()]
    spec = spec_for(
        task, args.task or "jaco_pick_place", args.iterations, args.seed, args.change_at, only
    )
    table = run_sweep(
        spec, root=args.root, workers=args.workers, address=args.address, progress=False
    )
    folder = sweep_dir(spec, args.root)
    outcomes = []
    for cell, (_, row) in zip(spec.cells, table.iterrows(), strict=True):
        if row["status"] != "ok":
            print(f"{cell.id}: {row['status']}: {row['message']}", file=sys.stderr)
            return 1
        trials = pd.read_csv(folder / cell.id / "trials.csv")
        kind = cell.label
        o = Outcome(
            Case(kind, cell.level or 0.0, cell.unit),
            row,
            trials,
            cell.task.controller.segments.omega_d,
        )
        lt = late(o)
        print(
            f"{kind:32s} {_level(o.case):>12s}: late RMS {_f(lt['rms'])} max {_f(lt['max'])} "
            f"full {lt['full']}/{LAST}, converged {o.converged} ({o.wall:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
        outcomes.append(o)
    env_n = int(outcomes[0].trials["horizon"].max())
    text = markdown(outcomes, args, task, env_n)
    total = sum(o.wall for o in outcomes)
    text = text.replace("Made by\n", f"Made in {total / 60:.0f} min of cell time by\n", 1)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
