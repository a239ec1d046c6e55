"""Regression tests on error decay, for pytest: train a task, check it against a stored reference.

::

    from itnn_mujoco.testing import check_decay

    def test_two_link_still_decays():
        check_decay("two_link", "tests/data/decay/two_link.toml", iterations=20)

:func:`check_decay` trains ``iterations`` trials of a task (in memory: no
run folder, no recording), checks the curve against the reference with the
reference's bands (:mod:`itnn_mujoco.training.reference`) and raises
``AssertionError`` with the table, and a picture of where the run fell
outside, when it does not pass. ``ITNN_UPDATE_REFERENCES=1`` (or
``update=True``) writes the reference from the run instead (snapshot-testing
style), keeping the bands of an existing file; a missing reference fails
with the hint to do so.

The ``decay_check`` fixture (registered through the ``pytest11`` entry point
when this package is installed) is the same function with the picture put
into the test's ``tmp_path``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["UPDATE_ENV", "check_decay", "decay_check", "train_curve", "update_requested"]

UPDATE_ENV = "ITNN_UPDATE_REFERENCES"
"""Set to 1 to (re)write the references instead of checking against them."""


def update_requested() -> bool:
    """Whether ``ITNN_UPDATE_REFERENCES`` asks for the references to be rewritten."""
    return os.environ.get(UPDATE_ENV, "").strip().lower() in ("1", "true", "yes", "on")


def train_curve(
    task: Any,
    iterations: int,
    *,
    controller: str = "nn",
    scheme: str | None = None,
    overrides: Sequence[str] = (),
    seed: int = 0,
    gains: dict[str, Any] | None = None,
) -> Any:
    """Train ``iterations`` trials of ``task`` (a shipped name, a file or a TaskSpec) as
    ``itnn train`` would, in memory; the :class:`~itnn_mujoco.training.reference.DecayCurve`.

    ``scheme``: ``"tuned"`` or ``"paper"`` (default: the task's own); ``overrides``:
    ``--set`` items, e.g. ``["controller.c=0.4"]``.
    """
    from itnn_mujoco.controllers.registry import resolve
    from itnn_mujoco.testbed.overrides import apply_overrides
    from itnn_mujoco.testbed.task import TaskSpec, load_task
    from itnn_mujoco.training.reference import DecayCurve
    from itnn_mujoco.training.runner import RunSettings, train

    spec = task if isinstance(task, TaskSpec) else load_task(task)
    spec = apply_overrides(spec, list(overrides))
    cfg = spec.controller.for_scheme(scheme) if scheme else spec.controller
    kind = resolve(controller)
    settings = RunSettings(
        iterations=iterations,
        scheme=scheme or "tuned",
        seed=seed,
        record=False,
        final_eval=False,
        plot=False,
    )
    result = train(spec, cfg, settings, controller=kind.name, gains=gains)
    return DecayCurve.from_result(result, spec, kind.name)


def check_decay(
    task: Any,
    reference: str | Path,
    *,
    iterations: int | None = None,
    controller: str = "nn",
    scheme: str | None = None,
    overrides: Sequence[str] = (),
    seed: int = 0,
    gains: dict[str, Any] | None = None,
    update: bool | None = None,
    report_dir: str | Path | None = None,
) -> Any:
    """Train ``task`` and check its error decay against the reference file ``reference``.

    Args:
        task: a shipped task name, a task file or a TaskSpec.
        reference: the reference file (TOML, ``itnn reference``'s format).
        iterations: trials to train (default: the reference's count; required to
            write a new reference).
        controller, scheme, overrides, seed, gains: the run (as ``itnn train``).
        update: write the reference from this run instead of checking (default:
            ``ITNN_UPDATE_REFERENCES``).
        report_dir: where a failed check's picture goes (default: the temp folder).

    Returns:
        the :class:`~itnn_mujoco.training.decay_check.CheckResult` (passed), or None
        after writing the reference.

    Raises:
        AssertionError: outside a band (the message holds the table and the
            picture's path), or no reference to check against.
        ConfigError: a bad reference file, one of another task, too few trials.
    """
    from itnn_mujoco.training.decay_check import check
    from itnn_mujoco.training.reference import Bands, Reference, load_reference, write_reference

    path = Path(reference)
    update = update_requested() if update is None else update
    existing = load_reference(path) if path.is_file() else None
    if iterations is None:
        if existing is None:
            raise AssertionError(
                f"{path}: no reference, and no iterations to train one: pass iterations= "
                f"and run with {UPDATE_ENV}=1 to write it"
            )
        iterations = existing.curve.trials
    if not update and existing is None:
        raise AssertionError(
            f"{path}: no reference; run the test with {UPDATE_ENV}=1 to write it from this run"
        )
    curve = train_curve(
        task,
        iterations,
        controller=controller,
        scheme=scheme,
        overrides=overrides,
        seed=seed,
        gains=gains,
    )
    if update:
        bands = existing.bands if existing is not None else Bands()
        write_reference(
            Reference(curve, bands),
            path,
            made_from=(
                f"itnn_mujoco.testing.check_decay with {UPDATE_ENV}=1 "
                f"({curve.task}, {curve.trials} trials, seed {seed})"
            ),
        )
        return None
    result = check(curve, existing)
    if result.passed:
        return result
    folder = Path(report_dir) if report_dir is not None else Path(tempfile.gettempdir())
    png = result.plot(folder / f"decay_check-{path.stem}.png")
    lines = [
        result.summary(),
        result.table(),
        *(f"  outside: {v.describe()}" for v in result.violations[:5]),
        f"  picture: {png}",
        f"  (if the new curve is right: {UPDATE_ENV}=1 rewrites {path})",
    ]
    raise AssertionError("\n".join(lines))


try:  # the fixture, when pytest is there (this module is also a pytest11 plugin)
    import pytest

    @pytest.fixture
    def decay_check(tmp_path: Path) -> Any:
        """:func:`check_decay` with a failed check's picture in the test's ``tmp_path``."""

        def run(task: Any, reference: str | Path, **kw: Any) -> Any:
            kw.setdefault("report_dir", tmp_path)
            return check_decay(task, reference, **kw)

        return run

except ImportError:  # pragma: no cover - pytest is a test dependency only
    pass
