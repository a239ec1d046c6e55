"""Validated settings: messages name the file, the key, the value and what was expected."""

import pytest

from itnn_mujoco.core.config import ControllerConfig, SegmentConfig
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


def test_paper_scheme_has_no_departures():
    assert ControllerConfig.paper().departures == ()
    cfg = load({"scheme": "paper", "c": 0.3})
    assert cfg.departures == () and cfg.c == 0.3
    assert set(ControllerConfig.paper(init="neighbour", window=2).departures) == {"init", "window"}
    assert set(ControllerConfig().departures) == {
        "init",
        "window",
        "position_learning",
        "position_leakage",
        "floor",
        "segments.reset_allowance",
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


def test_for_scheme_keeps_the_open_values_and_drops_departures():
    cfg = ControllerConfig(c=0.3, gamma=2.0, init="neighbour", position_learning=0.7)
    paper = cfg.for_scheme("paper")
    assert paper.departures == () and paper.c == 0.3 and paper.gamma == 2.0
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
