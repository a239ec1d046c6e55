"""Theorem 1 and the construction of eqs. (12)–(24)."""

import numpy as np
import pytest

from itnn_mujoco.core.modification import modify, theorem1_bound
from itnn_mujoco.core.network import block_basis, coupling


def random_spd(rng, d):
    A = rng.normal(size=(d, d))
    scale = 10.0 ** rng.uniform(-2, 1)
    return scale * (A @ A.T / d + 1e-3 * np.eye(d))


def near_singular_case(rng):
    """Random (n, L, F, Ŵ, φ, T) with Ĝ having n − p singular values below T."""
    n = int(rng.integers(1, 7))
    L = int(rng.integers(1, 6))
    d = (n + 1) * L
    F = random_spd(rng, d)
    W = rng.normal(size=(d, n))
    phi = rng.normal(size=L) * 10.0 ** rng.uniform(-1, 1)
    T = 10.0 ** rng.uniform(-3, 0)
    # impose singular values on Ĝ: p above T, the rest tiny (some exactly 0)
    p = int(rng.integers(0, n))  # p < n: the modification is active
    U, _, Vt = np.linalg.svd(rng.normal(size=(n, n)))
    s = np.concatenate(
        [
            T * (1.0 + rng.uniform(0.01, 5.0, p)),
            T * rng.choice([0.0, 1e-12, 1e-6, 0.5, 0.99], n - p),
        ]
    )
    s = np.sort(s)[::-1]
    G_target = U @ np.diag(s) @ Vt
    Phi = block_basis(phi, n)
    G = coupling(W, phi)
    W[L:] += Phi @ (G_target - G).T / (phi @ phi)
    return n, L, F, W, phi, T, float(rng.uniform(0.05, 0.95))


def strict_bound_from_the_definition(W, F, phi, T, c):
    """c^{n−p} T^p σ'_min^{n−p} from docs/algorithm.md §4, written out here.

    Φ = blockdiag(φ, …, φ) (nL × n), Ĝ = Ŵ_gᵀΦ, p = #{σ(Ĝ) > T},
    M = F_nLᵀ Φ V₁[:, p:] with F_nL the last nL rows of F, σ' = σ(M).
    """
    L = phi.size
    _d, n = W.shape
    Phi = np.kron(np.eye(n), phi.reshape(L, 1))  # (nL, n)
    G = W[L:].T @ Phi
    _, s, Vt = np.linalg.svd(G)
    p = int(np.sum(s > T))
    if p == n:
        return T**n, p
    M = F[L:].T @ Phi @ Vt.T[:, p:]  # (d, n − p)
    sp = np.linalg.svd(M, compute_uv=False)
    return c ** (n - p) * T**p * sp.min() ** (n - p), p


def test_theorem1_strict_on_1000_random_near_singular_cases(rng):
    worst = np.inf
    for _ in range(1200):
        n, _L, F, W, phi, T, c = near_singular_case(rng)
        mod = modify(W, F, phi, threshold=T, c=c)
        bound, p = strict_bound_from_the_definition(W, F, phi, T, c)
        assert mod.p == p < n
        # the modified matrix is invertible and obeys the strict bound (|det| by numpy)
        absdet = abs(np.linalg.det(mod.G_bar))
        assert absdet > 0 and np.isfinite(np.linalg.cond(mod.G_bar))
        assert absdet >= bound * (1 - 1e-9), (n, p, absdet, bound)
        assert mod.bound == pytest.approx(bound, rel=1e-9)  # the diagnostic logged per step
        assert mod.absdet == pytest.approx(absdet, rel=1e-6)
        assert bound > 0
        worst = min(worst, absdet / bound)
        # ‖β‖₂ = c (eq. 23): λ has orthonormal columns, U₁ is orthogonal
        assert np.linalg.norm(mod.beta, 2) == pytest.approx(c, rel=1e-9)
    assert worst >= 1 - 1e-9


def test_theorem1_bound_is_the_strict_form():
    """The errata's strict form c^{n−p} T^p σ'^{n−p}, not the paper's c T^p σ'^{n−p}."""
    assert theorem1_bound(0.5, 0.2, 1, 3, 0.1) == pytest.approx(0.5**2 * 0.2 * 0.1**2)
    assert theorem1_bound(0.5, 0.2, 3, 3, 0.1) == pytest.approx(0.2**3)


