"""When the learning has settled (core/settle.py, ``ControllerConfig.settle``)."""

from __future__ import annotations

import numpy as np
import pytest

from itnn_mujoco.core.config import ControllerConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
from itnn_mujoco.core.settle import REOPEN, Settle

TAU = 0.01


def _first_settled(rule: Settle, errors, tracks=None) -> int | None:
    for i, e in enumerate(errors):
        if rule.end_trial(True if tracks is None else tracks[i], float(e)) == "settled":
            return i
    return None


@pytest.mark.parametrize("M, gain", [(10, 0.9), (5, 0.8), (3, 0.5)])
@pytest.mark.parametrize("r", [0.9, 0.98, 0.995, 1.0])
def test_a_geometric_decay_settles_exactly_when_m_trials_gain_less_than_the_factor(M, gain, r):
    """e_i = r^i: the lowest of the last M is r^M × the lowest of the M before, so the
    rule settles at the first full window (trial 2M − 1) iff r^M > gain, and never
    while the error falls faster."""
    at = _first_settled(Settle(M, gain), r ** np.arange(200))
    assert at == (2 * M - 1 if r**M > gain else None)


def test_settling_needs_two_windows_of_trials_within_omega_d():
    M = 4
    flat = np.full(40, 1e-5)
    tracks = np.ones(40, bool)
    assert _first_settled(Settle(M, 0.9), flat) == 2 * M - 1
    tracks[5] = False  # one trial out of Ω_D (or stopped early) in the first window
    # the window of 2M tracking trials starts after trial 5: settles at 5 + 2M
    assert _first_settled(Settle(M, 0.9), flat, tracks) == 5 + 2 * M


def test_a_settled_rule_reopens_on_a_rise_past_the_factor_or_a_trial_out_of_omega_d():
    rule = Settle(3, 0.9)
    assert _first_settled(rule, np.full(6, 2e-5)) == 5
    assert rule.settled and rule.level == 2e-5
    assert rule.end_trial(True, 0.99 * REOPEN * 2e-5) is None and rule.settled
    assert rule.end_trial(True, 1.01 * REOPEN * 2e-5) == "reopened" and not rule.settled
    # the history starts over: 2M more trials before it settles again
    assert _first_settled(rule, np.full(6, 2e-5)) == 5
    assert rule.end_trial(False, 1e-6) == "reopened"


def test_the_rule_continues_from_its_state():
    errors = 0.999 ** np.arange(30)
    a = Settle(10, 0.9)
    for e in errors[:15]:
        a.end_trial(True, e)
    b = Settle(10, 0.9)
    b.load({k: np.array(v) for k, v in a.state().items()})
    rest = errors[15:]
    assert [a.end_trial(True, e) for e in rest] == [b.end_trial(True, e) for e in rest]
    with pytest.raises(ValueError, match="settle_history: shape"):
        Settle(4, 0.9).load(a.state())


def test_settle_is_validated():
    with pytest.raises(ValueError):
        Settle(0, 0.9)
    with pytest.raises(ValueError):
        Settle(3, 1.0)
    with pytest.raises(Exception, match="settle_gain"):
        ControllerConfig(settle_gain=1.5)
    with pytest.raises(Exception, match="settle"):
        ControllerConfig(settle=-1)


def _controller(N, settle):
    x_d = np.zeros((N + 1, 3))
    x_d[:, 0] = 0.05 * np.sin(np.linspace(0, 3, N + 1))
    problem = TrackingProblem(x_d, np.eye(3), TAU, (0, 1, 2), u_max=np.full(3, 50.0))
    return IterativeNNController(problem, ControllerConfig(settle=settle, position_learning=0.0))


def _pushed(N, J):
    """A constant push J on the second half of the trial (a changed plant)."""
    return lambda k: J if k >= N // 2 else 0.0


def test_settled_networks_do_not_move_and_a_changed_plant_reopens_them(first_order):
    """On a repeating plant the networks settle, after which no instant is updated and
    the weights stay as they were; a constant push on the second half (a changed
    plant, its error far past the settled level) reopens the learning, and that
    trial is learned from."""
    ctrl = _controller(80, settle=3)
    kinds = []
    for _ in range(60):
        rep = first_order.trial(ctrl)
        kinds += [ev.kind for ev in rep.events]
        if "settled" in kinds:
            break
    assert "settled" in kinds
    W = ctrl.networks.W.copy()
    for _ in range(3):
        rep = first_order.trial(ctrl)
        assert not rep.updated.any()
    assert np.array_equal(ctrl.networks.W, W)
    rep = first_order.trial(ctrl, _pushed(80, np.array([2.0, -1.0, 0.5])))
    assert [ev.kind for ev in rep.events if ev.kind in ("settled", "reopened")] == ["reopened"]
    assert rep.updated.any() and not np.array_equal(ctrl.networks.W, W)


def test_with_settle_off_the_updates_never_stop(first_order):
    ctrl = _controller(80, settle=0)
    reps = [first_order.trial(ctrl) for _ in range(30)]
    assert all(not any(ev.kind == "settled" for ev in r.events) for r in reps)
    assert ctrl.stage("settle") is None and "settle_history" not in ctrl.state_dict()


def test_the_settle_state_is_part_of_the_checkpoint(first_order):
    a = _controller(80, settle=3)
    for _ in range(8):
        first_order.trial(a)
    b = _controller(80, settle=3)
    b.load_state_dict({k: np.array(v) for k, v in a.state_dict().items()})
    for _ in range(6):
        ra, rb = first_order.trial(a), first_order.trial(b)
        assert [e.kind for e in ra.events] == [e.kind for e in rb.events]
        assert np.array_equal(ra.updated, rb.updated)
    assert np.array_equal(a.networks.W, b.networks.W)
