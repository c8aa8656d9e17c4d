"""The time-optimal speed profile: limits met at every servo sample (finite
differences), the end reached exactly, and the time within a few percent of toppra's
time-optimal parameterisation of the same joint path under the same limits."""
import math

import numpy as np
import pytest

import deltakins as dk
from deltakins.planner.plan import plan_segment
from deltakins.planner.path import Arc, Line, Source
from deltakins.planner.topp import MotionLimits, sample

SRC = Source("test", 1)
LIMITS = MotionLimits(joint_velocity=[250, 250, 250, 360], joint_acceleration=[2500, 2500, 2500, 3600],
                linear_velocity=2000.0, linear_acceleration=20000.0)


def line(a, b, feed=1e6):
    return Line(np.array(a, float), np.array(b, float), False, feed, SRC)


def arc_xy(center, radius, start_deg, sweep_deg, z=-1000.0, feed=1e6):
    c = np.array([center[0], center[1], z])
    a0 = math.radians(start_deg)
    start = np.append(c + radius * np.array([math.cos(a0), math.sin(a0), 0]), 0.0)
    a1 = a0 + math.radians(sweep_deg)
    end = np.append(c + radius * np.array([math.cos(a1), math.sin(a1), 0]), 0.0)
    return Arc(start, end, c, np.array([0.0, 0.0, 1.0]), math.radians(sweep_deg), radius, radius,
               0.0, feed, SRC)


SEGMENTS = {
    "adept-across": line([-152.5, 0, -950, 0], [152.5, 0, -950, 0]),
    "up-down": line([0, 100, -1000, 0], [0, 100, -900, 0]),
    "diagonal": line([-300, -200, -1100, 0], [250, 300, -850, 90]),
    "arc": arc_xy((0, 0), 200, 0, 270),
}


def finite_difference_check(robot, prof, period=0.001):
    times, s = sample(prof.s, prof.x, period)
    pts = prof.segment.at(s)
    theta = robot.inverse(pts)
    vel = np.diff(theta, axis=0) / np.diff(times)[:, None]
    acc = np.diff(vel, axis=0) / np.diff(times)[1:, None]
    return times, pts, theta, vel, acc


@pytest.mark.parametrize("name", sorted(SEGMENTS))
def test_limits_hold_at_every_servo_sample(name):
    robot = dk.Delta()
    seg = SEGMENTS[name]
    prof = plan_segment(robot, seg, LIMITS, traverse=2000.0, spacing=1.0)
    times, pts, theta, vel, acc = finite_difference_check(robot, prof)
    np.testing.assert_allclose(pts[-1], seg.end, atol=1e-9)
    np.testing.assert_allclose(pts[0], seg.start, atol=1e-9)
    v_lim = np.array(LIMITS.joint_velocity)
    a_lim = np.array(LIMITS.joint_acceleration)
    assert (np.abs(vel) <= v_lim * 1.01).all(), np.abs(vel).max(axis=0)
    # accelerations from second differences of 1 ms samples: allow for the sampling
    assert (np.abs(acc[1:-1]) <= a_lim * 1.05).all(), np.abs(acc).max(axis=0)
    tool_speed = np.linalg.norm(np.diff(pts[:, :3], axis=0), axis=1) / np.diff(times)
    assert tool_speed.max() <= LIMITS.linear_velocity * 1.01
    # and some limit is actually reached (time-optimal, not timid)
    assert np.abs(vel).max(axis=0)[:3].max() > 0.9 * v_lim[0] or \
        np.abs(acc).max(axis=0)[:3].max() > 0.8 * a_lim[0] or tool_speed.max() > 0.9 * 2000


