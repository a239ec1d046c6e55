"""Retraction (core/retraction.py, ``ControllerConfig.retraction``)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
from itnn_mujoco.core.network import coupling
from itnn_mujoco.core.retraction import Retraction, describe, tainted
from itnn_mujoco.errors import ConfigError

TAU = 0.01
N, M = 120, 60  # horizon; the instant of trial 0's tap
TAP = np.array([30.0, -20.0, 10.0])


def test_tainted_is_every_probed_instant_within_reach_of_an_event():
    flagged = np.zeros(30, bool)
    flagged[[10, 11]] = True  # a tap: the samples either side of it
    flagged[0] = True  # at the trial's start: the reach is cut there
    probed = np.ones(30, bool)
    probed[13] = False  # visited unprobed: its samples carry no dither to retract
    assert np.flatnonzero(tainted(flagged, probed, 2)).tolist() == [0, 1, 2, 8, 9, 10, 11, 12]
    assert np.flatnonzero(tainted(flagged, probed, 0)).tolist() == [0, 10, 11]
    assert not tainted(np.zeros(30, bool), probed, 5).any()


def test_a_retraction_is_described_by_its_runs_of_instants():
    assert describe(np.array([5, 6, 7, 12])).startswith("4 instants (5–7, 12) took")
    assert describe(np.array([3])).startswith("1 instant (3) took")


def test_pending_rows_stay_sorted_are_added_once_and_are_taken_out():
    r = Retraction(d=4, n=2)
    W = np.arange(3 * 4 * 2, dtype=float).reshape(3, 4, 2)
    F = np.stack([np.eye(4) * (i + 1) for i in range(3)])
    r.add(np.array([7, 2, 5]), W, F)
    assert r.rows.tolist() == [2, 5, 7]
    assert np.array_equal(r.W[0], W[1]) and np.array_equal(r.F[2], F[0])
    r.add(np.array([5, 9]), W[:2] + 100, F[:2])  # 5 is pending: its estimate stays
    assert r.rows.tolist() == [2, 5, 7, 9]
    assert np.array_equal(r.W[1], W[2]) and np.array_equal(r.W[3], W[1] + 100)
    assert r.within(7).tolist() == [True, True, False, False]
    rows, W2, _ = r.take(np.array([True, False, True, False]))
    assert rows.tolist() == [5, 9] and np.array_equal(W2[0], W[2])
    assert r.rows.tolist() == [2, 7]


def test_a_checkpoint_with_pending_rows_of_the_wrong_shape_is_refused():
    r = Retraction(d=4, n=2)
    bad = {"retraction_rows": np.array([3]), "retraction_W": np.zeros((1, 4, 3))}
    bad["retraction_F"] = np.zeros((1, 4, 4))
    with pytest.raises(ValueError, match=re.escape("retraction: 1 rows with W (1, 4, 3)")):
        r.load(bad, N=10)
    assert len(r) == 0  # nothing changed
    for rows in ([-1], [10], [3, 3], [5, 2], [2.7]):
        state = {
            "retraction_rows": np.array(rows),
            "retraction_W": np.zeros((len(rows), 4, 2)),
            "retraction_F": np.zeros((len(rows), 4, 4)),
        }
        with pytest.raises(ValueError, match="expected increasing integer instants in 0 … 9"):
            r.load(state, N=10)
    assert len(r) == 0


def _controller(retraction, **settings):
    x_d = np.zeros((N + 1, 3))
    problem = TrackingProblem(x_d, np.eye(3), TAU, (0, 1, 2), u_max=np.full(3, 5.0))
    return IterativeNNController(problem, ControllerConfig(retraction=retraction, **settings))


def _drift(n):
    t = np.arange(N) * TAU
    return np.stack([0.5 * np.sin(2.0 * t + j) for j in range(n)], axis=1)


def _prescribed(ctrl, G, u, *, push=None, reached=None):
    """A trial that applies the torques ``u`` (N, n) whatever the controller asks: the
    same samples for every controller (``push`` {k: J}: a tap between k and k+1;
    ``reached``: the trial ends there, as one cut by a fault)."""
    f = _drift(G.shape[0])
    ctrl.start_trial()
    x = np.zeros(G.shape[0])
    for k in range(N):
        ctrl.act(k, x)
        x = x + TAU * (f[k] + G @ u[k] + (push or {}).get(k, 0.0))
        ctrl.observe(k, u[k], x)
    return ctrl.end_trial(reached=reached)


def _torques(seed=3):
    rng = np.random.default_rng(seed)
    t = np.arange(N)[:, None] * TAU
    return 0.3 * np.sin(3.0 * t + np.arange(3)) + 0.01 * rng.standard_normal((N, 3))


def _after_tap(first_order, retraction, size):
    """Trial 0 (the probed visit) with a tap of ``size`` × TAP at M, then one trial of
    prescribed torques; the controller and trial 1's report."""
    ctrl = _controller(retraction)
    first = first_order.trial(ctrl, lambda k: size * TAP if k == M else 0.0)
    rng = np.random.default_rng(3)
    u = 0.3 * np.sin(np.arange(N)[:, None] * TAU * 3.0 + np.arange(3)) + 0.01 * rng.standard_normal(
        (N, 3)
    )
    second = _prescribed(ctrl, first_order.G, u)
    return ctrl, first, second


