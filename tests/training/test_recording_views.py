"""A real run's recording, read back: the heat maps hold every trial, every view has data.

One short `itnn train` run of the two-link arm (12 trials, 4 of them logged
in full), read with :class:`rerun.chunk.RrdReader`. The heat-map rows are
decoded back to log10 |e| and compared with the run's own figures; the
default blueprint's views are matched against the recording's entities,
per timeline.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from itnn_mujoco.cli import main
from itnn_mujoco.training.checkpoint import load_checkpoint
from itnn_mujoco.training.recording import blueprint_views, default_blueprint
from itnn_mujoco.training.recording.colors import colormap

TRIALS = 12


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    runs = tmp_path_factory.mktemp("runs")
    argv = ["train", "two_link", "--iterations", str(TRIALS), "--record-every", "5"]
    assert main([*argv, "--name", "r", "--runs", str(runs), "--quiet"]) == 0
    return runs / "r"


@pytest.fixture(scope="module")
def chunks(run: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for chunk in RrdReader(run / "recording.rrd").store().stream():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def samples() -> int:
    """N + 1 of the two-link task's trajectory."""
    from itnn_mujoco.testbed.environment import make_environment
    from itnn_mujoco.testbed.task import load_task

    return make_environment(load_task("two_link")).trajectory.N + 1


def records(run: Path) -> list[dict]:
    _, meta = load_checkpoint(run / "checkpoint.npz")
    return meta["result"]["records"]


def decode(pixels: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """RGBA pixels (w, 4) of a heat-map row → log10 |e| (NaN where transparent)."""
    s = np.linspace(0.0, 1.0, 2049)
    lut = colormap(s).astype(float)  # the published colour scale
    d = ((pixels[:, None, :3].astype(float) - lut[None]) ** 2).sum(-1)
    values = lo + s[d.argmin(1)] * (hi - lo)
    return np.where(pixels[:, 3] > 0, values, np.nan)


def test_heatmap_rows_hold_every_trial_and_its_error(run, chunks) -> None:
    recs = records(run)
    assert len(recs) == TRIALS
    lo, hi = math.log10(0.005) - 2.0, math.log10(0.2)  # two_link's Ω_D and Ω
    n_samples = samples()
    for rec in recs:
        i = rec["iteration"]
        for name in ("error", "joints", "saturation"):
            assert f"/heatmap/{name}/trial{i}" in chunks, (name, i)
        (chunk,) = chunks[f"/heatmap/error/trial{i}"]
        batch = chunk.to_record_batch()
        assert batch.column("iteration").to_pylist() == [i]
        fmt = batch.column("Image:format")[0][0].as_py()
        w, h = fmt["width"], fmt["height"]
        pixels = np.asarray(batch.column("Image:buffer")[0][0].as_py(), np.uint8).reshape(h, w, 4)
        row = decode(pixels[0], lo, hi)
        # the samples the trial reached are drawn, the others transparent
        reached = rec["reached"]
        bin_ = math.ceil(n_samples / w)
        assert np.count_nonzero(~np.isnan(row)) == math.ceil((reached + 1) / bin_)
        # the brightest column is the trial's max joint error (to the colour scale's step)
        want = min(max(math.log10(rec["max_joint_error"]), lo), hi)
        assert np.nanmax(row) == pytest.approx(want, abs=0.03), i  # 1 % of the scale


def _matches(path: str, origin: str, contents: list[str] | None) -> bool:
    """Whether a view with ``origin`` and ``contents`` (query expressions) shows ``path``."""
    rules = contents or ["+ $origin/**"]
    shown = False
    for rule in rules:
        sign, expr = rule.split(" ", 1)
        expr = "/" + expr.replace("$origin", origin).strip("/")
        if expr.endswith("/**"):
            hit = path == expr[:-3] or path.startswith(expr[:-2])
        else:
            hit = path == expr
        if hit:
            shown = sign == "+"
    return shown


def test_every_view_has_data_on_step_and_on_iteration(chunks) -> None:
    timelines: dict[str, dict[str, int]] = {}  # entity → timeline → rows
    for path, cs in chunks.items():
        for c in cs:
            if not c.is_static:
                for t in c.timeline_names:
                    timelines.setdefault(path, {}).setdefault(t, 0)
                    timelines[path][t] += c.num_rows
    bp = default_blueprint(["shoulder", "elbow"])
    views = blueprint_views(bp)
    assert len(views) >= 20
    for view in views:
        origin = "/" + str(view.origin).strip("/")
        contents = view.contents if isinstance(view.contents, list) else None
        shown = {p: t for p, t in timelines.items() if _matches(p, origin, contents)}
        for timeline in ("step", "iteration"):
            assert any(timeline in t for t in shown.values()), (view.name, timeline)
        if type(view).__name__ in ("TextLogView", "Spatial3DView"):
            continue  # events are sparse; the arm moves in the logged trials only
        # on `iteration` the view holds a figure of every trial, not only the logged ones
        per_iteration = sum(t.get("iteration", 0) for t in shown.values())
        assert per_iteration >= TRIALS, (view.name, per_iteration)


def test_trial_views_carry_per_iteration_figures_of_every_trial(run, chunks) -> None:
    recs = records(run)
    logged = sorted(int(m[1]) for p in chunks if (m := re.match(r"^/trial/q/shoulder/it(\d+)$", p)))
    assert logged == [0, 5, 10, 11]  # first, every 5th, last
    for path in (
        "/trial/torque/shoulder/per_iteration",  # peak requested, peak applied, τ_max
        "/trial/learning/dW/per_iteration",  # ‖ΔŴ‖
        "/trial/learning/trF/per_iteration",  # mean tr F
        "/trial/modification/p/per_iteration",  # instants modified
        "/trial/error/elbow/per_iteration",  # max |e_j|
    ):
        temporal = [c for c in chunks[path] if not c.is_static]
        its = [i for c in temporal for i in c.to_record_batch().column("iteration").to_pylist()]
        assert sorted(its) == list(range(TRIALS)), path
        assert not any("step" in c.timeline_names for c in temporal)  # no pile-up on `step`
    # the per-iteration instants modified are the run's own figure
    got = {}
    for c in chunks["/trial/modification/p/per_iteration"]:
        if c.is_static:
            continue
        b = c.to_record_batch()
        its, vals = b.column("iteration").to_pylist(), b.column("Scalars:scalars").to_pylist()
        got.update(zip(its, vals, strict=True))
    assert [got[i][0] for i in range(TRIALS)] == [float(r["modified"]) for r in recs]
    # the error panel: q_d − q of each logged trial, one row per sample
    assert len(chunks["/trial/error/shoulder/it5"]) >= 1
