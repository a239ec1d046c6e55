"""The preflight (itnn_mujoco/training/preflight.py): it names a motion even exact computed
torque cannot track, with the number, and is silent on one it can.

The failing case is built from statics: the two-link arm starts at rest (a hold), where the
shoulder must carry gravity alone, τ_g = g [m₁ l₁/2 cos q₁ + m₂ (l₁ cos q₁ + l₂/2 cos(q₁+q₂))]
(capsules: centres of mass at mid-length). A shoulder motor limited to 0.9 τ_g cannot
hold the arm at its first sample, whatever the controller.
"""

from __future__ import annotations

import numpy as np
import pytest

from itnn_mujoco.cli import main
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.testbed.task import MODELS_DIR, load_task, shipped_tasks
from itnn_mujoco.training.preflight import preflight

G, M1, M2, L1, L2 = 9.81, 1.0, 0.6, 0.4, 0.3  # models/two_link.xml


def gravity_at_start(task) -> float:
    env = make_environment(task)
    q1, q2 = env.trajectory.q[0]
    env.close()
    c1, c12 = np.cos(q1), np.cos(q1 + q2)
    return G * (M1 * L1 / 2 * c1 + M2 * (L1 * c1 + L2 / 2 * c12))


@pytest.fixture(scope="module")
def weak(tmp_path_factory):
    """A two-link task file whose shoulder motor is limited to 0.9 × its start's gravity."""
    tg = abs(gravity_at_start(load_task("two_link")))
    folder = tmp_path_factory.mktemp("weak")
    model = (MODELS_DIR / "two_link.xml").read_text()
    assert 'ctrlrange="-20 20"' in model
    limit = 0.9 * tg
    (folder / "weak.xml").write_text(model.replace('"-20 20"', f'"-{limit:.6f} {limit:.6f}"'))
    text = shipped_tasks()["two_link"].read_text().replace('"two_link.xml"', '"weak.xml"')
    (folder / "weak.toml").write_text(text)
    return folder / "weak.toml", limit, tg


def test_a_shoulder_that_cannot_hold_gravity_is_named_with_its_numbers(weak):
    path, limit, tg = weak
    task = load_task(path)
    env = make_environment(task)
    check = preflight(env, task.controller.segments.omega_d)
    env.close()
    # the shoulder's peak demand is at least the static one at the start: τ_g / limit = 1/0.9
    assert check.demand[0] >= tg / limit * (1 - 1e-6) and tg / limit == pytest.approx(1 / 0.9)
    assert check.over_limit and check.infeasible
    assert check.ct_max_error > task.controller.segments.omega_d and check.ct_saturated > 0
    msg = check.message()
    assert "\n" not in msg
    assert "exact computed torque leaves Ω_D = 0.005 rad" in msg
    assert f"{check.ct_max_error:.3g} rad" in msg and "shoulder" in msg
    assert f"{check.demand[0]:.2f}× the torque limit of {check.joint_names[0]}" in msg


def test_the_shipped_two_link_passes_silently():
    task = load_task("two_link")
    env = make_environment(task)
    check = preflight(env, task.controller.segments.omega_d)
    env.close()
    assert not check.over_limit and not check.infeasible and check.message() == ""
    # the statics again: the start's demand is at least the gravity torque over 20 N·m
    assert check.demand[0] >= abs(gravity_at_start(task)) / 20.0 * (1 - 1e-6)
    assert 0 < check.ct_max_error < 0.005 and check.ct_saturated == 0


def test_itnn_train_warns_before_trial_0_and_runs_on(weak, tmp_path, capsys):
    path, _, _ = weak
    argv = [
        "train", str(path), "--iterations", "1", "--no-record", "--quiet", "--runs",
        str(tmp_path),
    ]  # fmt: skip
    code = main(argv)
    _, err = capsys.readouterr()
    assert code == 0
    (line,) = [ln for ln in err.splitlines() if ln.startswith("itnn train: warning:")]
    assert (
        "exact computed torque leaves Ω_D" in line and "× the torque limit of weak/shoulder" in line
    )
