"""Preflight: can the task's motion be tracked at all, before trial 0?

Two checks of the testbed (the controller is never told their results):

1. **Torque demand.** The contact-free inverse dynamics of the planned trajectory
   (``model_access().planned_torque()``, the arm's exact model, payload not
   included), per joint, against the joint's torque limit: a peak above 1 means
   the motion asks a motor for more than it has.
2. **Exact computed torque, one trial.** The model-based reference
   (:class:`~itnn_mujoco.controllers.computed_torque.ComputedTorque`, exact
   contact-free model, the shipped ω) run once on the plant itself, at the task's
   τ, with its limits, contacts and payload. If even it leaves Ω_D (max joint
   error above ``segments.omega_d``), the task cannot be tracked at this τ within
   these limits by the mechanism everything is compared with: the run cannot be
   expected to converge, and the preflight says so with the numbers.

The trial starts from the plant's identical reset, like every trial, so it
leaves the training run that follows unchanged (MuJoCo is deterministic and the
reset restores the whole state).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["Preflight", "preflight"]


@dataclass(frozen=True)
class Preflight:
    """What the preflight measured (units: N·m ratios, rad, s).

    Attributes:
        joint_names: the controlled joints, in order.
        demand: (n,) peak |τ_ID,j| / τ_j,max over the planned motion (contact-free
            inverse dynamics; > 1: the motion asks joint j for more than its limit).
        demand_time: (n,) s, when each joint's peak occurs.
        demand_samples: samples at which some joint's demand exceeds 1.
        samples: samples of the planned motion (N + 1).
        omega_d: rad, Ω_D (the convergence band on the max joint error).
        ct_max_error: rad, max |q_d − q| of one exact computed-torque trial (NaN: not run).
        ct_rms: rad, its RMS joint error.
        ct_joint: the joint of that max error.
        ct_time: s, when it occurs.
        ct_saturated: steps of that trial at which some torque was clipped.
        ct_full: the trial ran the whole trajectory (no fault).
    """

    joint_names: tuple[str, ...]
    demand: np.ndarray
    demand_time: np.ndarray
    demand_samples: int
    samples: int
    omega_d: float
    ct_max_error: float = float("nan")
    ct_rms: float = float("nan")
    ct_joint: str = ""
    ct_time: float = float("nan")
    ct_saturated: int = 0
    ct_full: bool = True

    @property
    def over_limit(self) -> bool:
        """The planned motion asks some joint for more than its torque limit."""
        return bool(np.max(self.demand) > 1.0)

    @property
    def infeasible(self) -> bool:
        """Exact computed torque does not stay within Ω_D (or its trial was cut)."""
        return (not self.ct_full) or bool(self.ct_max_error > self.omega_d)

    def demand_text(self) -> str:
        """Per joint ``name peak×`` for the joints above their limit (all if none is)."""
        idx = np.flatnonzero(self.demand > 1.0)
        idx = idx[np.argsort(-self.demand[idx])]
        return ", ".join(
            f"{self.joint_names[j]} {self.demand[j]:.2f}× at t = {self.demand_time[j]:.2f} s"
            for j in idx
        )

    def message(self) -> str:
        """'' when nothing is wrong, else one line with the numbers."""
        parts = []
        if self.infeasible:
            how = (
                f"exact computed torque leaves Ω_D = {self.omega_d:g} rad: max joint error "
                f"{self.ct_max_error:.3g} rad ({self.ct_joint} at t = {self.ct_time:.2f} s), "
                f"RMS {self.ct_rms:.3g} rad, {self.ct_saturated} saturated steps"
            )
            if not self.ct_full:
                how = "exact computed torque's trial was cut by a fault"
            parts.append(
                how + ": the task cannot be tracked at its τ within these torque limits even "
                "with the exact model, so the run is not expected to converge"
            )
        if self.over_limit:
            j = int(np.argmax(self.demand))
            parts.append(
                f"the planned motion asks for {self.demand[j]:.2f}× the torque limit of "
                f"{self.joint_names[j]} at t = {self.demand_time[j]:.2f} s, and more than a "
                f"limit at {self.demand_samples} of its {self.samples} samples (contact-free "
                f"inverse dynamics of the arm's model, payload not included; per joint: "
                f"{self.demand_text()}): no controller can track it there; slow it "
                "(robot.max_velocity, robot.max_acceleration) or check the model's torque "
                "limits and gravity"
            )
        return "; ".join(parts)


def preflight(env: Any, omega_d: float, *, computed_torque: bool = True) -> Preflight | None:
    """Measure the task's torque demand and (optionally) one exact computed-torque trial.

    Args:
        env: a MuJoCo plant with ``model_access()`` (``make_environment``); other
            plants (no model to compute torques from) give None.
        omega_d: rad, Ω_D of the run's controller (``segments.omega_d``).
        computed_torque: also run the computed-torque trial (about one trial's time).
    """
    if not hasattr(env, "model_access"):
        return None
    traj, tau = env.trajectory, env.tau
    limits = np.asarray(env.torque_limits, float)
    ratio = np.abs(env.model_access().planned_torque()) / limits  # (N+1, n)
    names = tuple(traj.joint_names)
    out: dict[str, Any] = {
        "joint_names": names,
        "demand": ratio.max(axis=0),
        "demand_time": ratio.argmax(axis=0) * tau,
        "demand_samples": int(np.count_nonzero(ratio.max(axis=1) > 1.0)),
        "samples": int(ratio.shape[0]),
        "omega_d": float(omega_d),
    }
    if computed_torque:
        from itnn_mujoco.controllers.computed_torque import ComputedTorque
        from itnn_mujoco.training.loop import run_trial

        _, rec, cap = run_trial(env, ComputedTorque(env), learn=False, capture=True)
        err = np.abs(cap.q_des - cap.q)
        k, j = np.unravel_index(int(np.argmax(err)), err.shape)
        out.update(
            ct_max_error=float(rec.max_joint_error),
            ct_rms=float(rec.rms_joint_error),
            ct_joint=names[j],
            ct_time=float(k * tau),
            ct_saturated=int(rec.saturated),
            ct_full=bool(rec.full and not rec.fault),
        )
    return Preflight(**out)
