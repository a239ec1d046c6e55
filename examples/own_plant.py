"""The algorithm core on a plant of your own (no MuJoCo): the README's example.

python examples/own_plant.py [--trials 60]

A plant is any object with the members of :class:`itnn_mujoco.testbed.plant.Plant`
(desired states, τ, limits, reset, step); the one trial loop
(:func:`itnn_mujoco.training.loop.run_trial`) then drives the NN controller on it
exactly as it drives the MuJoCo arm, and measures the same figures.
"""

import argparse

import numpy as np

from itnn_mujoco import ControllerConfig, SegmentConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem
from itnn_mujoco.training.loop import run_trial

TAU, N = 0.01, 200


class MyPlant:
    """x(k+1) = x + τ (f + G u): a nonlinear discrete affine plant the controller does not know."""

    tau = TAU
    error_index = (0, 1)  # the tracking error is on both states
    control_limits = np.full(2, np.inf)  # the loop clips to ±these and counts saturation

    def __init__(self) -> None:
        t = np.arange(N + 1) * TAU
        s = np.pi * t / t[-1]
        self.x_d = np.stack([0.5 * np.sin(s) ** 2, 0.3 * np.sin(2 * s)], 1)  # (N+1, 2)
        self.x = self.x_d[0].copy()

    def initial_state(self, offset=None):
        self.x = self.x_d[0].copy() if offset is None else self.x_d[0] + offset  # identical reset
        return self.x

    def step_state(self, k, u):
        x = self.x
        f = np.array([-1.5 * np.sin(x[0]) + 0.5 * x[1], -0.8 * x[1] + 0.5 * np.cos(2 * k * TAU)])
        G = np.array([[1.0 + 0.3 * np.sin(x[0]), 0.2], [0.1, 0.8 + 0.2 * np.cos(x[0])]])
        self.x = x + TAU * (f + G @ u)
        return self.x

    def new_trace(self, capture):
        return NoTrace()  # nothing to show beyond the state


class NoTrace:
    def sample(self, k):
        pass

    def figures(self, K, full):
        return {"tool_error": float("nan"), "box_error": float("nan")}

    def capture(self, K):
        return dict.fromkeys(("tool", "tool_des", "box", "xpos", "xquat"))


def main(trials: int) -> float:
    plant = MyPlant()
    problem = TrackingProblem.for_state(plant.x_d, TAU)  # z = x; for_robot(q_d, q̇_d, τ, Λ): arms
    # this plant declares no input limits, so the probe (the default measures G with an
    # excitation of a fraction of the limits) is off: the floor's scale is then cγ
    config = ControllerConfig(
        gamma=4.0, threshold=0.2, probe=0.0, segments=SegmentConfig(omega=0.2, omega_d=0.01)
    )
    ctrl = IterativeNNController(problem, config)  # zero weights: no model of f or G
    omega_d = config.segments.omega_d
    history = []  # (trial, ran the whole horizon, max error)
    for _ in range(trials):
        report, record, _ = run_trial(plant, ctrl)  # act / step / observe, then the update
        err = record.max_joint_error
        history.append((record.iteration, record.full, err))
        if not record.full:
            status = "left Ω, stopped" if report.stopped else f"segment [0, {record.horizon})"
        else:
            status = "within Ω_D" if err <= omega_d else "outside Ω_D"
        events = [e.kind for e in report.events if e.kind != "converged"]
        print(
            f"trial {record.iteration:3d}: reached {record.reached:3d}/{N}, max error "
            f"{err:.2e} ({status}){' ' + ', '.join(events) if events else ''}"
        )
    # from which trial on every trial ran the whole horizon within Ω_D (trial 0 excluded)
    conv = None
    for i, full, err in reversed(history):
        if not (full and err <= omega_d and i >= 1):
            break
        conv = i
    if conv is None:
        print(f"summary: {trials} trials; not converged (the last trials are not all within Ω_D)")
    else:
        late = np.array([err for i, _, err in history if i >= conv])
        print(
            f"summary: {trials} trials; from trial {conv} on every trial ran the whole horizon "
            f"within Ω_D = {omega_d:g}; their max error: best {late.min():.2e}, worst "
            f"{late.max():.2e}, last {late[-1]:.2e}"
        )
    return record.max_joint_error


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=60)
    main(ap.parse_args().trials)
