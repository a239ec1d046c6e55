"""run_trial's in-place bookkeeping gives the figures of the plain per-step loop, bit for bit.

``_plain_trial`` is the trial loop as it was written before the per-step rows
were filled in place (a new array for every clipped control and every
figure computed from per-step copies): one trial of it and one of
:func:`~itnn_mujoco.training.loop.run_trial`, from the same controller
state, must give equal reports, figures, captures and learned weights, on
the Jaco and the Panda, for a learning trial, a frozen recorded one, one
with a disturbance and sensor noise and a saturated one of a baseline.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.errors import SimulationError
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.loop import run_trial
from itnn_mujoco.training.runner import make_controller


def _plain_trial(plant, ctrl, *, learn=True, capture=False, sensor=None, disturbance=None):
    """The loop with per-step arrays: act, clip, step, observe (no fused call, no rows
    written in place); returns (report, figures, capture arrays)."""
    x_d = plant.x_d
    n = len(plant.error_index)
    N = x_d.shape[0] - 1
    lim = np.asarray(plant.control_limits, float)
    x_true = plant.initial_state()
    h = ctrl.start_trial()
    trace = plant.new_trace(capture)
    trace.sample(0)
    states, torques, requests = [x_true.copy()], [], []
    x = x_true if sensor is None else sensor(0, x_true)
    fault = ""
    for k in range(h):
        u = np.array(ctrl.act(k, x), dtype=float)
        if not np.all(np.isfinite(u)):
            fault = f"non-finite torque at k={k}"
            break
        applied = np.clip(u, -lim, lim)
        torques.append(applied)
        requests.append(u)
        total = applied if disturbance is None else applied + disturbance(k)
        try:
            x_true = np.array(plant.step_state(k, total))
        except SimulationError as exc:
            fault = str(exc)
            break
        x = x_true if sensor is None else sensor(k + 1, x_true)
        states.append(x_true)
        trace.sample(k + 1)
        if ctrl.observe(k, applied, x):
            break
    report = ctrl.end_trial(learn=learn, reached=len(torques) if fault else None)
    K = report.reached
    q = np.array(states)[: K + 1, :n]
    e = x_d[: K + 1, :n] - q
    tau, req = np.array(torques)[:K], np.array(requests)[:K]
    clipped = tau != req
    figures = {
        "reached": K,
        "full": K == N and not report.stopped and not fault,
        "rms_joint_error": math.sqrt(float(np.mean(e[1:] ** 2))),
        "max_joint_error": float(np.max(np.abs(e[1:]))),
        **trace.figures(K, K == N and not report.stopped and not fault),
        "peak_torque_ratio": float(np.max(np.abs(tau) / lim)),
        "requested_torque_ratio": float(np.max(np.abs(req) / lim)),
        "saturated": int(np.count_nonzero(clipped.any(axis=1))),
        "saturated_per_joint": tuple(int(v) for v in np.count_nonzero(clipped, axis=0)),
        "fault": fault,
        "updated": report.n_updated,
    }
    arrays = {"q": q, "torque": tau, "requested": req, **trace.capture(K)} if capture else {}
    return report, figures, arrays


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def _check_equal(plain, fast):
    (rep0, fig0, arr0), (rep1, rec1, cap1) = plain, fast
    assert rep0.reached == rep1.reached
    got = dataclasses.asdict(rec1)
    for key, want in fig0.items():
        assert _same(got[key], want), (key, got[key], want)
    np.testing.assert_array_equal(rep1.u_requested, arr0.get("requested", rep1.u_requested))
    if cap1 is not None:
        np.testing.assert_array_equal(cap1.q, arr0["q"])
        np.testing.assert_array_equal(cap1.torque, arr0["torque"])
        for name in ("tool", "box", "xpos", "xquat"):
            np.testing.assert_array_equal(getattr(cap1, name), arr0[name])


@pytest.fixture(scope="module", params=["jaco_pick_place", "panda_pick_place"])
def setup(request):
    task = load_task(request.param)
    env = make_environment(task)
    ctrl = make_controller(env, task.controller.for_scheme("tuned"))
    for _ in range(3):  # past the first trials' early stops: long trials
        run_trial(env, ctrl)
    yield env, ctrl
    env.close()


def _both(env, ctrl, **kw):
    """The plain loop, then run_trial, from the same controller state; the learned states."""
    start = {k: np.copy(v) for k, v in ctrl.state_dict().items()}
    plain = _plain_trial(env, ctrl, **kw)
    after_plain = {k: np.copy(v) for k, v in ctrl.state_dict().items()}
    ctrl.load_state_dict(start)
    fast = run_trial(env, ctrl, **kw)
    _check_equal(plain, fast)
    for key, value in ctrl.state_dict().items():
        np.testing.assert_array_equal(value, after_plain[key], err_msg=key)
    return fast


def test_a_learning_trial_is_the_plain_loops(setup):
    env, ctrl = setup
    _, rec, _ = _both(env, ctrl, learn=True)
    assert rec.reached > 10 and rec.updated > 0  # a trial that learned something


def test_a_frozen_recorded_trial_is_the_plain_loops(setup):
    env, ctrl = setup
    _, rec, cap = _both(env, ctrl, learn=False, capture=True)
    assert cap is not None and cap.xpos.shape[0] == rec.reached + 1


def test_a_disturbed_noisy_trial_is_the_plain_loops(setup):
    env, ctrl = setup
    N = env.trajectory.N
    noise = np.random.default_rng(7).normal(0.0, 1e-4, (N + 1, 2 * env.n))
    _both(
        env,
        ctrl,
        sensor=lambda k, x: x + noise[k],
        disturbance=lambda k: np.full(env.n, 0.5 * np.sin(0.01 * k)),
    )


def test_a_saturated_baseline_trial_is_the_plain_loops(setup):
    env, _ = setup
    # stiff computed torque: most requests beyond the motors' limits, clipped
    plain = _plain_trial(env, ComputedTorque(env, omega=100.0), capture=True)
    fast = run_trial(env, ComputedTorque(env, omega=100.0), capture=True)
    _check_equal(plain, fast)
    rec = fast[1]
    assert rec.full and rec.saturated > rec.reached / 2 and rec.requested_torque_ratio > 1
