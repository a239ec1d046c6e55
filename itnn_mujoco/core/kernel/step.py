"""The compiled step functions: basis (4), modification (12)–(24) or the floor, law (25).

Each function computes one control step (or observes one sample and computes
the next) in one compiled call, with the equation numbers beside the code.
Their arguments come packed: :class:`StepArgs` (the controller's arrays,
shared, never copied, and the trial's record) and :class:`ObserveArgs`; the
work arrays are views of one :class:`Workspace` (:class:`Work`). The
linear algebra is ``linalg.py``'s.

Size: about 620 lines, most of them the two steps (the floor's and the threshold
rule's), each a flat loop beside the equations it computes; split further, a
step would be separated from the work arrays it shares.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from itnn_mujoco.core.kernel.linalg import (
    cholesky_solve,
    jacobi,
    jit,
    left_vectors,
    lu_solve,
    sym_eig,
)

__all__ = [
    "BASIS_KINDS",
    "FALLBACK",
    "OK",
    "SINGULAR_PIVOT",
    "SINGULAR_SIGMA",
    "ObserveArgs",
    "StepArgs",
    "Work",
    "Workspace",
    "control_step",
    "observe_act",
]

BASIS_KINDS = {"constant": 0, "taylor": 1, "rbf": 2, "fuzzy": 3, "high_order": 4}

# status of a step
OK = 0
SINGULAR_SIGMA = 1  # σ_min ≤ σ_max · 1e-12 (law.singular): SingularCouplingError
SINGULAR_PIVOT = 2  # LU breakdown: SingularCouplingError
FALLBACK = 3  # not handled here: run the numpy path for this step

_COND_LIMIT = 1e12  # as law._COND_LIMIT
# σ_min ≤ σ_max · _RANK_TOL (σ_max > 0): singular vectors the rounding decides, to the numpy path
_RANK_TOL = 1e-8


class StepArgs(NamedTuple):
    """Everything a control step reads and writes but k and x (float64 unless said).

    The types must stay the same from call to call (one compiled signature).
    """

    x_d: np.ndarray  # (N+1, m) desired states
    inv_scale: np.ndarray  # (m,) 1 / the basis's deviation scale
    C: np.ndarray  # (n, m) output map
    z_d: np.ndarray  # (N+1, n) the output target (z_d + offset)
    e_prev: np.ndarray  # (N+1, n) e(·, i−1)
    gain: np.ndarray  # (n,) diag K
    W: np.ndarray  # (N, d, n) Ŵ
    F: np.ndarray  # (N, d, d) F
    kind: int  # basis code (BASIS_KINDS)
    centres: np.ndarray  # (L, m) rbf/fuzzy centres (else (1, m), unused)
    width: float  # rbf/fuzzy width
    exponents: np.ndarray  # (L, m) high_order exponents (else (1, m), unused)
    tau: float
    threshold: float  # T
    c: float
    g0_const: float  # the floor level g₀ = g0_const + g0_per_norm ‖φ‖ (0: no floor)
    g0_per_norm: float
    use_metric: int  # 1: the floor in the metric P(k) = L Lᵀ
    metric: np.ndarray  # (N, n, n) its Cholesky factors (else (1, 1, 1), unused)
    probing: int  # 1: dither d(k) added to u, the request recorded
    dither: np.ndarray  # (N, n) d(k)
    u_req: np.ndarray  # (N, n) the controls requested (out)
    modification: int  # 1: law (25), 0: law (11)
    ws_f: np.ndarray  # the Workspace's float work array
    ws_i: np.ndarray  # its int work array
    u: np.ndarray  # (n,) out: the control
    rec_x: np.ndarray  # (N+1, m) the trial's states (x(k) written)
    rec_p: np.ndarray  # (N,) int p of each step
    rec_diag: np.ndarray  # (3, N) σ_min, bound, |det Ḡ| of each step


class ObserveArgs(NamedTuple):
    """What observing a sample needs besides :class:`StepArgs`."""

    err_idx: np.ndarray  # int, the state components of the error
    segments: bool  # segmented training on: stop when the error leaves Ω
    omega: float  # Ω
    rec_u: np.ndarray  # (N, n) the applied controls (written at k)
    rec_err: np.ndarray  # (N+1,) the errors (written at k+1)


class Work(NamedTuple):
    """A step's work arrays (views of a Workspace; n outputs, L basis functions, d = (n+1)L)."""

    xi: np.ndarray
    phi: np.ndarray
    G: np.ndarray
    f: np.ndarray
    A: np.ndarray
    V1: np.ndarray
    U1: np.ndarray
    sigma: np.ndarray
    FPhi: np.ndarray
    Ff: np.ndarray
    M: np.ndarray
    V2: np.ndarray
    sp: np.ndarray
    P: np.ndarray
    pf: np.ndarray
    rhs: np.ndarray
    LU: np.ndarray
    S: np.ndarray
    Ve: np.ndarray
    X: np.ndarray
    lam: np.ndarray
    wv: np.ndarray
    piv: np.ndarray


