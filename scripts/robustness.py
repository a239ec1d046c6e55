"""Robustness table: train from zero weights under each disturbance, see what the error becomes.

For each disturbance of a task's ``[disturbances]`` tables (sensor noise,
white / low-pass / per-trial-constant torques, a random or fixed
initial-state error, a test payload mass, a payload change during training)
at 2–3 levels, the tuned scheme trains from zero weights for ``--iterations``
trials with fresh draws every trial (one seeded generator per case), then
``--eval`` trials run with the networks frozen and the same disturbance (the
test mass for the payload cases). The table gives the late error (the median
RMS of the full trials among the last 15: itnn_mujoco.training.figures.late_error),
the iteration from which every trial is full and within Ω_D
(``converged``), the frozen figures and the box's distance to the target.

The paper's eq. (31) bounds the limit error by a quantity proportional to
the modelling error σ(η, μ) (C₁ + C₂ d); a disturbance adds to that error,
so the bound should grow in proportion to its level: the second table fits
the log-log slope of the late error's excess over the undisturbed run
against the level (1 = proportional).

    python scripts/robustness.py [--task jaco_pick_place] [--iterations 80] [--eval 5]
                                 [--seed 0] [--out docs/robustness.md] [--only sensor,torque]

The loop is the script's own (the trial loop, itnn_mujoco.training.loop.run_trial,
with the itnn_mujoco.testbed.disturbance hooks), so that the frozen trials can reuse
the trained controller of a case.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, NamedTuple

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.testbed.disturbance import apply_payload, set_payload_mass, trial_perturbations
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import TaskSpec, load_task, task_from_mapping
from itnn_mujoco.training.figures import LATE_TRIALS, late_error
from itnn_mujoco.training.loop import run_trial
from itnn_mujoco.training.result import IterationRecord, TrainingResult
from itnn_mujoco.training.runner import make_controller

REPO = Path(__file__).resolve().parents[1]
LAST = LATE_TRIALS  # late error: the last LAST training trials


class Case(NamedTuple):
    kind: str  # the row group, e.g. "sensor noise"
    level: float  # the size, in `unit` (0: undisturbed)
    unit: str
    table: dict[str, Any]  # the [disturbances] table
    omega_d: float | None = None  # rad: Ω_D for this case (None: the task's)


def cases(task: TaskSpec, change_at: int) -> list[Case]:
    """The studied disturbances and levels (levels suited to the Jaco: Ω_D = 5 mrad)."""
    out = [Case("none", 0.0, "", {})]
    for s in (1e-4, 3e-4, 1e-3):  # encoders: q; q̇ from a differentiated, filtered signal
        out.append(
            Case("sensor noise q (q̇: 10×)", s, "rad", {"sensor": {"q_std": s, "qd_std": 10 * s}})
        )
    for s in (0.1, 0.3, 1.0):
        out.append(Case("torque, white", s, "N·m", {"torque": {"std": s}}))
    for s in (0.3, 1.0):
        out.append(
            Case("torque, low-pass 1 Hz", s, "N·m", {"torque": {"std": s, "kind": "lowpass"}})
        )
    for s in (0.3, 1.0):
        out.append(
            Case("torque, constant per trial", s, "N·m", {"torque": {"std": s, "kind": "constant"}})
        )
    for s in (0.002, 0.01, 0.03):
        out.append(Case("initial error, random", s, "rad", {"initial": {"std": s}}))
    for s in (0.01, 0.03):
        out.append(Case("initial error, fixed", s, "rad", {"initial": {"offset": s}}))
    # |e(1)| ≈ the initial error: Ω_D below it stops segmented training from extending
    for s in (0.002, 0.01, 0.03):
        out.append(
            Case("initial error, random, Ω_D = 0.05 rad", s, "rad", {"initial": {"std": s}}, 0.05)
        )
    if task.payload is not None:
        m0 = task.payload.mass
        for m in (0.5 * m0, 2 * m0, 3 * m0):
            out.append(
                Case("test payload (trained 0.3 kg)", m, "kg", {"payload": {"eval_mass": m}})
            )
        for m in (2 * m0, 3 * m0):
            out.append(
                Case(
                    f"payload change at trial {change_at}",
                    m,
                    "kg",
                    {"payload": {"mass": m, "from_iteration": change_at}},
                )
            )
    return out


class Outcome(NamedTuple):
    case: Case
    result: TrainingResult
    evals: list[IterationRecord]
    wall: float


def _train_key(table: dict[str, Any]) -> str:
    """What determines the training (the test mass does not)."""
    t = json.loads(json.dumps(table))
    t.get("payload", {}).pop("eval_mass", None)
    if not t.get("payload", True):
        t.pop("payload")
    return json.dumps(t, sort_keys=True)


def run_case(env: Any, base: TaskSpec, case: Case, args, cache: dict) -> Outcome:
    data = base.to_mapping()
    data["disturbances"] = case.table
    if case.omega_d is not None:
        data["controller"].setdefault("segments", {})["omega_d"] = case.omega_d
    task = task_from_mapping(data, source=base.source)
    cfg = task.controller.for_scheme("tuned")
    n, N, tau = env.n, env.trajectory.N, task.tau
    t0 = time.perf_counter()
    nominal = env.payload_mass
    key = _train_key(case.table) + f"|{case.omega_d}"
    ctrl = make_controller(env, cfg)
    rng = np.random.default_rng(args.seed)
    if key in cache:  # the same training (a test mass only): reuse it
        state, records, rng_state = cache[key]
        ctrl.load_state_dict(state)
        rng.bit_generator.state = rng_state
    else:
        records = []
        for i in range(args.iterations):
            apply_payload(env, task, i)
            pert = trial_perturbations(task.disturbances, n, N, tau, rng)
            _, rec, _ = run_trial(env, ctrl, **pert._asdict())
            records.append(rec)
        state = {k: np.array(v, copy=True) for k, v in ctrl.state_dict().items()}
        cache[key] = (state, records, rng.bit_generator.state)
    evals = []
    apply_payload(env, task, None)
    for _ in range(args.eval):
        pert = trial_perturbations(task.disturbances, n, N, tau, rng)
        _, rec, _ = run_trial(env, ctrl, learn=False, **pert._asdict())
        evals.append(rec)
    if nominal is not None and env.payload_mass != nominal:
        set_payload_mass(env, nominal)
    result = TrainingResult(task.name, "tuned", cfg.to_mapping(), cfg.segments.omega_d)
    result.records.extend(records)
    return Outcome(case, result, evals, time.perf_counter() - t0)


# -- figures ----------------------------------------------------------------------------
def late(o: Outcome) -> dict[str, float]:
    recs = o.result.records[-LAST:]
    le = late_error(o.result.records, LAST)
    return {
        "full": le.trials - le.not_full,
        "rms": math.nan if le.median is None else le.median,
        "max": float(np.max([r.max_joint_error for r in recs])),
        "reached": float(np.mean([r.reached for r in recs])),
    }


def frozen(o: Outcome) -> dict[str, float]:
    ev = o.evals
    full = [r for r in ev if r.full]
    box = [r.box_error for r in full if math.isfinite(r.box_error)]
    return {
        "full": len(full),
        "rms": float(np.mean([r.rms_joint_error for r in ev])) if ev else math.nan,
        "max": float(np.max([r.max_joint_error for r in ev])) if ev else math.nan,
        "box": float(np.mean(box)) if box else math.nan,
    }


def _f(x: float, digits: int = 2) -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{digits}e}"


def _level(c: Case) -> str:
    return "—" if c.kind == "none" else f"{c.level:g} {c.unit}"


def markdown(outcomes: list[Outcome], args, task: TaskSpec, N: int) -> str:
    omega_d = outcomes[0].result.omega_d
    lines = [
        "# Robustness: the tuned scheme under disturbances",
        "",
        f"Task `{task.name}` (N = {N} control steps of τ = {task.tau:g} s), tuned scheme, "
        f"zero initial weights, {args.iterations} training trials per case, then "
        f"{args.eval} trials with the networks frozen and the same disturbance (new draws; the "
        f"test mass for the test-payload rows); seed {args.seed}; Ω_D = {omega_d:g} rad.",
        "Made by",
        "",
        "    " + " ".join(["python", "scripts/robustness.py", *args.argv]),
        "",
        "Columns: *converged* is the first trial from which every trial is full and within "
        "Ω_D (— if none); *full* counts the full-horizon trials among the last "
        f"{LAST} training trials and among the frozen ones; RMS and max are the joint error "
        "q_d − q of the true state (rad) over the last "
        f"{LAST} training trials (the late error: median RMS of the full ones; max of max) "
        "and over the frozen trials (mean of RMS, max of max); *box* is "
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
        conv = o.result.converged_iteration
        faults = sum(1 for r in o.result.records if r.fault) + sum(1 for r in o.evals if r.fault)
        box = "—" if math.isnan(fz["box"]) else f"{1000 * fz['box']:.1f}"
        lines.append(
            f"| {o.case.kind} | {_level(o.case)} | {'—' if conv is None else conv} | "
            f"{lt['full']}/{min(LAST, len(o.result.records))} | {lt['reached']:.0f}/{N} | "
            f"{_f(lt['rms'])} | "
            f"{_f(lt['max'])} | {fz['full']}/{len(o.evals)} | {_f(fz['rms'])} | "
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
            comparable = all(frozen(o)["full"] == len(o.evals) for o in group)
            signed = ", ".join(f"{o.case.level - m0:+g}" for o in group)
            label = f"Δm = {signed} {unit}"
        else:
            levels = np.array([o.case.level for o in group])
            err = np.array([late(o)["rms"] for o in group])
            excess = err - base["rms"]
            comparable = all(late(o)["full"] == min(LAST, len(o.result.records)) for o in group)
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
            after = o.result.records[change_at:]
            peak = max((r.max_joint_error for r in after), default=math.nan)
            conv = o.result.converged_iteration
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
    ap.add_argument("--eval", type=int, default=5, help="frozen trials per case")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--change-at", type=int, default=40, help="trial of the payload change")
    ap.add_argument("--only", default="", help="comma-separated words: rows whose kind has one")
    ap.add_argument("--out", default=str(REPO / "docs" / "robustness.md"), help="'' for none")
    args = ap.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)

    task = load_task(args.task)
    env = make_environment(task)
    todo = cases(task, args.change_at)
    if args.only:
        words = [w.strip() for w in args.only.split(",") if w.strip()]
        todo = [todo[0]] + [c for c in todo[1:] if any(w in c.kind for w in words)]
    cache: dict = {}
    outcomes = []
    for c in todo:
        o = run_case(env, task, c, args, cache)
        lt = late(o)
        print(
            f"{c.kind:32s} {_level(c):>12s}: late RMS {_f(lt['rms'])} max {_f(lt['max'])} "
            f"full {lt['full']}/{LAST}, converged {o.result.converged_iteration} "
            f"({o.wall:.0f} s)",
            file=sys.stderr,
            flush=True,
        )
        outcomes.append(o)
    text = markdown(outcomes, args, task, env.trajectory.N)
    total = sum(o.wall for o in outcomes)
    text = text.replace("Made by\n", f"Made in {total / 60:.0f} min (one core) by\n", 1)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
