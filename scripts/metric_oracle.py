"""What an exact floor metric buys: the floor taken in the true M⁻¹'s metric (a diagnostic).

The floor of the tuned scheme is Ḡ ≥ ϑcγ‖φ‖ I: one scale for every direction
and instant, set by γ. The probe (``controller.probe``) measures a metric
P(k) ≈ G(k) from the run's data instead. This script replaces P(k) by the
exact M(q_d(k))⁻¹ from MuJoCo (armature included) — knowledge the controller
does not have — to bound what a perfect measurement would give:

    python scripts/metric_oracle.py --case jaco_pick_place --iterations 40
    python scripts/metric_oracle.py --case light_arm --case panda_pick_place --theta 1
    python scripts/metric_oracle.py --case light_arm --diagonal-scale 380   (S·diag(1/ū))

It prints converged_iteration, late RMS and saturated steps per case.
"""

from __future__ import annotations

import argparse
import os
import tempfile

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.core import controller as core_controller
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.overrides import apply_overrides
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.figures import late_error
from itnn_mujoco.training.runner import RunSettings, train


def inverse_inertia(env) -> np.ndarray:
    """M(q_d(k))⁻¹ of the arm's joints at every sample, (N+1, n, n)."""
    env.reset()
    arm = env.model_access()
    return np.array([np.linalg.inv(arm.mass_matrix_at(q)) for q in env.trajectory.q])


def run_case(
    name: str, iterations: int, theta: float, extra: list[str], diagonal: float | None = None
) -> dict:
    # the exact metric instead of the probe's (the probe off: no excitation, no estimate)
    overrides = [f"controller.floor={theta}", "controller.probe=0", *extra]
    task = apply_overrides(load_task(name), overrides)
    env = make_environment(task)
    P = inverse_inertia(env)
    if diagonal is not None:  # S · diag(1/ū): one scale, the torque limits' directions
        P = np.broadcast_to(np.diag(diagonal / np.asarray(env.torque_limits)), P.shape)
    chol = np.linalg.cholesky(P)
    original = core_controller.IterativeNNController.__init__

    def with_exact_metric(self, *args, **kwargs):
        original(self, *args, **kwargs)
        self.rule.metric = chol[: self.problem.N]  # the floor's metric: exact M⁻¹

    core_controller.IterativeNNController.__init__ = with_exact_metric
    try:
        with tempfile.TemporaryDirectory() as tmp:
            res = train(
                task,
                task.controller,
                RunSettings(iterations=iterations, record=False, plot=False),
                env=env,
                run_dir=tmp,
            )
    finally:
        core_controller.IterativeNNController.__init__ = original
    recs = res.records
    return dict(
        case=name,
        converged=res.converged_iteration,
        late=late_error(recs).median,
        sat=sum(r.saturated for r in recs),
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", help="task (default: every shipped arm)")
    ap.add_argument("--iterations", type=int, default=40)
    ap.add_argument("--theta", type=float, default=1.0, help="ϑ: Ḡ ≥ ϑ M⁻¹ (default 1)")
    ap.add_argument("--set", action="append", default=[], help="override for every case")
    ap.add_argument(
        "--diagonal-scale",
        type=float,
        help="instead of M⁻¹, the metric S·diag(1/ū) (ū the torque limits): one scale S",
    )
    args = ap.parse_args(argv)
    cases = args.case or [
        "jaco_pick_place",
        "two_link",
        "three_dof",
        "light_arm",
        "panda_pick_place",
    ]
    print("| case | converged | late RMS (rad) | saturated steps |")
    print("|---|---|---|---|")
    for name in cases:
        r = run_case(name, args.iterations, args.theta, args.set, args.diagonal_scale)
        late = "—" if r["late"] is None else f"{r['late']:.3g}"
        print(f"| {r['case']} | {r['converged']} | {late} | {r['sat']} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
