"""A full training trial against raw ``mj_step`` of the same trial, side by side.

Target (issue "Training runs"): a full Jaco trial — controller, environment
and logging included — costs at most 2× the raw ``mj_step`` time of the
same trial. The controller is first trained for ``--warmup`` trials (so the
trial runs the whole horizon), then, interleaved ``--repeat`` times
(machine-load drifts hit all alike), best of each:

* raw       — the trial's applied torques and finger targets written into
              ``d.ctrl`` by hand, ``mujoco.mj_step(m, d, τ/h)``: the floor;
* frozen    — :func:`loop.run_trial` with ``learn=False``: law (25) with the
              modification at every step, the environment's fast path, metrics;
* learning  — the same plus the batched update (6)–(10) at the end;
* recorded  — the same plus a full Rerun log of the trial (every step, meshes'
              poses, joints, torques, modification diagnostics), as
              ``itnn train`` does for the first, last and every m-th trial;
              each repeat is logged as a new iteration (new entities, as in
              a run), committed (``recording.rrd`` published) before the clock stops.

* physics   — the MuJoCo step calls inside the frozen trial alone (the time
              spent in ``mj_step``, ``mj_step1`` and ``mj_step2`` as the
              environment calls them, summed): against raw, what the same
              physics costs between the controller's calls; the frozen
              trial's remainder is the controller and the loop around them.

Each is timed on the wall clock and on the process's CPU time (all its
threads): on a shared machine other jobs inflate the first by preempting the
process, hardly the second. Also the numpy reference path's learning trial
(``learning_numpy``, ``ITNN_KERNEL=0``) side by side, and the compiled kernel's
(``core/kernel/``) first-run compile time: a
fresh process with an empty ``NUMBA_CACHE_DIR`` builds a controller and runs
one step (import and compilation), then a second process the same from the
cache it left.

    python scripts/bench_trial.py [--task jaco_pick_place] [--repeat 5] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np

from itnn_mujoco.core.controller import IterativeNNController
from itnn_mujoco.testbed import environment as _environment
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial
from itnn_mujoco.training.recording import open_run_recording
from itnn_mujoco.training.runner import make_controller

_FIRST_STEP = """
import time
t = time.perf_counter()
import numpy as np
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
q = np.zeros((11, 6))
prob = TrackingProblem.for_robot(q, q, 0.01, np.full(6, 10.0), u_max=np.ones(6))
ctrl = IterativeNNController(prob, ControllerConfig(), kernel=True)
ctrl.start_trial()
u = ctrl.act(0, np.zeros(12))
ctrl.observe_act(0, u, np.zeros(12))
print(time.perf_counter() - t)
"""


def _clock() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def _since(t: tuple[float, float]) -> tuple[float, float]:
    """(wall, CPU) seconds since ``t``: CPU time is this process's own work (all its
    threads), what a shared machine's other jobs cannot inflate by preempting it."""
    return time.perf_counter() - t[0], time.process_time() - t[1]


