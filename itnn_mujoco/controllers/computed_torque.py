"""Computed torque with the exact model: the best a model-based law can do."""

from __future__ import annotations

from typing import Any

import numpy as np

from itnn_mujoco.controllers.base import BaselineController, positive

__all__ = ["ComputedTorque"]


class ComputedTorque(BaselineController):
    """Computed torque with the exact model (contact-free copy).

        a(k) = q̈_d(k + ½) + K_d (q̇_d(k) − q̇) + K_p (q_d(k) − q)
        u(k) = M(q) a + h(q, q̇) − (passive and friction-loss forces)   (mj_inverse)
        K_p = ω² (1/s²),   K_d = 2ζω (1/s)

    The inverse dynamics runs on a copy of the model with contacts disabled
    (the stiff finger contacts make inverse dynamics through them
    meaningless), all other dofs at their measured state and zero
    acceleration. q̈_d(k + ½) = (q̈_d(k) + q̈_d(k+1))/2 is the desired
    acceleration at the middle of the hold. With the exact model the error
    obeys ë + K_d ė + K_p e = (what the model lacks: the finger contacts and
    the box), so the error is tiny and does not change between trials. It
    is an upper bound to aim at, not a competitor: it knows what the NN
    controller learns.

    Default ω = 60 rad/s, ζ = 1 (ωτ = 0.6), the PD + gravity bandwidth: of
    ω ∈ {10, 25, 40, 60, 80, 100, 120, 150} the error falls to ω = 80 (Jaco
    RMS 1.4e-4 rad at 25, 2.9e-5 at 60, 2.2e-5 at 80) and from 100 on the
    torque chatters at the limits.

    Args:
        env: the arm plant (its :meth:`model_access`).
        omega: rad/s, closed-loop natural frequency ω.
        zeta: damping ratio ζ.
    """

    name = "computed_torque"
    knows = "exact model"

    def __init__(self, env: Any, omega: float = 60.0, zeta: float = 1.0) -> None:
        super().__init__(env)
        self.omega = positive("omega", omega)
        self.zeta = positive("zeta", zeta)
        n = self.problem.n
        self.kp = np.full(n, self.omega**2)
        self.kd = np.full(n, 2 * self.zeta * self.omega)
        self.model = env.model_access()
        qdd = self.trajectory.qdd
        self._qdd_mid = np.vstack([(qdd[:-1] + qdd[1:]) / 2, qdd[-1:]])

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        tr = self.trajectory
        a = self._qdd_mid[k] + self.kd * (tr.qd[k] - qd) + self.kp * (tr.q[k] - q)
        return self.model.inverse_dynamics(q, qd, a)

    def gains(self) -> dict[str, Any]:
        return {"omega": self.omega, "zeta": self.zeta}
