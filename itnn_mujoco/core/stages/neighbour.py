"""``init = neighbour``: instants never trained start from the last trained one before them.

At a trial's start every never-trained instant takes the networks (Ŵ, F) of the
last trained instant before it; when segmented training extends past a segment,
every instant past it takes instant at−1's. Other stages hear of each copy
(:meth:`Host.carry`): the retraction's second estimates go with it.
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.trial import Trial, TrialEnd

__all__ = ["NeighbourInit"]


class NeighbourInit(Stage):
    name = "init"

    def start_trial(self, host: Host, trial: Trial) -> None:
        net = host.networks
        src = net.neighbour_sources()
        filled = net.fill_from_neighbours()
        if filled.any():
            rows = np.flatnonzero(filled)
            host.carry(rows, src[rows])

    def after_trial(self, host: Host, end: TrialEnd) -> None:
        for ev in end.events:
            if ev.kind == "extend":
                self.copy_forward(host, ev.at)

    def copy_forward(self, host: Host, at: int) -> None:
        """Instants at … N−1 start from instant at−1's networks (past a segment)."""
        host.networks.copy_forward(at)
        N = host.problem.N
        if 0 < at < N:
            rows = np.arange(at, N)
            host.carry(rows, np.full(rows.size, at - 1))
