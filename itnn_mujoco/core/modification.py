"""Singularity-free modification of the coupling estimate (eqs. 12–24).

At each control step, with the current basis φ and the weights of the last
trial (ALGORITHM.md §4):

1. SVD  Ĝ = Ŵ_gᵀ Φ = U₁ S₁ V₁ᵀ, σ₁ ≥ … ≥ σ_n; p = #{σ > T}.
2. If p = n: β = 0. Else, with F_nL the last nL rows of F (nL × d):
   M = F_nLᵀ Φ V₁[:, p:]  (d × (n−p)),  thin SVD M = U₂ S₂ V₂ᵀ,
   λ = U₂ V₂ᵀ  (d × (n−p)),   β = c [0_{d×p}  λ] U₁ᵀ  (d × n).        (17, 20)
3. W̄ = Ŵ + F β                                                       (24)
4. Theorem 1 (strict form): |det(W̄_gᵀ Φ)| ≥ c^{n−p} T^p σ'_{n−p}^{n−p},
   σ' the singular values of M.

Since F is symmetric, F_nLᵀ Φ = F[:, L:] Φ and the modified quantities are

    Ḡ = Ĝ + βᵀ F[:, L:] Φ,   f̄ = f̂ + βᵀ F[:, :L] φ.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.linalg import lapack

from itnn_mujoco.core.network import coupling, drift

__all__ = ["Modified", "modify", "theorem1_bound"]


class Modified(NamedTuple):
    """The modified network at one instant and its diagnostics.

    Attributes:
        W_bar: (d, n) W̄ = Ŵ + Fβ (eq. 24); Ŵ itself when p = n.
        f_bar: (n,) W̄_fᵀ φ.
        G_bar: (n, n) W̄_gᵀ Φ.
        sigma: (n,) singular values of Ĝ, largest first.
        p: number of σ above the threshold T.
        sigma_prime: (n−p,) singular values of M (empty when p = n).
        bound: the strict Theorem-1 bound c^{n−p} T^p σ'_min^{n−p} (T^n if p = n).
        absdet: |det Ḡ|.
        beta: (d, n) β of eq. (17).
    """

    W_bar: np.ndarray
    f_bar: np.ndarray
    G_bar: np.ndarray
    sigma: np.ndarray
    p: int
    sigma_prime: np.ndarray
    bound: float
    absdet: float
    beta: np.ndarray


def theorem1_bound(c: float, T: float, p: int, n: int, sigma_prime_min: float) -> float:
    """c^{n−p} T^p σ'^{n−p} (ALGORITHM.md §4, errata: the strict form)."""
    q = n - p
    return float(c**q * T**p * (sigma_prime_min**q if q else 1.0))


def modify(
    W: np.ndarray,
    F: np.ndarray,
    phi: np.ndarray,
    *,
    threshold: float,
    c: float,
    with_W_bar: bool = True,
    align: bool = False,
    floor: float = 0.0,
    metric: np.ndarray | None = None,
) -> Modified:
    """Apply the SVD modification at one instant.

    Args:
        W: (d, n) Ŵ(k, i−1).
        F: (d, d) F(k, i−1), symmetric positive definite.
        phi: (L,) φ(k, x(k, i)).
        threshold: T > 0.
        c: 0 < c < 1.
        with_W_bar: also form the full W̄ = Ŵ + Fβ (the control law needs
            only f̄ and Ḡ; skipping W̄ saves a d×d×n product).
        align: tie-break the SVD where it is not unique. Singular vectors of
            numerically zero singular values are any orthonormal bases of the
            two null spaces, and Ḡ depends on that choice (Theorem 1 does not).
            With ``align`` the left null basis is the one closest to the right
            one (U₁ₙ = polar((I − U₁ᵣU₁ᵣᵀ)V₁ₙ)), so the modification adds a
            positive-definite-like term there, as it does from zero weights
            (Ḡ = cγ‖φ‖ I). Without it: whatever LAPACK returns (the paper).
        floor: g₀ > 0 replaces the threshold rule (for plants whose G is
            symmetric positive definite, e.g. a torque-driven arm):
            Ḡ = V max(Λ, g₀) Vᵀ, the symmetric part VΛVᵀ of Ĝ with every
            eigenvalue below g₀ lifted to g₀ (continuous in Ŵ, no T, no SVD
            choice; Ḡ ≥ g₀ I). See :func:`_modify_floor`.
        metric: (n, n) lower-triangular L with LLᵀ = P, a reference coupling
            (the probe's, :mod:`~itnn_mujoco.core.probe`): the floor is then
            taken in P's metric, Ḡ ≥ g₀ P instead of Ḡ ≥ g₀ I.

    Returns:
        A :class:`Modified`.
    """
    L = phi.shape[-1]
    d, n = W.shape
    G = coupling(W, phi)  # (n, n)   Ĝ = W_gᵀ Φ
    f = drift(W, phi)  # (n,)   f̂ = W_fᵀ φ
    U1, sigma, V1t = svd(G)
    p = int(np.count_nonzero(sigma > threshold))
    if floor > 0:
        return _modify_floor(W, F, phi, G, f, sigma, floor, with_W_bar, metric)
    if align and p < n:
        U1 = _align_null_space(U1, sigma, V1t)
    if p == n:
        return Modified(
            W.copy() if with_W_bar else W,
            f,
            G,
            sigma,
            n,
            _EMPTY,
            float(threshold**n),
            float(np.prod(sigma)),
            np.zeros((d, n)),
        )
    # F[:, L:] Φ : (d, n); column j = F[:, L + jL : L + (j+1)L] φ   (= F_nLᵀ Φ, F symmetric)
    FPhi = F[:, L:].reshape(d, n, L) @ phi
    M = FPhi @ V1t[p:].T  # (d, n−p)   = F_nLᵀ Φ V1n
    U2, sp, V2t = svd(M, thin=True)
    beta = (c * (U2 @ V2t)) @ U1[:, p:].T  # (d, n): c [0 λ] U1ᵀ with λ = U2 V2ᵀ (17, 20)
    G_bar = G + beta.T @ FPhi
    f_bar = f + beta.T @ (F[:, :L] @ phi)
    W_bar = W + F @ beta if with_W_bar else W
    absdet = abs_det(G_bar)
    bound = theorem1_bound(c, threshold, p, n, float(sp[-1]))
    return Modified(W_bar, f_bar, G_bar, sigma, p, sp, bound, absdet, beta)


