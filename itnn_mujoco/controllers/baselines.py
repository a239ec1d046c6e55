"""Baseline controllers that run through the same runner and environment as the NN controller.

Every baseline speaks the protocol :func:`itnn_mujoco.training.runner.run_trial` uses
(``start_trial() -> horizon``, ``act(k, x) -> u``, ``observe(k, u, x) ->
stop``, ``end_trial(learn=, reached=) -> TrialReport``, ``iteration``,
``problem``, ``state_dict()`` / ``load_state_dict()``), so one loop drives
all of them on the same task, from the same identical reset::

    env = make_environment("jaco_pick_place")
    ctrl = make_baseline("arimoto_ilc", env)
    for _ in range(50):
        report, record, _ = run_trial(env, ctrl)

x = (q, q̇) (2n,), e = q_d − q (rad), u the joint torques (N·m), held for τ.

=====================  ========================================  =========
name                   law                                       learns
=====================  ========================================  =========
``pd_gravity``         PD + exact gravity (model: g(q))          no
``computed_torque``    inverse dynamics of the exact model       no
``arimoto_ilc``        PD feedback + PD-type ILC feedforward     iterations
``adaptive_rbf``       Slotine–Li adaptive RBF network           time
=====================  ========================================  =========

The unmodified law (11) of the paper is the NN controller with
``modification = False``: :func:`law11_controller`.

Gains are scaled per joint by the diagonal of the mass matrix at q_d(0)
(armature included; the Jaco's ≈ 4.3 / 2.0 kg·m²), written m_j below, so one
bandwidth ω (rad/s) means the same closed loop on every joint and task. The
defaults came from a sweep on both shipped tasks (see ``docs/compare``).
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np
from scipy import signal

from itnn_mujoco.controllers.reference import ComputedTorque, PDGravity
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem, TrialReport
from itnn_mujoco.errors import ConfigError

__all__ = [
    "BASELINES",
    "AdaptiveRBF",
    "ArimotoILC",
    "BaselineController",
    "ComputedTorqueBaseline",
    "PDGravityBaseline",
    "joint_inertia",
    "law11_controller",
    "make_baseline",
]


def joint_inertia(env: Any) -> np.ndarray:
    """m_j (n,), kg·m²: diagonal of M(q_d(0)) of the controlled joints (armature included)."""
    env.reset()
    return np.diag(env.mass_matrix()).copy()


def _positive(name: str, value: float) -> float:
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(name, value, "a positive number")
    return float(value)


class BaselineController(abc.ABC):
    """The runner's controller protocol for a torque-driven arm along its trajectory.

    Subclasses give the torque (:meth:`torque`) and, if they learn, what a
    finished trial teaches them (:meth:`_finish`). Trials always run the full
    horizon N: there is no segmentation, nothing stops a trial but a fault
    the runner detects (NaN, MuJoCo instability).

    Args:
        env: the environment (its trajectory, τ, torque limits, model).
    """

    name: str = "baseline"
    learns: bool = False

    def __init__(self, env: Any) -> None:
        traj = env.trajectory
        self.env = env
        self.trajectory = traj
        n = traj.q.shape[1]
        # Λ only defines the output z; baselines use x_d and the error on q
        self.problem = TrackingProblem.for_robot(traj.q, traj.qd, traj.tau, np.ones(n))
        self.limits = np.asarray(env.torque_limits, float).copy()
        self.iteration = 0
        self._trial: dict | None = None

    # ------------------------------------------------------------ protocol
    def start_trial(self) -> int:
        N, n, m = self.problem.N, self.problem.n, self.problem.m
        self._trial = {
            "x": np.zeros((N + 1, m)),
            "u": np.zeros((N, n)),
            "err": np.zeros(N + 1),
            "reached": 0,
        }
        return N

    def act(self, k: int, x: np.ndarray) -> np.ndarray:
        self._trial["x"][k] = x
        n = self.problem.n
        return self.torque(k, x[:n], x[n:])

    def observe(self, k: int, u_applied: np.ndarray, x_next: np.ndarray) -> bool:
        tr = self._trial
        n = self.problem.n
        tr["u"][k] = u_applied
        tr["x"][k + 1] = x_next
        tr["err"][k + 1] = float(np.max(np.abs(x_next[:n] - self.problem.x_d[k + 1, :n])))
        tr["reached"] = k + 1
        return False

    def end_trial(self, *, learn: bool = True, reached: int | None = None) -> TrialReport:
        tr = self._trial
        if tr is None:
            raise RuntimeError("end_trial() without start_trial()")
        K = tr["reached"] if reached is None else min(reached, tr["reached"])
        n = self.problem.n
        updated = self._finish(tr["x"][: K + 1], tr["u"][:K], learn)
        report = TrialReport(
            iteration=self.iteration,
            horizon=self.problem.N,
            reached=K,
            stopped=False,
            x=tr["x"][: K + 1].copy(),
            u=tr["u"][:K].copy(),
            error=tr["err"][: K + 1].copy(),
            p=np.full(K, n),
            sigma_min=np.zeros(K),
            bound=np.zeros(K),
            absdet=np.zeros(K),
            updated=updated,
            events=[],
        )
        if learn:
            self.iteration += 1
        self._trial = None
        return report

    # ------------------------------------------------------------ subclass
    @abc.abstractmethod
    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """u (n,), N·m, at instant k from q (n,) rad and q̇ (n,) rad/s."""

    def _finish(self, x: np.ndarray, u: np.ndarray, learn: bool) -> np.ndarray:
        """End of a trial with states x (K+1, 2n) and applied torques u (K, n).

        Learn from it (``learn``), or leave the controller as it was before
        the trial (a frozen evaluation trial). Returns the (K,) bool mask of
        the instants that changed what the controller knows.
        """
        return np.zeros(u.shape[0], bool)

    def gains(self) -> dict[str, Any]:
        """The gains, as a plain mapping (for tables and result configs)."""
        return {}

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"iteration": np.array(self.iteration)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        self.iteration = int(state["iteration"])


class PDGravityBaseline(BaselineController):
    """PD feedback with exact gravity compensation (the model's g(q) only).

        u(k) = K_p (q_d(k) − q) + K_d (q̇_d(k) − q̇) + g(q)
        K_p = ω² m_j (N·m/rad),   K_d = 2ζω m_j (N·m·s/rad)

    g(q) is the contact-free model's gravity torque
    (:class:`~itnn_mujoco.controllers.reference.PDGravity`). Each joint, seen as the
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
        env: the environment.
        omega: rad/s, per-joint bandwidth ω.
        zeta: damping ratio ζ.
    """

    name = "pd_gravity"

    def __init__(self, env: Any, omega: float = 60.0, zeta: float = 1.0) -> None:
        super().__init__(env)
        self.omega = _positive("omega", omega)
        self.zeta = _positive("zeta", zeta)
        self._ref = PDGravity(env, omega=self.omega, zeta=self.zeta)

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._ref.torque(k, q, qd)

    def gains(self) -> dict[str, Any]:
        return {"omega": self.omega, "zeta": self.zeta}


class ComputedTorqueBaseline(BaselineController):
    """Computed torque with the exact model (contact-free copy).

        a(k) = q̈_d(k + ½) + K_d (q̇_d(k) − q̇) + K_p (q_d(k) − q)
        u(k) = M(q) a + h(q, q̇) − (passive and friction-loss forces)   (mj_inverse)
        K_p = ω² (1/s²),   K_d = 2ζω (1/s)

    The best a model can do: with the exact model the error obeys
    ë + K_d ė + K_p e = (what the model lacks: the finger contacts and the
    box), so the error is tiny and does not change between trials
    (:class:`~itnn_mujoco.controllers.reference.ComputedTorque`). It is an upper bound
    to aim at, not a competitor: it knows what the NN controller learns.

    Default ω = 60 rad/s, ζ = 1 (ωτ = 0.6), the PD + gravity bandwidth: of
    ω ∈ {10, 25, 40, 60, 80, 100, 120, 150} the error falls to ω = 80 (Jaco
    RMS 1.4e-4 rad at 25, 2.9e-5 at 60, 2.2e-5 at 80) and from 100 on the
    torque chatters at the limits.

    Args:
        env: the environment.
        omega: rad/s, closed-loop natural frequency ω.
        zeta: damping ratio ζ.
    """

    name = "computed_torque"

    def __init__(self, env: Any, omega: float = 60.0, zeta: float = 1.0) -> None:
        super().__init__(env)
        self.omega = _positive("omega", omega)
        self.zeta = _positive("zeta", zeta)
        self._ref = ComputedTorque(env, omega=self.omega, zeta=self.zeta)

    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        return self._ref.torque(k, q, qd)

    def gains(self) -> dict[str, Any]:
        return {"omega": self.omega, "zeta": self.zeta}


class ArimotoILC(BaselineController):
    """PD-type (Arimoto) iterative learning control of the feedforward torque.

    Current-iteration feedback plus previous-iteration learning, model-free
    (no gravity compensation: the feedforward learns it):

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
    learns = True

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
        self.omega = _positive("omega", omega)
        self.zeta = _positive("zeta", zeta)
        self.rho = _positive("rho", rho)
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
        m = joint_inertia(env)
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


class AdaptiveRBF(BaselineController):
    """Online adaptive RBF network controller (Slotine–Li sliding variable).

        e = q_d − q,   s = ė + Λ e                         (rad/s)
        u(k) = Ŵᵀ φ(x(k)) + K_D s(k)                        (N·m)
        Ŵ̇ = Γ φ(x) sᵀ − σ Ŵ                                (along time)
        Ŵ(k+1) = Ŵ(k) + τ (Γ φ(x(k)) s(k)ᵀ − σ Ŵ(k))       (Euler, every step)

    Ŵ ∈ R^{P×n}; φ(x) ∈ R^P are normalised Gaussian RBFs (they sum to one)
    of the scaled state ξ = (q / s_q, q̇ / s_v), centred at points of the
    desired trajectory ``spacing`` apart in ξ (:func:`rbf_centres`), width
    ``width`` × spacing. The network stands for the whole unknown torque
    M q̈_r + C q̇_r + g + friction (q̇_r = q̇_d + Λ e), learned from nothing:
    no model enters. With the Lyapunov function ½ sᵀ M s + ½ tr(W̃ᵀ Γ⁻¹ W̃)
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
    learns = True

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
        self.omega = _positive("omega", omega)
        self.gamma = _positive("gamma", gamma)
        self.sigma = float(sigma)
        if self.sigma < 0:
            raise ConfigError("sigma", sigma, "a leak rate ≥ 0 (1/s)")
        self.scale_q = _positive("scale_q", scale_q)
        self.scale_v = _positive("scale_v", scale_v)
        self.spacing = _positive("spacing", spacing)
        self.width = _positive("width", width)
        traj = self.trajectory
        n = traj.q.shape[1]
        m = joint_inertia(env)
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


BASELINES: dict[str, type[BaselineController]] = {
    cls.name: cls for cls in (PDGravityBaseline, ComputedTorqueBaseline, ArimotoILC, AdaptiveRBF)
}
"""The baselines by name."""


def make_baseline(name: str, env: Any, **gains: Any) -> BaselineController:
    """A baseline by name, with its default gains unless given.

    Raises:
        ConfigError: unknown name (the message lists the valid ones) or a bad gain.
    """
    if name not in BASELINES:
        raise ConfigError("baseline", name, "one of " + ", ".join(BASELINES))
    try:
        return BASELINES[name](env, **gains)
    except TypeError as exc:
        raise ConfigError(f"baseline {name}", gains, f"gains it takes ({exc})") from None


def law11_controller(
    env: Any, config: ControllerConfig, state: dict[str, np.ndarray] | None = None
) -> IterativeNNController:
    """The paper's unmodified law (11): the NN controller with ``modification = False``.

        u(k, i) = Ĝ⁻¹ ( (z_d(k+1) − z(k, i))/τ − f̂ + K e(k+1, i−1) ),  Ĝ = Ŵ_gᵀ Φ

    From zero weights Ĝ = 0 is singular at k = 0: no control can be
    computed, the runner records the fault "singular coupling at k=0", the
    trial has no sample to learn from, and every later trial is the same.
    That is the paper's point. ``state`` (a ``state_dict()`` of a controller
    trained with law (25)) starts it from trained weights instead.
    """
    from itnn_mujoco.training.runner import make_controller

    ctrl = make_controller(env, config.replace(modification=False))
    if state is not None:
        ctrl.load_state_dict(state)
    return ctrl
