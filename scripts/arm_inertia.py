"""M⁻¹ along the motion of each task: how much a joint-torque change moves the arm.

For every instant k of a task's planned trajectory with q̇_d(k) ≠ 0, the
quadratic form v̂ᵀ M(q_d(k))⁻¹ v̂ along the motion's direction v̂ = q̇_d / |q̇_d|
(kg⁻¹·m⁻², armature included), and the extreme singular values of M⁻¹. The
iterative NN controller learns G ≈ τ·M⁻¹·(…): its γ and T must match the size
of this figure, which differs by orders of magnitude from arm to arm. The last
column compares M⁻¹(k) with its mean over the motion M̄⁻¹ (the eigenvalues of
M̄^-½ M⁻¹(k) M̄^-½): how far the coupling goes below and above what a run-wide
estimate measures (``controller.probe_run_floor``).

The column "trial-0 loop gain" is the largest eigenvalue, over the motion, of
G P₀⁻¹/g₀ with G = M⁻¹: the one-step loop e ← (I − G Ḡ⁻¹) e that law (25)
closes at an instant whose network holds no data (Ḡ = g₀P₀, the task's prior
coupling and floor level at x = x_d, read from the controller the task
builds). Above 2 the first trial's loop is unstable and its requests jump
between the torque limits (docs/algorithm.md §9, "Trial 0 on a light arm").

    python scripts/arm_inertia.py [TASK ...]      (default: every shipped task)
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task, shipped_tasks


def along_motion(task) -> dict[str, float]:
    env = make_environment(task)
    traj = env.trajectory
    env.reset()
    arm = env.model_access()
    quad, smin, smax, Minvs = [], [], [], []
    for k in range(0, traj.N + 1, 2):
        Minv = np.linalg.inv(arm.mass_matrix_at(traj.q[k]))
        Minvs.append(Minv)
        s = np.linalg.svd(Minv, compute_uv=False)
        smin.append(s[-1])
        smax.append(s[0])
        v = traj.qd[k]
        if np.linalg.norm(v) > 1e-6:
            v = v / np.linalg.norm(v)
            quad.append(float(v @ Minv @ v))
    # M⁻¹(k) against the motion's mean M̄⁻¹ (what the probe's run-wide estimate measures):
    # the eigenvalues of M̄^{-½} M⁻¹(k) M̄^{-½}; probe_run_floor = c lifts every window to
    # ≥ c M̄⁻¹, so this minimum is how far below the mean the true coupling goes
    Minvs = np.array(Minvs)
    # the first trial's one-step loop gain: eigenvalues of M⁻¹ (g₀P₀)⁻¹ (P₀ SPD: real)
    ctrl = make_controller(env, task.controller)
    gain = np.nan
    if ctrl.probing:
        m = ctrl.problem.m
        Gbar = ctrl.floor_level(ctrl.basis(np.zeros(m))) * ctrl.stage("probe").P0
        gain = float(np.max(np.linalg.eigvals(Minvs @ np.linalg.inv(Gbar)).real))
    Li = np.linalg.inv(np.linalg.cholesky(Minvs.mean(axis=0)))
    rel = np.linalg.eigvalsh(Li @ Minvs @ Li.T)
    return {
        "rel_min": float(rel[:, 0].min()),
        "rel_max": float(rel[:, -1].max()),
        "along_median": float(np.median(quad)),
        "along_max": float(np.max(quad)),
        "sigma_min": float(np.min(smin)),
        "sigma_max": float(np.max(smax)),
        "loop_gain": gain,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task", nargs="*", help="task files or shipped names (default: all shipped)")
    names = ap.parse_args(argv).task or list(shipped_tasks())
    rows = {n: along_motion(load_task(n)) for n in names}
    ref = rows.get("jaco_pick_place", {}).get("along_median")
    print(
        "| task | v̂ᵀM⁻¹v̂ median | max | σ(M⁻¹) min … max | median / Jaco's "
        "| λ(M̄^-½ M⁻¹ M̄^-½) min … max | trial-0 loop gain |"
    )
    print("|---|---|---|---|---|---|---|")
    for n, r in rows.items():
        ratio = f"{r['along_median'] / ref:.0f}×" if ref else "—"
        print(
            f"| {n} | {r['along_median']:.3g} | {r['along_max']:.3g} | "
            f"{r['sigma_min']:.3g} … {r['sigma_max']:.3g} | {ratio} | "
            f"{r['rel_min']:.2f} … {r['rel_max']:.2f} | {r['loop_gain']:.3g} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
