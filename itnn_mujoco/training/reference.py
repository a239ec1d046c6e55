"""Error-decay references: what a run's learning curve was, and whether a later run still decays.

A reference (``itnn reference RUN -o decay.toml``) is a small TOML file made
from one run: the task it ran (name and an identity digest), the controller,
the trial count, the per-trial RMS and max joint error (rad), the converged
trial and the late figures, and the *bands* a later run is checked within
(``itnn check RUN decay.toml``,
:func:`itnn_mujoco.training.decay_check.check`). Bit identity is the wrong test
for a learning run on another CPU, BLAS or MuJoCo patch version; these bands
are made for learning curves (docs/regression.md says what they tolerate and
what they catch):

* ``converged_within = k``: the run converges (every later trial full and
  within Ω_D) at most k trials after the reference did (when the reference
  converged);
* ``late_factor = f``: its late RMS (median RMS of the full trials among the
  last 15) is at most f × the reference's;
* the curve: at every trial i, the run's RMS (and max) error, as a running
  minimum over ``smoothing`` trials, stays under the *envelope*
  ``curve_factor × ref(i) + curve_floor``, where ref(i) is the reference's
  running minimum, worst of trials i − ``curve_lag`` … i (a run may learn
  ``curve_lag`` trials later); ``max_factor`` / ``max_floor`` for the max error.

A trial that is not full (cut short by the controller or a fault) counts as
an infinite error in the run's curve (in the reference, as its own figure):
it is outside every envelope whose reference trial was full.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from itnn_mujoco.errors import MISSING, ConfigError
from itnn_mujoco.training.figures import LATE_TRIALS, converged_iteration, late_error

__all__ = [
    "FORMAT",
    "Bands",
    "DecayCurve",
    "Reference",
    "fmt",
    "load_reference",
    "task_identity",
    "write_reference",
]

FORMAT = 1
"""The reference file's format version."""


@dataclasses.dataclass(frozen=True)
class Bands:
    """How far a later run may fall from the reference (see the module docstring).

    The defaults were measured on the shipped tasks (docs/regression.md): they
    pass runs under other thread counts and tiny perturbations of a setting,
    and fail a run whose learning is slowed.
    """

    converged_within: int = 3
    late_factor: float = 2.0
    curve_factor: float = 3.0
    curve_floor: float = 1e-5  # rad
    max_factor: float = 3.0
    max_floor: float = 1e-4  # rad
    curve_lag: int = 1
    smoothing: int = 3

    def __post_init__(self) -> None:
        for name in ("converged_within", "curve_lag"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"bands.{name}", v, "an integer ≥ 0")
        if isinstance(self.smoothing, bool) or not isinstance(self.smoothing, int):
            raise ConfigError("bands.smoothing", self.smoothing, "an integer ≥ 1")
        if self.smoothing < 1:
            raise ConfigError("bands.smoothing", self.smoothing, "an integer ≥ 1")
        for name in ("late_factor", "curve_factor", "max_factor"):
            v = getattr(self, name)
            if not (_number(v) and v >= 1):
                raise ConfigError(f"bands.{name}", v, "a number ≥ 1")
        for name in ("curve_floor", "max_floor"):
            v = getattr(self, name)
            if not (_number(v) and v >= 0):
                raise ConfigError(f"bands.{name}", v, "a number ≥ 0 (rad)")


