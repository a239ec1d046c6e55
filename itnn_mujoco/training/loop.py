"""The trial loop: one trial of any controller on any plant.

Every controller (the NN controller of :mod:`itnn_mujoco.core`, each
baseline of :mod:`itnn_mujoco.controllers`) speaks
:class:`~itnn_mujoco.controllers.base.Controller`, every plant (the MuJoCo
arm, the synthetic plant) :class:`~itnn_mujoco.testbed.plant.Plant`, and
:func:`run_trial` is the only loop between them::

    x = plant.initial_state()               # identical reset
    h = ctrl.start_trial()                  # the horizon it allows
    for k in range(h):
        u = ctrl.act(k, x)                  # control at instant k
        applied = clip(u)                   # the plant's limits
        x = plant.step_state(k, applied)    # held for τ
        if ctrl.observe(k, applied, x):     # the controller stops the trial
            break
    report = ctrl.end_trial(learn=learn)    # what the trial taught it

The trial also stops on a fault: a singular coupling or a failed SVD in the
controller, a NaN/infinite torque or state, a MuJoCo instability; the
controller then learns from the samples before the fault only. The figures
of the trial (:class:`~itnn_mujoco.training.result.IterationRecord`) are
measured here, from the true state, the same way for every controller.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np

from itnn_mujoco.controllers.base import Controller, Report
from itnn_mujoco.errors import SimulationError, SingularCouplingError
from itnn_mujoco.testbed.plant import Plant
from itnn_mujoco.training import bookkeeping
from itnn_mujoco.training.result import IterationRecord

__all__ = ["TrialCapture", "run_trial"]


@dataclasses.dataclass
class TrialCapture:
    """Per-step arrays of one trial, for the recording (samples 0 … reached)."""

    t: np.ndarray  # (K+1,) s
    q_des: np.ndarray  # (K+1, n)
    q: np.ndarray  # (K+1, n)
    torque: np.ndarray  # (K, n) applied
    tool: np.ndarray | None  # (K+1, 3)
    tool_des: np.ndarray | None  # (K+1, 3)
    box: np.ndarray | None  # (K+1, 3)
    xpos: np.ndarray | None  # (K+1, nbody, 3)
    xquat: np.ndarray | None  # (K+1, nbody, 4)


def _selector(index: tuple[int, ...]) -> slice | list[int]:
    """A slice for contiguous state components (what a robot's q is), the list otherwise."""
    idx = list(index)
    if idx == list(range(idx[0], idx[0] + len(idx))):
        return slice(idx[0], idx[0] + len(idx))
    return idx


def run_trial(
    plant: Plant,
    ctrl: Controller,
    *,
    learn: bool = True,
    capture: bool = False,
    sensor: Callable[[int, np.ndarray], np.ndarray] | None = None,
    disturbance: Callable[[int], np.ndarray] | None = None,
    initial_offset: np.ndarray | None = None,
) -> tuple[Report, IterationRecord, TrialCapture | None]:
    """One trial of ``ctrl`` on ``plant`` from the identical reset.

    Args:
        plant: a :class:`~itnn_mujoco.testbed.plant.Plant` (e.g. the MuJoCo environment).
        ctrl: a :class:`~itnn_mujoco.controllers.base.Controller` (it changes when ``learn``).
        learn: let the controller learn from the trial.
        capture: keep per-step arrays (and body poses) for the recording.
        sensor: optional ``(k, x) → x_meas``: what the controller measures at
            sample k (sensor noise); it learns from the same.
        disturbance: optional ``k → d (n,)`` added to the applied control
            (a disturbance the controller does not know of).
        initial_offset: optional (n,) added to the controlled coordinates at
            reset (an initial-state error: breaks the identical-reset condition).

    Returns:
        (controller report, figures of the trial, capture or None).
    """
    t0 = time.perf_counter()
    x_d, tau = plant.x_d, plant.tau
    idx = _selector(plant.error_index)
    N, m = x_d.shape[0] - 1, x_d.shape[1]
    lim = np.asarray(plant.control_limits, float)
    n = lim.shape[0]
    x_true = plant.initial_state(initial_offset)
    h = ctrl.start_trial()
    trace = plant.new_trace(capture)
    trace.sample(0)
    # the trial's per-step figures go into these rows (reduced once, after the loop)
    states = np.zeros((N + 1, m))
    states[0] = x_true
    torque = np.zeros((N, n))
    requested = np.zeros((N, n))
    x = x_true if sensor is None else sensor(0, x_true)
    fault, stopped_at = "", None
    clipped_steps = 0  # steps whose request was clipped to the limits (saturation, below)
    lo = -lim
    total_of = np.add.reduce  # as ndarray.sum, without its Python-level wrapper
    isfinite, asarray = math.isfinite, np.asarray
    step_state, sample = plant.step_state, trace.sample
    # one call each per step: clip and keep the control, keep the state (compiled)
    clip_and_keep, keep_state = bookkeeping.bound()
    # a controller may fuse observe(k) and act(k+1) into one call (the NN controller's
    # compiled kernel does); u is then the control of instant k computed by that call
    observe_act = getattr(ctrl, "observe_act", None)
    observe = ctrl.observe
    u = None
    for k in range(h):
        if u is None:
            try:
                u = ctrl.act(k, x)
            except (SingularCouplingError, np.linalg.LinAlgError) as exc:
                fault, stopped_at = _act_fault(exc, k), k
                break
        # the clipped control, written in place into the trial's row k (kept for samples
        # 0 … K−1 only; every step clipped counts in the saturation); the request beside
        if not clip_and_keep(k, asarray(u, dtype=float), lo, lim, torque, requested):
            fault, stopped_at = f"non-finite torque at k={k}", k  # a NaN or ±inf anywhere
            break
        applied = torque[k]
        clipped_steps = k + 1
        total = applied
        if disturbance is not None:
            total = applied + disturbance(k)
            if not isfinite(total_of(total)):
                fault, stopped_at = f"non-finite disturbance torque at k={k}", k
                break
        try:
            x_true = step_state(k, total)
        except SimulationError as exc:
            fault, stopped_at = str(exc).split(": ", 1)[-1], k
            break
        # x(k+1) kept in the trial's row k+1 (past the samples reached if not finite)
        finite = keep_state(k + 1, asarray(x_true, dtype=float), states)
        if sensor is None:
            x = x_true
        else:
            x = sensor(k + 1, x_true)
            finite = finite and isfinite(total_of(x))
        if not finite:
            fault, stopped_at = f"non-finite state at k={k + 1}", k
            break
        sample(k + 1)
        if observe_act is None:
            if observe(k, applied, x):
                break
            u = None
            continue
        try:  # observe(k) and act(k+1) in one call
            stop, u = observe_act(k, applied, x, act_next=k + 1 < h)
        except (SingularCouplingError, np.linalg.LinAlgError) as exc:
            fault, stopped_at = _act_fault(exc, k + 1), k + 1
            break
        if stop:
            break
    report = ctrl.end_trial(learn=learn, reached=stopped_at)
    # saturation: the steps (and per joint) at which the request was clipped, counted once
    # for the trial instead of per step
    clipped = torque[:clipped_steps] != requested[:clipped_steps]
    saturated = int(np.count_nonzero(clipped.any(axis=1)))
    saturated_joint = np.count_nonzero(clipped, axis=0)
    K = report.reached
    try:  # the controls asked for before the clipping here: the recording's saturation
        report.u_requested = requested[:K].copy()
    except AttributeError:  # a report that takes no new attribute (slots, frozen)
        pass
    wall = time.perf_counter() - t0
    e = np.ascontiguousarray(x_d[: K + 1, idx] - states[: K + 1, idx])  # C order: one sum order
    full = K == N and not report.stopped and not fault
    rec = IterationRecord(
        iteration=report.iteration,
        horizon=report.horizon,
        reached=K,
        full=full,
        rms_joint_error=float(np.sqrt(np.mean(e[1:] ** 2))) if K else 0.0,
        max_joint_error=float(np.abs(e[1:]).max()) if K else 0.0,
        **trace.figures(K, full),
        peak_torque_ratio=float(np.max(np.abs(torque[:K]) / lim)) if K else 0.0,
        requested_torque_ratio=float(np.max(np.abs(requested[:K]) / lim)) if K else 0.0,
        saturated=saturated,
        saturated_per_joint=tuple(int(v) for v in saturated_joint),
        updated=report.n_updated,
        # controllers without the SVD modification report none: 0 steps modified
        modified=getattr(report, "n_modified", 0),
        fault=fault,
        wall_time=wall,
        sim_time=K * tau,
        events=tuple(ev.describe() for ev in report.events),
    )
    cap = None
    if capture:
        cap = TrialCapture(
            t=np.arange(K + 1) * tau,
            q_des=x_d[: K + 1, idx],
            q=states[: K + 1, idx],
            torque=torque[:K].copy(),
            **trace.capture(K),
        )
    return report, rec, cap


def _act_fault(exc: Exception, k: int) -> str:
    """The fault of a control step at instant k that raised ``exc``."""
    if isinstance(exc, SingularCouplingError):
        return f"singular coupling at k={exc.k}"
    return f"linear algebra failed at k={k} ({exc})"  # e.g. an SVD that did not converge
