"""What a plant is to the trial loop: the protocols every plant implements.

A plant is anything that starts every trial from the same state, takes a
control held for τ and gives the next state: the MuJoCo arm
(:class:`~itnn_mujoco.testbed.environment.PickPlaceEnvironment`) and the
synthetic plant (:class:`~itnn_mujoco.testbed.synthetic.SyntheticPlant`) are
two. :func:`itnn_mujoco.training.loop.run_trial` drives any of them::

    x = plant.initial_state(offset)         # x(0), (m,): the identical reset (+ offset)
    for k in range(h):
        x = plant.step_state(k, u)          # x(k+1) after u (n,) held for τ
        trace.sample(k + 1)                 # what the plant's figures and recording need

The protocols are structural (:class:`typing.Protocol`): a plant of your own
needs no base class, only these members.

A plant that knows its own model can hand it to the controllers that use
one (computed torque, PD + gravity, gain scaling by the inertia):
:class:`ModelAccess`. What a controller takes from it is what it *knows*.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["ModelAccess", "Plant", "PlantTrace"]


@runtime_checkable
class PlantTrace(Protocol):
    """Per-sample plant quantities of one trial beyond the state (tool, box, body poses)."""

    def sample(self, k: int) -> None:
        """Keep what the plant shows at sample k (0 after the reset, k+1 after step k)."""

    def figures(self, K: int, full: bool) -> dict[str, float]:
        """``tool_error`` (m) over samples 1 … K and ``box_error`` (m, NaN unless ``full``)."""

    def capture(self, K: int) -> dict[str, Any]:
        """The recording's arrays of samples 0 … K: ``tool``, ``tool_des``, ``box`` (K+1, 3),
        ``xpos`` (K+1, nbody, 3), ``xquat`` (K+1, nbody, 4) (None where the plant has none)."""


@runtime_checkable
class Plant(Protocol):
    """A plant the trial loop can drive.

    Attributes:
        x_d: (N+1, m) desired states at samples 0 … N.
        error_index: state components whose error is the tracking error (a robot: q).
        tau: control period τ (s).
        control_limits: (n,) the controls are clipped to ±these (inf: unlimited).
    """

    @property
    def x_d(self) -> np.ndarray: ...

    @property
    def error_index(self) -> tuple[int, ...]: ...

    @property
    def tau(self) -> float: ...

    @property
    def control_limits(self) -> np.ndarray: ...

    def initial_state(self, offset: np.ndarray | None = None) -> np.ndarray:
        """Reset identically; ``offset`` (n,) is added to the controlled coordinates
        (an initial-state error). Returns x(0) (m,), the true state."""

    def step_state(self, k: int, u: np.ndarray) -> np.ndarray:
        """Hold the control u (n,) for τ from sample k; returns x(k+1) (m,), the true state.

        Raises:
            SimulationError: the simulation became invalid.
        """

    def new_trace(self, capture: bool) -> PlantTrace:
        """A trace for the next trial (``capture``: keep body poses for the recording)."""


@runtime_checkable
class ModelAccess(Protocol):
    """The plant's own model, for the controllers that are given one.

    Every method answers for the controlled joints (n,) at the plant's current
    state for everything else (fingers, box).
    """

    def joint_inertia(self) -> np.ndarray:
        """m_j (n,), kg·m²: the diagonal of M(q_d(0)) at the identical reset (armature incl.)."""

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q) (n,), N·m: the torque that holds the arm still at q."""

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """u (n,), N·m, that gives q̈ at (q, q̇): M(q) q̈ + h(q, q̇) − passive − friction loss."""
