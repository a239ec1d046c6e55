"""What to track: the :class:`TrackingProblem` (x_d, C, τ, the error's components, u_max).

A plant is any system that gives states x ∈ R^m and takes controls u ∈ R^n;
the robot mapping of ALGORITHM.md §1 is :meth:`TrackingProblem.for_robot`
(x = (q, q̇), z = q̇ + Λ q). No MuJoCo here.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = ["TrackingProblem"]


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True)
class TrackingProblem:
    """What to track.

    Attributes:
        x_d: (N+1, m) desired states at samples k = 0 … N.
        C: (n, m) output map z = C x.
        tau: sampling period τ (s).
        error_index: state components whose max absolute error is the
            segmentation measure (for a robot: the joint positions).
        u_max: (n,) the plant's declared input limits (a robot: its torque
            limits), or None; the probe (``ControllerConfig.probe``) needs them.
    """

    x_d: np.ndarray
    C: np.ndarray
    tau: float
    error_index: tuple[int, ...]
    u_max: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_d", _frozen(self.x_d))
        object.__setattr__(self, "C", _frozen(self.C))
        if self.x_d.ndim != 2 or self.C.ndim != 2 or self.C.shape[1] != self.x_d.shape[1]:
            raise ValueError(f"shapes: x_d {self.x_d.shape}, C {self.C.shape}")
        if not self.tau > 0:
            raise ValueError(f"tau must be > 0, got {self.tau}")
        if self.u_max is not None:
            u_max = _frozen(np.asarray(self.u_max, float))
            if u_max.shape != (self.C.shape[0],) or not np.all(u_max > 0):
                raise ValueError(f"u_max must be {self.C.shape[0]} positive limits, got {u_max}")
            object.__setattr__(self, "u_max", u_max)

    @property
    def N(self) -> int:
        return self.x_d.shape[0] - 1

    @property
    def n(self) -> int:
        return self.C.shape[0]

    @property
    def m(self) -> int:
        return self.x_d.shape[1]

    @classmethod
    def for_robot(
        cls,
        q_d: np.ndarray,
        qd_d: np.ndarray,
        tau: float,
        Lambda: np.ndarray,
        u_max: np.ndarray | None = None,
    ) -> TrackingProblem:
        """Robot mapping: x = (q, q̇) ∈ R^{2n}, z = q̇ + Λ q, error on q; u_max: torque limits."""
        q_d = np.asarray(q_d, float)
        n = q_d.shape[1]
        C = np.hstack([np.diag(np.broadcast_to(Lambda, (n,))), np.eye(n)])
        return cls(np.hstack([q_d, qd_d]), C, tau, tuple(range(n)), u_max)

    @classmethod
    def for_state(cls, x_d: np.ndarray, tau: float) -> TrackingProblem:
        """First-order plant of the paper: z = x, error on all of x."""
        x_d = np.asarray(x_d, float)
        return cls(x_d, np.eye(x_d.shape[1]), tau, tuple(range(x_d.shape[1])))

    def position_map(self) -> np.ndarray:
        """(n, m) the position part of the output map: C with the columns outside
        ``error_index`` zeroed."""
        C_pos = np.zeros_like(self.C)
        idx = list(self.error_index)
        C_pos[:, idx] = self.C[:, idx]
        return C_pos
