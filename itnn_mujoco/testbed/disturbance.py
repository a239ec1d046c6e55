"""Robustness studies: what one trial adds to the simulation, drawn from a given generator.

A task's ``[disturbances]`` tables (:class:`~itnn_mujoco.testbed.task.DisturbanceSpec`)
describe what a real robot adds to the ideal simulation; this module turns
them into the hooks of :func:`~itnn_mujoco.training.runner.run_trial`, one trial at a
time. Everything random comes from the :class:`numpy.random.Generator` it is
given (no global random state): a run seeds one generator and saves its
state with the checkpoint, so a resumed run draws the same numbers.

For trial i (``n`` joints, ``N`` control steps of τ)::

    pert = trial_perturbations(task.disturbances, n, N, tau, rng)
    mass = payload_mass(task, i)                 # kg, this trial's box mass
    run_trial(env, ctrl, **pert._asdict())

- sensor noise: the controller measures q + n_q(k), q̇ + n_q̇(k) at every
  sample k = 0 … N, n ~ N(0, std²) per joint (it learns from the same);
- disturbance torques: d(k) (n,) N·m added to the controller's torque at
  every instant k = 0 … N−1 (white, first-order low-pass, or one constant
  per trial);
- initial-state error: q(0) = q_d(0) + offset + n, n ~ N(0, std²);
- payload: the box's mass from a given trial on, or in evaluation trials.

Every draw of a trial happens in :func:`trial_perturbations`, in a fixed
order (initial error, torques, sensor noise), and only for the disturbances
that are on: with all of them off it draws nothing and returns no hooks.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from itnn_mujoco.errors import CheckpointError
from itnn_mujoco.testbed.task import DisturbanceSpec, TaskSpec

__all__ = [
    "TrialPerturbation",
    "generator_from_state",
    "generator_state",
    "lowpass_alpha",
    "payload_mass",
    "trial_perturbations",
]

Sensor = Callable[[int, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
Disturbance = Callable[[int], np.ndarray]


class TrialPerturbation(NamedTuple):
    """The hooks of one trial, as :func:`~itnn_mujoco.training.runner.run_trial` takes them.

    Attributes:
        sensor: ``(k, q, q̇) → (q_meas, q̇_meas)`` for samples k = 0 … N, or None.
        disturbance: ``k → d(k)`` (n,) N·m for instants k = 0 … N−1, or None.
        initial_offset: (n,) rad added to the controlled joints at reset, or None.
    """

    sensor: Sensor | None
    disturbance: Disturbance | None
    initial_offset: np.ndarray | None


def _per_joint(values: tuple[float, ...], n: int) -> np.ndarray:
    v = np.asarray(values, float)
    return np.full(n, v[0]) if v.size == 1 else v.reshape(n)


def lowpass_alpha(cutoff: float, tau: float) -> float:
    """Pole a = exp(−2π f_c τ) of the first-order low-pass d(k) = a d(k−1) + √(1−a²) σ w(k).

    Args:
        cutoff: corner frequency f_c in [Hz].
        tau: sample time τ in [s].
    """
    return math.exp(-2.0 * math.pi * cutoff * tau)


def trial_perturbations(
    spec: DisturbanceSpec, n: int, N: int, tau: float, rng: np.random.Generator
) -> TrialPerturbation:
    """Draw everything one trial adds, from ``rng`` (and nothing else).

    Args:
        spec: the task's ``[disturbances]``.
        n: number of controlled joints.
        N: control steps of the trial (samples 0 … N).
        tau: control period τ in [s] (for the low-pass filter).
        rng: the run's generator; advanced by the draws of the disturbances
            that are on (not at all when every one is off).

    Returns:
        The hooks; None for every disturbance that is off. The arrays behind
        them are read-only, so a hook returns the same values however often
        it is called.
    """
    offset = None
    ini = spec.initial
    if ini.active:
        offset = _per_joint(ini.offset, n).copy()
        std = _per_joint(ini.std, n)
        if std.any():
            offset += std * rng.standard_normal(n)
        offset.setflags(write=False)

    disturbance = None
    tq = spec.torque
    if tq.active:
        std = _per_joint(tq.std, n)
        if tq.kind == "constant":
            d = np.broadcast_to(std * rng.standard_normal(n), (N, n))
        else:
            w = rng.standard_normal((N, n))  # (N, n)
            if tq.kind == "lowpass":
                # stationary from the start: d(0) ~ N(0, σ²), then the filter
                a = lowpass_alpha(tq.cutoff, tau)
                b = math.sqrt(1.0 - a * a)
                for k in range(1, N):
                    w[k] = a * w[k - 1] + b * w[k]
            d = std * w
        d = np.array(d)  # (N, n) N·m
        d.setflags(write=False)
        disturbance = d.__getitem__

    sensor = None
    sn = spec.sensor
    if sn.active:
        q_std, qd_std = _per_joint(sn.q_std, n), _per_joint(sn.qd_std, n)
        nq = q_std * rng.standard_normal((N + 1, n)) if q_std.any() else np.zeros((N + 1, n))
        nqd = qd_std * rng.standard_normal((N + 1, n)) if qd_std.any() else np.zeros((N + 1, n))
        nq.setflags(write=False)
        nqd.setflags(write=False)

        def sensor(k: int, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return q + nq[k], qd + nqd[k]

    return TrialPerturbation(sensor, disturbance, offset)


def payload_mass(task: TaskSpec, iteration: int | None) -> float | None:
    """The box's mass in [kg] for training trial ``iteration`` (None: an evaluation trial).

    Training trials from ``disturbances.payload.from_iteration`` on carry
    ``disturbances.payload.mass``, earlier ones the task's ``payload.mass``;
    evaluation trials carry ``eval_mass`` if given, else the mass of the
    last training trial, which is ``mass`` if given. None for a task without
    a box.
    """
    if task.payload is None:
        return None
    change = task.disturbances.payload
    if iteration is None:
        if change.eval_mass is not None:
            return change.eval_mass
        return change.mass if change.mass is not None else task.payload.mass
    if change.mass is not None and iteration >= change.from_iteration:
        return change.mass
    return task.payload.mass


def generator_state(rng: np.random.Generator) -> dict[str, Any]:
    """The generator's state as a JSON-serialisable dict (for the checkpoint's meta)."""
    return rng.bit_generator.state


def generator_from_state(state: dict[str, Any]) -> np.random.Generator:
    """A generator that continues where the one saved by :func:`generator_state` stopped."""
    kind = state.get("bit_generator") if isinstance(state, dict) else None
    if kind not in _BIT_GENERATORS:
        raise CheckpointError(
            f"random generator state of kind {kind!r}: expected one of {', '.join(_BIT_GENERATORS)}"
        )
    bit = getattr(np.random, kind)()
    try:
        bit.state = state
    except (TypeError, ValueError, KeyError) as exc:
        raise CheckpointError(f"random generator state: unreadable ({exc})") from None
    return np.random.Generator(bit)


_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")
