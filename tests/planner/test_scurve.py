"""[TRAJ]PLANNER_TYPE = 1, the jerk-limited planner: every jerk limit held at every
servo sample (third differences of the samples), the speeds and accelerations still
within theirs, ends exact, blends within P; within 2 % of ruckig's time-optimal
motion on straight moves; the check reporting jerk; LinuxCNC's keys and fallback."""
import dataclasses
import math
import re

import numpy as np
import pytest

from support import ROOT

from deltakins.config import ConfigError
from deltakins.pipeline import Machine, Program, verify
from deltakins.planner.scurve import window
from deltakins.planner.path import Line, Source

SIM = (ROOT / "configs" / "sim.ini").read_text()
PERIOD = 0.001


def jerk_config(tmp_path, linear=1e6, joint=None, planner=1, extra=""):
    """configs/sim.ini with the jerk-limited planner (its obstacles dropped: the
    programs here are about motion)."""
    text = SIM[:SIM.index("[OBSTACLE_0]")]
    traj = f"[TRAJ]\nPLANNER_TYPE = {planner}\n" + (
        f"MAX_LINEAR_JERK = {linear}\n" if linear is not None else "")
    text = text.replace("[TRAJ]\n", traj, 1)
    if joint is not None:
        for j in range(4):
            text = re.sub(rf"\[JOINT_{j}\]\n", f"[JOINT_{j}]\nMAX_JERK = {joint}\n", text)
    path = tmp_path / "jerk.ini"
    path.write_text(text + extra)
    return path


def program(tmp_path, body, name="p.ngc"):
    path = tmp_path / name
    path.write_text("G21 G90 G17\n" + body + "\nM2\n")
    return path


def samples(machine, prog):
    """(t, points, joints, blocks) of the whole planned program."""
    planner = machine.planner()
    blocks = list(planner.plan(Program(machine, prog).items()))
    moving = [b for b in blocks if len(b.t)]
    t = np.concatenate([b.t for b in moving])
    return t, np.concatenate([b.points for b in moving]), np.concatenate([b.joints for b in moving]), blocks


def rates(values, dt=PERIOD):
    v = np.diff(values, axis=0) / dt
    a = np.diff(v, axis=0) / dt
    j = np.diff(a, axis=0) / dt
    return v, a, j


def assert_within_limits(machine, t, points, joints):
    """Third differences of every sample against the jerk limits (exactly: the planner
    keeps to them by the same differences), speeds and accelerations within the
    check's margins (2 %, 5 %: the time-optimal planner's own discretisation)."""
    lim = machine.limits
    assert np.allclose(np.diff(t), PERIOD)  # one servo clock, no gap, no repeat
    th = np.concatenate((joints[:, :3], points[:, 3:]), axis=1)
    v, a, j = rates(th)
    w = th.shape[1]
    assert (np.abs(v) <= 1.02 * np.asarray(lim.joint_velocity)[:w]).all()
    assert (np.abs(a) <= 1.05 * np.asarray(lim.joint_acceleration)[:w]).all()
    if lim.joint_jerk is not None:
        assert (np.abs(j) <= np.asarray(lim.joint_jerk)[:w] * (1 + 1e-6)).all(), \
            np.max(np.abs(j) / np.asarray(lim.joint_jerk)[:w])
    tool = np.linalg.norm(rates(points[:, :3])[2], axis=1)
    assert tool.max() <= lim.linear_jerk * (1 + 1e-6), tool.max() / lim.linear_jerk
    return tool


PROGRAMS = {
    "lines": "G0 X0 Y0 Z-1000\nG1 X150 F60000\nG1 Y120\nG1 X-100 Z-1100\nG0 X0 Y0 Z-1000",
    "blends": "G64 P1\nG0 X-150 Y0 Z-1000\nF60000\nG1 Z-975\nG1 X150\nG1 Z-1000\n"
              "G1 Z-975\nG1 X-150\nG1 Z-1000",
    "arcs and a helix": "G0 X150 Y0 Z-1000\nF6000\nG2 I-150 J0\nG18 G0 X-100 Z-1100\n"
                        "G2 X100 Z-1100 I100 K0\nG17 G0 X100 Y0 Z-950\n"
                        "G3 X100 Y0 Z-1040 I-100 J0 P2",
    "the A axis": "G0 X0 Y0 Z-1000 A0\nG64 P0.5\nF30000\nG1 X100 A90\nG1 Y100 A-45\n"
                  "G1 X-50 Y0 A0",
    "tangent line into arc": "G64\nG0 X-100 Y-50 Z-1000\nF30000\nG1 X0\nG3 X0 Y50 I0 J50\nG1 X-100",
}


