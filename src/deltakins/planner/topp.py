"""Time-optimal speed along a path under joint and Cartesian limits (TOPP-RA).

The path is sampled on a grid of arc lengths s_i.  With x = ds/dt squared and
u = d2s/dt2 (constant between grid points, so x_{i+1} = x_i + 2 (s_{i+1} - s_i) u_i),
every limit is linear in (u, x) at a grid point:

* joint velocity  |theta'_j| sqrt(x) <= v_j                 ->  x <= (v_j / theta'_j)^2
* joint accel.    |theta'_j u + theta''_j x| <= a_j
* feed, [TRAJ] max velocity: the tool speed is ds/dt      ->  x <= v^2
* tool accel.     |p' u + p'' x| = |(u, kappa x)| <= A     (kappa the curvature: p' is a
  unit vector and p'' is normal to it) as a 16-sided polygon inside that circle

where theta' = d theta/ds comes from the inverse Jacobian and theta'' from differences of
it along the path (the Jacobian varies: this is where a delta differs from a Cartesian
machine).  TOPP-RA (Pham & Pham, 2018) finds, backwards, the set of speeds from which
the end is still reachable at every grid point, then, forwards, the fastest admissible
speed within those sets: time-optimal for the grid.
"""
from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from .._planner import ffi, lib
from ..records import record

POLYGON = 16  # sides of the tool-acceleration polygon (inscribed: at most 2 % conservative)
# its sides' directions and the apothem of a unit polygon, worked out once
_POLYGON_PHI = 2 * math.pi * np.arange(POLYGON) / POLYGON
_POLYGON_COS, _POLYGON_SIN = np.cos(_POLYGON_PHI), np.sin(_POLYGON_PHI)
_APOTHEM = math.cos(math.pi / POLYGON)


@record(frozen=True)
class MotionLimits:
    """The motion's limits, for the planner: joints in deg, deg/s, deg/s^2 (the 4th joint is the A
    axis); the tool in mm/s, mm/s^2."""

    joint_velocity: Sequence[float]
    joint_acceleration: Sequence[float]
    linear_velocity: float = math.inf
    linear_acceleration: float = math.inf
    # per coordinate of the points (x y z a b c u v w): [AXIS_L]MAX_VELOCITY and
    # MAX_ACCELERATION, each axis' own rate (None: none)
    axis_velocity: Optional[Sequence[float]] = None
    axis_acceleration: Optional[Sequence[float]] = None
    # jerk ([TRAJ]PLANNER_TYPE = 1, planner/scurve.py): the joints' [JOINT_n]MAX_JERK
    # (deg/s^3; inf: none), the tool's [TRAJ]MAX_LINEAR_JERK (mm/s^3), the axes'
    # [AXIS_L]MAX_JERK; None and inf throughout: no jerk limit (PLANNER_TYPE = 0)
    joint_jerk: Optional[Sequence[float]] = None
    linear_jerk: float = math.inf
    axis_jerk: Optional[Sequence[float]] = None

    @property
    def jerk_limited(self) -> bool:
        """Whether any jerk is limited (the S-curve planner plans then)."""
        return (self.joint_jerk is not None or math.isfinite(self.linear_jerk)
                or self.axis_jerk is not None)


@record
class Constraints:
    """Per grid point: rows a u + b x <= c, and an upper bound on x."""

    a: np.ndarray   # (N, M)
    b: np.ndarray   # (N, M)
    c: np.ndarray   # (N, M)
    x_max: np.ndarray  # (N,)


def path_constraints(dtheta: np.ndarray, ddtheta: np.ndarray, curvature: np.ndarray,
                     limits: MotionLimits, speed: float, dpoint: Optional[np.ndarray] = None,
                     ddpoint: Optional[np.ndarray] = None) -> Constraints:
    """Constraints at N grid points from the joint path derivatives (N, J) in deg/mm and
    deg/mm^2, the tool path's curvature (N,) in 1/mm, and the speed cap in mm/s (the
    feed, or the traverse limit).  ``dpoint``, ``ddpoint`` (N, W): the point's own
    derivatives, for the axes' limits (limits.axis_velocity): each axis is limited as
    a joint is."""
    if limits.axis_velocity is not None and dpoint is not None:
        w = min(dpoint.shape[1], len(limits.axis_velocity))
        dtheta = np.concatenate([dtheta, dpoint[:, :w]], axis=1)
        ddtheta = np.concatenate([ddtheta, ddpoint[:, :w]], axis=1)
        limits = MotionLimits([*limits.joint_velocity[:dtheta.shape[1] - w], *limits.axis_velocity[:w]],
                        [*limits.joint_acceleration[:dtheta.shape[1] - w],
                         *limits.axis_acceleration[:w]],
                        limits.linear_velocity, limits.linear_acceleration)
    n, joints = dtheta.shape
    v = np.asarray(limits.joint_velocity, float)[:joints]
    acc = np.asarray(limits.joint_acceleration, float)[:joints]
    speed_of = np.abs(dtheta)
    with np.errstate(divide="ignore"):
        x_joint = np.min(np.where(speed_of > 0, (v / speed_of) ** 2, np.inf), axis=1)
    cap = min(speed, limits.linear_velocity)
    x_max = np.minimum(x_joint, cap * cap)
    rows_a = [dtheta, -dtheta]
    rows_b = [ddtheta, -ddtheta]
    row_c = [acc, acc]  # (the same bounds at every point: one row, repeated)
    if math.isfinite(limits.linear_acceleration):
        rows_a.append(np.broadcast_to(_POLYGON_COS, (n, POLYGON)))
        rows_b.append(_POLYGON_SIN[None, :] * curvature[:, None])
        row_c.append(np.full(POLYGON, limits.linear_acceleration * _APOTHEM))
    return Constraints(np.concatenate(rows_a, axis=1), np.concatenate(rows_b, axis=1),
                       np.tile(np.concatenate(row_c), (n, 1)), x_max)


