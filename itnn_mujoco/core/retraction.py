"""Retraction: a probed visit's samples near an event taken back out (``retraction``).

The probe's visit of an instant (its first, from weights that know nothing of
it) runs far from x_d (the Jaco's trial 0: 35–123 mrad) and adds a random ±a ū
torque. It is the one visit that excites every direction of Ĝ, and so the
only one whose samples decide Ĝ in the directions later visits leave
unexcited. Where that far-off visit touched something no later visit touches
(a finger tip on the table, a box left on it by a late lift-off), the
least squares fit the contact's force partly into those directions of Ĝ;
``error_weighting`` forgets the visit only in the directions new samples
excite, so the fit stays, and the next trial inverts it (docs/algorithm.md
§9, "Where the last clipped steps come from").

This keeps, beside the estimate (Ŵ, F) of each such instant, the estimate
without the probed samples of the visit that tainted it: the same prior, the
same discounts and the same updates, with the probed samples of each visit that
taints it kept out (a later probed visit without an event near it enters, as it
does the first estimate). At the instant's first unprobed visit, once that
visit's samples are in, the second replaces the first. Instants that start from
a pending neighbour's network (``init = neighbour``: at a trial's start, or
past a segment) start from its second estimate too. An
instant is *tainted*, and gets the second estimate, when its probed visit has
an event (core/one_off.events: a residual against the probe's P above c times
its local median) within the learning window + 1 samples: only there can a
probed sample carry a force the networks cannot represent. Elsewhere the
probed samples stay, and with them the excitation they give Ĝ (an arm whose
Ĝ needs them, the light arm, keeps them; docs/algorithm.md §9).

The events are judged on the probed visit's own time series, with the P
that visit measured: this needs no other trial and no model. A contact that
lasts has a step in the residual at its ends only; the window around each end
covers a contact's first and last few samples, and the instants between two
ends whose window holds neither keep their probed samples.

Shapes: N instants, d = (n+1)L regressor entries, n outputs; r pending rows.
"""

from __future__ import annotations

import numpy as np
from scipy.ndimage import maximum_filter1d

__all__ = ["Retraction", "describe", "tainted"]


def tainted(flagged: np.ndarray, probed: np.ndarray, reach: int) -> np.ndarray:
    """The probed instants with an event within ``reach`` samples.

    Args:
        flagged: (K,) bool, the trial's events (core/one_off.events).
        probed: (K,) bool, the instants the probe excited in this trial.
        reach: samples (≥ 0) an event's force can reach an instant's update
            (the learning window + 1).

    Returns:
        (K,) bool.
    """
    flagged = np.asarray(flagged, bool)
    if not flagged.any():
        return np.zeros_like(flagged)
    near = maximum_filter1d(flagged.astype(np.uint8), size=2 * reach + 1, mode="constant") > 0
    return near & np.asarray(probed, bool)


def describe(rows: np.ndarray) -> str:
    """The instants ``rows`` (increasing) a trial's end retracted, as one line: runs a–b."""
    rows = np.asarray(rows, dtype=int)
    runs = np.split(rows, np.flatnonzero(np.diff(rows) > 1) + 1)
    spans = ", ".join(f"{r[0]}" if r.size == 1 else f"{r[0]}–{r[-1]}" for r in runs)
    noun = "instant" if rows.size == 1 else "instants"
    return (
        f"{rows.size} {noun} ({spans}) took the estimate without their probed samples "
        "(the probed visit had an event near them: controller.retraction)"
    )


class Retraction:
    """The pending instants' estimates without their probed samples.

    ``rows`` (r,) are the tainted instants not yet replaced, in increasing order;
    ``W`` (r, d, n) and ``F`` (r, d, d) their estimates without probed samples.
    """

    def __init__(self, d: int, n: int) -> None:
        self.rows = np.zeros(0, dtype=int)
        self.W = np.zeros((0, d, n))
        self.F = np.zeros((0, d, d))

    def __len__(self) -> int:
        return int(self.rows.size)

    def add(self, rows: np.ndarray, W: np.ndarray, F: np.ndarray) -> None:
        """Start a second estimate for ``rows`` (not already pending) from (W, F), the
        instants' estimates before the probed visit's samples enter."""
        rows = np.asarray(rows, dtype=int)
        new = ~np.isin(rows, self.rows)
        if not new.any():
            return
        rows, W, F = rows[new], np.asarray(W)[new], np.asarray(F)[new]
        order = np.argsort(np.concatenate([self.rows, rows]), kind="stable")
        self.rows = np.concatenate([self.rows, rows])[order]
        self.W = np.concatenate([self.W, W])[order]
        self.F = np.concatenate([self.F, F])[order]

    def carry(self, rows: np.ndarray, sources: np.ndarray) -> None:
        """Instants ``rows`` now start from the networks of instants ``sources`` (as
        many, none of them among ``rows``; ``init = neighbour``): their own second
        estimates go with their old networks, and those whose source has one start
        from a copy of it."""
        rows = np.asarray(rows, dtype=int)
        sources = np.asarray(sources, dtype=int)
        has = np.zeros(rows.size, bool)
        if len(self):
            pos = np.minimum(np.searchsorted(self.rows, sources), len(self) - 1)
            has = self.rows[pos] == sources
            W, F = self.W[pos[has]], self.F[pos[has]]
        self.take(~np.isin(self.rows, rows))
        if has.any():
            self.add(rows[has], W, F)

    def within(self, K: int) -> np.ndarray:
        """(r,) bool: the pending rows among instants 0 … K−1."""
        return self.rows < K

    def take(self, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Remove the pending rows where ``keep`` (r,) is False; return those rows and
        their (W, F)."""
        out = ~np.asarray(keep, bool)
        taken = self.rows[out], self.W[out], self.F[out]
        self.rows, self.W, self.F = self.rows[~out], self.W[~out], self.F[~out]
        return taken

    def state(self) -> dict[str, np.ndarray]:
        return {"retraction_rows": self.rows, "retraction_W": self.W, "retraction_F": self.F}

    def load(self, state: dict, N: int) -> None:
        """The pending rows of a checkpoint (:meth:`state`), for N instants.

        Raises:
            ValueError: rows that are not increasing integer instants in 0 … N−1, or
                estimates of another shape; nothing is changed then.
        """
        raw = np.asarray(state.get("retraction_rows", np.zeros(0, dtype=int))).reshape(-1)
        if raw.size and (
            not np.issubdtype(raw.dtype, np.integer)
            or raw.min() < 0
            or raw.max() >= N
            or np.any(np.diff(raw) <= 0)
        ):
            raise ValueError(
                f"retraction_rows: {raw.tolist()[:8]}{' …' if raw.size > 8 else ''}, expected "
                f"increasing integer instants in 0 … {N - 1}"
            )
        rows = raw.astype(int)
        d, n = self.W.shape[1:]
        W = np.asarray(state.get("retraction_W", np.zeros((0, d, n))), dtype=float)
        F = np.asarray(state.get("retraction_F", np.zeros((0, d, d))), dtype=float)
        if W.shape != (rows.size, d, n) or F.shape != (rows.size, d, d):
            raise ValueError(
                f"retraction: {rows.size} rows with W {W.shape} and F {F.shape}, expected "
                f"({rows.size}, {d}, {n}) and ({rows.size}, {d}, {d})"
            )
        self.rows, self.W, self.F = rows, W.copy(), F.copy()
