"""Theorem 1 and the construction of eqs. (12)–(24)."""

import numpy as np
import pytest

from itnn_mujoco.core.modification import modify, theorem1_bound
from itnn_mujoco.core.network import block_basis, coupling, drift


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


def test_theorem1_strict_on_1000_random_near_singular_cases(rng):
    worst = np.inf
    for _ in range(1200):
        n, _L, F, W, phi, T, c = near_singular_case(rng)
        mod = modify(W, F, phi, threshold=T, c=c)
        assert mod.p < n
        # the modified matrix is invertible and obeys the strict bound
        assert mod.absdet > 0
        assert np.isfinite(np.linalg.cond(mod.G_bar))
        assert mod.absdet >= mod.bound * (1 - 1e-9), (n, mod.p, mod.absdet, mod.bound)
        assert mod.bound == pytest.approx(
            theorem1_bound(c, T, mod.p, n, mod.sigma_prime[-1]), rel=1e-12
        )
        assert mod.bound > 0
        worst = min(worst, mod.absdet / mod.bound)
        # ‖β‖₂ = c (eq. 23): λ has orthonormal columns, U₁ is orthogonal
        assert np.linalg.norm(mod.beta, 2) == pytest.approx(c, rel=1e-9)
    assert worst >= 1 - 1e-9


def test_shortcut_formulas_match_W_bar(rng):
    """Ḡ and f̄ computed from W̄ = Ŵ + Fβ (eq. 24) equal the returned ones."""
    for _ in range(200):
        _n, _L, F, W, phi, T, c = near_singular_case(rng)
        mod = modify(W, F, phi, threshold=T, c=c)
        np.testing.assert_allclose(mod.W_bar, W + F @ mod.beta, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(coupling(mod.W_bar, phi), mod.G_bar, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(drift(mod.W_bar, phi), mod.f_bar, rtol=1e-9, atol=1e-9)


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
