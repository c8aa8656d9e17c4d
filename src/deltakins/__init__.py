"""deltakins: controller and simulator for rotary DELTA parallel robots.

The kinematics core (closed-form IK/FK, Jacobians, singularities, passive joints, for
the nominal robot and the exact model with geometric errors) is C, in csrc/, reached
through :class:`Delta`.  Units: mm and degrees; Jacobians in mm/rad.
"""
from ._parallel import get_num_threads, set_num_threads
from .config import ConfigError, Ini
from .kinematics import (
    CHAIN_KEYS,
    DEFAULT_GEOMETRY,
    Chain,
    Delta,
    Jacobians,
    PassiveAngles,
    PoseKind,
    Singularity,
    SingularPoseError,
    WorkspaceError,
)

__version__ = "0.1.0"

__all__ = [
    "Delta", "Chain", "WorkspaceError", "SingularPoseError", "PoseKind", "Jacobians",
    "Singularity", "PassiveAngles", "ConfigError", "Ini", "DEFAULT_GEOMETRY",
    "CHAIN_KEYS", "get_num_threads", "set_num_threads", "__version__",
]