_BAND_DOC = {
    "converged_within": "trials the run may converge after the reference",
    "late_factor": "late RMS at most this × the reference's",
    "curve_factor": "RMS curve under this × the reference's running minimum + curve_floor",
    "curve_floor": "rad, absolute allowance of the RMS curve",
    "max_factor": "max-error curve under this × the reference's + max_floor",
    "max_floor": "rad, absolute allowance of the max-error curve",
    "curve_lag": "trials the run's curve may lag the reference's",
    "smoothing": "running minimum over this many trials, both curves",
}
"""What each band is, for the reference file's comments."""


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def task_identity(task_spec: dict[str, Any]) -> str:
    """A digest of what a task *is*, apart from the controller's settings: its mapping
    without the ``[controller]`` table and its name, with every file it names replaced by
    the file's name and content digest, and every folder by its name and a digest of its
    files (two clones, or two machines, give the same one: no absolute path enters it)."""

    def norm(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: norm(x) for k, x in sorted(v.items())}
        if isinstance(v, list | tuple):
            return [norm(x) for x in v]
        if isinstance(v, str) and ("/" in v or "\\" in v):
            p = Path(v)
            if p.is_file():
                return f"{p.name}:{hashlib.sha256(p.read_bytes()).hexdigest()[:16]}"
            if p.is_dir():  # an asset folder: its files' relative names and contents
                h = hashlib.sha256()
                for f in sorted(q for q in p.rglob("*") if q.is_file()):
                    h.update(f.relative_to(p).as_posix().encode())
                    h.update(hashlib.sha256(f.read_bytes()).digest())
                return f"{p.name}/:{h.hexdigest()[:16]}"
        return v

    doc = {k: v for k, v in task_spec.items() if k not in ("controller", "name")}
    text = json.dumps(norm(doc), sort_keys=True, default=str)
    return "sha256:" + hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class DecayCurve:
    """A run's learning curve and what identifies it (from a run folder or a result).

    Attributes:
        task, identity: the task's name and :func:`task_identity`.
        controller, scheme: what ran.
        rms, max: (trials,) RMS and max joint error per trial (rad).
        full: (trials,) the trial ran the full horizon.
        converged: the converged trial (None: never).
        omega_d: the Ω_D of ``converged``.
        source: where it was read (a run folder; for messages).
    """

    task: str
    identity: str
    controller: str
    scheme: str
    rms: np.ndarray
    max: np.ndarray
    full: np.ndarray
    converged: int | None
    omega_d: float
    source: str = ""

    @property
    def trials(self) -> int:
        return int(self.rms.shape[0])

    @property
    def late_rms(self) -> float:
        return _late(self.rms, self.full)

    @property
    def late_max(self) -> float:
        return _late(self.max, self.full)

    def head(self, trials: int) -> DecayCurve:
        """The first ``trials`` trials (their converged trial recomputed)."""
        recs = [
            _Rec(i, bool(f), float(m))
            for i, (f, m) in enumerate(zip(self.full, self.max, strict=True))
        ]
        conv = converged_iteration(recs[:trials], self.omega_d)
        return dataclasses.replace(
            self,
            rms=self.rms[:trials],
            max=self.max[:trials],
            full=self.full[:trials],
            converged=conv,
        )

    @classmethod
    def from_records(
        cls,
        records: Sequence[Any],
        *,
        task_spec: dict[str, Any],
        controller: str,
        scheme: str,
        omega_d: float,
        source: str = "",
    ) -> DecayCurve:
        """From a run's :class:`~itnn_mujoco.training.result.IterationRecord` list."""
        return cls(
            task=str(task_spec.get("name", "")),
            identity=task_identity(task_spec),
            controller=controller,
            scheme=scheme,
            rms=np.array([r.rms_joint_error for r in records], float),
            max=np.array([r.max_joint_error for r in records], float),
            full=np.array([bool(r.full) for r in records], bool),
            converged=converged_iteration(records, omega_d),
            omega_d=float(omega_d),
            source=source,
        )

    @classmethod
    def from_result(cls, result: Any, task: Any, controller: str = "nn") -> DecayCurve:
        """From a :class:`~itnn_mujoco.training.result.TrainingResult` of ``task``."""
        return cls.from_records(
            result.records,
            task_spec=task.to_mapping(),
            controller=controller,
            scheme=result.scheme,
            omega_d=result.omega_d,
        )

    @classmethod
    def from_run(cls, run_dir: str | Path) -> DecayCurve:
        """From a run folder's ``summary.json`` (``itnn train``, a sweep's cell).

        Raises:
            ConfigError: no such folder, no readable summary, one without its task.
        """
        from itnn_mujoco.training.result import IterationRecord

        folder = Path(run_dir)
        path = folder / "summary.json"
        if not folder.is_dir():
            raise ConfigError("RUN", str(folder), "a run folder written by itnn train")
        try:
            doc = json.loads(path.read_text())
        except OSError:
            raise ConfigError("RUN", str(folder), "a run folder with its summary.json") from None
        except ValueError as exc:
            raise ConfigError("<file>", str(path), f"valid JSON ({exc})", path) from None
        if not isinstance(doc, dict) or "task_spec" not in doc or "records" not in doc:
            raise ConfigError(
                "task_spec", MISSING, "a summary written by this itnn (with task_spec)", path
            )
        try:
            records = [IterationRecord.from_mapping(r) for r in doc["records"]]
            omega = (doc.get("task_spec", {}).get("controller", {}).get("segments", {}) or {}).get(
                "omega_d"
            )
            if omega is None:
                from itnn_mujoco.testbed.task import task_from_mapping

                omega = task_from_mapping(doc["task_spec"]).controller.segments.omega_d
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError("records", "…", f"complete trial records ({exc})", path) from None
        return cls.from_records(
            records,
            task_spec=doc["task_spec"],
            controller=str(doc.get("controller", "nn")),
            scheme=str(doc.get("scheme", "")),
            omega_d=float(omega),
            source=str(folder),
        )


