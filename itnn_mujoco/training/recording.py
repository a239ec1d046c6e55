"""The Rerun recording of a training run: ``runs/<name>/recording.rrd``.

A :class:`Recorder` writes one Rerun recording per run. What lands where
(entity paths, timelines):

======================================  ==========================  ==========================
entity                                  timelines                   what
======================================  ==========================  ==========================
``scene/<body>/<geom>``                 static                      the model's visual geoms
                                                                    (real meshes, primitives)
``scene/<body>``                        static or ``step``,         body pose: static for
                                        ``sim_time``, ``iteration`` bodies welded to the world,
                                                                    per step for moving ones
``scene/paths/{tool,box}``              ``step`` = 0, ``iteration`` paths of a logged trial
``scene/paths/tool_desired``,           static                      desired tool path, target
``scene/markers/target``
``metrics/<name>``,                     ``iteration`` (and ``step`` one scalar per iteration
``metrics/log10/<name>``                = iteration, see below)     (log10 of the errors)
``metrics/markers/<kind>``              same                        events on the error curve
``events/<kind>``                       ``iteration``, ``step``,    :class:`rerun.TextLog`
                                        ``sim_time``
``trial/q/<joint>/reference``           ``step``, ``sim_time``      q_d(k) [rad], logged once
``trial/q/<joint>/it<i>``               ``step``, ``sim_time``      q(k) [rad] of iteration i
``trial/torque/<joint>/it<i>``          ``step``, ``sim_time``      τ(k) [N·m] of iteration i
``trial/torque/<joint>/limit``          ``step``, ``sim_time``      ±τ_max [N·m]
``trial/modification/<m>/it<i>``        ``step``, ``sim_time``      σ_min, Theorem-1 bound,
                                                                    |det|, p of iteration i
``trial/modification/threshold``        ``step``, ``sim_time``      the threshold T
======================================  ==========================  ==========================

Why these paths. Every logged trial keeps its own entities (``…/it<i>``),
so the joint views overlay the logged iterations on one ``step`` axis,
coloured from dim (early) to bright (late), the reference in white on top:
the learning shows at a glance. The 3D scene cannot be duplicated per
iteration, so the body poses share one path per body: on the ``step``
timeline the viewer shows the latest logged trial, on the ``iteration``
timeline the final pose of the last trial logged up to that iteration.

Rerun 0.41 plots every view against the one timeline selected in the time
panel (a view has no timeline of its own). The default blueprint selects
``step``, so the per-iteration metrics are *also* stamped on ``step`` with
the value of the iteration: the error-decay curve shows next to the joint
traces without touching anything, its x-axis reading iterations. On the
``iteration`` timeline the same curve shows too; the trial views stay empty
there (they carry no ``iteration`` column, so they do not pile up).

Crash safety. Rerun writes the footer only when the stream is closed, and a
file whose last message was cut short is unreadable (the viewer and
:class:`rerun.chunk.RrdReader` both reject it). So rerun's file sink writes a
hidden *live* file (``recording.rrd.work/live.rrd``), and every commit
publishes a copy: the bytes logged since are appended to the older of two
copies, which then becomes ``recording.rrd`` by an atomic rename of a hard
link. The published file is not written while it is published, so after a
``kill -9`` ``recording.rrd`` is the state of the last commit: a valid RRD
without footer, which the viewer and ``RrdReader(path).stream()`` read
(``.store()`` needs the footer). A commit costs the bytes logged since the
commit before it (a few ms per trial), not the size of the file.
:meth:`Recorder.close` (from a ``finally``: also on Ctrl-C) writes the footer
and renames the live file over ``recording.rrd``. A trial is committed when
:meth:`Recorder.log_trial` returns; metrics and events at least every
``commit_interval`` seconds.

Resume. ``Recorder(..., resume=True)`` reads the old recording, drops what
follows the checkpoint (``drop_from``), and writes it again at the start of
a new live file, then goes on: iterations continue in the same file.
"""

from __future__ import annotations

import atexit
import math
import os
import re
import shutil
import time
import uuid
import warnings
import weakref
from collections.abc import Collection, Mapping, Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from itnn_mujoco.errors import RecordingError

__all__ = [
    "DEFAULT_LOG_VIEWS",
    "DEFAULT_METRIC_VIEWS",
    "GeomVisual",
    "Recorder",
    "RunRecording",
    "default_blueprint",
    "entity_part",
    "eye_for",
    "iteration_color",
    "iteration_metrics",
    "mesh_arrays",
    "open_run_recording",
    "read_rows",
    "scene_geoms",
    "should_log_trial",
]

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

# MuJoCo geom types (mjtGeom), kept as ints so the module works on any mujoco.
_PLANE, _HFIELD, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = range(8)
_INFINITE_PLANE_HALF_SIZE = 2.0  # [m] drawn half-size of a plane declared infinite (size 0)

_FOLDER_SUFFIX = ".work"
_LOCK = "lock"
_ITER_PART = re.compile(r"^it(\d+)$")
_LEVELS = {"fault": "ERROR", "error": "ERROR", "warning": "WARN", "warn": "WARN"}


# --------------------------------------------------------------------------- helpers


def should_log_trial(i: int, *, every: int | None, last: int | None = None) -> bool:
    """Whether iteration ``i`` is a trial worth recording in full.

    The first iteration, every ``every``-th one and the ``last`` one are;
    ``every=None`` (or 0) keeps only the first and the last.
    """
    if i == 0 or (last is not None and i == last):
        return True
    return bool(every) and i % int(every) == 0


def entity_part(name: str, fallback: str) -> str:
    """An entity path part for a MuJoCo name.

    Composer prefixes names with ``/`` (``jaco_arm/jaco_hand/pinch``), which
    would nest entities and so compose their transforms: slashes become dots.
    Characters other than letters, digits, ``_``, ``-`` and ``.`` become ``_``.
    An empty name gives ``fallback``.
    """
    text = name.strip("/").replace("/", ".")
    text = re.sub(r"[^A-Za-z0-9_.\-]", "_", text)
    return text or fallback


