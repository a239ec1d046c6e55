"""``probe``: the floor's metric P(k) ≈ G measured with a random excitation.

The first ``probe_trials`` visits of each instant (more while its window is not
measured, at most :data:`MAX_PROBE_VISITS` × ``probe_trials``) add a random
±a ū torque d(k) to law (25)'s; at the trial's end the samples the plant applied
as requested enter the probe's sums (:mod:`~itnn_mujoco.core.probe`), and the
floor rule's metric becomes the Cholesky factors of the coupling they measure
(before any measurement the prior P₀: an output error of Ω commands ū). It
needs the floor (the metric is the floor's) and the plant's input limits.
"""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.probe import excitation, make_probe, prior_coupling
from itnn_mujoco.core.problem import TrackingProblem
from itnn_mujoco.core.rules import Rule
from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.trial import Trial, TrialEnd

__all__ = ["MAX_PROBE_VISITS", "Probing"]

#: an instant is probed on at most this many × ``ControllerConfig.probe_trials`` visits
MAX_PROBE_VISITS = 3


class Probing(Stage):
    """The excitation, the probe's sums and the floor's metric.

    Attributes:
        estimator: the probe's sums (:class:`~itnn_mujoco.core.probe.Probe`).
        P0: (n, n) the prior coupling (doubled after a trial whose probed steps
            mostly saturated).
        P: (N, n, n) the coupling the floor uses; measured: (N,) bool, the instants
            whose window measured it.
    """

    name = "probe"

    def __init__(self, config: ControllerConfig, problem: TrackingProblem, rule: Rule) -> None:
        N, n = problem.N, problem.n
        self.amplitude, self.trials = config.probe, config.probe_trials
        self.u_max, self.tau = problem.u_max, problem.tau
        self.rule = rule
        self.estimator = make_probe(
            config.probe_axis, N, n, window=10 * n, run_floor=config.probe_run_floor
        )
        e_omega = config.segments.omega * np.abs(problem.position_map()).sum(axis=1)
        self.P0 = prior_coupling(e_omega, problem.u_max, problem.tau)
        self.P = np.zeros((N, n, n))
        self.measured = np.zeros(N, bool)
        self.update_metric()

    def update_metric(self) -> None:
        """The floor's metric: Cholesky factors of the probe's P(k), (N, n, n)."""
        self.P, self.measured = self.estimator.coupling(self.P0)
        self.rule.metric = np.linalg.cholesky(self.P)

    def start_trial(self, host: Host, trial: Trial) -> None:
        # an instant is probed on its first probe_trials visits, and until its window
        # is measured (holds enough samples the plant applied as requested), but on no
        # more than MAX_PROBE_VISITS × probe_trials visits (an instant whose torque
        # stays at the limits cannot be measured)
        N, n = host.problem.N, host.problem.n
        visits = self.estimator.visits
        want = (visits < self.trials) | ~self.measured
        fresh = want & (visits < MAX_PROBE_VISITS * self.trials)  # (N,)
        signs = excitation(0, trial.iteration, N, n)
        trial.dither = signs * (self.amplitude * self.u_max) * fresh[:, None]
        trial.u_req = np.full((N, n), np.nan)

    def before_update(self, host: Host, end: TrialEnd) -> None:
        if not end.probed.any():  # a trial that probed nothing changes no sum
            return
        K = end.K
        # samples whose torque the plant applied as requested (not saturated)
        keep = np.all(np.abs(end.u - end.trial.u_req[:K]) <= 1e-6 * self.u_max, 1)
        self.estimator.add(end.z, end.u, end.trial.dither[:K], self.tau, keep)
        if np.mean(~keep[end.probed]) > 0.5:
            # most probed steps saturated: the prior's feedback is too stiff for
            # this arm (it chatters against the limits); soften it for the next trial
            self.P0 = 2.0 * self.P0
        self.update_metric()

    def state(self) -> dict[str, np.ndarray]:
        return {**self.estimator.state(), "probe_prior": self.P0}

    def load(self, state: dict) -> None:
        self.estimator.load(state)
        if "probe_prior" in state:
            self.P0 = np.array(state["probe_prior"], dtype=float).reshape(self.P0.shape)
        self.update_metric()
