"""Control laws (3), (11) and (25).

    u(k, i) = Ḡ⁻¹ ( (z_d(k+1) − z(k, i))/τ − f̄ + K e(k+1, i−1) )

with Ḡ, f̄ from the modified weights W̄ (law 25), from Ŵ unmodified (law 11),
or from the true f, G (law 3). With the true model the closed loop obeys
e(k+1, i) = −τK e(k+1, i−1): along the iteration axis it converges for
|τK| < 1, and K = 0 is the one-step deadbeat law.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import lapack

from itnn_mujoco.errors import SingularCouplingError

__all__ = ["control", "singular"]

_COND_LIMIT = 1e12


def singular(sigma: np.ndarray) -> bool:
    """Whether a matrix with singular values ``sigma`` counts as singular."""
    smax = float(sigma[0])
    return smax == 0.0 or float(sigma[-1]) <= smax / _COND_LIMIT or not np.isfinite(smax)


def control(
    G: np.ndarray,
    f: np.ndarray,
    z: np.ndarray,
    z_d_next: np.ndarray,
    tau: float,
    K: np.ndarray,
    e_prev_next: np.ndarray,
    *,
    k: int = -1,
    sigma: np.ndarray | None = None,
) -> np.ndarray:
    """The control u(k, i) of law (25) (or (3), (11) with other G, f).

    Args:
        G: (n, n) coupling Ḡ (or Ĝ, or the true G).
        f: (n,) drift f̄.
        z: (n,) output z(k, i).
        z_d_next: (n,) desired output z_d(k+1).
        tau: τ (s).
        K: (n,) diagonal of the iteration gain K.
        e_prev_next: (n,) e(k+1, i−1) = z_d(k+1) − z(k+1, i−1) (0 on trial 0).
        k: the instant (for the error message).
        sigma: singular values of G, if known: then G counts as singular when
            σ_min ≤ σ_max · 1e-12 (see :func:`singular`); else only an exactly
            singular G (LU breakdown) is refused.

    Raises:
        SingularCouplingError: G is singular (only possible for law (11)).
    """
    rhs = (z_d_next - z) / tau - f + K * e_prev_next
    if sigma is not None and singular(sigma):
        raise SingularCouplingError(k, sigma)
    _, _, u, info = lapack.dgesv(G, rhs)  # LU solve (as numpy.linalg.solve)
    if info != 0:  # an exactly zero pivot
        raise SingularCouplingError(k, np.linalg.svd(G, compute_uv=False))
    return u
