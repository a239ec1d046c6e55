"""What the arm shows per sample beyond its state: the plant trace of the MuJoCo environment.

The trial loop asks a plant for a trace (:class:`~.plant.PlantTrace`); this
one keeps the tool and box positions per sample (and, for a recorded trial,
every body's pose), gives the trial's tool and box figures and hands the
recording its arrays, so the loop never reads the simulation's data itself.
It is given the environment's parts (data, addresses, the planned tool path,
the box-to-target distance), not the environment.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from itnn_mujoco.testbed.scene import SceneIndex

__all__ = ["ArmTrace"]


class ArmTrace:
    """One trial's tool and box positions (and body poses) per sample: the plant's trace.

    Args:
        data: the simulation's data, read at every :meth:`sample`.
        index: where the tool site and the box are.
        tool_des: (N+1, 3) m, the planned tool path.
        box_to_target: m, the box's distance to its target now (read at the trial's end).
        capture: also keep every body's pose per sample (for a recorded trial).
    """

    def __init__(
        self,
        data: mujoco.MjData,
        index: SceneIndex,
        tool_des: np.ndarray,
        box_to_target: Callable[[], float],
        capture: bool,
    ) -> None:
        N = len(tool_des) - 1
        self._tool_des, self._box_to_target = tool_des, box_to_target
        self.tool = np.full((N + 1, 3), np.nan)
        self.box = np.full((N + 1, 3), np.nan)
        nbody = data.xpos.shape[0]
        self.xpos = np.zeros((N + 1, nbody, 3)) if capture else None
        self.xquat = np.zeros((N + 1, nbody, 4)) if capture else None
        # held views of the data's rows (its buffers never move): one copy per sample
        a = index.box_qpos_adr
        self._tool_src = data.site_xpos[index.tool_site]
        self._box_src = data.qpos[a : a + 3] if a >= 0 else None
        self._xpos_src, self._xquat_src = data.xpos, data.xquat

    def sample(self, k: int) -> None:
        self.tool[k] = self._tool_src
        if self._box_src is not None:
            self.box[k] = self._box_src
        if self.xpos is not None:
            self.xpos[k] = self._xpos_src
            self.xquat[k] = self._xquat_src

    def figures(self, K: int, full: bool) -> dict[str, float]:
        tool_des = self._tool_des
        tool = (
            float(np.linalg.norm(tool_des[1 : K + 1] - self.tool[1 : K + 1], axis=1).max())
            if K
            else 0.0
        )
        return {
            "tool_error": tool,
            "box_error": self._box_to_target() if full else float("nan"),
        }

    def capture(self, K: int) -> dict[str, Any]:
        return {
            "tool": self.tool[: K + 1].copy(),
            "tool_des": self._tool_des[: K + 1],
            "box": self.box[: K + 1].copy(),
            "xpos": None if self.xpos is None else self.xpos[: K + 1],
            "xquat": None if self.xquat is None else self.xquat[: K + 1],
        }
