"""Write a demonstration recording with the real Kinova Jaco (no controller, faked motion).

    python scripts/demo_recording.py runs/demo/recording.rrd [--iterations 30] [--steps 800]

The Jaco arm and hand ship with dm-control (meshes included). The script adds
a floor, a box and a place target, invents a pick-and-place joint trajectory
and a tracking error that decays over the iterations, and logs everything the
runner logs (scene, metrics, events, heat-map rows, full trials) through
:class:`itnn_mujoco.training.recording.Recorder`. Use it to look at the layout, e.g.
with ``scripts/screenshot_recording.py``, and to time the logging.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import mujoco
import numpy as np

from itnn_mujoco.training.recording import Recorder


def build_model() -> mujoco.MjModel:
    """Jaco arm + 3-finger hand, a floor, a 4 cm box (free) and a target marker."""
    from dm_control import mjcf
    from dm_control.entities.manipulators import kinova

    arm = kinova.JacoArm()
    hand = kinova.JacoHand()
    arm.attach(hand)
    root = arm.mjcf_model
    root.worldbody.add(
        "geom", name="floor", type="plane", size=[1, 1, 0.05], rgba=[0.82, 0.84, 0.86, 1]
    )
    box = root.worldbody.add("body", name="box", pos=[0.5, 0.0, 0.02])
    box.add("freejoint")
    box.add("geom", type="box", size=[0.02] * 3, rgba=[0.9, 0.45, 0.1, 1], mass=0.05)
    root.worldbody.add(
        "site", name="target", pos=[0.0, 0.5, 0.02], size=[0.02], rgba=[0.1, 0.8, 0.3, 0.6]
    )
    return mjcf.Physics.from_mjcf_model(root).model.ptr


def desired_joints(K: int) -> np.ndarray:
    """A smooth pick-and-place-like joint trajectory, shape (K, 6) [rad]."""
    s = np.linspace(0.0, 1.0, K)
    home = np.array([0.0, 3.6, 1.2, -2.0, 1.4, 0.0])
    pick = np.array([0.0, 4.3, 1.0, -1.6, 1.5, 0.3])
    place = np.array([1.57, 4.2, 1.2, -1.6, 1.5, -0.4])
    way = [home, pick, pick, place, place, home]
    knots = np.linspace(0.0, 1.0, len(way))
    q = np.stack([np.interp(s, knots, [w[j] for w in way]) for j in range(6)], axis=1)
    kernel = np.hanning(max(K // 10, 3))
    kernel /= kernel.sum()
    pad = len(kernel)
    qp = np.pad(q, ((pad, pad), (0, 0)), mode="edge")
    return np.stack([np.convolve(qp[:, j], kernel, "same")[pad:-pad] for j in range(6)], 1)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--iterations", type=int, default=30)
    ap.add_argument("--steps", type=int, default=800)
    ap.add_argument("--every", type=int, default=5)
    args = ap.parse_args()

    model = build_model()
    data = mujoco.MjData(model)
    K, tau = args.steps, 0.005
    joints = [f"joint_{j}" for j in range(1, 7)]
    qadr = [
        model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in joints
    ]
    box_adr = model.jnt_qposadr[
        model.body_jntadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "box")]
    ]
    pinch = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "jaco_hand/pinchsite")
    target = data.site_xpos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "target")]
    limit = np.array([30.5, 30.5, 30.5, 6.8, 6.8, 6.8])
    q_des = desired_joints(K)
    rng = np.random.default_rng(0)
    k = np.arange(K)

    def rollout(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        xpos = np.empty((K, model.nbody, 3))
        xquat = np.empty((K, model.nbody, 4))
        tool = np.empty((K, 3))
        for step in range(K):
            data.qpos[qadr] = q[step]
            data.qpos[box_adr : box_adr + 3] = [0.5, 0.0, 0.02]
            mujoco.mj_kinematics(model, data)
            xpos[step], xquat[step], tool[step] = data.xpos, data.xquat, data.site_xpos[pinch]
        return xpos, xquat, tool, tool.copy()

    _, _, tool_des, _ = rollout(q_des)
    t_log = []
    with Recorder(
        args.out,
        run_name="demo",
        joint_names=joints,
        tau=tau,
        model=model,
        log_every=args.every,
        iterations=args.iterations,
    ) as rec:
        for i in range(args.iterations):
            decay = np.exp(-i / 6.0)
            err = decay * 0.15 * np.sin(2 * np.pi * k[:, None] / K * (1 + np.arange(6)) + i)
            q = q_des + err
            tau_j = np.clip(
                limit * (0.3 * np.sin(k[:, None] / 60 + np.arange(6)) + err), -limit, limit
            )
            sigma = 0.2 + 0.15 * np.sin(k / 90.0) + 0.02 * rng.standard_normal(K)
            metrics = {
                "rms_joint_error": float(np.sqrt(np.mean(err**2))),
                "max_joint_error": float(np.abs(err).max()),
                "tool_error": 0.1 * decay,
                "box_error": 0.12 * decay + 0.002,
                "horizon": min(K, 200 + 40 * i),
                "instants_updated": int(K * (1 - 0.8 * (1 - decay))),
                "instants_modified": int(np.sum(sigma < 0.1)),
            }
            rec.log_iteration(i, metrics)
            horizon = min(K, 200 + 40 * i)
            rec.log_heatmap_row(  # every trial: the heat maps of |e| and saturation
                i,
                np.abs(err[:horizon]).max(axis=1),
                joint_error=np.abs(err[:horizon]),
                saturated=np.any(np.abs(tau_j[:horizon]) >= limit, axis=1),
                horizon=horizon,
                events=[("split", horizon)] if i in (3, 7) else [],
            )
            if i in (3, 7):
                rec.log_event(i, 200 + 40 * i, "split", f"segment split at instant {200 + 40 * i}")
            if rec.wants_trial(i):
                xpos, xquat, tool, _ = rollout(q)
                t0 = time.perf_counter()
                rec.log_trial(
                    i,
                    None,
                    q_des,
                    q,
                    tau_j,
                    torque_limit=limit,
                    body_xpos=xpos,
                    body_xquat=xquat,
                    tool_pos=tool,
                    tool_des=tool_des,
                    box_pos=np.tile([0.5, 0.0, 0.02], (K, 1)),
                    target_pos=target,
                    sigma_min=sigma,
                    threshold=0.1,
                    bound=0.5 * sigma**2,
                    absdet=sigma**2 * (1 + 0.2 * np.cos(k / 40.0)),
                    p=(sigma < 0.1).astype(float),
                )
                t_log.append(time.perf_counter() - t0)
    print(f"{args.out}: {len(t_log)} trials; log_trial [ms]:", np.round(1e3 * np.array(t_log), 1))
    print("commits [ms]:", np.round(1e3 * np.array(rec.commit_seconds), 1))


if __name__ == "__main__":
    main()
