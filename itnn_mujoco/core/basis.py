"""Basis functions φ(k, x) ∈ R^L of the local networks (paper eq. 4).

Every basis reads the scaled deviation of the state from the desired state,

    ξ = (x − x_d(k)) / s            ξ ∈ R^m

which makes each network local to its trajectory point (the k-dependence of
φ(k, x)). All functions are vectorised: ``xi`` may have any leading shape
``(..., m)`` and the result has shape ``(..., L)``.

Kinds (``BasisConfig.kind``):

- ``constant``: φ = [1]                                         L = 1
- ``taylor``: φ = [1, ξ₁, …, ξ_m] (local first-order Taylor)     L = 1 + m
- ``rbf``: φ_i = exp(−‖ξ − p_i‖² / σ²), centres p at 0 and ±offset·e_j
                                                                L = 1 + 2m
- ``high_order``: φ_i = ∏_j ξ_j^{d_j}, every exponent vector with
  Σ d_j ≤ degree (the constant term included)                  L = C(m+D, D)
- ``fuzzy``: normalised products of Gaussian memberships,
  φ_i = ∏_j μ_ij(ξ_j) / Σ_l ∏_j μ_lj(ξ_j), same centres as ``rbf``
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from itnn_mujoco.core.config import BasisConfig

__all__ = ["Basis", "make_basis"]


@dataclasses.dataclass(frozen=True)
class Basis:
    """A basis φ(ξ) over scaled state deviations ξ ∈ R^m.

    Attributes:
        kind: One of the kinds in the module docstring.
        m: State dimension.
        scale: (m,) deviation scale s (state units).
        size: L, the number of basis functions.
    """

    kind: str
    m: int
    scale: np.ndarray
    size: int
    _centres: np.ndarray | None = None  # (L, m) rbf / fuzzy
    _width: float = 1.0
    _exponents: np.ndarray | None = None  # (L, m) high_order

    @property
    def centres(self) -> np.ndarray | None:
        """(L, m) the Gaussians' centres (rbf, fuzzy), else None."""
        return self._centres

    @property
    def width(self) -> float:
        """The Gaussians' width σ (rbf, fuzzy)."""
        return self._width

    @property
    def exponents(self) -> np.ndarray | None:
        """(L, m) the monomials' exponents (high_order), else None."""
        return self._exponents

    def deviation(self, x: np.ndarray, x_d: np.ndarray) -> np.ndarray:
        """ξ = (x − x_d) / s, shape (..., m)."""
        return (np.asarray(x) - np.asarray(x_d)) / self.scale

    def __call__(self, xi: np.ndarray) -> np.ndarray:
        """φ(ξ): (..., m) → (..., L)."""
        xi = np.asarray(xi, dtype=float)
        if self.kind == "constant":
            return np.ones((*xi.shape[:-1], 1))
        if self.kind == "taylor":
            return np.concatenate([np.ones((*xi.shape[:-1], 1)), xi], axis=-1)
        if self.kind in ("rbf", "fuzzy"):
            d2 = np.sum((xi[..., None, :] - self._centres) ** 2, axis=-1)
            g = np.exp(-d2 / self._width**2)
            if self.kind == "fuzzy":
                g = g / np.sum(g, axis=-1, keepdims=True)
            return g
        if self.kind == "high_order":
            return np.prod(xi[..., None, :] ** self._exponents, axis=-1)
        raise AssertionError(self.kind)

    def at(self, x: np.ndarray, x_d: np.ndarray) -> np.ndarray:
        """φ(k, x) for state x and desired state x_d(k): (..., m) → (..., L)."""
        return self(self.deviation(x, x_d))


def make_basis(config: BasisConfig, m: int) -> Basis:
    """The basis described by ``config`` for a state of dimension ``m``."""
    scale = config.scale_vector(m)
    scale.setflags(write=False)
    if config.kind == "constant":
        return Basis("constant", m, scale, 1)
    if config.kind == "taylor":
        return Basis("taylor", m, scale, 1 + m)
    if config.kind in ("rbf", "fuzzy"):
        eye = np.eye(m) * config.offset
        centres = np.vstack([np.zeros((1, m)), eye, -eye])
        centres.setflags(write=False)
        return Basis(config.kind, m, scale, centres.shape[0], centres, config.width)
    if config.kind == "high_order":
        exps = [e for total in range(config.degree + 1) for e in _compositions(total, m)]
        exponents = np.array(exps, dtype=float)
        exponents.setflags(write=False)
        return Basis("high_order", m, scale, exponents.shape[0], _exponents=exponents)
    raise AssertionError(config.kind)


def _compositions(total: int, m: int) -> list[tuple[int, ...]]:
    """All exponent vectors of length m with sum ``total`` (graded order)."""
    out = []
    for bars in itertools.combinations_with_replacement(range(m), total):
        e = [0] * m
        for j in bars:
            e[j] += 1
        out.append(tuple(e))
    return out
