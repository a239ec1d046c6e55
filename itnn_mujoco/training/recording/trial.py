"""What a trial puts in the recording: its per-step traces, its heat-map rows, its scalars.

:class:`TrialViews` is the part of :class:`~.recorder.Recorder` that logs
trials (the recorder holds the stream, the files and the queue). Three calls:

- :meth:`TrialViews.log_trial`: one trial in full on ``step``
  (joints, error, torques, modification, learning, 3D poses and paths);
- :meth:`TrialViews.log_heatmap_row`: every trial's row of the heat maps
  (see :mod:`.heatmap`);
- :meth:`TrialViews.log_trial_scalars`: every trial's per-iteration scalars
  of the trial views (``iteration`` timeline only), so that each view shows
  something when the time panel selects ``iteration``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import rerun as rr

from itnn_mujoco.errors import RecordingError
from itnn_mujoco.training.recording.colors import colormap, iteration_color
from itnn_mujoco.training.recording.columns import (
    Columns,
    components,
    line_strip,
    send,
    series_style,
)
from itnn_mujoco.training.recording.heatmap import (
    EVENT_COLORS,
    HeatMapLayout,
    binned,
    error_row,
    heatmap_layout,
    mask_row,
    side_by_side,
)
from itnn_mujoco.training.recording.scene import xyzw

__all__ = ["REFERENCE_STYLE", "TrialViews", "check_array"]

REFERENCE_STYLE = ((255, 170, 40, 110), 5.0)
"""Colour (RGBA) and width of q_d(k): a wide translucent orange band under
the traces, seen around the latest iteration even where it tracks exactly."""


def check_array(name: str, value: Any, shape: tuple[int | None, ...], where: str) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None = any), or RecordingError."""
    arr = np.asarray(value, dtype=np.float64)
    ok = arr.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, arr.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("·" if s is None else str(s) for s in shape) + ")"
        raise RecordingError(f"{where}: {name} has shape {arr.shape}: expected {want}")
    return arr


