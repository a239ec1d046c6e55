"""Time the Rerun recording: one trial of N steps, n joints, the Jaco's bodies.

    python scripts/bench_recording.py [--steps 800] [--trials 20] [--out /tmp/bench]

Logs ``--trials`` trials (every one in full, the worst case) of fake arrays
with the real Jaco arm + hand from dm-control, a box and a few extra bodies
(20 bodies in all), one iteration's metrics per trial, and prints the time
per call: ``log_trial`` (including its commit), the commit alone,
``log_iteration``, ``close``, and reopening the recording to resume it.
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import mujoco
import numpy as np

from itnn_mujoco.training.recording import Recorder


def jaco_model(extra_bodies: int = 3) -> mujoco.MjModel:
    from dm_control import mjcf
    from dm_control.entities.manipulators import kinova

    arm = kinova.JacoArm()
    arm.attach(kinova.JacoHand())
    root = arm.mjcf_model
    root.worldbody.add("geom", type="plane", size=[1, 1, 0.05])
    box = root.worldbody.add("body", name="box", pos=[0.5, 0, 0.02])
    box.add("freejoint")
    box.add("geom", type="box", size=[0.02] * 3)
    for b in range(extra_bodies):  # e.g. obstacles, a second box
        body = root.worldbody.add("body", name=f"extra{b}", pos=[0.3, 0.1 * b, 0.02])
        body.add("freejoint")
        body.add("geom", type="sphere", size=[0.02])
    return mjcf.Physics.from_mjcf_model(root).model.ptr


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--out", type=Path, default=Path("/tmp/itnn_bench_recording"))
    args = ap.parse_args()
    model = jaco_model()
    K, n = args.steps, 6
    rng = np.random.default_rng(0)
    path = args.out / "recording.rrd"
    t0 = time.perf_counter()
    rec = Recorder(
        path,
        run_name="bench",
        joint_names=[f"joint_{j}" for j in range(1, n + 1)],
        tau=0.005,
        model=model,
        iterations=args.trials,
    )
    t_open = time.perf_counter() - t0
    k = np.arange(K)
    q_des = np.sin(k[:, None] / 100 + np.arange(n))
    t_trial, t_iter, sizes = [], [], []
    for i in range(args.trials):
        q = q_des + np.exp(-i / 5) * 0.1 * np.cos(k[:, None] / 30)
        xpos = rng.random((K, model.nbody, 3))
        xquat = rng.standard_normal((K, model.nbody, 4))
        s = 0.2 + 0.1 * np.sin(k / 50)
        t1 = time.perf_counter()
        rec.log_iteration(i, {"rms_joint_error": 0.1 / (i + 1), "max_joint_error": 0.3 / (i + 1)})
        t2 = time.perf_counter()
        rec.log_trial(
            i, None, q_des, q, np.tanh(q - q_des), torque_limit=np.full(n, 30.0),
            body_xpos=xpos, body_xquat=xquat, tool_pos=xpos[:, -1], tool_des=xpos[:, -1],
            box_pos=xpos[:, -2], target_pos=np.zeros(3), sigma_min=s, threshold=0.15,
            bound=s**2, absdet=s**2, p=np.full(K, 6.0),
        )  # fmt: skip
        t3 = time.perf_counter()
        t_iter.append(t2 - t1)
        t_trial.append(t3 - t2)
        sizes.append(path.stat().st_size)
    commits = np.array(rec.commit_seconds[-args.trials :])
    t4 = time.perf_counter()
    rec.close()
    t_close = time.perf_counter() - t4
    t5 = time.perf_counter()
    Recorder(
        path, run_name="bench", joint_names=[f"joint_{j}" for j in range(1, n + 1)],
        tau=0.005, model=model, resume=True,
    ).close()  # fmt: skip
    t_resume = time.perf_counter() - t5

    def ms(a) -> str:
        a = 1e3 * np.asarray(a)
        return f"median {np.median(a):.1f} ms, min {a.min():.1f}, max {a.max():.1f}"

    moving = sum(1 for b in range(1, model.nbody) if model.body_weldid[b] != 0)
    print(f"N = {K} steps, n = {n}, {model.nbody} bodies ({moving} moving), {args.trials} trials")
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print(f"open + scene:   {1e3 * t_open:.0f} ms")
    print(f"log_trial:      {ms(t_trial)} (commit included)")
    print(f"  its commit:   {ms(commits)}")
    print(f"log_iteration:  {ms(t_iter)}")
    print(f"file growth:    {np.median(np.diff(sizes)) / 1e6:.2f} MB per trial")
    print(f"close:          {1e3 * t_close:.0f} ms ({path.stat().st_size / 1e6:.1f} MB)")
    print(f"resume (reopen, copy, close): {1e3 * t_resume:.0f} ms")


if __name__ == "__main__":
    main()
