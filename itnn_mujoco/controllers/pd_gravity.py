"""PD feedback with the model's gravity torque: the simplest model-based arm controller."""

from __future__ import annotations

from typing import Any

import numpy as np

from itnn_mujoco.controllers.base import BaselineController, positive

__all__ = ["PDGravity"]


class PDGravity(BaselineController):
    """PD feedback with exact gravity compensation (the model's g(q) only).

        u(k) = K_p (q_d(k) − q) + K_d (q̇_d(k) − q̇) + g(q)
        K_p = ω² m_j (N·m/rad),   K_d = 2ζω m_j (N·m·s/rad)

    g(q) from the contact-free model (``mj_rne`` with zero velocity and
    acceleration), m_j the diagonal of M(q_d(0)) (armature included): it
    knows the gravity model and the inertia diagonal. Each joint, seen as the
    inertia m_j, becomes a critically damped (ζ = 1) second-order loop of
    bandwidth ω; what is left (the inertia coupling, Coriolis, friction
    loss 2 / 1 N·m, the box) shows up as a tracking error ∝ 1/ω². It does
    not learn: every trial is the same.

    Default ω = 60 rad/s, ζ = 1 (ωτ = 0.6 at τ = 10 ms, K_d τ / m_j = 1.2): on
    the Jaco K_p ≈ 1.6e4 N·m/rad and K_d ≈ 5.2e2 N·m·s/rad on the large
    joints (2.4e2 on the small), on the two-link K_p = 8.1e2 / 2.5e2 N·m/rad. The
    sweep ω ∈ {10, 15, 20, 30, 40, 60, 80, 100, 120, 150} (one trial each)
    showed the error falling ≈ 1/ω² up to 60 on both tasks (Jaco RMS 1.5e-3
    rad at 20, 1.7e-4 at 60; two-link 8.1e-3, 9.1e-4); at 80 the two-link
    already hits its torque limits (57 saturated steps) and from 100 on both
    chatter at the limits (the sampled loop's stability edge, 2ζωτ → 2).
    60 is the stiffest the 10 ms loop takes on both tasks.

    Args:
        env: the arm plant (its :meth:`model_access`).
        omega: rad/s, per-joint bandwidth ω.
        zeta: damping ratio ζ.
    """

    name = "pd_gravity"
    knows = "gravity model, diag M(q_d(0))"

    def __init__(self, env: Any, omega: float = 60.0, zeta: float = 1.0) -> None:
        super().__init__(env)
        self.omega = positive("omega", omega)
        self.zeta = positive("zeta", zeta)
        self.model = env.model_access()
        m = self.model.joint_inertia()
        self.kp = self.omega**2 * m
        self.kd = 2 * self.zeta * self.omega * m

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (n,), N·m, the torque that holds the arm still at q."""
        return self.model.gravity(q)

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        tr = self.trajectory
        return self.kp * (tr.q[k] - q) + self.kd * (tr.qd[k] - qd) + self.gravity(q)

    def gains(self) -> dict[str, Any]:
        return {"omega": self.omega, "zeta": self.zeta}
