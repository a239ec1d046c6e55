"""The project's one error hierarchy.

Every error a user can cause derives from :class:`ItnnError`. The command line
prints these as one message (no traceback) and exits with
:data:`EXIT_BAD_INPUT`; anything else is a failure of the program itself.

Messages follow one pattern: *where* (file and key), *what* (the value) and
*what was expected*::

    tasks/jaco.toml: [controller] c = 1.5: expected a number in (0, 1)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAILURE",
    "CheckpointError",
    "ClusterError",
    "ConfigError",
    "ItnnError",
    "ModelError",
    "PlanningError",
    "RecordingError",
    "SimulationError",
    "SingularCouplingError",
]

EXIT_BAD_INPUT = 2
"""Exit code for bad input (task file, command-line option, checkpoint)."""
EXIT_FAILURE = 1
"""Exit code for a failure that is not the user's input."""


class ItnnError(Exception):
    """Base class of every error raised on purpose by itnn_mujoco."""


def _fmt_value(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


class ConfigError(ItnnError, ValueError):
    """A setting has a wrong name, type or value.

    Args:
        key: Dotted name of the setting, e.g. ``"controller.c"``.
        value: The offending value (``MISSING`` for an absent key).
        expected: What would have been accepted, in words.
        source: The file (or ``"command line"``) the setting came from.
    """

    def __init__(
        self,
        key: str,
        value: Any,
        expected: str,
        source: str | Path | None = None,
    ) -> None:
        self.key = key
        self.value = value
        self.expected = expected
        self.source = str(source) if source is not None else None
        where = f"{self.source}: " if self.source else ""
        if value is MISSING:
            msg = f"{where}{key} is missing: expected {expected}"
        else:
            msg = f"{where}{key} = {_fmt_value(value)}: expected {expected}"
        super().__init__(msg)


class _Missing:
    def __repr__(self) -> str:
        return "<missing>"


MISSING: Any = _Missing()
"""Sentinel for a required key that is absent."""


class ModelError(ItnnError):
    """An MJCF model is missing, does not compile, or lacks what the task needs."""


class PlanningError(ItnnError):
    """A trajectory cannot be planned (unreachable waypoint, limits violated)."""


class SimulationError(ItnnError):
    """The physics became invalid (NaN, infinite, MuJoCo instability warning)."""


class SingularCouplingError(ItnnError, ArithmeticError):
    """The estimated coupling matrix cannot be inverted (law (11) without modification).

    Attributes:
        k: The control instant.
        sigma: Singular values of the coupling matrix, largest first.
    """

    def __init__(self, k: int, sigma: Any) -> None:
        self.k = k
        self.sigma = sigma
        super().__init__(
            f"coupling matrix at instant k={k} is singular (smallest singular value "
            f"{float(min(sigma)):.3g}): law (11) cannot compute a control; "
            "enable the modification (controller.modification = true)"
        )


class CheckpointError(ItnnError):
    """A checkpoint is missing, unreadable or belongs to another task."""


class RecordingError(ItnnError):
    """A Rerun recording cannot be written or read."""


class ClusterError(ItnnError):
    """A Ray cluster cannot be reached, or refuses this machine (its token)."""
