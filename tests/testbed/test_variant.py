"""Task variants: seeded, independent of the family's size, within their ranges; the speed
factor time-scales the planned moves (quintic moves: duration ∝ 1/s under v·s and a·s²)."""

from __future__ import annotations

import math

import pytest

from itnn_mujoco.errors import ConfigError
from itnn_mujoco.testbed.task import load_task
from itnn_mujoco.testbed.trajectory import plan_trajectory
from itnn_mujoco.testbed.variant import VariantSpec, draw_variant, draw_variants

JACO_FAMILY = dict(
    count=5,
    seed=3,
    pick_box=[[0.35, 0.05], [0.55, 0.30]],
    place_box=[[0.35, -0.30], [0.55, -0.05]],
    mass=[0.1, 0.6],
)


def test_variant_i_does_not_depend_on_the_family_size():
    base = load_task()
    small = draw_variants(base, VariantSpec(**JACO_FAMILY))
    more = draw_variants(base, VariantSpec(**{**JACO_FAMILY, "count": 8}))
    later = draw_variants(base, VariantSpec(**{**JACO_FAMILY, "count": 2, "first": 3}))
    assert [v.params for v in small] == [v.params for v in more[:5]]
    assert [v.params for v in later] == [v.params for v in small[3:5]]
    assert [v.task for v in small] == [v.task for v in more[:5]]
    other_seed = draw_variants(base, VariantSpec(**{**JACO_FAMILY, "seed": 4}))
    assert all(a.params != b.params for a, b in zip(small, other_seed, strict=True))


def test_drawn_values_are_in_their_ranges_and_land_in_the_task():
    base = load_task()
    for v in draw_variants(base, VariantSpec(**{**JACO_FAMILY, "count": 20})):
        p = v.params
        assert 0.35 <= p["pick_x"] <= 0.55 and 0.05 <= p["pick_y"] <= 0.30
        assert 0.35 <= p["place_x"] <= 0.55 and -0.30 <= p["place_y"] <= -0.05
        assert 0.1 <= p["mass"] <= 0.6
        assert v.task.payload.position == (p["pick_x"], p["pick_y"])
        assert v.task.place.position == (p["place_x"], p["place_y"])
        assert v.task.payload.mass == p["mass"]
        assert v.task.waypoints == base.waypoints  # relative to pick / place: unchanged
        assert v.task.controller == base.controller
        assert v.task.name == f"{base.name}~v{v.index}"


def test_speed_factor_time_scales_every_move():
    base = load_task("two_link")
    tau = base.tau
    ref = plan_trajectory(base)
    v = draw_variant(base, VariantSpec(count=1, seed=0, speed=[1.25, 1.25]), 0)
    assert v.params["speed"] == 1.25
    fast = plan_trajectory(v.task)
    for a, b in zip(ref.segments, fast.segments, strict=True):
        move, move_fast = (a.arrive - a.start) * tau, (b.arrive - b.start) * tau
        # the shortest quintic move T lies in (move − τ, move] (rounded up to a whole step);
        # the fast one is T / 1.25, rounded up again
        lo = math.ceil((move - tau) / 1.25 / tau - 1e-6) * tau
        hi = math.ceil(move / 1.25 / tau - 1e-6) * tau
        assert lo - 1e-9 <= move_fast <= hi + 1e-9
        assert b.end - b.arrive == a.end - a.arrive  # holds unchanged
    assert fast.N < ref.N


def test_varying_what_the_task_lacks_is_an_error():
    with pytest.raises(ConfigError, match=r"has no \[payload\]"):
        draw_variant(load_task("two_link"), VariantSpec(count=1, mass=[0.1, 0.2]), 0)
    with pytest.raises(ConfigError, match="pick_box"):
        VariantSpec(count=1, pick_box=[[0.1, 0.2]])
    with pytest.raises(ConfigError, match="speed"):
        VariantSpec(count=1, speed=[1.3, 1.0])


def test_a_mass_the_task_refuses_names_the_variant():
    with pytest.raises(ConfigError, match="variant 0"):
        draw_variant(load_task(), VariantSpec(count=1, mass=[2.5, 3.0]), 0)
