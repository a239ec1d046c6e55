"""A synthetic nonlinear discrete affine plant (paper eq. 1) for tests and examples.

    x(k+1) = x(k) + τ ( f(k, x) + G(k, x) u ),   x, u ∈ R^n, n = 2 or 3

with smooth, time-varying f and a state-dependent G that stays invertible
(diagonally dominant, singular values in ≈ [0.5, 1.5]). Not a robot.

It is a :class:`~itnn_mujoco.testbed.plant.Plant`: the trial loop
(:func:`itnn_mujoco.training.loop.run_trial`) drives it like the MuJoCo arm.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from itnn_mujoco.core.controller import TrackingProblem

__all__ = ["SyntheticPlant"]


class _NoTrace:
    """The synthetic plant shows nothing beyond its state."""

    def sample(self, k: int) -> None:
        pass

    def figures(self, K: int, full: bool) -> dict[str, float]:
        return {"tool_error": float("nan"), "box_error": float("nan")}

    def capture(self, K: int) -> dict[str, Any]:
        return dict.fromkeys(("tool", "tool_des", "box", "xpos", "xquat"))


@dataclasses.dataclass(eq=False)
class SyntheticPlant:
    """The plant, its desired trajectory and its true model.

    Attributes:
        n: state dimension (2 or 3).
        tau: sampling period τ (s).
        N: number of control instants.
    """

    n: int = 2
    tau: float = 0.01
    N: int = 200
    _x_d: np.ndarray = dataclasses.field(init=False, repr=False)
    _x: np.ndarray = dataclasses.field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.n not in (2, 3):
            raise ValueError(f"n must be 2 or 3, got {self.n}")
        self._x_d = self.desired()
        self._x_d.setflags(write=False)

    def f(self, k: int, x: np.ndarray) -> np.ndarray:
        """Drift f(k, x), (n,)."""
        t = k * self.tau
        x1, x2 = x[0], x[1]
        out = [-1.5 * np.sin(x1) + 0.5 * x2, -0.8 * x2 + np.sin(x1 * x2) + 0.5 * np.cos(2 * t)]
        if self.n == 3:
            out.append(-x[2] + 0.3 * x1 * x2)
        return np.array(out)

    def G(self, k: int, x: np.ndarray) -> np.ndarray:
        """Coupling G(k, x), (n, n), invertible."""
        x1, x2 = x[0], x[1]
        G = np.eye(self.n)
        G[0, 0] = 1.0 + 0.3 * np.sin(x1)
        G[0, 1] = 0.2
        G[1, 0] = 0.1 * np.cos(x2)
        G[1, 1] = 0.8 + 0.2 * np.cos(x1)
        if self.n == 3:
            G[2, 2] = 0.9 + 0.1 * np.sin(x2)
            G[2, 0] = 0.15
        return G

    def step(self, k: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x(k+1) for x(k) = x under control u."""
        return x + self.tau * (self.f(k, x) + self.G(k, x) @ u)

    def desired(self) -> np.ndarray:
        """x_d(k), k = 0 … N: (N+1, n), starting at the plant's initial state."""
        t = np.arange(self.N + 1) * self.tau
        T = self.N * self.tau
        s = 0.5 * (1 - np.cos(2 * np.pi * t / T))  # 0 → 1 → 0, zero slope at ends
        cols = [0.8 * s * np.sin(np.pi * t / T), 0.6 * s]
        if self.n == 3:
            cols.append(-0.4 * s)
        return np.stack(cols, axis=1)

    def x0(self) -> np.ndarray:
        return self.desired()[0].copy()

    def problem(self) -> TrackingProblem:
        return TrackingProblem.for_state(self.desired(), self.tau)

    # -- the plant protocol (testbed.plant.Plant) ------------------------------------
    @property
    def x_d(self) -> np.ndarray:
        return self._x_d

    @property
    def error_index(self) -> tuple[int, ...]:
        return tuple(range(self.n))

    @property
    def control_limits(self) -> np.ndarray:
        return np.full(self.n, np.inf)

    def initial_state(self, offset: np.ndarray | None = None) -> np.ndarray:
        """x(0) = x_d(0) (+ ``offset``): the identical initial state."""
        x = self.x0()
        self._x = x if offset is None else x + offset
        return self._x

    def step_state(self, k: int, u: np.ndarray) -> np.ndarray:
        """x(k+1) from the current state under u (:meth:`step`)."""
        self._x = self.step(k, self._x, u)
        return self._x

    def new_trace(self, capture: bool) -> _NoTrace:
        return _NoTrace()
