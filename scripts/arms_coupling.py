"""The controller's coupling against the arm's, after some trials (issue 32's diagnosis).

Runs TRIALS trials of the task's NN controller through the trial loop (no run folder),
then prints the last trial's reach and error, the joint and instant of its max error,
and, at a few instants k of the horizon, the eigenvalues of G Ḡ⁻¹ (G = M⁻¹(q_d(k)) from
the exact model, Ḡ(k) what law (25) inverts at x_d(k)): the one-step loop
e ← (I − G Ḡ⁻¹) e contracts while they lie in (0, 2); near 0 the feedback is too soft
in that direction. Also whether the probe has measured instant k, and Pᵢᵢ/Gᵢᵢ of its
metric. The model is used here to diagnose, never by the controller.

``--rel-floor`` replaces the probe's conditioning clamp (``core.probe.Probe``'s
``rel_floor``, 0.05: a constructor default, not a setting) for a diagnosis; with
``--train`` the rest of the command line goes to ``itnn train`` under that clamp.

    python scripts/arms_coupling.py ur3e_loop --trials 40 --set controller.probe_scale=true
    python scripts/arms_coupling.py --rel-floor 1e-4 --train ur3e_loop --iterations 150 ...
"""

from __future__ import annotations

import argparse
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np


def _patch_rel_floor(value: float) -> None:
    import itnn_mujoco.core.probe as probe

    original = probe.Probe.__init__

    def init(self, *args, **kwargs):
        kwargs["rel_floor"] = value
        original(self, *args, **kwargs)

    probe.Probe.__init__ = init


def coupling_report(task_name: str, trials: int, sets: list[str]) -> None:
    from itnn_mujoco.controllers.nn import make_controller
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.overrides import apply_overrides
    from itnn_mujoco.testbed.task import load_task
    from itnn_mujoco.training.loop import run_trial

    task = apply_overrides(load_task(task_name), sets)
    env = make_environment(task)
    ctrl = make_controller(env, task.controller)
    arm = env.model_access()
    for i in range(trials):
        _, rec, cap = run_trial(env, ctrl, capture=(i == trials - 1))
    h = ctrl.segmenter.horizon
    print(
        f"after {trials} trials: horizon {h}, last trial reached {rec.reached}, "
        f"RMS {rec.rms_joint_error:.4g} rad, max {rec.max_joint_error:.4g} rad"
    )
    err = np.abs(cap.q_des - cap.q)
    kmax, jmax = np.unravel_index(int(err.argmax()), err.shape)
    print(
        f"max error at k = {kmax}, joint {jmax + 1}: {err.max():.4g} rad; per joint "
        f"{np.array2string(err.max(0), precision=5)}"
    )
    phi0 = ctrl.basis(np.zeros(ctrl.problem.m))
    traj = env.trajectory
    reach = max(int(rec.reached), 1)
    ks = sorted({1, *np.linspace(0, reach - 1, 6).astype(int)[1:], int(min(kmax, reach - 1))})
    print("| k | eig(G Ḡ⁻¹) min … max | probe measured k | P_ii / G_ii |")
    print("|---|---|---|---|")
    for k in ks:
        G = np.linalg.inv(arm.mass_matrix_at(traj.q[k]))
        Gbar = ctrl.modified(k, phi0).G_bar
        lam = np.linalg.eigvals(G @ np.linalg.inv(Gbar)).real
        ratio = np.diag(ctrl.P[k]) / np.diag(G) if ctrl.P is not None else np.full(len(G), np.nan)
        print(
            f"| {k} | {lam.min():.3g} … {lam.max():.3g} | {bool(ctrl.measured[k])} | "
            f"{np.array2string(ratio, precision=3)} |"
        )
    env.close()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("task", nargs="?", help="task file or shipped name")
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--set", action="append", default=[], help="task override (as itnn train)")
    ap.add_argument("--rel-floor", type=float, help="the probe's clamp, for a diagnosis")
    ap.add_argument("--train", action="store_true", help="pass the rest to `itnn train`")
    args, rest = ap.parse_known_args(argv)
    if args.rel_floor is not None:
        _patch_rel_floor(args.rel_floor)
    if args.train:
        from itnn_mujoco.cli import main as itnn

        return itnn(["train", *([args.task] if args.task else []), *rest])
    if rest or not args.task:
        ap.error("a task, and no unknown option without --train")
    coupling_report(args.task, args.trials, args.set)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
