"""Every departure measured against the paper's plain scheme, one at a time.

Runs the shipped sweep spec ``ablation`` (itnn_mujoco/studies/specs/ablation.toml)
for one task through the sweep engine (every case's task replaced by ``--task``;
local Ray, every core; cells already run are reused) and prints the markdown
table from the sweep's rows: converged_iteration, the final RMS and max joint
error, the median RMS of the last 15 trials, saturated steps, wall time.

    python scripts/ablation.py [--task jaco_pick_place] [--iterations 150] [--out docs/ablation.md]
"""

from __future__ import annotations

import argparse
import os
import tomllib
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import pandas as pd

from itnn_mujoco.studies.engine import DEFAULT_ROOT, run_sweep
from itnn_mujoco.studies.sweep import SPECS_DIR, expand


def spec_for(task: str, iterations: int):
    """The ablation spec with every case on ``task``, ``iterations`` trials per cell."""
    data = tomllib.loads((SPECS_DIR / "ablation.toml").read_text())
    data["name"] = f"ablation-{Path(task).stem}-i{iterations}"
    data["iterations"] = iterations
    for case in data["cases"]:
        case["task"] = task
    return expand(data, source=SPECS_DIR / "ablation.toml")


def _g(v, spec=".3g") -> str:
    return "—" if pd.isna(v) else format(v, spec)


def table_markdown(table, task: str, iterations: int) -> str:
    rows = [
        f"Ablation on `{task}`, {iterations} trials from zero weights each "
        f"(`python scripts/ablation.py --task {task} --iterations {iterations}`; the sweep "
        "spec `itnn_mujoco/studies/specs/ablation.toml`).",
        "",
        "| configuration | converged_iteration | final RMS (rad) | final max (rad) "
        "| late RMS: median of the last 15 (rad) | saturated steps | bursts | wall time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for _, r in table.iterrows():
        if r["status"] != "ok":
            rows.append(f"| {r['label']} | {r['status']}: {r['message']} | | | | | | |")
            continue
        conv = r["converged_iteration"]
        after = r["saturated_after"]
        sat = int(r["saturated_before"]) + (0 if pd.isna(after) else int(after))
        rows.append(
            f"| {r['label']} | {'never' if pd.isna(conv) else int(conv)} "
            f"| {_g(r['final_rms'])} | {_g(r['final_max'])} | {_g(r['late_rms'])} "
            f"| {sat} | {int(r['bursts'])} | {r['wall_time']:.1f} |"
        )
    return "\n".join(rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="jaco_pick_place")
    ap.add_argument("--iterations", type=int, default=150)
    ap.add_argument("--out", help="also write the table to this markdown file")
    ap.add_argument("--workers", type=int, help="parallel cells (default: every core)")
    ap.add_argument("--address", help="a Ray cluster to run on")
    ap.add_argument("--root", default=str(DEFAULT_ROOT))
    args = ap.parse_args(argv)
    spec = spec_for(args.task, args.iterations)
    table = run_sweep(
        spec, root=args.root, workers=args.workers, address=args.address, progress=False
    )
    text = table_markdown(table, args.task, args.iterations)
    print(text)
    if args.out:
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
