"""Robustness hooks: draws from the given generator only, right statistics, initial-state error."""

from __future__ import annotations

import json

import numpy as np
import pytest

from itnn_mujoco.errors import CheckpointError, ConfigError
from itnn_mujoco.testbed.disturbance import (
    DisturbanceSpec,
    TrialPerturbation,
    generator_from_state,
    generator_state,
    lowpass_alpha,
    trial_perturbations,
)
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import load_task, task_from_mapping
from itnn_mujoco.training.checkpoint import load_checkpoint
from itnn_mujoco.training.runner import RunSettings, make_controller, run_trial, train


def disturbances(**tables) -> DisturbanceSpec:
    from itnn_mujoco.schema import from_mapping

    return from_mapping(DisturbanceSpec, tables, prefix="disturbances")


@pytest.fixture(scope="module")
def two_link_env():
    return make_environment(load_task("two_link"))


def test_all_off_draws_nothing_and_gives_no_hooks(rng):
    before = generator_state(rng)
    pert = trial_perturbations(DisturbanceSpec(), 2, 100, 0.01, rng)
    assert pert == TrialPerturbation(None, None, None)
    assert generator_state(rng) == before


def test_draws_come_from_the_generator_only():
    spec = disturbances(
        sensor={"q_std": 1e-3, "qd_std": 1e-2},
        torque={"std": 0.5, "kind": "lowpass"},
        initial={"std": 0.01},
    )

    def draw(seed):
        p = trial_perturbations(spec, 3, 50, 0.01, np.random.default_rng(seed))
        q, qd = np.split(p.sensor(7, np.zeros(6)), 2)
        return p.initial_offset, p.disturbance(20), q, qd

    a, b, c = draw(1), draw(1), draw(2)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], c[0])
    # two trials from one generator differ (non-repeatable)
    rng = np.random.default_rng(1)
    p1 = trial_perturbations(spec, 3, 50, 0.01, rng)
    p2 = trial_perturbations(spec, 3, 50, 0.01, rng)
    assert not np.array_equal(p1.initial_offset, p2.initial_offset)
    assert not np.array_equal(p1.disturbance(0), p2.disturbance(0))


def test_sensor_noise_statistics_and_inputs_untouched(rng):
    N, n = 4000, 2
    spec = disturbances(sensor={"q_std": [1e-3, 2e-3], "qd_std": 0.05})
    pert = trial_perturbations(spec, n, N, 0.01, rng)
    assert pert.disturbance is None and pert.initial_offset is None
    x = np.array([0.3, -0.2, 1.0, 2.0])  # (q, q̇)
    q, qd = x[:2], x[2:]
    nq = np.array([pert.sensor(k, x)[:2] - q for k in range(N + 1)])
    nqd = np.array([pert.sensor(k, x)[2:] - qd for k in range(N + 1)])
    np.testing.assert_allclose(nq.std(0), [1e-3, 2e-3], rtol=0.05)
    np.testing.assert_allclose(nqd.std(0), [0.05, 0.05], rtol=0.05)
    np.testing.assert_allclose(nq.mean(0), 0, atol=1e-4)
    np.testing.assert_array_equal(q, [0.3, -0.2])  # not changed in place
    np.testing.assert_array_equal(pert.sensor(5, x), pert.sensor(5, x))


@pytest.mark.parametrize("kind", ["white", "lowpass", "constant"])
def test_disturbance_torque_kinds(kind, rng):
    N, n, tau = 20000, 2, 0.01
    spec = disturbances(torque={"std": [0.5, 2.0], "kind": kind, "cutoff": 1.0})
    pert = trial_perturbations(spec, n, N, tau, rng)
    d = np.array([pert.disturbance(k) for k in range(N)])  # (N, n)
    assert d.shape == (N, n)
    if kind == "constant":
        np.testing.assert_array_equal(d, np.broadcast_to(d[0], d.shape))
        return
    np.testing.assert_allclose(d.std(0), [0.5, 2.0], rtol=0.1)
    lag1 = np.mean(d[1:] * d[:-1], 0) / d.var(0)
    expected = lowpass_alpha(1.0, tau) if kind == "lowpass" else 0.0
    np.testing.assert_allclose(lag1, expected, atol=0.03)
    with pytest.raises(ValueError):
        pert.disturbance(0)[0] = 1.0  # read-only: the same values every call


