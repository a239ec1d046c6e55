"""The layout a user sees on opening a recording (the default blueprint).

Left: the arm in 3D above the heat maps (log10 |e(k, i)| of every trial,
joints combined and per joint, and torque saturation). Right: the trial
views (q with the reference, the error q_d − q, torques; a tab each) above
the error-decay curves and the modification and learning panels. Every
time-series view has data on both timelines: per step on ``step`` (the
default), per iteration on ``iteration``.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from typing import Any

import rerun.blueprint as rrb

from itnn_mujoco.training.recording.scene import entity_part

__all__ = ["DEFAULT_LOG_VIEWS", "DEFAULT_METRIC_VIEWS", "blueprint_views", "default_blueprint"]

DEFAULT_METRIC_VIEWS: Mapping[str, tuple[str, ...]] = {
    "Joint error [rad]": ("rms_joint_error", "max_joint_error"),
    "Task error [m]": ("tool_error", "box_error"),
    "Training [instants]": (
        "horizon",
        "reached",
        "instants_updated",
        "instants_modified",
        "saturated",
    ),
}
"""Default grouping of the per-iteration metrics into error-decay views.

Every metric also shows in the "All metrics" tab.
"""

DEFAULT_LOG_VIEWS: tuple[str, ...] = ("Joint error [rad]", "Task error [m]")
"""Metric views drawn as log10 (Rerun 0.41 plots have no log axis): their
metrics are logged a second time, as ``metrics/log10/<name>``."""


def default_blueprint(
    joint_names: Sequence[str],
    metric_views: Mapping[str, Sequence[str]] = DEFAULT_METRIC_VIEWS,
    *,
    log_views: Collection[str] = DEFAULT_LOG_VIEWS,
    eye: rrb.EyeControls3D | None = None,
    active_joint_tab: int = 0,
    active_heatmap_tab: int = 0,
) -> rrb.Blueprint:
    """The layout a user sees on opening the recording (see the module's docstring).

    ``metric_views`` groups the per-iteration metrics into error-decay tabs
    (those in ``log_views`` as log10), followed by all metrics and the
    events. ``eye`` places the 3D camera (see :func:`~.scene.eye_for`);
    ``active_joint_tab`` 0, 1, 2 shows q, the error or the torques;
    ``active_heatmap_tab`` 0, 1, 2 the error heat map, per joint, or saturation.
    The time panel selects ``step``.
    """
    independent = rrb.TimeAxis(link=rrb.components.LinkAxis.Independent)
    legend = rrb.PlotLegend(rrb.Corner2D.RightTop, visible=True)
    metric_tabs: list[Any] = []
    for k, (title, names) in enumerate(metric_views.items()):
        log = title in log_views
        folder = "metrics/log10" if log else "metrics"
        metric_tabs.append(
            rrb.TimeSeriesView(
                name=f"log10 {title} vs iteration" if log else f"{title} vs iteration",
                origin="metrics",
                contents=[f"+ {folder}/{entity_part(m, m)}" for m in names]
                + (["+ metrics/markers/**"] if k == 0 else []),
                axis_x=independent,
                plot_legend=legend,
            )
        )
    metric_tabs.append(
        rrb.TimeSeriesView(
            name="All metrics vs iteration",
            origin="metrics",
            contents=["+ metrics/**", "- metrics/log10/**", "- metrics/markers/**"],
            axis_x=independent,
        )
    )
    metric_tabs.append(rrb.TextLogView(name="Events", origin="events"))

    def joint_grid(kind: str, title: str) -> rrb.Grid:
        views = [
            rrb.TimeSeriesView(
                name=f"{title} {name}",
                origin=f"trial/{kind}/{entity_part(name, f'j{j}')}",
                plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop, visible=j == 0),
            )
            for j, name in enumerate(joint_names)
        ]
        cols = max(1, math.ceil(math.sqrt(len(views)) * 1.2))
        return rrb.Grid(*views, grid_columns=min(cols, 3), name=title)

    mod = "trial/modification"
    panels = rrb.Tabs(
        rrb.Horizontal(
            rrb.TimeSeriesView(
                name="σ_min vs threshold T",
                origin=mod,
                contents=["+ $origin/sigma_min/**", "+ $origin/threshold"],
                plot_legend=legend,
            ),
            rrb.TimeSeriesView(
                name="Theorem-1 bound (red) vs |det| (blue)",
                origin=mod,
                contents=["+ $origin/bound/**", "+ $origin/absdet/**"],
                plot_legend=legend,
            ),
            rrb.TimeSeriesView(name="p", origin=f"{mod}/p", plot_legend=legend),
            column_shares=[2, 2, 1],
            name="Modification",
        ),
        rrb.Horizontal(
            rrb.TimeSeriesView(
                name="update size ‖ΔŴ(k)‖", origin="trial/learning/dW", plot_legend=legend
            ),
            rrb.TimeSeriesView(name="tr F(k)", origin="trial/learning/trF", plot_legend=legend),
            name="Learning",
        ),
        rrb.Tabs(*metric_tabs, active_tab=0, name="Error decay"),
        active_tab=2,
    )
    heatmaps = rrb.Tabs(
        rrb.Spatial2DView(name="log10 |e(k, i)|, joints combined", origin="heatmap/error"),
        rrb.Spatial2DView(name="log10 |e_j(k, i)| per joint", origin="heatmap/joints"),
        rrb.Spatial2DView(name="torque saturation (red)", origin="heatmap/saturation"),
        active_tab=active_heatmap_tab,
    )
    scene = rrb.Spatial3DView(
        name="Arm (latest logged trial)",
        origin="scene",
        background=rrb.Background(kind=rrb.BackgroundKind.GradientBright),
        eye_controls=eye,
    )
    layout = rrb.Horizontal(
        rrb.Vertical(scene, heatmaps, row_shares=[1, 1]),
        rrb.Vertical(
            rrb.Tabs(
                joint_grid("q", "q [rad]"),
                joint_grid("error", "e = q_d − q [rad]"),
                joint_grid("torque", "τ [N·m]"),
                active_tab=active_joint_tab,
            ),
            panels,
            row_shares=[3, 2],
        ),
        column_shares=[4, 5],
    )
    return rrb.Blueprint(
        layout,
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(timeline="step", state="collapsed"),
        auto_layout=False,
        auto_views=False,
    )


def blueprint_views(blueprint: rrb.Blueprint) -> list[Any]:
    """Every view of ``blueprint`` (depth first): what a test checks for data."""
    out: list[Any] = []

    def walk(node: Any) -> None:
        if hasattr(node, "origin"):
            out.append(node)
        for child in getattr(node, "contents", None) or ():
            if not isinstance(child, str):
                walk(child)

    walk(blueprint.root_container)
    return out
