"""The Rerun recording of a training run: ``runs/<name>/recording.rrd``.

A :class:`Recorder` writes one Rerun recording per run; the runner's
:func:`open_run_recording` / :class:`RunRecording` feed it one call per
trial. What lands where (entity paths, timelines):

======================================  ==========================  ==========================
entity                                  timelines                   what
======================================  ==========================  ==========================
``scene/<body>/<geom>``                 static                      the model's visual geoms
``scene/<body>``                        static or ``step``,         body pose (per step for
                                        ``iteration``               moving bodies; final pose)
``scene/paths/{tool,box}``              ``step`` = 0, ``iteration`` paths of a logged trial
``metrics/<name>``,                     ``iteration`` (and ``step`` one scalar per iteration
``metrics/log10/<name>``                = iteration)                (log10 of the errors)
``metrics/markers/<kind>``              same                        events on the error curve
``events/<kind>``                       ``iteration``, ``step``     :class:`rerun.TextLog`
``heatmap/{error,joints,saturation}/``  ``iteration``, ``step`` = 0 one image row per trial,
``trial<i>``                                                        EVERY trial (see heatmap)
``trial/q/<joint>/{reference,it<i>}``   ``step``                    q_d(k), q(k) [rad]
``trial/error/<joint>/it<i>``           ``step``                    q_d − q [rad]
``trial/torque/<joint>/{it<i>,limit}``  ``step``                    τ(k), ±τ_max [N·m]
``trial/modification/<m>/it<i>``        ``step``                    σ_min, bound, |det|, p
``trial/learning/{dW,trF}/it<i>``       ``step``                    ‖ΔŴ(k)‖, tr F(k)
``trial/<view>/…/per_iteration``        ``iteration``               per-iteration scalars of
                                                                    each trial view, EVERY
                                                                    trial (peak requested
                                                                    torque, min σ_min, ‖ΔŴ‖ …)
======================================  ==========================  ==========================

Why these paths. Every logged trial keeps its own entities (``…/it<i>``),
so the trial views overlay the logged iterations on one ``step`` axis,
coloured from dim (early) to bright (late), each line named by its
iteration; the reference is a wide orange band under them. Rerun 0.41 plots
every view against the one timeline selected in the time panel, so each view
also holds scalars on ``iteration`` (and the metrics are stamped on ``step``
= iteration): whichever timeline is selected, no view is empty, and none
piles a trial's steps on one x. The 3D scene shares one path per body: on
``step`` it shows the latest logged trial, on ``iteration`` the final pose of
the last trial logged up to that iteration.

Modules: :mod:`.scene` (MuJoCo geoms and meshes), :mod:`.colors`,
:mod:`.blueprint` (the default layout), :mod:`.files` (one writer, crash-safe
publishing, reading back), :mod:`.columns` (many entities' columns built from
numpy and sent in one call), :mod:`.metrics` (scalars sent in columns),
:mod:`.heatmap`, :mod:`.trial` (a trial's data), :mod:`.recorder`,
:mod:`.run` (the runner's glue), :mod:`.viewer` (live serving, ``itnn view``).
"""

from itnn_mujoco.training.recording.blueprint import (
    DEFAULT_LOG_VIEWS,
    DEFAULT_METRIC_VIEWS,
    blueprint_views,
    default_blueprint,
)
from itnn_mujoco.training.recording.colors import iteration_color
from itnn_mujoco.training.recording.files import read_rows
from itnn_mujoco.training.recording.recorder import LiveServer, Recorder, should_log_trial
from itnn_mujoco.training.recording.run import (
    RunRecording,
    iteration_metrics,
    open_run_recording,
)
from itnn_mujoco.training.recording.scene import (
    GeomVisual,
    entity_part,
    eye_for,
    mesh_arrays,
    scene_geoms,
)

__all__ = [
    "DEFAULT_LOG_VIEWS",
    "DEFAULT_METRIC_VIEWS",
    "GeomVisual",
    "LiveServer",
    "Recorder",
    "RunRecording",
    "blueprint_views",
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