def compile_times() -> tuple[float, float]:
    """Seconds to import, compile and run one step: empty cache, then from the cache."""
    with tempfile.TemporaryDirectory(prefix="bench-numba-") as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, ITNN_KERNEL="1")
        run = [sys.executable, "-c", _FIRST_STEP]
        cold = float(subprocess.run(run, env=env, check=True, capture_output=True).stdout)
        warm = float(subprocess.run(run, env=env, check=True, capture_output=True).stdout)
    return cold, warm


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--task", default=None, help="task file or shipped name (default: Jaco)")
    ap.add_argument("--warmup", type=int, default=20, help="training trials before timing")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time runs")
    args = ap.parse_args(argv)

    task = load_task(args.task)
    cfg = task.controller.for_scheme("tuned")
    env = make_environment(task)
    ctrl = make_controller(env, cfg)
    for _ in range(args.warmup):
        run_trial(env, ctrl)
    report, rec, cap = run_trial(env, ctrl, learn=False, capture=True)
    if not rec.full:
        raise SystemExit(f"warm-up did not reach the full horizon (reached {rec.reached})")
    N, nsub = env.trajectory.N, task.substeps
    torques = cap.torque
    state = ctrl.state_dict()
    frozen_state = {k: np.copy(v) for k, v in state.items()}

    index, fingers = env.index, env.task.finger_targets
    m, d = env.model, env.data

    def raw() -> tuple[float, float]:
        env.reset_physics()  # as env.replay_raw, timed on both clocks
        t = _clock()
        for k in range(len(torques)):
            d.ctrl[index.actuator_ids] = torques[k]
            if fingers is not None:
                d.ctrl[index.finger_actuator_ids] = fingers[k]
            mujoco.mj_step(m, d, nsub)
        return _since(t)

    def frozen() -> tuple[float, float]:
        t = _clock()
        run_trial(env, ctrl, learn=False)
        return _since(t)

    def learning() -> tuple[float, float]:
        ctrl.load_state_dict(frozen_state)
        t = _clock()
        run_trial(env, ctrl)
        return _since(t)

    tmp = Path(tempfile.mkdtemp(prefix="bench-trial-"))
    recorder = open_run_recording(
        tmp / "recording.rrd", env=env, task=task, threshold=cfg.threshold
    )

    logged = iter(range(args.warmup, 10**9))

    def recorded() -> tuple[float, float]:
        ctrl.load_state_dict(frozen_state)
        t = _clock()
        rep, r, c = run_trial(env, ctrl, capture=True)
        # each repeat logged as a new iteration, as in a run (its own it<i> entities)
        recorder.log_trial_result(dataclasses.replace(r, iteration=next(logged)), rep, c)
        return _since(t)

    # the controller alone: act + observe on the recorded states, no physics
    x = report.x

    def controller_only() -> tuple[float, float]:
        ctrl.start_trial()
        t = _clock()
        ctrl.act(0, x[0])
        for k in range(N):  # as run_trial: observe(k) and act(k+1) in one call
            ctrl.observe_act(k, torques[k], x[k + 1], act_next=k + 1 < N)
        el = _since(t)
        ctrl.end_trial(learn=False)
        return el

    # the same learning trial on the numpy reference path (ITNN_KERNEL=0), side by side
    ref = IterativeNNController(ctrl.problem, cfg, kernel=False)

    def learning_numpy() -> tuple[float, float]:
        ref.load_state_dict(frozen_state)
        t = _clock()
        run_trial(env, ref)
        return _since(t)

    def update_only() -> tuple[float, float]:
        ctrl.load_state_dict(frozen_state)
        ctrl.start_trial()
        for k in range(N):
            ctrl.act(k, x[k])
            ctrl.observe(k, torques[k], x[k + 1])
        t = _clock()
        ctrl.end_trial()
        return _since(t)

    def physics() -> tuple[float, float]:
        spent = [0.0, 0.0]

        def timed(fn):
            def call(*a):
                t = _clock()
                fn(*a)
                w, c = _since(t)
                spent[0] += w
                spent[1] += c

            return call

        class Timed:  # the environment's ``mujoco``, its step calls timed
            mj_step = staticmethod(timed(mujoco.mj_step))
            mj_step1 = staticmethod(timed(mujoco.mj_step1))
            mj_step2 = staticmethod(timed(mujoco.mj_step2))

            def __getattr__(self, name):
                return getattr(mujoco, name)

        _environment.mujoco = Timed()
        try:
            run_trial(env, ctrl, learn=False)
        finally:
            _environment.mujoco = mujoco
        return spent[0], spent[1]

    fns = (raw, frozen, learning, recorded, controller_only, update_only, learning_numpy, physics)
    walls = {f.__name__: float("inf") for f in fns}
    cpus = dict(walls)
    for _ in range(args.repeat):
        for f in fns:
            w, c = f()
            walls[f.__name__] = min(walls[f.__name__], w)
            cpus[f.__name__] = min(cpus[f.__name__], c)
    recorder.close()

    def figures(best: dict) -> dict:
        return {
            "raw_ms": best["raw"] * 1e3,
            "frozen_ms": best["frozen"] * 1e3,
            "learning_ms": best["learning"] * 1e3,
            "recorded_ms": best["recorded"] * 1e3,
            "learning_numpy_ms": best["learning_numpy"] * 1e3,
            "ratio_frozen": best["frozen"] / best["raw"],
            "ratio_learning": best["learning"] / best["raw"],
            "ratio_recorded": best["recorded"] / best["raw"],
            "ratio_learning_numpy": best["learning_numpy"] / best["raw"],
            "controller_us_per_step": best["controller_only"] / N * 1e6,
            "update_ms": best["update_only"] * 1e3,
            "logging_ms_per_recorded_trial": (best["recorded"] - best["learning"]) * 1e3,
            "physics_in_trial_ms": best["physics"] * 1e3,
            "ratio_physics": best["physics"] / best["raw"],
        }

    res = {
        "task": task.name,
        "N": N,
        "substeps": nsub,
        "n": env.n,
        "repeat": args.repeat,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, mujoco {mujoco.__version__}",
        "load_average_1min": os.getloadavg()[0],
        "kernel": ctrl.uses_kernel,
        **figures(walls),
        "cpu_time": figures(cpus),
    }
    if not args.no_compile:
        res["kernel_first_run_s"], res["kernel_cached_s"] = compile_times()
    cpu = res["cpu_time"]
    print(
        f"{task.name}: N = {N} control steps × {nsub} physics steps, n = {env.n}; best of "
        f"{args.repeat}, wall clock (process CPU time); load {res['load_average_1min']:.1f}"
    )
    print(f"  raw mj_step            {res['raw_ms']:8.1f} ms/trial         ({cpu['raw_ms']:.1f})")
    for name in ("frozen", "learning", "recorded", "learning_numpy"):
        label = "learning, numpy path" if name == "learning_numpy" else name + " trial"
        print(
            f"  {label:<22} {res[name + '_ms']:8.1f} ms/trial  {res['ratio_' + name]:.2f}× raw"
            f"  ({cpu[name + '_ms']:.1f}  {cpu['ratio_' + name]:.2f}×)"
        )
    for key, label, unit in (
        ("controller_us_per_step", "controller alone", "µs/step"),
        ("update_ms", "batched update", "ms/trial"),
        ("logging_ms_per_recorded_trial", "logging (full trial)", "ms/trial"),
    ):
        print(f"  {label:<22} {res[key]:8.1f} {unit:<8}        ({cpu[key]:.1f})")
    print(
        f"  physics in the trial   {res['physics_in_trial_ms']:8.1f} ms/trial  "
        f"{res['ratio_physics']:.2f}× raw  ({cpu['physics_in_trial_ms']:.1f}  "
        f"{cpu['ratio_physics']:.2f}×); the rest of the frozen trial "
        f"{res['frozen_ms'] - res['physics_in_trial_ms']:.1f} ms"
    )
    print(f"  kernel                 {'on' if ctrl.uses_kernel else 'off (numpy path)'}")
    if "kernel_first_run_s" in res:
        print(
            f"  kernel first run       {res['kernel_first_run_s']:8.1f} s (import + compile), "
            f"{res['kernel_cached_s']:.1f} s from the cache"
        )
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
