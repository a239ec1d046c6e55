"""The departures that act at a trial's boundaries, one module each, and :func:`build`.

:func:`build` is the only place that reads their settings and encodes their
dependencies (the probe needs the floor, the one-offs and the retraction need
the probe). A new departure is one module with a :class:`Stage`, its
ControllerConfig field and one line here. The order of the list is the order
of every hook (the probe's P is updated before the one-offs and the
retraction read it; the retraction keeps its second estimates before the
error weighting discounts F).

=====================  =========================  ====================================
stage                  module                     hooks
=====================  =========================  ====================================
``init = neighbour``   ``neighbour.py``           start_trial, after_trial (extend)
``probe``              ``probing.py``             start_trial, before_update, state
``one_off_ratio``      ``one_off.py``             exclude, state
``retraction``         ``retraction.py``          before/after_update, carry, state
``error_weighting``    ``error_weighting.py``     before_update (sets ρ), state
``position_learning``  ``position_learning.py``   after_trial
``settle``             ``settle.py``              gate, after_trial, state
=====================  =========================  ====================================

The other departures are parameters of the parts they change, not stages:
``window`` and ``forgetting`` of the update (core/fit.py), ``prior_scale`` of the
networks' F(k, 0), ``floor`` and ``svd_alignment`` of the modification's
rule (core/rules.py), ``segments.reset_allowance`` of the judged error.
"""

from __future__ import annotations

from itnn_mujoco.core.basis import make_basis
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.problem import TrackingProblem
from itnn_mujoco.core.rules import Rule
from itnn_mujoco.core.stages.base import Host, Stage
from itnn_mujoco.core.stages.error_weighting import ErrorWeighting
from itnn_mujoco.core.stages.neighbour import NeighbourInit
from itnn_mujoco.core.stages.one_off import OneOff
from itnn_mujoco.core.stages.position_learning import PositionLearning
from itnn_mujoco.core.stages.probing import Probing
from itnn_mujoco.core.stages.retraction import Retracting
from itnn_mujoco.core.stages.settle import Settling

__all__ = ["Host", "Stage", "build"]


def build(config: ControllerConfig, problem: TrackingProblem, rule: Rule) -> list[Stage]:
    """The stages of ``config`` for ``problem``, in hook order; ``rule`` the modification's
    (the probe measures the floor's metric).

    Raises:
        ValueError: the probe on a problem without input limits.
    """
    N, n = problem.N, problem.n
    reach = config.window + 1  # samples an event's force reaches an instant's update
    stages: list[Stage] = []
    if config.init == "neighbour":
        stages.append(NeighbourInit())
    probe = None
    if config.probe > 0 and config.floor > 0:  # the probe measures the floor's metric
        if problem.u_max is None:
            raise ValueError(
                f"probe = {config.probe}: the probe sizes its excitation by the plant's "
                "input limits, and this problem declares none (TrackingProblem.u_max); "
                "declare them, or set probe = 0 (the floor's scale is then cγ)"
            )
        probe = Probing(config, problem, rule)
        stages.append(probe)
    if probe is not None and config.one_off_ratio > 0:
        stages.append(OneOff(probe, config.one_off_ratio, reach, N))
    if probe is not None and config.retraction > 0:
        d = (n + 1) * make_basis(config.basis, problem.m).size
        stages.append(Retracting(probe, config.retraction, reach, N, d, n))
    if config.error_weighting:
        stages.append(ErrorWeighting(config.segments.omega_d, N))
    if config.position_learning > 0:
        stages.append(PositionLearning(config.position_learning, config.position_leakage))
    if config.settle > 0:
        stages.append(Settling(config.settle, config.settle_gain))
    return stages