def _modify_floor(W, F, phi, G, f, sigma, g0, with_W_bar, metric=None) -> Modified:
    """Ḡ = V max(Λ, g₀) Vᵀ with V Λ Vᵀ = (Ĝ + Ĝᵀ)/2: the symmetric part of Ĝ, floored.

    For a torque-driven arm with z = q̇ + Λq the true coupling is G ≈ M⁻¹,
    symmetric positive definite. The floored Ḡ is too: Ḡ ≥ g₀ I, so
    |det Ḡ| ≥ g₀ⁿ (Theorem 1's role), and every eigenvalue of G Ḡ⁻¹ is real
    and lies in (0, λ_max(G)/g₀]: the per-step propagation δz(k+1) =
    (I − G Ḡ⁻¹) δz(k) has spectral radius < 1 whenever g₀ > λ_max(G)/2 —
    the condition trial 0 (Ḡ = cγ‖φ‖ I) needs anyway. A spectral function of
    a symmetric matrix with a 1-Lipschitz scalar map (max(·, g₀)) is
    1-Lipschitz in the Frobenius norm: Ḡ is continuous in Ŵ and does not
    depend on which eigenvectors LAPACK returns (no null-space choice).

    With a metric P = LLᵀ the same is done in P's coordinates:
    Ḡ = L Ṽ max(Λ̃, g₀) Ṽᵀ Lᵀ with Ṽ Λ̃ Ṽᵀ = L⁻¹ (Ĝ + Ĝᵀ)/2 L⁻ᵀ, so Ḡ ≥ g₀ P,
    |det Ḡ| ≥ g₀ⁿ det P, and the eigenvalues of G Ḡ⁻¹ lie in
    (0, λ_max(P⁻¹G)/g₀]: a contraction when P ≥ G/(2g₀) in every direction,
    which a P measured near G gives with a factor-2 margin at g₀ = 1.

    X = Ḡ − Ĝ; with A = F_nLᵀ Φ (d × n, full column rank), β = A (AᵀA)⁻¹ Xᵀ
    gives βᵀA = X, so W̄ = Ŵ + Fβ keeps the form of (24). ``p`` counts the
    eigenvalues of the symmetric part above g₀; ``sigma_prime`` is empty.
    """
    L = phi.shape[-1]
    d, n = W.shape
    S = 0.5 * (G + G.T)
    if metric is None:
        lam, V = np.linalg.eigh(S)
        G_bar = (V * np.maximum(lam, g0)) @ V.T
        det_metric = 1.0
    else:
        Li = np.linalg.inv(metric)
        lam, V = np.linalg.eigh(Li @ S @ Li.T)
        LV = metric @ V
        G_bar = (LV * np.maximum(lam, g0)) @ LV.T
        det_metric = float(np.prod(np.diag(metric))) ** 2
    p = int(np.count_nonzero(lam > g0))
    X = G_bar - G
    A = F[:, L:].reshape(d, n, L) @ phi  # (d, n)
    beta = A @ np.linalg.solve(A.T @ A, X.T)
    f_bar = f + beta.T @ (F[:, :L] @ phi)
    W_bar = W + F @ beta if with_W_bar else W
    absdet = float(np.prod(np.maximum(lam, g0))) * det_metric
    return Modified(W_bar, f_bar, G_bar, sigma, p, _EMPTY, float(g0**n) * det_metric, absdet, beta)


def svd(A: np.ndarray, *, thin: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """U, σ, Vᵀ of A (LAPACK gesdd, as numpy.linalg.svd, without its per-call overhead)."""
    U, s, Vt, info = lapack.dgesdd(A, full_matrices=0 if thin else 1)
    if info != 0:  # not converged (or bad input): numpy's error handling
        return np.linalg.svd(A, full_matrices=not thin)
    return U, s, Vt


def _align_null_space(U1: np.ndarray, sigma: np.ndarray, V1t: np.ndarray) -> np.ndarray:
    """U₁ with its null-space columns replaced by polar((I − U₁ᵣU₁ᵣᵀ) V₁ₙ)."""
    r = int(np.count_nonzero(sigma > 1e-10 * max(float(sigma[0]), 1e-300)))
    n = len(sigma)
    if r == n:
        return U1
    Ur = U1[:, :r]
    A = V1t[r:].T - Ur @ (Ur.T @ V1t[r:].T)  # (n, n−r)
    Ua, sa, Vat = svd(A, thin=True)
    if sa[-1] < 1e-8:  # V₁ₙ nearly inside span(U₁ᵣ): keep LAPACK's basis
        return U1
    out = U1.copy()
    out[:, r:] = Ua @ Vat
    return out


def abs_det(A: np.ndarray) -> float:
    """|det A| from an LU factorisation (LAPACK getrf)."""
    lu, _, info = lapack.dgetrf(A)
    if info < 0:
        return abs(float(np.linalg.det(A)))
    return abs(float(np.prod(np.diagonal(lu))))


_EMPTY = np.zeros(0)
_EMPTY.setflags(write=False)
