"""The iterative NN controller of the paper on a robot plant: x = (q, q̇), z = q̇ + Λ q."""

from __future__ import annotations

from typing import Any

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem

__all__ = ["KNOWS", "make_controller"]

KNOWS = "nothing of f, G (tuned: sizes its probe by the torque limits)"
"""What the NN controller is given of the model: its weights start at zero; the tuned
scheme measures the floor's metric P ≈ G with the probe from the declared torque limits
(docs/algorithm.md §9); the paper scheme uses the library's γ, c, T."""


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
