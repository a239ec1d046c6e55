"""itnn_mujoco: singularity-free iterative-training NN controller and a MuJoCo testbed.

The algorithm core (:mod:`basis`, :mod:`network`, :mod:`identification`,
:mod:`modification`, :mod:`law`, :mod:`segmentation`, :mod:`controller`)
works on arrays and imports no MuJoCo. ``import itnn_mujoco`` itself imports
nothing heavy: the configs below load when first used.
"""

from typing import Any

from itnn_mujoco.errors import (
    CheckpointError,
    ConfigError,
    ItnnError,
    ModelError,
    PlanningError,
    RecordingError,
    SimulationError,
    SingularCouplingError,
)

__version__ = "0.1.0"

__all__ = [
    "BasisConfig",
    "CheckpointError",
    "ConfigError",
    "ControllerConfig",
    "ItnnError",
    "ModelError",
    "PlanningError",
    "RecordingError",
    "SegmentConfig",
    "SimulationError",
    "SingularCouplingError",
]


_CONFIGS = ("BasisConfig", "ControllerConfig", "SegmentConfig")


def __getattr__(name: str) -> Any:
    """The configs, imported when first asked for: importing the package (and so
    ``itnn --help``) costs no numpy."""
    if name in _CONFIGS:
        from itnn_mujoco.core import config

        return getattr(config, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