class Workspace:
    """The kernel's work arrays for n outputs, L basis functions, state size m."""

    def __init__(self, n: int, L: int, m: int) -> None:
        d = (n + 1) * L
        self.f = np.zeros(m + L + 10 * n * n + 7 * n + 2 * d * n + d)
        self.i = np.zeros(max(n, 1), dtype=np.int64)
        self.u = np.zeros(n)


# --------------------------------------------------------------- basis (4)
@jit
def _basis(kind, xi, centres, width, exponents, phi):  # pragma: no cover (compiled)
    """φ(ξ) into phi (L,), as basis.Basis.__call__."""
    L = phi.shape[0]
    m = xi.shape[0]
    if kind == 0:  # constant: φ = [1]
        phi[0] = 1.0
    elif kind == 1:  # taylor: φ = [1, ξ]
        phi[0] = 1.0
        for j in range(m):
            phi[1 + j] = xi[j]
    elif kind == 2 or kind == 3:  # rbf: exp(−‖ξ − p_i‖²/σ²); fuzzy: normalised
        w2 = width * width
        total = 0.0
        for i in range(L):
            d2 = 0.0
            for j in range(m):
                t = xi[j] - centres[i, j]
                d2 += t * t
            phi[i] = math.exp(-d2 / w2)
            total += phi[i]
        if kind == 3:
            for i in range(L):
                phi[i] = phi[i] / total
    else:  # high_order: ∏_j ξ_j^{d_ij}
        for i in range(L):
            prod = 1.0
            for j in range(m):
                prod *= xi[j] ** exponents[i, j]
            phi[i] = prod


@jit
def _f_phi(Fk, phi, n, FPhi, Ff):  # pragma: no cover (compiled)
    """F_nLᵀ Φ = F[:, L:] Φ into FPhi (d, n) (F symmetric: column j = F[:, L + jL : L + (j+1)L] φ)
    and F[:, :L] φ into Ff (d)."""
    d = Fk.shape[0]
    L = phi.shape[0]
    for r in range(d):
        acc = 0.0
        for l_ in range(L):
            acc += Fk[r, l_] * phi[l_]
        Ff[r] = acc
        for j in range(n):
            acc = 0.0
            for l_ in range(L):
                acc += Fk[r, L + j * L + l_] * phi[l_]
            FPhi[r, j] = acc


@jit
def _carve(ws_f, ws_i, m, L, n, d):  # pragma: no cover (compiled)
    """The step's work arrays as views of the workspace (:class:`Workspace`)."""
    o = 0
    xi = ws_f[o : o + m]
    o += m
    phi = ws_f[o : o + L]
    o += L
    G = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    f = ws_f[o : o + n]
    o += n
    A = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    V1 = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    U1 = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    sigma = ws_f[o : o + n]
    o += n
    FPhi = ws_f[o : o + d * n].reshape((d, n))
    o += d * n
    Ff = ws_f[o : o + d]
    o += d
    M = ws_f[o : o + d * n]
    o += d * n
    V2 = ws_f[o : o + n * n]
    o += n * n
    sp = ws_f[o : o + n]
    o += n
    P = ws_f[o : o + n * n]
    o += n * n
    pf = ws_f[o : o + n]
    o += n
    rhs = ws_f[o : o + n]
    o += n
    LU = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    S = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    Ve = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    X = ws_f[o : o + n * n].reshape((n, n))
    o += n * n
    lam = ws_f[o : o + n]
    o += n
    wv = ws_f[o : o + n]
    o += n
    piv = ws_i[:n]

    return Work(
        xi, phi, G, f, A, V1, U1, sigma, FPhi, Ff, M, V2, sp, P, pf, rhs, LU, S, Ve, X, lam, wv, piv
    )