_VIRIDIS = (  # matplotlib's viridis at 0, 1/8, …, 1
    (68, 1, 84),
    (71, 44, 122),
    (59, 81, 139),
    (44, 113, 142),
    (33, 144, 141),
    (39, 173, 129),
    (92, 200, 99),
    (170, 220, 50),
    (253, 231, 37),
)
_RAMPS = {  # dim → bright, so that the latest iterations stand out on the dark plots
    "red": ((110, 30, 30), (255, 70, 70)),
    "blue": ((30, 50, 110), (90, 170, 255)),
    "green": ((25, 80, 35), (90, 235, 120)),
}


def iteration_color(i: int, total: int | None, ramp: str = "viridis") -> tuple[int, int, int]:
    """RGB colour of iteration ``i``: dim for early iterations, bright for late ones.

    ``ramp`` is ``"viridis"`` (joint traces, torques) or ``"red"``, ``"blue"``,
    ``"green"`` (quantities drawn in one view). ``total`` (the planned number
    of iterations) spreads the ramp over the run; without it the ramp
    saturates smoothly, ``i / (i + 10)``.
    """
    s = i / max(total - 1, 1) if total else i / (i + 10.0)
    s = min(max(s, 0.0), 1.0)
    if ramp == "viridis":
        x = (0.2 + 0.8 * s) * (len(_VIRIDIS) - 1)  # the darkest fifth is lost on black
        k = min(int(x), len(_VIRIDIS) - 2)
        a, b, f = _VIRIDIS[k], _VIRIDIS[k + 1], x - k
    else:
        (a, b), f = _RAMPS[ramp], s
    return tuple(round(u + f * (v - u)) for u, v in zip(a, b, strict=True))  # type: ignore[return-value]


def _xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo quaternions (w, x, y, z) → Rerun's (x, y, z, w), shape (..., 4)."""
    return np.ascontiguousarray(np.asarray(quat_wxyz, dtype=np.float32)[..., [1, 2, 3, 0]])


