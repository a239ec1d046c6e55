"""Issue 32's diagnosis table: the widened suite's new arms under the shipped defaults.

Two parts, both printed as markdown:

1. **From the model** (no run needed), per task, along the planned motion q_d(k):
   σ_max(M⁻¹) (MuJoCo's mass matrix, armature included); the acceleration
   authority A = max_k max_j Σ_i |M⁻¹(k)_ji| ū_i (rad/s², the largest joint
   acceleration the motors can command, worst signs); the two thresholds the
   tuned scheme's first visits assume (core/probe.py): the prior P₀ keeps the
   first steps a contraction only while A < 2 e_Ω/τ (400 rad/s² at Ω = 0.2 rad,
   τ = 10 ms), and the probe's dither a·ū alone moves a joint by ½ τ² a A in one
   step, which leaves Ω when that exceeds Ω.
2. **From run folders** written by ``itnn train --runs DIR --name TASK-LABEL``
   (labels ``tuned``, ``paper``, ``ct``): converged trial, late RMS (median RMS joint
   error of the last 15 trials, over the samples they reached), the horizon the last
   trial reached, saturated steps (all trials; after convergence), the first four
   trials' RMS and how many samples the horizon gained per trial.

    python scripts/arms_never_seen.py --runs /tmp/arms/runs ur5e_loop ur3e_loop ...
"""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task


def model_figures(name: str) -> dict[str, float]:
    task = load_task(name)
    env = make_environment(task)
    traj, arm = env.trajectory, env.model_access()
    env.reset()
    ubar = np.asarray(env.torque_limits, float)
    smax, auth = 0.0, 0.0
    for k in range(0, traj.N + 1, 2):
        Minv = np.linalg.inv(arm.mass_matrix_at(traj.q[k]))
        smax = max(smax, float(np.linalg.svd(Minv, compute_uv=False)[0]))
        auth = max(auth, float(np.max(np.abs(Minv) @ ubar)))
    cfg = task.controller
    env.close()
    e_omega = cfg.segments.omega
    return {
        "sigma_max": smax,
        "authority": auth,
        "prior_bound": 2 * e_omega / task.tau,
        "probe_step": 0.5 * task.tau**2 * cfg.probe * auth,
        "omega": e_omega,
        "samples": traj.N + 1,
    }


def run_figures(folder: Path) -> dict | None:
    if not (folder / "summary.json").is_file():
        return None
    s = json.loads((folder / "summary.json").read_text())
    with open(folder / "trials.csv") as fh:
        rows = list(csv.DictReader(fh))
    rms = np.array([float(r["rms_joint_error"]) for r in rows])
    reached = np.array([int(r["reached"]) for r in rows])
    sat = np.array([int(r["saturated"]) for r in rows])
    conv = s.get("converged_iteration")
    after = int(sat[conv + 1 :].sum()) if conv is not None else None
    late = float(np.median(rms[-15:]))
    best = np.maximum.accumulate(reached)
    return {
        "converged": conv,
        "late_rms": late,
        "reached_last": int(reached[-1]),
        "saturated": int(sat.sum()),
        "saturated_after": after,
        "first4": rms[:4],
        "growth": float((best[-1] - best[0]) / max(len(best) - 1, 1)),
        "trials": len(rows),
        "bursts": len(s.get("bursts") or []),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task", nargs="+", help="shipped task names")
    ap.add_argument("--runs", type=Path, help="folder of TASK-LABEL run folders")
    ap.add_argument("--labels", nargs="+", default=["tuned", "paper", "ct"], help="run labels")
    args = ap.parse_args(argv)
    print(
        "| task | samples | σ_max(M⁻¹) | authority A (rad/s²) | A / prior's bound | "
        "probe step ½τ²aA (rad) vs Ω |"
    )
    print("|---|---|---|---|---|---|")
    for name in args.task:
        f = model_figures(name)
        print(
            f"| {name} | {f['samples']} | {f['sigma_max']:.3g} | {f['authority']:.3g} | "
            f"{f['authority'] / f['prior_bound']:.3g}× | {f['probe_step']:.3g} vs "
            f"{f['omega']:g} |"
        )
    if args.runs is None:
        return 0
    print()
    print(
        "| task | scheme | trials | converged | late RMS (µrad) | last trial reached | "
        "saturated (after conv.) | bursts | RMS trials 0–3 (rad) | horizon gain / trial |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name in args.task:
        for label in args.labels:
            r = run_figures(args.runs / f"{name}-{label}")
            if r is None:
                continue
            conv = "never" if r["converged"] is None else str(r["converged"])
            after = "—" if r["saturated_after"] is None else str(r["saturated_after"])
            first = " ".join(f"{v:.3g}" for v in r["first4"])
            print(
                f"| {name} | {label} | {r['trials']} | {conv} | {r['late_rms'] * 1e6:.4g} | "
                f"{r['reached_last']} | {r['saturated']} ({after}) | {r['bursts']} | {first} | "
                f"{r['growth']:.3g} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