@jit
def _floor_step(k, x, a, wk, g0):  # pragma: no cover (compiled)
    """Law (25) with the floor (modification._modify_floor) instead of (12)–(24).

    Ḡ = V max(Λ, g₀) Vᵀ with V Λ Vᵀ = (Ĝ + Ĝᵀ)/2;  X = Ḡ − Ĝ;  A = F_nLᵀ Φ (d × n);
    β = A (AᵀA)⁻¹ Xᵀ (so βᵀA = X), of which law (25) needs only
    f̄ = f̂ + βᵀ F[:, :L] φ = f̂ + X (AᵀA)⁻¹ Aᵀ F[:, :L] φ  (never β, never W̄).
    The law's solve uses the same eigendecomposition: Ḡ⁻¹ = V max(Λ, g₀)⁻¹ Vᵀ,
    |det Ḡ| = Π max(λᵢ, g₀). G and f are Ĝ and f̂ on entry; f becomes f̄. A
    holds a copy of Ĝ on entry (overwritten).

    a: the step's :class:`StepArgs`; wk: its :class:`Work` arrays; g₀ the level.
    ``a.use_metric``: the floor in a metric P = L Lᵀ (Lk lower-triangular; the probe's):
    Ḡ = L Ṽ max(Λ̃, g₀) Ṽᵀ Lᵀ with Ṽ Λ̃ Ṽᵀ = L⁻¹ (Ĝ + Ĝᵀ)/2 L⁻ᵀ (so Ḡ ≥ g₀ P),
    Ḡ⁻¹ = L⁻ᵀ Ṽ max(Λ̃, g₀)⁻¹ Ṽᵀ L⁻¹, |det Ḡ| = Π max(λ̃ᵢ, g₀) (Π Lᵢᵢ)². ``a.probing``: the
    probe's excitation d(k) is added to the control, u ← u + d(k), recorded in u_req_k.
    """
    z_d, e_prev, C, gain, tau = a.z_d, a.e_prev, a.C, a.gain, a.tau
    Fk, u, rec_p, rec_diag = a.F[k], a.u, a.rec_p, a.rec_diag
    use_metric, probing = a.use_metric, a.probing
    Lk = a.metric[k if use_metric else 0]  # (metric is (1, 1, 1) without one)
    dither_k, u_req_k = a.dither[k], a.u_req[k]
    phi, G, f, A, V1, sigma = wk.phi, wk.G, wk.f, wk.A, wk.V1, wk.sigma
    S, Ve, lam, X, AtA, w = wk.S, wk.Ve, wk.lam, wk.X, wk.LU, wk.wv
    FPhi, Ff, rhs, LV = wk.FPhi, wk.Ff, wk.rhs, wk.U1
    n = G.shape[0]
    m = x.shape[0]
    # σ(Ĝ) (no vectors): the record's σ_min, and law.singular's test when p = n
    if not jacobi(A, V1, sigma, False):
        return 3
    rec_diag[0, k] = sigma[n - 1]
    # V Λ Vᵀ = (Ĝ + Ĝᵀ)/2, Λ ascending
    for r in range(n):
        for j in range(n):
            S[r, j] = 0.5 * (G[r, j] + G[j, r])
    det_metric = 1.0
    if use_metric:  # S ← L⁻¹ S L⁻ᵀ: Y = L⁻¹ S (into X), then L⁻¹ Yᵀ (S symmetric)
        for j in range(n):
            for r in range(n):
                acc = S[r, j]
                for t in range(r):
                    acc -= Lk[r, t] * X[t, j]
                X[r, j] = acc / Lk[r, r]
        for j in range(n):
            for r in range(n):
                acc = X[j, r]
                for t in range(r):
                    acc -= Lk[r, t] * S[t, j]
                S[r, j] = acc / Lk[r, r]
        for r in range(n):
            for j in range(r):
                t_ = 0.5 * (S[r, j] + S[j, r])
                S[r, j] = t_
                S[j, r] = t_
        dl = 1.0
        for r in range(n):
            dl *= Lk[r, r]
        det_metric = dl * dl  # det P
    if not sym_eig(S, Ve, lam):
        return 3
    p = 0
    det = 1.0
    for i in range(n):
        if lam[i] > g0:  # p = #{λ > g₀}
            p += 1
        lam[i] = max(lam[i], g0)  # from here on: max(Λ, g₀)
        det *= lam[i]
    rec_p[k] = p
    rec_diag[1, k] = g0 ** float(n) * det_metric  # |det Ḡ| ≥ g₀ⁿ det P (Ḡ ≥ g₀ P)
    rec_diag[2, k] = det * det_metric
    B = Ve  # Ḡ = B max(Λ, g₀) Bᵀ: B = V, or L Ṽ in the probe's metric
    if use_metric:
        for r in range(n):
            for i in range(n):
                acc = 0.0
                for t in range(r + 1):
                    acc += Lk[r, t] * Ve[t, i]
                LV[r, i] = acc
        B = LV
    if p == n:  # unfloored: law (25) refuses Ḡ as law.control does with σ(Ĝ)
        smax = sigma[0]
        if smax == 0.0 or sigma[n - 1] <= smax / _COND_LIMIT or not math.isfinite(smax):
            return 1
    # X = Ḡ − Ĝ,  Ḡ = B max(Λ, g₀) Bᵀ
    for r in range(n):
        for j in range(n):
            acc = 0.0
            for i in range(n):
                acc += B[r, i] * lam[i] * B[j, i]
            X[r, j] = acc - G[r, j]
    # A = F_nLᵀ Φ = F[:, L:] Φ (FPhi), F[:, :L] φ (Ff);  AᵀA and Aᵀ F[:, :L] φ
    _f_phi(Fk, phi, n, FPhi, Ff)
    d = FPhi.shape[0]
    for r in range(n):
        acc = 0.0
        for t in range(d):
            acc += FPhi[t, r] * Ff[t]
        rhs[r] = acc
        for j in range(r + 1):
            acc = 0.0
            for t in range(d):
                acc += FPhi[t, r] * FPhi[t, j]
            AtA[r, j] = acc
            AtA[j, r] = acc
    # w = (AᵀA)⁻¹ Aᵀ F[:, :L] φ;  f̄ = f̂ + X w
    if not cholesky_solve(AtA, rhs, w):
        return 3
    for r in range(n):
        acc = 0.0
        for j in range(n):
            acc += X[r, j] * w[j]
        f[r] += acc
    # law (25): u = Ḡ⁻¹ ((z_d(k+1) − z)/τ − f̄ + K e(k+1, i−1)),  z = C x;  Ḡ⁻¹ = V max(Λ, g₀)⁻¹ Vᵀ
    for r in range(n):
        z = 0.0
        for j in range(m):
            z += C[r, j] * x[j]
        rhs[r] = (z_d[k + 1, r] - z) / tau - f[r] + gain[r] * e_prev[k + 1, r]
    if use_metric:  # rhs ← L⁻¹ rhs
        for r in range(n):
            acc = rhs[r]
            for t in range(r):
                acc -= Lk[r, t] * rhs[t]
            rhs[r] = acc / Lk[r, r]
    for i in range(n):
        acc = 0.0
        for r in range(n):
            acc += Ve[r, i] * rhs[r]
        w[i] = acc / lam[i]
    for r in range(n):
        acc = 0.0
        for i in range(n):
            acc += Ve[r, i] * w[i]
        u[r] = acc
    if use_metric:  # u ← L⁻ᵀ u
        for r in range(n - 1, -1, -1):
            acc = u[r]
            for t in range(r + 1, n):
                acc -= Lk[t, r] * u[t]
            u[r] = acc / Lk[r, r]
    if probing:  # the probe's excitation: u + d(k)
        for r in range(n):
            u[r] = u[r] + dither_k[r]
            u_req_k[r] = u[r]
    return 0


