"""Render the task's scene at grasp time, offscreen, to a PNG (default docs/scene.png).

The arm follows the desired trajectory under the exact-model computed torque
(itnn_mujoco.controllers.computed_torque.ComputedTorque) up to the end of the grasp hold, when
the fingers have closed on the box; then two cameras are drawn side by side:
the workspace (arm, box, place target) and a close-up of the hand.

    MUJOCO_GL=egl python scripts/render_scene.py [--task two_link] [--out docs/scene.png]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.errors import ItnnError
from itnn_mujoco.testbed.environment import make_environment

REPO = Path(__file__).resolve().parents[1]


def grasp_instant(env) -> int:
    """The instant the fingers have closed (end of the hold of the first waypoint
    that closes the gripper), or the middle of the trajectory without a gripper."""
    tr = env.trajectory
    closed = np.flatnonzero(tr.gripper >= 1.0)
    if len(closed):
        return tr.segment_at(int(closed[0])).end
    return tr.N // 2


def render(task: str | None, out: Path, width: int, height: int) -> Path:
    from PIL import Image

    env = make_environment(task)
    ct = ComputedTorque(env, omega=25.0)
    env.reset()
    k_grasp = grasp_instant(env)
    for k in range(k_grasp):
        env.step_torque(ct.torque(k, *env.joint_state()))
    physics = env.physics
    wide = physics.render(height, width, camera_id="overview")
    close = physics.render(height, width, camera_id="closeup")
    gap = np.full((height, 6, 3), 255, np.uint8)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.hstack([wide, gap, close])).save(out)
    env.close()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default=None, help="task file or shipped name (default: Jaco)")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "scene.png")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    args = parser.parse_args(argv)
    try:
        path = render(args.task, args.out, args.width, args.height)
    except ItnnError as exc:
        print(f"render_scene: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
