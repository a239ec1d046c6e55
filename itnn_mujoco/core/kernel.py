"""The controller's per-step path compiled with numba: basis, modification (12)–(24), law (25).

The readable reference is the numpy code of :mod:`~itnn_mujoco.core.basis`,
:mod:`~itnn_mujoco.core.modification` and :mod:`~itnn_mujoco.core.law`; this
module computes the same quantities for one control step in one compiled
call, with the equation numbers beside the code, and agrees with the
reference to round-off (``tests/core/test_kernel.py``). What it does differently:

- no per-step allocation: every intermediate lives in work arrays made once
  per controller (:class:`Workspace`);
- only the SVD parts the modification needs: the singular values of Ĝ and,
  when p < n, the singular vectors of the n − p directions at or below T, the
  singular values of M and its polar factor λ = U₂V₂ᵀ (never U₂ S₂ V₂ᵀ in
  full, never W̄ = Ŵ + Fβ: the law needs only f̄ and Ḡ). The SVDs are
  one-sided Jacobi (Hestenes) sweeps, which for n ≤ 7 cost less than one
  LAPACK call's overhead;
- one LU factorisation of Ḡ serves both |det Ḡ| and the solve of law (25);
- the floor (``ControllerConfig.floor``, modification._modify_floor), for
  which Ḡ = V max(Λ, g₀) Vᵀ is unique for every Ĝ: a cyclic Jacobi
  eigendecomposition of (Ĝ + Ĝᵀ)/2, the singular values of Ĝ (for the
  record's σ_min) without vectors, one Cholesky solve with AᵀA for
  f̄ = f̂ + X (AᵀA)⁻¹ Aᵀ F[:, :L] φ, and law (25) solved with the same
  eigendecomposition (Ḡ⁻¹ = V max(Λ, g₀)⁻¹ Vᵀ, |det Ḡ| = Π max(λ, g₀)).
  The level g₀ = a + b‖φ‖ comes in as the caller's two numbers (the
  controller's ``floor_coefficients``); the kernel computes ‖φ‖. With the
  probe (``ControllerConfig.probe``) the floor is taken in its metric P(k)
  (the caller's Cholesky factors: two triangular solves more) and its
  excitation d(k) is added to the control;
- observe (the error of the next sample) and act (the control at it) fused in
  one call for a trial loop (:func:`observe_act`).

Covered settings (anything else runs the numpy path, see
:func:`covers`): every basis kind, law (25) with the modification (the
threshold rule, the floor, the floor in the probe's metric) and law (11)
without it, ``blend = 0``, ``svd_alignment = false``. Where the SVD is not unique (singular
values exactly equal to zero, e.g. Ĝ = 0 at the first trial) the kernel picks
the null-space bases as LAPACK does for Ĝ = 0 (the identity) and otherwise any
orthonormal completion: Ḡ may then differ from the reference by more than
round-off, as it may between two LAPACK builds; Theorem 1 holds for both.
The floor has no such choice: the kernel finishes every step of it itself.
A step the kernel cannot finish (a non-finite input, a Jacobi sweep that does
not converge, a degenerate M, an AᵀA that is not numerically positive
definite) returns :data:`FALLBACK` and the caller runs the numpy path for
that step.

Compilation is cached on disk (numba ``cache=True``): in the package's
``__pycache__`` when it is writable, else (an installed, read-only tree) in
numba's user-wide cache directory (``~/.cache/numba``, or ``NUMBA_CACHE_DIR``).
The environment variable ``ITNN_KERNEL=0`` switches the kernel off.

Size: about 940 lines of compiled kernels, each beside the equation it
computes; splitting them would separate a kernel from the work arrays it shares.
"""

from __future__ import annotations

import math
import os

import numpy as np

__all__ = [
    "BASIS_KINDS",
    "FALLBACK",
    "OK",
    "SINGULAR_PIVOT",
    "SINGULAR_SIGMA",
    "Workspace",
    "available",
    "control_step",
    "enabled",
    "observe_act",
]