# ------------------------------------------------------------ the control step
@jit
def control_step(k, x, args):  # pragma: no cover (compiled)
    """The control u(k, i) of law (25) (or (11)) for state x(k, i), into ``u``.

    Args:
        k: the instant; x (m,) the state.
        args: a :class:`StepArgs` as a plain tuple (``tuple(step_args)``, see
            :func:`_step`; a StepArgs itself works too, dispatched more slowly).

    Returns:
        A status (:data:`OK`, :data:`SINGULAR_SIGMA`, :data:`SINGULAR_PIVOT`,
        :data:`FALLBACK`).
    """
    return _step(k, x, StepArgs(*args))


@jit
def _step(k, x, a):  # pragma: no cover (compiled)
    """:func:`control_step` with its arguments as the record ``a``.

    The entry points take the record as a plain tuple and rebuild it here, compiled:
    numba types a plain tuple of arrays in C, a named one in Python (about 3 µs more
    a call, a third of a step; measured with scripts/bench_core.py).

    Args:
        k: the instant; x (m,) the state.
        a: the :class:`StepArgs` (the controller's arrays, shared, and the trial's
            record, written at k).

    Returns:
        A status (:data:`OK`, :data:`SINGULAR_SIGMA`, :data:`SINGULAR_PIVOT`,
        :data:`FALLBACK`).
    """
    (x_d, inv_scale, C, z_d, e_prev, gain, W, F) = (
        a.x_d,
        a.inv_scale,
        a.C,
        a.z_d,
        a.e_prev,
        a.gain,
        a.W,
        a.F,
    )
    kind, centres, width, exponents = a.kind, a.centres, a.width, a.exponents
    tau, threshold, c, g0_const, g0_per_norm = a.tau, a.threshold, a.c, a.g0_const, a.g0_per_norm
    probing, modification, u = a.probing, a.modification, a.u
    rec_x, rec_p, rec_diag = a.rec_x, a.rec_p, a.rec_diag
    m = x.shape[0]
    n = u.shape[0]
    d = W.shape[1]
    L = d // (n + 1)
    for j in range(m):
        rec_x[k, j] = x[j]
    wk = _carve(a.ws_f, a.ws_i, m, L, n, d)  # work arrays, no allocation
    xi, phi, G, f, A, V1, U1, sigma = wk.xi, wk.phi, wk.G, wk.f, wk.A, wk.V1, wk.U1, wk.sigma
    FPhi, Ff, M, V2, sp, P, pf, rhs, LU = (
        wk.FPhi,
        wk.Ff,
        wk.M,
        wk.V2,
        wk.sp,
        wk.P,
        wk.pf,
        wk.rhs,
        wk.LU,
    )
    piv = wk.piv

    # ξ = (x − x_d(k)) / s,  φ(k, x) (4)
    for j in range(m):
        xi[j] = (x[j] - x_d[k, j]) * inv_scale[j]
    _basis(kind, xi, centres, width, exponents, phi)
    Wk = W[k]
    # Ĝ = Ŵ_gᵀ Φ:  Ĝ[r, j] = Σ_l Ŵ[L + jL + l, r] φ_l;   f̂ = Ŵ_fᵀ φ   (5)
    for r in range(n):
        acc = 0.0
        for l_ in range(L):
            acc += Wk[l_, r] * phi[l_]
        f[r] = acc
        for j in range(n):
            acc = 0.0
            for l_ in range(L):
                acc += Wk[L + j * L + l_, r] * phi[l_]
            G[r, j] = acc
    for r in range(n):
        for j in range(n):
            if not math.isfinite(G[r, j]):
                return 3
            A[r, j] = G[r, j]
    if modification != 0:
        nrm = 0.0
        for l_ in range(L):
            nrm += phi[l_] * phi[l_]
        g0 = g0_const + g0_per_norm * math.sqrt(nrm)
        if probing and not g0 > 0.0:
            return 3  # the threshold rule with the probe's excitation: the numpy path
        if g0 > 0.0:  # the floor departure (modify(floor=g₀), _modify_floor)
            return _floor_step(k, x, a, wk, g0)
    elif probing:
        return 3  # law (11) with the probe's excitation: the numpy path
    # (12) SVD Ĝ = U₁ S₁ V₁ᵀ (one-sided Jacobi: A ← Ĝ V₁ = U₁ S₁)
    if not jacobi(A, V1, sigma):
        return 3
    if sigma[0] > 0.0 and not sigma[n - 1] > sigma[0] * _RANK_TOL:
        # numerically rank-deficient Ĝ (e.g. after one trial with fewer than n samples
        # per instant): its null-space bases are LAPACK's arbitrary choice, and Ḡ
        # depends on it. The reference path makes that choice.
        return 3
    p = 0
    for j in range(n):
        if sigma[j] > threshold:  # (13) p = #{σ > T}
            p += 1
    rec_p[k] = p
    rec_diag[0, k] = sigma[n - 1]
    smax = sigma[0]
    sing = smax == 0.0 or sigma[n - 1] <= smax / _COND_LIMIT or not math.isfinite(smax)
    if modification == 0 or p == n:
        # law (11), or (25) with p = n: β = 0, Ḡ = Ĝ, f̄ = f̂
        det = 1.0
        for j in range(n):
            det *= sigma[j]
        rec_diag[2, k] = det
        if modification != 0:
            rec_diag[1, k] = threshold ** float(n)
        if sing:
            return 1
        for r in range(n):
            for j in range(n):
                LU[r, j] = G[r, j]
    else:
        q = n - p
        # F_nLᵀ Φ = F[:, L:] Φ (F symmetric);  F[:, :L] φ
        _f_phi(F[k], phi, n, FPhi, Ff)
        # (14)–(16) M = F_nLᵀ Φ V₁[:, p:]  (d × q)
        Mq = M[: d * q].reshape((d, q))
        for r in range(d):
            for j in range(q):
                acc = 0.0
                for t in range(n):
                    acc += FPhi[r, t] * V1[t, p + j]
                Mq[r, j] = acc
        # U₁[:, p:] (the left vectors of the directions at or below T)
        left_vectors(A, sigma, U1, p)
        # (18)–(20) thin SVD M = U₂ S₂ V₂ᵀ: Mq ← M V₂ = U₂ S₂
        V2q = V2[: q * q].reshape((q, q))
        spq = sp[:q]
        if not jacobi(Mq, V2q, spq):
            return 3
        if not spq[q - 1] > 0.0:
            return 3
        # λ = U₂ V₂ᵀ;  P = λᵀ F_nLᵀ Φ (q × n), pf = λᵀ F[:, :L] φ (q)
        Pq = P[: q * n].reshape((q, n))
        for a in range(q):
            for j in range(n):
                Pq[a, j] = 0.0
            pf[a] = 0.0
        for r in range(d):
            for a in range(q):
                lam = 0.0
                for b in range(q):
                    lam += (Mq[r, b] / spq[b]) * V2q[a, b]
                for j in range(n):
                    Pq[a, j] += lam * FPhi[r, j]
                pf[a] += lam * Ff[r]
        # (17) β = c [0 λ] U₁ᵀ;  (21)–(24) Ḡ = Ĝ + βᵀ F_nLᵀ Φ,  f̄ = f̂ + βᵀ F[:, :L] φ
        for r in range(n):
            for j in range(n):
                acc = 0.0
                for a in range(q):
                    acc += U1[r, p + a] * Pq[a, j]
                LU[r, j] = G[r, j] + c * acc
            acc = 0.0
            for a in range(q):
                acc += U1[r, p + a] * pf[a]
            f[r] = f[r] + c * acc
        # Theorem 1 (strict form): c^{n−p} T^p σ'_min^{n−p}
        rec_diag[1, k] = c ** float(q) * threshold ** float(p) * spq[q - 1] ** float(q)
    # law (25): u = Ḡ⁻¹ ((z_d(k+1) − z)/τ − f̄ + K e(k+1, i−1)),  z = C x
    for r in range(n):
        z = 0.0
        for j in range(m):
            z += C[r, j] * x[j]
        rhs[r] = (z_d[k + 1, r] - z) / tau - f[r] + gain[r] * e_prev[k + 1, r]
    det = lu_solve(LU, rhs, piv, u)
    if modification != 0 and p < n:
        rec_diag[2, k] = det  # |det Ḡ| from the same LU
    if det < 0.0:
        return 2
    return 0


