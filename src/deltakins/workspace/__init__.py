"""Workspace, singularity and transmission analysis of a rotary delta, for reports and
for design optimisation (``deltakins workspace``).

    >>> from deltakins import Delta
    >>> from deltakins.workspace import WorkspaceLimits, scan, largest_cylinder, report
    >>> robot = Delta.from_ini("configs/sim.ini")
    >>> limits = WorkspaceLimits.from_ini("configs/sim.ini")
    >>> ws = scan(robot, limits, resolution_mm=5.0)      # ~36M points, about 1 s on 2 cores
    >>> ws.volume_mm3, ws.usable_volume_mm3, ws.gci
    >>> cyl = largest_cylinder(ws)                       # Cylinder(diameter_mm, height_mm, ...)
    >>> rep = report(ws, cyl)                            # the JSON, as a dict

For an optimiser calling this many times: ``scan(robot, limits, 20.0)`` (0.7M points,
~30 ms) and ``largest_cylinder(ws, refine=False)`` (the grid's cylinder, ~1 ms) give
the volumes, GCI, speeds and the cylinder to about a voxel.

The per-point work is C (csrc/workspace/dk_workspace.c); see :mod:`.grid` for the definitions
(workspace, usable, conditioning, speed, force) and :mod:`.cylinder` for the largest
regular workspace.  Plots: :mod:`.plots` (matplotlib); rerun: :mod:`.record`.
"""
from .cylinder import Cylinder, largest_cylinder, usable_by_kinematics, why_not_usable
from .analysis import analyse, cylinder_values, report, summary
from .grid import (CONDITIONED, JOINTS, PASSIVE, REACHABLE, USABLE, VALUES, WORKSPACE, Evaluation,
                   WorkspaceLimits, WorkspaceScan, evaluate, plane, ray_exit, scan)

__all__ = [
    "WorkspaceLimits", "WorkspaceScan", "Evaluation", "Cylinder", "scan", "evaluate", "plane", "ray_exit",
    "largest_cylinder", "usable_by_kinematics", "why_not_usable", "report", "analyse", "summary",
    "cylinder_values", "REACHABLE", "JOINTS", "PASSIVE", "CONDITIONED", "USABLE", "WORKSPACE",
    "VALUES",
]
