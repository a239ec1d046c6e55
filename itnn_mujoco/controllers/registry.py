"""Every controller by name: what ``itnn train --controller`` and ``itnn compare`` build.

===================  ===================================  ==========  =====================
name                 law                                  learns      knows of the model
===================  ===================================  ==========  =====================
``nn``               law (25), the paper's NN controller  iterations  nothing of f, G
``law11``            law (11), no SVD modification        iterations  nothing of f, G
``pd_gravity``       PD + exact gravity                   no          g(q), diag M(q_d(0))
``computed_torque``  inverse dynamics of the exact model  no          exact model
``arimoto_ilc``      PD feedback + PD-type ILC            iterations  diag M(q_d(0))
``adaptive_rbf``     Slotine–Li adaptive RBF network      time        diag M(q_d(0))
===================  ===================================  ==========  =====================

``ilc`` is another name for ``arimoto_ilc``. Gains of the baselines are
scaled per joint by m_j = diag M(q_d(0)) (armature included; the Jaco's
≈ 4.3 / 2.0 kg·m²), so one bandwidth ω (rad/s) means the same closed loop on
every joint and task. The defaults came from a sweep on both shipped tasks
(see ``docs/compare``).

To add a controller: a module beside these with a class that speaks
:class:`~itnn_mujoco.controllers.base.Controller` (and ``state_dict`` /
``load_state_dict`` if it learns), and one line in :data:`CONTROLLERS`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

from itnn_mujoco.controllers.adaptive_rbf import AdaptiveRBF
from itnn_mujoco.controllers.base import Controller, LearningBaseline
from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.controllers.ilc import ArimotoILC
from itnn_mujoco.controllers.law11 import law11_controller
from itnn_mujoco.controllers.nn import KNOWS as NN_KNOWS
from itnn_mujoco.controllers.nn import make_controller
from itnn_mujoco.controllers.pd_gravity import PDGravity
from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.errors import ConfigError

__all__ = ["ALIASES", "BASELINES", "CONTROLLERS", "ControllerKind", "build", "canonical"]


@dataclasses.dataclass(frozen=True)
class ControllerKind:
    """A controller the package ships.

    Attributes:
        name: registry key.
        label: its name in tables.
        knows: what of the plant's model it is given.
        learns: it changes from trial to trial (a checkpoint saves its state).
        build: ``(env, config, **gains) → controller``.
        takes_config: it is built from a :class:`ControllerConfig` (the task's
            ``[controller]`` table, ``--scheme``, ``--set controller.*``); a
            baseline has its own gains instead, and only the config's Ω_D
            (``segments.omega_d``, the precision of ``converged_iteration``)
            applies to it.
    """

    name: str
    label: str
    knows: str
    learns: bool
    build: Callable[..., Controller]
    takes_config: bool = False


def _baseline(cls: type) -> Callable[..., Controller]:
    def build(env: Any, config: ControllerConfig, **gains: Any) -> Controller:
        del config  # the NN's settings: a baseline has its own gains
        try:
            return cls(env, **gains)
        except TypeError as exc:
            raise ConfigError(f"baseline {cls.name}", gains, f"gains it takes ({exc})") from None

    return build


def _nn(env: Any, config: ControllerConfig, **gains: Any) -> Controller:
    if gains:
        raise ConfigError("controller nn", gains, "no gains (set controller.* in the task)")
    return make_controller(env, config)


def _law11(env: Any, config: ControllerConfig, state: Any = None, **gains: Any) -> Controller:
    if gains:
        raise ConfigError("controller law11", gains, "no gains (set controller.* in the task)")
    return law11_controller(env, config, state)


BASELINES: dict[str, type] = {
    cls.name: cls for cls in (PDGravity, ComputedTorque, ArimotoILC, AdaptiveRBF)
}
"""The baselines' classes by name."""

CONTROLLERS: dict[str, ControllerKind] = {
    k.name: k
    for k in (
        ControllerKind("nn", "NN, law (25)", NN_KNOWS, True, _nn, takes_config=True),
        ControllerKind("law11", "NN, law (11)", NN_KNOWS, True, _law11, takes_config=True),
        *(
            ControllerKind(
                cls.name, label, cls.knows, issubclass(cls, LearningBaseline), _baseline(cls)
            )
            for cls, label in (
                (PDGravity, "PD + gravity"),
                (ComputedTorque, "computed torque (exact model)"),
                (ArimotoILC, "Arimoto PD-type ILC"),
                (AdaptiveRBF, "adaptive RBF (Slotine–Li)"),
            )
        ),
    )
}
"""Every controller by name."""

ALIASES = {"ilc": "arimoto_ilc"}


def canonical(name: str) -> str:
    """The registry key of ``name`` (an alias resolved); ConfigError listing the valid ones."""
    name = ALIASES.get(name, name)
    if name not in CONTROLLERS:
        raise ConfigError("controller", name, "one of " + ", ".join([*CONTROLLERS, *ALIASES]))
    return name


def build(name: str, env: Any, config: ControllerConfig, **gains: Any) -> Controller:
    """The controller ``name`` on ``env`` (``config``: the NN's settings; ``gains``: a baseline's).

    Raises:
        ConfigError: unknown name (the message lists the valid ones) or a bad gain.
    """
    return CONTROLLERS[canonical(name)].build(env, config, **gains)
