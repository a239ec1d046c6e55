"""The per-iteration scalars and events waiting to be sent, sent in columns.

Metrics and events arrive one iteration at a time; sending each as a row
would cost a chunk per scalar, so they wait here until the recorder commits
(with every trial, at least every ``commit_interval`` seconds, and on close)
and go out as one column per series, the series on the same iterations in
one :class:`~.columns.Columns` batch (one call to Rerun for all of them).
The queue is built so that a Ctrl-C in the middle of a send loses nothing
and sends nothing twice: one entry per series (a metric and its log10 twin
are two), the entries of a batch leaving the queue once the batch is sent,
so close() sends just what was not sent yet.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from typing import Any

import numpy as np
import rerun as rr

from itnn_mujoco.training.recording.columns import Columns, send
from itnn_mujoco.training.recording.scene import entity_part

__all__ = ["MetricQueue"]

_Send = tuple[str, Any, np.ndarray, np.ndarray, bool]
"""(path, legend names, iterations, values (rows[, lines]), also stamped on `step`)"""

_LEVELS = {"fault": "ERROR", "error": "ERROR", "warning": "WARN", "warn": "WARN"}


class MetricQueue:
    """Pending ``metrics/<name>`` scalars and ``events/<kind>`` of a recording.

    Args:
        metric_views: Title → metric names of the error-decay views (the first
            view's first metric places the event markers).
        log_views: Titles of the views drawn as log10: their metrics are also
            sent as ``metrics/log10/<name>``.
        tau: Control period [s].
    """

    def __init__(
        self, metric_views: Mapping[str, Sequence[str]], log_views: Collection[str], tau: float
    ) -> None:
        self.metric_views = {k: tuple(v) for k, v in metric_views.items()}
        self.log_views = tuple(log_views)
        self.tau = float(tau)
        self._log_metrics = {
            entity_part(m, m) for t in self.log_views for m in self.metric_views.get(t, ())
        }
        self._pending_metrics: dict[str, list[tuple[int, float]]] = {}
        self._pending_events: list[tuple[int, int, str, str]] = []
        self._pending_series: dict[str, list[tuple[int, tuple[float, ...]]]] = {}
        self._series_names: dict[str, tuple[str, ...]] = {}
        self._sends: list[_Send] = []
        self._last_values: dict[int, float] = {}  # iteration → value of the first metric
        self._styled: set[str] = set()

    def add_metrics(self, i: int, metrics: Mapping[str, float]) -> None:
        """Queue iteration ``i``'s scalars."""
        first_view = next(iter(self.metric_views.values()), ())
        primary = next((m for m in first_view if m in metrics), next(iter(metrics), None))
        for name, value in metrics.items():
            part = entity_part(name, "metric")
            self._pending_metrics.setdefault(part, []).append((int(i), float(value)))
        if primary is not None:
            self._last_values[int(i)] = float(metrics[primary])

    def add_series(self, i: int, values: Mapping[str, Sequence[tuple[str, float]]]) -> None:
        """Queue iteration ``i``'s scalars of the trial views: path → ((legend name, value), …).

        One entity per view holds that view's per-iteration lines (one scalar
        column each, NaN for a figure the trial has not). Unlike the metrics
        these go on the ``iteration`` timeline only: the trial views they
        belong to plot per-step data against ``step``.
        """
        for path, pairs in values.items():
            names = tuple(name for name, _ in pairs)
            if self._series_names.setdefault(path, names) != names:
                raise ValueError(f"{path}: lines {names}: expected {self._series_names[path]}")
            row = tuple(float(v) for _, v in pairs)
            self._pending_series.setdefault(path, []).append((int(i), row))

    def add_event(self, i: int, step: int, kind: str, text: str) -> None:
        """Queue an event of iteration ``i`` at instant ``step``."""
        self._pending_events.append((int(i), int(step), str(kind), str(text)))

    def send(self, rec: rr.RecordingStream) -> None:
        """Send everything queued to ``rec``, in columns."""
        sends = []
        for part, rows in self._pending_metrics.items():
            its = np.asarray([r[0] for r in rows], dtype=np.int64)
            vals = np.asarray([r[1] for r in rows], dtype=np.float64)
            sends.append((f"metrics/{part}", part, its, vals, True))
            if part in self._log_metrics:
                ok = np.isfinite(vals) & (vals > 0)
                if np.any(ok):
                    sends.append((f"metrics/log10/{part}", part, its[ok], np.log10(vals[ok]), True))
        for path, series in self._pending_series.items():
            its = np.asarray([r[0] for r in series], dtype=np.int64)
            vals = np.asarray([r[1] for r in series], dtype=np.float64)  # (rows, lines)
            sends.append((path, list(self._series_names[path]), its, vals, False))
        self._sends.extend(sends)
        self._pending_metrics = {}
        self._pending_series = {}
        styles, styling = Columns(), []
        for path, name, *_ in self._sends:
            if path not in self._styled and path not in styling:
                styles.archetypes(path, rr.SeriesLines(names=name, widths=2.0))
                styling.append(path)
        batches, rest = [styles], self._sends
        while rest:  # one batch per index: a commit's rows share their iterations
            batch, taken = self._batch(rest)
            batches.append(batch)
            rest = [s for n, s in enumerate(rest) if n not in taken]
        send(rec, *batches)  # all of them in one call
        # dropped once sent: a Ctrl-C before leaves them queued for close() to send
        self._sends = []
        self._styled.update(styling)
        events, self._pending_events = self._pending_events, []
        by_kind: dict[str, list[tuple[int, int, str, str]]] = {}
        for ev in events:
            by_kind.setdefault(entity_part(ev[2], "event"), []).append(ev)
        for kind, evs in by_kind.items():
            self._send_events(rec, kind, evs)

    @staticmethod
    def _batch(sends: list[_Send]) -> tuple[Columns, set[int]]:
        """The series in ``sends`` on the first one's index, one batch; and their positions."""
        _, _, its, _, on_step = sends[0]
        idx = {"iteration": its, **({"step": its} if on_step else {})}  # metrics: also on step
        batch, taken, paths = Columns(idx), set(), set()
        for n, (path, _, its_n, vals, on_step_n) in enumerate(sends):
            same = on_step_n == on_step and np.array_equal(its_n, its)
            if same and path not in paths:
                batch.scalars(path, vals)
                taken.add(n)
                paths.add(path)
        return batch, taken

    def _send_events(
        self, rec: rr.RecordingStream, kind: str, evs: list[tuple[int, int, str, str]]
    ) -> None:
        its = np.asarray([e[0] for e in evs], dtype=np.int64)
        steps = np.asarray([e[1] for e in evs], dtype=np.int64)
        texts = [f"iteration {e[0]}, step {e[1]}: [{e[2]}] {e[3]}" for e in evs]
        levels = [_LEVELS.get(e[2].lower(), "INFO") for e in evs]
        rec.send_columns(
            f"events/{kind}",
            indexes=[
                rr.TimeColumn("iteration", sequence=its),
                rr.TimeColumn("step", sequence=steps),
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
