"""deltakins: controller and simulator for rotary DELTA parallel robots.

The kinematics core (closed-form IK/FK, Jacobians, singularities, passive joints, for
the nominal robot and the exact model with geometric errors) is C, in csrc/, reached
through :class:`Delta`.  Units: mm and degrees; Jacobians in mm/rad.
"""
from typing import TYPE_CHECKING

# The names below are imported when first used (PEP 562), not with the package: a
# command that needs none of them (``deltakins canon``: the G-code interpreter only)
# starts without numpy and the kinematics.
_LAZY = {
    "get_num_threads": "_parallel", "set_num_threads": "_parallel",
    "ConfigError": "config", "Ini": "config",
    **{name: "kinematics" for name in (
        "CHAIN_KEYS", "DEFAULT_GEOMETRY", "Chain", "Delta", "Jacobians", "PassiveAngles",
        "PoseKind", "Singularity", "SingularPoseError", "WorkspaceError")},
}

if TYPE_CHECKING:  # pragma: no cover
    from ._parallel import get_num_threads, set_num_threads
    from .config import ConfigError, Ini
    from .kinematics import (CHAIN_KEYS, DEFAULT_GEOMETRY, Chain, Delta, Jacobians,
                             PassiveAngles, PoseKind, SingularPoseError, Singularity,
                             WorkspaceError)


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'deltakins' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))


__version__ = "0.1.0"

__all__ = [
    "Delta", "Chain", "WorkspaceError", "SingularPoseError", "PoseKind", "Jacobians",
    "Singularity", "PassiveAngles", "ConfigError", "Ini", "DEFAULT_GEOMETRY",
    "CHAIN_KEYS", "get_num_threads", "set_num_threads", "__version__",
]
