"""The local linear-in-weights networks of all N instants (paper eq. 4–5).

Shapes (ALGORITHM.md §2), with n outputs, L basis functions, d = (n+1)L:

    φ(k, x)   (L,)            basis
    Φ(k, x)   (nL, n)         block diagonal: column j holds φ in rows jL … jL+L−1
    Y(k)      (d,)            [φ ; u₁φ ; … ; u_nφ]  (= [φ ; Φ u])
    W(k)      (d, n)          Wᵀ = [W_fᵀ  W_gᵀ], W_f (L, n), W_g (nL, n)
    f̂ = W_fᵀ φ   (n,)        Ĝ = W_gᵀ Φ   (n, n)        Δz/τ ≈ Wᵀ Y

The functions below are pure and broadcast over leading dimensions; the one
stateful class, :class:`LocalNetworks`, holds Ŵ (N, d, n) and F (N, d, d).
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = [
    "LocalNetworks",
    "block_basis",
    "coupling",
    "drift",
    "regressor",
]


def regressor(phi: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Y = [φ ; u₁φ ; … ; u_nφ].

    Args:
        phi: (..., L) basis values.
        u: (..., n) control (the torque actually applied).

    Returns:
        (..., (n+1)L) regressor.
    """
    phi = np.asarray(phi, float)
    u = np.asarray(u, float)
    lead = np.broadcast_shapes(phi.shape[:-1], u.shape[:-1])
    L, n = phi.shape[-1], u.shape[-1]
    phi = np.broadcast_to(phi, (*lead, L))
    uphi = (u[..., :, None] * phi[..., None, :]).reshape(*lead, n * L)
    return np.concatenate([phi, uphi], axis=-1)


def block_basis(phi: np.ndarray, n: int) -> np.ndarray:
    """Φ(k, x): (..., L) → (..., nL, n), column j holds φ in rows jL … jL+L−1."""
    phi = np.asarray(phi, float)
    L = phi.shape[-1]
    out = np.zeros((*phi.shape[:-1], n, L, n))
    for j in range(n):
        out[..., j, :, j] = phi
    return out.reshape(*phi.shape[:-1], n * L, n)


def drift(W: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """f̂ = W_fᵀ φ: W (..., d, n), φ (..., L) → (..., n)."""
    L = phi.shape[-1]
    return (phi[..., None, :] @ W[..., :L, :])[..., 0, :]


def coupling(W: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Ĝ = W_gᵀ Φ: W (..., d, n), φ (..., L) → (..., n, n).

    Ĝ[m, j] = Σ_l W_g[jL + l, m] φ_l, so that Ĝ u = W_gᵀ (Φ u).
    """
    L = phi.shape[-1]
    n = W.shape[-1]
    Wg = W[..., L:, :].reshape(*W.shape[:-2], n, L, n)  # [..., j, l, m]
    if phi.ndim == 1:
        return (phi @ Wg).swapaxes(-1, -2)
    return (phi[..., None, None, :] @ Wg)[..., 0, :].swapaxes(-1, -2)


@dataclasses.dataclass
class LocalNetworks:
    """Ŵ and F of the N local networks, plus which instants were ever trained.

    Attributes:
        W: (N, d, n) weight estimates Ŵ(k).
        F: (N, d, d) covariances F(k), F(k, 0) = γ I.
        trained: (N,) whether instant k was ever updated.
        n: number of outputs (joints).
        L: basis size.
        gamma: γ of F(k, 0).
    """

    W: np.ndarray
    F: np.ndarray
    trained: np.ndarray
    n: int
    L: int
    gamma: float

    @classmethod
    def zeros(cls, N: int, n: int, L: int, gamma: float) -> LocalNetworks:
        """No prior knowledge: Ŵ = 0, F = γ I for every instant."""
        d = (n + 1) * L
        W = np.zeros((N, d, n))
        F = np.broadcast_to(gamma * np.eye(d), (N, d, d)).copy()
        return cls(W, F, np.zeros(N, bool), n, L, float(gamma))

    @property
    def N(self) -> int:
        return self.W.shape[0]

    @property
    def d(self) -> int:
        return self.W.shape[1]

    @property
    def alpha(self) -> float:
        """α = 1 + tr F(k, 0) = 1 + dγ (eq. 7)."""
        return 1.0 + self.d * self.gamma

    def copy(self) -> LocalNetworks:
        return LocalNetworks(
            self.W.copy(), self.F.copy(), self.trained.copy(), self.n, self.L, self.gamma
        )

    def neighbour_sources(self) -> np.ndarray:
        """(N,) int: each instant's last trained instant at or before it (−1: none), the
        instant :meth:`fill_from_neighbours` copies from."""
        return np.maximum.accumulate(np.where(self.trained, np.arange(self.N), -1))

    def fill_from_neighbours(self) -> np.ndarray:
        """Give every never-trained instant Ŵ and F of the last trained instant before it.

        Returns the (N,) mask of instants filled.
        """
        src = self.neighbour_sources()
        fill = (~self.trained) & (src >= 0)
        if fill.any():
            self.W[fill] = self.W[src[fill]]
            self.F[fill] = self.F[src[fill]]
        return fill

    def copy_forward(self, start: int) -> None:
        """Instants start … N−1 take Ŵ and F of instant start−1 (a trained neighbour)."""
        if 0 < start < self.N:
            self.W[start:] = self.W[start - 1]
            self.F[start:] = self.F[start - 1]
