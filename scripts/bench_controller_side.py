"""The controller alone, this tree against the compiled kernel of another commit, side by side.

    python scripts/bench_controller_side.py [--rev main] [--repeat 15] [--task NAME ...]

For each task (default: the Jaco and the Panda pick-and-place) the controller
is trained for ``--warmup`` trials, a frozen trial is captured, and then the
act + observe_act calls of bench_trial's "controller alone" run on its
states, alternating: "old" — the kernel of ``--rev`` (extracted with
``git archive`` into a temporary directory, imported under another name)
called through numba's dispatcher, as the controller called it before
``kernel.bound``; "new" — this tree's controller as it is. Both read and
write the same controller's arrays; the controls, diagnostics and p of every
step are compared bit for bit after each pair of runs. Best of ``--repeat``
process CPU times, with the machine's load printed.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial
from itnn_mujoco.training.runner import make_controller

ROOT = Path(__file__).resolve().parent.parent


def old_kernel(rev: str, into: Path):
    """The kernel package of commit ``rev`` imported as ``oldkernel`` (from ``into``)."""
    tar = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "itnn_mujoco/core/kernel"],
        capture_output=True,
        check=False,
    )
    if tar.returncode:
        print(
            f"--rev {rev!r}: git archive failed: expected a commit of this repository",
            file=sys.stderr,
        )
        raise SystemExit(2)
    subprocess.run(["tar", "-x", "-C", str(into)], input=tar.stdout, check=True)
    pkg = into / "oldkernel"
    (into / "itnn_mujoco/core/kernel").rename(pkg)
    for f in pkg.glob("*.py"):
        f.write_text(re.sub(r"itnn_mujoco\.core\.kernel", "oldkernel", f.read_text()))
    sys.path.insert(0, str(into))
    return importlib.import_module("oldkernel")


def bench(name: str, old, *, warmup: int, repeat: int) -> tuple[float, float, int, int]:
    """Best (old, new) CPU seconds per step of the controller alone, steps, n."""
    task = load_task(name)
    env = make_environment(task)
    ctrl = make_controller(env, task.controller.for_scheme("tuned"))
    if not ctrl.uses_kernel:
        raise SystemExit(f"{name}: the controller does not use the compiled kernel")
    for _ in range(warmup):
        run_trial(env, ctrl)
    report, rec, cap = run_trial(env, ctrl, learn=False, capture=True)
    N, x, torques = rec.reached, report.x, cap.torque

    def run(use_old: bool) -> tuple[float, tuple]:
        ctrl.start_trial()
        if use_old:  # the old kernel, through numba's dispatcher
            ctrl._kact, ctrl._kobserve_act = old.control_step, old.observe_act
        t = time.process_time()
        ctrl.act(0, x[0])
        for k in range(N):
            ctrl.observe_act(k, torques[k], x[k + 1], act_next=k + 1 < N)
        el = time.process_time() - t
        tr = ctrl._trial
        out = (tr.u.copy(), tr.diag.copy(), tr.p.copy())
        ctrl.end_trial(learn=False)
        return el, out

    run(True)
    run(False)  # compiled / loaded from the cache before timing
    best_old = best_new = float("inf")
    for _ in range(repeat):
        el, out_old = run(True)
        best_old = min(best_old, el)
        el, out_new = run(False)
        best_new = min(best_new, el)
        for a, b in zip(out_old, out_new, strict=True):
            if not np.array_equal(a, b, equal_nan=True):
                print(f"{name}: the two kernels' results differ", file=sys.stderr)
                raise SystemExit(1)
    return best_old / N, best_new / N, N, ctrl.problem.n


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rev", default="main", help="the commit whose kernel is 'old'")
    ap.add_argument("--task", action="append", default=None)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-side-") as tmp:
        old = old_kernel(args.rev, Path(tmp))
        print(
            f"machine: {platform.machine()}, {os.cpu_count()} cores; "
            f"load (1 min) {os.getloadavg()[0]:.2f} at the start"
        )
        for name in args.task or ["jaco_pick_place", "panda_pick_place"]:
            t_old, t_new, N, n = bench(name, old, warmup=args.warmup, repeat=args.repeat)
            print(
                f"{name}: n = {n}, {N} steps, controller alone, best of {args.repeat} CPU: "
                f"{args.rev} {t_old * 1e6:.2f} µs/step, this tree {t_new * 1e6:.2f} µs/step "
                "(u, diag, p bit-identical)"
            )
        print(f"load (1 min) {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
