"""``probe_scale`` (core/probe_scale.py): the dither's one-step effect on the output stays the
prior's, a·e_Ω, whatever the arm's coupling; it changes nothing where the coupling is the
prior's or softer."""

from __future__ import annotations

import numpy as np

from itnn_mujoco.core.probe import prior_coupling
from itnn_mujoco.core.probe_scale import dither_factors

TAU, A = 0.01, 0.2
E_OMEGA = np.array([2.0, 2.0, 2.0])  # Ω Λ = 0.2 rad × 10/s
U_MAX = np.array([150.0, 28.0, 12.0])


def test_an_arm_no_stiffer_than_the_prior_keeps_its_dither_exactly():
    P0 = prior_coupling(E_OMEGA, U_MAX, TAU)
    G = 0.3 * P0 + 0.01 * np.eye(3) * P0.min()  # softer than the prior in every joint
    f = dither_factors(lambda k: G, P0, np.ones(5, bool))
    assert np.array_equal(f, np.ones((5, 3)))


def test_a_light_wrist_gets_the_dither_whose_output_step_is_the_priors():
    """z(k+1) − z(k) = τ G d for the dither alone: with G = diag(0.5, 3900, 7500) (a UR-like
    wrist without armature), the scaled dither moves each output by at most a·e_Ω (the prior's
    intent), the unscaled one by 546× that on the 3900 joint."""
    P0 = prior_coupling(E_OMEGA, U_MAX, TAU)
    G = np.diag([0.5, 3900.0, 7500.0])
    fresh = np.array([True, False, True])
    f = dither_factors(lambda k: G, P0, fresh)
    assert np.array_equal(f[1], np.ones(3))  # not probed: untouched
    d_plain = A * U_MAX
    step_plain = TAU * np.diag(G) * d_plain
    step = TAU * np.diag(G) * d_plain * f[0]
    assert np.all(step <= A * E_OMEGA * (1 + 1e-12))
    np.testing.assert_allclose(step[1:], A * E_OMEGA[1:])  # exactly the prior's where it bites
    assert f[0, 0] == 1.0 and step_plain.max() / (A * E_OMEGA[1]) > 500