def test_initial_error_fixed_and_random(rng):
    fixed = disturbances(initial={"offset": [0.02, -0.01]})
    p = trial_perturbations(fixed, 2, 10, 0.01, rng)
    np.testing.assert_array_equal(p.initial_offset, [0.02, -0.01])
    both = disturbances(initial={"offset": 0.02, "std": 0.01})
    offs = np.array(
        [trial_perturbations(both, 2, 10, 0.01, rng).initial_offset for _ in range(4000)]
    )
    np.testing.assert_allclose(offs.mean(0), 0.02, atol=1e-3)
    np.testing.assert_allclose(offs.std(0), 0.01, rtol=0.05)


def test_generator_state_round_trips_through_json(rng):
    rng.standard_normal(7)
    state = json.loads(json.dumps(generator_state(rng)))
    again = generator_from_state(state)
    np.testing.assert_array_equal(again.standard_normal(5), rng.standard_normal(5))
    with pytest.raises(CheckpointError, match="expected one of PCG64"):
        generator_from_state({"bit_generator": "os.system"})
    with pytest.raises(CheckpointError, match="unreadable"):
        generator_from_state({"bit_generator": "PCG64", "state": 3})


def test_payload_mass_schedule():
    task = load_task()
    assert task.payload_mass(0) == 0.3 and task.payload_mass(None) == 0.3
    data = task.to_mapping()
    data["disturbances"] = {"payload": {"mass": 0.6, "from_iteration": 40}}
    changed = task_from_mapping(data, source=task.source)
    assert [changed.payload_mass(i) for i in (0, 39, 40, 99)] == [0.3, 0.3, 0.6, 0.6]
    assert changed.payload_mass(None) == 0.6
    data["disturbances"] = {"payload": {"eval_mass": 1.0}}
    test_mass = task_from_mapping(data, source=task.source)
    assert test_mass.payload_mass(99) == 0.3 and test_mass.payload_mass(None) == 1.0
    assert load_task("two_link").payload_mass(0) is None


# -- the environment's initial-state error -------------------------------------------
def test_zero_offset_leaves_the_identical_reset_bit_for_bit(two_link_env):
    env = two_link_env
    env.reset()
    plain = env.physics_state()
    warm = env.data.qacc_warmstart.copy()
    env.perturb_initial_state(np.zeros(env.n))
    np.testing.assert_array_equal(env.physics_state(), plain)
    np.testing.assert_array_equal(env.data.qacc_warmstart, warm)
    cfg = load_task("two_link").controller
    ctrl_a, ctrl_b = make_controller(env, cfg), make_controller(env, cfg)
    _, a, _ = run_trial(env, ctrl_a)
    _, b, _ = run_trial(env, ctrl_b, initial_offset=np.zeros(env.n))
    np.testing.assert_array_equal(ctrl_a.networks.W, ctrl_b.networks.W)
    assert (a.rms_joint_error, a.reached) == (b.rms_joint_error, b.reached)


def test_offset_moves_only_the_controlled_joints():
    env = make_environment(load_task())  # the Jaco: fingers and a box too
    env.reset()
    qpos, qvel = env.data.qpos.copy(), env.data.qvel.copy()
    tool = env.tool_position()
    off = np.array([0.01, -0.02, 0.0, 0.0, 0.03, 0.0])
    env.perturb_initial_state(off)
    adr = env.index.qpos_adr
    np.testing.assert_allclose(env.data.qpos[adr], env.trajectory.q[0] + off, atol=1e-12)
    rest = np.setdiff1d(np.arange(env.model.nq), adr)
    np.testing.assert_array_equal(env.data.qpos[rest], qpos[rest])  # fingers, box
    np.testing.assert_array_equal(env.data.qvel, qvel)
    assert not np.allclose(env.tool_position(), tool)  # mj_forward ran: poses follow
    q, qd = env.joint_state()
    np.testing.assert_allclose(q, env.trajectory.q[0] + off, atol=1e-12)
    np.testing.assert_array_equal(qd, 0.0)


