"""Basis functions φ(k, x)."""

import numpy as np
import pytest

from itnn_mujoco.core.basis import make_basis
from itnn_mujoco.core.config import BasisConfig


@pytest.mark.parametrize(
    "kind,size",
    [("constant", 1), ("taylor", 1 + 4), ("rbf", 1 + 8), ("fuzzy", 1 + 8), ("high_order", 15)],
)
def test_sizes_and_batching(rng, kind, size):
    b = make_basis(BasisConfig(kind=kind, degree=2), 4)
    assert b.size == size
    xi = rng.normal(size=(7, 3, 4))
    out = b(xi)
    assert out.shape == (7, 3, size)
    np.testing.assert_allclose(out[2, 1], b(xi[2, 1]))


def test_taylor_is_one_and_scaled_deviation():
    b = make_basis(BasisConfig(kind="taylor", scale=(0.01, 0.1)), 4)
    x, x_d = np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.99, 2.0, 3.1, 4.0])
    np.testing.assert_allclose(b.at(x, x_d), [1.0, 1.0, 0.0, -1.0, 0.0], atol=1e-12)


def test_fuzzy_is_normalised(rng):
    b = make_basis(BasisConfig(kind="fuzzy"), 3)
    np.testing.assert_allclose(b(rng.normal(size=(20, 3))).sum(axis=-1), 1.0)


def test_rbf_centre_is_one_at_the_desired_state():
    b = make_basis(BasisConfig(kind="rbf", width=0.5, offset=1.0), 2)
    phi = b(np.zeros(2))
    assert phi[0] == 1.0 and np.allclose(phi[1:], np.exp(-1 / 0.25))


def test_high_order_monomials():
    b = make_basis(BasisConfig(kind="high_order", degree=2), 2)
    np.testing.assert_allclose(sorted(b(np.array([2.0, 3.0]))), sorted([1, 2, 3, 4, 6, 9]))
