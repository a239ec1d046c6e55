"""One-off events: samples the networks must not learn from (``one_off_ratio``).

The networks learn along the iteration axis what repeats at each instant. A
force that acts in one trial and not the next (a finger tip touching the table
from a far-off state, a box left on the table by a late lift-off) is a
disturbance no local network can represent; fitted, it lands where the data
cannot tell it apart from the dynamics, in Ĝ, and a later trial inverts it
(docs/algorithm.md §9, "`one_off_ratio`").

The probe's coupling P(k) ≈ G gives each sample a residual with the drift
differenced away and the commanded torque explained (core/probe.py):

    r(j) = Δa(j+1) − P(j+1) Δu(j+1),   a(k) = (z(k+1) − z(k)) / τ   (between samples j, j+1)

The pair of samples j, j+1 is flagged when ‖r(j)‖ exceeds c times the median of
‖r‖ over the ±``SMOOTH`` samples around it. c = 6 is the smallest value at which a
Gaussian residual of even one joint is flagged at most once in 10⁴ samples
(|N(0, 1)| > 6 × 0.674). A flagged sample is an *event*; it is a *one-off* (and
enters no update) unless the previous learning trial had an event within
``reach`` samples of it: what repeats is learned from its second occurrence on,
what does not repeat never. A contact that lasts has a step in r only at its
ends, and one that is a one-off only against another trial (a box left on the
table where later trials lift it) none: this test does not see those.

Shapes: K samples, n joints.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d, median_filter

from itnn_mujoco.core.probe import SMOOTH  # the local residual level's half-width

__all__ = ["events", "one_offs"]


def events(z: np.ndarray, u: np.ndarray, P: np.ndarray, tau: float, ratio: float) -> np.ndarray:
    """Which samples of a trial carry an event (a residual far above its neighbours').

    Args:
        z: (K+1, n) outputs z(0) … z(K).
        u: (K, n) the applied torques.
        P: (K, n, n) the probe's coupling at the instants 0 … K−1.
        tau: sampling period τ (s).
        ratio: c > 0, how many times the local median residual an event is.

    Returns:
        (K,) bool: sample k carries an event.
    """
    z = np.asarray(z, float)
    u = np.asarray(u, float)
    K = u.shape[0]
    flagged = np.zeros(K, bool)
    if K < 3:
        return flagged
    a = np.diff(z, axis=0) / tau  # (K, n)
    r = np.diff(a, axis=0) - np.einsum("kij,kj->ki", np.asarray(P, float)[1:K], np.diff(u, axis=0))
    size = np.linalg.norm(r, axis=1)  # (K−1,): between samples j and j+1
    level = median_filter(size, size=2 * SMOOTH + 1, mode="nearest")
    # a residual at round-off everywhere (an exact model) has no level to compare with
    tiny = np.finfo(float).eps * max(float(np.abs(a).max()), np.finfo(float).tiny)
    out = size > ratio * np.maximum(level, tiny)
    flagged[:-1] |= out
    flagged[1:] |= out
    return flagged


def one_offs(flagged: np.ndarray, previous: np.ndarray, reach: int) -> np.ndarray:
    """The events that did not occur in the previous trial near the same instant.

    Args:
        flagged: (K,) bool, this trial's events (:func:`events`).
        previous: (K,) bool, the previous learning trial's events at the same instants
            (False where it had none or did not reach).
        reach: samples an event may move between trials and still count as the same.

    Returns:
        (K,) bool: the samples to keep out of the update.
    """
    flagged = np.asarray(flagged, bool)
    previous = np.asarray(previous, bool)
    if not previous.any():
        return flagged.copy()
    near = maximum_filter1d(previous.astype(np.uint8), size=2 * reach + 1, mode="constant") > 0
    return flagged & ~near