try:  # numba is a dependency; without it (or with ITNN_KERNEL=0) the numpy path runs
    import numba
except ImportError:  # pragma: no cover
    numba = None

BASIS_KINDS = {"constant": 0, "taylor": 1, "rbf": 2, "fuzzy": 3, "high_order": 4}

# status of a step
OK = 0
SINGULAR_SIGMA = 1  # σ_min ≤ σ_max · 1e-12 (law.singular): SingularCouplingError
SINGULAR_PIVOT = 2  # LU breakdown: SingularCouplingError
FALLBACK = 3  # not handled here: run the numpy path for this step

_COND_LIMIT = 1e12  # as law._COND_LIMIT
_EPS = 2.220446049250313e-16
_MAX_SWEEPS = 60
# σ_min ≤ σ_max · _RANK_TOL (σ_max > 0): singular vectors the rounding decides, to the numpy path
_RANK_TOL = 1e-8


def available() -> bool:
    """Whether numba imported (the kernel can run at all)."""
    return numba is not None


def enabled() -> bool:
    """Whether the kernel is to be used: numba present and ``ITNN_KERNEL`` not ``0``."""
    return available() and os.environ.get("ITNN_KERNEL", "1").strip() not in ("0", "false", "no")


def _jit(fn):
    if numba is None:  # pragma: no cover
        return fn
    try:
        return numba.njit(cache=True, nogil=True)(fn)
    except RuntimeError:  # no writable cache location at all: compile per process
        return numba.njit(cache=False, nogil=True)(fn)


# --------------------------------------------------------------- basis (4)
@_jit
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


# ------------------------------------------------------ one-sided Jacobi SVD
@_jit
def _jacobi(A, V, s, want_v=True):  # pragma: no cover (compiled)
    """A (r, q), r ≥ q, in place → A V with orthogonal columns; s (q,) their norms.

    On return A = U S (columns sorted by s, largest first), V (q, q)
    orthogonal, so that A_in = U S Vᵀ (V left as the identity, not
    accumulated, unless ``want_v``). Returns False if the sweeps did not
    converge.
    """
    r, q = A.shape
    for i in range(q):
        for j in range(q):
            V[i, j] = 1.0 if i == j else 0.0
    tol = r * _EPS
    converged = False
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for i in range(q - 1):
            for j in range(i + 1, q):
                a = 0.0
                b = 0.0
                g = 0.0
                for t in range(r):
                    a += A[t, i] * A[t, i]
                    b += A[t, j] * A[t, j]
                    g += A[t, i] * A[t, j]
                if g == 0.0 or abs(g) <= tol * math.sqrt(a * b):
                    continue
                rotated = True
                zeta = (b - a) / (2.0 * g)
                if abs(zeta) > 1e150:
                    tn = 0.5 / zeta
                else:
                    tn = math.copysign(1.0, zeta) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                cs = 1.0 / math.sqrt(1.0 + tn * tn)
                sn = cs * tn
                for t in range(r):
                    ai = A[t, i]
                    aj = A[t, j]
                    A[t, i] = cs * ai - sn * aj
                    A[t, j] = sn * ai + cs * aj
                if not want_v:
                    continue
                for t in range(q):
                    vi = V[t, i]
                    vj = V[t, j]
                    V[t, i] = cs * vi - sn * vj
                    V[t, j] = sn * vi + cs * vj
        if not rotated:
            converged = True
            break
    for j in range(q):
        a = 0.0
        for t in range(r):
            a += A[t, j] * A[t, j]
        s[j] = math.sqrt(a)
    # sort largest first (selection sort: ties keep their order, so Ĝ = 0 gives U = V = I)
    for i in range(q - 1):
        best = i
        for j in range(i + 1, q):
            if s[j] > s[best]:
                best = j
        if best != i:
            s[i], s[best] = s[best], s[i]
            for t in range(r):
                A[t, i], A[t, best] = A[t, best], A[t, i]
            for t in range(q):
                V[t, i], V[t, best] = V[t, best], V[t, i]
    return converged


