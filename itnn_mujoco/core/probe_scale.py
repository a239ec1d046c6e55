"""``probe_scale``: the probe's dither sized by the response it causes, not by the torque
limit alone (docs/algorithm.md §9, "probe_scale"; off by default).

The probe adds d_i = ±a ū_i to joint i's torque on an instant's first visits. Its
size is chosen in torque units, but what it does to the output is τ (G d)_i in one
step. At the prior P₀ = diag(e_Ω / (τ ū)) ("an output error of Ω commands the
limit") the controller's own coupling is Ḡ = g₀ P₀, so the dither it intends moves
z_i by τ Ḡ_ii a ū_i = g₀ a e_Ω,i: a fixed fraction a of the region Ω. That holds on
an arm only while G ≲ P₀ (acceleration authority ū λ(M⁻¹) ≲ 2 e_Ω/τ). A light
distal link with a strong motor breaks it by orders of magnitude: the same dither
then moves the joint by ½ τ² a ū M⁻¹ᵢᵢ (≈ 1 rad in one 10 ms step on a UR-sized
wrist without armature), every first visit leaves Ω by the dither alone, and
segmented training extends by about one sample per probe-and-retrain cycle.

With ``probe_scale`` on, each joint's dither is kept to the output change the prior
intends, by the controller's current coupling Ḡ(k) at x_d(k) (what law (25)
inverts there; an instant never trained carries its trained neighbour's weights
under ``init = neighbour``):

    d_i(k) = ±a ū_i · min(1, g₀ P₀,ii / Ḡ_ii(k)),

so τ Ḡ_ii d_i ≤ g₀ a e_Ω,i. Where Ḡ_ii ≤ g₀ P₀,ii (every arm whose motors cannot
out-accelerate the prior, the Jaco among them) the factor is 1 and nothing
changes. Nothing in it comes from the arm's model: Ḡ is the run's own estimate.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["dither_factors"]


def dither_factors(
    g_bar_at: Callable[[int], np.ndarray], prior: np.ndarray, fresh: np.ndarray
) -> np.ndarray:
    """Per-instant, per-joint factors in (0, 1] for the probe's dither, shape (N, n).

    Args:
        g_bar_at: k ↦ Ḡ(k) (n, n), the controller's coupling at x_d(k).
        prior: (n, n) g₀ P₀, the coupling of an instant with no data.
        fresh: (N,) the instants probed this trial (the others get factor 1).
    """
    p0 = np.diag(np.asarray(prior, float))
    out = np.ones((fresh.shape[0], p0.shape[0]))
    for k in np.flatnonzero(fresh):
        g = np.diag(g_bar_at(int(k)))
        with np.errstate(divide="ignore", invalid="ignore"):
            # above the prior by more than round-off (an instant with no data has Ḡ = g₀P₀
            # up to the metric's Cholesky round trip): elsewhere the factor is exactly 1
            r = np.where(g > p0 * (1 + 1e-9), p0 / g, 1.0)
        out[k] = np.where(np.isfinite(r) & (r > 0), r, 1.0)
    return out
