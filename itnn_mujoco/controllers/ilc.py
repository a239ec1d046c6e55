"""Arimoto PD-type iterative learning control of the feedforward torque."""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy import signal

from itnn_mujoco.controllers.base import LearningBaseline, positive
from itnn_mujoco.errors import ConfigError

__all__ = ["ArimotoILC"]


class ArimotoILC(LearningBaseline):
    """PD-type (Arimoto) iterative learning control of the feedforward torque.

    Current-iteration feedback plus previous-iteration learning; no gravity
    compensation (the feedforward learns it). It knows the inertia diagonal
    m_j = diag M(q_d(0)) of the model, for its gains:

        u(k, i)      = u_ff(k, i) + K_p e(k, i) + K_d ė(k, i)
        u_ff(k, i+1) = Q[ u_ff(k, i) + Γ_p e(k+1, i) + Γ_d ė(k+1, i) ],   u_ff(·, 0) = 0

        K_p = ω² m_j (N·m/rad),          K_d = 2ζω m_j (N·m·s/rad)
        Γ_d = ρ m_j / τ (N·m·s/rad),     Γ_p = λ_L Γ_d (N·m/rad)

    e(k+1) is the first sample u_ff(k) acts on (relative degree one in q̇):
    a torque step δu held for τ changes q̇(k+1) by ≈ τ δu / m_j, so ρ = 1
    would cancel the velocity error of the first Markov parameter in one
    iteration, and ρ < 1 learns that fraction of it per trial. Γ_p = λ_L Γ_d
    learns on ė + λ_L e, the same filtered error as the NN's z = q̇ + Λ q.
    Q is a zero-phase Butterworth low-pass (``scipy.signal.filtfilt``, order
    ``q_order``, cut-off ``q_cutoff`` Hz) along k: it keeps the learning
    transient from growing at high frequency (the monotone-convergence
    condition ‖Q(I − LP)‖ < 1 need only hold below the cut-off) at the price
    of a residual error above it. u_ff is kept within the torque limits
    (anti-windup).

    Defaults: ω = 60 rad/s, ζ = 1 (the PD + gravity feedback, without g),
    ρ = 1, λ_L = 10 1/s, f_c = 10 Hz, order 2. On the Jaco: Γ_d ≈ 4.3e2
    N·m·s/rad and Γ_p ≈ 4.3e3 N·m/rad on the large joints. Sweep (both
    tasks, 50–60 trials): with ω = 20 ρ = 1 diverges and ρ ≤ 0.5 converges;
    with ω = 60 ρ ≤ 1.5 converges and ρ = 2 leaves a 4× larger error with
    torque chatter on the two-link, so ρ = 1 keeps a margin of 2. f_c ∈ {5,
    10, 20, 40, 49} Hz barely matters: the error floor (two-link ≈ 2.7e-4
    rad, Jaco ≈ 4.2e-5 rad RMS) is set by λ_L, not by Q. At the floor
    ė ≈ −λ_L e at the samples: the learning zeroes ė + λ_L e there, and what
    is left is consistent with an error ≈ τ² q⃛_d / λ_L from the torque being
    held constant over τ while the desired acceleration moves; λ_L = 30 with ρ =
    0.25 (ω = 20) reached 1.1e-4 / 1.6e-5 rad but only after 40–60 trials,
    and λ_L ≥ 30 with ρ ≥ 0.5 diverged. λ_L = 10 equals the NN's Λ: both learn
    on the same filtered error.

    Args:
        env: the environment.
        omega, zeta: the PD feedback's bandwidth (rad/s) and damping ratio.
        rho: learning rate ρ (dimensionless, 0 < ρ ≤ 2).
        lambda_l: λ_L (1/s), weight of the position error in the learning.
        q_cutoff: Q-filter cut-off (Hz), below the Nyquist frequency 1/(2τ).
        q_order: Q-filter order (applied twice: forward and backward).
    """

    name = "arimoto_ilc"
    knows = "diag M(q_d(0))"

    def __init__(
        self,
        env: Any,
        omega: float = 60.0,
        zeta: float = 1.0,
        rho: float = 1.0,
        lambda_l: float = 10.0,
        q_cutoff: float = 10.0,
        q_order: int = 2,
    ) -> None:
        super().__init__(env)
        tau = self.problem.tau
        self.omega = positive("omega", omega)
        self.zeta = positive("zeta", zeta)
        self.rho = positive("rho", rho)
        if self.rho > 2:
            raise ConfigError("rho", rho, "a learning rate in (0, 2]")
        self.lambda_l = float(lambda_l)
        if self.lambda_l < 0:
            raise ConfigError("lambda_l", lambda_l, "a number ≥ 0 (1/s)")
        nyquist = 0.5 / tau
        if not 0 < q_cutoff < nyquist:
            raise ConfigError("q_cutoff", q_cutoff, f"a frequency in (0, {nyquist:g}) Hz")
        if not (isinstance(q_order, int) and 1 <= q_order <= 8):
            raise ConfigError("q_order", q_order, "an integer in 1..8")
        self.q_cutoff, self.q_order = float(q_cutoff), q_order
        m = env.model_access().joint_inertia()
        self.kp = self.omega**2 * m
        self.kd = 2 * self.zeta * self.omega * m
        self.gamma_d = self.rho * m / tau
        self.gamma_p = self.lambda_l * self.gamma_d
        self._b, self._a = signal.butter(q_order, q_cutoff / nyquist)
        self.u_ff = np.zeros((self.problem.N, self.problem.n))  # (N, n) N·m
        traj = self.trajectory
        self._q_d, self._qd_d = traj.q, traj.qd

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self.u_ff[k] + self.kp * (self._q_d[k] - q) + self.kd * (self._qd_d[k] - qd)

    def _finish(self, x: np.ndarray, u: np.ndarray, learn: bool) -> np.ndarray:
        K, n = u.shape
        if not learn or K == 0:
            return np.zeros(K, bool)
        e = self._q_d[1 : K + 1] - x[1:, :n]  # e(k+1, i), (K, n)
        ed = self._qd_d[1 : K + 1] - x[1:, n:]  # ė(k+1, i)
        new = self.u_ff[:K] + self.gamma_p * e + self.gamma_d * ed
        if K > 3 * (max(len(self._a), len(self._b)) + 1):
            new = signal.filtfilt(self._b, self._a, new, axis=0)
        self.u_ff[:K] = np.clip(new, -self.limits, self.limits)
        return np.ones(K, bool)

    def gains(self) -> dict[str, Any]:
        return {
            "omega": self.omega,
            "zeta": self.zeta,
            "rho": self.rho,
            "lambda_l": self.lambda_l,
            "q_cutoff": self.q_cutoff,
            "q_order": self.q_order,
        }

    def state_dict(self) -> dict[str, np.ndarray]:
        return {**super().state_dict(), "u_ff": self.u_ff.copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        if np.shape(state["u_ff"]) != self.u_ff.shape:
            raise ValueError(f"u_ff: shape {np.shape(state['u_ff'])}, expected {self.u_ff.shape}")
        self.u_ff[...] = state["u_ff"]
        super().load_state_dict(state)
