"""A controller of your own, outside the package: PD feedback plus a D-type ILC.

Written against the public protocol only (docs/controllers.md): the trial loop
calls ``start_trial``, then ``act`` / ``observe`` at every instant, then
``end_trial``; ``state_dict`` / ``load_state_dict`` make it checkpointable (it
learns), ``gains`` goes into the run's summary. From the plant it reads the
planned trajectory, the control period, the torque limits and one thing of the
model (``ModelAccess.joint_inertia``: the inertia diagonal m_j, to scale the
gains per joint)::

    u(k, i)      = u_ff(k, i) + K_p e(k, i) + K_d ė(k, i)
    u_ff(k, i+1) = S[(1 − β) u_ff(k, i) + Γ (ė(k+1, i) + λ e(k+1, i))],   u_ff(·, 0) = 0

    K_p = ω² m_j,  K_d = 2ζω m_j,  Γ = ρ m_j / τ

S is a centred moving average over ``smooth`` samples (a crude Q-filter), β a
forgetting factor. Run it like any shipped controller::

    itnn train two_link --controller examples/pd_ilc.py:pd_ilc --iterations 30
    itnn compare two_link --controllers nn_tuned,arimoto_ilc,examples/pd_ilc.py:pd_ilc
    itnn sweep suite-short --controller examples/pd_ilc.py:pd_ilc --workers 1

(an import path ``mypkg.pd_ilc:pd_ilc`` works the same once it is importable,
and an installed package can name it in the ``itnn_mujoco.controllers`` entry
point group: docs/controllers.md).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np


@dataclasses.dataclass
class TrialReport:
    """What a trial reports to the loop (the loop's ``Report`` protocol)."""

    iteration: int
    horizon: int
    reached: int
    stopped: bool = False
    events: tuple = ()
    updated: int = 0

    @property
    def n_updated(self) -> int:
        return self.updated


class PDILC:
    """PD feedback + D-type ILC with forgetting and a moving-average filter (see module)."""

    def __init__(
        self,
        env: Any,
        omega: float = 60.0,
        zeta: float = 1.0,
        rho: float = 0.5,
        lam: float = 10.0,
        beta: float = 0.0,
        smooth: int = 5,
    ) -> None:
        if not (omega > 0 and zeta > 0 and 0 < rho <= 2 and lam >= 0 and 0 <= beta < 1):
            raise ValueError(
                f"pd_ilc: omega={omega}, zeta={zeta}, rho={rho}, lam={lam}, beta={beta}: "
                "expected omega, zeta > 0, 0 < rho <= 2, lam >= 0, 0 <= beta < 1"
            )
        if not (isinstance(smooth, int) and smooth >= 1 and smooth % 2 == 1):
            raise ValueError(f"pd_ilc: smooth={smooth}: expected an odd integer >= 1")
        traj = env.trajectory
        self.q_d, self.qd_d = np.asarray(traj.q), np.asarray(traj.qd)  # (N+1, n)
        self.tau = float(traj.tau)
        self.N, self.n = self.q_d.shape[0] - 1, self.q_d.shape[1]
        self.limits = np.asarray(env.torque_limits, float)
        m = env.model_access().joint_inertia()  # (n,) kg·m²
        self.kp, self.kd = omega**2 * m, 2 * zeta * omega * m
        self.gamma = rho * m / self.tau
        self.params = dict(omega=omega, zeta=zeta, rho=rho, lam=lam, beta=beta, smooth=smooth)
        self.u_ff = np.zeros((self.N, self.n))
        self.iteration = 0
        self._x = np.zeros((self.N + 1, 2 * self.n))
        self._reached = 0

    # the loop's protocol ------------------------------------------------
    def start_trial(self) -> int:
        self._x[:] = 0.0
        self._reached = 0
        return self.N

    def act(self, k: int, x: np.ndarray) -> np.ndarray:
        self._x[k] = x
        q, qd = x[: self.n], x[self.n :]
        return self.u_ff[k] + self.kp * (self.q_d[k] - q) + self.kd * (self.qd_d[k] - qd)

    def observe(self, k: int, u_applied: np.ndarray, x_next: np.ndarray) -> bool:
        self._x[k + 1] = x_next
        self._reached = k + 1
        return False  # never stops a trial

    def end_trial(self, *, learn: bool = True, reached: int | None = None) -> TrialReport:
        K = self._reached if reached is None else min(reached, self._reached)
        report = TrialReport(self.iteration, self.N, K)
        if learn and K > 0:
            x = self._x[1 : K + 1]
            e = self.q_d[1 : K + 1] - x[:, : self.n]  # e(k+1, i), (K, n)
            ed = self.qd_d[1 : K + 1] - x[:, self.n :]
            p = self.params
            new = (1 - p["beta"]) * self.u_ff[:K] + self.gamma * (ed + p["lam"] * e)
            w = p["smooth"]
            if w > 1 and K >= w:
                pad = np.pad(new, ((w // 2, w // 2), (0, 0)), mode="edge")
                kernel = np.ones(w) / w
                new = np.stack([np.convolve(pad[:, j], kernel, "valid") for j in range(self.n)], 1)
            self.u_ff[:K] = np.clip(new, -self.limits, self.limits)  # anti-windup
            report.updated = K
        if learn:
            self.iteration += 1
        return report

    # checkpoints and tables ---------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        return {"iteration": np.array(self.iteration), "u_ff": self.u_ff.copy()}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        u_ff = np.asarray(state["u_ff"], float)
        if u_ff.shape != self.u_ff.shape:
            raise ValueError(f"u_ff: shape {u_ff.shape}, expected {self.u_ff.shape}")
        self.u_ff[...] = u_ff
        self.iteration = int(state["iteration"])

    def gains(self) -> dict[str, Any]:
        return dict(self.params)


def pd_ilc(env: Any, **gains: Any) -> PDILC:
    """The factory ``itnn`` calls: ``pd_ilc(env, **gains)`` → a controller."""
    return PDILC(env, **gains)


pd_ilc.label = "PD + D-type ILC (examples/pd_ilc.py)"
pd_ilc.knows = "diag M(q_d(0))"
pd_ilc.learns = True
