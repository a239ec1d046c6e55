"""A full training trial against raw ``mj_step`` of the same trial, side by side.

Targets (issue 34, "a trial at the cost of its physics"), on the Jaco and the
Panda, best of 9 side by side with raw ``mj_step`` in one run: a learning
trial ≤ 1.15× raw, a recorded one ≤ 1.3× raw, the controller ≤ 8 µs per
step. The controller is first trained for ``--warmup`` trials (so the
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

The breakdown divides the learning (and recorded) trial per control step:
physics (above, the clocks' own cost measured on as many no-op calls and
taken out), controller (alone, above), loop (the frozen trial's rest: state,
clipping, hooks, metrics, and what the controller and the physics cost more
in each other's company than alone), update (learning − frozen), logging (recorded −
learning); each also as a fraction of raw ``mj_step``. The machine (CPU
model, cores) and the load are printed and written with the figures.

    python scripts/bench_trial.py [--task jaco_pick_place --task …] [--repeat 9] [--json out.json]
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


def machine() -> dict:
    """The CPU (model, cores), the load and the versions: what a figure here depends on."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:  # not Linux: the platform's name
        pass
    return {
        "cpu_model": model,
        "cores": os.cpu_count(),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}, mujoco {mujoco.__version__}",
        "load_average_1min": os.getloadavg()[0],
    }


def _commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).parent,
            capture_output=True,
            text=True,
            check=True,
        )
    except (OSError, subprocess.CalledProcessError):
        return None
    return out.stdout.strip() or None


def bench_task(name: str | None, *, warmup: int, repeat: int) -> dict:
    """The best-of-``repeat`` figures of one task (see the module's docstring)."""
    task = load_task(name)
    cfg = task.controller.for_scheme("tuned")
    env = make_environment(task)
    ctrl = make_controller(env, cfg)
    for _ in range(warmup):
        run_trial(env, ctrl)
    report, rec, cap = run_trial(env, ctrl, learn=False, capture=True)
    if not rec.full:
        raise SystemExit(
            f"{task.name}: warm-up did not reach the full horizon (reached {rec.reached}): "
            "expected more --warmup trials"
        )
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

    logged = iter(range(warmup, 10**9))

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

    def timed_calls(fn, spent):
        """``fn`` with its calls' wall and CPU time added to ``spent``."""

        def call(*a):
            t = _clock()
            fn(*a)
            w, c = _since(t)
            spent[0] += w
            spent[1] += c

        return call

    def physics() -> tuple[float, float]:
        spent = [0.0, 0.0]

        class Timed:  # the environment's ``mujoco``, its step calls timed
            mj_step = staticmethod(timed_calls(mujoco.mj_step, spent))
            mj_step1 = staticmethod(timed_calls(mujoco.mj_step1, spent))
            mj_step2 = staticmethod(timed_calls(mujoco.mj_step2, spent))

            def __getattr__(self, name):
                return getattr(mujoco, name)

        _environment.mujoco = Timed()
        try:
            run_trial(env, ctrl, learn=False)
        finally:
            _environment.mujoco = mujoco
        return spent[0], spent[1]

    calls_per_step = 3 if nsub > 1 else 2  # mj_step2, mj_step (τ/h − 1 substeps), mj_step1

    def timer_only() -> tuple[float, float]:
        """What the physics line's clocks cost: as many timed calls of a no-op."""
        spent = [0.0, 0.0]
        call = timed_calls(lambda *a: None, spent)
        for _ in range(N * calls_per_step):
            call(m, d)
        return spent[0], spent[1]

    fns = (
        raw,
        frozen,
        learning,
        recorded,
        controller_only,
        update_only,
        learning_numpy,
        physics,
        timer_only,
    )
    walls = {f.__name__: float("inf") for f in fns}
    cpus = dict(walls)
    for _ in range(repeat):
        for f in fns:
            w, c = f()
            walls[f.__name__] = min(walls[f.__name__], w)
            cpus[f.__name__] = min(cpus[f.__name__], c)
    recorder.close()

    def figures(best: dict) -> dict:
        phys = max(best["physics"] - best["timer_only"], 0.0)  # the clocks' own cost out
        raw_s = best["raw"]
        per_step = {  # µs per control step: where the learning trial's time goes
            "physics": phys,
            "controller": best["controller_only"],
            "loop": best["frozen"] - phys - best["controller_only"],
            "update": best["learning"] - best["frozen"],
            "logging": best["recorded"] - best["learning"],
        }
        return {
            "raw_ms": raw_s * 1e3,
            "frozen_ms": best["frozen"] * 1e3,
            "learning_ms": best["learning"] * 1e3,
            "recorded_ms": best["recorded"] * 1e3,
            "learning_numpy_ms": best["learning_numpy"] * 1e3,
            "ratio_frozen": best["frozen"] / raw_s,
            "ratio_learning": best["learning"] / raw_s,
            "ratio_recorded": best["recorded"] / raw_s,
            "ratio_learning_numpy": best["learning_numpy"] / raw_s,
            "controller_us_per_step": best["controller_only"] / N * 1e6,
            "update_ms": best["update_only"] * 1e3,
            "logging_ms_per_recorded_trial": (best["recorded"] - best["learning"]) * 1e3,
            "physics_in_trial_ms": phys * 1e3,
            "ratio_physics": phys / raw_s,
            "timer_overhead_ms": best["timer_only"] * 1e3,
            "breakdown_us_per_step": {k: v / N * 1e6 for k, v in per_step.items()},
            "breakdown_x_raw": {k: v / raw_s for k, v in per_step.items()},
        }

    return {
        "task": task.name,
        "N": N,
        "substeps": nsub,
        "n": env.n,
        "repeat": repeat,
        "warmup": warmup,
        "load_average_1min": os.getloadavg()[0],
        "kernel": ctrl.uses_kernel,
        **figures(walls),
        "cpu_time": figures(cpus),
    }


