"""The core's tests' plant: a first-order system the controller learns without MuJoCo."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pytest

TAU = 0.01


@dataclasses.dataclass(frozen=True)
class FirstOrderPlant:
    """z(k+1) = z(k) + τ (f(k) + G u(k) + J(k)) with z = x, f(k) = 0.5 sin(2t + j)."""

    G: np.ndarray

    def trial(self, ctrl, push: Callable[[int], np.ndarray | float] = lambda k: 0.0):
        """One trial of ``ctrl`` from x = 0, the torque clipped to its problem's u_max and
        ``push(k)`` added between samples k and k+1; the trial's report. It runs the
        whole horizon, also after the controller says the error left Ω (so that the
        samples either side of a tap exist)."""
        N, lim = ctrl.problem.N, ctrl.problem.u_max
        t = np.arange(N) * TAU
        f = np.stack([0.5 * np.sin(2.0 * t + j) for j in range(self.G.shape[0])], axis=1)
        ctrl.start_trial()
        x = np.zeros(self.G.shape[0])
        for k in range(N):
            u = np.clip(ctrl.act(k, x), -lim, lim)
            x = x + TAU * (f[k] + self.G @ u + push(k))
            ctrl.observe(k, u, x)  # the whole horizon even past an exit from Ω
        return ctrl.end_trial()


@pytest.fixture
def first_order() -> FirstOrderPlant:
    """A symmetric positive definite 3 × 3 coupling (an arm's G ≈ τ M⁻¹ in miniature)."""
    return FirstOrderPlant(np.array([[1.2, 0.2, 0.0], [0.2, 0.8, 0.1], [0.0, 0.1, 0.5]]))
