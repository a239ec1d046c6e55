"""Stacked local networks: regressor, Φ, f̂ and Ĝ."""

import numpy as np

from itnn_mujoco.core.network import LocalNetworks, block_basis, coupling, drift, regressor


def test_W_transpose_Y_is_f_plus_G_u(rng):
    n, L = 3, 4
    W = rng.normal(size=((n + 1) * L, n))
    phi, u = rng.normal(size=L), rng.normal(size=n)
    Phi = block_basis(phi, n)
    Y = regressor(phi, u)
    np.testing.assert_allclose(Y, np.concatenate([phi, Phi @ u]))
    np.testing.assert_allclose(coupling(W, phi), W[L:].T @ Phi)
    np.testing.assert_allclose(W.T @ Y, drift(W, phi) + coupling(W, phi) @ u)


def test_batched_over_instants(rng):
    N, n, L = 5, 2, 3
    W = rng.normal(size=(N, (n + 1) * L, n))
    phi = rng.normal(size=(N, L))
    G = coupling(W, phi)
    for k in range(N):
        np.testing.assert_allclose(G[k], coupling(W[k], phi[k]))


def test_zeros_and_neighbour_fill(rng):
    net = LocalNetworks.zeros(6, 2, 1, 0.5)
    assert net.W.shape == (6, 3, 2) and np.allclose(net.F[3], 0.5 * np.eye(3))
    assert net.alpha == 1 + 3 * 0.5
    net.W[1] = 1.0
    net.trained[1] = True
    filled = net.fill_from_neighbours()
    assert filled.tolist() == [False, False, True, True, True, True]
    assert (net.W[4] == 1.0).all() and (net.W[0] == 0.0).all()
    net.copy_forward(3)
    np.testing.assert_array_equal(net.W[5], net.W[2])
