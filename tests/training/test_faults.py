"""Faults during training: the trial stops, the fault is recorded, bad samples never learn.

A NaN torque, a NaN or infinite state, or a MuJoCo instability warning stops
the trial at the instant k_f it happens: ``IterationRecord.fault`` says why,
``reached`` = k_f, the batched update uses samples 0 … k_f only (instants
≥ k_f keep their weights; instants whose data window lies before k_f learn
exactly what a clean trial teaches them), and the next trial runs normally.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import pytest

from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.training.runner import RunSettings, make_controller, run_trial, train

K_FAULT = 100  # the faulty instant


@pytest.fixture(scope="module")
def task():
    return load_task("two_link")


@pytest.fixture(scope="module")
def env(task):
    return make_environment(task)


def trained(env, task, trials: int = 3):
    """A controller after a few clean trials (so every instant below the horizon learned)."""
    ctrl = make_controller(env, task.controller)
    for _ in range(trials):
        run_trial(env, ctrl)
    return ctrl


def snapshot(ctrl) -> dict[str, np.ndarray]:
    return {k: np.array(v, copy=True) for k, v in ctrl.state_dict().items()}


def nan_torque_at(k_f: int):
    return lambda k: np.full(2, np.nan) if k == k_f else np.zeros(2)


def diverge_at(env, k_f: int):
    """A huge generalised force at instant k_f: MuJoCo's acceleration check fires."""

    def disturbance(k: int) -> np.ndarray:
        if k == k_f:
            env.data.qfrc_applied[:] = 1e12  # N·m; the reset zeroes it again
        return np.zeros(2)

    return disturbance


class NaNStateEnv:
    """The environment, except that the state read after instant ``k_f`` is NaN."""

    def __init__(self, env: Any, k_f: int) -> None:
        self._env, self._k_f = env, k_f

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)

    def step_state(self, k, u):
        x = self._env.step_state(k, u)
        if self._env.k == self._k_f + 1:
            x[0] = np.nan
        return x


def check_fault_isolated(ctrl, before, report, rec, k_f: int, window: int) -> None:
    """The trial stopped at k_f, learned below it and left everything from k_f on alone."""
    assert rec.fault, "the fault is recorded"
    assert rec.reached == report.reached == k_f and not rec.full
    assert np.isnan(rec.box_error)
    W, F = ctrl.networks.W, ctrl.networks.F
    assert np.all(np.isfinite(W)) and np.all(np.isfinite(F))
    np.testing.assert_array_equal(W[k_f:], before["W"][k_f:])
    np.testing.assert_array_equal(F[k_f:], before["F"][k_f:])
    np.testing.assert_array_equal(ctrl.networks.trained[k_f:], before["trained"][k_f:])
    changed = np.any(W[:k_f] != before["W"][:k_f], axis=(1, 2))
    assert changed[: k_f - window].all(), "instants before the fault learned"
    assert report.updated.shape == (k_f,)
    assert int(ctrl.iteration) == int(before["iteration"]) + 1  # the trial counts


def check_next_trial_normal(env, ctrl, horizon: int) -> None:
    _, rec, _ = run_trial(env, ctrl)
    assert rec.fault == ""
    assert rec.reached == horizon or "left Ω" in " ".join(rec.events)
    assert np.all(np.isfinite(ctrl.networks.W))


def test_nan_torque_stops_the_trial_and_never_reaches_the_weights(env, task):
    ctrl = trained(env, task)
    before, h = snapshot(ctrl), ctrl.segmenter.horizon
    assert h > K_FAULT
    report, rec, _ = run_trial(env, ctrl, disturbance=nan_torque_at(K_FAULT))
    assert rec.fault == f"non-finite disturbance torque at k={K_FAULT}"
    check_fault_isolated(ctrl, before, report, rec, K_FAULT, task.controller.window)
    assert ctrl.segmenter.horizon == h  # a fault is not a split: the horizon stays
    check_next_trial_normal(env, ctrl, h)


def test_samples_before_the_fault_teach_what_a_clean_trial_teaches(env, task):
    """Instants whose window (k−w … k+w) ends before the fault learn bit for bit the same."""
    w = task.controller.window
    faulty, clean = trained(env, task), trained(env, task)
    run_trial(env, faulty, disturbance=nan_torque_at(K_FAULT))
    run_trial(env, clean)
    below = K_FAULT - w
    np.testing.assert_array_equal(faulty.networks.W[:below], clean.networks.W[:below])
    np.testing.assert_array_equal(faulty.networks.F[:below], clean.networks.F[:below])


