"""Validated settings: messages name the file, the key, the value and what was expected."""

import dataclasses
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from itnn_mujoco.core.config import BasisConfig, ControllerConfig, SegmentConfig
from itnn_mujoco.errors import ConfigError


def load(data):
    return ControllerConfig.from_mapping(data, source="task.toml")


@pytest.mark.parametrize(
    "data,message",
    [
        ({"c": 1.5}, "task.toml: controller.c = 1.5: expected a number in (0, 1)"),
        ({"c": 0}, "controller.c = 0.0: expected a number in (0, 1)"),
        ({"threshold": 0.0}, "controller.threshold = 0.0: expected a positive number (T > 0)"),
        ({"threshold": -1}, "controller.threshold = -1.0"),
        ({"gamma": "big"}, "controller.gamma = 'big': expected a number"),
        ({"modification": 1}, "controller.modification = 1: expected true or false"),
        (
            {"segments": {"omega": 0.1, "omega_d": 0.2}},
            "controller.segments.omega_d = 0.2: expected a number in (0, omega = 0.1)",
        ),
        ({"basis": {"kind": "spline"}}, "controller.basis.kind = 'spline': expected one of"),
        ({"colour": 3}, "controller.colour = 3: expected one of the keys:"),
        ({"init": "random"}, "controller.init = 'random'"),
        ({"window": -1}, "controller.window = -1: expected an integer in 0..50"),
        ({"scheme": "fast"}, "controller.scheme = 'fast': expected 'tuned' or 'paper'"),
        ({"gain": [1, "x"]}, "controller.gain"),
    ],
)
def test_bad_values_are_refused_with_a_clear_message(data, message):
    with pytest.raises(ConfigError) as exc:
        load(data)
    assert message in str(exc.value)


# the paper's plain scheme, read off the paper (docs/algorithm.md §3, §7): unreached
# instants start from zero weights, each instant learns from its own sample only, the
# output target is the fixed z_d, plain least squares (no forgetting), LAPACK's SVD
PAPER = dict(
    init="zero",
    window=0,
    position_learning=0.0,
    position_leakage=0.0,
    forgetting=1.0,
    prior_scale=1.0,  # F(k, 0) = γI, the γ of the trial-0 coupling
    error_weighting=False,
    svd_alignment=False,
    one_off_ratio=0.0,  # every sample is learned from
    retraction=0.0,  # the probe is off, and no sample is taken back out
    settle=0,  # the networks update after every trial
)


def test_paper_scheme_is_the_papers():
    for cfg in (ControllerConfig.paper(), load({"scheme": "paper", "c": 0.3})):
        assert {k: getattr(cfg, k) for k in PAPER} == PAPER
    assert load({"scheme": "paper", "c": 0.3}).c == 0.3
    assert set(ControllerConfig.paper(init="neighbour", window=2).departures) == {"init", "window"}
    assert set(ControllerConfig().departures) == {
        "init",
        "window",
        "position_learning",
        "position_leakage",
        "prior_scale",
        "error_weighting",
        "floor",
        "probe",
        "probe_run_floor",
        "retraction",
        "settle",
        "segments.reset_allowance",  # the sub-table's departure is listed too
    }
    # a paper-scheme table keeps the paper's judgement of Ω_D unless it asks otherwise
    assert not load({"scheme": "paper", "segments": {"omega": 0.3}}).segments.reset_allowance
    seg = {"omega": 0.3, "reset_allowance": True}
    assert load({"scheme": "paper", "segments": seg}).segments.reset_allowance


def test_round_trip_and_scalars():
    cfg = load({"gain": 5, "Lambda": [1, 2], "basis": {"kind": "taylor", "scale": [0.01, 0.1]}})
    assert cfg.gain == (5.0,) and cfg.Lambda == (1.0, 2.0)
    assert ControllerConfig.from_mapping(cfg.to_mapping()) == cfg
    assert list(cfg.lambda_vector(2)) == [1.0, 2.0]
    assert list(cfg.basis.scale_vector(4)) == [0.01, 0.01, 0.1, 0.1]


def test_config_is_frozen():
    with pytest.raises(AttributeError):
        ControllerConfig().c = 0.1


def test_with_scheme_sets_every_departure_and_keeps_the_open_values():
    """with_scheme is the command line's --scheme: every departure (the sub-table's
    reset_allowance too) at the scheme's value, whatever the config had; the open
    values kept."""
    seg = SegmentConfig(omega=0.3, omega_d=0.01, reset_allowance=False)
    mixed = ControllerConfig.paper(c=0.3, window=5, probe=0.1, floor=1.0, segments=seg)
    tuned = mixed.with_scheme("tuned")
    assert tuned == ControllerConfig(c=0.3, segments=dataclasses.replace(seg, reset_allowance=True))
    assert mixed.with_scheme("paper") == ControllerConfig.paper(c=0.3, segments=seg)
    assert ControllerConfig().with_scheme("tuned") == ControllerConfig()
    assert ControllerConfig().with_scheme("paper") == ControllerConfig.paper()
    assert ControllerConfig.paper().with_scheme("tuned") == ControllerConfig()
    assert ControllerConfig.paper().with_scheme("tuned").departures == ControllerConfig().departures
    with pytest.raises(ConfigError, match="scheme"):
        mixed.with_scheme("fast")