@pytest.mark.parametrize("name", list(PROGRAMS))
def test_every_jerk_limit_holds_at_every_servo_sample(tmp_path, name):
    machine = Machine.from_config(jerk_config(tmp_path, linear=1e6, joint=1e5))
    assert machine.limits.jerk_limited
    t, points, joints, _ = samples(machine, program(tmp_path, PROGRAMS[name]))
    assert len(t) > 200
    assert_within_limits(machine, t, points, joints)


def test_a_chain_longer_than_the_look_ahead_window_is_smooth_across_it(tmp_path):
    """A blended polygon of 200 sides: the window (64 moves) hands the chain on
    mid-motion, the moving average carried across: no jerk at the hand-overs."""
    body = ["G64 P0.2", "G0 X100 Y0 Z-1000", "F20000"]
    for k in range(1, 201):
        a = 2 * math.pi * k / 200
        body.append(f"G1 X{100 * math.cos(a):.4f} Y{100 * math.sin(a):.4f}")
    machine = Machine.from_config(jerk_config(tmp_path, linear=1e6, joint=1e5))
    t, points, joints, blocks = samples(machine, program(tmp_path, "\n".join(body)))
    # the chain came in windows, each handing on mid-motion (a block each, at least)
    assert len([b for b in blocks if len(b.t)]) >= 4  # the G0, then three windows
    assert_within_limits(machine, t, points, joints)
    sampled = [b for b in blocks if len(b.t)]
    chain = np.concatenate([b.points for b in sampled[1:]])[:, :3]  # (after the G0's stop)
    speed = np.linalg.norm(np.diff(chain, axis=0), axis=1) / PERIOD
    assert speed[100:-100].min() > 50.0  # never slowed to a stop within the chain


def test_moves_end_exactly_where_the_program_says_and_blends_keep_within_p(tmp_path):
    machine = Machine.from_config(jerk_config(tmp_path, linear=1e6, joint=1e5))
    prog = program(tmp_path, "G64 P1\nG0 X-150 Y0 Z-1000\nF60000\nG1 Z-975\nG1 X150\n"
                             "G1 Z-1000\nG4 P0.1\nG1 X0 Y0 Z-1100")
    t, points, joints, blocks = samples(machine, prog)
    ends = [b.points[-1] for b in blocks if len(b.t) and not b.continues and not b.still]
    assert np.array_equal(ends[-1][:3], [0.0, 0.0, -1100.0])
    assert np.array_equal(ends[-2][:3], [150.0, 0.0, -1000.0])  # before the dwell
    # the blended chain against its programmed corners
    corners = np.array([[-150, 0, -1000], [-150, 0, -975], [150, 0, -975], [150, 0, -1000.0]])
    sampled = [b for b in blocks if len(b.t)]
    still = next(i for i, b in enumerate(sampled) if b.still)
    chain = np.concatenate([b.points for b in sampled[1:still]])[:, :3]  # G0 | chain | G4
    from deltakins.planner.blend import distance_to_polyline
    assert distance_to_polyline(chain, corners).max() <= 1.0


def _straight(machine, length, limits):
    planner = machine.planner(limits)
    a = np.array([-length / 2, 0.0, -1000.0, 0.0])
    b = np.array([length / 2, 0.0, -1000.0, 0.0])
    blocks = list(planner.plan([Line(a, b, False, 1e9, Source("x", 1))]))
    points = np.concatenate([bl.points for bl in blocks])
    t = np.concatenate([bl.t for bl in blocks])
    # the move's time: to the first sample at its end (after it the machine holds it)
    return float(t[np.flatnonzero(points[:, 0] == b[0])[0]]), points