@dataclasses.dataclass(frozen=True)
class _Rec:  # what converged_iteration reads
    iteration: int
    full: bool
    max_joint_error: float


def _late(values: np.ndarray, full: np.ndarray) -> float:
    recs = [_LateRec(bool(f), float(v)) for f, v in zip(full, values, strict=True)]
    median = late_error(recs, LATE_TRIALS).median
    return math.nan if median is None else float(median)


@dataclasses.dataclass(frozen=True)
class _LateRec:  # what late_error reads (the figure in its rms field)
    full: bool
    rms_joint_error: float


@dataclasses.dataclass(frozen=True)
class Reference:
    """A stored reference: the curve it was made from and its bands."""

    curve: DecayCurve
    bands: Bands = Bands()
    source: str = ""


# ------------------------------------------------------------------ the file
def fmt(v: float) -> str:
    """A figure as the reference file writes it (6 significant digits; nan, inf)."""
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return f"{v:.6g}" if "e" in f"{v:.6g}" or "." in f"{v:.6g}" else f"{v:.6g}.0"


def _array(values: Sequence[float], per_line: int = 6) -> str:
    items = [fmt(float(v)) for v in values]
    lines = [", ".join(items[i : i + per_line]) for i in range(0, len(items), per_line)]
    return "[\n  " + ",\n  ".join(lines) + ",\n]" if lines else "[]"


def reference_text(ref: Reference, *, made_from: str = "") -> str:
    """The TOML text of a reference (what :func:`write_reference` writes)."""
    c, b = ref.curve, ref.bands
    conv = (
        f"converged_trial = {c.converged}"
        if c.converged is not None
        else ("# converged_trial: the run never converged (no band on it)")
    )
    lines = [
        "# An error-decay reference (itnn_mujoco): `itnn check RUN THIS.toml` checks a later",
        "# run against it; docs/regression.md explains the bands.",
        *([f"# made by {made_from}"] if made_from else []),
        f"format = {FORMAT}",
        "",
        "[task]",
        f"name = {json.dumps(c.task)}",
        f"identity = {json.dumps(c.identity)}  # the task without its [controller] table",
        f"controller = {json.dumps(c.controller)}",
        f"scheme = {json.dumps(c.scheme)}",
        f"trials = {c.trials}",
        f"omega_d = {fmt(c.omega_d)}  # rad, the precision of converged_trial",
        "",
        "[figures]",
        conv,
        f"late_rms = {fmt(c.late_rms)}  # rad, median RMS of the full trials among the last "
        f"{LATE_TRIALS}",
        f"late_max = {fmt(c.late_max)}  # rad, median max error of the same",
        "",
        "[bands]  # edit to taste; the defaults are in docs/regression.md",
    ]
    for f in dataclasses.fields(Bands):
        v = getattr(b, f.name)
        text = str(v) if isinstance(v, int) else fmt(v)
        lines.append(f"{f.name} = {text}  # {_BAND_DOC[f.name]}")
    lines += [
        "",
        "[curve]  # per trial, rad; full = the trial ran the whole horizon",
        f"rms = {_array(c.rms)}",
        f"max = {_array(c.max)}",
        "full = [" + ", ".join("true" if f else "false" for f in c.full) + "]",
        "",
    ]
    return "\n".join(lines)