def topp(s: np.ndarray, cons: Constraints, x_start: float = 0.0, x_end: float = 0.0) -> np.ndarray:
    """x = (ds/dt)^2 at every grid point: time-optimal, from x_start to x_end (the two
    passes run in C, csrc/planner/dk_topp.c).

    Raises ValueError when no admissible profile exists (a limit that cannot be met
    even at rest, e.g. a joint acceleration needed to hold the path)."""
    n = len(s)
    m = cons.a.shape[1]
    if m > lib.DK_TOPP_MAX_ROWS:
        raise ValueError(f"too many constraint rows ({m} > {lib.DK_TOPP_MAX_ROWS})")
    arrays = [np.ascontiguousarray(v, dtype=np.float64) for v in (s, cons.a, cons.b, cons.c, cons.x_max)]
    lo, hi, x = np.empty(n), np.empty(n), np.empty(n)
    ptr = [ffi.from_buffer("double[]", v) for v in (*arrays, lo, hi, x)]
    status = lib.dk_topp(n, ptr[0], ptr[1], ptr[2], ptr[3], m, ptr[4], float(x_start),
                         float(x_end), ptr[5], ptr[6], ptr[7])
    if status < 0:
        raise ValueError("bad arguments to the TOPP passes")
    if status > 0:
        raise ValueError(f"no admissible speed at s = {s[status - 1]:.3f} mm")
    return x


def duration(s: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Time at every grid point (s) of the profile x, constant acceleration between."""
    v = np.sqrt(np.maximum(x, 0.0))
    ds = np.diff(s)
    stuck = (v[1:] + v[:-1] == 0) & (ds > 0)
    if stuck.any():  # a stretch the profile cannot move through: never skip it silently
        raise ValueError(f"no admissible speed between s = {s[:-1][stuck][0]:.3f} and "
                         f"{s[1:][stuck][0]:.3f} mm")
    with np.errstate(divide="ignore", invalid="ignore"):
        dt = np.where(v[1:] + v[:-1] > 0, 2 * ds / (v[1:] + v[:-1]), 0.0)
    return np.concatenate([[0.0], np.cumsum(dt)])


def sample(s: np.ndarray, x: np.ndarray, period: float, t: Optional[np.ndarray] = None):
    """(times, path positions s(t)) at multiples of the period, the last sample exactly
    at the end of the profile."""
    t = duration(s, x) if t is None else t
    total = t[-1]
    times = np.arange(0.0, total, period)
    times = np.append(times, total) if (len(times) == 0 or times[-1] < total) else times
    pos = position_at(s, x, t, times)
    pos[-1] = s[-1]
    return times, pos


def position_at(s: np.ndarray, x: np.ndarray, t: np.ndarray, times: np.ndarray) -> np.ndarray:
    """s at the given times of a profile whose knots s are reached at times t (constant
    acceleration between knots), clamped to the profile's ends."""
    # (np.clip's answer, without its wrapper; each gather once)
    k = np.minimum(np.maximum(t.searchsorted(times, side="right") - 1, 0), len(s) - 2)
    k1 = k + 1
    xk, sk, sk1 = x[k], s[k], s[k1]
    v0 = np.sqrt(np.maximum(xk, 0.0))
    ds = sk1 - sk
    moving = ds > 0
    u = np.where(moving, (x[k1] - xk) / (2 * np.where(moving, ds, 1.0)), 0.0)
    tau = np.maximum(times - t[k], 0.0)
    return np.minimum(sk + v0 * tau + 0.5 * u * tau * tau, sk1)
