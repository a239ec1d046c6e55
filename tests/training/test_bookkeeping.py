"""The loop's per-step bookkeeping: the compiled pair and the numpy pair keep the same bits."""

from __future__ import annotations

import numpy as np
import pytest

from itnn_mujoco.training import bookkeeping

PAIRS = {"numpy": (bookkeeping.clip_and_keep_numpy, bookkeeping.keep_state_numpy)}
if bookkeeping.compiled():
    PAIRS["compiled"] = bookkeeping.bound()


@pytest.fixture(params=sorted(PAIRS))
def pair(request):
    return PAIRS[request.param]


def test_the_loop_runs_the_compiled_pair_unless_switched_off(monkeypatch):
    if not bookkeeping.compiled():
        pytest.skip("numba off here (ITNN_KERNEL=0 or not installed)")
    assert bookkeeping.bound()[0] is not bookkeeping.clip_and_keep_numpy
    monkeypatch.setenv("ITNN_KERNEL", "0")
    assert bookkeeping.bound() == (bookkeeping.clip_and_keep_numpy, bookkeeping.keep_state_numpy)


def test_a_control_is_clipped_to_its_limits_and_its_request_kept(pair, rng):
    clip_and_keep, _ = pair
    lim = np.array([1.0, 2.0, 0.5, np.inf, 3.0])
    torque, requested = np.zeros((4, 5)), np.zeros((4, 5))
    for k in range(4):
        u = rng.normal(0.0, 2.0, 5)
        u[0] = lim[0] if k == 1 else u[0]  # exactly at the limit: kept
        assert clip_and_keep(k, u, -lim, lim, torque, requested)
        np.testing.assert_array_equal(torque[k], np.clip(u, -lim, lim))
        np.testing.assert_array_equal(requested[k], u)
    # a signed zero stays as it came (max keeps u unless below, min unless above)
    assert clip_and_keep(0, np.array([-0.0, 0.0, -0.0, 0.0, 0.0]), -lim, lim, torque, requested)
    assert np.signbit(torque[0, 0]) and not np.signbit(torque[0, 1])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_control_is_refused_and_nothing_kept(pair, bad):
    clip_and_keep, _ = pair
    lim = np.ones(3)
    torque, requested = np.full((2, 3), 7.0), np.full((2, 3), 7.0)
    assert not clip_and_keep(1, np.array([0.1, bad, 0.2]), -lim, lim, torque, requested)
    assert np.all(torque == 7.0) and np.all(requested == 7.0)


def test_a_state_is_kept_and_judged_finite(pair, rng):
    _, keep_state = pair
    states = np.zeros((3, 4))
    x = rng.normal(size=4)
    assert keep_state(2, x, states)
    np.testing.assert_array_equal(states[2], x)
    x[3] = np.nan
    assert not keep_state(1, x, states)
    assert not keep_state(1, np.array([0.0, -np.inf, 1.0, 2.0]), states)
