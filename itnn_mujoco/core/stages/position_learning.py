"""``position_learning`` (β) and ``position_leakage`` (ℓ): the output target corrected.

Tracking z = q̇ + Λq at the samples leaves a repeatable position error (the
integrator's, between samples); after each full trial within Ω_D the target
offset integrates it: offset ← (1 − ℓ) offset + β C_pos (x_d − x).
"""

from __future__ import annotations

from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.trial import TrialEnd

__all__ = ["PositionLearning"]


class PositionLearning(Stage):
    name = "position_learning"

    def __init__(self, beta: float, leakage: float) -> None:
        self.beta, self.leakage = beta, leakage

    def after_trial(self, host: Host, end: TrialEnd) -> None:
        if not end.tracks:
            return
        K, prob = end.K, host.problem
        e_pos = (prob.x_d[1 : K + 1] - end.x[1:]) @ prob.position_map().T
        off = host.z_offset
        off[1 : K + 1] = (1.0 - self.leakage) * off[1 : K + 1] + self.beta * e_pos
        host.retarget()
