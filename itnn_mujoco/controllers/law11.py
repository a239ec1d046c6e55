"""The paper's unmodified law (11): the NN controller without the SVD modification."""

from __future__ import annotations

from typing import Any

import numpy as np

from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController
from itnn_mujoco.core.network import coupling

__all__ = ["Law11Controller", "law11_controller"]


class Law11Controller(IterativeNNController):
    """Law (11), u = Ĝ⁻¹((z_d(k+1) − z)/τ − f̂ + K e(k+1, i−1)) with Ĝ = Ŵ_gᵀ Φ, unmodified.

    From zero weights Ĝ = 0 is singular at k = 0: no control can be
    computed, the loop records the fault "singular coupling at k=0", the
    trial has no sample to learn from, and every later trial is the same.
    That is the paper's point.
    """

    def coupling_rank(self, k: int = 0) -> int:
        """Rank of Ĝ(k) at x = x_d(k) (singular values above 1e-12 σ_max)."""
        phi = self.basis(np.zeros(self.problem.m))
        sigma = np.linalg.svd(coupling(self.networks.W[k], phi), compute_uv=False)
        return int(np.count_nonzero(sigma > sigma[0] * 1e-12)) if sigma[0] > 0 else 0

    def diagnosis(self, faults: set[str]) -> str:
        """Why every trial failed the same way (for the run's summary), or ""."""
        if len(faults) != 1 or "" in faults:
            return ""
        fault = next(iter(faults))
        return f"every trial: {fault} (Ĝ(0) has rank {self.coupling_rank()} of {self.problem.n})"


def law11_controller(
    env: Any, config: ControllerConfig, state: dict[str, np.ndarray] | None = None
) -> Law11Controller:
    """Law (11) on a robot plant; ``state`` (a ``state_dict()`` of a controller trained
    with law (25)) starts it from trained weights instead of zero."""
    base = make_controller(env, config.replace(modification=False))
    ctrl = Law11Controller(base.problem, base.config)
    if state is not None:
        ctrl.load_state_dict(state)
    return ctrl
