"""The interface of a stage: a departure that acts at a trial's boundaries.

A stage is one departure from the paper's scheme. The controller calls its
hooks, every stage in the order :func:`~itnn_mujoco.core.stages.build` made them:

=====================  =====================================================
hook                   when
=====================  =====================================================
``start_trial``        a trial starts (before its first step)
``gate``               a learning trial ended: False holds the networks
``before_update``      before the update (6)–(10) of the trial's instants
``exclude``            which samples enter no update: (K,) bool or None
``after_update``       after the update
``after_trial``        after e(·, i) and segmentation (may add events)
``carry``              rows of the networks now start from other rows
``state`` / ``load``   the stage's part of a checkpoint
=====================  =====================================================

Every hook is a no-op here, so a stage overrides only those it needs. A stage
reads and writes the typed records of :mod:`~itnn_mujoco.core.trial` and the
parts of the controller that :class:`Host` names; nothing else.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol

import numpy as np

if TYPE_CHECKING:  # the controller satisfies Host; no import at run time
    from itnn_mujoco.core.config import ControllerConfig
    from itnn_mujoco.core.fit import Fit
    from itnn_mujoco.core.network import LocalNetworks
    from itnn_mujoco.core.problem import TrackingProblem
    from itnn_mujoco.core.trial import Trial, TrialEnd

__all__ = ["Host", "Stage"]


class Host(Protocol):
    """What a stage may use of the controller that runs it."""

    config: ControllerConfig
    problem: TrackingProblem
    networks: LocalNetworks
    fit: Fit
    z_offset: np.ndarray  # (N+1, n) the learned target offset

    def carry(self, rows: np.ndarray, sources: np.ndarray) -> None:
        """Tell every stage that networks ``rows`` now start from ``sources``."""

    def retarget(self) -> None:
        """z_offset changed: recompute the output target z_d + offset."""


class Stage:
    """A departure at the trial's boundaries (every hook a no-op)."""

    #: the departure's name (its ControllerConfig field)
    name = "stage"

    def start_trial(self, host: Host, trial: Trial) -> None:
        """A trial starts."""

    def gate(self, host: Host, end: TrialEnd) -> bool:
        """A learning trial ended: may the networks update? (Every stage's gate runs.)"""
        return True

    def before_update(self, host: Host, end: TrialEnd) -> None:
        """Before the update of instants 0 … end.K − 1."""

    def exclude(self, host: Host, end: TrialEnd) -> np.ndarray | None:
        """(K,) bool: the samples of this trial that enter no update; None: none."""
        return None

    def after_update(self, host: Host, end: TrialEnd) -> None:
        """After the update (``end.update`` holds it)."""

    def after_trial(self, host: Host, end: TrialEnd) -> None:
        """A learning trial's e(·, i) and segmentation are done (``end.events``)."""

    def carry(self, host: Host, rows: np.ndarray, sources: np.ndarray) -> None:
        """Networks ``rows`` (r,) now start from those of ``sources`` (r,)."""

    def state(self) -> dict[str, np.ndarray]:
        """The stage's arrays in a checkpoint (keys unique across stages)."""
        return {}

    def check(self, state: dict) -> None:
        """Raise ValueError if ``state`` cannot be loaded (before anything changes)."""

    def load(self, state: dict) -> None:
        """Continue from a checkpoint's arrays (those of :meth:`state`, if present)."""
