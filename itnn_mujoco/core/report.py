"""What one trial did: the :class:`TrialReport` the controller's ``end_trial`` returns."""

from __future__ import annotations

import dataclasses

import numpy as np

from itnn_mujoco.core.segmentation import Event

__all__ = ["TrialReport"]


@dataclasses.dataclass
class TrialReport:
    """What one trial did. Arrays cover the samples the trial reached.

    Attributes:
        iteration: trial index i.
        horizon: instants the trial was allowed to run.
        reached: last sample reached (the trial ran instants 0 … reached−1).
        stopped: the trial left Ω and stopped early.
        x: (reached+1, m) states; u: (reached, n) applied controls.
        error: (reached+1,) max absolute tracking error per sample (rad).
        p, sigma_min, bound, absdet: (reached,) modification diagnostics per step.
        updated: (reached,) bool, instants the update moved (outside the dead zone).
        w2, delta2: (reached,) augmented error w² (9) and dead-zone width δ̄² (7)
            of each instant's (last) sample; zeros for a frozen trial.
        e2: (reached,) the prediction error's part ‖E‖² (8) of that w²; zeros for
            a frozen trial.
        events: segmentation events.
        u_requested: (reached, n) controls the law asked for, before the plant's
            clipping (``u`` is what was applied); filled in by the trial loop
            (:func:`itnn_mujoco.training.loop.run_trial`), which does the clipping.
        dW: (reached,) size of the update ‖Ŵ(k, i+1) − Ŵ(k, i)‖_F per instant;
            zeros for a frozen trial.
        trace_F: (reached,) tr F(k) after the update.
        one_off: (reached,) bool, the samples kept out of the update as one-off events
            (``one_off_ratio``); all False for a frozen trial or with the setting off.
        retracted: (reached,) bool, the instants whose estimate this trial's end
            replaced by the one without their probed samples (``retraction``).
    """

    iteration: int
    horizon: int
    reached: int
    stopped: bool
    x: np.ndarray
    u: np.ndarray
    error: np.ndarray
    p: np.ndarray
    sigma_min: np.ndarray
    bound: np.ndarray
    absdet: np.ndarray
    updated: np.ndarray
    events: list[Event]
    w2: np.ndarray | None = None
    delta2: np.ndarray | None = None
    u_requested: np.ndarray | None = None
    dW: np.ndarray | None = None
    trace_F: np.ndarray | None = None
    e2: np.ndarray | None = None
    one_off: np.ndarray | None = None
    retracted: np.ndarray | None = None

    @property
    def n_updated(self) -> int:
        return int(np.count_nonzero(self.updated))

    @property
    def n_modified(self) -> int:
        return int(np.count_nonzero(self.p < self.u.shape[1])) if self.u.size else 0

    @property
    def max_error(self) -> float:
        return float(self.error[1:].max()) if self.reached else 0.0
