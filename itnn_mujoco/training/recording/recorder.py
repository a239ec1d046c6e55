"""The :class:`Recorder`: one Rerun recording per training run, crash-safe.

It holds the stream, the files (:mod:`.files`) and the queue of scalars
(:mod:`.metrics`); the trial logging is :class:`~.trial.TrialViews`, the layout
:func:`~.blueprint.default_blueprint`. Data goes to a file and, live, to a
gRPC server as well (``live=``): the same stream, two sinks.

Resume. ``Recorder(..., resume=True)`` reads the old recording, drops what
follows the checkpoint (``drop_from``), and writes it again at the start of
a new live file, then goes on: iterations continue in the same file.
"""

from __future__ import annotations

import atexit
import math
import os
import time
import uuid
import weakref
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import rerun as rr

from itnn_mujoco.errors import RecordingError
from itnn_mujoco.training.recording.blueprint import (
    DEFAULT_LOG_VIEWS,
    DEFAULT_METRIC_VIEWS,
    default_blueprint,
)
from itnn_mujoco.training.recording.files import ITER_PART, Publisher, read_chunks
from itnn_mujoco.training.recording.heatmap import HeatMapLayout
from itnn_mujoco.training.recording.metrics import MetricQueue
from itnn_mujoco.training.recording.scene import (
    GeomVisual,
    body_entities,
    entity_part,
    eye_for,
    log_geom,
    moving_bodies,
    scene_geoms,
    xyzw,
)
from itnn_mujoco.training.recording.trial import TrialViews

__all__ = ["LiveServer", "Recorder", "should_log_trial"]

DEFAULT_HEATMAP_RANGE = (-5.0, 0.0)
"""log10 |e| [rad] spanned by the heat maps' colours when no range is given."""


class LiveServer(NamedTuple):
    """Where a live recording is served: Rerun's gRPC server in this process."""

    host: str = "127.0.0.1"
    port: int = 9876

    @property
    def url(self) -> str:
        """What a viewer connects to: ``rerun --connect URL``, or the web viewer's ``?url=``."""
        host = "127.0.0.1" if self.host in ("0.0.0.0", "::") else self.host
        return f"rerun+http://{host}:{self.port}/proxy"


def should_log_trial(i: int, *, every: int | None, last: int | None = None) -> bool:
    """Whether iteration ``i`` is a trial worth recording in full.

    The first iteration, every ``every``-th one and the ``last`` one are;
    ``every=None`` (or 0) keeps only the first and the last.
    """
    if i == 0 or (last is not None and i == last):
        return True
    return bool(every) and i % int(every) == 0


def _close_at_exit(ref: weakref.ReferenceType[Recorder]) -> None:
    rec = ref()
    if rec is not None:
        rec.close()