def test_a_tap_in_the_probed_visit_leaves_no_trace_after_the_next_visit(first_order):
    """Trial 0 probes every instant and is tapped at M; trial 1 applies the same torques
    whatever the tap was. With the retraction the instants around the tap end trial 1
    with an estimate that does not depend on the tap's size at all (trial 0's samples
    there are gone); without it they do, and the rest of the horizon is the same either
    way."""
    a, first, second = _after_tap(first_order, 6.0, 1.0)
    b, _, second_b = _after_tap(first_order, 6.0, 3.0)
    assert not first.retracted.any()  # the probed visit itself replaces nothing
    reach = a.config.window + 1
    near = np.arange(M - 1 - reach, M + 2 + reach)  # what a tap at M can taint
    rows = np.flatnonzero(second.retracted)
    assert {M - 1, M, M + 1} <= set(rows) <= set(near)
    # (the larger tap throws trial 0 about more and has events of its own later on)
    assert np.array_equal(rows, np.intersect1d(np.flatnonzero(second_b.retracted), near))
    assert len(a.stage("retraction").pending) == 0  # every pending instant was visited unprobed
    np.testing.assert_allclose(b.networks.W[rows], a.networks.W[rows], rtol=0, atol=1e-12)
    off_a, _, _ = _after_tap(first_order, 0.0, 1.0)
    off_b, _, _ = _after_tap(first_order, 0.0, 3.0)
    gap = np.abs(off_b.networks.W[M] - off_a.networks.W[M]).max()
    assert gap > 1e-3  # without it trial 0's tap is still in the estimate
    far = np.setdiff1d(np.arange(N), np.arange(M - 10, M + 11))
    np.testing.assert_array_equal(a.networks.W[far], off_a.networks.W[far])


def test_the_tap_bent_coupling_is_what_is_taken_out(first_order):
    """Trial 0's tap at M, fitted into Ĝ(M) with the dither, moves it away from where
    the same two trials without a tap leave it; retracted, Ĝ(M) holds what trial 1's
    samples and the prior say, and is back near it."""
    on, _, _ = _after_tap(first_order, 6.0, 1.0)
    off, _, _ = _after_tap(first_order, 0.0, 1.0)
    clean, _, _ = _after_tap(first_order, 0.0, 0.0)  # no tap at all
    phi = on.basis(np.zeros(3))
    bent = np.abs(coupling(off.networks.W[M], phi) - coupling(clean.networks.W[M], phi)).max()
    kept = np.abs(coupling(on.networks.W[M], phi) - coupling(clean.networks.W[M], phi)).max()
    # the tap bends Ĝ(M) by several times the plant's coupling; retracted, Ĝ(M) is
    # within the size of G of the run without a tap (measured: 8.75 and 0.94)
    assert bent > 5 * np.abs(first_order.G).max()
    assert kept < np.abs(first_order.G).max() and bent > 5 * kept


def test_pending_rows_are_part_of_the_checkpoint(first_order):
    """Resumed between the probed visit and the next, a controller retracts the same
    instants and ends with the same weights as the one that ran on."""
    a = _controller(6.0)
    first_order.trial(a, lambda k: TAP if k == M else 0.0)
    assert len(a.stage("retraction").pending) > 0
    b = _controller(6.0)
    b.load_state_dict({k: np.array(v) for k, v in a.state_dict().items()})
    ra, rb = first_order.trial(a), first_order.trial(b)
    assert ra.retracted.any() and np.array_equal(ra.retracted, rb.retracted)
    assert np.array_equal(a.networks.W, b.networks.W)


def test_retraction_is_validated_and_refused_while_the_probe_is_off():
    with pytest.raises(
        ConfigError, match=re.escape("retraction = 1.5: expected 0 (off) or a number")
    ):
        ControllerConfig(retraction=1.5)
    with pytest.raises(
        ConfigError, match=re.escape("controller.retraction = 6.0: expected no probe setting")
    ):
        ControllerConfig(probe=0.0).refuse_inert_probe_settings({"retraction": 6.0})
    assert ControllerConfig.paper().retraction == 0.0


