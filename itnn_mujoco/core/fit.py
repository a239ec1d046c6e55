"""The batched update (6)–(10) of a trial's instants, with the data window (``window``).

:class:`Fit` builds each instant's regressors from a trial's states and controls
and runs the dead-zone least squares of :mod:`~itnn_mujoco.core.identification`:
with ``window`` w = 0 instant k learns from its own sample (the paper); with w > 0
also from samples k−w … k+w, each seen from instant k's desired state
(:func:`window_offsets` gives their order). Pure numpy.

Shapes: K samples, r instants updated, d = (n+1)L regressor entries, S = 2w+1.
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.basis import Basis
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.identification import Update, dead_zone_update, windowed_update
from itnn_mujoco.core.network import LocalNetworks, regressor
from itnn_mujoco.core.problem import TrackingProblem

__all__ = ["Fit", "window_offsets"]


def window_offsets(w: int) -> list[int]:
    """The samples instant k learns from with ``window`` w, as offsets from k in the order
    they enter its update: neighbours far to near, the instant's own sample last."""
    return [o for j in range(w, 0, -1) for o in (-j, j)] + [0]


class Fit:
    """The update (6)–(10) for one controller's problem, basis, networks and settings."""

    def __init__(
        self,
        config: ControllerConfig,
        problem: TrackingProblem,
        basis: Basis,
        networks: LocalNetworks,
    ) -> None:
        self.config, self.problem, self.basis, self.networks = config, problem, basis, networks
        self.inv_scale = 1.0 / basis.scale

    def __call__(
        self,
        x: np.ndarray,
        u: np.ndarray,
        excluded: np.ndarray | None,
        ks: np.ndarray,
        W: np.ndarray,
        F: np.ndarray,
    ) -> Update:
        """The update of the instants ``ks`` (r,) ⊆ 0 … K−1 from estimates W (r, d, n),
        F (r, d, d), with a trial's x (K+1, m), u (K, n); ``excluded`` (K,) bool or
        None: samples that enter no update. Changes nothing."""
        cfg, net, prob = self.config, self.networks, self.problem
        K = u.shape[0]
        z = x @ prob.C.T  # (K+1, n)
        dz = np.diff(z, axis=0)  # (K, n)
        kw = dict(
            tau=prob.tau,
            eta=cfg.eta,
            mu=cfg.mu,
            epsilon=cfg.epsilon,
            alpha=net.alpha,
            forgetting=cfg.forgetting,
            variance_limit=net.gamma,  # F ≤ F(k, 0) = κγ I per direction
        )
        w = cfg.window
        if w == 0:
            phi = self.basis((x[ks] - prob.x_d[ks]) * self.inv_scale)  # (r, L)
            if excluded is not None and excluded.any():
                kw["active"] = ~excluded[ks]
            return dead_zone_update(W, F, regressor(phi, u[ks]), dz[ks], **kw)
        offsets = window_offsets(w)
        js = ks[:, None] + np.asarray(offsets)[None, :]  # (r, S)
        valid = (js >= 0) & (js < K)
        jc = np.clip(js, 0, K - 1)
        if excluded is not None:
            valid &= ~excluded[jc]
        # φ of sample j seen from instant k's desired state
        phi = self.basis((x[jc] - prob.x_d[ks][:, None, :]) * self.inv_scale)
        Y = regressor(phi, u[jc])  # (r, S, d)
        return windowed_update(W, F, Y, dz[jc], valid, **kw)

    def update(self, x: np.ndarray, u: np.ndarray, excluded: np.ndarray | None = None) -> Update:
        """Eqs. (6)–(10) for instants 0 … K−1 with x (K+1, m), u (K, n), into the networks."""
        net = self.networks
        K = u.shape[0]
        res = self(x, u, excluded, np.arange(K), net.W[:K], net.F[:K])
        net.W[:K] = res.W
        net.F[:K] = res.F
        net.trained[:K] |= res.updated
        return res