class Recorder(TrialViews):
    """Writes the Rerun recording of one training run.

    Args:
        path: The recording, e.g. ``runs/<name>/recording.rrd``. A folder
            ``recording.rrd.work`` beside it holds the files in progress and a
            lock (one writer per recording); :meth:`close` removes it.
        run_name: Shown as the recording's name in the viewer.
        joint_names: The n controlled joints, in the order of the columns of
            ``q``, ``q_des`` and ``torque``.
        tau: Control period τ [s]: the samples of :meth:`log_trial` are τ apart.
        model: The MuJoCo model (``mujoco.MjModel``; dm-control's
            ``physics.model.ptr``). If given, its scene is logged at once
            (:meth:`log_scene_static`).
        application_id: Rerun application id (the viewer keeps one layout per id).
        log_every: Record every ``log_every``-th trial in full (plus the first and
            the last); None records only those two. See :meth:`wants_trial`.
        iterations: Planned number of iterations: the last one is recorded, the
            iteration colours spread over the run, and the heat maps' rows
            are sized for it.
        metric_views: Title → metric names of the error-decay views.
        log_views: Titles of the views drawn as log10.
        resume: Continue the recording at ``path`` (a resumed run) instead of
            starting a new one (which replaces it). Its data is kept, and
            :attr:`logged_iterations` tells which iterations it holds.
        drop_from: With ``resume``: drop the old data of iterations ≥
            ``drop_from`` (logged after the checkpoint the run resumes from).
        commit_interval: Metrics and events are committed to ``path`` at least
            this often [s] (and with every trial and on close).
        geom_groups: Geom groups drawn in 3D (see :func:`~.scene.scene_geoms`).
        heatmap_range: log10 |e| [rad] at the bottom and top of the heat maps'
            colour scale.
        live: Also serve the recording over gRPC while it is written (a viewer
            connects to :attr:`LiveServer.url`); the file is written as without.

    Raises:
        RecordingError: the folder cannot be written, another process writes
            the same recording, or ``resume`` is set and the existing
            recording cannot be read.

    Use it in a ``with`` block or call :meth:`close` in a ``finally``: the
    recording then ends complete even on Ctrl-C.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        run_name: str,
        joint_names: Sequence[str],
        tau: float,
        model: Any | None = None,
        application_id: str = "itnn_mujoco",
        log_every: int | None = 10,
        iterations: int | None = None,
        metric_views: Mapping[str, Sequence[str]] = DEFAULT_METRIC_VIEWS,
        log_views: Collection[str] = DEFAULT_LOG_VIEWS,
        resume: bool = False,
        drop_from: int | None = None,
        commit_interval: float = 1.0,
        geom_groups: Collection[int] = (0, 1, 2),
        heatmap_range: tuple[float, float] = DEFAULT_HEATMAP_RANGE,
        live: LiveServer | None = None,
    ) -> None:
        if not joint_names:
            raise RecordingError("Recorder: joint_names is empty: expected the n joint names")
        if not (tau > 0 and math.isfinite(tau)):
            raise RecordingError(f"Recorder: tau = {tau!r}: expected a positive period in s")
        if log_every is not None and log_every < 0:
            raise RecordingError(f"Recorder: log_every = {log_every!r}: expected None or ≥ 0")
        lo, hi = (float(v) for v in heatmap_range)
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise RecordingError(
                f"Recorder: heatmap_range = {heatmap_range!r}: expected (lo, hi) with lo < hi"
            )
        self.path = Path(path)
        self.joint_names = tuple(joint_names)
        self.joint_parts = tuple(entity_part(n, f"j{j}") for j, n in enumerate(self.joint_names))
        if len(set(self.joint_parts)) != len(self.joint_parts):
            raise RecordingError(
                f"Recorder: joint_names {list(joint_names)}: expected distinct names"
            )
        self.tau = float(tau)
        self.log_every = log_every
        self.iterations = iterations
        self.metric_views = {k: tuple(v) for k, v in metric_views.items()}
        self.log_views = tuple(log_views)
        self.heatmap_range = (lo, hi)
        self.live = live
        self.commit_interval = float(commit_interval)
        self.geom_groups = tuple(geom_groups)
        self._queue = MetricQueue(self.metric_views, self.log_views, self.tau)
        self._closed = False
        self._last_commit = -math.inf
        self._styled: set[str] = set()
        self._styling: list[str] = []
        self._target_logged: np.ndarray | None = None
        self._scene: list[GeomVisual] | None = None
        self._moving: np.ndarray = np.zeros(0, dtype=int)
        self._bodies: list[str] = []
        self._desired_steps = 0
        self._limit_steps = 0
        self._threshold_steps = 0
        self._tool_des_logged = False
        self._heatmap: HeatMapLayout | None = None
        self.commit_seconds: list[float] = []  # duration of each commit, for diagnostics

        old_chunks: list[Any] = []
        recording_id = uuid.uuid4().hex
        self.logged_iterations: set[int] = set()
        """Iterations with metrics in the recording (kept from a resumed one, or logged)."""
        self._files = Publisher(self.path)
        try:
            if resume and self.path.exists():
                recording_id, chunks = read_chunks(self.path)
                old_chunks = self._keep_for_resume(chunks, drop_from)
            self._files.clear()
        except BaseException:
            self._files.release()
            raise

        self._rec = rr.RecordingStream(
            application_id, recording_id=recording_id, send_properties=not old_chunks
        )
        if not self._rec.is_enabled():
            self._files.release(remove=True)
            raise RecordingError(
                f"{self.path}: Rerun logging is disabled (environment variable RERUN="
                f"{os.environ.get('RERUN')!r}): expected it on, or no recording asked for"
            )
        self._rec.set_log_time_enabled(False)
        self._rec.set_log_tick_enabled(False)
        try:
            if live is None:
                self._rec.save(self._files.live)
            else:  # a tee: the same stream to the file and to a gRPC server
                self._rec.set_sinks(
                    rr.FileSink(str(self._files.live)),
                    rr.GrpcServerSink(bind_ip=live.host, port=int(live.port)),
                )
        except Exception as exc:  # e.g. the port is taken
            self._files.release(remove=True)
            raise RecordingError(f"{self.path}: cannot start the recording: {exc}") from exc
        if old_chunks:
            self._rec.send_chunks(old_chunks)
        else:
            self._rec.send_recording_name(run_name)
            self._rec.log("scene", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._rec.send_blueprint(
            default_blueprint(
                self.joint_names,
                self.metric_views,
                log_views=self.log_views,
                eye=eye_for(model) if model is not None else None,
            ),
            make_active=True,
            make_default=True,
        )
        self.commit()
        atexit.register(_close_at_exit, weakref.ref(self))
        if model is not None:
            self.log_scene_static(model)

    # ------------------------------------------------------------------ resume

    def _keep_for_resume(self, chunks: list[Any], drop_from: int | None) -> list[Any]:
        """The old chunks without iterations ≥ drop_from."""
        import pyarrow as pa
        import pyarrow.compute as pc
        from rerun.chunk import Chunk

        kept = []
        for chunk in chunks:
            path = chunk.entity_path.strip("/")
            parts = path.split("/")
            m = ITER_PART.match(parts[-1]) if parts[0] == "trial" else None
            if m and drop_from is not None and int(m.group(1)) >= drop_from:
                continue
            if "iteration" in chunk.timeline_names and drop_from is not None:
                batch = chunk.to_record_batch()
                mask = pc.less(batch.column("iteration"), pa.scalar(drop_from, pa.int64()))
                n = pc.sum(mask).as_py() or 0
                if n == 0:
                    continue
                if n < batch.num_rows:
                    chunk = Chunk.from_record_batch(batch.filter(mask))[0]
            kept.append(chunk)
            self._note_existing(chunk, parts)
        return kept

    def _note_existing(self, chunk: Any, parts: list[str]) -> None:
        """Remember what a resumed recording holds (scene, iterations, desired, limits)."""
        if parts[0] == "scene" and chunk.is_static and len(parts) >= 3:
            self._scene = []  # geometry present: log_scene_static only poses the bodies
        if parts[0] == "metrics" and parts[1:2] != ["markers"] and not chunk.is_static:
            its = chunk.to_record_batch().column("iteration").to_pylist()
            self.logged_iterations.update(int(v) for v in its)
        if parts[0] == "heatmap" and chunk.is_static and parts[-1] == "axis":
            self._heatmap_axes_logged = True
        if parts[0] != "trial" or "step" not in chunk.timeline_names:
            return
        last = int(max(chunk.to_record_batch().column("step").to_pylist())) + 1
        if parts[-1] == "reference":
            self._desired_steps = max(self._desired_steps, last)
        elif parts[-1] == "limit":
            self._limit_steps = max(self._limit_steps, last)
        elif parts[-1] == "threshold":
            self._threshold_steps = max(self._threshold_steps, last)

    # ------------------------------------------------------------------ commit

    def _check_open(self) -> None:
        if self._closed:
            raise RecordingError(f"{self.path}: the recording is closed: expected an open Recorder")

    def commit(self) -> None:
        """Send what is pending and publish ``recording.rrd`` as it stands now.

        After this returns, ``recording.rrd`` holds everything logged so far and
        stays readable whatever happens to the process (see :mod:`.files`).
        """
        self._check_open()
        t0 = time.perf_counter()
        self._queue.send(self._rec)
        self._rec.flush()
        self._files.publish()
        self._last_commit = time.monotonic()
        self.commit_seconds.append(time.perf_counter() - t0)

    def _maybe_commit(self) -> None:
        if time.monotonic() - self._last_commit >= self.commit_interval:
            self.commit()

    def close(self) -> None:
        """Finish the recording: footer written, ``recording.rrd`` final. Idempotent.

        A live server stops with it (a connected viewer keeps what it received).
        """
        if self._closed:
            return
        try:
            self._queue.send(self._rec)
            self._rec.flush()
        finally:
            self._closed = True
            self._rec.disconnect()
            self._files.finish()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ scene

    def log_scene_static(self, model: Any, data: Any | None = None) -> None:
        """Log the model's visual geoms once (static) and the bodies' pose.

        Meshes come from ``mesh_vert``/``mesh_face`` with their geom's local pose
        and colour (material colour when the geom keeps the default rgba);
        boxes, spheres, ellipsoids, capsules, cylinders and planes become Rerun
        primitives. Bodies welded to the world get a static pose; the others
        are posed at ``step`` 0 from ``data`` (``xpos``, ``xquat``) or, without
        data, from ``qpos0``. :meth:`log_trial` then moves them per step.
        """
        self._check_open()
        import mujoco

        self._bodies = body_entities(model)
        self._moving = moving_bodies(model)
        if data is None:
            data = mujoco.MjData(model)
            mujoco.mj_kinematics(model, data)
        xpos = np.asarray(data.xpos, dtype=np.float32)
        xquat = xyzw(data.xquat)
        if self._scene is None:
            geoms = scene_geoms(model, self.geom_groups)
            for gv in geoms:
                log_geom(self._rec, model, gv)
            moving = set(self._moving.tolist())
            for b in range(1, model.nbody):
                if b not in moving:
                    self._rec.log(
                        self._bodies[b],
                        rr.Transform3D(translation=xpos[b], quaternion=xquat[b]),
                        static=True,
                    )
            self._scene = geoms
        for b in self._moving:
            self._rec.send_columns(
                self._bodies[b],
                indexes=[rr.TimeColumn("step", sequence=[0])],
                columns=rr.Transform3D.columns(
                    translation=xpos[b : b + 1], quaternion=xquat[b : b + 1]
                ),
            )
        self.commit()

    # ------------------------------------------------------------------ iterations

    def wants_trial(self, i: int, *, last: bool = False) -> bool:
        """Whether :meth:`log_trial` should record iteration ``i`` (``last``: run ends)."""
        final = self.iterations - 1 if self.iterations else None
        return last or should_log_trial(i, every=self.log_every, last=final)

    def log_iteration(self, i: int, metrics: Mapping[str, float]) -> None:
        """Log one iteration's scalars under ``metrics/<name>`` (``iteration`` timeline).

        Typical names: ``rms_joint_error``, ``max_joint_error`` [rad],
        ``tool_error``, ``box_error`` [m], ``horizon``, ``instants_updated``,
        ``instants_modified``. They are also stamped on ``step`` = i, so the
        error-decay curve shows beside the trial views on the default
        timeline. Committed at least every ``commit_interval``.
        """
        self._check_open()
        self._queue.add_metrics(int(i), metrics)
        self.logged_iterations.add(int(i))
        self._maybe_commit()

    def log_event(self, i: int, step: int, kind: str, text: str) -> None:
        """Log an event of iteration ``i`` at instant ``step`` (segment split, fault …).

        A :class:`rerun.TextLog` under ``events/<kind>`` (level ERROR for
        ``fault``/``error``, WARN for ``warning``, INFO otherwise) and a
        marker at iteration ``i`` on the first error-decay view, at the height of
        that view's first metric.
        """
        self._check_open()
        self._queue.add_event(int(i), int(step), str(kind), str(text))
        self._maybe_commit()

    def _queue_series(self, i: int, values: Mapping[str, Sequence[tuple[str, float]]]) -> None:
        self._queue.add_series(i, values)
        self._maybe_commit()

    def _log_heatmap_axes(self) -> None:
        if not getattr(self, "_heatmap_axes_logged", False):
            super()._log_heatmap_axes()
            self._heatmap_axes_logged = True