@_jit
def _left_vectors(A, s, U, first):  # pragma: no cover (compiled)
    """Columns first … q−1 of U (r, q) from A = U S of :func:`_jacobi`.

    u_j = a_j / σ_j; where σ_j is (numerically) zero, the next unit vector
    e_0, e_1, … not in the span of the columns before, orthonormalised
    (LAPACK's choice for Ĝ = 0: U = I). Columns 0 … first−1 are formed too
    (the completion needs them).
    """
    r, q = A.shape
    small = s[0] * 1e-8
    cand = 0
    for j in range(q):
        if s[j] > small and s[j] > 0.0:
            for t in range(r):
                U[t, j] = A[t, j] / s[j]
            if s[j] > small * 1e4 or j < first:
                continue
            # tiny σ_j: a_j / σ_j has lost orthogonality, re-orthogonalise below
        else:
            for t in range(r):
                U[t, j] = 0.0
        for _attempt in range(r + 1):
            nrm = 0.0
            for t in range(r):
                nrm += U[t, j] * U[t, j]
            if nrm == 0.0:
                if cand >= r:
                    break
                U[cand, j] = 1.0
                cand += 1
            for _twice in range(2):  # modified Gram–Schmidt, twice
                for i in range(j):
                    dot = 0.0
                    for t in range(r):
                        dot += U[t, i] * U[t, j]
                    for t in range(r):
                        U[t, j] -= dot * U[t, i]
            nrm = 0.0
            for t in range(r):
                nrm += U[t, j] * U[t, j]
            nrm = math.sqrt(nrm)
            if nrm > 0.5:
                for t in range(r):
                    U[t, j] /= nrm
                break
            for t in range(r):  # in the span of the others: try the next unit vector
                U[t, j] = 0.0


# ----------------------------------------- cyclic Jacobi symmetric eigensolver
@_jit
def _sym_eig(S, V, lam):  # pragma: no cover (compiled)
    """S (n, n) symmetric, in place → (nearly) diagonal; S_in = V diag(lam) Vᵀ.

    Cyclic two-sided Jacobi (Golub & Van Loan, Alg. 8.5.3): each rotation
    J(p, q, θ) zeroes S[p, q]; a sweep visits every pair. An entry is left
    alone once |s_pq| ≤ ε √(|s_pp| |s_qq|) (Demmel–Veselić: the eigenvalues
    are then as accurate as the data) or |s_pq| ≤ ε² max |s_ij| (by Weyl it moves
    no eigenvalue by more than that). lam ascending (as numpy.linalg.eigh),
    V's columns with them. Returns False if the sweeps did not converge.
    """
    n = S.shape[0]
    big = 0.0
    for i in range(n):
        for j in range(n):
            V[i, j] = 1.0 if i == j else 0.0
            big = max(big, abs(S[i, j]))
    tiny = _EPS * _EPS * big  # max |s_ij| ≤ ‖S‖_F ≤ n max |s_ij| (no overflow in squares)
    converged = False
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = S[p, q]
                app = S[p, p]
                aqq = S[q, q]
                if abs(apq) <= tiny or abs(apq) <= _EPS * math.sqrt(abs(app)) * math.sqrt(abs(aqq)):
                    continue
                rotated = True
                theta = (aqq - app) / (2.0 * apq)
                if abs(theta) > 1e150:
                    t = 0.5 / theta
                else:
                    t = math.copysign(1.0, theta) / (abs(theta) + math.sqrt(1.0 + theta * theta))
                cs = 1.0 / math.sqrt(1.0 + t * t)
                sn = t * cs
                # S ← Jᵀ S J: columns (and rows) p, q rotated; s_pq → 0
                for r in range(n):
                    if r != p and r != q:
                        srp = S[r, p]
                        srq = S[r, q]
                        S[r, p] = cs * srp - sn * srq
                        S[p, r] = S[r, p]
                        S[r, q] = sn * srp + cs * srq
                        S[q, r] = S[r, q]
                S[p, p] = app - t * apq
                S[q, q] = aqq + t * apq
                S[p, q] = 0.0
                S[q, p] = 0.0
                for r in range(n):  # V ← V J
                    vp = V[r, p]
                    vq = V[r, q]
                    V[r, p] = cs * vp - sn * vq
                    V[r, q] = sn * vp + cs * vq
        if not rotated:
            converged = True
            break
    for i in range(n):
        lam[i] = S[i, i]
    for i in range(n - 1):  # ascending (selection sort)
        best = i
        for j in range(i + 1, n):
            if lam[j] < lam[best]:
                best = j
        if best != i:
            lam[i], lam[best] = lam[best], lam[i]
            for t in range(n):
                V[t, i], V[t, best] = V[t, best], V[t, i]
    return converged


