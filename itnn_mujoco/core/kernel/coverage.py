"""Which configurations the compiled kernel implements: the modification's rule answers.

The step is the rule's (:mod:`~itnn_mujoco.core.rules`) and the basis's; the
departures that act at a trial's boundaries (core/stages/) never touch it. So
a rule says whether it is compiled (``Rule.compiled``), and a new stage needs
nothing here.
"""

from __future__ import annotations

from itnn_mujoco.core.kernel.step import BASIS_KINDS
from itnn_mujoco.core.rules import Rule, build_rule

__all__ = ["covers"]


def covers(config_or_rule, basis_kind: str | None = None) -> bool:
    """Whether the kernel implements the per-step path of a ControllerConfig, or of a
    modification rule with a basis kind."""
    if isinstance(config_or_rule, Rule):
        rule, kind = config_or_rule, basis_kind
    else:
        rule, kind = build_rule(config_or_rule), config_or_rule.basis.kind
    return bool(rule.compiled) and kind in BASIS_KINDS