def test_modified_weights_are_a_valid_modification(rng):
    """W̄ (eq. 24) has the properties Theorem 1 rests on, checked from W̄ alone.

    W̄_gᵀΦ is the returned Ḡ and obeys the strict bound, W̄_fᵀφ is f̄, and
    β := F⁻¹(W̄ − Ŵ) has the shape of eq. (17): ‖β‖₂ = c, zero on the p strong
    left singular directions of Ĝ, c × orthonormal columns on the weak ones.
    """
    for _ in range(200):
        n, L, F, W, phi, T, c = near_singular_case(rng)
        mod = modify(W, F, phi, threshold=T, c=c)
        Phi = np.kron(np.eye(n), phi.reshape(L, 1))
        G_bar = mod.W_bar[L:].T @ Phi
        np.testing.assert_allclose(G_bar, mod.G_bar, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(mod.W_bar[:L].T @ phi, mod.f_bar, rtol=1e-9, atol=1e-9)
        bound, p = strict_bound_from_the_definition(W, F, phi, T, c)
        assert abs(np.linalg.det(G_bar)) >= bound * (1 - 1e-9)
        beta = np.linalg.solve(F, mod.W_bar - W)  # (d, n)
        U1, _, _ = np.linalg.svd(W[L:].T @ Phi)
        scale = max(1.0, np.abs(beta).max())
        assert np.linalg.norm(beta, 2) == pytest.approx(c, rel=1e-6)
        np.testing.assert_allclose(beta @ U1[:, :p], 0.0, atol=1e-6 * scale)
        lam = beta @ U1[:, p:] / c  # (d, n − p): λ of eq. (20)
        np.testing.assert_allclose(lam.T @ lam, np.eye(n - p), atol=1e-6)


def test_beta_structure(rng):
    """β = c [0 λ] U₁ᵀ leaves the p strong directions of Ĝ untouched (eq. 16)."""
    for _ in range(100):
        _n, _L, F, W, phi, T, c = near_singular_case(rng)
        mod = modify(W, F, phi, threshold=T, c=c)
        U1, s, V1t = np.linalg.svd(coupling(W, phi))
        rotated = U1.T @ mod.G_bar @ V1t.T  # S₁ + U₁ᵀβᵀF_nLᵀΦV₁
        p = mod.p
        np.testing.assert_allclose(rotated[:p], np.diag(s)[:p], atol=1e-9 * max(1, s[0]))
        # B = diag(σ_{p+1..n}) + c V₂ S₂ V₂ᵀ is symmetric positive semidefinite
        B = rotated[p:, p:]
        np.testing.assert_allclose(B, B.T, atol=1e-9 * max(1, np.abs(B).max()))
        assert np.linalg.eigvalsh(B).min() >= -1e-9 * max(1, np.abs(B).max())


@pytest.mark.parametrize("n,L", [(1, 1), (2, 3), (6, 1), (6, 13)])
def test_zero_weights_give_c_gamma_phi_U1V1(rng, n, L):
    gamma, c, T = 0.6, 0.5, 0.15
    d = (n + 1) * L
    phi = rng.normal(size=L)
    mod = modify(np.zeros((d, n)), gamma * np.eye(d), phi, threshold=T, c=c)
    U1, _, V1t = np.linalg.svd(np.zeros((n, n)))
    expected = c * gamma * np.linalg.norm(phi) * U1 @ V1t
    np.testing.assert_allclose(mod.G_bar, expected, rtol=1e-12, atol=1e-14)
    assert mod.p == 0
    assert mod.absdet == pytest.approx((c * gamma * np.linalg.norm(phi)) ** n, rel=1e-10)
    # f̄: the f rows move only through F's f–g coupling, which is 0 for F = γI
    np.testing.assert_allclose(mod.f_bar, 0.0, atol=1e-14)


def test_no_modification_when_all_singular_values_exceed_T(rng):
    n, L = 4, 2
    d = (n + 1) * L
    phi = rng.normal(size=L)
    W = np.zeros((d, n))
    W[L:] = block_basis(phi, n) @ (3.0 * np.eye(n)) / (phi @ phi)
    mod = modify(W, 0.6 * np.eye(d), phi, threshold=0.15, c=0.5)
    assert mod.p == n
    np.testing.assert_array_equal(mod.W_bar, W)
    np.testing.assert_allclose(mod.G_bar, 3.0 * np.eye(n), rtol=1e-12)
    assert mod.bound == pytest.approx(0.15**n)


def test_alignment_is_invariant_to_the_svds_free_rotations(rng):
    """Null-space bases of a rank-deficient Ĝ are free; aligned, β no longer depends on them."""
    from itnn_mujoco.core.modification import _align_null_space

    n, L, c = 4, 1, 0.5
    d = (n + 1) * L
    phi = np.array([1.3])
    F = random_spd(rng, d)
    G = np.outer(rng.normal(size=n), rng.normal(size=n))  # rank 1, like after one update
    U1, s, V1t = np.linalg.svd(G)
    FPhi = F[:, L:].reshape(d, n, L) @ phi

    def beta(U, Vt, align):
        if align:
            U = _align_null_space(U, s, Vt)
        M = FPhi @ Vt[1:].T
        U2, _, V2t = np.linalg.svd(M, full_matrices=False)
        return c * (U2 @ V2t) @ U[:, 1:].T

    def rotated():
        R, _ = np.linalg.qr(rng.normal(size=(n - 1, n - 1)))
        R2, _ = np.linalg.qr(rng.normal(size=(n - 1, n - 1)))
        U, Vt = U1.copy(), V1t.copy()
        U[:, 1:] = U1[:, 1:] @ R
        Vt[1:] = (V1t[1:].T @ R2).T
        np.testing.assert_allclose(U @ np.diag(s) @ Vt, G, atol=1e-12)  # still an SVD of Ĝ
        return U, Vt

    ref = beta(U1, V1t, True)
    raw = [beta(*rotated(), False) for _ in range(5)]
    for _ in range(5):
        np.testing.assert_allclose(beta(*rotated(), True), ref, atol=1e-10)
    assert max(np.abs(b - raw[0]).max() for b in raw[1:]) > 1e-3  # unaligned: it depends
    # and with alignment the modified coupling still obeys Theorem 1
    W = np.zeros((d, n))
    W[L:] = block_basis(phi, n) @ G.T / (phi @ phi)
    mod = modify(W, F, phi, threshold=0.15, c=c, align=True)
    assert mod.absdet >= mod.bound * (1 - 1e-9) and mod.absdet > 0
