"""Dead-zone normalised least squares along the iteration axis (eqs. 6–10).

After trial i, for every instant k it reached, all at once (ALGORITHM.md §3):

    s      = 1 + ‖Y‖,   Ȳ = Y / s,   Δz̄ = Δz(k+1) / s
    E      = Δz̄/τ − Ŵ(k, i−1)ᵀ Ȳ                                   (8)
    w²     = EᵀE + Ȳᵀ F(k, i−1)² Ȳ                                   (9)
    δ      = η/s + μ',  δ̄² = α(δ² + εδ),  α = 1 + tr F(k, 0)         (7)
    λ      = 0 if w² ≤ δ̄² else 1                                 (dead zone)
    F(k,i) = F − λ F Ȳ Ȳᵀ F / (1 + λ Ȳᵀ F Ȳ)                         (10)
    Ŵ(k,i) = Ŵ + λ F(k, i) Ȳ Eᵀ

With η = μ' = 0 the dead zone is empty and this is plain normalised
recursive least squares. Every function here is pure: inputs are not
modified, new arrays are returned.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["Update", "dead_zone_update", "discount", "windowed_update"]


class Update(NamedTuple):
    """Result of one batched update over K instants.

    Attributes:
        W: (K, d, n) new Ŵ.
        F: (K, d, d) new F.
        updated: (K,) bool, λ = 1 (outside the dead zone).
        w2: (K,) augmented error w² (9).
        delta2: (K,) dead-zone width δ̄² (7).
        E: (K, n) normalised prediction error (8).
    """

    W: np.ndarray
    F: np.ndarray
    updated: np.ndarray
    w2: np.ndarray
    delta2: np.ndarray
    E: np.ndarray


def dead_zone_update(
    W: np.ndarray,
    F: np.ndarray,
    Y: np.ndarray,
    dz: np.ndarray,
    *,
    tau: float,
    eta: float,
    mu: float,
    epsilon: float,
    alpha: float | np.ndarray,
    active: np.ndarray | None = None,
    forgetting: float = 1.0,
    variance_limit: float | None = None,
) -> Update:
    """One step of eqs. (6)–(10) for K instants at once (no loop over k).

    With ``forgetting`` ρ < 1 (a departure from the paper, off by default) the
    update is exponentially weighted least squares,
    F(k,i) = [F − FȲȲᵀF/(ρ + ȲᵀFȲ)]/ρ, Ŵ(k,i) = Ŵ + λ F(k,i) Ȳ Eᵀ, and every
    eigenvalue of F(k,i) is capped at ``variance_limit`` (no wind-up: F ≤ F(k,0)
    in the Loewner order, as :func:`discount` does; a cap on tr F instead is met
    at once by the directions no sample excites and scales the forgetting away).

    Args:
        W: (K, d, n) Ŵ(k, i−1).
        F: (K, d, d) F(k, i−1), symmetric positive definite.
        Y: (K, d) regressors Y(k, x(k, i)) built with the applied control.
        dz: (K, n) output increments Δz(k+1, i) = z(k+1, i) − z(k, i).
        tau: Sampling period τ (s).
        eta: η ≥ 0 (bound of ε₁).
        mu: μ' ≥ 0.
        epsilon: ε > 0.
        alpha: α = 1 + tr F(k, 0), scalar or (K,).
        active: optional (K,) bool; inactive instants are left unchanged.
        forgetting: ρ ∈ (0, 1]; 1 is the paper's least squares.
        variance_limit: bound of every eigenvalue of F(k, i) when ρ < 1 (the prior's
            variance; default: unbounded).

    Returns:
        An :class:`Update`.
    """
    W = np.asarray(W, float)
    F = np.asarray(F, float)
    Y = np.asarray(Y, float)
    dz = np.asarray(dz, float)
    s = 1.0 + np.linalg.norm(Y, axis=-1)  # (K,)
    Yb = Y / s[:, None]  # (K, d)
    E = dz / (s[:, None] * tau) - np.einsum("kdn,kd->kn", W, Yb)  # (K, n)   (8)
    FY = np.einsum("kab,kb->ka", F, Yb)  # (K, d)  F Ȳ
    w2 = np.einsum("kn,kn->k", E, E) + np.einsum("ka,ka->k", FY, FY)  # (9)
    delta = eta / s + mu
    delta2 = alpha * (delta**2 + epsilon * delta)  # (7)
    lam = w2 > delta2
    if active is not None:
        lam &= np.asarray(active, bool)
    if not lam.any():
        return Update(W.copy(), F.copy(), lam, w2, delta2, E)
    YFY = np.einsum("ka,ka->k", Yb, FY)  # Ȳᵀ F Ȳ
    if forgetting == 1.0:
        gain = np.where(lam, 1.0 / (1.0 + YFY), 0.0)  # λ / (1 + λ ȲᵀFȲ)
        F_new = F - gain[:, None, None] * FY[:, :, None] * FY[:, None, :]  # (10)
        # F(k,i) Ȳ = F Ȳ − F Ȳ (ȲᵀFȲ)/(1 + ȲᵀFȲ) = F Ȳ / (1 + ȲᵀFȲ)
        FnY = FY * gain[:, None]  # λ F(k, i) Ȳ
    else:
        rho = forgetting
        gain = np.where(lam, 1.0 / (rho + YFY), 0.0)
        F_new = F - gain[:, None, None] * FY[:, :, None] * FY[:, None, :]
        F_new[lam] /= rho
        FnY = FY * gain[:, None]  # F(k, i) Ȳ = F Ȳ / (ρ + ȲᵀFȲ)
        if variance_limit is not None:
            rows = np.flatnonzero(lam)
            capped, over = _cap_eigenvalues(F_new[rows], variance_limit)
            r = rows[over]  # only the rows over the cap are replaced
            F_new[r] = capped[over]
            # Ŵ moves with the F that is stored: F(k, i) Ȳ
            FnY[r] = np.einsum("kab,kb->ka", F_new[r], Yb[r])
    W_new = W + FnY[:, :, None] * E[:, None, :]
    return Update(W_new, F_new, lam, w2, delta2, E)


def discount(F: np.ndarray, rho: np.ndarray, limit: float) -> np.ndarray:
    """Forget the earlier data of K instants by ρ, the covariance kept ≤ the prior.

    F(k) / ρ(k) is weighted least squares in which every earlier sample's weight
    is multiplied by ρ (an information matrix ρ F⁻¹); then every eigenvalue of F
    is capped at ``limit`` (F ≤ limit · I = F(k, 0) in the Loewner order: no
    direction is ever less known than before any data). The cap acts per
    direction: a direction the samples excite is forgotten by ρ until it
    reaches the prior, one they never excite stays at the prior. (A cap on
    tr F instead is met at once by the unexcited directions, which hold
    almost all the trace, and scales the forgetting away.)

    Args:
        F: (K, d, d) symmetric positive definite.
        rho: (K,) in (0, 1].
        limit: the prior's variance, F(k, 0) = limit · I.

    Returns:
        (K, d, d) the discounted F.
    """
    return _cap_eigenvalues(np.asarray(F, float) / np.asarray(rho, float)[:, None, None], limit)[0]


def _cap_eigenvalues(F: np.ndarray, limit: float) -> tuple[np.ndarray, np.ndarray]:
    """F (K, d, d) symmetric with every eigenvalue capped at ``limit`` (rebuilt from its
    eigendecomposition), and (K,) which rows had one above it."""
    lam, V = np.linalg.eigh(F)
    return np.einsum("kij,kj,klj->kil", V, np.minimum(lam, limit), V), lam[:, -1] > limit


def windowed_update(
    W: np.ndarray,
    F: np.ndarray,
    Y: np.ndarray,
    dz: np.ndarray,
    valid: np.ndarray,
    **kw: float | np.ndarray,
) -> Update:
    """Sequential dead-zone updates with S samples per instant.

    Sample s of instant k is applied after samples 0 … s−1 (each step is
    :func:`dead_zone_update`, batched over k). Used by the data window:
    instant k learns from the samples k−w … k+w of the same trial.

    Args:
        W: (K, d, n); F: (K, d, d).
        Y: (K, S, d) regressors; dz: (K, S, n) increments.
        valid: (K, S) bool, which samples exist.
        **kw: tau, eta, mu, epsilon, alpha as in :func:`dead_zone_update`.

    Returns:
        The final :class:`Update`; ``updated`` is true where any sample updated,
        ``w2``, ``delta2`` and ``E`` are those of the last sample.
    """
    any_updated = np.zeros(W.shape[0], bool)
    res = None
    for s in range(Y.shape[1]):
        res = dead_zone_update(W, F, Y[:, s], dz[:, s], active=valid[:, s], **kw)
        W, F = res.W, res.F
        any_updated |= res.updated
    assert res is not None
    return res._replace(updated=any_updated)
