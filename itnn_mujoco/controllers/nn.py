"""The iterative NN controller of the paper on a robot plant: x = (q, q̇), z = q̇ + Λ q."""

from __future__ import annotations

from typing import Any

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem

__all__ = ["KNOWS", "make_controller"]

KNOWS = "nothing of f, G (its torque limits size the probe)"
"""What the NN controller is given of the model: its weights start at zero, and the
floor's metric is measured by the probe, whose excitation the declared torque limits
size (the default; with ``probe = 0`` the floor's scale is cγ, and γ is the user's to
choose); γ and T are the library's in the shipped tasks (docs/algorithm.md §9)."""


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