class TrialViews:
    """Trial logging of :class:`~.recorder.Recorder` (which sets these attributes)."""

    _rec: rr.RecordingStream
    _styled: set[str]
    _styling: list[str]  # paths styled in the batch being built
    _target_logged: np.ndarray | None
    _bodies: list[str]
    _moving: np.ndarray
    _desired_steps: int
    _limit_steps: int
    _threshold_steps: int
    _tool_des_logged: bool
    _heatmap: HeatMapLayout | None
    joint_names: tuple[str, ...]
    joint_parts: tuple[str, ...]
    tau: float
    iterations: int | None
    heatmap_range: tuple[float, float]

    def _check_open(self) -> None:  # pragma: no cover - the recorder's
        raise NotImplementedError

    def commit(self) -> None:  # pragma: no cover - the recorder's
        raise NotImplementedError

    def _queue_series(self, i: int, values: Mapping[str, Sequence[tuple[str, float]]]) -> None:
        raise NotImplementedError  # pragma: no cover - the recorder's

    def _style(
        self, styles: Columns, path: str, name: str | list[str], rgb: Any, width: float
    ) -> None:
        """Queue ``path``'s legend name, colour and width in ``styles`` (once per path)."""
        if path not in self._styled and path not in self._styling:
            key = (str(name), str(rgb), width)
            cache = self.__dict__.setdefault("_style_cache", {})
            if key not in cache:  # converted once for the joints' views of an iteration
                if len(cache) > 64:
                    cache.clear()
                cache[key] = series_style(name, rgb if isinstance(name, list) else [rgb], width)
            styles.components(path, cache[key])
            self._styling.append(path)

    def _send(self, *batches: Columns) -> None:
        """Send the batches in one call, then note the styled paths."""
        send(self._rec, *batches)
        self._styled.update(self._styling)
        self._styling.clear()

    # ------------------------------------------------------------------ full trials

    def log_trial(
        self,
        i: int,
        t: np.ndarray | None,
        q_des: np.ndarray,
        q: np.ndarray,
        torque: np.ndarray,
        *,
        torque_limit: np.ndarray | None = None,
        body_xpos: np.ndarray | None = None,
        body_xquat: np.ndarray | None = None,
        tool_pos: np.ndarray | None = None,
        tool_des: np.ndarray | None = None,
        box_pos: np.ndarray | None = None,
        target_pos: np.ndarray | None = None,
        sigma_min: np.ndarray | None = None,
        threshold: float | None = None,
        bound: np.ndarray | None = None,
        absdet: np.ndarray | None = None,
        p: np.ndarray | None = None,
        dW: np.ndarray | None = None,
        trace_F: np.ndarray | None = None,
        commit: bool = True,
    ) -> None:
        """Record trial ``i`` in full, on the ``step`` timeline.

        Args:
            i: The iteration.
            t: Times of the K instants [s], shape (K,); None gives k·τ.
            q_des: Desired joint positions [rad], shape (K, n); logged once per
                instant (the reference does not change between iterations).
            q: Joint positions [rad], shape (K, n). The error q_d − q goes to
                ``trial/error/<joint>/it<i>``.
            torque: Applied joint torques [N·m], shape (K, n).
            torque_limit: Torque limits τ_max [N·m], shape (n,), drawn as ±τ_max.
            body_xpos: Body positions [m], shape (K, nbody, 3) (MjData.xpos per step).
            body_xquat: Body orientations (w, x, y, z), shape (K, nbody, 4).
            tool_pos, tool_des: Actual and desired tool positions [m], (K, 3).
            box_pos: Box positions [m], (K, 3).
            target_pos: Place target [m], (3,).
            sigma_min: Smallest singular value of the coupling estimate, (K,).
            threshold: The modification threshold T.
            bound: The Theorem-1 bound, (K,).
            absdet: |det| of the coupling estimate, (K,).
            p: The modification's p per instant, (K,).
            dW: The update's size ‖ΔŴ(k)‖_F per instant, (K,).
            trace_F: tr F(k) after the update, (K,).
            commit: Commit the recording (publish ``recording.rrd``) when sent.
                False leaves it to the caller's next :meth:`commit` (the
                runner logs the trial's other rows first, while Rerun's
                writer thread encodes these).

        Everything goes out in a few :class:`~.columns.Columns` batches (styles,
        per-step series, limits, poses, paths), in one call.

        Raises:
            RecordingError: an array has the wrong shape, or the recorder is closed.
        """
        self._check_open()
        where = f"log_trial(iteration {i})"
        n = len(self.joint_names)
        q = check_array("q", q, (None, n), where)
        K = q.shape[0]
        q_des = check_array("q_des", q_des, (K, n), where)
        torque = check_array("torque", torque, (K, n), where)
        steps = np.arange(K, dtype=np.int64)
        if t is not None:  # checked, not logged: `step` is k, and t = k·τ tells nothing more
            check_array("t", t, (K,), where)
        it = f"it{int(i)}"
        label = f"iteration {int(i)}"
        color = iteration_color(int(i), self.iterations)
        blue = iteration_color(int(i), self.iterations, "blue")
        ref_rgba, ref_width = REFERENCE_STYLE
        styles = Columns()  # static: legend names, colours, widths of the new entities
        series = Columns({"step": steps})
        # one contiguous row per joint: (n, K)
        qT, qdT, tauT = (np.ascontiguousarray(a.T) for a in (q, q_des, torque))
        errT = qdT - qT
        reference = None
        if K > self._desired_steps:
            k0 = self._desired_steps
            reference = Columns({"step": steps[k0:]})
        for j, part in enumerate(self.joint_parts):
            base = f"trial/q/{part}"
            if reference is not None:
                self._style(styles, f"{base}/reference", "q_d (reference)", ref_rgba, ref_width)
                reference.scalars(f"{base}/reference", qdT[j, k0:])
            for path, values in (
                (f"{base}/{it}", qT[j]),
                (f"trial/error/{part}/{it}", errT[j]),
                (f"trial/torque/{part}/{it}", tauT[j]),
            ):
                self._style(styles, path, label, color, 1.5)
                series.scalars(path, values)

        ends = Columns({"step": np.asarray([0, K - 1], dtype=np.int64)})
        new_limits = torque_limit is not None and K > self._limit_steps
        if new_limits:
            lim = check_array("torque_limit", torque_limit, (n,), where)
            for j, part in enumerate(self.joint_parts):
                path = f"trial/torque/{part}/limit"
                self._style(styles, path, ["+τ_max", "−τ_max"], [(255, 90, 90)] * 2, 1.5)
                ends.scalars(path, np.asarray([[lim[j], -lim[j]]] * 2))

        mod = "trial/modification"
        red = iteration_color(int(i), self.iterations, "red")
        green = iteration_color(int(i), self.iterations, "green")
        for path, name, arr, rgb in (
            (f"{mod}/sigma_min", "σ_min", sigma_min, blue),
            (f"{mod}/bound", "bound", bound, red),
            (f"{mod}/absdet", "|det|", absdet, blue),
            (f"{mod}/p", "p", p, green),
            ("trial/learning/dW", "‖ΔŴ(k)‖", dW, color),
            ("trial/learning/trF", "tr F(k)", trace_F, color),
        ):
            if arr is None:
                continue
            values = check_array(path.rsplit("/", 1)[-1], arr, (K,), where)
            self._style(styles, f"{path}/{it}", f"{name} {label}", rgb, 1.5)
            series.scalars(f"{path}/{it}", values)
        new_threshold = threshold is not None and K > self._threshold_steps
        if new_threshold:
            self._style(styles, f"{mod}/threshold", "threshold T", (255, 90, 90), 2.0)
            ends.scalars(f"{mod}/threshold", np.full(2, float(threshold)))

        poses = self._trial_poses(int(i), K, where, body_xpos, body_xquat)
        paths = self._trial_paths(int(i), K, where, tool_pos, tool_des, box_pos, target_pos, blue)
        first = [styles] if reference is None else [styles, reference]
        self._send(*first, series, ends, *poses, *paths)
        self._desired_steps = max(self._desired_steps, K)
        if new_limits:
            self._limit_steps = K
        if new_threshold:
            self._threshold_steps = K
        if commit:
            self.commit()

    def _trial_poses(
        self,
        i: int,
        K: int,
        where: str,
        body_xpos: np.ndarray | None,
        body_xquat: np.ndarray | None,
    ) -> list[Columns]:
        """The moving bodies' poses at every step (the 3D scene), one batch."""
        if body_xpos is None and body_xquat is None:
            return []
        if not self._bodies:
            raise RecordingError(
                f"{where}: body poses given before the scene: expected log_scene_static first"
            )
        nbody = len(self._bodies)
        xpos = check_array("body_xpos", body_xpos, (K, nbody, 3), where).astype(np.float32)
        xquat = xyzw(check_array("body_xquat", body_xquat, (K, nbody, 4), where))
        # on `iteration` the latest pose is the trial's last; resume drops by it too
        batch = Columns(
            {"step": np.arange(K, dtype=np.int64), "iteration": np.full(K, i, dtype=np.int64)}
        )
        moving = self._moving
        pos = np.ascontiguousarray(xpos[:, moving].transpose(1, 0, 2))  # (bodies, K, 3)
        rot = np.ascontiguousarray(xquat[:, moving].transpose(1, 0, 2))  # (bodies, K, 4)
        for k, b in enumerate(moving):
            batch.transforms(self._bodies[b], pos[k], rot[k])
        return [batch]

    def _trial_paths(
        self,
        i: int,
        K: int,
        where: str,
        tool_pos: np.ndarray | None,
        tool_des: np.ndarray | None,
        box_pos: np.ndarray | None,
        target_pos: np.ndarray | None,
        color: tuple[int, int, int],
    ) -> list[Columns]:
        """The tool's and the box's paths (at step 0 of the trial); the desired tool
        path and the target, static, the first time they are given."""
        at_start = Columns({"step": [0], "iteration": [i]})
        for name, arr, rgb in (("tool", tool_pos, color), ("box", box_pos, (255, 150, 40))):
            if arr is None:
                continue
            pts = check_array(f"{name}_pos", arr, (K, 3), where).astype(np.float32)
            at_start.components(f"scene/paths/{name}", line_strip(pts, rgb, 0.003))
        static = Columns()
        if tool_des is not None and not self._tool_des_logged:
            pts = check_array("tool_des", tool_des, (K, 3), where).astype(np.float32)
            static.archetypes(
                "scene/paths/tool_desired",
                rr.LineStrips3D([pts], colors=[(255, 255, 255)], radii=[0.002]),
            )
            self._tool_des_logged = True
        if target_pos is not None:
            tgt = check_array("target_pos", target_pos, (3,), where).astype(np.float32)
            if self._target_logged is None or not np.array_equal(self._target_logged, tgt):
                static.archetypes(  # static: once, again only if it moves
                    "scene/markers/target",
                    rr.Points3D([tgt], colors=[(40, 200, 80)], radii=[0.015], labels=["target"]),
                )
                self._target_logged = tgt
        return [at_start, static]

    # ------------------------------------------------------------------ every trial

    def log_trial_scalars(self, i: int, scalars: Mapping[str, Sequence[tuple[str, float]]]) -> None:
        """Per-iteration scalars of the trial views: entity path → ((legend name, value), …).

        E.g. ``{"trial/torque/joint_1/per_iteration": [("peak requested", 41.0),
        ("τ_max", 30.5)]}``: one entity per view, one line per pair, the same
        lines every iteration (NaN for a figure a trial has not).
        Sent on the ``iteration`` timeline only, with the next commit.
        """
        self._check_open()
        self._queue_series(int(i), scalars)

    def log_heatmap_row(
        self,
        i: int,
        error: np.ndarray,
        *,
        joint_error: np.ndarray | None = None,
        saturated: np.ndarray | None = None,
        horizon: int | None = None,
        events: Sequence[tuple[str, int]] = (),
    ) -> None:
        """Trial ``i``'s rows of the heat maps (any trial, not only the logged ones).

        Args:
            i: The iteration.
            error: |e(k, i)| per sample [rad], (K+1,): the joints combined
                (the maximum over the joints, the segmentation's measure).
            joint_error: |e_j(k, i)| per sample and joint [rad], (K+1, n).
            saturated: per step, whether a torque limit clipped the control, (K,).
            horizon: The trial's horizon (a white dot on the row).
            events: (kind, instant) of the trial's segmentation events, drawn as dots.

        Raises:
            RecordingError: an array has the wrong shape, or the recorder is closed.
        """
        self._check_open()
        where = f"log_heatmap_row(iteration {i})"
        err = check_array("error", error, (None,), where)
        if self._heatmap is None:
            self._heatmap = heatmap_layout(len(err), self.iterations, len(self.joint_names))
            self._log_heatmap_axes()
        lay = self._heatmap
        lo, hi = self.heatmap_range
        y = float(int(i) * lay.row)
        marks = [("horizon", int(horizon))] if horizon is not None else []
        marks += [(str(kind), int(at)) for kind, at in events]
        rows = {"error": error_row(_log10(binned(err, lay.bin, lay.width)), lo, hi, lay.row)}
        if joint_error is not None:
            je = check_array("joint_error", joint_error, (len(err), len(self.joint_names)), where)
            blocks = [
                error_row(_log10(binned(je[:, j], lay.joint_bin, lay.joint_width)), lo, hi, lay.row)
                for j in range(je.shape[1])
            ]
            rows["joints"] = side_by_side(blocks, lay.gap)
        if saturated is not None:
            sat = check_array("saturated", saturated, (None,), where)
            rows["saturation"] = mask_row(binned(sat, lay.bin, lay.width, how="any"), lay.row)
        # the rows' entities (an image, its place, the event dots) in one batch, one send
        batch = Columns({"iteration": [int(i)], "step": [0]})
        for name, pixels in rows.items():
            archetypes: list[Any] = [
                rr.Image(pixels, color_model="RGBA"),
                rr.Transform3D(translation=[0.0, y, 0.0]),
            ]
            if marks and name != "joints":
                archetypes.append(
                    rr.Points2D(
                        [((at + 0.5) / lay.bin, lay.row / 2) for _, at in marks],
                        colors=[EVENT_COLORS.get(k, (255, 255, 255)) for k, _ in marks],
                        radii=rr.components.Radius.ui_points(2.0),
                        draw_order=20.0,
                    )
                )
            batch.components(f"heatmap/{name}/trial{int(i)}", components(*archetypes))
        send(self._rec, batch)

    def _log_heatmap_axes(self) -> None:
        """Static labels of the heat maps: instants along the top, joints, the colour scale."""
        lay, rec = self._heatmap, self._rec
        assert lay is not None
        lo, hi = self.heatmap_range
        N = lay.samples - 1
        ticks = sorted({0, N // 4, N // 2, 3 * N // 4, N})
        top = -2.0 * lay.row - 4
        for name, b in (("error", lay.bin), ("saturation", lay.bin)):
            rec.log(
                f"heatmap/{name}/axis",
                rr.Points2D(
                    [(k / b, top) for k in ticks],
                    labels=[f"k={k}" for k in ticks],
                    colors=[(200, 200, 200)] * len(ticks),
                    radii=rr.components.Radius.ui_points(1.0),
                ),
                static=True,
            )
        span = lay.joint_width + lay.gap
        rec.log(
            "heatmap/joints/axis",
            rr.Points2D(
                [(j * span + lay.joint_width / 2, top) for j in range(len(self.joint_names))],
                labels=list(self.joint_names),
                colors=[(200, 200, 200)] * len(self.joint_names),
                radii=rr.components.Radius.ui_points(1.0),
            ),
            static=True,
        )
        # the colour scale, above the maps: 10^lo … 10^hi rad
        scale = colormap(np.linspace(0.0, 1.0, lay.width))[None].repeat(max(lay.row, 3), 0)
        y = -6.0 * lay.row - 12
        for name in ("error", "joints"):
            rec.log(
                f"heatmap/{name}/scale",
                rr.Image(np.ascontiguousarray(scale), color_model="RGB"),
                rr.Transform3D(translation=[0.0, y, 0.0]),
                rr.Points2D(
                    [(0.0, -2.0), (lay.width, -2.0)],
                    labels=[f"|e| = 10^{lo:.1f} rad", f"10^{hi:.1f} rad"],
                    colors=[(200, 200, 200)] * 2,
                    radii=rr.components.Radius.ui_points(1.0),
                ),
                static=True,
            )


def _log10(values: np.ndarray) -> np.ndarray:
    """log10 of |values|, NaN kept; 0 gives −inf (the bottom of the colour scale)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log10(np.abs(values))
