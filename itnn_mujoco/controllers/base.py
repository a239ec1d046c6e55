"""What a controller is to the trial loop, and the base of the torque baselines.

:class:`Controller` is the protocol :func:`itnn_mujoco.training.loop.run_trial`
drives (``start_trial() -> horizon``, ``act(k, x) -> u``, ``observe(k, u, x)
-> stop``, ``end_trial(learn=, reached=) -> report``, ``iteration``);
:class:`LearningController` adds ``state_dict()`` / ``load_state_dict()``:
what a checkpoint saves and a resumed run loads. Both are structural
(:class:`typing.Protocol`): the NN controller
(:class:`~itnn_mujoco.core.controller.IterativeNNController`) satisfies
them without importing this module, and so can a controller of your own.

:class:`BaselineController` is the common part of the arm baselines of this
package: a full-horizon trial (no segmentation), a report without the NN's
modification diagnostics, and ``knows``: what of the plant's model the
controller is given (shown in the comparison table).
"""

from __future__ import annotations

import abc
import dataclasses
from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable

import numpy as np

from itnn_mujoco.core.controller import TrackingProblem
from itnn_mujoco.errors import ConfigError

__all__ = [
    "BaselineController",
    "BaselineReport",
    "Controller",
    "LearningBaseline",
    "LearningController",
    "Report",
    "positive",
]


@runtime_checkable
class Report(Protocol):
    """What a finished trial reports to the loop (more is welcome: the recording
    logs the NN's modification diagnostics ``sigma_min``, ``bound``, ``absdet``,
    ``p`` where a report has them)."""

    iteration: int
    horizon: int
    reached: int
    stopped: bool
    events: Sequence[Any]

    @property
    def n_updated(self) -> int: ...


@runtime_checkable
class Controller(Protocol):
    """A controller the trial loop drives; x (m,) the measured state, u (n,) the control."""

    iteration: int

    def start_trial(self) -> int:
        """Prepare a trial; returns the horizon (instants it may run)."""

    def act(self, k: int, x: np.ndarray) -> np.ndarray:
        """The control u (n,) at instant k from the measured state x(k)."""

    def observe(self, k: int, u_applied: np.ndarray, x_next: np.ndarray) -> bool:
        """The applied control and the next measured state; True stops the trial."""

    def end_trial(self, *, learn: bool = True, reached: int | None = None) -> Report:
        """Finish the trial (learn from samples 0 … ``reached`` if ``learn``)."""


@runtime_checkable
class LearningController(Controller, Protocol):
    """A controller that changes from trial to trial: its state is checkpointed."""

    def state_dict(self) -> dict[str, np.ndarray]:
        """Everything needed to continue bit-for-bit."""

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a :meth:`state_dict`."""


@dataclasses.dataclass
class BaselineReport:
    """What one baseline trial did (arrays over the samples reached).

    Attributes:
        iteration: trial index i.
        horizon: instants the trial was allowed to run (always N).
        reached: last sample reached.
        stopped: always False (nothing but a fault stops a baseline's trial).
        x: (reached+1, 2n) measured states; u: (reached, n) applied torques.
        updated: (reached,) bool, instants whose data changed what it knows.
        events: none (no segmentation).
    """

    iteration: int
    horizon: int
    reached: int
    x: np.ndarray
    u: np.ndarray
    updated: np.ndarray
    stopped: bool = False
    events: tuple = ()

    @property
    def n_updated(self) -> int:
        return int(np.count_nonzero(self.updated))


def positive(name: str, value: float) -> float:
    """``value`` as a float, or ConfigError unless finite and > 0."""
    if not (np.isfinite(value) and value > 0):
        raise ConfigError(name, value, "a positive number")
    return float(value)


class BaselineController(abc.ABC):
    """A torque-driven arm's baseline along its trajectory (the :class:`Controller` protocol).

    Subclasses give the torque (:meth:`torque`) and, if they learn, what a
    finished trial teaches them (:meth:`_finish`). Trials always run the full
    horizon N: there is no segmentation, nothing stops a trial but a fault
    the loop detects (NaN, MuJoCo instability).

    x = (q, q̇) (2n,), e = q_d − q (rad), u the joint torques (N·m), held for τ.

    Args:
        env: the arm plant (its trajectory, τ, torque limits; its
            :meth:`model_access` for the subclasses that know the model).

    Attributes:
        name: registry key.
        knows: what of the plant's model the controller is given.
    """

    name: str = "baseline"
    knows: str = "nothing"

    def __init__(self, env: Any) -> None:
        traj = env.trajectory
        self.trajectory = traj
        n = traj.q.shape[1]
        # Λ only defines the output z; baselines use x_d and the error on q
        self.problem = TrackingProblem.for_robot(traj.q, traj.qd, traj.tau, np.ones(n))
        self.limits = np.asarray(env.torque_limits, float).copy()
        self.iteration = 0
        self._trial: dict | None = None

    # ------------------------------------------------------------ protocol
    def start_trial(self) -> int:
        N, n, m = self.problem.N, self.problem.n, self.problem.m
        self._trial = {"x": np.zeros((N + 1, m)), "u": np.zeros((N, n)), "reached": 0}
        return N

    def act(self, k: int, x: np.ndarray) -> np.ndarray:
        self._trial["x"][k] = x
        n = self.problem.n
        return self.torque(k, x[:n], x[n:])

    def observe(self, k: int, u_applied: np.ndarray, x_next: np.ndarray) -> bool:
        tr = self._trial
        tr["u"][k] = u_applied
        tr["x"][k + 1] = x_next
        tr["reached"] = k + 1
        return False

    def end_trial(self, *, learn: bool = True, reached: int | None = None) -> BaselineReport:
        tr = self._trial
        if tr is None:
            raise RuntimeError("end_trial() without start_trial()")
        K = tr["reached"] if reached is None else min(reached, tr["reached"])
        updated = self._finish(tr["x"][: K + 1], tr["u"][:K], learn)
        report = BaselineReport(
            iteration=self.iteration,
            horizon=self.problem.N,
            reached=K,
            x=tr["x"][: K + 1].copy(),
            u=tr["u"][:K].copy(),
            updated=updated,
        )
        if learn:
            self.iteration += 1
        self._trial = None
        return report

    # ------------------------------------------------------------ subclass
    @abc.abstractmethod
    def torque(self, k: int, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """u (n,), N·m, at instant k from q (n,) rad and q̇ (n,) rad/s."""

    def _finish(self, x: np.ndarray, u: np.ndarray, learn: bool) -> np.ndarray:
        """End of a trial with states x (K+1, 2n) and applied torques u (K, n).

        Learn from it (``learn``), or leave the controller as it was before
        the trial (a frozen evaluation trial). Returns the (K,) bool mask of
        the instants that changed what the controller knows.
        """
        return np.zeros(u.shape[0], bool)

    def gains(self) -> dict[str, Any]:
        """The gains, as a plain mapping (for tables and result configs)."""
        return {}


class LearningBaseline(BaselineController):
    """A baseline that learns: its iteration (and the subclass's arrays) are checkpointed."""

    def state_dict(self) -> dict[str, np.ndarray]:
        return {"iteration": np.array(self.iteration)}

    def load_state_dict(self, state: dict[str, np.ndarray]) -> None:
        self.iteration = int(state["iteration"])
