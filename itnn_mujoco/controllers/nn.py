"""The iterative NN controller of the paper on a robot plant: x = (q, q̇), z = q̇ + Λ q."""

from __future__ import annotations

from typing import Any

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem

__all__ = ["KNOWS", "make_controller"]

KNOWS = "nothing of f, G (its torque limits size the probe)"
"""What the NN controller is given of the model: its weights start at zero; the task
file's γ (F = γ I) and threshold T are chosen by whoever wrote it. With ``probe`` on
(off by default) the floor's metric is measured from the declared torque limits instead
(docs/algorithm.md §9)."""


def make_controller(env: Any, config: ControllerConfig) -> IterativeNNController:
    """The controller for a robot plant: x = (q, q̇), z = q̇ + Λ q (docs/algorithm.md §1)."""
    traj = env.trajectory
    problem = TrackingProblem.for_robot(
        traj.q,
        traj.qd,
        traj.tau,
        config.lambda_vector(traj.q.shape[1]),
        u_max=env.torque_limits,
    )
    return IterativeNNController(problem, config)
