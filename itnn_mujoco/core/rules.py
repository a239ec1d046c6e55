"""The modification's rules: which Ḡ law (25) inverts (paper §4 and the ``floor``).

One small class per rule, one :func:`build_rule` that reads the settings:

=================  ==========================  =====================================
rule               settings                    Ḡ
=================  ==========================  =====================================
:class:`Unmodified` ``modification = false``    Ĝ (law (11))
:class:`Threshold`  ``floor = 0``                the paper's SVD modification (12)–(24)
:class:`Floor`      ``floor > 0``               the symmetric part of Ĝ with its
                                               eigenvalues lifted to ≥ g₀ (in the
                                               metric P = L Lᵀ when one is set)
=================  ==========================  =====================================

A rule's ``compiled`` says whether the kernel (:mod:`~itnn_mujoco.core.kernel`)
implements it: the kernel's coverage asks the rule. The floor's ``metric`` is
the only state a rule holds; the probe (core/stages/probing.py) writes it.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.modification import Modified, modify

__all__ = ["Floor", "Rule", "Threshold", "Unmodified", "build_rule"]


@dataclasses.dataclass
class Rule:
    """The base: the threshold T and intensity c every rule reports its p against.

    Attributes:
        threshold: T > 0 (p = #{σ > T} is recorded under every rule).
        c: the modification's intensity c in (0, 1).
        metric: (N, n, n) lower-triangular Cholesky factors of the floor's metric
            P(k), or None (Ḡ ≥ g₀ I); only :class:`Floor` reads it.
    """

    threshold: float
    c: float
    metric: np.ndarray | None = None

    #: law (25) with a modification (False: law (11), Ḡ = Ĝ)
    modifies = True
    #: the compiled kernel implements this rule
    compiled = True

    def coefficients(self) -> tuple[float, float]:
        """(a, b) of the floor level g₀ = a + b‖φ‖ (0, 0: no floor)."""
        return 0.0, 0.0

    def modify(
        self, W: np.ndarray, F: np.ndarray, phi: np.ndarray, k: int, g0: float, with_W_bar: bool
    ) -> Modified:
        """Ḡ, f̄ and the diagnostics of instant k (W (d, n), F (d, d), phi (L,))."""
        return modify(W, F, phi, threshold=self.threshold, c=self.c, with_W_bar=with_W_bar)


@dataclasses.dataclass
class Unmodified(Rule):
    """Law (11): Ĝ inverted as it is."""

    modifies = False


@dataclasses.dataclass
class Threshold(Rule):
    """The paper's rule: directions with σ ≤ T modified with intensity c (12)–(24).

    ``align``: tie-break the SVD's null spaces (``svd_alignment``; numpy path only).
    """

    align: bool = False

    @property
    def compiled(self) -> bool:  # type: ignore[override]
        return not self.align

    def modify(self, W, F, phi, k, g0, with_W_bar):
        return modify(
            W, F, phi, threshold=self.threshold, c=self.c, with_W_bar=with_W_bar, align=self.align
        )


@dataclasses.dataclass
class Floor(Rule):
    """Ḡ = V max(Λ, g₀) Vᵀ from the symmetric part of Ĝ, g₀ = ϑ s ‖φ‖ (``floor`` = ϑ).

    s = 1 in a metric P (``metric`` set: Ḡ ≥ g₀ P), else cγ (Ḡ ≥ g₀ I).
    """

    floor: float = 1.0
    gamma: float = 1.0

    def coefficients(self) -> tuple[float, float]:
        scale = 1.0 if self.metric is not None else self.c * self.gamma
        return 0.0, self.floor * scale

    def modify(self, W, F, phi, k, g0, with_W_bar):
        return modify(
            W,
            F,
            phi,
            threshold=self.threshold,
            c=self.c,
            with_W_bar=with_W_bar,
            floor=g0,
            metric=None if self.metric is None else self.metric[k],
        )


def build_rule(config: ControllerConfig) -> Rule:
    """The rule of ``config`` (the one place that reads ``modification``, ``floor``
    and ``svd_alignment``)."""
    T, c = config.threshold, config.c
    if not config.modification:
        return Unmodified(T, c)
    if config.floor > 0:
        return Floor(T, c, floor=config.floor, gamma=config.gamma)
    return Threshold(T, c, align=config.svd_alignment)
