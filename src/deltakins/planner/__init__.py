"""Motion planning: canonical commands to segments in machine coordinates
(:mod:`.path`), corners blended (:mod:`.blend`), a time-optimal speed along them
(:mod:`.topp`, :mod:`.plan`), and a trajectory sampled at the servo period, with its
events timed (:mod:`.trajectory`)."""
from __future__ import annotations

import os
from typing import Iterator

from .plan import limits_from_ini, plan_segment
from .path import (Analog, Arc, Barrier, Coolant, Dwell, Line, Output, PathMode, SegmentReader,
                       Source, Spindle, Stop, Wait, segments)
from .topp import MotionLimits
from .trajectory import Block, Event, PlanError, Planner

__all__ = ["Analog", "Arc", "Barrier", "Block", "Coolant", "Dwell", "Event", "MotionLimits", "Line",
           "Output", "PathMode", "PlanError", "Planner", "SegmentReader", "Source", "Spindle",
           "Stop", "Wait", "limits_from_ini", "plan_program", "plan_segment", "segments"]


def plan_program(program: "str | os.PathLike[str]", robot, limits: MotionLimits,
                 period: float = 0.001, start=None, **interp) -> Iterator[Block]:
    """Interpret, segment and plan a G-code program: its trajectory in sample blocks."""
    from ..gcode import interpret

    items = segments(interpret(program, **interp), start=start,
                     machine_units=interp.get("machine_units", "mm"))
    return Planner(robot, limits, period).plan(items)
