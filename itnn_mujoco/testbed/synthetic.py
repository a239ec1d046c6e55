"""A synthetic nonlinear discrete affine plant (paper eq. 1) for tests and examples.

    x(k+1) = x(k) + τ ( f(k, x) + G(k, x) u ),   x, u ∈ R^n, n = 2 or 3

with smooth, time-varying f and a state-dependent G that stays invertible
(diagonally dominant, singular values in ≈ [0.5, 1.5]). Not a robot.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem, TrialReport

__all__ = ["SyntheticPlant", "run_trial"]


@dataclasses.dataclass(frozen=True)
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

    def __post_init__(self) -> None:
        if self.n not in (2, 3):
            raise ValueError(f"n must be 2 or 3, got {self.n}")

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


def run_trial(
    plant: SyntheticPlant, ctrl: IterativeNNController, *, learn: bool = True
) -> TrialReport:
    """One trial of ``ctrl`` on ``plant`` from the identical initial state."""
    h = ctrl.start_trial()
    x = plant.x0()
    for k in range(h):
        u = ctrl.act(k, x)
        x = plant.step(k, x, u)
        if not np.all(np.isfinite(x)):
            return ctrl.end_trial(learn=learn, reached=k)
        if ctrl.observe(k, u, x):
            break
    return ctrl.end_trial(learn=learn)
