"""How much of its own last sample each instant's network has learned (the learning's speed).

After every trial's update, for instants spread over the part reached, compares the
updated network's prediction at the trial's own sample, f̂ + Ĝu (and the modified
f̄ + Ḡu that law (25) inverts), with the measured a = (z(k+1) − z(k))/τ. Least
squares with a constant basis and no forgetting averages every earlier trial's
sample of instant k, while the state at k, and with it f, moves from trial to trial:
the residual then stays near |a| and the error decays by ≈ 1/i per trial.

    python scripts/learning_speed.py --task panda_pick_place --iterations 25
    python scripts/learning_speed.py --task panda_pick_place --set controller.error_weighting=true
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.core.network import coupling, drift
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.overrides import apply_overrides
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="jaco_pick_place")
    ap.add_argument("--iterations", type=int, default=25)
    ap.add_argument("--set", action="append", default=[], help="an override (task syntax)")
    args = ap.parse_args(argv)
    task = apply_overrides(load_task(args.task), args.set)
    env = make_environment(task)
    ctrl = make_controller(env, task.controller)
    prob = ctrl.problem
    print(
        "| trial | reached | max error (rad) | median ‖f̂ + Ĝu − a‖ | median ‖f̄ + Ḡu − a‖ "
        "| median ‖a‖ |"
    )
    print("|---|---|---|---|---|---|")
    for i in range(args.iterations):
        rep, _, _ = run_trial(env, ctrl)
        K = rep.reached
        if K == 0:
            continue
        a = np.diff(rep.x @ prob.C.T, axis=0) / prob.tau  # (K, n)
        ls, mod, size = [], [], []
        for k in np.unique(np.linspace(0, K - 1, 40).astype(int)):
            phi = ctrl.basis((rep.x[k] - prob.x_d[k]) * ctrl._inv_scale)
            W = ctrl.networks.W[k]
            m = ctrl.modified(k, phi)
            u = rep.u[k]
            ls.append(np.linalg.norm(drift(W, phi) + coupling(W, phi) @ u - a[k]))
            mod.append(np.linalg.norm(m.f_bar + m.G_bar @ u - a[k]))
            size.append(np.linalg.norm(a[k]))
        print(
            f"| {i} | {K} | {rep.error[1:].max():.3g} | {np.median(ls):.3g} | "
            f"{np.median(mod):.3g} | {np.median(size):.3g} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
