"""Disturbances that act on the plant: their task-file tables and one trial's draws.

A task's ``[disturbances]`` tables (:class:`DisturbanceSpec`)
describe what a real robot adds to the ideal simulation; this module turns
them into the hooks of :func:`~itnn_mujoco.training.loop.run_trial`, one trial at a
time. It only describes and draws: what changes the simulation (the box's
mass, the joints' initial offset) is the environment's
(:meth:`~.environment.PickPlaceEnvironment.set_payload_mass`,
:meth:`~.environment.PickPlaceEnvironment.perturb_initial_state`, on the
MuJoCo parts in :mod:`.physics_edits`), so this module imports neither.
Everything random comes from the :class:`numpy.random.Generator` it is
given (no global random state): a run seeds one generator and saves its
state with the checkpoint, so a resumed run draws the same numbers.

For trial i (``n`` joints, ``N`` control steps of τ)::

    pert = trial_perturbations(task.disturbances, n, N, tau, rng)
    mass = task.disturbances.payload.mass_at(task.payload.mass, i)  # kg, the box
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

import dataclasses
import math
from collections.abc import Callable
from typing import Any, Literal, NamedTuple

import numpy as np

from itnn_mujoco.errors import CheckpointError
from itnn_mujoco.schema import check, doc

__all__ = [
    "DisturbanceSpec",
    "InitialErrorSpec",
    "PayloadChangeSpec",
    "SensorNoiseSpec",
    "TorqueDisturbanceSpec",
    "TrialPerturbation",
    "generator_from_state",
    "generator_state",
    "lowpass_alpha",
    "trial_perturbations",
]


def _std_ok(v: tuple[float, ...]) -> bool:
    return all(x >= 0 for x in v)


@dataclasses.dataclass(frozen=True, kw_only=True)
class SensorNoiseSpec:
    """Joint sensor noise: what the controller measures is q + n_q, q̇ + n_q̇.

    Gaussian, zero mean, independent per joint and sample, drawn anew every
    trial (not repeatable: iterative learning cannot learn it away).
    """

    q_std: tuple[float, ...] = doc((0.0,), "rad: std of n_q; one value or one per joint")
    qd_std: tuple[float, ...] = doc((0.0,), "rad/s: std of n_q̇; one value or one per joint")

    def __post_init__(self) -> None:
        check(_std_ok(self.q_std), "q_std", self.q_std, "standard deviations ≥ 0 (rad)")
        check(_std_ok(self.qd_std), "qd_std", self.qd_std, "standard deviations ≥ 0 (rad/s)")

    @property
    def active(self) -> bool:
        return any(self.q_std) or any(self.qd_std)


@dataclasses.dataclass(frozen=True, kw_only=True)
class TorqueDisturbanceSpec:
    """Random joint torques the controller does not know of, added to its own.

    ``white``: independent every control step (held for τ); ``lowpass``: white
    noise through a first-order low-pass of corner ``cutoff``, scaled so its
    stationary std is ``std``; ``constant``: one draw per trial, held for the
    whole trial. Drawn anew every trial. The sum is clipped to the motors'
    limits like the controller's torque.
    """

    std: tuple[float, ...] = doc((0.0,), "N·m: std of the torque; one value or one per joint")
    kind: Literal["white", "lowpass", "constant"] = doc(
        "white", "white (every step), lowpass (first-order, `cutoff`) or constant (per trial)"
    )
    cutoff: float = doc(1.0, "Hz: corner frequency of `lowpass`, below 1/(2τ)")

    def __post_init__(self) -> None:
        check(_std_ok(self.std), "std", self.std, "standard deviations ≥ 0 (N·m)")
        check(self.cutoff > 0, "cutoff", self.cutoff, "a positive frequency (Hz)")

    @property
    def active(self) -> bool:
        return any(self.std)


@dataclasses.dataclass(frozen=True, kw_only=True)
class InitialErrorSpec:
    """An error of the initial state: q(0) = q_d(0) + offset + n, n ~ N(0, std²).

    Breaks the identical-reset condition of iterative learning. ``offset`` is
    the same every trial, ``n`` is drawn anew every trial; q̇(0) stays 0.
    """

    std: tuple[float, ...] = doc((0.0,), "rad: std of the random part, one value or one per joint")
    offset: tuple[float, ...] = doc(
        (0.0,), "rad: the fixed part, one value (every joint) or one per joint"
    )

    def __post_init__(self) -> None:
        check(_std_ok(self.std), "std", self.std, "standard deviations ≥ 0 (rad)")
        check(
            all(abs(x) <= 0.5 for x in self.offset),
            "offset",
            self.offset,
            "offsets within ±0.5 rad",
        )

    @property
    def active(self) -> bool:
        return any(self.std) or any(self.offset)


@dataclasses.dataclass(frozen=True, kw_only=True)
class PayloadChangeSpec:
    """A payload mass other than the one in ``[payload]`` (the one trained with).

    ``mass`` from training trial ``from_iteration`` on (a mass change during
    training); ``eval_mass`` in the evaluation trials with frozen networks
    (a test mass).
    """

    mass: float | None = doc(None, "kg: the box's mass from trial `from_iteration` on")
    from_iteration: int = doc(0, "the first training trial (0-based) with `mass`")
    eval_mass: float | None = doc(
        None, "kg: the box's mass in evaluation trials (absent: that of the last trial)"
    )

    def __post_init__(self) -> None:
        for key in ("mass", "eval_mass"):
            v = getattr(self, key)
            if v is not None:
                check(0 < v <= 2.0, key, v, "a mass in (0, 2] kg")
        check(self.from_iteration >= 0, "from_iteration", self.from_iteration, "an integer ≥ 0")

    @property
    def active(self) -> bool:
        return self.mass is not None or self.eval_mass is not None

    def mass_at(self, trained: float, iteration: int | None) -> float:
        """The box's mass in [kg] for training trial ``iteration`` (None: an evaluation trial).

        Training trials from ``from_iteration`` on carry ``mass``, earlier ones
        ``trained`` (the task's ``payload.mass``); evaluation trials carry
        ``eval_mass`` if given, else the mass of the last training trial,
        which is ``mass`` if given.
        """
        if iteration is None:
            if self.eval_mass is not None:
                return self.eval_mass
            return self.mass if self.mass is not None else trained
        if self.mass is not None and iteration >= self.from_iteration:
            return self.mass
        return trained


@dataclasses.dataclass(frozen=True, kw_only=True)
class DisturbanceSpec:
    """Robustness studies: what the real robot adds to the simulation. All off by default.

    The draws come from the run's random generator (seeded by the run's
    ``seed``): repeatable run to run, different trial to trial.
    """

    sensor: SensorNoiseSpec = doc(default_factory=SensorNoiseSpec, text="joint sensor noise")
    torque: TorqueDisturbanceSpec = doc(
        default_factory=TorqueDisturbanceSpec, text="random disturbance torques"
    )
    initial: InitialErrorSpec = doc(
        default_factory=InitialErrorSpec, text="initial-state error at reset"
    )
    payload: PayloadChangeSpec = doc(
        default_factory=PayloadChangeSpec, text="a payload mass other than the trained one"
    )

    @property
    def active(self) -> bool:
        """Whether any disturbance is on."""
        return (
            self.sensor.active or self.torque.active or self.initial.active or self.payload.active
        )

    def describe(self) -> str:
        """One line naming the disturbances that are on (``"none"`` if none is)."""

        def v(values: tuple[float, ...]) -> str:
            return ", ".join(f"{x:g}" for x in values)

        parts = []
        s, t, i, p = self.sensor, self.torque, self.initial, self.payload
        if s.active:
            parts.append(f"sensor noise std q [{v(s.q_std)}] rad, q̇ [{v(s.qd_std)}] rad/s")
        if t.active:
            kind = f"lowpass {t.cutoff:g} Hz" if t.kind == "lowpass" else t.kind
            parts.append(f"{kind} torque std [{v(t.std)}] N·m")
        if i.active:
            parts.append(f"initial error [{v(i.offset)}] rad + std [{v(i.std)}] rad")
        if p.mass is not None:
            parts.append(f"payload {p.mass:g} kg from trial {p.from_iteration}")
        if p.eval_mass is not None:
            parts.append(f"evaluation payload {p.eval_mass:g} kg")
        return "; ".join(parts) or "none"


Sensor = Callable[[int, np.ndarray], np.ndarray]
Disturbance = Callable[[int], np.ndarray]


class TrialPerturbation(NamedTuple):
    """The hooks of one trial, as :func:`~itnn_mujoco.training.loop.run_trial` takes them.

    Attributes:
        sensor: ``(k, x) → x_meas`` for samples k = 0 … N (x = (q, q̇)), or None.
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
        noise = np.hstack([nq, nqd])  # (N+1, 2n): x = (q, q̇)
        noise.setflags(write=False)

        def sensor(k: int, x: np.ndarray) -> np.ndarray:
            return x + noise[k]

    return TrialPerturbation(sensor, disturbance, offset)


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