@pytest.mark.parametrize("name", sorted(SEGMENTS))
def test_time_is_within_a_few_percent_of_toppra(name):
    pytest.importorskip("toppra")
    from deltakins.planner.reference import toppra_time
    robot = dk.Delta()
    seg = SEGMENTS[name]
    limits = MotionLimits(LIMITS.joint_velocity, LIMITS.joint_acceleration)  # joints only
    ours = plan_segment(robot, seg, limits, traverse=2000.0, spacing=1.0)
    reference = toppra_time(robot, limits, seg, samples=400, grid=1001)
    assert ours.time == pytest.approx(reference, rel=0.03)


def test_a_path_that_leaves_the_workspace_is_refused():
    robot = dk.Delta()
    far = line([0, 0, -900, 0], [0, 0, -2500, 0])
    with pytest.raises(dk.WorkspaceError):
        plan_segment(robot, far, LIMITS, traverse=2000.0)


def _lp_bounds_exhaustive(a, b, c, xmax, delta, lo, hi):
    """csrc/planner/dk_topp.c's lp_bounds as first written: every vertex of the
    polygon tested against every row (what the C prunes must not change)."""
    rows = [(ak, bk, ck) for ak, bk, ck in zip(a, b, c) if not (ak == 0.0 and bk == 0.0)]
    if any(not ck >= 0.0 for ak, bk, ck in zip(a, b, c) if ak == 0.0 and bk == 0.0):
        return None
    rows += [(0.0, 1.0, xmax), (0.0, -1.0, 0.0), (2 * delta, 1.0, hi), (-2 * delta, -1.0, -lo)]
    xs = []
    for i in range(len(rows)):
        for j in range(i + 1, len(rows)):
            (ai, bi, ci), (aj, bj, cj) = rows[i], rows[j]
            det = ai * bj - aj * bi
            if not abs(det) > 1e-12:
                continue
            u, x = (ci * bj - cj * bi) / det, (ai * cj - aj * ci) / det
            if all(ak * u + bk * x - ck <= 1e-9 * (abs(ak * u) + abs(bk * x) + abs(ck)) + 1e-12
                   for ak, bk, ck in rows):
                xs.append(x)
    return (max(min(xs), 0.0), max(max(xs), 0.0)) if xs else None


@pytest.mark.parametrize("seed", range(8))
def test_the_eliminated_bounds_are_the_exhaustive_bounds(seed):
    """dk_topp's backward pass eliminates u (each row bounding u from above against
    each bounding it from below): the bounds are those of testing every vertex of the
    polygon against every row (to rounding), on grids with junctions (two points at
    one s) and with rows on x alone from either side."""
    rng = np.random.default_rng(seed)
    n, m = 40, 10
    s = np.cumsum(rng.uniform(0.5, 2.0, n)) - 0.5
    if seed % 2:
        s[rng.choice(np.arange(1, n), 6, replace=False)] = 0.0
        s = np.maximum.accumulate(s)  # repeated points: junctions (delta = 0)
    a = rng.normal(size=(n, m))
    b = rng.normal(size=(n, m))
    c = rng.uniform(0.5, 50.0, size=(n, m))
    a[:, 0] = b[:, 0] = 0.0  # a row that binds nothing
    a[:, 1] = 0.0            # a row on x alone (x <= c / b or x >= c / b)
    x_max = rng.uniform(50.0, 500.0, n)
    from deltakins._planner import ffi, lib
    lo, hi, x = np.empty(n), np.empty(n), np.empty(n)
    ptr = [ffi.from_buffer("double[]", v) for v in (s, a, b, c, x_max, lo, hi, x)]
    assert lib.dk_topp(n, *ptr[:4], m, ptr[4], 0.0, 0.0, *ptr[5:]) == 0
    # every stage of the backward pass again, exhaustively, from the C's next stage
    for i in range(n - 2, -1, -1):
        found = _lp_bounds_exhaustive(a[i], b[i], c[i], x_max[i], s[i + 1] - s[i],
                                      lo[i + 1], hi[i + 1])
        assert found is not None
        assert found == pytest.approx((lo[i], hi[i]), rel=1e-9, abs=1e-12)
    assert (hi[:-1] > lo[:-1]).sum() > n // 2  # the ranges were not all trivial