def test_mujoco_instability_stops_the_trial(env, task):
    ctrl = trained(env, task)
    before, h = snapshot(ctrl), ctrl.segmenter.horizon
    report, rec, _ = run_trial(env, ctrl, disturbance=diverge_at(env, K_FAULT))
    assert f"in the step of instant k={K_FAULT} " in rec.fault and "MuJoCo reset it" in rec.fault
    check_fault_isolated(ctrl, before, report, rec, K_FAULT, task.controller.window)
    check_next_trial_normal(env, ctrl, h)


def test_nan_torque_from_the_controller_stops_the_trial(env, task, monkeypatch):
    ctrl = trained(env, task)
    before, h = snapshot(ctrl), ctrl.segmenter.horizon
    act = ctrl.act

    def bad_act(k, x):
        u = act(k, x)
        return np.full_like(u, np.nan) if k == K_FAULT else u

    observe_act = ctrl.observe_act  # the loop's fused observe(k) + act(k+1)

    def bad_observe_act(k, u_applied, x, **kw):
        stop, u = observe_act(k, u_applied, x, **kw)
        return stop, (np.full_like(u, np.nan) if k + 1 == K_FAULT and u is not None else u)

    monkeypatch.setattr(ctrl, "act", bad_act)
    monkeypatch.setattr(ctrl, "observe_act", bad_observe_act)
    report, rec, _ = run_trial(env, ctrl)
    assert rec.fault == f"non-finite torque at k={K_FAULT}"
    check_fault_isolated(ctrl, before, report, rec, K_FAULT, task.controller.window)
    monkeypatch.undo()
    check_next_trial_normal(env, ctrl, h)


def test_non_finite_state_stops_the_trial(env, task):
    ctrl = trained(env, task)
    before, h = snapshot(ctrl), ctrl.segmenter.horizon
    report, rec, _ = run_trial(NaNStateEnv(env, K_FAULT), ctrl)
    assert rec.fault == f"non-finite state at k={K_FAULT + 1}"
    check_fault_isolated(ctrl, before, report, rec, K_FAULT, task.controller.window)
    check_next_trial_normal(env, ctrl, h)


def test_nan_measurement_stops_the_trial(env, task):
    """A sensor fault (NaN measured, the true state fine) is a fault like a NaN state."""
    ctrl = trained(env, task)
    before = snapshot(ctrl)

    def sensor(k, x):
        return np.where(np.arange(len(x)) == 0, np.nan, x) if k == K_FAULT + 1 else x

    report, rec, _ = run_trial(env, ctrl, sensor=sensor)
    assert rec.fault == f"non-finite state at k={K_FAULT + 1}"
    check_fault_isolated(ctrl, before, report, rec, K_FAULT, task.controller.window)
    check_next_trial_normal(env, ctrl, ctrl.segmenter.horizon)


def test_infinite_disturbance_torque_stops_the_trial(env, task):
    ctrl = trained(env, task)
    _, rec, _ = run_trial(
        env, ctrl, disturbance=lambda k: np.full(2, np.inf) if k == K_FAULT else np.zeros(2)
    )
    assert rec.fault and rec.reached == K_FAULT


class FaultyTrialEnv:
    """The environment, with a NaN torque at instant ``k_f`` of trial ``trial`` only."""

    def __init__(self, env: Any, trial: int, k_f: int) -> None:
        self._env, self._trial, self._k_f = env, trial, k_f
        self.trials = -1

    def __getattr__(self, name: str) -> Any:
        return getattr(self._env, name)

    def initial_state(self, offset=None):
        self.trials += 1
        return self._env.initial_state(offset)

    def step_state(self, k, torque):
        if self.trials == self._trial and self._env.k == self._k_f:
            torque = np.full_like(torque, np.nan)
        return self._env.step_state(k, torque)


def test_a_run_goes_on_after_a_fault_and_counts_it(env, task, tmp_path):
    faulty = FaultyTrialEnv(env, trial=4, k_f=K_FAULT)
    settings = RunSettings(iterations=8, record=False, final_eval=False)
    res = train(task, task.controller, settings, env=faulty, run_dir=tmp_path)
    assert len(res.records) == 8
    assert [bool(r.fault) for r in res.records] == [i == 4 for i in range(8)]
    assert res.records[4].reached == K_FAULT
    assert res.summary()["faults"] == 1
    assert json.loads((tmp_path / "summary.json").read_text())["faults"] == 1
    # the trial after the fault ran as far as the one before it
    assert res.records[5].reached >= res.records[3].reached
