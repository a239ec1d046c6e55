"""What the Rerun recording costs, next to the trial it records (real Jaco trials).

    python scripts/bench_recording.py [--task jaco_pick_place] [--trials 16] [--out /tmp/bench]
                                      [--segmented]

Trains ``--trials`` real trials of the task through the runner's own parts
(:func:`~itnn_mujoco.training.runner.run_trial`, the recording of
:func:`~itnn_mujoco.training.recording.open_run_recording`) and times, side by
side for each trial, the trial itself and its logging:

- a trial logged in full (``capture``: every step's joints, torques, modification,
  learning, 3D poses) plus its heat-map rows, per-iteration scalars and the
  commit that publishes ``recording.rrd``;
- a trial not logged in full: the heat-map rows, the scalars, the metrics.

Trials alternate between the two kinds, so both ratios see the same machine
load. Segmentation is off unless ``--segmented``: every trial then runs all N
steps, the most there is to log (a segmented run's early trials are short).
Prints medians and the ratio logging / trial, in wall time and in this
process's CPU time (rerun's writer threads included; steadier than wall time
on a loaded machine). Target: ≤ 15 % for a trial logged in full.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import time
from pathlib import Path

import numpy as np

from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.recording import open_run_recording
from itnn_mujoco.training.runner import make_controller, run_trial


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default="jaco_pick_place")
    ap.add_argument("--trials", type=int, default=16)
    ap.add_argument("--segmented", action="store_true", help="keep segmented training on")
    ap.add_argument("--out", type=Path, default=Path("/tmp/itnn_bench_recording"))
    args = ap.parse_args()
    task = load_task(args.task)
    cfg = task.controller.for_scheme("tuned")
    if not args.segmented:
        cfg = dataclasses.replace(cfg, segments=dataclasses.replace(cfg.segments, enabled=False))
    env = make_environment(task)
    ctrl = make_controller(env, cfg)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "recording.rrd"
    t0 = time.perf_counter()
    run = open_run_recording(
        path, env=env, task=task, threshold=cfg.threshold, iterations=args.trials
    )
    t_open = time.perf_counter() - t0
    full: dict[str, list[float]] = {"trial": [], "log": [], "trial_cpu": [], "log_cpu": []}
    light: dict[str, list[float]] = {"trial": [], "log": [], "trial_cpu": [], "log_cpu": []}
    try:
        for i in range(args.trials):
            logged = i % 2 == 0
            t1, c1 = time.perf_counter(), time.process_time()
            report, rec, cap = run_trial(env, ctrl, capture=logged)
            t2, c2 = time.perf_counter(), time.process_time()
            run.log_trial_result(rec, report, cap)
            t3, c3 = time.perf_counter(), time.process_time()
            kind = full if logged else light
            kind["trial"].append(t2 - t1)
            kind["log"].append(t3 - t2)
            kind["trial_cpu"].append(c2 - c1)  # this process's CPU time, its threads too
            kind["log_cpu"].append(c3 - c2)
    finally:
        t4 = time.perf_counter()
        run.close()
        t_close = time.perf_counter() - t4

    def ms(a: list[float]) -> str:
        a = 1e3 * np.asarray(a[1:] if len(a) > 2 else a)  # the first trial warms caches
        return f"{np.median(a):7.1f} ms (min {a.min():.1f}, max {a.max():.1f})"

    def ratio(kind: dict, cpu: str = "") -> float:
        t, lg = (
            np.asarray(kind[k + cpu][1:] if len(kind[k]) > 2 else kind[k + cpu])
            for k in ("trial", "log")
        )
        return float(np.median(lg / t))

    N = env.trajectory.N
    load = f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores"
    print(f"task {task.name}: N = {N}, n = {env.n}, {env.model.nbody} bodies, {args.trials} trials")
    print(load)
    print(f"open + scene:                  {1e3 * t_open:.0f} ms")
    print(f"trial with capture:            {ms(full['trial'])}")
    print(f"  its full log + heat map:     {ms(full['log'])}   ratio {100 * ratio(full):.1f} %")
    print(f"    in CPU time of the process:   ratio {100 * ratio(full, '_cpu'):.1f} %")
    print(f"trial without capture:         {ms(light['trial'])}")
    print(f"  its heat map + scalars:      {ms(light['log'])}   ratio {100 * ratio(light):.1f} %")
    print(f"    in CPU time of the process:   ratio {100 * ratio(light, '_cpu'):.1f} %")
    size = path.stat().st_size / 1e6
    print(f"close:                         {1e3 * t_close:.0f} ms ({size:.1f} MB)")


if __name__ == "__main__":
    main()