@jit
def _observe(k, u_applied, x_next, x_d, err_idx, rec_u, rec_x, rec_err):  # pragma: no cover
    """Record u(k), x(k+1) and the error max_j |x_d − x|_j of sample k+1 (returned)."""
    for j in range(u_applied.shape[0]):
        rec_u[k, j] = u_applied[j]
    for j in range(x_next.shape[0]):
        rec_x[k + 1, j] = x_next[j]
    err = abs(x_next[err_idx[0]] - x_d[k + 1, err_idx[0]])
    for t in range(1, err_idx.shape[0]):
        j = err_idx[t]
        e = abs(x_next[j] - x_d[k + 1, j])
        if e > err or e != e:  # a NaN stays (numpy's max propagates it)
            err = e
    rec_err[k + 1] = err
    return err


@jit
def observe_act(k, u_applied, x_next, act_next, obs, args):  # pragma: no cover (compiled)
    """observe(k) and, if the trial goes on and ``act_next``, act(k+1) in one call
    (obs: the :class:`ObserveArgs`, args: the :class:`StepArgs`, both as plain
    tuples, as for :func:`control_step`).

    Returns (stop, status, err): stop — the error left Ω (segments on and
    not err ≤ Ω); status — of :func:`control_step` at k+1 (−1 if not run).
    """
    o, a = ObserveArgs(*obs), StepArgs(*args)
    err = _observe(k, u_applied, x_next, a.x_d, o.err_idx, o.rec_u, a.rec_x, o.rec_err)
    if o.segments and not (err <= o.omega):
        return True, -1, err
    if not act_next:
        return False, -1, err
    return False, _step(k + 1, x_next, a), err
