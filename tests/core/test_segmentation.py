"""The segmented-training state machine."""

import pytest

from itnn_mujoco.core.config import SegmentConfig
from itnn_mujoco.core.segmentation import Segmenter

CFG = SegmentConfig(omega=0.2, omega_d=0.01)


def test_starts_with_the_full_horizon():
    assert Segmenter(100, CFG).horizon == 100


def test_split_shrinks_then_extension_to_the_end():
    s = Segmenter(100, CFG)
    assert s.exits(0.25) and not s.exits(0.2)
    ev = s.end_trial(0, reached=40, max_error=0.25)
    assert [e.kind for e in ev] == ["split"] and ev[0].at == 40 and s.horizon == 40
    assert s.end_trial(1, reached=40, max_error=0.05) == [] and s.horizon == 40
    ev = s.end_trial(2, reached=25, max_error=0.3)  # a second exit inside the segment
    assert ev[0].kind == "split" and s.horizon == 25
    ev = s.end_trial(3, reached=25, max_error=0.005)
    assert [e.kind for e in ev] == ["extend"] and ev[0].at == 25 and s.horizon == 100
    ev = s.end_trial(4, reached=100, max_error=0.004)
    assert [e.kind for e in ev] == ["converged"] and s.horizon == 100


def test_extend_to_next_split_point():
    s = Segmenter(100, SegmentConfig(omega=0.2, omega_d=0.01, extend="next"))
    s.end_trial(0, reached=60, max_error=0.3)
    s.end_trial(1, reached=30, max_error=0.3)
    assert s.horizon == 30
    s.end_trial(2, reached=30, max_error=0.001)
    assert s.horizon == 60
    s.end_trial(3, reached=60, max_error=0.001)
    assert s.horizon == 100


def test_disabled_never_stops():
    s = Segmenter(50, SegmentConfig(enabled=False))
    assert not s.exits(1e9)
    assert s.end_trial(0, reached=50, max_error=5.0) == [] and s.horizon == 50
    assert s.end_trial(1, reached=50, max_error=1e-4)[0].kind == "converged"


def test_nan_error_exits():
    assert Segmenter(10, CFG).exits(float("nan"))


def test_invalid_N():
    with pytest.raises(ValueError):
        Segmenter(0, CFG)


def test_events_describe_themselves():
    s = Segmenter(100, CFG)
    (ev,) = s.end_trial(7, reached=40, max_error=0.25)
    assert "trial 7" in ev.describe() and "40" in ev.describe()
