"""Whole programs planned: every servo sample within the limits (finite differences),
corners inside the G64 tolerance, the program's end points reached exactly, dwells and
outputs at their times."""
import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins.planner import PlanError, limits_from_ini, plan_program

SIM = ROOT / "configs" / "sim.ini"


def run(path, start=(0, 0, -1000, 0), **kw):
    robot = dk.Delta.from_ini(SIM)
    limits = limits_from_ini(SIM)
    blocks = list(plan_program(path, robot, limits, start=list(start), **kw))
    t = np.concatenate([b.t for b in blocks])
    pts = np.concatenate([b.points for b in blocks])
    th = np.concatenate([b.joints for b in blocks])
    events = [e for b in blocks for e in b.events]
    return robot, limits, t, pts, th, events, blocks


def write(tmp_path, text):
    p = tmp_path / "p.ngc"
    p.write_text(text)
    return p


def check_limits(limits, t, th):
    keep = np.diff(t) > 1e-9
    dt = np.diff(t)[keep]
    vel = np.diff(th, axis=0)[keep] / dt[:, None]
    assert (np.abs(vel) <= np.array(limits.joint_velocity) * 1.02).all(), np.abs(vel).max(axis=0)
    return vel


def test_adept_cycle_at_an_absurd_feed_stays_within_every_joint_limit(tmp_path):
    prog = write(tmp_path, "G21 G90 G64 P1\nG0 X-152.5 Y0 Z-1000\nF1000000\n"
                           "G1 Z-975\nG1 X152.5\nG1 Z-1000\nG1 Z-975\nG1 X-152.5\nG1 Z-1000\nM2\n")
    robot, limits, t, pts, th, events, blocks = run(prog)
    check_limits(limits, t, th)
    np.testing.assert_allclose(pts[-1], [-152.5, 0, -1000, 0], atol=1e-9)
    assert np.all(np.diff(t) >= -1e-12)
    # the feed asks for far more: some limit binds, reached (time-optimal, not timid)
    keep = np.diff(t) > 1e-9
    v = np.diff(pts[:, :3], axis=0)[keep] / np.diff(t)[keep][:, None]
    acc = np.linalg.norm(np.diff(v, axis=0), axis=1) / np.diff(t)[keep][1:]
    joint_acc = np.abs(np.diff(np.diff(th, axis=0)[keep] / np.diff(t)[keep][:, None], axis=0)
                       / np.diff(t)[keep][1:, None])
    assert (acc.max() > 0.9 * limits.linear_acceleration
            or (joint_acc.max(axis=0)[:3] > 0.9 * np.array(limits.joint_acceleration[:3])).any())


def test_corners_stay_inside_the_g64_tolerance(tmp_path):
    corners = [(-200, -200), (200, -200), (200, 200), (-200, 200), (-200, -200)]
    moves = "\n".join(f"G1 X{x} Y{y}" for x, y in corners)
    for tol in (0.5, 5.0):
        prog = write(tmp_path, f"G21 G90 G64 P{tol}\nG0 X-200 Y-200 Z-1000\nF60000\n{moves}\nM2\n")
        robot, limits, t, pts, th, events, blocks = run(prog, start=(-200, -200, -1000, 0))
        # distance of every sample to the programmed square's edges
        xy = pts[:, :2]
        d = np.minimum.reduce([np.abs(xy[:, 0] - 200), np.abs(xy[:, 0] + 200),
                               np.abs(xy[:, 1] - 200), np.abs(xy[:, 1] + 200)])
        assert d.max() <= tol * 1.0001 + 1e-9
        # the three inner corners are really cut (blended), not visited and stopped at
        for cx, cy in corners[1:4]:
            assert np.hypot(xy[:, 0] - cx, xy[:, 1] - cy).min() > 0.3 * tol


