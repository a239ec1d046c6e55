"""The runner's recording: one call per trial of a training run.

:func:`open_run_recording` builds the :class:`~.recorder.Recorder` of a run
from its environment, task and configuration (resuming it if asked);
:class:`RunRecording` turns a trial's figures, the controller's report and
the runner's capture into recorder calls.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.core.retraction import describe
from itnn_mujoco.training.recording.recorder import LiveServer, Recorder

__all__ = ["RunRecording", "iteration_metrics", "open_run_recording"]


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
        q_des: The desired joint positions [rad], (N+1, n): with the report's
            states they give every trial's error per joint for the heat map.
    """

    def __init__(
        self,
        recorder: Recorder,
        *,
        torque_limit: np.ndarray,
        threshold: float | None = None,
        target: np.ndarray | None = None,
        q_des: np.ndarray | None = None,
    ) -> None:
        self.recorder = recorder
        self.q_des = None if q_des is None else np.asarray(q_des, dtype=float)
        self.torque_limit = np.array(torque_limit, dtype=float)
        self.threshold = threshold
        self.target = None if target is None else np.array(target, dtype=float)
        self._converged = False  # the previous trial reported "converged"

    def log_metrics(self, record: Any) -> None:
        """The per-iteration scalars of an :class:`~itnn_mujoco.training.result.IterationRecord`."""
        self.recorder.log_iteration(int(record.iteration), iteration_metrics(record))

    def log_every_trial(self, i: int, report: Any) -> None:
        """Trial ``i``'s heat-map rows and the trial views' per-iteration scalars.

        From the controller's report (every trial has one, whatever the
        controller): the error per sample is what the controller measured,
        per joint |q_d,j − q_j| and their maximum (the NN's segmentation
        measure); saturation is where the applied torque differs from the
        requested (the loop's ``u_requested``). The modification and learning
        figures where the report has them (the NN controller's).
        """
        x = getattr(report, "x", None)
        if x is None or self.q_des is None:
            return  # no states in the report: nothing per step to draw
        rec = self.recorder
        K = int(report.reached)
        n = len(rec.joint_parts)
        u = np.asarray(report.u, dtype=float)
        u_req = getattr(report, "u_requested", None)
        u_req = None if u_req is None else np.asarray(u_req, dtype=float)
        e = np.abs(self.q_des[: K + 1] - np.asarray(x, dtype=float)[: K + 1, :n])  # (K+1, n)
        rec.log_heatmap_row(
            i,
            e.max(axis=1),  # the segmentation's measure: max over the joints
            joint_error=e,
            saturated=None if u_req is None else np.any(u_req != u, axis=1),
            horizon=int(report.horizon),
            events=[(str(ev.kind), int(ev.at)) for ev in getattr(report, "events", ()) or ()],
        )
        nan = float("nan")
        s: dict[str, list[tuple[str, float]]] = {}
        for j, part in enumerate(rec.joint_parts):
            if K:
                rms = float(np.sqrt(np.mean(e[1:, j] ** 2)))
                s[f"trial/q/{part}/per_iteration"] = [("RMS e_j [rad]", rms)]
                s[f"trial/error/{part}/per_iteration"] = [
                    ("max |e_j| [rad]", float(e[1:, j].max()))
                ]
            s[f"trial/torque/{part}/per_iteration"] = [
                (
                    "peak |τ| requested",
                    float(np.abs(u_req[:, j]).max()) if K and u_req is not None else nan,
                ),
                ("peak |τ| applied", float(np.abs(u[:, j]).max()) if K else nan),
                ("τ_max", float(self.torque_limit[j])),
            ]

        def stat(arr: Any, how: Any) -> float:
            return float(how(arr)) if arr is not None and len(arr) else nan

        mod = "trial/modification"
        if getattr(report, "sigma_min", None) is not None:  # the NN's modification
            T = float(self.threshold) if self.threshold is not None else nan
            s[f"{mod}/sigma_min/per_iteration"] = [
                ("min σ_min", stat(report.sigma_min, np.min)),
                ("threshold T", T),
            ]
            s[f"{mod}/bound/per_iteration"] = [
                ("max bound", stat(getattr(report, "bound", None), np.max)),
                ("min |det|", stat(getattr(report, "absdet", None), np.min)),
            ]
            modified = float(getattr(report, "n_modified", 0))
            s[f"{mod}/p/per_iteration"] = [("instants modified", modified)]
        dW = getattr(report, "dW", None)
        if dW is not None:  # the NN's update and gains
            s["trial/learning/dW/per_iteration"] = [("‖ΔŴ‖", float(np.sqrt(np.sum(dW**2))))]
            s["trial/learning/trF/per_iteration"] = [
                ("mean tr F", stat(getattr(report, "trace_F", None), np.mean))
            ]
        rec.log_trial_scalars(i, s)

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
        if capture is not None:  # sent first: Rerun's writer encodes it while the rest is built
            rows = len(capture.t)
            box = np.asarray(capture.box, dtype=float)
            target = self.target
            if target is not None and not np.all(np.isfinite(target)):
                target = None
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
                dW=_pad(getattr(report, "dW", None), rows),
                trace_F=_pad(getattr(report, "trace_F", None), rows),
                commit=False,
            )
        self.log_every_trial(i, report)
        events = list(getattr(report, "events", ()) or ())
        converged = any(ev.kind == "converged" for ev in events)
        for ev in events:
            if ev.kind == "converged" and self._converged:
                continue  # repeated by every trial after convergence: once is enough
            rec.log_event(i, int(ev.at), str(ev.kind), ev.describe())
        self._converged = converged
        retracted = getattr(report, "retracted", None)
        if retracted is not None and np.any(retracted):
            ks = np.flatnonzero(retracted)
            rec.log_event(i, int(ks[0]), "retraction", describe(ks))
        if getattr(record, "fault", ""):
            rec.log_event(i, int(record.reached), "fault", str(record.fault))
        if capture is not None:
            rec.commit()  # the trial in full, with its figures: published together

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
    live: LiveServer | None = None,
) -> RunRecording:
    """The recording of a training run in ``path`` (``runs/<name>/recording.rrd``).

    Used by :func:`itnn_mujoco.training.runner.train`. ``env`` gives the model, the
    trajectory (joint names, τ), the torque limits and the target; ``threshold``
    the modification threshold T (None: a controller without the modification);
    ``task`` its name and the segmentation bounds Ω, Ω_D that frame the heat
    maps' colours. With ``resume`` the recording is continued after ``records``
    (the checkpoint's trials, from which the run resumes): later data is
    dropped, and the iterations the recording lacks (lost in a crash between a
    checkpoint and a commit) are filled in from ``records``. ``iterations`` is
    the run's planned trial count (colours, heat-map rows); ``live`` serves the
    recording over gRPC as it is written.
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
        iterations=iterations,
        resume=resume,
        drop_from=drop_from,
        heatmap_range=_heatmap_range(getattr(task, "controller", None)),
        live=live,
    )
    target = env.target_position() if hasattr(env, "target_position") else None
    run = RunRecording(
        recorder,
        torque_limit=np.asarray(env.torque_limits, dtype=float),
        threshold=threshold,
        target=target,
        q_des=getattr(traj, "q", None),
    )
    for record in records:
        if int(record.iteration) not in recorder.logged_iterations:
            run.log_metrics(record)
    if records:  # resumed within a streak of converged trials: its event is logged already
        run._converged = any(_CONVERGED in str(ev) for ev in records[-1].events or ())
    return run


_CONVERGED = "full horizon within Ω_D"  # how a "converged" Event describes itself


def _heatmap_range(config: Any) -> tuple[float, float]:
    """log10 |e| of the heat maps' colour scale: from 100 × below Ω_D up to Ω.

    The segmentation's bounds frame what matters: errors near Ω stop a trial,
    errors below Ω_D let training extend; without them, 10⁻⁵ … 1 rad.
    """
    seg = getattr(config, "segments", None)
    omega, omega_d = getattr(seg, "omega", None), getattr(seg, "omega_d", None)
    if omega and omega_d and 0 < omega_d < omega:
        return (math.log10(omega_d) - 2.0, math.log10(omega))
    return (-5.0, 0.0)
