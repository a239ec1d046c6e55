"""One-off events (core/one_off.py, ``ControllerConfig.one_off_ratio``)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
from itnn_mujoco.core.one_off import events, one_offs
from itnn_mujoco.core.probe import excitation

TAU = 0.01


def _trial(G, N, *, push=None, seed=0, amp=1.0):
    """z(k+1) = z(k) + τ (f(k) + G u(k) + J(k)), u = soft feedback + ±amp dither + noise.

    ``push``: {k: J} forces that act between samples k and k+1 only (a tap).
    Returns z (N+1, n), u (N, n).
    """
    rng = np.random.default_rng(seed)
    n = G.shape[0]
    t = np.arange(N) * TAU
    f = np.stack([3.0 * np.sin(1.3 * t + j) for j in range(n)], axis=1)  # smooth drift
    d = amp * excitation(seed, 0, N, n)
    z = np.zeros((N + 1, n))
    u = np.zeros((N, n))
    for k in range(N):
        u[k] = -np.linalg.solve(5.0 * G, z[k] / TAU + f[k]) + d[k] + 0.01 * rng.standard_normal(n)
        J = (push or {}).get(k, 0.0)
        z[k + 1] = z[k] + TAU * (f[k] + G @ u[k] + J)
    return z, u


def test_the_probes_model_explains_the_dither_and_the_drift(first_order):
    """With P = G the residual is the torque noise alone: a random ±1 dither (a hundred
    times the noise) and the drift leave no event; a P 30 % off does not make one either
    (the error is spread over every sample, not above its neighbours)."""
    N = 400
    z, u = _trial(first_order.G, N)
    P = np.broadcast_to(first_order.G, (N, 3, 3))
    assert not events(z, u, P, TAU, 6.0).any()
    assert not events(z, u, 1.3 * P, TAU, 6.0).any()


def test_a_tap_is_an_event_at_the_samples_either_side_of_it(first_order):
    """A force for one period between samples m and m+1, 20× the dither's effect: the
    samples m−1, m, m+1 (the differences into and out of a(m)) and no others."""
    N, m = 400, 150
    z, u = _trial(first_order.G, N, push={m: np.array([20.0, -10.0, 5.0])})
    P = np.broadcast_to(first_order.G, (N, 3, 3))
    assert np.flatnonzero(events(z, u, P, TAU, 6.0)).tolist() == [m - 1, m, m + 1]


def test_an_exact_model_without_noise_has_no_events():
    """Residuals at round-off everywhere: nothing to tell an event from (no division by 0)."""
    N = 100
    G = np.eye(2)
    u = excitation(1, 0, N, 2)
    z = np.concatenate([np.zeros((1, 2)), np.cumsum(TAU * u, axis=0)])
    assert not events(z, u, np.broadcast_to(G, (N, 2, 2)), TAU, 6.0).any()


def test_what_repeats_is_a_one_off_only_the_first_time():
    ev = np.zeros(50, bool)
    ev[[10, 11, 30]] = True
    first = one_offs(ev, np.zeros(50, bool), reach=3)
    assert np.array_equal(first, ev)  # nothing before it: every event is a one-off
    before = np.zeros(50, bool)
    before[[8, 40]] = True  # 10, 11 within 3 samples of 8; 30 near nothing
    assert np.flatnonzero(one_offs(ev, before, reach=3)).tolist() == [30]
    assert np.flatnonzero(one_offs(ev, before, reach=1)).tolist() == [10, 11, 30]


def _controller(N, one_off_ratio):
    x_d = np.zeros((N + 1, 3))
    problem = TrackingProblem(x_d, np.eye(3), TAU, (0, 1, 2), u_max=np.full(3, 5.0))
    return IterativeNNController(problem, ControllerConfig(one_off_ratio=one_off_ratio))


def _run(first_order, ctrl, push):
    """One trial of the first-order plant with ``push`` {k: J}, a tap between k and k+1."""
    return first_order.trial(ctrl, lambda k: push.get(k, 0.0))


@pytest.mark.parametrize("repeats", [False, True])
def test_a_one_off_tap_is_never_learned_and_a_repeating_one_from_its_second_time(
    repeats, first_order
):
    """The controller keeps trial 0's tap out of the update (it has no earlier trial
    that had it); a tap that comes back at the same instant in trial 1 is learned from
    there on. With the setting off every sample is learned from."""
    N, m = 120, 60
    tap = {m: np.array([30.0, -20.0, 10.0])}
    ctrl = _controller(N, 6.0)
    first = _run(first_order, ctrl, tap)
    assert set(np.flatnonzero(first.one_off)) >= {m - 1, m, m + 1}
    second = _run(first_order, ctrl, tap if repeats else {})
    near = second.one_off[m - 3 : m + 4]
    assert not near.any()  # repeating: learned now; gone: nothing there to reject
    off = _controller(N, 0.0)
    assert not _run(first_order, off, tap).one_off.any()


def test_the_events_of_the_last_trial_are_part_of_the_checkpoint(first_order):
    """Resumed from its state, a controller judges the next trial's events as the
    original does (a tap seen once is accepted the second time)."""
    N, m = 120, 60
    tap = {m: np.array([30.0, -20.0, 10.0])}
    a = _controller(N, 6.0)
    _run(first_order, a, tap)
    b = _controller(N, 6.0)
    b.load_state_dict({k: np.array(v) for k, v in a.state_dict().items()})
    ra, rb = _run(first_order, a, tap), _run(first_order, b, tap)
    assert np.array_equal(ra.one_off, rb.one_off)
    assert np.array_equal(a.networks.W, b.networks.W)


def test_one_off_ratio_is_validated():
    from itnn_mujoco.errors import ConfigError

    with pytest.raises(
        ConfigError, match=re.escape("one_off_ratio = 1.5: expected 0 (off) or a number")
    ):
        ControllerConfig(one_off_ratio=1.5)


def test_one_off_ratio_while_the_probe_is_off_is_refused_not_ignored():
    """It judges residuals against the probe's P: with probe = 0 it would do nothing."""
    from itnn_mujoco.errors import ConfigError

    cfg = ControllerConfig(probe=0.0, one_off_ratio=6.0)
    with pytest.raises(
        ConfigError, match=re.escape("controller.one_off_ratio = 6.0: expected no probe setting")
    ):
        cfg.refuse_inert_probe_settings({"one_off_ratio": 6.0})
    ControllerConfig(probe=0.0).refuse_inert_probe_settings({"probe": 0.0})  # the probe off alone