def test_for_scheme_keeps_the_open_values_and_drops_departures():
    cfg = ControllerConfig(c=0.3, gamma=2.0, init="neighbour", position_learning=0.7)
    paper = cfg.for_scheme("paper")
    assert {k: getattr(paper, k) for k in PAPER} == PAPER
    assert paper.c == 0.3 and paper.gamma == 2.0
    assert cfg.for_scheme("tuned") is cfg
    with pytest.raises(ConfigError, match="scheme"):
        cfg.for_scheme("fast")


@pytest.mark.parametrize(
    "data,message",
    [
        (
            {"position_leakage": 5.0},
            "controller.position_leakage = 5.0: expected a number in [0, 1)",
        ),
        ({"position_learning": -0.1}, "controller.position_learning = -0.1"),
        ({"forgetting": 0.0}, "controller.forgetting = 0.0: expected a number in (0, 1]"),
        (
            {"probe_run_floor": 1.5},
            "controller.probe_run_floor = 1.5: expected a number in [0, 1]",
        ),
    ],
)
def test_departure_settings_are_validated(data, message):
    with pytest.raises(ConfigError) as exc:
        load(data)
    assert message in str(exc.value)


def test_minimal_mapping_round_trips():
    cfg = ControllerConfig(c=0.3, init="zero", segments=SegmentConfig(omega=0.3))
    small = cfg.to_mapping(minimal=True)
    assert small == {"c": 0.3, "init": "zero", "segments": {"omega": 0.3}}
    assert ControllerConfig.from_mapping(small) == cfg
    assert ControllerConfig().to_mapping(minimal=True) == {}


# -- built directly in code: refused like a file (issue 13, item 9) ------------------
def _number_fields(cls):
    """(name, default) of every field whose default is a number or a tuple of numbers."""
    out = []
    for f in dataclasses.fields(cls):
        d = f.default
        if isinstance(d, float) or (isinstance(d, tuple) and d and isinstance(d[0], float)):
            out.append((f.name, d))
    return out


NUMBER_FIELDS = [
    (cls, name, default)
    for cls in (ControllerConfig, BasisConfig, SegmentConfig)
    for name, default in _number_fields(cls)
]


def test_every_float_setting_is_covered():
    names = {(c.__name__, n) for c, n, _ in NUMBER_FIELDS}
    assert {("ControllerConfig", "gain"), ("ControllerConfig", "Lambda")} <= names
    assert {("ControllerConfig", "gamma"), ("ControllerConfig", "mu")} <= names
    assert {("BasisConfig", "scale"), ("SegmentConfig", "omega")} <= names


@given(
    case=st.sampled_from(NUMBER_FIELDS),
    bad=st.sampled_from([math.nan, math.inf, -math.inf]),
    where=st.integers(0, 3),
    extra=st.integers(0, 3),
)
@settings(max_examples=200, deadline=None)
def test_any_non_finite_value_of_any_float_field_is_refused(case, bad, where, extra):
    cls, name, default = case
    if isinstance(default, tuple):  # a list of values, one of them bad
        values = [default[0]] * (extra + 1)
        values[where % len(values)] = bad
        value = tuple(values)
    else:
        value = bad
    with pytest.raises(ConfigError) as exc:
        cls(**{name: value})
    assert exc.value.key == name and "finite" in exc.value.expected


@pytest.mark.parametrize(
    "kwargs",
    [
        {"gain": (math.nan,)},
        {"gamma": math.inf},
        {"mu": math.inf},
        {"Lambda": (math.inf,)},
        {"Lambda": (10.0, math.nan)},
        {"gamma": 10**400},
        {"c": "0.5"},
    ],
)
def test_controller_config_built_directly_refuses_what_a_file_would(kwargs):
    with pytest.raises(ConfigError):
        ControllerConfig(**kwargs)
    key, value = next(iter(kwargs.items()))
    data = {key: list(value) if isinstance(value, tuple) else value}
    with pytest.raises(ConfigError):  # the file path refuses the same value
        load(data)


def test_finite_values_are_kept_as_written():
    cfg = ControllerConfig(gamma=2, gain=(0.1, 0.2), Lambda=(5.0,), mu=1e300)
    assert cfg.gamma == 2 and cfg.gain == (0.1, 0.2) and cfg.mu == 1e300


@pytest.mark.parametrize("value", [1.0, 0.25, True, "on"])
def test_a_removed_setting_is_refused_naming_it_and_why(value):
    """``blend`` was removed (issue 31): a file that turns it on gets one line naming the
    key, the value and why, not a run without it."""
    with pytest.raises(ConfigError) as exc:
        ControllerConfig.from_mapping({"blend": value}, source="task.toml")
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith("task.toml: controller.blend = ")
    assert "removed in issue 31" in msg and "fixed no case of the suite" in msg


def test_a_removed_setting_at_its_off_value_loads_as_the_config_it_ran_with():
    """Run folders written before the removal store ``blend = 0.0``: that is what runs now."""
    stored = {**ControllerConfig().to_mapping(), "blend": 0.0}
    assert ControllerConfig.from_mapping(stored) == ControllerConfig()
    paper = {**ControllerConfig.paper().to_mapping(), "blend": 0, "scheme": "paper"}
    assert ControllerConfig.from_mapping(paper) == ControllerConfig.paper()
