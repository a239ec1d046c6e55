"""Task variants: a seeded family of tasks drawn from one base task.

A :class:`VariantSpec` names what varies and within which bounds; variant i
of a family is a pure function of (base task, spec, i): its draws come from
``numpy.random.default_rng([seed, i])``, so variant 3 is the same whether the
family has 4 or 40 members. Every draw is made for every variant, whether
the spec uses it or not, so adding a range does not change the others'.

What can vary (each optional; absent: as in the base task):

=================  ====================================================
``pick_box``       the box's pick position (x, y), uniform in the
                   rectangle with corners ``[[x0, y0], [x1, y1]]`` (m)
``place_box``      the place target (x, y), likewise (m)
``shift_box``      a shift (dx, dy, dz) of every ``at = "world"``
                   waypoint, uniform in ``[[dx0, dy0, dz0], [dx1, …]]``
                   (m): positions for an arm without a payload
``mass``           the payload mass, uniform in ``[m0, m1]`` (kg)
``speed``          a speed factor s, uniform in ``[s0, s1]``: the
                   planning limits become s·q̇_max and s²·q̈_max (a
                   motion s times faster, time-scaled)
=================  ====================================================

A variant is a plain :class:`~itnn_mujoco.testbed.task.TaskSpec`; whether
its waypoints are reachable is only known when the trajectory is planned
(:func:`~itnn_mujoco.testbed.trajectory.plan_trajectory` raises a
``ConfigError`` naming the waypoint): a sweep records that as an infeasible
cell with the planner's reason, not as a crash.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from itnn_mujoco.errors import ConfigError
from itnn_mujoco.schema import check, doc, from_mapping, to_mapping
from itnn_mujoco.testbed.task import TaskSpec

__all__ = ["Variant", "VariantSpec", "draw_variant", "draw_variants"]


def _box(value: Any, dim: int, key: str) -> tuple[tuple[float, ...], tuple[float, ...]] | None:
    if value is None:
        return None
    ok = (
        isinstance(value, list | tuple)
        and len(value) == 2
        and all(isinstance(c, list | tuple) and len(c) == dim for c in value)
    )
    check(ok, key, value, f"two corners [[…{dim} values], […{dim} values]]")
    lo = tuple(float(min(a, b)) for a, b in zip(value[0], value[1], strict=True))
    hi = tuple(float(max(a, b)) for a, b in zip(value[0], value[1], strict=True))
    return lo, hi


@dataclasses.dataclass(frozen=True, kw_only=True)
class VariantSpec:
    """A family of variants of one base task (a ``variants`` table of a sweep case)."""

    count: int = doc(text="number of variants (i = 0 … count−1)")
    seed: int = doc(0, "seed of the family: variant i draws from default_rng([seed, i])")
    first: int = doc(0, "index of the first variant (a family continued later)")
    pick_box: Any = doc(None, "m: [[x0, y0], [x1, y1]], the pick position's rectangle")
    place_box: Any = doc(None, "m: [[x0, y0], [x1, y1]], the place target's rectangle")
    shift_box: Any = doc(
        None, "m: [[dx0, dy0, dz0], [dx1, dy1, dz1]], shift of every world-frame waypoint"
    )
    mass: tuple[float, ...] = doc((), "kg: [m0, m1], the payload mass range")
    speed: tuple[float, ...] = doc((), "[s0, s1]: speed factor range (1 = the base task's)")

    def __post_init__(self) -> None:
        check(self.count >= 1, "count", self.count, "an integer ≥ 1")
        check(self.seed >= 0, "seed", self.seed, "an integer ≥ 0")
        check(self.first >= 0, "first", self.first, "an integer ≥ 0")
        for key, dim in (("pick_box", 2), ("place_box", 2), ("shift_box", 3)):
            object.__setattr__(self, key, _box(getattr(self, key), dim, key))
        for key, lo in (("mass", 0.0), ("speed", 0.0)):
            v = getattr(self, key)
            check(
                len(v) in (0, 2) and all(x > lo for x in v) and (not v or v[0] <= v[1]),
                key,
                list(v),
                "[low, high] with 0 < low ≤ high",
            )

    @classmethod
    def from_mapping(cls, data: dict[str, Any], *, source: Any = None, prefix: str = "variants"):
        return from_mapping(cls, data, source=source, prefix=prefix)

    def to_mapping(self) -> dict[str, Any]:
        return {k: v for k, v in to_mapping(self).items() if v not in (None, (), [])}


@dataclasses.dataclass(frozen=True)
class Variant:
    """Variant ``index`` of a family: its task and the drawn parameters."""

    index: int
    task: TaskSpec
    params: dict[str, float]  # what was drawn: pick_x, pick_y, place_x, …, mass, speed


def _uniform(u: float, lo: float, hi: float) -> float:
    return float(lo + (hi - lo) * u)


def draw_variant(base: TaskSpec, spec: VariantSpec, index: int, *, where: str = "") -> Variant:
    """Variant ``index`` of ``base`` under ``spec`` (see the module docstring).

    Raises:
        ConfigError: the spec varies what the base task lacks (a pick box
            without a payload), or a drawn value the task refuses.
    """
    u = np.random.default_rng([spec.seed, index]).random(10)  # always 10 draws
    data = base.to_mapping()
    params: dict[str, float] = {}
    if spec.pick_box or spec.place_box or spec.mass:
        check(
            base.payload is not None,
            "variants",
            where,
            f"no pick_box, place_box or mass: task {base.name} has no [payload]",
        )
    if spec.pick_box:
        (x0, y0), (x1, y1) = spec.pick_box
        pos = [_uniform(u[0], x0, x1), _uniform(u[1], y0, y1)]
        data["payload"]["position"] = pos
        params["pick_x"], params["pick_y"] = pos
    if spec.place_box:
        check(base.place is not None, "variants.place_box", where, "a base task with a [place]")
        (x0, y0), (x1, y1) = spec.place_box
        pos = [_uniform(u[2], x0, x1), _uniform(u[3], y0, y1)]
        data["place"]["position"] = pos
        params["place_x"], params["place_y"] = pos
    if spec.shift_box:
        lo, hi = spec.shift_box
        d = [_uniform(u[4 + j], lo[j], hi[j]) for j in range(3)]
        for wp in data["waypoints"]:
            if wp.get("at", "world") == "world":
                wp["offset"] = [float(a + b) for a, b in zip(wp["offset"], d, strict=True)]
        params["shift_x"], params["shift_y"], params["shift_z"] = d
    if spec.mass:
        m = _uniform(u[7], *spec.mass)
        data["payload"]["mass"] = m
        params["mass"] = m
    if spec.speed:
        s = _uniform(u[8], *spec.speed)
        vmax, amax = _planning_limits(base)
        data["robot"]["max_velocity"] = [s * v for v in vmax]
        data["robot"]["max_acceleration"] = [s * s * a for a in amax]
        params["speed"] = s
    data["name"] = f"{base.name}~v{index}"
    from itnn_mujoco.testbed.task import task_from_mapping

    try:
        task = task_from_mapping(data, source=base.source)
    except ConfigError as exc:
        raise ConfigError(
            "variants", where or base.name, f"variants the task accepts (variant {index}: {exc})"
        ) from None
    return Variant(index, task, params)


def draw_variants(base: TaskSpec, spec: VariantSpec, *, where: str = "") -> list[Variant]:
    """Variants ``spec.first … spec.first + spec.count − 1`` of ``base``."""
    return [
        draw_variant(base, spec, i, where=where) for i in range(spec.first, spec.first + spec.count)
    ]


def _planning_limits(task: TaskSpec) -> tuple[list[float], list[float]]:
    """The joint speed and acceleration limits the planner uses (the robot's own if absent)."""
    n = task.n_joints
    v, a = task.robot.max_velocity, task.robot.max_acceleration
    if not v or not a:
        from itnn_mujoco.testbed.scene import build_scene

        scene = build_scene(task)
        v = v or scene.default_max_velocity
        a = a or scene.default_max_acceleration
    v = list(v) * n if len(v) == 1 else list(v)
    a = list(a) * n if len(a) == 1 else list(a)
    return [float(x) for x in v], [float(x) for x in a]
