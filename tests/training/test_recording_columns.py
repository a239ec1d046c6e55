"""recording.columns: one record batch of many entities holds what per-entity calls hold.

The same data is written twice, once with Rerun's own per-entity calls
(``send_columns``, ``log``) and once through :class:`Columns`, and both files
are read back with :class:`rerun.chunk.RrdReader`: every entity, timeline
value, component, Rerun type and value must agree, row for row.
"""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from itnn_mujoco.errors import RecordingError
from itnn_mujoco.training.recording.columns import (
    Columns,
    components,
    line_strip,
    series_style,
)

K = 7


def _norm(v):
    if isinstance(v, float) and math.isnan(v):
        return "NaN"
    if isinstance(v, list):
        return tuple(_norm(x) for x in v)
    if isinstance(v, dict):
        return tuple(sorted((k, _norm(x)) for k, x in v.items()))
    return v


def rows(path: Path) -> Counter:
    """(entity, static, timeline values, ((component, Rerun type, archetype, value), …))."""
    out: Counter = Counter()
    for chunk in RrdReader(path).store().stream():
        if chunk.entity_path == "/__properties":
            continue  # the recording's start time
        batch = chunk.to_record_batch()
        index, comps = [], []
        for f in batch.schema:
            md = f.metadata or {}
            if md.get(b"rerun:kind") == b"index":
                index.append(f.name)
            elif md.get(b"rerun:kind") != b"control":
                comps.append((f.name, md.get(b"rerun:component_type"), md.get(b"rerun:archetype")))
        cols = {f.name: batch.column(f.name).to_pylist() for f in batch.schema}
        for r in range(batch.num_rows):
            key = (chunk.entity_path, chunk.is_static, tuple((n, cols[n][r]) for n in index))
            val = tuple(sorted((c, t, a, _norm(cols[c][r])) for c, t, a in comps))
            out[key, val] += 1
    return out


def write(path: Path, fill) -> None:
    rec = rr.RecordingStream("test_columns", recording_id="same")
    rec.save(str(path))
    rec.set_log_time_enabled(False)
    rec.set_log_tick_enabled(False)
    fill(rec)
    rec.disconnect()


def test_columns_hold_what_per_entity_calls_hold(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    one, many = rng.normal(size=K), rng.normal(size=(K, 3))
    one[2] = np.nan  # a NaN-padded step
    xpos = rng.normal(size=(K, 3)).astype(np.float32)
    quat = rng.normal(size=(K, 4)).astype(np.float32)
    steps, its = np.arange(K), np.full(K, 4)
    style = rr.SeriesLines(names=["a", "b", "c"], colors=[(1, 2, 3)] * 3, widths=1.5)
    image = rr.Image(rng.integers(0, 255, (2, 5, 4), dtype=np.uint8), color_model="RGBA")
    shift = rr.Transform3D(translation=[0.0, 3.0, 0.0])
    marks = rr.Points2D([(1.0, 2.0)], colors=[(9, 9, 9)], radii=rr.components.Radius.ui_points(2))

    def per_entity(rec: rr.RecordingStream) -> None:
        idx = [rr.TimeColumn("step", sequence=steps)]
        rec.send_columns("s/one", indexes=idx, columns=rr.Scalars.columns(scalars=one))
        rec.send_columns("s/many", indexes=idx, columns=rr.Scalars.columns(scalars=many))
        rec.send_columns(
            "body",
            indexes=[*idx, rr.TimeColumn("iteration", sequence=its)],
            columns=rr.Transform3D.columns(translation=xpos, quaternion=quat),
        )
        rec.log("s/many", style, static=True)
        rec.set_time("iteration", sequence=4)
        rec.set_time("step", sequence=0)
        rec.log("map/row4", image, shift, marks)

    def batched(rec: rr.RecordingStream) -> None:
        series = Columns({"step": steps})
        series.scalars("s/one", one)
        series.scalars("s/many", many)
        poses = Columns({"step": steps, "iteration": its})
        poses.transforms("body", xpos, quat)
        styles = Columns()
        styles.archetypes("s/many", style)
        row = Columns({"iteration": [4], "step": [0]})
        row.archetypes("map/row4", image, shift, marks)
        for batch in (series, poses, styles, row):
            batch.send(rec)

    write(tmp_path / "a.rrd", per_entity)
    write(tmp_path / "b.rrd", batched)
    a, b = rows(tmp_path / "a.rrd"), rows(tmp_path / "b.rrd")
    assert sum(a.values()) == 3 * K + 1 + 1
    assert a == b


@pytest.mark.parametrize(
    "names, colors, width",
    [("iteration 3", [(10, 200, 30)], 1.5), (["+τ_max", "−τ_max"], [(255, 90, 90, 110)] * 2, 2.0)],
)
def test_series_style_is_what_series_lines_converts_to(names, colors, width) -> None:
    want = components(rr.SeriesLines(names=names, colors=colors, widths=width))
    got = series_style(names, colors, width)
    assert {str(d): v for d, v in got} == {str(d): v for d, v in want}


def test_line_strip_is_what_line_strips_converts_to() -> None:
    pts = np.random.default_rng(1).normal(size=(11, 3)).astype(np.float32)
    want = components(rr.LineStrips3D([pts], colors=[(255, 150, 40)], radii=[0.003]))
    got = line_strip(pts, (255, 150, 40), 0.003)
    assert {str(d): v for d, v in got} == {str(d): v for d, v in want}


def test_columns_refuse_mismatched_rows() -> None:
    batch = Columns({"step": np.arange(K)})
    with pytest.raises(RecordingError, match=r"has 3 values: expected 7 rows"):
        batch.scalars("x", np.zeros(3))
    batch.scalars("x", np.zeros(K))
    with pytest.raises(RecordingError, match="added twice"):
        batch.scalars("x", np.zeros(K))
    with pytest.raises(RecordingError, match="one row"):
        batch.archetypes("y", rr.SeriesLines(names="y"))
    with pytest.raises(RecordingError, match="index lengths"):
        Columns({"step": [0, 1], "iteration": [0]})
