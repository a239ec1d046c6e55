"""Online adaptive RBF network control (Slotine–Li sliding variable)."""

from __future__ import annotations

from typing import Any

import numpy as np

from itnn_mujoco.controllers.base import LearningBaseline, positive
from itnn_mujoco.errors import ConfigError

__all__ = ["AdaptiveRBF", "rbf_centres"]


def rbf_centres(q: np.ndarray, qd: np.ndarray, scale: np.ndarray, spacing: float) -> np.ndarray:
    """Centres along a trajectory, ``spacing`` apart in the scaled state ξ = x / scale.

    Walks the samples in order and keeps one whenever it is at least
    ``spacing`` from every centre kept so far (the first and last sample
    always start and close the walk). Returns (P, 2n) centres in ξ units.
    """
    xi = np.hstack([q, qd]) / scale
    centres = [xi[0]]
    for p in xi[1:]:
        if np.min(np.linalg.norm(np.asarray(centres) - p, axis=1)) >= spacing:
            centres.append(p)
    if np.min(np.linalg.norm(np.asarray(centres[:-1]) - xi[-1], axis=1)) > 0.5 * spacing:
        centres.append(xi[-1])
    return np.asarray(centres)


class AdaptiveRBF(LearningBaseline):
    """Online adaptive RBF network controller (Slotine–Li sliding variable).

        e = q_d − q,   s = ė + Λ e                         (rad/s)
        u(k) = Ŵᵀ φ(x(k)) + K_D s(k)                        (N·m)
        Ŵ̇ = Γ φ(x) sᵀ − σ Ŵ                                (along time)
        Ŵ(k+1) = Ŵ(k) + τ (Γ φ(x(k)) s(k)ᵀ − σ Ŵ(k))       (Euler, every step)

    Ŵ ∈ R^{P×n}; φ(x) ∈ R^P are normalised Gaussian RBFs (they sum to one)
    of the scaled state ξ = (q / s_q, q̇ / s_v), centred at points of the
    desired trajectory ``spacing`` apart in ξ (:func:`rbf_centres`), width
    ``width`` × spacing. The network stands for the whole unknown torque
    M q̈_r + C q̇_r + g + friction (q̇_r = q̇_d + Λ e), learned from nothing;
    of the model only the inertia diagonal m_j = diag M(q_d(0)) enters, in
    the gains. With the Lyapunov function ½ sᵀ M s + ½ tr(W̃ᵀ Γ⁻¹ W̃)
    the update makes s bounded and, without the leak σ and with an exact
    network, s → 0; σ (the σ-modification, 1/s) keeps the weights bounded
    against the network's approximation error. No robust (sign) term.

    The weights carry over from trial to trial (they are not reset): the
    trial repeats the same path through the same centres, so the error falls
    along time and along the trials. A frozen trial (``learn = False``)
    restores the weights it started with.

    Gains, per joint: K_D = 2 ω m_j (N·m·s/rad) with Λ = ω / 2 (1/s), i.e.
    the same PD as the other baselines (K_p = K_D Λ = ω² m_j);
    Γ_j = γ_a m_j (N·m·s/rad per unit φ), a leak σ (1/s). The update then
    acts like an integral of s with gain ≈ γ_a m_j per active centre.
    Defaults: ω = 60 rad/s (K_D ≈ 5.2e2 N·m·s/rad on the Jaco's large
    joints, Λ = 30 1/s), γ_a = 1000 1/s², σ = 1e-3 1/s, s_q = 0.1 rad,
    s_v = 0.2 rad/s, spacing 0.25, width 1 (167 centres on the Jaco, 211 on
    the two-link). Sweep (40 trials; 150 for the finalists on the two-link):
    γ_a ∈ {100, 300, 1000, 3000, 10000}, σ ∈ {0, 1e-3, 1e-2}, spacing ∈ {1,
    0.5, 0.25}, ω ∈ {20, 60}. The stiffer feedback and finer centres lowered
    the floor most (Jaco RMS 2.8e-4 rad with ω = 20, spacing 1; 2.9e-5 with
    ω = 60, spacing 0.25). γ_a = 3000 learns faster but its weights drift and
    the error grows again after ≈ 60 trials on the two-link (σ = 1e-2 does
    not stop it); γ_a = 10000 diverges. σ = 1e-2 leaves a 3–6× larger error.

    Args:
        env: the environment.
        omega: rad/s, PD bandwidth ω (K_D = 2ω m_j, Λ = ω/2).
        gamma: γ_a (1/s²), adaptation gain per unit of m_j.
        sigma: σ ≥ 0 (1/s), leak of the σ-modification.
        scale_q, scale_v: s_q (rad), s_v (rad/s), the state's scales.
        spacing: distance of the centres in scaled units.
        width: Gaussian width in units of the spacing.
    """

    name = "adaptive_rbf"
    knows = "diag M(q_d(0))"

    def __init__(
        self,
        env: Any,
        omega: float = 60.0,
        gamma: float = 1000.0,
        sigma: float = 1e-3,
        scale_q: float = 0.1,
        scale_v: float = 0.2,
        spacing: float = 0.25,
        width: float = 1.0,
    ) -> None:
        super().__init__(env)
        self.omega = positive("omega", omega)
        self.gamma = positive("gamma", gamma)
        self.sigma = float(sigma)
        if self.sigma < 0:
            raise ConfigError("sigma", sigma, "a leak rate ≥ 0 (1/s)")
        self.scale_q = positive("scale_q", scale_q)
        self.scale_v = positive("scale_v", scale_v)
        self.spacing = positive("spacing", spacing)
        self.width = positive("width", width)
        traj = self.trajectory
        n = traj.q.shape[1]
        m = env.model_access().joint_inertia()
        self.Lambda = np.full(n, self.omega / 2)
        self.kD = 2 * self.omega * m
        self.Gamma = self.gamma * m  # (n,): Γ = diag over the outputs
        self._scale = np.concatenate([np.full(n, self.scale_q), np.full(n, self.scale_v)])
        self.centres = rbf_centres(traj.q, traj.qd, self._scale, self.spacing)  # (P, 2n)
        self._inv_2w2 = 1.0 / (2 * (self.width * self.spacing) ** 2)
        self.W = np.zeros((len(self.centres), n))  # (P, n) N·m
        self._W0 = self.W.copy()
        self._q_d, self._qd_d = traj.q, traj.qd
        self._tau = traj.tau

    @property
    def n_centres(self) -> int:
        return len(self.centres)

    def basis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """φ(x) (P,): normalised Gaussians of the scaled state."""
        xi = np.concatenate([q, qd]) / self._scale
        d2 = np.sum((self.centres - xi) ** 2, axis=1)
        g = np.exp(-(d2 - d2.min()) * self._inv_2w2)  # shifted: no underflow far away
        return g / g.sum()

    def start_trial(self) -> int:
        self._W0 = self.W.copy()
        return super().start_trial()

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        s = (self._qd_d[k] - qd) + self.Lambda * (self._q_d[k] - q)
        phi = self.basis(q, qd)
        u = self.W.T @ phi + self.kD * s
        # adapt along time with this step's φ and s (Euler over the hold τ)
        self.W += self._tau * (np.outer(phi, self.Gamma * s) - self.sigma * self.W)
        return u

    def _finish(self, x: np.ndarray, u: np.ndarray, learn: bool) -> np.ndarray:
        if not learn:
            self.W[...] = self._W0
            return np.zeros(u.shape[0], bool)
        return np.ones(u.shape[0], bool)  # adapted online at every step

    def gains(self) -> dict[str, Any]:
        return {
            "omega": self.omega,
            "gamma": self.gamma,
            "sigma": self.sigma,
            "scale_q": self.scale_q,
            "scale_v": self.scale_v,
            "spacing": self.spacing,
            "width": self.width,
            "centres": self.n_centres,
        }

    def state_dict(self) -> dict[str, np.ndarray]:
        return {**super().state_dict(), "W": self.W.copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        if np.shape(state["W"]) != self.W.shape:
            raise ValueError(f"W: shape {np.shape(state['W'])}, expected {self.W.shape}")
        self.W[...] = state["W"]
        super().load_state_dict(state)
