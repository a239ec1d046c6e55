"""Hand-written linear algebra for the compiled step: small dense matrices (n ≤ 7).

One-sided Jacobi (Hestenes) SVD, the left singular vectors with a null-space
completion, a cyclic Jacobi symmetric eigensolver, a Cholesky solve and an LU
solve with partial pivoting. For n ≤ 7 each costs less than one LAPACK call's
overhead, and none allocates: the caller passes the arrays. Each function's
docstring states what it leaves where; the step functions (``step.py``) use
them beside the equations they compute.
"""

from __future__ import annotations

import math

try:  # numba is a dependency; without it the functions run as plain Python
    import numba
except ImportError:  # pragma: no cover
    numba = None

__all__ = ["cholesky_solve", "jacobi", "jit", "left_vectors", "lu_solve", "sym_eig"]

_EPS = 2.220446049250313e-16
_MAX_SWEEPS = 60


def jit(fn=None, *, inline: str = "never"):
    """numba.njit, cached on disk (see the package docstring); the function itself without numba.

    ``error_model="numpy"``: a division needs no zero check (none of these divides by
    zero: each guards its divisors), so the loops compile tighter; results unchanged.
    ``inline="always"``: the body is inlined into its callers at numba's level, so that
    sizes the caller passes as constants become compile-time constants there.
    """
    if fn is None:
        return lambda f: jit(f, inline=inline)
    if numba is None:  # pragma: no cover
        return fn
    opts = {"nogil": True, "error_model": "numpy", "inline": inline}
    try:
        return numba.njit(cache=True, **opts)(fn)
    except RuntimeError:  # no writable cache location at all: compile per process
        return numba.njit(cache=False, **opts)(fn)


# ------------------------------------------------------ one-sided Jacobi SVD
@jit
def jacobi(A, V, s, want_v=True):  # pragma: no cover (compiled)
    """A (r, q), r ≥ q, in place → A V with orthogonal columns; s (q,) their norms.

    On return A = U S (columns sorted by s, largest first), V (q, q)
    orthogonal, so that A_in = U S Vᵀ (V left as the identity, not
    accumulated, unless ``want_v``). Returns False if the sweeps did not
    converge.

    The square 6 × 6 and 7 × 7 cases (Ĝ of the 6- and 7-joint arms) run the same
    code with the size a compile-time constant (its loops unrolled: the same
    operations in the same order, about a fifth faster).
    """
    r, q = A.shape
    if r == 6 and q == 6:
        return _jacobi(A, V, s, want_v, 6, 6)
    if r == 7 and q == 7:
        return _jacobi(A, V, s, want_v, 7, 7)
    return _jacobi(A, V, s, want_v, r, q)


@jit(inline="always")
def _jacobi(A, V, s, want_v, r, q):  # pragma: no cover (compiled)
    """:func:`jacobi` for A of shape (r, q)."""
    for i in range(q):
        for j in range(q):
            V[i, j] = 1.0 if i == j else 0.0
    tol = r * _EPS
    # s holds the squared column norms while sweeping, −1 where a rotation made one stale:
    # a column not rotated since keeps its norm (the same sum, in the same order)
    for j in range(q):
        s[j] = -1.0
    converged = False
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for i in range(q - 1):
            for j in range(i + 1, q):
                a = s[i]
                if a < 0.0:
                    a = 0.0
                    for t in range(r):
                        a += A[t, i] * A[t, i]
                    s[i] = a
                b = s[j]
                if b < 0.0:
                    b = 0.0
                    for t in range(r):
                        b += A[t, j] * A[t, j]
                    s[j] = b
                g = 0.0
                for t in range(r):
                    g += A[t, i] * A[t, j]
                if g == 0.0 or abs(g) <= tol * math.sqrt(a * b):
                    continue
                rotated = True
                s[i] = -1.0
                s[j] = -1.0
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
        a = s[j]
        if a < 0.0:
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


@jit
def left_vectors(A, s, U, first):  # pragma: no cover (compiled)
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
@jit
def sym_eig(S, V, lam):  # pragma: no cover (compiled)
    """S (n, n) symmetric, in place → (nearly) diagonal; S_in = V diag(lam) Vᵀ.

    Cyclic two-sided Jacobi (Golub & Van Loan, Alg. 8.5.3): each rotation
    J(p, q, θ) zeroes S[p, q]; a sweep visits every pair. An entry is left
    alone once |s_pq| ≤ ε √(|s_pp| |s_qq|) (Demmel–Veselić: the eigenvalues
    are then as accurate as the data) or |s_pq| ≤ ε² max |s_ij| (by Weyl it moves
    no eigenvalue by more than that). lam ascending (as numpy.linalg.eigh),
    V's columns with them. Returns False if the sweeps did not converge.
    For n = 6 and 7 the size is a compile-time constant (as :func:`jacobi`).
    """
    n = S.shape[0]
    if n == 6:
        return _sym_eig(S, V, lam, 6)
    if n == 7:
        return _sym_eig(S, V, lam, 7)
    return _sym_eig(S, V, lam, n)


@jit(inline="always")
def _sym_eig(S, V, lam, n):  # pragma: no cover (compiled)
    """:func:`sym_eig` for S of shape (n, n)."""
    big = 0.0
    for i in range(n):
        for j in range(n):
            V[i, j] = 1.0 if i == j else 0.0
            big = max(big, abs(S[i, j]))
    tiny = _EPS * _EPS * big  # max |s_ij| ≤ ‖S‖_F ≤ n max |s_ij| (no overflow in squares)
    # lam holds √|s_ii| while sweeping (a rotation (p, q) changes only s_pp and s_qq)
    for i in range(n):
        lam[i] = math.sqrt(abs(S[i, i]))
    converged = False
    for _ in range(_MAX_SWEEPS):
        rotated = False
        for p in range(n - 1):
            for q in range(p + 1, n):
                apq = S[p, q]
                app = S[p, p]
                aqq = S[q, q]
                if abs(apq) <= tiny or abs(apq) <= _EPS * lam[p] * lam[q]:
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
                lam[p] = math.sqrt(abs(S[p, p]))
                lam[q] = math.sqrt(abs(S[q, q]))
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
@jit
def cholesky_solve(A, b, x):  # pragma: no cover (compiled)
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


# ----------------------------------------------------- LU with partial pivoting
@jit
def lu_solve(A, b, piv, u):  # pragma: no cover (compiled)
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
