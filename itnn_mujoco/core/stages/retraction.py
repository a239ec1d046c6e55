"""``retraction``: a probed visit's samples near an event taken back out.

The second estimates live in :class:`~itnn_mujoco.core.retraction.Retraction`
(the reasoning is there). This stage keeps them in step with the networks:

- ``before_update``: the instants this trial taints (probed, with an event
  within the learning window + 1 samples, judged with this trial's P like the
  one-offs) start a second estimate from their estimates before this visit;
- ``after_update``: the pending instants this trial reached are discounted by the
  same ρ (``error_weighting``) and updated with the trial's samples, without its
  probed ones where this trial tainted them; an instant this trial visited
  unprobed takes its second estimate;
- ``carry``: rows that start from another row's networks take its second
  estimate too.

Needs the probe (its P and its dither).
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.identification import discount
from itnn_mujoco.core.one_off import events
from itnn_mujoco.core.retraction import Retraction, tainted
from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.stages.probing import Probing
from itnn_mujoco.core.trial import TrialEnd

__all__ = ["Retracting"]


class Retracting(Stage):
    """Attributes: pending, the second estimates; taint (K,) bool, this trial's tainted
    instants (empty between trials)."""

    name = "retraction"

    def __init__(self, probe: Probing, ratio: float, reach: int, N: int, d: int, n: int) -> None:
        self.probe, self.ratio, self.reach, self.N = probe, ratio, reach, N
        self.pending = Retraction(d, n)
        self.taint = np.zeros(0, bool)
        self._loaded: Retraction | None = None

    def before_update(self, host: Host, end: TrialEnd) -> None:
        self.taint = np.zeros(end.K, bool)
        if not end.probed.any():
            return
        ev = events(end.z, end.u, self.probe.P[: end.K], host.problem.tau, self.ratio)
        self.taint = tainted(ev, end.probed, self.reach)
        rows = np.flatnonzero(self.taint)
        self.pending.add(rows, host.networks.W[rows], host.networks.F[rows])

    def after_update(self, host: Host, end: TrialEnd) -> None:
        if len(self.pending):
            end.retracted = self._retract(host, end)
        self.taint = np.zeros(0, bool)

    def _retract(self, host: Host, end: TrialEnd) -> np.ndarray:
        """The second estimates of the pending instants this trial reached; returns (K,)
        bool, the instants whose estimate was replaced."""
        K, ret, net = end.K, self.pending, host.networks
        sel = np.flatnonzero(ret.within(K))
        ks = ret.rows[sel]
        W, F = ret.W[sel], ret.F[sel]
        if end.rho is not None:
            forget = end.rho[ks] < 1.0
            if forget.any():
                F[forget] = discount(F[forget], end.rho[ks][forget], net.gamma)
        now = self.taint[ks]  # tainted by this visit: its probed samples stay out
        for group, out in ((now, end.probed), (~now, None)):
            if group.any():
                out = end.excluded if out is None else (end.excluded | out)
                res = host.fit(end.x, end.u, out, ks[group], W[group], F[group])
                W[group], F[group] = res.W, res.F
        ret.W[sel], ret.F[sel] = W, F
        keep = np.ones(len(ret), bool)
        keep[sel[~end.probed[ks]]] = False
        rows, W2, F2 = ret.take(keep)
        net.W[rows], net.F[rows] = W2, F2
        retracted = np.zeros(K, bool)
        retracted[rows] = True
        return retracted

    def carry(self, host: Host, rows: np.ndarray, sources: np.ndarray) -> None:
        self.pending.carry(rows, sources)

    def state(self) -> dict[str, np.ndarray]:
        return self.pending.state()

    def check(self, state: dict) -> None:
        d, n = self.pending.W.shape[1:]
        loaded = Retraction(d, n)
        loaded.load(state, self.N)
        self._loaded = loaded

    def load(self, state: dict) -> None:
        if self._loaded is None:
            self.check(state)
        self.pending, self._loaded = self._loaded, None
