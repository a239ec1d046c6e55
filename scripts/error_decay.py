"""The error-decay curve in numbers: its log-log slope, and its spread after convergence.

Reads the per-trial records of a committed comparison (``comparison.json``
written by ``itnn compare``) or of a run folder (``checkpoint.npz`` of
``itnn train``) and prints, for each NN run in it:

* the least-squares slope of log(RMS joint error) against log(i) over the
  full-horizon trials i ≥ ``converged_iteration`` (where the curve is the
  steady decay; a slope of −1 is "∝ 1/i"), over every full-horizon trial
  i ≥ 1, and against the trials counted from convergence (i − c + 1): the
  slope depends on where the count starts, which is why the README quotes
  none as a law;
* the RMS joint error after convergence: median, min and max over those
  trials, and how many of them saturated a torque (and their saturated steps);
* the run as a whole: trial 0's RMS error, the full-horizon trials and the
  box-to-target distance over them (median, max), saturated steps in all
  trials and in the first 30.

    python scripts/error_decay.py                                  # both committed comparisons
    python scripts/error_decay.py docs/compare/two_link/comparison.json
    python scripts/error_decay.py runs/jaco-paper                  # a run folder
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

DEFAULT = [
    Path("docs/compare/jaco_pick_place/comparison.json"),
    Path("docs/compare/two_link/comparison.json"),
]


def converged_iteration(records: list[dict], omega_d: float) -> int | None:
    """First i ≥ 1 from which every later trial is full and within Ω_D."""
    result = None
    for r in reversed(records):
        if r["full"] and r["max_joint_error"] <= omega_d and r["iteration"] >= 1:
            result = r["iteration"]
        else:
            break
    return result


def slope(records: list[dict], start: int, origin: int = 0) -> tuple[float, int]:
    """(log-log slope of RMS against i − origin, trials fitted) for full trials i ≥ start."""
    pts = [
        (r["iteration"] - origin, r["rms_joint_error"])
        for r in records
        if r["full"] and r["iteration"] >= max(start, 1) and r["rms_joint_error"]
    ]
    if len(pts) < 3:
        return float("nan"), len(pts)
    i, e = np.array(pts, float).T
    return float(np.polyfit(np.log(i), np.log(e), 1)[0]), len(pts)


def figures(name: str, records: list[dict], omega_d: float) -> dict:
    conv = converged_iteration(records, omega_d)
    after = [r for r in records if conv is not None and r["iteration"] >= conv]
    rms = np.array([r["rms_joint_error"] for r in after], float)
    sat = [r["saturated"] for r in after]
    s_conv, n_conv = slope(records, conv) if conv is not None else (float("nan"), 0)
    s_all, n_all = slope(records, 1)
    s_since = slope(records, conv, conv - 1)[0] if conv is not None else float("nan")
    box = np.array([r["box_error"] for r in records if r["full"] and r["box_error"] is not None])
    return {
        "run": name,
        "trials": len(records),
        "rms_trial0": records[0]["rms_joint_error"],
        "full_trials": sum(1 for r in records if r["full"]),
        "box_error_full_median": float(np.median(box)) if box.size else None,
        "box_error_full_max": float(box.max()) if box.size else None,
        "saturated_steps": int(sum(r["saturated"] for r in records)),
        "saturated_steps_first_30": int(sum(r["saturated"] for r in records[:30])),
        "converged_iteration": conv,
        "slope_after_convergence": s_conv,
        "trials_fitted_after_convergence": n_conv,
        "slope_since_convergence": s_since,
        "slope_all_full_trials": s_all,
        "trials_fitted_all": n_all,
        "rms_after_convergence_median": float(np.median(rms)) if rms.size else None,
        "rms_after_convergence_min": float(rms.min()) if rms.size else None,
        "rms_after_convergence_max": float(rms.max()) if rms.size else None,
        "trials_after_convergence": len(after),
        "saturated_trials_after_convergence": sum(1 for s in sat if s),
        "saturated_steps_after_convergence": int(sum(sat)),
        # in records that hold the requested (unclipped) torque (None or NaN in older ones)
        "requested_peak_after_convergence_max": max(
            (r["requested_torque_ratio"] for r in after if r.get("requested_torque_ratio")),
            default=None,
        ),
    }


def runs_of(path: Path) -> list[tuple[str, list[dict], float]]:
    """(name, records, Ω_D) of every NN run in a comparison.json or a run folder."""
    if path.is_dir():
        sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
        from itnn_mujoco.training.checkpoint import load_checkpoint

        _, meta = load_checkpoint(path / "checkpoint.npz")
        res = meta["result"]
        return [(f"{path.name} ({res['scheme']})", res["records"], res["omega_d"])]
    doc = json.loads(path.read_text())
    out = []
    for run in doc["runs"]:
        if run["key"] in ("nn_tuned", "nn_paper") and run["result"]["records"]:
            out.append((f"{doc['task']} {run['key']}", run["result"]["records"], doc["omega_d"]))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sources", nargs="*", type=Path, help="comparison.json files or run folders")
    ap.add_argument("--json", action="store_true", help="print JSON")
    args = ap.parse_args(argv)
    docs = [figures(*run) for src in (args.sources or DEFAULT) for run in runs_of(src)]
    if args.json:
        print(json.dumps(docs, indent=2))
        return 0
    print(
        "| run | converged | slope, full trials ≥ converged (n) | slope, all full trials ≥ 1 (n) "
        "| slope against i − converged + 1 | RMS after convergence: median [min, max] "
        "| saturated trials after convergence |"
    )
    print("|---|---|---|---|---|---|---|")
    for d in docs:
        med, lo, hi = (
            d["rms_after_convergence_median"],
            d["rms_after_convergence_min"],
            d["rms_after_convergence_max"],
        )
        spread = f"{med:.3g} [{lo:.3g}, {hi:.3g}] rad" if med is not None else "—"
        print(
            f"| {d['run']} | {d['converged_iteration']} "
            f"| {d['slope_after_convergence']:.2f} ({d['trials_fitted_after_convergence']}) "
            f"| {d['slope_all_full_trials']:.2f} ({d['trials_fitted_all']}) "
            f"| {d['slope_since_convergence']:.2f} | {spread} "
            f"| {d['saturated_trials_after_convergence']} of {d['trials_after_convergence']} "
            f"({d['saturated_steps_after_convergence']} steps) |"
        )
    for d in docs:
        if d["requested_peak_after_convergence_max"] is not None:
            print(
                f"\n{d['run']}: after convergence the largest requested torque is "
                f"{d['requested_peak_after_convergence_max']:.2f} × its limit"
            )
    print()
    print(
        "| run | RMS trial 0 | full trials | box → target over full trials: median [max] "
        "| saturated steps: all [first 30 trials] |"
    )
    print("|---|---|---|---|---|")
    for d in docs:
        box = (
            f"{1e3 * d['box_error_full_median']:.2f} [{1e3 * d['box_error_full_max']:.2f}] mm"
            if d["box_error_full_median"] is not None
            else "—"
        )
        print(
            f"| {d['run']} | {d['rms_trial0']:.3g} rad | {d['full_trials']} of {d['trials']} "
            f"| {box} | {d['saturated_steps']} [{d['saturated_steps_first_30']}] |"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
