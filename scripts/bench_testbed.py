"""Cost of one trial in the testbed: raw mj_step against the environment's two paths.

Replays the computed-torque torque sequence of one full trial three ways and
prints µs per control step (τ/h physics steps each), best of ``--repeat``:

* raw      — ctrl written by hand, ``mujoco.mj_step(m, d, τ/h)``: the floor;
* fast     — ``env.joint_state()`` + ``env.step_torque(u)``: what a runner calls;
* dm_env   — ``env.step(u)``: observations, reward, composer hooks.

    python scripts/bench_testbed.py [--task two_link] [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

from raw_replay import replay_raw

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.training.loop import run_trial


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default=None, help="task file or shipped name (default: Jaco)")
    parser.add_argument("--repeat", type=int, default=5)
    args = parser.parse_args(argv)

    env = make_environment(args.task)
    tr = env.trajectory
    N, nsub = tr.N, env.spec.substeps
    torques = run_trial(env, ComputedTorque(env, omega=25.0), capture=True)[2].torque

    def raw() -> float:
        return replay_raw(env, torques)

    def fast() -> float:
        env.reset()
        t = time.perf_counter()
        for k in range(N):
            env.joint_state()
            env.step_torque(torques[k])
        return time.perf_counter() - t

    def dm_env_step() -> float:
        env.reset()
        t = time.perf_counter()
        for k in range(N):
            env.step(torques[k])
        return time.perf_counter() - t

    best = {f.__name__: float("inf") for f in (raw, fast, dm_env_step)}
    for _ in range(args.repeat):  # interleaved: drifts in machine load hit all three alike
        for f in (raw, fast, dm_env_step):
            best[f.__name__] = min(best[f.__name__], f())
    print(f"{env.spec.label}: N = {N} control steps of {nsub} physics steps")
    for name, seconds in best.items():
        per = seconds / N * 1e6
        print(
            f"  {name:12s} {per:7.1f} µs/step  {seconds * 1e3:7.1f} ms/trial  "
            f"{seconds / best['raw']:.2f}× raw"
        )
    print(f"  box to target after the trial: {1e3 * env.box_to_target():.2f} mm")
    env.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
