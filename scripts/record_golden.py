"""Record tests/data/golden_30_trials.json: 30 trials of each shipped task, both schemes.

The golden file guards refactoring: ``tests/training/test_golden.py`` re-runs the
same trials and asks for bit-identical checkpoints. Bit-identity holds for one
build of the physics and of LAPACK, so the file records the versions it was made
with (mujoco, numpy, numpy's BLAS), and the test runs only where they match.
Re-record after a change that is meant to move the figures (a new default, a
new MuJoCo), in a commit of its own:

    python scripts/record_golden.py
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.runner import RunSettings, train

OUT = Path(__file__).parents[1] / "tests" / "data" / "golden_30_trials.json"
CASES = ("jaco_pick_place/paper", "jaco_pick_place/tuned", "two_link/paper", "two_link/tuned")


def environment() -> dict[str, str]:
    """The versions bit-identity depends on."""
    import mujoco

    blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
    return {
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
        "blas": f"{blas.get('name')} {blas.get('version')}",
    }


def run(case: str) -> dict:
    """30 trials of ``case`` ("task/scheme"): its golden entry (with ITNN_KERNEL=0 set)."""
    task_name, scheme = case.split("/")
    task = load_task(task_name)
    made = {}

    def keep(report, rec, ctrl):  # the controller the run trained (after each trial)
        made["ctrl"] = ctrl

    result = train(
        task,
        task.controller.for_scheme(scheme),
        RunSettings(iterations=30, record=False, scheme=scheme),
        on_report=keep,
    )
    state = made["ctrl"].state_dict()
    entry = {
        "rms": [r.rms_joint_error for r in result.records],
        "converged_iteration": result.summary().get("converged_iteration"),
        "arrays": {
            k: hashlib.sha256(np.ascontiguousarray(v).tobytes()).hexdigest()
            for k, v in state.items()
            if isinstance(v, np.ndarray)
        },
    }
    return entry


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args(argv)
    os.environ["ITNN_KERNEL"] = "0"  # the numpy reference path (see test_golden.py)
    data = {"environment": environment(), "cases": {c: run(c) for c in CASES}}
    Path(args.out).write_text(json.dumps(data, indent=1) + "\n")
    for case, entry in data["cases"].items():
        print(case, "converged", entry["converged_iteration"], "final RMS", entry["rms"][-1])
    print("wrote", args.out, data["environment"])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