TARGETS = {"ratio_learning": 1.15, "ratio_recorded": 1.3, "controller_us_per_step": 8.0}
"""Issue 34's targets: learning ≤ 1.15× raw, recorded ≤ 1.3× raw, controller ≤ 8 µs/step."""


def print_task(res: dict) -> None:
    cpu = res["cpu_time"]
    print(
        f"{res['task']}: N = {res['N']} control steps × {res['substeps']} physics steps, "
        f"n = {res['n']}; best of {res['repeat']}, wall clock (process CPU time); "
        f"load {res['load_average_1min']:.1f}"
    )
    print(f"  raw mj_step            {res['raw_ms']:8.1f} ms/trial         ({cpu['raw_ms']:.1f})")
    for name in ("frozen", "learning", "recorded", "learning_numpy"):
        label = "learning, numpy path" if name == "learning_numpy" else name + " trial"
        target = TARGETS.get("ratio_" + name)
        goal = f"  target ≤ {target:.2f}×" if target else ""
        print(
            f"  {label:<22} {res[name + '_ms']:8.1f} ms/trial  {res['ratio_' + name]:.2f}× raw"
            f"  ({cpu[name + '_ms']:.1f}  {cpu['ratio_' + name]:.2f}×){goal}"
        )
    for key, label, unit in (
        ("controller_us_per_step", "controller alone", "µs/step"),
        ("update_ms", "batched update", "ms/trial"),
        ("logging_ms_per_recorded_trial", "logging (full trial)", "ms/trial"),
    ):
        goal = "  target ≤ 8.0 µs/step" if key == "controller_us_per_step" else ""
        print(f"  {label:<22} {res[key]:8.1f} {unit:<8}        ({cpu[key]:.1f}){goal}")
    print(
        f"  physics in the trial   {res['physics_in_trial_ms']:8.1f} ms/trial  "
        f"{res['ratio_physics']:.2f}× raw  ({cpu['physics_in_trial_ms']:.1f}  "
        f"{cpu['ratio_physics']:.2f}×); its clocks' {res['timer_overhead_ms']:.1f} ms taken out"
    )
    print(
        f"  breakdown, µs per control step (× raw): raw {res['raw_ms'] * 1e3 / res['N']:.1f} (1.00)"
    )
    us, x, cus, cx = (
        res["breakdown_us_per_step"],
        res["breakdown_x_raw"],
        cpu["breakdown_us_per_step"],
        cpu["breakdown_x_raw"],
    )
    for key in ("physics", "controller", "loop", "update", "logging"):
        print(
            f"    {key:<20} {us[key]:8.1f} µs  {x[key]:.3f}×   ({cus[key]:.1f} µs  {cx[key]:.3f}×)"
        )
    print(f"  kernel                 {'on' if res['kernel'] else 'off (numpy path)'}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--task",
        action="append",
        default=None,
        help="task file or shipped name; repeat for more (default: jaco_pick_place and "
        "panda_pick_place, one after the other in this run)",
    )
    ap.add_argument("--warmup", type=int, default=20, help="training trials before timing")
    ap.add_argument("--repeat", type=int, default=9)
    ap.add_argument("--json", help="also write the results here")
    ap.add_argument("--no-compile", action="store_true", help="skip the compile-time runs")
    args = ap.parse_args(argv)

    tasks = args.task or ["jaco_pick_place", "panda_pick_place"]
    here = machine()
    print(
        f"machine: {here['cpu_model']}, {here['machine']}; load (1 min) "
        f"{here['load_average_1min']:.2f} at the start"
    )
    out: dict = {
        "command": "python scripts/bench_trial.py " + " ".join(argv or sys.argv[1:]),
        "commit": _commit(),
        **here,
        "tasks": {},
    }
    for name in tasks:
        res = bench_task(name, warmup=args.warmup, repeat=args.repeat)
        out["tasks"][res["task"]] = res
        print_task(res)
    if not args.no_compile:
        out["kernel_first_run_s"], out["kernel_cached_s"] = compile_times()
        print(
            f"kernel first run       {out['kernel_first_run_s']:8.1f} s (import + compile), "
            f"{out['kernel_cached_s']:.1f} s from the cache"
        )
    out["load_average_1min_end"] = os.getloadavg()[0]
    print(f"load (1 min) {out['load_average_1min_end']:.2f} at the end")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
