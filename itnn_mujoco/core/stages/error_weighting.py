"""``error_weighting``: samples weighted by 1/max(e, Ω_D)² (weighted least squares).

Weighted least squares with weights 1/max(e, Ω_D)² is recursive least squares
in which F(k) is divided by ρ = w_{i−1}/w_i before trial i's samples enter;
every eigenvalue of F is kept ≤ κγ, the prior's (no wind-up, and the
forgetting acts on the directions the samples excite; identification.discount).
Within Ω_D, ρ = 1: plain least squares. Sets ``TrialEnd.rho`` (the retraction
discounts its second estimates by the same ρ).
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.identification import discount
from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.trial import TrialEnd

__all__ = ["ErrorWeighting"]


class ErrorWeighting(Stage):
    """Attributes: level (N,) the error level of each instant's last learned sample."""

    name = "error_weighting"

    def __init__(self, omega_d: float, N: int) -> None:
        self.omega_d = omega_d
        self.level = np.full(N, np.nan)

    def before_update(self, host: Host, end: TrialEnd) -> None:
        err, K = end.err, end.K
        level = np.maximum(np.maximum(err[:-1], err[1:]), self.omega_d)  # x(k) → x(k+1)
        prev = self.level[:K]
        rho = np.where(np.isfinite(prev), np.minimum(1.0, (level / prev) ** 2), 1.0)
        forget = rho < 1.0  # ρ = 1 leaves F as it is, bit for bit
        if forget.any():
            F = host.networks.F[:K]
            F[forget] = discount(F[forget], rho[forget], host.networks.gamma)
        self.level[:K] = level
        end.rho = rho

    def state(self) -> dict[str, np.ndarray]:
        return {"error_level": self.level}

    def load(self, state: dict) -> None:
        if "error_level" in state:
            self.level[:] = state["error_level"]
