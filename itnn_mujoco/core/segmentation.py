"""Segmented training (paper Section IV end; ref. [7]) as a small state machine.

Instants k = 0 … N−1; a trial with horizon h runs the instants 0 … h−1 and
reaches the samples 1 … h. During a trial the error of every new sample is
watched online (:meth:`Segmenter.exits`):

- when the error at sample k* leaves Ω, the trial stops there; the
  trajectory is split at k* and the horizon becomes k* (``split``). The data
  of instants 0 … k*−1 (whose transitions start inside Ω) is used;
- when a trial completes its horizon h < N with every error within Ω_D,
  training extends past h: to the end (paper, ``extend = "end"``) or to the
  next split point recorded earlier (``extend = "next"``) (``extend``);
- a trial that completes the full horizon N within Ω_D is ``converged``.

Without segmentation (``enabled = false``) every trial runs the whole
horizon and nothing stops it.
"""

from __future__ import annotations

import dataclasses
from typing import Literal, NamedTuple

import numpy as np

from itnn_mujoco.core.config import SegmentConfig

__all__ = ["Event", "SegmentState", "Segmenter", "judged_error"]


class Event(NamedTuple):
    """A segmentation event at the end of a trial.

    Attributes:
        kind: ``"split"``, ``"extend"`` or ``"converged"``; or, from the settle rule
            (core/settle.py, not segmentation's), ``"settled"`` (the networks stop
            updating) or ``"reopened"`` (they update again).
        iteration: the trial that caused it.
        at: the instant: the exit sample k* for a split, the old horizon for
            an extension, N for converged, the samples reached for settled and
            reopened.
        horizon: the horizon of the next trial.
        error: the error that triggered it (rad, max over joints; for settled the
            settled level, the lowest RMS error of its last window).
    """

    kind: Literal["split", "extend", "converged", "settled", "reopened"]
    iteration: int
    at: int
    horizon: int
    error: float

    def describe(self) -> str:
        if self.kind == "split":
            return (
                f"trial {self.iteration}: error {self.error:.4g} left Ω at sample "
                f"{self.at}; training [0, {self.horizon})"
            )
        if self.kind == "extend":
            return (
                f"trial {self.iteration}: [0, {self.at}) within Ω_D "
                f"(max {self.error:.4g}); extending to {self.horizon}"
            )
        if self.kind == "settled":
            return (
                f"trial {self.iteration}: learning settled at RMS {self.error:.4g} "
                "(no longer lowers the error); the networks stop updating"
            )
        if self.kind == "reopened":
            return (
                f"trial {self.iteration}: error {self.error:.4g} past the settled level or "
                "Ω_D; the networks update again"
            )
        return f"trial {self.iteration}: full horizon within Ω_D (max {self.error:.4g})"


@dataclasses.dataclass(frozen=True)
class SegmentState:
    """Horizon of the next trial and the split points seen so far."""

    horizon: int
    splits: tuple[int, ...] = ()


class Segmenter:
    """The segmented-training state machine for a trajectory of N instants."""

    def __init__(self, N: int, config: SegmentConfig, state: SegmentState | None = None):
        if N < 1:
            raise ValueError(f"N must be ≥ 1, got {N}")
        self.N = N
        self.config = config
        self.state = state if state is not None else SegmentState(horizon=N)

    @property
    def horizon(self) -> int:
        """Instants the next trial runs (it reaches sample ``horizon``)."""
        return self.state.horizon if self.config.enabled else self.N

    def exits(self, error: float) -> bool:
        """Whether a sample with this error (rad) leaves Ω (stops the trial)."""
        return self.config.enabled and not (error <= self.config.omega)

    def end_trial(self, iteration: int, reached: int, max_error: float) -> list[Event]:
        """Advance the state after a trial.

        Args:
            iteration: the trial index i.
            reached: the last sample reached: the exit sample k* if the trial
                stopped, else its horizon.
            max_error: the maximum error over samples 1 … reached (rad).

        Returns:
            The events (possibly none).
        """
        h = self.horizon
        events: list[Event] = []
        if not self.config.enabled:
            if reached == self.N and max_error <= self.config.omega_d:
                events.append(Event("converged", iteration, self.N, self.N, max_error))
            return events
        if max_error > self.config.omega:  # the trial left Ω at `reached`
            k_star = max(1, min(reached, h))
            splits = tuple(sorted(set(self.state.splits) | {k_star}))
            self.state = SegmentState(horizon=k_star, splits=splits)
            events.append(Event("split", iteration, k_star, k_star, max_error))
        elif reached >= h and max_error <= self.config.omega_d:
            if h >= self.N:
                events.append(Event("converged", iteration, self.N, self.N, max_error))
            else:
                later = [s for s in self.state.splits if s > h]
                new_h = self.N if self.config.extend == "end" or not later else later[0]
                self.state = dataclasses.replace(self.state, horizon=new_h)
                events.append(Event("extend", iteration, h, new_h, max_error))
        return events


def judged_error(problem, lam: np.ndarray, x: np.ndarray) -> float:
    """The trial's error as Ω_D judges it with ``segments.reset_allowance``: max over
    k ≥ 1 and joints of |e_j(k)| − |e_j(0)| e^{−λ_j kτ}.

    With the output tracked exactly (e_z = 0), ė_q = −Λ e_q: an initial joint
    error e_j(0) decays as e_j(0) e^{−λ_j t} whatever the controller learns.
    Only what exceeds that decay is the controller's: in general
    |e_j(t)| ≤ |e_j(0)| e^{−λ_j t} + sup|e_z,j| / λ_j, so the judged error
    ≤ Ω_D bounds the part of the error the learning is responsible for.
    On a plant that is not a robot (z = x) the plain maximum is returned.

    Args:
        problem: the TrackingProblem; lam: (n,) Λ; x: (K+1, m) the trial's states.
    """
    idx = np.asarray(problem.error_index)
    e = np.abs(x - problem.x_d[: x.shape[0]])[:, idx]  # (K+1, n_err)
    if len(idx) != problem.n:
        return float(e[1:].max())
    t = np.arange(x.shape[0])[:, None] * problem.tau
    allowed = e[0] * np.exp(-lam * t)
    return float((e[1:] - allowed[1:]).max())