def test_dwells_and_outputs_happen_at_their_times(tmp_path):
    prog = write(tmp_path, "G21 G90\nG0 X0 Y0 Z-1000\nG1 Z-975 F6000\nM64 P0\nG4 P0.035\n"
                           "M62 P1\nG1 Z-1000\nM65 P0\nM2\n")
    robot, limits, t, pts, th, events, blocks = run(prog)
    kinds = [(e.kind, e.detail[:2] if e.kind == "output" else None) for e in events]
    assert ("output", (0, True)) in kinds and ("dwell", None) in kinds
    dwell = next(e for e in events if e.kind == "dwell")
    aux_on = next(e for e in events if e.kind == "output" and e.detail[:2] == (0, True))
    sync_on = next(e for e in events if e.kind == "output" and e.detail[:2] == (1, True))
    # the vacuum switches when the arm is at Z-975 and at rest; the dwell follows it
    at = np.searchsorted(t, aux_on.time)
    np.testing.assert_allclose(pts[at, 2], -975.0, atol=1e-9)
    assert dwell.time == pytest.approx(aux_on.time)
    # M62 switches as the next move starts, after the dwell: at its first servo sample
    assert sync_on.time == pytest.approx(dwell.time + 0.035 + 0.001, abs=1e-9)
    during = (t >= dwell.time) & (t <= dwell.time + 0.035)
    assert np.ptp(pts[during, 2]) == 0.0


def test_the_path_leaving_the_workspace_is_reported_with_its_line(tmp_path):
    prog = write(tmp_path, "G21 G90\nG0 X0 Y0 Z-1000\nG1 X0 Y0 Z-2500 F600\nM2\n")
    with pytest.raises(PlanError, match=f"{prog}:3: the path leaves the workspace") as err:
        run(prog)
    assert err.value.kind == "workspace" and err.value.source.line == 3


def test_the_example_programs_plan(tmp_path):
    for name in ("pick_and_place.ngc", "adept_cycle.ngc", "arcs.ngc"):
        robot, limits, t, pts, th, events, blocks = run(ROOT / "gcode" / name)
        check_limits(limits, t, th)
        assert not np.isnan(th).any()


def test_the_standard_cycle_is_within_5_percent_of_time_optimal():
    """The blended up-across-down path of the standard cycle, planned with the joint
    limits, against toppra's time-optimal parameterisation of the same joint path."""
    pytest.importorskip("toppra")
    from deltakins.gcode import interpret
    from deltakins.planner import MotionLimits, Line, Planner, segments
    from deltakins.planner.reference import toppra_time
    from deltakins.planner.trajectory import Chain

    robot = dk.Delta.from_ini(SIM)
    machine = limits_from_ini(SIM)
    limits = MotionLimits(machine.joint_velocity, machine.joint_acceleration)  # joints only, both
    planner = Planner(robot, limits, traverse=2000.0)
    planner.tolerance = 5.0
    moves = [i for i in segments(interpret(ROOT / "gcode" / "standard_cycle.ngc"))
             if isinstance(i, Line)][1:4]  # up, across, down
    chain = [moves[0]]
    for m in moves[1:]:
        assert planner._extend(chain, m)
    ours = planner.plan_chain(list(chain))
    ours_time = ours.t[-1] - ours.t[0]
    reference = toppra_time(robot, limits, Chain(chain))
    assert ours_time == pytest.approx(reference, rel=0.05)
    assert ours_time >= reference * 0.99  # not faster than optimal: the limits hold