@pytest.mark.parametrize("jerk", [2e5, 1e6, 1e7])
def test_straight_moves_are_within_2_percent_of_ruckig(tmp_path, jerk):
    """Only the tool's limits bind (the joints' set far above them): each move's time
    against ruckig's time-optimal jerk-limited motion under the same limits, rounded
    up to the servo clock as the planner's samples are."""
    ruckig = pytest.importorskip("ruckig")
    machine = Machine.from_config(jerk_config(tmp_path, linear=jerk))
    lim = dataclasses.replace(machine.limits, joint_velocity=[1e6] * 4,
                              joint_acceleration=[1e9] * 4)
    for length in (0.5, 3.0, 12.0, 40.0, 150.0, 305.0, 900.0):
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [length]
        inp.current_velocity = inp.current_acceleration = [0.0]
        inp.target_velocity = inp.target_acceleration = [0.0]
        inp.max_velocity, inp.max_acceleration = [lim.linear_velocity], [lim.linear_acceleration]
        inp.max_jerk = [jerk]
        traj = ruckig.Trajectory(1)
        assert ruckig.Ruckig(1).calculate(inp, traj) == ruckig.Result.Working
        best = math.ceil(traj.duration / PERIOD - 1e-9) * PERIOD
        ours, points = _straight(machine, length, lim)
        assert ours <= 1.02 * best, (length, ours, best)
        assert ours >= best - PERIOD  # (not faster than the optimum: the limits hold)
        jx = np.abs(rates(points[:, 0])[2])
        assert jx.max() <= jerk * (1 + 1e-6)
        assert points[-1][0] == length / 2


def test_the_check_reports_a_trajectory_over_its_jerk_limits(tmp_path):
    """Planned without the jerk limits (the acceleration-limited planner), checked with
    them: the check names the tool's jerk and a joint's, at their lines."""
    machine = Machine.from_config(jerk_config(tmp_path, linear=1e6, joint=1e5))
    trapezoidal = dataclasses.replace(machine.limits, joint_jerk=None, linear_jerk=math.inf)
    prog = program(tmp_path, "G0 X0 Y0 Z-1000\nG1 X150 F60000")
    violations = verify(machine, prog, planner_limits=trapezoidal).violations
    kinds = {v.kind.rsplit("_", 1)[0] for v in violations}
    assert {"jerk_tool", "jerk_joint"} <= kinds
    tool = next(v for v in violations if v.kind.startswith("jerk_tool"))
    assert "exceeds [TRAJ]MAX_LINEAR_JERK = 1e+06" in tool.message and tool.line in (2, 3)
    assert verify(machine, prog).violations == []


def test_planner_type_0_ignores_the_jerk_keys(tmp_path):
    """As LinuxCNC's trapezoidal planner: the same samples, to the bit, with or without
    the jerk keys."""
    prog = program(tmp_path, PROGRAMS["blends"])
    with_keys = Machine.from_config(jerk_config(tmp_path, linear=1e6, joint=1e5, planner=0))
    plain = Machine.from_config(ROOT / "configs" / "sim.ini")
    assert not with_keys.limits.jerk_limited and with_keys.notes == []
    a, b = samples(with_keys, prog), samples(plain, prog)
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_a_jerk_below_1_falls_back_to_the_trapezoidal_planner_as_linuxcnc(tmp_path):
    machine = Machine.from_config(jerk_config(tmp_path, linear=0.5))
    assert not machine.limits.jerk_limited
    assert machine.notes == [f"{machine.ini.path}: [TRAJ]PLANNER_TYPE = 1 (S-curve) requires "
                             "[TRAJ]MAX_LINEAR_JERK >= 1.0 (got 0.5); using trapezoidal planner"]


def test_linuxcncs_defaults(tmp_path):
    """PLANNER_TYPE = 1 alone: MAX_LINEAR_JERK 1e9, joints and axes unlimited (0)."""
    machine = Machine.from_config(jerk_config(tmp_path, linear=None))
    lim = machine.limits
    assert lim.linear_jerk == 1e9 and lim.joint_jerk is None and lim.axis_jerk is None
    assert window(lim, PERIOD) == 1  # 20000 / 1e9 s: no averaging needed


@pytest.mark.parametrize("where,jerk", [("TRAJ", 1.0), ("JOINT", 1.0)])
def test_a_jerk_too_low_for_its_acceleration_is_refused(tmp_path, where, jerk):
    """A ramp of more than planner.plan.MAX_RAMP (2 s): refused at the jerk's line, not
    planned for hours (or held in memory)."""
    path = jerk_config(tmp_path, linear=jerk if where == "TRAJ" else 1e6,
                       joint=jerk if where == "JOINT" else None)
    with pytest.raises(ConfigError, match=r"ramps an acceleration in at most 2 s"):
        Machine.from_config(path)


