"""The algorithm core on a plant of your own (no MuJoCo): the README's example.

python examples/own_plant.py [--trials 60]
"""

import argparse

import numpy as np

from itnn_mujoco import ControllerConfig, SegmentConfig
from itnn_mujoco.core.controller import IterativeNNController, TrackingProblem

TAU, N = 0.01, 200


def plant_step(k, x, u):
    """x(k+1) = x + τ (f + G u): a nonlinear discrete affine plant the controller does not know."""
    f = np.array([-1.5 * np.sin(x[0]) + 0.5 * x[1], -0.8 * x[1] + 0.5 * np.cos(2 * k * TAU)])
    G = np.array([[1.0 + 0.3 * np.sin(x[0]), 0.2], [0.1, 0.8 + 0.2 * np.cos(x[0])]])
    return x + TAU * (f + G @ u)


def main(trials: int) -> float:
    t = np.arange(N + 1) * TAU
    x_d = np.stack([0.5 * np.sin(np.pi * t / t[-1]) ** 2, 0.3 * np.sin(2 * np.pi * t / t[-1])], 1)
    problem = TrackingProblem.for_state(x_d, TAU)  # z = x; use for_robot(q_d, q̇_d, τ, Λ) for arms
    config = ControllerConfig(
        gamma=4.0, threshold=0.2, segments=SegmentConfig(omega=0.2, omega_d=0.01)
    )
    ctrl = IterativeNNController(problem, config)  # zero weights: no model of f or G
    omega_d = config.segments.omega_d
    history = []  # (trial, ran the whole horizon, max error)
    for _ in range(trials):
        h = ctrl.start_trial()  # the horizon segmented training allows
        x = x_d[0].copy()  # identical reset
        for k in range(h):
            u = ctrl.act(k, x)  # law (25) with the SVD modification
            x = plant_step(k, x, u)
            if ctrl.observe(k, u, x):  # the error left Ω: stop here
                break
        report = ctrl.end_trial()  # batched dead-zone least squares over all instants
        full = report.reached == N and not report.stopped
        history.append((report.iteration, full, report.max_error))
        if not full:
            status = "left Ω, stopped" if report.stopped else f"segment [0, {report.horizon})"
        else:
            status = "within Ω_D" if report.max_error <= omega_d else "outside Ω_D"
        events = [e.kind for e in report.events if e.kind != "converged"]
        print(
            f"trial {report.iteration:3d}: reached {report.reached:3d}/{N}, max error "
            f"{report.max_error:.2e} ({status}){' ' + ', '.join(events) if events else ''}"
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
    return report.max_error


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=60)
    main(ap.parse_args().trials)