def write_reference(ref: Reference, path: str | Path, *, made_from: str = "") -> Path:
    """Write ``ref`` to ``path`` atomically (a crash leaves the old file or the new one)."""
    from itnn_mujoco.atomic import atomic_open

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = reference_text(ref, made_from=made_from)
    with atomic_open(path, "w", encoding="utf-8") as fh:
        fh.write(text)
    return path


def _get(table: dict, key: str, kind: Any, expected: str, src: Path, prefix: str) -> Any:
    if key not in table:
        raise ConfigError(f"{prefix}{key}", MISSING, expected, src)
    v = table[key]
    ok = isinstance(v, kind) and not (isinstance(v, bool) and bool not in _tuple(kind))
    if not ok:
        raise ConfigError(f"{prefix}{key}", v, expected, src)
    return v


def _tuple(kind: Any) -> tuple:
    return kind if isinstance(kind, tuple) else (kind,)


def load_reference(path: str | Path) -> Reference:
    """Read a reference file.

    Raises:
        ConfigError: no such file, not TOML, a missing key or a wrong type (the
            message names the file, the key, the value and what was expected).
    """
    src = Path(path)
    try:
        data = tomllib.loads(src.read_text())
    except FileNotFoundError:
        raise ConfigError("reference", str(src), "an existing reference file (TOML)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError("<file>", str(src), f"a readable TOML file ({exc})", src) from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError("<file>", str(src), f"valid TOML ({exc})", src) from None
    fmt = _get(data, "format", int, f"format = {FORMAT}", src, "")
    if fmt != FORMAT:
        raise ConfigError("format", fmt, f"{FORMAT} (this itnn's reference format)", src)
    num = (int, float)
    task = _get(data, "task", dict, "a [task] table", src, "")
    name = _get(task, "name", str, "the task's name (a string)", src, "task.")
    ident = _get(task, "identity", str, "the task's identity (a string)", src, "task.")
    ctrl = _get(task, "controller", str, "the controller's name (a string)", src, "task.")
    scheme = _get(task, "scheme", str, "a string", src, "task.")
    trials = _get(task, "trials", int, "an integer ≥ 1", src, "task.")
    if trials < 1:
        raise ConfigError("task.trials", trials, "an integer ≥ 1", src)
    omega = _get(task, "omega_d", num, "a number > 0 (rad)", src, "task.")
    figs = _get(data, "figures", dict, "a [figures] table", src, "")
    conv = figs.get("converged_trial")
    if conv is not None and (isinstance(conv, bool) or not isinstance(conv, int) or conv < 0):
        raise ConfigError("figures.converged_trial", conv, "an integer ≥ 0 (or no key)", src)
    curve_t = _get(data, "curve", dict, "a [curve] table", src, "")
    arrays = {}
    for key, kind in (("rms", num), ("max", num), ("full", bool)):
        v = _get(curve_t, key, list, f"a list of {trials} values", src, "curve.")
        if len(v) != trials or not all(
            isinstance(x, kind) and (kind is bool or not isinstance(x, bool)) for x in v
        ):
            what = "true/false" if kind is bool else "numbers (rad)"
            raise ConfigError(f"curve.{key}", v, f"a list of {trials} {what} (task.trials)", src)
        arrays[key] = np.array(v, bool if kind is bool else float)
    bands_t = data.get("bands", {})
    if not isinstance(bands_t, dict):
        raise ConfigError("bands", bands_t, "a [bands] table", src)
    names = {f.name for f in dataclasses.fields(Bands)}
    bad = sorted(set(bands_t) - names)
    if bad:
        raise ConfigError(f"bands.{bad[0]}", bands_t[bad[0]], "one of " + ", ".join(names), src)
    try:
        bands = Bands(**bands_t)
    except ConfigError as exc:
        raise ConfigError(exc.key, exc.value, exc.expected, src) from None
    recs = [
        _Rec(i, bool(f), float(m))
        for i, (f, m) in enumerate(zip(arrays["full"], arrays["max"], strict=True))
    ]
    curve = DecayCurve(
        task=name,
        identity=ident,
        controller=ctrl,
        scheme=scheme,
        rms=arrays["rms"],
        max=arrays["max"],
        full=arrays["full"],
        converged=conv if conv is not None else converged_iteration(recs, float(omega)),
        omega_d=float(omega),
        source=str(src),
    )
    return Reference(curve, bands, str(src))
