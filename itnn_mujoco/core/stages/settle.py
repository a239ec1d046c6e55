"""``settle`` (M): the networks stop updating once the learning no longer lowers the error.

The rule is :class:`~itnn_mujoco.core.settle.Settle`; this stage judges each
learning trial with it before the update (a trial that reopens the learning is
learned from, the one that settles it is not) and reports the change as an event.
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.segmentation import Event
from itnn_mujoco.core.settle import Settle
from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.trial import TrialEnd

__all__ = ["Settling"]


class Settling(Stage):
    """Attributes: rule, the settle/reopen state machine; change, this trial's change."""

    name = "settle"

    def __init__(self, window: int, gain: float) -> None:
        self.rule = Settle(window, gain)
        self.change: str | None = None

    def gate(self, host: Host, end: TrialEnd) -> bool:
        K, err = end.K, end.err
        level = float(np.sqrt(np.mean(err[1:] ** 2))) if K else 0.0
        self.change = self.rule.end_trial(end.tracks, level)
        return not self.rule.settled

    def after_trial(self, host: Host, end: TrialEnd) -> None:
        if self.change is not None:
            level = self.rule.level if self.change == "settled" else end.max_error
            end.events.append(
                Event(self.change, end.trial.iteration, end.K, end.trial.horizon, level)
            )
            self.change = None

    def state(self) -> dict[str, np.ndarray]:
        return self.rule.state()

    def load(self, state: dict) -> None:
        if "settle_history" in state:
            self.rule.load(state)
