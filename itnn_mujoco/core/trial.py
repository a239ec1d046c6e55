"""The typed records of one trial: what act/observe fill (:class:`Trial`) and what the
end of the trial hands its stages (:class:`TrialEnd`).

Shapes: N instants, n outputs (= inputs), m states; K the samples the trial's end
learns from (``reached``, or fewer for a trial cut by a fault).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from itnn_mujoco.core.identification import Update
from itnn_mujoco.core.segmentation import Event

__all__ = ["Trial", "TrialEnd"]


@dataclasses.dataclass
class Trial:
    """The buffers of a running trial.

    Attributes:
        iteration: the trial index i.
        horizon: instants the trial may run.
        x: (N+1, m) states x(k, i) (x[k] written by act, x[k+1] by observe).
        u: (N, n) the applied controls.
        err: (N+1,) max absolute error over ``error_index`` per sample.
        p: (N,) int, p = #{σ > T} of each step (n: unmodified).
        diag: (3, N) σ_min, Theorem 1's bound and |det Ḡ| per step.
        dither: (N, n) an excitation added to the control (zeros where an instant is
            not excited), or None: no stage excites (the control is law (25)'s alone).
        u_req: (N, n) the controls requested (before the plant's clipping), written
            while ``dither`` is set (NaN elsewhere); None with it.
        reached: last sample reached.
        stopped: the error left Ω.
    """

    iteration: int
    horizon: int
    x: np.ndarray
    u: np.ndarray
    err: np.ndarray
    p: np.ndarray
    diag: np.ndarray
    dither: np.ndarray | None = None
    u_req: np.ndarray | None = None
    reached: int = 0
    stopped: bool = False

    @classmethod
    def empty(cls, iteration: int, horizon: int, N: int, n: int, m: int) -> Trial:
        return cls(
            iteration,
            horizon,
            np.zeros((N + 1, m)),
            np.zeros((N, n)),
            np.zeros(N + 1),
            np.full(N, n, dtype=np.int64),
            np.zeros((3, N)),
        )

    @property
    def smin(self) -> np.ndarray:
        return self.diag[0]

    @property
    def bound(self) -> np.ndarray:
        return self.diag[1]

    @property
    def absdet(self) -> np.ndarray:
        return self.diag[2]


@dataclasses.dataclass
class TrialEnd:
    """A trial as its end sees it: the stages read it and add to it, in their order.

    Attributes:
        trial: the trial's buffers.
        K: samples learned from (0 … K; instants 0 … K−1).
        learn: the networks may learn (False: a frozen evaluation trial).
        max_error: the error segmentation judges (the reset allowance applied).
        tracks: the trial ran the whole trajectory within Ω_D.
        x: (K+1, m), u: (K, n), z: (K+1, n) = x Cᵀ, err: (K+1,): views of the trial.
        probed: (K,) bool, the instants the trial's dither excited.
        excluded: (K,) bool, the samples that enter no update (``exclude`` hooks).
        rho: (K,) the discount applied to F(k) before this trial's samples
            (``error_weighting``), or None: none.
        update: the update (6)–(10) of instants 0 … K−1, once made.
        retracted: (K,) bool, the instants whose estimate was replaced (``retraction``).
        events: segmentation events, then the stages'.
    """

    trial: Trial
    K: int
    learn: bool
    max_error: float
    tracks: bool
    x: np.ndarray
    u: np.ndarray
    z: np.ndarray
    err: np.ndarray
    probed: np.ndarray
    excluded: np.ndarray
    rho: np.ndarray | None = None
    update: Update | None = None
    retracted: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0, bool))
    events: list[Event] = dataclasses.field(default_factory=list)
