"""``one_off_ratio``: samples carrying a one-off event enter no update.

An event (:func:`~itnn_mujoco.core.one_off.events`: a residual against the probe's
P that the noise floor does not explain) is a one-off unless the previous
learning trial had one within the learning window (+1 sample) of it. Needs the
probe (its P), judged with this trial's P (the probe's ``before_update`` runs
first).
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.one_off import events, one_offs
from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.stages.probing import Probing
from itnn_mujoco.core.trial import TrialEnd

__all__ = ["OneOff"]


class OneOff(Stage):
    """Attributes: events (N,) bool, the last learning trial's events."""

    name = "one_off_ratio"

    def __init__(self, probe: Probing, ratio: float, reach: int, N: int) -> None:
        self.probe, self.ratio, self.reach = probe, ratio, reach
        self.events = np.zeros(N, bool)

    def exclude(self, host: Host, end: TrialEnd) -> np.ndarray:
        K = end.K
        ev = events(end.z, end.u, self.probe.P[:K], host.problem.tau, self.ratio)
        out = one_offs(ev, self.events[:K], self.reach)
        self.events[:] = False
        self.events[:K] = ev
        return out

    def state(self) -> dict[str, np.ndarray]:
        return {"events": self.events}

    def load(self, state: dict) -> None:
        if "events" in state:
            self.events[:] = state["events"]