def mesh_arrays(model: Any, mesh_id: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vertices (nv, 3), triangles (nf, 3) and vertex normals (nv, 3) of a mesh.

    Vertices are in the mesh frame, which MuJoCo has already aligned with the
    geom frame (geom_pos/geom_quat place it on the body). Normals are area
    weighted averages of the face normals.
    """
    v0, nv = int(model.mesh_vertadr[mesh_id]), int(model.mesh_vertnum[mesh_id])
    f0, nf = int(model.mesh_faceadr[mesh_id]), int(model.mesh_facenum[mesh_id])
    verts = np.asarray(model.mesh_vert[v0 : v0 + nv], dtype=np.float32)
    faces = np.asarray(model.mesh_face[f0 : f0 + nf], dtype=np.uint32)
    tri = verts[faces]  # (nf, 3, 3)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (nf, 3), |n| = 2·area
    normals = np.zeros_like(verts)
    for c in range(3):
        np.add.at(normals, faces[:, c], face_n)
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(norm > 0, normals / np.maximum(norm, 1e-12), np.float32([0, 0, 1]))
    return verts, faces, normals.astype(np.float32)


class GeomVisual(NamedTuple):
    """One visual geom of a model, as :func:`scene_geoms` finds it."""

    geom_id: int
    body_id: int
    entity: str  # "scene/<body>/<geom>"
    kind: int  # mjtGeom
    pos: np.ndarray  # (3,) in the body frame [m]
    quat: np.ndarray  # (4,) w, x, y, z in the body frame
    size: np.ndarray  # (3,) geom_size [m]
    rgba: tuple[int, int, int, int]
    mesh_id: int  # -1 unless kind is a mesh


def _name(model: Any, kind: str, i: int) -> str:
    import mujoco

    return mujoco.mj_id2name(model, getattr(mujoco.mjtObj, kind), i) or ""


def body_entities(model: Any) -> list[str]:
    """Entity path ``scene/<body>`` of every body (index = body id), unique."""
    seen: set[str] = set()
    out = []
    for b in range(model.nbody):
        part = "world" if b == 0 else entity_part(_name(model, "mjOBJ_BODY", b), f"body{b}")
        if part in seen:
            part = f"{part}_{b}"
        seen.add(part)
        out.append(f"scene/{part}")
    return out


def _geom_rgba(model: Any, g: int) -> tuple[int, int, int, int]:
    rgba = np.asarray(model.geom_rgba[g], dtype=float)
    mat = int(model.geom_matid[g])
    # MuJoCo's renderer uses the material colour when the geom keeps the default rgba.
    if mat >= 0 and np.allclose(rgba, (0.5, 0.5, 0.5, 1.0)):
        rgba = np.asarray(model.mat_rgba[mat], dtype=float)
    return tuple(round(255 * min(max(c, 0.0), 1.0)) for c in rgba)  # type: ignore[return-value]


def scene_geoms(model: Any, groups: Collection[int] = (0, 1, 2)) -> list[GeomVisual]:
    """The geoms a viewer should draw: visual groups, not transparent, drawable types.

    ``groups`` are the geom groups MuJoCo's viewer shows by default (0, 1, 2);
    collision-only geoms conventionally live in groups 3 to 5. Height fields
    and SDF geoms are skipped.
    """
    bodies = body_entities(model)
    seen: set[str] = set()
    out = []
    for g in range(model.ngeom):
        kind = int(model.geom_type[g])
        if kind not in (_PLANE, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH):
            continue
        if int(model.geom_group[g]) not in groups:
            continue
        rgba = _geom_rgba(model, g)
        if rgba[3] == 0:
            continue
        b = int(model.geom_bodyid[g])
        part = entity_part(_name(model, "mjOBJ_GEOM", g), f"geom{g}")
        entity = f"{bodies[b]}/{part}"
        if entity in seen:
            entity = f"{entity}_{g}"
        seen.add(entity)
        out.append(
            GeomVisual(
                geom_id=g,
                body_id=b,
                entity=entity,
                kind=kind,
                pos=np.array(model.geom_pos[g], dtype=np.float32),
                quat=np.array(model.geom_quat[g], dtype=np.float32),
                size=np.array(model.geom_size[g], dtype=np.float32),
                rgba=rgba,
                mesh_id=int(model.geom_dataid[g]) if kind == _MESH else -1,
            )
        )
    return out


def _moving_bodies(model: Any) -> np.ndarray:
    """Ids of bodies that can move relative to the world (not welded, or mocap)."""
    weld = np.asarray(model.body_weldid)
    mocap = np.asarray(model.body_mocapid)
    ids = [b for b in range(1, model.nbody) if weld[b] != 0 or mocap[b] >= 0]
    return np.asarray(ids, dtype=int)


def read_rows(path: str | Path, *, static: bool = False) -> dict[str, int]:
    """Rows per entity path of a recording: temporal rows, or static ones if ``static``.

    Works on a finished recording and on one left behind by a crash (no
    footer). Meant for tests and checks.

    Raises:
        RecordingError: the file is missing or not a readable RRD.
    """
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "no footer": expected after a crash
            for chunk in RrdReader(path).stream():
                if chunk.is_static == static:
                    rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    except (OSError, RuntimeError, ValueError) as exc:
        raise RecordingError(f"{path}: cannot read the recording: {exc}") from exc
    return rows


def _array(name: str, value: Any, shape: tuple[int | None, ...], where: str) -> np.ndarray:
    """``value`` as a float array of ``shape`` (None = any), or RecordingError."""
    arr = np.asarray(value, dtype=np.float64)
    ok = arr.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, arr.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("·" if s is None else str(s) for s in shape) + ")"
        raise RecordingError(f"{where}: {name} has shape {arr.shape}: expected {want}")
    return arr


# --------------------------------------------------------------------------- blueprint


def default_blueprint(
    joint_names: Sequence[str],
    metric_views: Mapping[str, Sequence[str]] = DEFAULT_METRIC_VIEWS,
    *,
    log_views: Collection[str] = DEFAULT_LOG_VIEWS,
    eye: rrb.EyeControls3D | None = None,
    active_joint_tab: int = 0,
) -> rrb.Blueprint:
    """The layout a user sees on opening the recording.

    Left: the arm (3D) above the error-decay curves (a tab per group of
    ``metric_views``, the groups in ``log_views`` as log10, then all metrics
    and the events). Right: the joint traces (reference white, iterations dim →
    bright; a tab holds the torques), and the modification panel (σ_min against
    the threshold T, the Theorem-1 bound against |det|, p). The time panel
    selects ``step``. ``eye`` places the 3D camera (see :func:`eye_for`);
    ``active_joint_tab`` 1 shows the torques instead of the joint positions.
    """
    independent = rrb.TimeAxis(link=rrb.components.LinkAxis.Independent)
    metric_tabs = []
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
                plot_legend=rrb.PlotLegend(rrb.Corner2D.RightTop, visible=True),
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
                plot_legend=rrb.PlotLegend(visible=False),
            )
            for j, name in enumerate(joint_names)
        ]
        cols = max(1, math.ceil(math.sqrt(len(views)) * 1.2))
        return rrb.Grid(*views, grid_columns=min(cols, 3), name=title)

    modification = rrb.Horizontal(
        rrb.TimeSeriesView(
            name="σ_min vs threshold T",
            origin="trial/modification",
            contents=["+ $origin/sigma_min/**", "+ $origin/threshold"],
            plot_legend=rrb.PlotLegend(visible=False),
        ),
        rrb.TimeSeriesView(
            name="Theorem-1 bound (red) vs |det| (blue)",
            origin="trial/modification",
            contents=["+ $origin/bound/**", "+ $origin/absdet/**"],
            plot_legend=rrb.PlotLegend(visible=False),
        ),
        rrb.TimeSeriesView(
            name="p",
            origin="trial/modification/p",
            plot_legend=rrb.PlotLegend(visible=False),
        ),
        column_shares=[2, 2, 1],
        name="Modification",
    )
    scene = rrb.Spatial3DView(
        name="Arm (latest logged trial)",
        origin="scene",
        background=rrb.Background(kind=rrb.BackgroundKind.GradientBright),
        eye_controls=eye,
    )
    layout = rrb.Horizontal(
        rrb.Vertical(scene, rrb.Tabs(*metric_tabs, active_tab=0), row_shares=[3, 2]),
        rrb.Vertical(
            rrb.Tabs(
                joint_grid("q", "q [rad]"),
                joint_grid("torque", "τ [N·m]"),
                active_tab=active_joint_tab,
            ),
            modification,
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


def eye_for(model: Any) -> rrb.EyeControls3D:
    """A 3D camera that frames the model: MuJoCo's ``stat.center`` seen from
    the front left, above, at 1.8 × ``stat.extent``."""
    center = np.asarray(model.stat.center, dtype=float)
    dist = 1.8 * float(model.stat.extent)
    az, el = np.deg2rad(-150.0), np.deg2rad(28.0)
    offset = dist * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    return rrb.EyeControls3D(
        kind=rrb.Eye3DKind.Orbital,
        position=(center + offset).tolist(),
        look_target=center.tolist(),
        eye_up=[0.0, 0.0, 1.0],
    )


# --------------------------------------------------------------------------- recorder


class _Files(NamedTuple):
    """The files behind one recording."""

    published: Path  # recording.rrd
    folder: Path  # recording.rrd.work/
    live: Path  # what rerun writes
    copies: tuple[Path, Path]  # alternately published


def _files(path: Path) -> _Files:
    folder = path.with_name(path.name + _FOLDER_SUFFIX)
    return _Files(path, folder, folder / "live.rrd", (folder / "copy0.rrd", folder / "copy1.rrd"))


def _append(src: Path, dst: Path, start: int, stop: int) -> None:
    """Append bytes [start, stop) of ``src`` to ``dst`` (in the kernel where it can)."""
    with (
        open(src, "rb") as fin,
        open(dst, "r+b") as fout,
    ):  # not "ab": O_APPEND forbids copy_file_range
        fout.seek(0, os.SEEK_END)
        pos, end = start, stop
        try:
            while pos < end:
                n = os.copy_file_range(fin.fileno(), fout.fileno(), end - pos, pos)
                if n == 0:
                    break
                pos += n
        except (AttributeError, OSError):  # no copy_file_range here: copy in Python
            fin.seek(pos)
            while pos < end:
                buf = fin.read(min(end - pos, 1 << 22))
                if not buf:
                    break
                fout.write(buf)
                pos += len(buf)
        if pos != end:
            raise RecordingError(f"{src}: ended at {pos} bytes: expected {end}")


def _close_at_exit(ref: weakref.ReferenceType[Recorder]) -> None:
    rec = ref()
    if rec is not None:
        rec.close()


class Recorder:
    """Writes the Rerun recording of one training run.

    Args:
        path: The recording, e.g. ``runs/<name>/recording.rrd``. A folder
            ``recording.rrd.work`` beside it holds the files in progress and a
            lock (one writer per recording); :meth:`close` removes it.
        run_name: Shown as the recording's name in the viewer.
        joint_names: The n controlled joints, in the order of the columns of
            ``q``, ``q_des`` and ``torque``.
        tau: Control period τ [s]; ``sim_time`` = k·τ unless :meth:`log_trial`
            gets the times.
        model: The MuJoCo model (``mujoco.MjModel``; dm-control's
            ``physics.model.ptr``). If given, its scene is logged at once
            (:meth:`log_scene_static`).
        application_id: Rerun application id (the viewer keeps one layout per id).
        log_every: Record every ``log_every``-th trial in full (plus the first and
            the last); None records only those two. See :meth:`wants_trial`.
        iterations: Planned number of iterations: the last one is recorded, and the
            iteration colours spread over the run.
        metric_views: Title → metric names of the error-decay views.
        log_views: Titles of the views drawn as log10.
        resume: Continue the recording at ``path`` (a resumed run) instead of
            starting a new one (which replaces it). Its data is kept, and
            :attr:`logged_iterations` tells which iterations it holds.
        drop_from: With ``resume``: drop the old data of iterations ≥
            ``drop_from`` (logged after the checkpoint the run resumes from).
        commit_interval: Metrics and events are committed to ``path`` at least
            this often [s] (and with every trial and on close).
        geom_groups: Geom groups drawn in 3D (see :func:`scene_geoms`).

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
    ) -> None:
        if not joint_names:
            raise RecordingError("Recorder: joint_names is empty: expected the n joint names")
        if not (tau > 0 and math.isfinite(tau)):
            raise RecordingError(f"Recorder: tau = {tau!r}: expected a positive period in s")
        if log_every is not None and log_every < 0:
            raise RecordingError(f"Recorder: log_every = {log_every!r}: expected None or ≥ 0")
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
        self._log_metrics = {
            entity_part(m, m) for t in self.log_views for m in self.metric_views.get(t, ())
        }
        self.commit_interval = float(commit_interval)
        self.geom_groups = tuple(geom_groups)
        self._files = _files(self.path)
        self._closed = False
        self._lens = [0, 0]  # bytes in each copy
        self._current = 1  # copy published last; the next commit appends to the other
        self._hardlinks = True
        self._last_commit = -math.inf
        self._pending_metrics: dict[str, list[tuple[int, float]]] = {}
        self._pending_events: list[tuple[int, int, str, str]] = []
        self._sends: list[tuple[str, str, np.ndarray, np.ndarray]] = []  # series to send
        self._last_values: dict[int, float] = {}  # iteration → value of the first metric
        self._styled: set[str] = set()
        self._scene: list[GeomVisual] | None = None
        self._moving: np.ndarray = np.zeros(0, dtype=int)
        self._bodies: list[str] = []
        self._desired_steps = 0
        self._limit_steps = 0
        self._threshold_steps = 0
        self._tool_des_logged = False
        self.commit_seconds: list[float] = []  # duration of each commit, for diagnostics

        old_chunks: list[Any] = []
        recording_id = uuid.uuid4().hex
        self.logged_iterations: set[int] = set()
        """Iterations with metrics in the recording (kept from a resumed one, or logged)."""
        self._lock_fd = self._lock_folder()
        try:
            if resume and self.path.exists():
                recording_id, old_chunks = self._read_for_resume(drop_from)
            for stale in self._files.folder.iterdir():  # left by a crashed run
                if stale.name != _LOCK:
                    stale.unlink()
            for c in self._files.copies:
                c.touch()
        except BaseException:
            os.close(self._lock_fd)
            raise

        self._rec = rr.RecordingStream(
            application_id, recording_id=recording_id, send_properties=not old_chunks
        )
        if not self._rec.is_enabled():
            shutil.rmtree(self._files.folder, ignore_errors=True)
            os.close(self._lock_fd)
            raise RecordingError(
                f"{self.path}: Rerun logging is disabled (environment variable RERUN="
                f"{os.environ.get('RERUN')!r}): expected it on, or no recording asked for"
            )
        self._rec.set_log_time_enabled(False)
        self._rec.set_log_tick_enabled(False)
        self._rec.save(self._files.live)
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

    def _lock_folder(self) -> int:
        """Create the work folder and hold its lock: one writer per recording."""
        folder = self._files.folder
        try:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(folder / _LOCK, os.O_CREAT | os.O_RDWR, 0o644)
        except OSError as exc:
            raise RecordingError(f"{folder}: cannot prepare the recording: {exc}") from exc
        try:
            import fcntl

            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except ImportError:  # no flock on this platform: no guard
            pass
        except OSError:
            os.close(fd)
            raise RecordingError(
                f"{self.path}: another process is writing this recording "
                f"({folder / _LOCK} is locked): expected one run per run folder"
            ) from None
        return fd

    # ------------------------------------------------------------------ resume

    def _read_for_resume(self, drop_from: int | None) -> tuple[str, list[Any]]:
        """Recording id and the chunks of the old file, without iterations ≥ drop_from."""
        import pyarrow as pa
        import pyarrow.compute as pc
        from rerun.chunk import Chunk, RrdReader

        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                reader = RrdReader(self.path)
                entries = reader.recordings()
                if not entries:
                    raise RecordingError(f"{self.path}: holds no recording: expected one to resume")
                chunks = list(reader.stream(store=entries[0]))
        except (OSError, RuntimeError, ValueError) as exc:
            raise RecordingError(
                f"{self.path}: cannot read the recording to resume: {exc}"
            ) from exc
        kept = []
        for chunk in chunks:
            path = chunk.entity_path.strip("/")
            parts = path.split("/")
            m = _ITER_PART.match(parts[-1]) if parts[0] == "trial" else None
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
        return entries[0].recording_id, kept

    def _note_existing(self, chunk: Any, parts: list[str]) -> None:
        """Remember what a resumed recording holds (scene, iterations, desired, limits)."""
        if parts[0] == "scene" and chunk.is_static and len(parts) >= 3:
            self._scene = []  # geometry present: log_scene_static only poses the bodies
        if parts[0] == "metrics" and parts[1:2] != ["markers"] and not chunk.is_static:
            its = chunk.to_record_batch().column("iteration").to_pylist()
            self.logged_iterations.update(int(v) for v in its)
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
        stays readable whatever happens to the process.
        """
        self._check_open()
        t0 = time.perf_counter()
        self._send_pending()
        self._rec.flush()
        f = self._files
        size = f.live.stat().st_size
        if self._hardlinks:
            target = 1 - self._current
            _append(f.live, f.copies[target], self._lens[target], size)
            self._lens[target] = size
            tmp = f.folder / "publish.tmp"
            try:
                tmp.unlink(missing_ok=True)
                os.link(f.copies[target], tmp)
            except OSError:
                self._hardlinks = False  # e.g. a file system without hard links
            else:
                os.replace(tmp, f.published)
                self._current = target
        if not self._hardlinks:
            tmp = f.folder / "publish.tmp"
            shutil.copyfile(f.live, tmp)
            os.replace(tmp, f.published)
        self._last_commit = time.monotonic()
        self.commit_seconds.append(time.perf_counter() - t0)

    def _maybe_commit(self) -> None:
        if time.monotonic() - self._last_commit >= self.commit_interval:
            self.commit()

    def close(self) -> None:
        """Finish the recording: footer written, ``recording.rrd`` final. Idempotent."""
        if self._closed:
            return
        try:
            self._send_pending()
            self._rec.flush()
        finally:
            self._closed = True
            self._rec.disconnect()
            f = self._files
            if f.live.exists():
                os.replace(f.live, f.published)
            shutil.rmtree(f.folder, ignore_errors=True)
            os.close(self._lock_fd)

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
        self._moving = _moving_bodies(model)
        if data is None:
            data = mujoco.MjData(model)
            mujoco.mj_kinematics(model, data)
        xpos = np.asarray(data.xpos, dtype=np.float32)
        xquat = _xyzw(data.xquat)
        if self._scene is None:
            geoms = scene_geoms(model, self.geom_groups)
            for gv in geoms:
                self._log_geom(model, gv)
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
                indexes=[
                    rr.TimeColumn("step", sequence=[0]),
                    rr.TimeColumn("sim_time", duration=[0.0]),
                ],
                columns=rr.Transform3D.columns(
                    translation=xpos[b : b + 1], quaternion=xquat[b : b + 1]
                ),
            )
        self.commit()

    def _log_geom(self, model: Any, gv: GeomVisual) -> None:
        log = self._rec.log
        log(
            gv.entity,
            rr.Transform3D(translation=gv.pos, quaternion=_xyzw(gv.quat)),
            static=True,
        )
        solid = rr.components.FillMode.Solid
        color = [gv.rgba]
        sx, sy, sz = (float(s) for s in gv.size)
        if gv.kind == _MESH:
            verts, faces, normals = mesh_arrays(model, gv.mesh_id)
            arch: Any = rr.Mesh3D(
                vertex_positions=verts,
                triangle_indices=faces,
                vertex_normals=normals,
                albedo_factor=gv.rgba,
            )
        elif gv.kind == _PLANE:
            hx = sx if sx > 0 else _INFINITE_PLANE_HALF_SIZE
            hy = sy if sy > 0 else _INFINITE_PLANE_HALF_SIZE
            arch = rr.Mesh3D(
                vertex_positions=[[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]],
                triangle_indices=[[0, 1, 2], [0, 2, 3]],
                vertex_normals=[[0, 0, 1]] * 4,
                albedo_factor=gv.rgba,
            )
        elif gv.kind == _BOX:
            arch = rr.Boxes3D(half_sizes=[[sx, sy, sz]], colors=color, fill_mode=solid)
        elif gv.kind == _SPHERE:
            arch = rr.Ellipsoids3D(half_sizes=[[sx, sx, sx]], colors=color, fill_mode=solid)
        elif gv.kind == _ELLIPSOID:
            arch = rr.Ellipsoids3D(half_sizes=[[sx, sy, sz]], colors=color, fill_mode=solid)
        elif gv.kind == _CAPSULE:  # Rerun's capsule starts at its origin and runs along +z
            arch = rr.Capsules3D(
                lengths=[2 * sy],
                radii=[sx],
                translations=[[0, 0, -sy]],
                colors=color,
                fill_mode=solid,
            )
        else:  # cylinder, centred
            arch = rr.Cylinders3D(
                lengths=[2 * sy], radii=[sx], centers=[[0, 0, 0]], colors=color, fill_mode=solid
            )
        log(gv.entity, arch, static=True)

    # ------------------------------------------------------------------ iterations

    def wants_trial(self, i: int, *, last: bool = False) -> bool:
        """Whether :meth:`log_trial` should record iteration ``i`` (``last``: run ends)."""
        final = self.iterations - 1 if self.iterations else None
        return last or should_log_trial(i, every=self.log_every, last=final)

    def log_iteration(self, i: int, metrics: Mapping[str, float]) -> None:
        """Log one iteration's scalars under ``metrics/<name>`` (``iteration`` timeline).

        Typical names: ``rms_joint_error``, ``max_joint_error`` [rad],
        ``tool_error``, ``box_error`` [m], ``horizon``, ``instants_updated``,
        ``instants_modified``. Committed at least every ``commit_interval``.
        """
        self._check_open()
        first_view = next(iter(self.metric_views.values()), ())
        primary = next((m for m in first_view if m in metrics), next(iter(metrics), None))
        for name, value in metrics.items():
            part = entity_part(name, "metric")
            self._pending_metrics.setdefault(part, []).append((int(i), float(value)))
        self.logged_iterations.add(int(i))
        if primary is not None:
            self._last_values[int(i)] = float(metrics[primary])
        self._maybe_commit()

    def log_event(self, i: int, step: int, kind: str, text: str) -> None:
        """Log an event of iteration ``i`` at instant ``step`` (segment split, fault …).

        A :class:`rerun.TextLog` under ``events/<kind>`` (level ERROR for
        ``fault``/``error``, WARN for ``warning``, INFO otherwise) and a
        marker at iteration ``i`` on the first error-decay view, at the height of
        that view's first metric.
        """
        self._check_open()
        self._pending_events.append((int(i), int(step), str(kind), str(text)))
        self._maybe_commit()

    def _send_pending(self) -> None:
        rec = self._rec
        # One queue entry per series sent (a metric and its log10 twin are two), each
        # leaving the queue once sent: a Ctrl-C in the middle makes close() send just
        # what was not sent yet, no row twice and none lost.
        sends = []
        for part, rows in self._pending_metrics.items():
            its = np.asarray([r[0] for r in rows], dtype=np.int64)
            vals = np.asarray([r[1] for r in rows], dtype=np.float64)
            sends.append((f"metrics/{part}", part, its, vals))
            if part in self._log_metrics:
                ok = np.isfinite(vals) & (vals > 0)
                if np.any(ok):
                    sends.append((f"metrics/log10/{part}", part, its[ok], np.log10(vals[ok])))
        self._sends.extend(sends)
        self._pending_metrics = {}
        while self._sends:
            path, name, its, vals = self._sends[0]
            if path not in self._styled:
                rec.log(path, rr.SeriesLines(names=name, widths=2.0), static=True)
                self._styled.add(path)
            idx = [rr.TimeColumn("iteration", sequence=its), rr.TimeColumn("step", sequence=its)]
            rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=vals))
            del self._sends[0]
        events, self._pending_events = self._pending_events, []
        by_kind: dict[str, list[tuple[int, int, str, str]]] = {}
        for ev in events:
            by_kind.setdefault(entity_part(ev[2], "event"), []).append(ev)
        for kind, evs in by_kind.items():
            its = np.asarray([e[0] for e in evs], dtype=np.int64)
            steps = np.asarray([e[1] for e in evs], dtype=np.int64)
            texts = [f"iteration {e[0]}, step {e[1]}: [{e[2]}] {e[3]}" for e in evs]
            levels = [_LEVELS.get(e[2].lower(), "INFO") for e in evs]
            rec.send_columns(
                f"events/{kind}",
                indexes=[
                    rr.TimeColumn("iteration", sequence=its),
                    rr.TimeColumn("step", sequence=steps),
                    rr.TimeColumn("sim_time", duration=steps * self.tau),
                ],
                columns=rr.TextLog.columns(text=texts, level=levels),
            )
            marker = f"metrics/markers/{kind}"
            if marker not in self._styled:
                rec.log(
                    marker,
                    rr.SeriesPoints(names=kind, markers="diamond", marker_sizes=6.0),
                    static=True,
                )
                self._styled.add(marker)
            known = sorted(self._last_values)
            first_is_log = next(iter(self.metric_views), None) in self.log_views
            ys = []
            for it in its:
                before = [k for k in known if k <= it]
                y = self._last_values[before[-1]] if before else 0.0
                if first_is_log:
                    y = math.log10(y) if y > 0 and math.isfinite(y) else 0.0
                ys.append(y)
            rec.send_columns(
                marker,
                indexes=[
                    rr.TimeColumn("iteration", sequence=its),
                    rr.TimeColumn("step", sequence=its),
                ],
                columns=rr.Scalars.columns(scalars=np.asarray(ys)),
            )

    # ------------------------------------------------------------------ trials

    def _style(self, path: str, name: str, rgb: tuple[int, int, int], width: float) -> None:
        if path not in self._styled:
            self._rec.log(path, rr.SeriesLines(names=name, colors=[rgb], widths=width), static=True)
            self._styled.add(path)

    def _series(self, path: str, idx: list[Any], values: np.ndarray) -> None:
        self._rec.send_columns(path, indexes=idx, columns=rr.Scalars.columns(scalars=values))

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
    ) -> None:
        """Record trial ``i`` in full, on the ``step`` and ``sim_time`` timelines.

        Args:
            i: The iteration.
            t: Times of the K instants [s], shape (K,); None gives k·τ.
            q_des: Desired joint positions [rad], shape (K, n); logged once per
                instant (the reference does not change between iterations).
            q: Joint positions [rad], shape (K, n).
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

        Raises:
            RecordingError: an array has the wrong shape, or the recorder is closed.
        """
        self._check_open()
        where = f"log_trial(iteration {i})"
        n = len(self.joint_names)
        q = _array("q", q, (None, n), where)
        K = q.shape[0]
        q_des = _array("q_des", q_des, (K, n), where)
        torque = _array("torque", torque, (K, n), where)
        steps = np.arange(K, dtype=np.int64)
        times = steps * self.tau if t is None else _array("t", t, (K,), where)
        idx = [rr.TimeColumn("step", sequence=steps), rr.TimeColumn("sim_time", duration=times)]
        it = f"it{int(i)}"
        label = f"iteration {int(i)}"
        color = iteration_color(int(i), self.iterations)
        blue = iteration_color(int(i), self.iterations, "blue")

        for j, part in enumerate(self.joint_parts):
            base = f"trial/q/{part}"
            if K > self._desired_steps:
                k0 = self._desired_steps
                self._style(f"{base}/reference", "q_d", (255, 255, 255), 1.5)
                self._series(f"{base}/reference", _cols(steps[k0:], times[k0:]), q_des[k0:, j])
            self._style(f"{base}/{it}", label, color, 2.0)
            self._series(f"{base}/{it}", idx, q[:, j])
            tb = f"trial/torque/{part}"
            self._style(f"{tb}/{it}", label, color, 1.5)
            self._series(f"{tb}/{it}", idx, torque[:, j])
        self._desired_steps = max(self._desired_steps, K)

        if torque_limit is not None and K > self._limit_steps:
            lim = _array("torque_limit", torque_limit, (n,), where)
            ends = np.asarray([0, K - 1], dtype=np.int64)
            end_idx = _cols(ends, times[ends])
            for j, part in enumerate(self.joint_parts):
                path = f"trial/torque/{part}/limit"
                if path not in self._styled:
                    self._rec.log(
                        path,
                        rr.SeriesLines(
                            names=["+τ_max", "−τ_max"], colors=[(255, 90, 90)] * 2, widths=1.5
                        ),
                        static=True,
                    )
                    self._styled.add(path)
                self._series(path, end_idx, np.asarray([[lim[j], -lim[j]]] * 2))
            self._limit_steps = K

        mod = "trial/modification"
        red = iteration_color(int(i), self.iterations, "red")
        green = iteration_color(int(i), self.iterations, "green")
        for name, arr, color in (
            ("sigma_min", sigma_min, blue),
            ("bound", bound, red),
            ("absdet", absdet, blue),
            ("p", p, green),
        ):
            if arr is None:
                continue
            values = _array(name, arr, (K,), where)
            self._style(f"{mod}/{name}/{it}", f"{name} {label}", color, 1.5)
            self._series(f"{mod}/{name}/{it}", idx, values)
        if threshold is not None and K > self._threshold_steps:
            ends = np.asarray([0, K - 1], dtype=np.int64)
            self._style(f"{mod}/threshold", "threshold T", (255, 90, 90), 2.0)
            self._series(f"{mod}/threshold", _cols(ends, times[ends]), np.full(2, float(threshold)))
            self._threshold_steps = K

        self._log_trial_scene(int(i), K, times, where, body_xpos, body_xquat)
        self._log_paths(int(i), K, where, tool_pos, tool_des, box_pos, target_pos, blue)
        self.commit()

    def _log_trial_scene(
        self,
        i: int,
        K: int,
        times: np.ndarray,
        where: str,
        body_xpos: np.ndarray | None,
        body_xquat: np.ndarray | None,
    ) -> None:
        if body_xpos is None and body_xquat is None:
            return
        if not self._bodies:
            raise RecordingError(
                f"{where}: body poses given before the scene: expected log_scene_static first"
            )
        nbody = len(self._bodies)
        xpos = _array("body_xpos", body_xpos, (K, nbody, 3), where).astype(np.float32)
        xquat = _xyzw(_array("body_xquat", body_xquat, (K, nbody, 4), where))
        idx = [
            rr.TimeColumn("step", sequence=np.arange(K, dtype=np.int64)),
            rr.TimeColumn("sim_time", duration=times),
            rr.TimeColumn("iteration", sequence=np.full(K, i, dtype=np.int64)),
        ]
        for b in self._moving:
            self._rec.send_columns(
                self._bodies[b],
                indexes=idx,
                columns=rr.Transform3D.columns(
                    translation=np.ascontiguousarray(xpos[:, b]),
                    quaternion=np.ascontiguousarray(xquat[:, b]),
                ),
            )

    def _log_paths(
        self,
        i: int,
        K: int,
        where: str,
        tool_pos: np.ndarray | None,
        tool_des: np.ndarray | None,
        box_pos: np.ndarray | None,
        target_pos: np.ndarray | None,
        color: tuple[int, int, int],
    ) -> None:
        rec = self._rec
        at_start = [
            rr.TimeColumn("step", sequence=[0]),
            rr.TimeColumn("sim_time", duration=[0.0]),
            rr.TimeColumn("iteration", sequence=[i]),
        ]
        for name, arr, rgb in (("tool", tool_pos, color), ("box", box_pos, (255, 150, 40))):
            if arr is None:
                continue
            pts = _array(f"{name}_pos", arr, (K, 3), where).astype(np.float32)
            rec.send_columns(
                f"scene/paths/{name}",
                indexes=at_start,
                columns=rr.LineStrips3D.columns(strips=[pts], colors=[rgb], radii=[0.003]),
            )
        if tool_des is not None and not self._tool_des_logged:
            pts = _array("tool_des", tool_des, (K, 3), where).astype(np.float32)
            rec.log(
                "scene/paths/tool_desired",
                rr.LineStrips3D([pts], colors=[(255, 255, 255)], radii=[0.002]),
                static=True,
            )
            self._tool_des_logged = True
        if target_pos is not None:
            tgt = _array("target_pos", target_pos, (3,), where).astype(np.float32)
            rec.log(
                "scene/markers/target",
                rr.Points3D([tgt], colors=[(40, 200, 80)], radii=[0.015], labels=["target"]),
                static=True,
            )


def _cols(steps: np.ndarray, times: np.ndarray) -> list[Any]:
    """``step`` and ``sim_time`` index columns for the given instants."""
    return [
        rr.TimeColumn("step", sequence=np.asarray(steps, dtype=np.int64)),
        rr.TimeColumn("sim_time", duration=np.asarray(times, dtype=np.float64)),
    ]


# --------------------------------------------------------------------------- the runner's recording


def iteration_metrics(record: Any) -> dict[str, float]:
    """The scalars of one trial's figures (an :class:`~.result.IterationRecord`).

    NaN figures (the box error of a trial that did not run to the end) are left out.
    """
    names = {
        "rms_joint_error": "rms_joint_error",
        "max_joint_error": "max_joint_error",
        "tool_error": "tool_error",
        "box_error": "box_error",
        "horizon": "horizon",
        "reached": "reached",
        "instants_updated": "updated",
        "instants_modified": "modified",
        "saturated": "saturated",
        "peak_torque_ratio": "peak_torque_ratio",
        "wall_time": "wall_time",
    }
    out = {}
    for metric, attr in names.items():
        value = getattr(record, attr, None)
        if value is not None and math.isfinite(float(value)):
            out[metric] = float(value)
    return out


def _pad(values: np.ndarray | None, rows: int) -> np.ndarray | None:
    """``values`` (K, …) padded with NaN to ``rows`` rows (per-step data of K+1 samples)."""
    if values is None:
        return None
    arr = np.asarray(values, dtype=float)
    if arr.shape[0] >= rows:
        return arr[:rows]
    pad = np.full((rows - arr.shape[0], *arr.shape[1:]), np.nan)
    return np.concatenate([arr, pad])


class RunRecording:
    """The recording of one :func:`itnn_mujoco.training.runner.train` run: one call per trial.

    Args:
        recorder: Where it goes.
        torque_limit: τ_max per joint [N·m], (n,).
        threshold: The modification threshold T (None: not drawn).
        target: The place target [m], (3,), or None.
    """

    def __init__(
        self,
        recorder: Recorder,
        *,
        torque_limit: np.ndarray,
        threshold: float | None = None,
        target: np.ndarray | None = None,
    ) -> None:
        self.recorder = recorder
        self.torque_limit = np.array(torque_limit, dtype=float)
        self.threshold = threshold
        self.target = None if target is None else np.array(target, dtype=float)
        self._converged = False  # the previous trial reported "converged"

    def log_metrics(self, record: Any) -> None:
        """The per-iteration scalars of an :class:`~itnn_mujoco.training.result.IterationRecord`."""
        self.recorder.log_iteration(int(record.iteration), iteration_metrics(record))

    def log_trial_result(self, record: Any, report: Any, capture: Any | None) -> None:
        """Log one finished trial: its figures, its events and, with a capture, the trial.

        A ``converged`` event is logged when a streak of converged trials starts.

        Args:
            record: The trial's :class:`~itnn_mujoco.training.result.IterationRecord`.
            report: The controller's :class:`~itnn_mujoco.core.controller.TrialReport`
                (segmentation events, modification diagnostics per step).
            capture: The runner's :class:`~itnn_mujoco.training.runner.TrialCapture`
                (K+1 samples), or None for a trial not recorded in full.
        """
        i = int(record.iteration)
        rec = self.recorder
        self.log_metrics(record)
        events = list(getattr(report, "events", ()) or ())
        converged = any(ev.kind == "converged" for ev in events)
        for ev in events:
            if ev.kind == "converged" and self._converged:
                continue  # repeated by every trial after convergence: once is enough
            rec.log_event(i, int(ev.at), str(ev.kind), ev.describe())
        self._converged = converged
        if getattr(record, "fault", ""):
            rec.log_event(i, int(record.reached), "fault", str(record.fault))
        if capture is None:
            return
        rows = len(capture.t)
        box = np.asarray(capture.box, dtype=float)
        target = (
            self.target if self.target is not None and np.all(np.isfinite(self.target)) else None
        )
        rec.log_trial(
            i,
            np.asarray(capture.t, dtype=float),
            capture.q_des,
            capture.q,
            _pad(capture.torque, rows),
            torque_limit=self.torque_limit,
            body_xpos=capture.xpos,
            body_xquat=capture.xquat,
            tool_pos=capture.tool,
            tool_des=capture.tool_des,
            box_pos=box if np.any(np.isfinite(box)) else None,
            target_pos=target,
            sigma_min=_pad(getattr(report, "sigma_min", None), rows),
            threshold=self.threshold,
            bound=_pad(getattr(report, "bound", None), rows),
            absdet=_pad(getattr(report, "absdet", None), rows),
            p=_pad(getattr(report, "p", None), rows),
        )

    def close(self) -> None:
        """Finish the recording (see :meth:`Recorder.close`)."""
        self.recorder.close()

    def __enter__(self) -> RunRecording:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _short_joint_names(names: Sequence[str]) -> tuple[str, ...]:
    """Joint names without composer prefixes (``jaco_arm/joint_1`` → ``joint_1``) if unique."""
    short = tuple(n.rsplit("/", 1)[-1] for n in names)
    return short if len(set(short)) == len(short) else tuple(names)


def open_run_recording(
    path: str | Path,
    *,
    env: Any,
    task: Any,
    threshold: float | None,
    resume: bool = False,
    records: Sequence[Any] = (),
    iterations: int | None = None,
) -> RunRecording:
    """The recording of a training run in ``path`` (``runs/<name>/recording.rrd``).

    Used by :func:`itnn_mujoco.training.runner.train`. ``env`` gives the model, the
    trajectory (joint names, τ), the torque limits and the target; ``threshold``
    the modification threshold T (None: a controller without the modification).
    With ``resume`` the recording is continued after ``records`` (the
    checkpoint's trials, from which the run resumes): later data is dropped,
    and the iterations the recording lacks (lost in a crash between a
    checkpoint and a commit) are filled in from ``records``; ``iterations``
    is the run's planned trial count.
    """
    path = Path(path)
    records = list(records) if resume else []
    drop_from = len(records) if resume and records else None
    traj = env.trajectory
    name = getattr(task, "name", None)
    recorder = Recorder(
        path,
        run_name=f"{name} ({path.parent.name})" if name else path.parent.name,
        joint_names=_short_joint_names(traj.joint_names),
        tau=float(traj.tau),
        model=env.model,
        log_every=None,
        iterations=iterations if resume and records else None,
        resume=resume,
        drop_from=drop_from,
    )
    target = env.target_position() if hasattr(env, "target_position") else None
    run = RunRecording(
        recorder,
        torque_limit=np.asarray(env.torque_limits, dtype=float),
        threshold=threshold,
        target=target,
    )
    for record in records:
        if int(record.iteration) not in recorder.logged_iterations:
            run.log_metrics(record)
    return run