def test_a_long_blended_path_keeps_its_speed_across_the_look_ahead_window(tmp_path):
    """A 300-move polygon approximating a circle, blended: planned window by window, the
    speed never drops to rest at a window's edge, and the limits hold throughout."""
    from deltakins.planner import trajectory
    n = 5 * trajectory.MAX_CHAIN
    ang = np.linspace(0, 2 * np.pi, n + 1)
    moves = "\n".join(f"G1 X{200 * np.cos(a):.4f} Y{200 * np.sin(a):.4f}" for a in ang[1:])
    # (Q0: the naive CAM detector would merge the polygon's short sides into a few lines)
    prog = write(tmp_path, f"G21 G90 G64 P0.5 Q0\nG0 X200 Y0 Z-1000\nF60000\n{moves}\nM2\n")
    robot, limits, t, pts, th, events, blocks = run(prog, start=(200, 0, -1000, 0))
    check_limits(limits, t, th)
    assert len(blocks) >= 4  # several windows
    motion = [b for b in blocks if len(b.t) > 1]  # not the one-sample event blocks
    t = np.concatenate([b.t for b in motion])
    pts = np.concatenate([b.points for b in motion])
    dt = np.diff(t)
    assert dt.min() > 0  # no repeated samples at the windows' seams
    speed = np.linalg.norm(np.diff(pts[:, :3], axis=0), axis=1) / dt
    inner = speed[len(speed) // 10: -len(speed) // 10]
    assert inner.min() > 0.5 * inner.max()  # no stop in the middle
    np.testing.assert_allclose(pts[-1, :2], [200, 0], atol=1e-6)


def test_corners_with_arcs_are_rounded_inside_the_tolerance(tmp_path):
    """A line running into an arc at an angle, and the arc into a line: blended by
    tangent cubic curves within G64 P, without stopping at the corners."""
    from deltakins.gcode import interpret
    from deltakins.planner import Arc, Line, segments
    tol = 1.0
    prog = write(tmp_path, f"G21 G90 G64 P{tol}\nG0 X-200 Y0 Z-1000\nF30000\nG1 X0 Y0\n"
                           "G3 X100 Y100 I0 J100\nG1 X100 Y250\nM2\n")
    robot, limits, t, pts, th, events, blocks = run(prog, start=(-200, 0, -1000, 0))
    check_limits(limits, t, th)
    programmed = np.concatenate([it.at(np.linspace(0, it.length, 4000))
                                 for it in segments(interpret(prog), start=[-200, 0, -1000, 0])
                                 if isinstance(it, (Line, Arc))])[:, :3]
    step = 200
    gaps = [np.min(np.linalg.norm(programmed[None, :, :] - pts[i:i + step, None, :3], axis=2), axis=1)
            for i in range(0, len(pts), step)]
    assert np.concatenate(gaps).max() <= tol * 1.01
    motion = [b for b in blocks if len(b.t) > 1]
    assert len(motion) == 1  # one chain: the corners did not stop it
    speed = np.linalg.norm(np.diff(motion[0].points[:, :3], axis=0), axis=1) / np.diff(motion[0].t)
    corner = np.argmin(np.linalg.norm(motion[0].points[:, :2] - [0.0, 0.0], axis=1))
    assert speed[corner] > 50.0  # it rounds the corner at speed


@pytest.mark.parametrize("length, feed", [(10.0, 600.0), (40.0, 6000.0), (0.5, 60.0),
                                          (300.0, 60000.0)])
def test_a_line_from_rest_takes_the_least_time_its_limits_allow(tmp_path, length, feed):
    """A straight feed from rest to rest, where only the tool's limits bind (a short
    move near the centre): the fastest profile accelerates at [TRAJ]
    MAX_LINEAR_ACCELERATION to the feed (or as far as the length allows) and brakes
    the same way; the plan takes that time to a servo period, and never less.  (The
    ramp fits in a fraction of one grid step: the grid is refined there.)"""
    prog = write(tmp_path, f"G21 G90 G61\nG0 X0 Y0 Z-1000\nG1 X{length} F{feed}\nM2\n")
    robot, limits, t, pts, th, _, blocks = run(prog)
    move = [b for b in blocks if len(b.t) > 1 and (b.lines == 3).all()]
    taken = move[-1].t[-1] - move[0].t[0]
    v, a = min(feed / 60.0, limits.linear_velocity), limits.linear_acceleration
    least = length / v + v / a if length >= v * v / a else 2.0 * np.sqrt(length / a)
    # joints within their limits (else the joints bind and this bound is not the one)
    vel = check_limits(limits, t, th)
    assert np.abs(vel).max() < 0.9 * min(limits.joint_velocity)
    assert least - 1e-9 <= taken + 0.001 and taken <= least * 1.01 + 0.002