# ------------------------------------------------------------ Cholesky solve
@_jit
def _cholesky_solve(A, b, x):  # pragma: no cover (compiled)
    """A (n, n) symmetric positive definite, in place → its lower Cholesky factor;
    x = A⁻¹ b. Returns False on a pivot that is not positive (A not numerically SPD)."""
    n = A.shape[0]
    for j in range(n):
        acc = A[j, j]
        for t in range(j):
            acc -= A[j, t] * A[j, t]
        if not acc > 0.0:
            return False
        ljj = math.sqrt(acc)
        A[j, j] = ljj
        for i in range(j + 1, n):
            acc = A[i, j]
            for t in range(j):
                acc -= A[i, t] * A[j, t]
            A[i, j] = acc / ljj
    for i in range(n):  # L y = b
        acc = b[i]
        for t in range(i):
            acc -= A[i, t] * x[t]
        x[i] = acc / A[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        acc = x[i]
        for t in range(i + 1, n):
            acc -= A[t, i] * x[t]
        x[i] = acc / A[i, i]
    return True


@_jit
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


# ----------------------------------------------------- LU with partial pivoting
@_jit
def _lu_solve(A, b, piv, u):  # pragma: no cover (compiled)
    """A (n, n) in place → its LU (rows pivoted as LAPACK getrf); u = A⁻¹ b.

    Returns |det A| = |∏ diag U|, or −1.0 on an exactly zero pivot.
    """
    n = A.shape[0]
    for i in range(n):
        u[i] = b[i]
    for col in range(n):
        p = col
        big = abs(A[col, col])
        for i in range(col + 1, n):
            if abs(A[i, col]) > big:
                big = abs(A[i, col])
                p = i
        piv[col] = p
        if big == 0.0:
            return -1.0
        if p != col:
            for j in range(n):
                A[col, j], A[p, j] = A[p, j], A[col, j]
            u[col], u[p] = u[p], u[col]
        inv = 1.0 / A[col, col]
        for i in range(col + 1, n):
            l_ = A[i, col] * inv
            A[i, col] = l_
            for j in range(col + 1, n):
                A[i, j] -= l_ * A[col, j]
            u[i] -= l_ * u[col]
    for i in range(n - 1, -1, -1):
        acc = u[i]
        for j in range(i + 1, n):
            acc -= A[i, j] * u[j]
        u[i] = acc / A[i, i]
    det = 1.0
    for i in range(n):
        det *= A[i, i]
    return abs(det)


@_jit
def _floor_step(  # pragma: no cover (compiled)
    k,
    x,
    z_d,
    e_prev,
    C,
    gain,
    tau,
    Fk,
    phi,
    G,
    f,
    g0,
    A,
    V1,
    sigma,
    S,
    Ve,
    lam,
    X,
    AtA,
    w,
    FPhi,
    Ff,
    rhs,
    u,
    rec_p,
    rec_diag,
    use_metric,
    probing,
    Lk,
    LV,
    dither_k,
    u_req_k,
):
    """Law (25) with the floor (modification._modify_floor) instead of (12)–(24).

    Ḡ = V max(Λ, g₀) Vᵀ with V Λ Vᵀ = (Ĝ + Ĝᵀ)/2;  X = Ḡ − Ĝ;  A = F_nLᵀ Φ (d × n);
    β = A (AᵀA)⁻¹ Xᵀ (so βᵀA = X), of which law (25) needs only
    f̄ = f̂ + βᵀ F[:, :L] φ = f̂ + X (AᵀA)⁻¹ Aᵀ F[:, :L] φ  (never β, never W̄).
    The law's solve uses the same eigendecomposition: Ḡ⁻¹ = V max(Λ, g₀)⁻¹ Vᵀ,
    |det Ḡ| = Π max(λᵢ, g₀). G and f are Ĝ and f̂ on entry; f becomes f̄. A
    holds a copy of Ĝ on entry (overwritten).

    ``use_metric``: the floor in a metric P = L Lᵀ (Lk lower-triangular; the probe's):
    Ḡ = L Ṽ max(Λ̃, g₀) Ṽᵀ Lᵀ with Ṽ Λ̃ Ṽᵀ = L⁻¹ (Ĝ + Ĝᵀ)/2 L⁻ᵀ (so Ḡ ≥ g₀ P),
    Ḡ⁻¹ = L⁻ᵀ Ṽ max(Λ̃, g₀)⁻¹ Ṽᵀ L⁻¹, |det Ḡ| = Π max(λ̃ᵢ, g₀) (Π Lᵢᵢ)². ``probing``: the
    probe's excitation d(k) is added to the control, u ← u + d(k), recorded in u_req_k.
    """
    n = G.shape[0]
    m = x.shape[0]
    # σ(Ĝ) (no vectors): the record's σ_min, and law.singular's test when p = n
    if not _jacobi(A, V1, sigma, False):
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
    if not _sym_eig(S, Ve, lam):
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
    if not _cholesky_solve(AtA, rhs, w):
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
@_jit
def control_step(  # pragma: no cover (compiled)
    k,
    x,
    x_d,
    inv_scale,
    C,
    z_d,
    e_prev,
    gain,
    W,
    F,
    kind,
    centres,
    width,
    exponents,
    tau,
    threshold,
    c,
    g0_const,
    g0_per_norm,
    use_metric,
    metric,
    probing,
    dither,
    u_req,
    modification,
    ws_f,
    ws_i,
    u,
    rec_x,
    rec_p,
    rec_diag,
):
    """The control u(k, i) of law (25) (or (11)) for state x(k, i), into ``u``.

    Args (all float64 unless said):
        k: the instant; x (m,) the state.
        x_d (N+1, m), inv_scale (m,), C (n, m), z_d (N+1, n) the target,
        e_prev (N+1, n) e(·, i−1), gain (n,) diag K; W (N, d, n), F (N, d, d).
        kind: basis code (:data:`BASIS_KINDS`); centres (L, m), width,
        exponents (L, m) its parameters.
        tau, threshold T, c; g0_const, g0_per_norm: the floor level
        g₀ = g0_const + g0_per_norm ‖φ‖ (the caller's
        ``IterativeNNController.floor_coefficients``); g₀ > 0 takes the floor
        instead of the threshold rule, as ``modify(floor=g₀)`` does.
        use_metric: 1 the floor in the metric P(k) (the controller's ``_metric``,
        the probe's): metric (N, n, n) its Cholesky factors; 0: metric unused.
        probing: 1 the probe's excitation: dither (N, n) d(k) added to u,
        u_req (N, n) the controls requested (out); 0: unused.
        modification: 1 law (25), 0 law (11).
        ws_f, ws_i: float and int work arrays (:class:`Workspace`).
        u (n,): out. rec_x (N+1, m), rec_p (N,) int, rec_diag (3, N) σ_min,
        bound, |det| of the trial record: written at k.

    Returns:
        A status (:data:`OK`, :data:`SINGULAR_SIGMA`, :data:`SINGULAR_PIVOT`,
        :data:`FALLBACK`).
    """
    m = x.shape[0]
    n = u.shape[0]
    d = W.shape[1]
    L = d // (n + 1)
    for j in range(m):
        rec_x[k, j] = x[j]
    # work arrays, carved from ws_f (no allocation)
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
        k_metric = k if use_metric else 0  # (metric is (1, 1, 1) without one)
        if g0 > 0.0:  # the floor departure (modify(floor=g₀), _modify_floor)
            return _floor_step(
                k,
                x,
                z_d,
                e_prev,
                C,
                gain,
                tau,
                F[k],
                phi,
                G,
                f,
                g0,
                A,
                V1,
                sigma,
                S,
                Ve,
                lam,
                X,
                LU,
                wv,
                FPhi,
                Ff,
                rhs,
                u,
                rec_p,
                rec_diag,
                use_metric,
                probing,
                metric[k_metric],
                U1,
                dither[k],
                u_req[k],
            )
    elif probing:
        return 3  # law (11) with the probe's excitation: the numpy path
    # (12) SVD Ĝ = U₁ S₁ V₁ᵀ (one-sided Jacobi: A ← Ĝ V₁ = U₁ S₁)
    if not _jacobi(A, V1, sigma):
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
        _left_vectors(A, sigma, U1, p)
        # (18)–(20) thin SVD M = U₂ S₂ V₂ᵀ: Mq ← M V₂ = U₂ S₂
        V2q = V2[: q * q].reshape((q, q))
        spq = sp[:q]
        if not _jacobi(Mq, V2q, spq):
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
    det = _lu_solve(LU, rhs, piv, u)
    if modification != 0 and p < n:
        rec_diag[2, k] = det  # |det Ḡ| from the same LU
    if det < 0.0:
        return 2
    return 0


@_jit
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


@_jit
def observe_act(  # pragma: no cover (compiled)
    k,
    u_applied,
    x_next,
    act_next,
    err_idx,
    segments,
    omega,
    x_d,
    inv_scale,
    C,
    z_d,
    e_prev,
    gain,
    W,
    F,
    kind,
    centres,
    width,
    exponents,
    tau,
    threshold,
    c,
    g0_const,
    g0_per_norm,
    use_metric,
    metric,
    probing,
    dither,
    u_req,
    modification,
    ws_f,
    ws_i,
    u,
    rec_u,
    rec_x,
    rec_err,
    rec_p,
    rec_diag,
):
    """observe(k) and, if the trial goes on and ``act_next``, act(k+1) in one call.

    Returns (stop, status, err): stop — the error left Ω (segments on and
    not err ≤ Ω); status — of :func:`control_step` at k+1 (−1 if not run).
    """
    err = _observe(k, u_applied, x_next, x_d, err_idx, rec_u, rec_x, rec_err)
    if segments and not (err <= omega):
        return True, -1, err
    if not act_next:
        return False, -1, err
    st = control_step(
        k + 1,
        x_next,
        x_d,
        inv_scale,
        C,
        z_d,
        e_prev,
        gain,
        W,
        F,
        kind,
        centres,
        width,
        exponents,
        tau,
        threshold,
        c,
        g0_const,
        g0_per_norm,
        use_metric,
        metric,
        probing,
        dither,
        u_req,
        modification,
        ws_f,
        ws_i,
        u,
        rec_x,
        rec_p,
        rec_diag,
    )
    return False, st, err


class Workspace:
    """The kernel's work arrays for n outputs, L basis functions, state size m."""

    def __init__(self, n: int, L: int, m: int) -> None:
        d = (n + 1) * L
        self.f = np.zeros(m + L + 10 * n * n + 7 * n + 2 * d * n + d)
        self.i = np.zeros(max(n, 1), dtype=np.int64)
        self.u = np.zeros(n)


def covers(config_or_rule, basis_kind: str | None = None) -> bool:
    """Whether the kernel implements the per-step path: of a ControllerConfig, or of a
    modification rule (:mod:`~itnn_mujoco.core.rules`) with a basis kind. The step is
    the rule's and the basis's; the departures that act at a trial's boundaries (the
    stages) never touch it, so the rule answers."""
    from itnn_mujoco.core.rules import Rule, build_rule

    if isinstance(config_or_rule, Rule):
        rule, kind = config_or_rule, basis_kind
    else:
        rule, kind = build_rule(config_or_rule), config_or_rule.basis.kind
    return bool(rule.compiled) and kind in BASIS_KINDS
