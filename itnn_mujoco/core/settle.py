"""When the learning has settled: the networks stop updating (``ControllerConfig.settle``).

After convergence the least squares (6)–(10) go on updating wherever the dead zone's
test passes, and on a deterministic repeated task it keeps passing long after the
error has stopped falling: the covariance term ȲᵀF²Ȳ of (9) stays large in the
directions no sample excites (docs/algorithm.md §9, "Held-out variants"). Those
updates no longer lower the error, but they keep changing the torques, and where
the plant has a discontinuity (the box's seat in the hand) a change of a few N·m
flips it: a burst. This rule stops the updates once they have stopped paying:

* **settle** after a trial when every one of the last 2M trials was full and
  within Ω_D and the lowest error of the last M is not below ``gain`` × the lowest
  of the M before (less than a (1 − gain) improvement in M trials);
* **reopen** after a trial that is not full or leaves Ω_D, or whose error exceeds
  ``REOPEN`` × the settled level (the plant changed: learn again); the history
  then starts over, so settling again takes 2M trials.

While settled the weights are constant, so they cannot drift; the deadbeat
feedback K e(k+1, i−1) and the target correction (a stable filter along the
iterations, ``position_leakage``) go on. The error of a trial is the RMS over its
samples of the max absolute joint error (TrialReport.error). Pure numpy, no MuJoCo.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

__all__ = ["REOPEN", "Settle"]

REOPEN = 3.0
"""A settled trial whose error exceeds this × the settled level reopens the learning
(the factor of the burst criterion, itnn_mujoco.training.figures.bursts)."""


class Settle:
    """The settle / reopen state machine over the trials.

    Args:
        window: M ≥ 1 trials.
        gain: in (0, 1): the improvement over M trials below which learning stops.
    """

    def __init__(self, window: int, gain: float):
        if window < 1:
            raise ValueError(f"window must be ≥ 1, got {window}")
        if not 0 < gain < 1:
            raise ValueError(f"gain must be in (0, 1), got {gain}")
        self.window, self.gain = int(window), float(gain)
        self.history = np.full(2 * self.window, np.nan)  # the last 2M errors, NaN: no trial
        self.level = np.nan  # the settled level (NaN: learning)

    @property
    def settled(self) -> bool:
        """True while the networks do not update."""
        return bool(np.isfinite(self.level))

    def end_trial(self, tracks: bool, error: float) -> Literal["settled", "reopened"] | None:
        """Record one learning trial; the change of state it causes, if any.

        Args:
            tracks: the trial ran the full horizon within Ω_D.
            error: its error level (rad), finite and ≥ 0.
        """
        if self.settled:
            if tracks and error <= REOPEN * self.level:
                return None
            self.level = np.nan
            self.history[:] = np.nan
            return "reopened"
        self.history = np.roll(self.history, -1)
        self.history[-1] = error if tracks else np.nan  # NaN: a trial that did not track
        if np.isnan(self.history).any():
            return None
        M = self.window
        before, last = self.history[:M].min(), self.history[M:].min()
        if last > self.gain * before:
            self.level = float(last)
            return "settled"
        return None

    def state(self) -> dict[str, np.ndarray]:
        """The checkpoint's part (see :meth:`load`)."""
        return {"settle_history": self.history.copy(), "settle_level": np.array(self.level)}

    def load(self, state: dict) -> None:
        """Continue from :meth:`state`'s arrays.

        Raises:
            ValueError: the history's length is not this rule's 2M.
        """
        h = np.asarray(state["settle_history"], float)
        if h.shape != self.history.shape:
            raise ValueError(f"settle_history: shape {h.shape}, expected {self.history.shape}")
        self.history[:] = h
        self.level = float(state["settle_level"])