def test_offset_is_checked(two_link_env):
    env = two_link_env
    env.reset()
    with pytest.raises(ConfigError, match=r"initial_offset = .*: expected 2 finite joint offsets"):
        env.perturb_initial_state(np.zeros(3))
    with pytest.raises(ConfigError, match="expected 2 finite"):
        env.perturb_initial_state(np.array([np.nan, 0.0]))
    env.step_torque(np.zeros(2))
    with pytest.raises(RuntimeError, match="after 1 steps"):
        env.perturb_initial_state(np.zeros(2))


def test_hooks_drive_run_trial(two_link_env):
    """Noise changes what the controller learns from, not what the record measures."""
    env = two_link_env
    task = load_task("two_link")
    cfg = task.controller
    spec = disturbances(sensor={"q_std": 1e-3}, torque={"std": 0.2}, initial={"std": 0.01})
    pert = trial_perturbations(spec, env.n, env.trajectory.N, task.tau, np.random.default_rng(3))
    clean, noisy = make_controller(env, cfg), make_controller(env, cfg)
    _, a, _ = run_trial(env, clean)
    rep, b, _ = run_trial(env, noisy, **pert._asdict())
    assert not a.fault and not b.fault
    assert not np.array_equal(clean.networks.W, noisy.networks.W)
    # the controller saw q + noise at sample 0; the true q(0) had the initial offset
    np.testing.assert_allclose(
        rep.x[0, : env.n],
        env.trajectory.q[0] + pert.initial_offset + pert.sensor(0, np.zeros(2 * env.n))[: env.n],
    )


def test_payload_mass_property_follows_set_payload_mass():
    env = make_environment(load_task())
    assert env.payload_mass == pytest.approx(0.3)
    env.set_payload_mass(0.6)
    assert env.payload_mass == pytest.approx(0.6)
    assert make_environment(load_task("two_link")).payload_mass is None


# -- scripts/robustness.py (smoke test, CI-sized) ------------------------------------------
def test_robustness_script_writes_the_table(tmp_path, capsys, script):
    robustness = script("robustness")
    out = tmp_path / "robustness.md"
    argv = ["--task", "two_link", "--iterations", "3", "--eval", "1", "--only", "white,fixed"]
    assert robustness.main([*argv, "--out", str(out), "--root", str(tmp_path / "sweeps")]) == 0
    text = out.read_text()
    assert text == capsys.readouterr().out
    assert "| disturbance | level | converged |" in text
    rows = [line for line in text.splitlines() if line.startswith("| torque, white |")]
    assert len(rows) == 4 and "| 0.3 N·m |" in rows[1]  # 3 levels + the growth row
    assert "| initial error, fixed | 0.01 rad |" in text
    assert "## How the error grows with the level" in text


def test_train_with_disturbances_resumes_bit_for_bit(tmp_path):
    """train() itself: per trial, draws from one seeded generator whose state the checkpoint
    saves; a run stopped after trial 3 and resumed equals a straight one, array for array,
    and another seed gives another run (the draws do reach the trials)."""
    data = load_task("two_link").to_mapping()
    data["disturbances"] = {"sensor": {"q_std": 1e-4}, "torque": {"std": 0.2, "kind": "lowpass"}}
    task = task_from_mapping(data)
    cfg = task.controller
    quiet = {"record": False, "final_eval": False}
    straight = train(task, cfg, RunSettings(iterations=6, seed=7, **quiet), run_dir=tmp_path / "a")
    train(task, cfg, RunSettings(iterations=3, seed=7, **quiet), run_dir=tmp_path / "b")
    resumed = train(
        task, cfg, RunSettings(iterations=6, seed=7, **quiet), run_dir=tmp_path / "b", resume=True
    )
    other = train(task, cfg, RunSettings(iterations=6, seed=8, **quiet))
    rms = [r.rms_joint_error for r in straight.records]
    assert [r.rms_joint_error for r in resumed.records] == rms
    assert [r.rms_joint_error for r in other.records] != rms
    a, _ = load_checkpoint(tmp_path / "a" / "checkpoint.npz")
    b, _ = load_checkpoint(tmp_path / "b" / "checkpoint.npz")
    for key, value in a.items():
        np.testing.assert_array_equal(b[key], value, err_msg=key)
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert "sensor" in summary["disturbances"]
