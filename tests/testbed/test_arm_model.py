"""testbed/arm_model.py: what the model-given controllers (and the testbed's checks) know."""

from __future__ import annotations

import numpy as np

from itnn_mujoco.controllers.computed_torque import ComputedTorque
from itnn_mujoco.testbed.environment import make_environment
from itnn_mujoco.training.loop import run_trial


def test_the_planned_torque_is_what_exact_computed_torque_applies_along_the_motion():
    """On the two-link arm (no contacts, no payload) computed torque with the exact model
    tracks the plan to tens of µrad, so its feedback is nearly zero and the torque it
    applies is the plan's inverse dynamics M(q_d) q̈_d + h(q_d, q̇_d): they agree to
    within 1 % of each joint's limit at every sample (the plan's torque changes by about
    that over one τ = 10 ms, which the held torque cannot follow)."""
    env = make_environment("two_link")
    planned = env.model_access().planned_torque()  # (N+1, n)
    assert planned.shape == (env.trajectory.N + 1, env.n)
    ct = ComputedTorque(env)
    run_trial(env, ct)  # the same trial every time: the second one is the record
    report, _, _ = run_trial(env, ct)
    applied = report.u  # (N, n), the torque of each sample k → k+1
    lim = env.torque_limits
    assert np.all(np.abs(applied - planned[:-1]).max(axis=0) < 0.01 * lim)
    assert np.abs(planned).max() > 0.1 * lim.min()  # the motion needs torque at all
