"""One segment, planned: its joint path and its time-optimal speed under the limits."""
from __future__ import annotations

import math
from typing import Optional, Union

import numpy as np

from ..kinematics import Delta
from .path import Arc, Line
from .topp import MotionLimits, duration, path_constraints, topp
from ..records import record

STEP = 0.01  # mm: central-difference step for the joint path's derivatives
# (the step is this fraction of the planner's grid spacing, so that an inch machine,
# whose grid is 2 mm in inches, differentiates over the same 0.01 mm)
STEP_PER_SPACING = STEP / 2.0


@record
class Profile:
    """One move's time-optimal profile on its grid: arc length, speed, time, points, joints."""
    segment: Union[Line, Arc]
    s: np.ndarray        # (N,) arc length, mm (deg for a pure A move)
    x: np.ndarray        # (N,) (ds/dt)^2
    t: np.ndarray        # (N,) s
    points: np.ndarray   # (N, W) x y z mm, the extra axes
    joints: np.ndarray   # (N, W) deg

    @property
    def time(self) -> float:
        return float(self.t[-1])


def joint_path(robot: Delta, seg, s: np.ndarray, step: float = STEP):
    """Points, joint angles and d theta / ds, d2 theta / ds2 (deg/mm, deg/mm^2) along
    the segment (anything with ``length`` and ``at(s)``: a Line, an Arc, a chain of
    them), the tool path's curvature (1/mm), and the point's own derivatives (for the
    axes' limits)."""
    return joint_paths(robot, [(seg, s)], step)[0]


def joint_paths(robot: Delta, pieces, step: float = STEP):
    """:func:`joint_path` of each (segment, s) in ``pieces``, the inverse kinematics of
    all of them in one call (a chain of many short moves is not a call a move)."""
    steps, triples = [], []
    for seg, s in pieces:
        h = step if seg.length > 10 * step else seg.length / 10
        steps.append(np.full(len(s), h))
        # the three points of each grid point in one evaluation: s - h, s, s + h
        triples.append(seg.at(np.concatenate((s - h, s, s + h))).reshape(3, len(s), -1))
    if not triples:
        return []
    h = np.concatenate(steps)[:, None]
    pm, p0, pp = np.concatenate(triples, axis=1)
    # and the inverse kinematics of all of them in one call
    tm, t0, tp = robot.inverse(np.concatenate((pm, p0, pp))).reshape(3, len(p0), -1)
    dtheta = (tp - tm) / (2 * h)
    ddtheta = (tp - 2 * t0 + tm) / (h * h)
    curvature = np.linalg.norm((pp - 2 * p0 + pm)[:, :3], axis=1) / (h[:, 0] * h[:, 0])
    dpoint, ddpoint = (pp - pm) / (2 * h), (pp - 2 * p0 + pm) / (h * h)
    out, k = [], 0
    for seg, s in pieces:
        rows = slice(k, k + len(s))
        out.append((p0[rows], t0[rows], dtheta[rows], ddtheta[rows], curvature[rows],
                    dpoint[rows], ddpoint[rows]))
        k += len(s)
    return out


def plan_segment(robot: Delta, seg: Union[Line, Arc], limits: MotionLimits, traverse: float,
                 spacing: float = 2.0, x_start: float = 0.0, x_end: float = 0.0) -> Profile:
    """The time-optimal profile of one segment on a grid of about ``spacing`` mm,
    from speed^2 ``x_start`` to ``x_end`` (at rest by default).  ``traverse``: the
    speed of a rapid (mm/s).  Raises WorkspaceError where the path leaves the
    workspace, ValueError where no profile meets the limits."""
    if limits.jerk_limited:  # (its profile is the time-optimal one: no jerk in it)
        raise ValueError("plan_segment plans under velocity and acceleration limits only; "
                         "jerk-limited motion ([TRAJ]PLANNER_TYPE = 1) is the Planner's "
                         "(planner.plan_program, or Machine.planner)")
    n = max(16, int(math.ceil(seg.length / spacing)) + 1)
    s = np.linspace(0.0, seg.length, n)
    points, joints, dtheta, ddtheta, curvature, dpoint, ddpoint = joint_path(
        robot, seg, s, spacing * STEP_PER_SPACING)
    if np.isnan(joints).any():
        from ..kinematics import WorkspaceError
        bad = points[np.isnan(joints).any(axis=1)][0]
        raise WorkspaceError(f"the path leaves the workspace at ({bad[0]:.3f}, {bad[1]:.3f}, "
                             f"{bad[2]:.3f}) mm", bad[:3])
    rotary_only = float(np.linalg.norm((seg.end - seg.start)[:3])) == 0.0 and isinstance(seg, Line)
    speed = traverse if getattr(seg, "rapid", False) else seg.feed
    lim = limits if not rotary_only else MotionLimits(limits.joint_velocity, limits.joint_acceleration)
    cons = path_constraints(dtheta, ddtheta, curvature, lim, speed, dpoint, ddpoint)
    x = topp(s, cons, x_start, x_end)
    return Profile(seg, s, x, duration(s, x), points, joints)


