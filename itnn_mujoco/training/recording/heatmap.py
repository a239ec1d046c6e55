"""Heat maps of a run: one image row per trial, instant × iteration.

The picture of iterative learning: log10 |e(k, i)| for every sample k and
every trial i, where segmented training's horizon, its splits and the
convergence show at once; and the same grid for torque saturation. Rerun 0.41
has no heat-map view, so each trial logs one RGBA image row per map
(``heatmap/<map>/trial<i>``), placed by a 2D transform at its iteration's
height, iteration 0 on top. A 2D view of ``heatmap/<map>`` then draws the
rows as one image; the rows carry the ``iteration`` timeline (scrubbing it
grows the map) and ``step`` = 0 (so the map shows, whole, on ``step``).

Columns bin ``bin`` samples each (the maximum of the bin, or "any" for
saturation), so a map is at most ~360 px wide whatever the trial length;
a row is ``row`` px tall so that the map of the planned run is about 1.6
times as wide as tall. Colours: viridis over a fixed log10 range (so that a
colour means the same error in every row), transparent past the samples the
trial reached. A dot per row marks the horizon (white), and the segmentation
events of that trial sit at their instant (split magenta, extend cyan,
converged green).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from itnn_mujoco.training.recording.colors import colormap

__all__ = [
    "EVENT_COLORS",
    "HeatMapLayout",
    "binned",
    "error_row",
    "heatmap_layout",
    "mask_row",
    "side_by_side",
]

EVENT_COLORS = {
    "horizon": (255, 255, 255),
    "split": (255, 60, 220),
    "extend": (60, 220, 255),
    "converged": (60, 255, 90),
}
_NOT_SATURATED = (70, 70, 80, 255)
_SATURATED = (255, 60, 50, 255)


class HeatMapLayout(NamedTuple):
    """Pixel geometry of the heat maps of one run."""

    samples: int  # samples per trial (N+1)
    bin: int  # samples per column, combined maps
    width: int  # columns, combined maps
    row: int  # pixel rows per iteration
    joint_bin: int  # samples per column, per-joint map
    joint_width: int  # columns of one joint's block
    gap: int  # transparent columns between joint blocks


def heatmap_layout(
    samples: int, iterations: int | None, joints: int, *, width: int = 360
) -> HeatMapLayout:
    """The layout for trials of ``samples`` samples over ``iterations`` planned trials.

    ``iterations`` None plans for 150 trials (the default run length).
    """
    samples = max(int(samples), 1)
    b = max(1, math.ceil(samples / width))
    w = math.ceil(samples / b)
    planned = iterations or 150
    row = max(2, round(w / (1.6 * planned)))  # a 1-px image would be squeezed to 2D
    jb = max(1, math.ceil(samples / max(width * 3 // max(joints, 1), 8)))
    return HeatMapLayout(samples, b, w, row, jb, math.ceil(samples / jb), max(2, w // 60))


def binned(values: np.ndarray, bin_: int, width: int, *, how: str = "max") -> np.ndarray:
    """``values`` (K,) reduced to ``width`` columns of ``bin_`` samples; NaN past the data.

    ``how`` is ``"max"`` (NaN-ignoring maximum) or ``"any"`` (values taken as
    booleans: 1.0 if any is true).
    """
    v = np.asarray(values, dtype=np.float64)[: bin_ * width]
    out = np.full(width, np.nan)
    full = len(v) // bin_
    if full:
        block = v[: full * bin_].reshape(full, bin_)
        out[:full] = block.max(axis=1) if how == "max" else np.any(block > 0, axis=1)
    if len(v) % bin_:
        rest = v[full * bin_ :]
        out[full] = rest.max() if how == "max" else float(np.any(rest > 0))
    return out


def error_row(log10_values: np.ndarray, lo: float, hi: float, rows: int) -> np.ndarray:
    """RGBA pixels (rows, width, 4) of log10 |e| per column on [lo, hi]; NaN transparent."""
    v = np.asarray(log10_values, dtype=np.float64)
    ok = ~np.isnan(v)  # −inf (no error at all) is the bottom of the scale
    s = np.clip((np.where(ok, v, lo) - lo) / (hi - lo), 0.0, 1.0)
    rgba = np.zeros((len(v), 4), dtype=np.uint8)
    rgba[:, :3] = colormap(s)
    rgba[:, 3] = np.where(ok, 255, 0)
    return np.ascontiguousarray(np.broadcast_to(rgba, (rows, len(v), 4)))


def mask_row(values: np.ndarray, rows: int) -> np.ndarray:
    """RGBA pixels of a 0/1 row (saturated red, not saturated grey; NaN transparent)."""
    v = np.asarray(values, dtype=np.float64)
    rgba = np.zeros((len(v), 4), dtype=np.uint8)
    rgba[v == 0] = _NOT_SATURATED
    rgba[v > 0] = _SATURATED
    return np.ascontiguousarray(np.broadcast_to(rgba, (rows, len(v), 4)))


def side_by_side(blocks: Sequence[np.ndarray], gap: int) -> np.ndarray:
    """Pixel blocks (rows, w, 4) next to each other with ``gap`` transparent columns."""
    rows = blocks[0].shape[0]
    space = np.zeros((rows, gap, 4), dtype=np.uint8)
    parts: list[np.ndarray] = []
    for j, b in enumerate(blocks):
        if j:
            parts.append(space)
        parts.append(b)
    return np.ascontiguousarray(np.concatenate(parts, axis=1))
