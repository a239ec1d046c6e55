"""itnn_mujoco: singularity-free iterative-training NN controller and a MuJoCo testbed.

The algorithm core (:mod:`basis`, :mod:`network`, :mod:`identification`,
:mod:`modification`, :mod:`law`, :mod:`segmentation`, :mod:`controller`)
works on arrays and imports no MuJoCo.
"""

from itnn_mujoco.core.config import BasisConfig, ControllerConfig, SegmentConfig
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
