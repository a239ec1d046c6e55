"""Every departure measured against the paper's plain scheme, one at a time.

Trains a task from zero weights under each configuration and prints a
markdown table: converged_iteration, the final RMS and max joint error, the
median RMS of the last 15 trials, saturated steps, wall time.

    python scripts/ablation.py [--task jaco_pick_place] [--iterations 150] [--out docs/ablation.md]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")


from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.figures import late_error
from itnn_mujoco.training.runner import RunSettings, train


def configs(base):
    """(label, configuration) pairs: the plain scheme, each departure alone, tuned ± alignment."""
    paper = base.for_scheme("paper")
    tuned = base.for_scheme("tuned")
    return [
        ("paper (plain scheme)", paper),
        ("paper + init = neighbour", paper.replace(init="neighbour")),
        ("paper + window = 2", paper.replace(window=2)),
        (
            "paper + position learning (β 0.5, ℓ 0.05)",
            paper.replace(position_learning=0.5, position_leakage=0.05),
        ),
        ("paper + svd_alignment", paper.replace(svd_alignment=True)),
        ("paper + init + window", paper.replace(init="neighbour", window=2)),
        ("tuned (default)", tuned),
        ("tuned + svd_alignment", tuned.replace(svd_alignment=True)),
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="jaco_pick_place")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--out", help="also write the table to this markdown file")
    args = ap.parse_args(argv)
    task = load_task(args.task)
    env = make_environment(task)
    rows = [
        f"Ablation on `{task.name}`, {args.iterations} trials from zero weights each "
        f"(`python scripts/ablation.py --task {args.task} --iterations {args.iterations}`).",
        "",
        "| configuration | converged_iteration | final RMS (rad) | final max (rad) "
        "| RMS last 15: median (rad) | saturated steps | wall time (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, cfg in configs(task.controller):
        t0 = time.perf_counter()
        res = train(
            task,
            cfg,
            RunSettings(iterations=args.iterations, record=False, final_eval=False),
            env=env,
        )
        wall = time.perf_counter() - t0
        last = res.records[-1]
        late = late_error(res.records).median
        conv = res.converged_iteration
        row = (
            f"| {label} | {conv if conv is not None else 'never'} "
            f"| {last.rms_joint_error:.3g}{'' if last.full else ' (not full)'} "
            f"| {last.max_joint_error:.3g} | {late if late is not None else float('nan'):.3g} "
            f"| {int(sum(r.saturated for r in res.records))} | {wall:.1f} |"
        )
        rows.append(row)
        print(row, flush=True)
    text = "\n".join(rows) + "\n"
    print()
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
