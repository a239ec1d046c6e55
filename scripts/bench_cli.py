"""How fast the ``itnn`` command answers when it has nothing to compute.

    python scripts/bench_cli.py [--repeat N] [--target 0.5]

Runs, each N times in a fresh Python process (a subprocess, as a user's shell
would), ``itnn --help``, ``itnn train --help`` and an argument error
(``itnn train --iterations 0``), and prints the best and the median wall time of
each against the target (0.5 s: the command must not import MuJoCo, Ray or
Rerun before argparse has answered). The interpreter's own start-up
(``python -c pass``) is printed beside them. The commands take turns, so a
busy moment of a shared machine does not fall on one of them only. Exit status 1 if a best time is
over the target.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import subprocess
import sys
import time

CASES = (
    ("python -c pass", ["-c", "pass"], 0),
    ("itnn --help", ["-m", "itnn_mujoco.cli", "--help"], 0),
    ("itnn train --help", ["-m", "itnn_mujoco.cli", "train", "--help"], 0),
    ("itnn train --iterations 0", ["-m", "itnn_mujoco.cli", "train", "--iterations", "0"], 2),
)


def wall(argv: list[str], code: int) -> float:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, *argv], capture_output=True, env=env)
    dt = time.perf_counter() - t0
    if proc.returncode != code:
        raise SystemExit(f"{argv}: exit {proc.returncode}, expected {code}: {proc.stderr[-500:]}")
    return dt


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7, help="runs per command (default 7)")
    ap.add_argument("--target", type=float, default=0.5, help="seconds (default 0.5)")
    args = ap.parse_args(argv)
    if args.repeat < 1:
        ap.error(f"--repeat {args.repeat}: expected an integer ≥ 1")
    print(
        f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}; "
        f"best and median of {args.repeat} runs, wall time in a new process"
    )
    width = max(len(name) for name, _, _ in CASES)
    over = False
    runs: dict[str, list[float]] = {name: [] for name, _, _ in CASES}
    for _ in range(args.repeat):  # round robin: a busy moment of the machine hits every case
        for name, cmd, code in CASES:
            runs[name].append(wall(cmd, code))
    for name, _, _ in CASES:
        times = runs[name]
        best, median = min(times), statistics.median(times)
        verdict = ""
        if name.startswith("itnn"):
            ok = best <= args.target
            over |= not ok
            verdict = f"  {'≤' if ok else '>'} {args.target:g} s target"
        print(f"  {name:<{width}}  best {best:.3f} s  median {median:.3f} s{verdict}")
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
