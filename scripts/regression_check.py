"""docs/regression.md's measurement: `itnn reference` + `itnn check` on fresh runs of every
shipped task, and what the bands tolerate and catch.

    python scripts/regression_check.py [--out FOLDER] [--tasks two_link,...]

For every shipped task (the trial counts of tests/training/test_decay_references.py),
each run a fresh `itnn train` in a folder of its own (nothing shared between them):

- ``A`` and ``B``: the same command twice; ``itnn reference A -o ref.toml``,
  ``itnn check B ref.toml`` (must pass);
- ``kernel0``: ``ITNN_KERNEL=0``, the numpy reference path instead of the compiled
  kernel: the same arithmetic in another order, round-off per step that the
  learning amplifies, as another BLAS or CPU does (must pass);
- ``threads1``: ``OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1`` (must pass);
- ``lambda+1%``: ``--set controller.Lambda=10.1`` (every shipped task's Λ is 10 1/s):
  a 1 % change of a setting moves every trial of the learning, as a physics change
  of that order (another MuJoCo version) does (must pass);
- ``worse``: ``--set controller.Lambda=3.0`` (Λ = 3 1/s instead of the task's;
  slower learning: must fail, naming the figure, band and trial).

Prints a Markdown table: task, run, exit code of `itnn check`, its first line
outside a band (or "passed"), and the largest relative difference of the run's RMS
curve from the reference's. Run again with the same ``--out``, finished runs are reused.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
ITNN = str(Path(sys.executable).with_name("itnn"))
TRIALS = {
    "two_link": 30,
    "three_dof": 30,
    "light_arm": 30,
    "jaco_pick_place": 10,
    "panda_pick_place": 10,
}
RUNS = {
    "B": ({}, []),
    "kernel0": ({"ITNN_KERNEL": "0"}, []),
    "threads1": ({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}, []),
    "lambda+1%": ({}, ["--set", "controller.Lambda=10.1"]),
    "worse": ({}, ["--set", "controller.Lambda=3.0"]),
}


def _train(task: str, folder: Path, env: dict, extra: list[str]) -> Path:
    if (folder / "run" / "summary.json").is_file():  # a finished run of an earlier call
        return folder / "run"
    argv = [ITNN, "train", task, "--iterations", str(TRIALS[task]), "--no-record", "--quiet"]
    argv += ["--runs", str(folder), "--name", "run", *extra]
    subprocess.run(argv, env=dict(os.environ, **env), check=True, capture_output=True)
    return folder / "run"


def _max_rel(a: Path, b: Path) -> float:
    def rms(run: Path) -> list[float]:
        doc = json.loads((run / "summary.json").read_text())
        return [r["rms_joint_error"] for r in doc["records"]]

    return max(abs(y - x) / x for x, y in zip(rms(a), rms(b), strict=False))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="folder for the runs (default: a temporary one)")
    ap.add_argument("--tasks", default=",".join(TRIALS))
    args = ap.parse_args(argv)
    out = Path(args.out or tempfile.mkdtemp(prefix="itnn-regression-"))
    print(f"runs in {out}; load {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    print(
        "| task | trials | run | RMS curve: max relative difference from A "
        "| `itnn check` exit | verdict |"
    )
    print("|---|---|---|---|---|---|")
    t0 = time.perf_counter()
    for task in args.tasks.split(","):
        ref_run = _train(task, out / task / "A", {}, [])
        ref = out / task / "ref.toml"
        subprocess.run([ITNN, "reference", str(ref_run), "-o", str(ref)], check=True)
        for name, (env, extra) in RUNS.items():
            run = _train(task, out / task / name, env, extra)
            png = out / task / f"{name}.png"
            done = subprocess.run(
                [ITNN, "check", str(run), str(ref), "--plot", str(png)],
                capture_output=True,
                text=True,
            )
            lines = done.stdout.splitlines()
            outside = [ln.strip() for ln in lines if ln.strip().startswith("outside:")]
            verdict = outside[0] if outside else "passed"
            if done.returncode not in (0, 1):
                verdict = done.stderr.strip().splitlines()[-1]
            rel = _max_rel(ref_run, run)
            row = (
                f"| {task} | {TRIALS[task]} | {name} | {rel:.1e} | {done.returncode} | {verdict} |"
            )
            print(row, flush=True)
    print(f"\n{time.perf_counter() - t0:.0f} s; load {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