def test_a_segments_extension_carries_the_second_estimate_forward(first_order):
    """Past a segment the instants start from the last trained instant's network
    (init = neighbour); they then hold what that instant holds of its probed visit,
    so they take its second estimate too, and their own earlier ones are dropped."""
    ctrl = _controller(6.0)
    d, n = ctrl.networks.d, 3
    ctrl.networks.W[:] = np.arange(N)[:, None, None] + np.zeros((N, d, n))
    W2 = np.full((3, d, n), -1.0) - np.arange(3)[:, None, None]
    ctrl.stage("retraction").pending.add(np.array([39, 50, 70]), W2, np.stack([np.eye(d)] * 3))
    ctrl.stage("init").copy_forward(ctrl, 40)
    assert np.all(ctrl.networks.W[40:] == 39.0)  # the neighbour's network
    assert ctrl.stage("retraction").pending.rows.tolist() == list(range(39, N))
    assert np.all(
        ctrl.stage("retraction").pending.W == -1.0
    )  # 39's second estimate, 50's and 70's gone
    ctrl.stage("init").copy_forward(
        ctrl, 100
    )  # instant 99 holds 39's second estimate now: carried on
    assert ctrl.stage("retraction").pending.rows.tolist() == list(range(39, N))
    other = _controller(6.0)
    other.stage("retraction").pending.add(np.array([50, 70]), W2[:2], np.stack([np.eye(d)] * 2))
    other.stage("init").copy_forward(other, 40)  # 39 has no second estimate: nothing to carry
    assert len(other.stage("retraction").pending) == 0


def test_the_second_estimate_is_least_squares_without_the_tainting_visit(first_order):
    """With two probed visits per instant, the tainted instants are probed again in
    trial 1 (no event there) and taken over at trial 2. Their estimate then equals that
    of the same controller with those instants reset to the prior after trial 0 and
    fed the same trials 1–3: everything but the tainting visit, trial 1's probed
    samples and the discounts of error_weighting included."""
    import copy

    a = _controller(6.0, probe_trials=2)
    W0, F0 = a.networks.W.copy(), a.networks.F.copy()
    first_order.trial(a, lambda k: TAP if k == M else 0.0)
    rows = a.stage("retraction").pending.rows.copy()
    assert {M - 1, M, M + 1} <= set(rows)
    ref = copy.deepcopy(a)
    ref.networks.W[rows], ref.networks.F[rows] = W0[rows], F0[rows]
    ref.stage("retraction").pending.take(
        np.zeros(len(ref.stage("retraction").pending), bool)
    )  # nothing pending there
    u = _torques()
    reports = [
        (_prescribed(a, first_order.G, s * u), _prescribed(ref, first_order.G, s * u))
        for s in (1.0, 0.5, 0.25)
    ]
    assert not reports[0][0].retracted.any()  # trial 1 probes them again
    assert np.array_equal(np.flatnonzero(reports[1][0].retracted), rows)
    np.testing.assert_array_equal(a.networks.W[rows], ref.networks.W[rows])
    np.testing.assert_array_equal(a.networks.F[rows], ref.networks.F[rows])


def test_instants_filled_from_a_pending_neighbour_lose_the_tap_too(first_order):
    """A probed trial cut by a fault 3 samples after a tap leaves the instants past the
    cut untrained; the next trial starts them from the last trained one, which holds
    the tap. They take its second estimate with it: after a few trials of the same
    torques their weights do not depend on the tap's size (without the setting they
    do, by up to ~90)."""

    def run(size, retraction):
        ctrl = _controller(retraction)
        u = np.clip(_torques(5), -5, 5)
        _prescribed(ctrl, first_order.G, u, push={M: size * TAP}, reached=M + 3)
        for _ in range(4):
            _prescribed(ctrl, first_order.G, _torques())
        return ctrl.networks.W

    gone = np.abs(run(1.0, 6.0) - run(3.0, 6.0))[M - 3 :].max()
    kept = np.abs(run(1.0, 0.0) - run(3.0, 0.0))[M + 3 :].max()
    assert gone == 0.0 and kept > 1.0


def test_a_copy_forward_of_an_estimate_with_nothing_to_retract_changes_nothing(first_order):
    """An instant pending with a second estimate equal to its first, copied forward
    past a segment: the instants after it keep their own (event-free) probed visit,
    so the run is the run without any of this."""
    u = _torques()
    runs = []
    for pending in (False, True):
        ctrl = _controller(6.0)
        first_order.trial(ctrl)  # no tap: nothing tainted
        if pending:
            ctrl.stage("retraction").pending.add(
                np.array([39]), ctrl.networks.W[[39]], ctrl.networks.F[[39]]
            )
        ctrl.stage("init").copy_forward(ctrl, 40)
        ctrl.networks.trained[40:] = False  # past the segment: visited for the first time
        first_order.trial(ctrl)
        _prescribed(ctrl, first_order.G, u)
        runs.append(ctrl.networks.W.copy())
    np.testing.assert_array_equal(runs[0], runs[1])