def limits_from_ini(ini) -> MotionLimits:
    """[JOINT_n] MAX_VELOCITY / MAX_ACCELERATION (every joint, the extra axes' too) and
    [TRAJ] MAX_LINEAR_VELOCITY / MAX_LINEAR_ACCELERATION (mm/s, mm/s^2) of a config (an
    Ini or a path)."""
    from ..config import Ini, joint_count, point_width

    ini = ini if isinstance(ini, Ini) else Ini.read(ini)
    joints = joint_count(ini)
    # a machine without the 4th axis: nothing limits A here (the check refuses any A
    # motion there, see check.CheckConfig)
    width = point_width(ini)
    v = [ini.number(f"JOINT_{j}", "MAX_VELOCITY") if j < joints else math.inf for j in range(width)]
    a = [ini.number(f"JOINT_{j}", "MAX_ACCELERATION") if j < joints else math.inf for j in range(width)]
    # [AXIS_L]: each axis' own speed and acceleration, where the INI gives one (LinuxCNC
    # takes 1 for a missing one; deltakins' own machines give none: no axis limit)
    letters = "XYZABCUVW"[:width]
    axis_v = [ini.number(f"AXIS_{c}", "MAX_VELOCITY", math.inf) for c in letters]
    axis_a = [ini.number(f"AXIS_{c}", "MAX_ACCELERATION", math.inf) for c in letters]
    axes = any(ini.has_section(f"AXIS_{c}") for c in letters)
    jerk = {} if planner_type(ini) == 0 else dict(
        joint_jerk=_jerks([ini.number(f"JOINT_{j}", "MAX_JERK", 0.0) if j < joints else 0.0
                           for j in range(width)]),
        linear_jerk=ini.number("TRAJ", "MAX_LINEAR_JERK", DEFAULT_LINEAR_JERK),
        axis_jerk=_jerks([ini.number(f"AXIS_{c}", "MAX_JERK", 0.0) for c in letters]))
    # [TRAJ]: LinuxCNC's default is none (1e99, "let the axis values apply")
    limits = MotionLimits(v, a, ini.number("TRAJ", "MAX_LINEAR_VELOCITY", math.inf),
                    ini.number("TRAJ", "MAX_LINEAR_ACCELERATION", math.inf),
                    axis_v if axes else None, axis_a if axes else None, **jerk)
    if jerk:
        _ramps_within_reach(ini, limits, letters)
    return limits


#: s: the longest ramp of the acceleration (MAX_ACCELERATION / MAX_JERK) the jerk-limited
#: planner takes (its moving average spans it: samples held in memory, summed a sample)
MAX_RAMP = 2.0


def _ramps_within_reach(ini, limits: MotionLimits, letters: str) -> None:
    """Refuse (ConfigError at the jerk's line) a jerk limit so low against its
    acceleration that the acceleration would take more than MAX_RAMP to change."""
    from ..config import ConfigError

    keys = [("TRAJ", "MAX_LINEAR_JERK", limits.linear_acceleration, limits.linear_jerk,
             "TRAJ", "MAX_LINEAR_ACCELERATION")]
    for j, jerk in enumerate(limits.joint_jerk or []):
        keys.append((f"JOINT_{j}", "MAX_JERK", limits.joint_acceleration[j], jerk,
                     f"JOINT_{j}", "MAX_ACCELERATION"))
    for c, jerk in zip(letters, limits.axis_jerk or []):
        accel = (limits.axis_acceleration or [math.inf] * len(letters))[letters.index(c)]
        keys.append((f"AXIS_{c}", "MAX_JERK", accel, jerk, f"AXIS_{c}", "MAX_ACCELERATION"))
    for section, key, accel, jerk, a_section, a_key in keys:
        if math.isfinite(accel) and math.isfinite(jerk) and accel / jerk > MAX_RAMP:
            raise ConfigError(ini.path, ini.line_of(section, key) or ini.line_of(section),
                              f"[{section}]{key} = {jerk:g}: [{a_section}]{a_key} = {accel:g} "
                              f"would take {accel / jerk:g} s to reach; the jerk-limited planner "
                              f"ramps an acceleration in at most {MAX_RAMP:g} s (raise the jerk "
                              "or lower the acceleration)")


#: [TRAJ]MAX_LINEAR_JERK where the INI gives none (LinuxCNC's initraj: 1e9 units/s^3)
DEFAULT_LINEAR_JERK = 1e9


def _jerks(values) -> Optional[list]:
    """[JOINT_n] or [AXIS_L]MAX_JERK of each: 0 (LinuxCNC's default) is no limit (inf);
    None where none is limited."""
    jerks = [math.inf if v == 0.0 else v for v in values]
    return jerks if any(math.isfinite(j) for j in jerks) else None


def planner_type(ini) -> int:
    """[TRAJ]PLANNER_TYPE as LinuxCNC takes it: 0 (trapezoidal, the default), or 1
    (S-curve) where [TRAJ]MAX_LINEAR_JERK is at least 1, else 0 (planner_note says so)."""
    kind = int(ini.number("TRAJ", "PLANNER_TYPE", 0))
    if kind == 1 and ini.number("TRAJ", "MAX_LINEAR_JERK", DEFAULT_LINEAR_JERK) < 1.0:
        return 0
    return kind


def planner_note(ini) -> Optional[str]:
    """What LinuxCNC warns of the planner's keys (PLANNER_TYPE = 1 with a jerk below 1
    falls back to the trapezoidal planner), or None."""
    if int(ini.number("TRAJ", "PLANNER_TYPE", 0)) == 1 and planner_type(ini) == 0:
        jerk = ini.number("TRAJ", "MAX_LINEAR_JERK", DEFAULT_LINEAR_JERK)
        return (f"{ini.path}: [TRAJ]PLANNER_TYPE = 1 (S-curve) requires [TRAJ]MAX_LINEAR_JERK "
                f">= 1.0 (got {jerk:g}); using trapezoidal planner")
    return None