def test_outputs_switch_where_the_averaged_tool_reaches_their_move(tmp_path):
    """M62 inside a blended chain switches as the move after it begins: at the first
    sample past that move's start along the path (the averaged motion lags the
    profile; the output follows the tool, not the profile)."""
    machine = Machine.from_config(jerk_config(tmp_path, linear=1e6))
    prog = program(tmp_path, "G64 P0\nG0 X-100 Y0 Z-1000\nF30000\nG1 X0\nM62 P0\nG1 X100")
    _, _, _, blocks = samples(machine, prog)
    events = [(e, b) for b in blocks for e in b.events if e.kind == "output"]
    assert len(events) == 1
    event, _ = events[0]
    t = np.concatenate([b.t for b in blocks if len(b.t)])
    x = np.concatenate([b.points[:, 0] for b in blocks if len(b.t)])
    k = int(np.flatnonzero(np.isclose(t, event.time))[0])
    assert x[k] >= 0.0 > x[k - 1]


def test_plan_segment_refuses_jerk_limits_it_cannot_keep(tmp_path):
    from deltakins.planner import plan_segment

    machine = Machine.from_config(jerk_config(tmp_path, linear=1e6))
    line = Line(np.array([0.0, 0.0, -1000.0, 0.0]), np.array([100.0, 0.0, -1000.0, 0.0]), False,
                1e9, Source("x", 1))
    with pytest.raises(ValueError, match="jerk-limited motion"):
        plan_segment(machine.robot, line, machine.limits, 2000.0)


def test_the_longest_ramp_allowed_plans_in_bounded_time_and_holds_its_limits(tmp_path):
    """A jerk at the edge of MAX_RAMP (an acceleration built up over 2 s: a moving
    average of 2000 samples): the program still plans, its limits hold; a huge jerk
    (1e12) averages over one sample (none)."""
    edge = Machine.from_config(jerk_config(tmp_path, linear=1e6, joint=3600 / 2.0))  # (A: 3600)
    assert window(edge.limits, PERIOD) == 2000
    t, points, joints, _ = samples(edge, program(tmp_path, "G0 X0 Y0 Z-1000\nG1 X20 F60000"))
    assert_within_limits(edge, t, points, joints)
    huge = Machine.from_config(jerk_config(tmp_path, linear=1e12))
    assert window(huge.limits, PERIOD) == 1
    t, points, joints, _ = samples(huge, program(tmp_path, "G0 X0 Y0 Z-1000\nG1 X20 F60000"))
    assert_within_limits(huge, t, points, joints)


def test_the_quintic_blend_is_curvature_continuous():
    """The jerk-limited planner's blend, line into arc: its tangent and its curvature
    vector at each end are the piece's there (second differences), it is traversed by
    arc length (|dp/ds| = 1), and its points are the Bernstein form's."""
    from math import comb

    from deltakins.planner.blend import Quintic, corner, curvature, velocity
    from deltakins.planner.path import Arc

    src = Source("x", 1)
    line = Line(np.array([-50.0, -20.0, -1000.0, 0.0]), np.array([0.0, -20.0, -1000.0, 0.0]),
                False, 100.0, src)
    arc = Arc(np.array([0.0, -20.0, -1000.0, 0.0]), np.array([20.0, 0.0, -1000.0, 0.0]),
              np.array([0.0, 0.0, -1000.0]), np.array([0.0, 0.0, 1.0]), math.pi / 2, 20.0, 20.0,
              0.0, 100.0, src)
    # a tangent junction whose curvature jumps (0 into 1/20 mm): blended when smooth only
    assert corner(line, arc, 0.5)[1] is None
    first, blend, second = corner(line, arc, 0.5, smooth=True)
    assert isinstance(blend.curve, Quintic)
    h = 1e-3
    for s_blend, piece, s_piece in ((0.0, first, first.length), (blend.length, second, 0.0)):
        p = blend.at(np.array([s_blend - h, s_blend, s_blend + h]))[:, :3]
        k_blend = (p[2] - 2 * p[1] + p[0]) / h ** 2
        assert np.allclose(k_blend, curvature(piece, s_piece), atol=2e-4)
        tangent = (p[2] - p[0]) / (2 * h)
        assert np.allclose(tangent, velocity(piece, s_piece)[:3], atol=1e-6)
    s = np.linspace(0.0, blend.length, 200)
    steps = np.linalg.norm(np.diff(blend.at(s)[:, :3], axis=0), axis=1)
    assert np.allclose(steps, s[1] - s[0], rtol=1e-4)
    q, u = blend.curve, np.linspace(0.0, 1.0, 11)
    bernstein = sum(comb(5, k) * (u ** k * (1 - u) ** (5 - k))[:, None] * q.c[k] for k in range(6))
    assert np.allclose(q._point(u), bernstein, atol=1e-12)
