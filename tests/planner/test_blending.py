"""Corners blended under G64 as LinuxCNC blends them: line-line, line-arc, arc-line and
arc-arc, in G17, G18 and G19, with helices and the A axis moving.  At every corner the
tool keeps moving (one chain, no stop), every servo sample stays within P of the
programmed path, the middle of every move is passed as programmed (a blend takes at most
half of a move) and every joint keeps to its velocity and acceleration limits (finite
differences of the servo samples).  The programmed path is computed here from the
canonical commands, independently of the planner's geometry."""
import math

import numpy as np
import pytest
from support import ROOT
from scipy.spatial import cKDTree

import deltakins as dk
from deltakins.gcode import interpret
from deltakins.planner import limits_from_ini, plan_program

SIM = ROOT / "configs" / "sim.ini"
ROBOT = dk.Delta.from_ini(SIM)
LIMITS = limits_from_ini(SIM)
START = np.array([0.0, 0.0, -1000.0, 0.0])
# which machine axis (x 0, y 1, z 2) is a plane's first, second and third (ARC_FEED's order)
PLANES = {"G17": (0, 1, 2), "G18": (2, 0, 1), "G19": (1, 2, 0)}
LETTERS = "XYZ"
CENTRE_LETTERS = "IJK"


# -- the programmed path, from the canonical commands -------------------------------

def programmed(path):
    """Moves as dense polylines (K, 4) of x y z a, in machine coordinates (the test
    programs use no offsets): straight moves from STRAIGHT_FEED/TRAVERSE, arcs from
    ARC_FEED by their end, centre, turns and axial travel."""
    here, plane, moves = START.copy(), "XY", []
    for cmd in interpret(path):
        if cmd.name == "SELECT_PLANE":
            plane = cmd.args[0]
        elif cmd.name in ("STRAIGHT_FEED", "STRAIGHT_TRAVERSE"):
            end = np.array(cmd.args[:4], float)
            if np.any(end != here):
                n = max(8, int(np.linalg.norm((end - here)[:3]) / 0.01) + 1)
                k = np.linspace(0.0, 1.0, n)[:, None]
                moves.append(here + k * (end - here))
            here = end
        elif cmd.name == "ARC_FEED":
            moves.append(_arc_points(here, cmd.args, plane))
            here = moves[-1][-1].copy()
    return moves


def _arc_points(start, args, plane):
    first, second, third = {"XY": (0, 1, 2), "XZ": (2, 0, 1), "YZ": (1, 2, 0)}[plane]
    e1, e2, c1, c2, rotation, axis_end, a_end = args[:7]
    r0 = math.hypot(start[first] - c1, start[second] - c2)
    r1 = math.hypot(e1 - c1, e2 - c2)
    th0 = math.atan2(start[second] - c2, start[first] - c1)
    th1 = math.atan2(e2 - c2, e1 - c1)
    sweep = th1 - th0
    if rotation > 0:
        sweep = sweep if sweep > 1e-12 else sweep + 2 * math.pi
        sweep += 2 * math.pi * (rotation - 1)
    else:
        sweep = sweep if sweep < -1e-12 else sweep - 2 * math.pi
        sweep -= 2 * math.pi * (-rotation - 1)
    length = math.hypot(abs(sweep) * 0.5 * (r0 + r1), axis_end - start[third])
    k = np.linspace(0.0, 1.0, max(64, int(length / 0.01) + 1, int(abs(sweep) / 1e-3)))
    out = np.empty((len(k), 4))
    radius = r0 + k * (r1 - r0)
    out[:, first] = c1 + radius * np.cos(th0 + k * sweep)
    out[:, second] = c2 + radius * np.sin(th0 + k * sweep)
    out[:, third] = start[third] + k * (axis_end - start[third])
    out[:, 3] = start[3] + k * (a_end - start[3])
    return out


def corners(moves):
    """(point, turn in rad) at each junction of consecutive moves."""
    out = []
    for m1, m2 in zip(moves, moves[1:]):
        d1 = m1[-1, :3] - m1[-8, :3]
        d2 = m2[7, :3] - m2[0, :3]
        cos = d1 @ d2 / np.linalg.norm(d1) / np.linalg.norm(d2)
        out.append((m1[-1, :3], math.acos(max(-1.0, min(1.0, cos)))))
    return out


class Path:
    """Nearest distances to a dense polyline of evenly spaced points (exact to its
    segments near each point: the segment nearest a point has its middle among the
    16 middles nearest it)."""

    def __init__(self, moves):
        self.segments = [(m[:-1, :3], m[1:, :3]) for m in moves]
        self.a = np.concatenate([s[0] for s in self.segments])
        self.b = np.concatenate([s[1] for s in self.segments])
        self.tree = cKDTree(0.5 * (self.a + self.b))

    def distance(self, points):
        _, idx = self.tree.query(points, k=16)
        a, b = self.a[idx], self.b[idx]
        ab = b - a
        t = np.clip(np.einsum("mkj,mkj->mk", points[:, None] - a, ab)
                    / np.maximum(np.einsum("mkj,mkj->mk", ab, ab), 1e-300), 0.0, 1.0)
        return np.linalg.norm(points[:, None] - (a + t[..., None] * ab), axis=2).min(axis=1)


# -- the programs --------------------------------------------------------------------

def _rot(v, angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def program(plane, steps, tolerance, feed=30000, helix=0.0, a_per_move=0.0, q=None):
    """G-code for a path in ``plane`` from START: ``steps`` of ("line", turn, length) or
    ("arc", turn, radius, sweep) with sweep > 0 counterclockwise, each turning by
    ``turn`` (rad, left positive) at its start; arcs climb ``helix`` mm along the third
    axis; every move turns A by ``a_per_move`` deg."""
    first, second, third = PLANES[plane]
    where = np.array([START[first], START[second]])
    height, a = START[third], 0.0
    heading = np.array([1.0, 0.0])
    p = f"G64 P{tolerance}" + ("" if q is None else f" Q{q}")
    lines = ["G21 G90 G94", f"G0 X{START[0]} Y{START[1]} Z{START[2]} A0", f"{plane} {p}",
             f"F{feed}"]

    def words(point2, third_value, a_value):
        coords = {first: point2[0], second: point2[1], third: third_value}
        return " ".join(f"{LETTERS[k]}{coords[k]:.6f}" for k in range(3)) + f" A{a_value:.6f}"

    for step in steps:
        heading = _rot(heading, step[1])
        a += a_per_move
        if step[0] == "line":
            where = where + step[2] * heading
            lines.append("G1 " + words(where, height, a))
            continue
        radius, sweep = step[2], step[3]
        left = np.array([-heading[1], heading[0]]) * math.copysign(1.0, sweep)
        centre = where + radius * left
        offset = centre - where
        where = centre + _rot(where - centre, sweep)
        heading = _rot(heading, sweep)
        height += helix
        ijk = {first: offset[0], second: offset[1]}
        centre_words = " ".join(f"{CENTRE_LETTERS[k]}{ijk[k]:.6f}" for k in (first, second))
        lines.append(f"{'G3' if sweep > 0 else 'G2'} " + words(where, height, a) + " " + centre_words)
    lines.append("M2")
    return "\n".join(lines) + "\n"


CORNERS = {
    "line-line": [("line", 0.0, 60.0), ("line", math.radians(60), 50.0),
                  ("line", math.radians(-100), 60.0), ("line", math.radians(150), 40.0)],
    "line-arc": [("line", 0.0, 60.0), ("arc", math.radians(70), 40.0, math.radians(120)),
                 ("line", 0.0, 10.0)],
    "arc-line": [("line", 0.0, 30.0), ("arc", 0.0, 40.0, math.radians(-120)),
                 ("line", math.radians(-80), 60.0)],
    "arc-arc": [("line", 0.0, 30.0), ("arc", 0.0, 35.0, math.radians(100)),
                ("arc", math.radians(-60), 30.0, math.radians(-140)),
                ("arc", math.radians(110), 25.0, math.radians(90))],
}


def plan(tmp_path, text):
    path = tmp_path / "p.ngc"
    path.write_text(text)
    blocks = list(plan_program(path, ROBOT, LIMITS, start=START.tolist()))
    return path, blocks


def motion_of(blocks):
    moving = [b for b in blocks if len(b.t)]
    return (np.concatenate([b.t for b in moving]), np.concatenate([b.points for b in moving]),
            np.concatenate([b.joints for b in moving]))


def assert_within_joint_limits(t, points, joints):
    """As check.check_block_timing: speeds within 2 %, accelerations within 5 % of the
    limits, the first and last acceleration (from and to rest) left out."""
    th = np.column_stack([joints[:, :3], points[:, 3]])
    dt = np.diff(t)
    assert dt.min() > 0
    vel = np.diff(th, axis=0) / dt[:, None]
    acc = np.diff(vel, axis=0) / dt[1:, None]
    v_ratio = np.abs(vel).max(axis=0) / np.asarray(LIMITS.joint_velocity)
    a_ratio = np.abs(acc[1:-1]).max(axis=0) / np.asarray(LIMITS.joint_acceleration)
    assert (v_ratio <= 1.02).all(), v_ratio
    assert (a_ratio <= 1.05).all(), a_ratio


def check_blended(tmp_path, text, tolerance, min_corners, corner_speed=30.0, near=5.0):
    path, blocks = plan(tmp_path, text)
    moves = programmed(path)
    turns = [c for c in corners(moves) if math.radians(1) < c[1] < math.radians(170)]
    assert len(turns) >= min_corners  # the program really has its corners
    moving = [b for b in blocks if len(b.t)]
    # one chain: every block after the first goes on from the one before it
    assert all(b.continued for b in moving[1:]) and len(moving) >= 1
    t, points, joints = motion_of(blocks)
    speed = np.linalg.norm(np.diff(points[:, :3], axis=0), axis=1) / np.diff(t)
    mids = 0.5 * (points[1:, :3] + points[:-1, :3])
    for point, turn in turns:
        close = np.linalg.norm(mids - point, axis=1) < near
        assert close.any() and speed[close].min() > corner_speed, (point, np.degrees(turn))
    # the tool never stops between the first and the last sample
    assert speed[3:-3].min() > 1.0
    gap = Path(moves).distance(points[:, :3])
    assert gap.max() <= tolerance * (1 + 1e-6) + 1e-9, gap.max()
    # each move's middle is passed as programmed (no blend takes more than half a move)
    for m in moves:
        middle = m[len(m) // 2, :3]
        assert np.linalg.norm(points[:, :3] - middle, axis=1).min() < 0.6 * speed.max() * 1e-3
    assert_within_joint_limits(t, points, joints)
    return t, points, joints, moves, speed


@pytest.mark.parametrize("plane", sorted(PLANES))
@pytest.mark.parametrize("kind", sorted(CORNERS))
def test_corners_are_blended_within_p_and_the_limits(tmp_path, plane, kind):
    steps = CORNERS[kind]
    check_blended(tmp_path, program(plane, steps, 0.5), 0.5,
                  sum(1 for s in steps[1:] if s[1] != 0.0))


@pytest.mark.parametrize("kind", ["line-arc", "arc-arc"])
def test_helices_and_the_a_axis_are_blended(tmp_path, kind):
    """Helical arcs climbing 8 mm a move, A turning 20 deg a move: the corners blended,
    A smooth through them (no joint-3 kink: its acceleration within its limit) and
    never beyond the values programmed on either side."""
    steps = CORNERS[kind]
    text = program("G17", steps, 0.2, helix=8.0, a_per_move=20.0)
    t, points, joints, moves, speed = check_blended(tmp_path, text, 0.2,
                                                    sum(1 for s in steps[1:] if s[1] != 0.0))
    a = points[:, 3]
    assert a.min() >= -1e-9 and a.max() <= 20.0 * len(steps) + 1e-9
    assert np.all(np.diff(a) >= -1e-9)  # A only ever turns forward, as programmed


def test_the_a_axis_turning_through_line_corners_keeps_the_corner_speed(tmp_path):
    """A turning at different rates on two lines at a corner: the blend carries A from
    one rate to the other; the corner is not slowed to a crawl for it (before, the A
    axis' rate jumped there: a few mm/s)."""
    steps = [("line", 0.0, 80.0), ("line", math.radians(90), 80.0)]
    plain = check_blended(tmp_path, program("G17", steps, 1.0), 1.0, 1)[4]
    turning = check_blended(tmp_path, program("G17", steps, 1.0, a_per_move=40.0), 1.0, 1)[4]
    corner_plain = plain[len(plain) // 3: 2 * len(plain) // 3].min()
    corner_turning = turning[len(turning) // 3: 2 * len(turning) // 3].min()
    assert corner_turning > 0.5 * corner_plain


def test_collinear_lines_with_a_changing_rate_are_blended_for_a(tmp_path):
    """Straight on, A turning back (90 deg there and back over 300 mm): a blend smooths A
    alone, within P degrees of its programmed peak; the tool slows for A's joint to turn
    back within its acceleration, but does not stop, and slows less with a larger P."""
    slowest = []
    for tolerance in (0.1, 2.0):
        text = (f"G21 G90 G64 P{tolerance}\nG0 X-150 Y0 Z-1000 A0\nF12000\n"
                "G1 X0 A90\nG1 X150 A0\nM2\n")
        path, blocks = plan(tmp_path, text)
        moving = [b for b in blocks if len(b.t)]
        assert len(moving) == 2 and moving[1].points[0, 0] < -149  # the G0, then one chain
        t, points, joints = motion_of(blocks[1:])
        speed = np.linalg.norm(np.diff(points[:, :3], axis=0), axis=1) / np.diff(t)
        middle = np.abs(points[:-1, 0]) < 20.0
        slowest.append(speed[middle].min())
        assert slowest[-1] > 30.0
        assert_within_joint_limits(t, points, joints)
        assert 90.0 - tolerance * (1 + 1e-6) <= points[:, 3].max() <= 90.0 + 1e-9
        assert Path(programmed(path)).distance(points[:, :3]).max() < 1e-9  # straight on
    assert slowest[1] > 1.5 * slowest[0]


@pytest.mark.parametrize("tolerance", [0.02, 2.0])
def test_the_blend_grows_with_p_and_stays_within_it(tmp_path, tolerance):
    """A larger P: a larger blend (a faster corner), still within P."""
    steps = CORNERS["line-arc"]
    t, points, joints, moves, speed = check_blended(
        tmp_path, program("G17", steps, tolerance), tolerance, 1, corner_speed=10.0)
    gap = Path(moves).distance(points[:, :3])
    assert gap.max() > 0.3 * tolerance  # the corner is really cut, up to P


def test_g64_without_p_blends_as_far_as_half_a_move(tmp_path):
    """G64 alone (P0): no tolerance, the blend as large as half the shorter move allows;
    the corner still kept, every move's middle passed."""
    steps = CORNERS["arc-line"]
    text = program("G17", steps, 0)
    check_blended(tmp_path, text, math.inf, 1, near=40.0)


def test_g61_and_g61_1_stop_at_every_corner(tmp_path):
    for mode in ("G61", "G61.1"):
        text = program("G17", CORNERS["line-arc"] + CORNERS["line-line"][1:], 0.5)
        text = text.replace("G64 P0.5", mode)
        path, blocks = plan(tmp_path, text)
        moves = programmed(path)
        moving = [b for b in blocks if len(b.t)]
        assert len(moving) == len(moves) and not any(b.continued for b in moving)
        for b, m in zip(moving, moves):  # each move its own plan, ending at its end
            np.testing.assert_allclose(b.points[-1, :3], m[-1, :3], atol=1e-9)


@pytest.mark.parametrize("degrees,stops", [(175.0, False), (179.5, True)])
def test_a_reversal_stops_only_beyond_what_linuxcnc_blends(tmp_path, degrees, stops):
    """LinuxCNC stops where the path turns back within 2 degrees of straight back, and
    blends anything less."""
    steps = [("line", 0.0, 60.0), ("line", math.radians(degrees), 60.0)]
    path, blocks = plan(tmp_path, program("G17", steps, 0.5))
    moving = [b for b in blocks if len(b.t)]
    assert (len(moving) == 2) == stops
    t, points, joints = motion_of(blocks)
    assert_within_joint_limits(t, points, joints)
    gap = Path(programmed(path)).distance(points[:, :3])
    assert gap.max() <= 0.5 * (1 + 1e-6)


def test_tiny_arcs_beside_lines_are_blended_within_p_and_the_limits(tmp_path):
    """A quarter arc of 0.01 mm radius entered at 90 degrees, and an arc of a thousandth
    of a radian entered at 45: the corners blended (one chain, the tool never stops),
    within P and the limits.  (Q0: the naive CAM detector would make the tiny arc two
    lines, merged with the line before into one that the next then turns back on.)"""
    steps = [("line", 0.0, 50.0), ("arc", math.radians(90), 0.01, math.pi / 2),
             ("line", 0.0, 50.0), ("line", math.radians(-90), 50.0),
             ("arc", math.radians(45), 50.0, -0.001), ("line", math.radians(-60), 30.0)]
    check_blended(tmp_path, program("G17", steps, 0.05, feed=6000, q=0), 0.05, 4,
                  corner_speed=1.0)



@pytest.mark.parametrize("seed", range(6))
def test_random_corners_keep_within_p_plus_q_and_the_limits(tmp_path, seed):
    """Random paths of lines and arcs (radii from 0.01 mm, sweeps from a thousandth of
    a radian to most of a turn, turns at the corners up to 166 degrees) in a random
    plane, helices and A at times, random P and Q, feeds from slow to absurd: planned
    within P + Q of the program (the merged line within Q of it, the blend within P of
    that) and the joint limits, with a stop only where the path turns back (LinuxCNC's
    2 degrees)."""
    rng = np.random.default_rng(seed)
    for trial in range(4):
        steps = [("line", 0.0, rng.uniform(5, 40))]
        for _ in range(rng.integers(2, 6)):
            turn = rng.uniform(-2.9, 2.9) * (rng.random() < 0.8)
            if rng.random() < 0.5:
                steps.append(("line", turn, rng.uniform(0.05, 40)))
            else:
                steps.append(("arc", turn, rng.uniform(0.01, 40),
                              rng.choice([-1, 1]) * rng.uniform(0.001, 5.5)))
        tolerance = float(rng.choice([0, 0.001, 0.05, 0.5, 3]))
        q = float(rng.choice([0, 0, 0.01, 1]))
        text = program(str(rng.choice(sorted(PLANES))), steps, tolerance,
                       feed=float(rng.choice([3000, 30000, 300000])),
                       helix=float(rng.choice([0, 0, 5])), a_per_move=float(rng.choice([0, 0, 15])),
                       q=q)
        path, blocks = plan(tmp_path, text)
        t, points, joints = motion_of(blocks)
        assert np.isfinite(points).all() and np.isfinite(joints).all()
        assert_within_joint_limits(t, points, joints)
        moves = programmed(path)
        if tolerance > 0:
            gap = Path(moves).distance(points[:, :3]).max()
            assert gap <= (tolerance + q) * (1 + 1e-6) + 1e-9, (trial, gap)
        turned_back = sum(1 for _, turn in corners(moves) if turn > math.radians(177.5))
        plans = sum(1 for b in blocks if len(b.t) and not b.continued)
        assert plans <= 1 + turned_back, (trial, text)

# -- G64 Q: the naive CAM detector -------------------------------------------------------

def feed_points(path):
    """The programmed end points of the straight feeds, in order, with their lines."""
    return [(np.array(c.args[:4], float), c.line) for c in interpret(path)
            if c.name == "STRAIGHT_FEED"]


def merged_lines(path):
    from deltakins.planner import Line, segments
    return [i for i in segments(interpret(path), start=START.tolist()) if isinstance(i, Line)
            and not i.rapid]


def chord_gaps(start, points, end):
    chord = end[:3] - start[:3]
    queued = np.array([p[:3] for p in points]) - start[:3]
    along = np.clip(queued @ chord / (chord @ chord), 0.0, 1.0)
    return np.linalg.norm(queued - along[:, None] * chord, axis=1)


@pytest.mark.parametrize("q", [0.05, 0.5])
def test_g64_q_merges_collinear_feeds_within_q_and_no_more(tmp_path, q):
    """A zig-zag of 300 short G1 moves: each merged line holds the programmed points it
    replaces within Q of itself, and no line could take the next point (it would leave
    one beyond Q, or hold more than LinuxCNC's 101 points): merged, as far as Q allows."""
    rng = np.random.default_rng(7)
    x = np.cumsum(rng.uniform(0.5, 2.0, 300)) - 150.0
    y = 40.0 * np.sin(x / 40.0) + rng.uniform(-0.04, 0.04, 300)
    body = "\n".join(f"G1 X{a:.4f} Y{b:.4f}" for a, b in zip(x, y))
    path = tmp_path / "q.ngc"
    path.write_text(f"G21 G90 G64 P0.2 Q{q}\nG0 X-150 Y0 Z-1000\nF12000\n{body}\nM2\n")
    programmed_points = feed_points(path)
    lines = merged_lines(path)
    assert 1 < len(lines) < len(programmed_points)  # merged, not into one
    k, start = 0, np.array([-150.0, 0.0, -1000.0, 0.0])
    runs = []
    for line in lines:
        run = []
        while not np.allclose(programmed_points[k][0][:3], line.end[:3], atol=1e-12):
            run.append(programmed_points[k][0])
            k += 1
        assert line.source.line == programmed_points[k][1]  # the last move's line
        k += 1
        np.testing.assert_allclose(line.start[:3], start[:3], atol=1e-12)
        if run:
            assert chord_gaps(start, run, line.end).max() <= q * (1 + 1e-12)
        runs.append((start, run + [line.end]))
        start = line.end
    assert k == len(programmed_points)
    for (start, run), (_, following) in zip(runs, runs[1:]):
        if len(run) <= 100:  # LinuxCNC extends a run of at most 101 points
            assert chord_gaps(start, run, following[0]).max() > q


def test_g64_q_path_keeps_within_p_of_the_merged_line_and_p_plus_q_of_the_program(tmp_path):
    rng = np.random.default_rng(3)
    x = np.linspace(-120, 120, 200)
    y = rng.uniform(-0.08, 0.08, 200)
    body = "\n".join(f"G1 X{a:.4f} Y{b:.4f}" for a, b in zip(x, y))
    path = tmp_path / "q.ngc"
    path.write_text(f"G21 G90 G64 P0.3 Q0.1\nG0 X-120 Y0 Z-1000\nF30000\n{body}\nG1 Y80\nM2\n")
    blocks = list(plan_program(path, ROBOT, LIMITS, start=START.tolist()))
    t, points, joints = motion_of(blocks)
    lines = merged_lines(path)
    assert len(lines) < 100  # of 201
    merged = [np.linspace(m.start, m.end, int(m.length / 0.01) + 2) for m in lines]
    assert Path(merged).distance(points[:, :3]).max() <= 0.3 * (1 + 1e-6)
    assert Path(programmed(path)).distance(points[:, :3]).max() <= 0.4 * (1 + 1e-6)
    assert_within_joint_limits(t, points, joints)


def test_g64_q_merges_only_straight_feeds_at_one_feed(tmp_path):
    """G0 moves, a feed change, a move of A, an arc out of G17, G61 and Q0 each keep
    their moves apart; LinuxCNC's small XY arc becomes two lines through its middle."""
    def lines_of(body, mode="G64 P0.5 Q0.5"):
        path = tmp_path / "m.ngc"
        path.write_text(f"G21 G90 {mode}\nG0 X0 Y0 Z-1000\nF6000\n{body}\nM2\n")
        return merged_lines(path)

    straight = "G1 X10\nG1 X20\nG1 X30\n"
    assert len(lines_of(straight)) == 1
    assert len(lines_of(straight, "G64 P0.5 Q0")) == 3
    assert len(lines_of(straight, "G61")) == 3
    assert len(lines_of("G1 X10\nG1 X20 F3000\nG1 X30\n")) == 2   # a new feed: a new line
    assert len(lines_of("G1 X10\nG1 X20 A5\nG1 X30\n")) == 3      # A moves alone
    path = tmp_path / "r.ngc"
    path.write_text("G21 G90 G64 P0.5 Q0.5\nG0 X0 Y0 Z-1000\nF6000\nG1 X10\nG0 X20\n"
                    "G1 X30\nM2\n")
    from deltakins.planner import Line, segments
    items = [i for i in segments(interpret(path)) if isinstance(i, Line)]
    assert [i.rapid for i in items] == [True, False, True, False]
    # an arc in XY straying 0.02 mm from its chord: two lines, merged with the lines
    flat = lines_of("G1 X10\nG2 X30 Y0 I10 J-2500\nG1 X40\n")
    assert len(flat) == 1 and flat[0].end[0] == pytest.approx(40.0)
    # the same arc in XZ stays an arc
    from deltakins.planner import Arc
    path.write_text("G21 G90 G64 P0.5 Q0.5\nG0 X0 Y0 Z-1000\nF6000\nG18\nG1 X10\n"
                    "G2 X30 Z-1000 I10 K-2500\nG1 X40\nM2\n")
    kinds = [type(i).__name__ for i in segments(interpret(path)) if isinstance(i, (Line, Arc))]
    assert kinds == ["Line", "Line", "Arc", "Line"]


def test_g64_p_q_extremes_plan_within_the_limits(tmp_path):
    """P and Q of 0, huge and negative (rs274 takes a negative P as 0 and a negative Q as
    P): planned within the joint limits; a huge P blends as far as half the moves
    allow, a huge Q merges up to LinuxCNC's 101 points a line."""
    body = "\n".join(f"G1 X{-100 + 2 * k} Y{(k % 2) * 3}" for k in range(150))
    # (the first move goes nowhere: within any Q of the next, it merges with it)
    for mode, most in [("G64 P0 Q0", 150), ("G64 P1000000 Q1000000", 2),
                       ("G64 P-5 Q-5", 150), ("G64 P-5 Q0.5", 149)]:
        path = tmp_path / "x.ngc"
        path.write_text(f"G21 G90 {mode}\nG0 X-100 Y0 Z-1000\nF30000\n{body}\nM2\n")
        assert len(merged_lines(path)) == most
        blocks = list(plan_program(path, ROBOT, LIMITS, start=START.tolist()))
        t, points, joints = motion_of(blocks)
        assert_within_joint_limits(t, points, joints)
        np.testing.assert_allclose(points[-1, :2], [198, 3], atol=1e-9)


# -- adversarial ---------------------------------------------------------------------

@pytest.mark.parametrize("q", ["Q0", "Q0.001"])
def test_thousands_of_tiny_collinear_moves_plan_in_bounded_time_and_memory(tmp_path, q):
    """5,000 moves of 0.01 mm, blended (Q0) or merged by the naive CAM detector: checked
    (and so planned) by the command within its time and memory, exit 0."""
    from support.hostile import SIM as CONFIG, deltakins, expect
    body = "\n".join(f"G1 X{0.01 * (k + 1):.2f}" for k in range(5000))
    path = tmp_path / "tiny.ngc"
    path.write_text(f"G21 G90 G64 P0.01 {q}\nG0 X0 Y0 Z-1000\nF6000\n{body}\nM2\n")
    expect(deltakins("check", path, "--config", CONFIG, timeout=60, memory=2 * 2**30), 0)


def test_a_zero_radius_arc_beside_lines_is_refused_at_its_line(tmp_path):
    from support.hostile import SIM as CONFIG, deltakins, expect
    path = tmp_path / "zero.ngc"
    path.write_text("G21 G90 G64 P0.1\nG0 X0 Y0 Z-1000\nF600\nG1 X10\nG2 X10 Y0 I0 J0\n"
                    "G1 X20\nM2\n")
    expect(deltakins("check", path, "--config", CONFIG), 2, f"{path}:5: ")


def test_g64_q_merges_the_moves_linuxcncs_own_canon_merges(tmp_path):
    """LinuxCNC 2.9's task and motion, headless (tests/support/lcnc_session.py): a merged move
    carries its last line's number, so motion.program-line shows which moves its naive
    CAM detector merged (a zig-zag within Q, a flat XY arc as two lines with the lines
    beside it, not across a G0, a corner or the end): the same lines as our moves'."""
    from support import lcnc_session, linuxcnc
    linuxcnc.require("session")
    program_text = ("G21 G90 G64 P0.5 Q0.1\nG0 X0 Y0 Z0\nF2400\nG1 X10 Y0.05\nG1 X20 Y0\n"
                    "G1 X30 Y0.08\nG1 X40 Y0\nG1 X50 Y5\nG1 X60 Y5\nG2 X80 Y5 I10 J-2000\n"
                    "G1 X90 Y5\nG0 X100 Y5\nG1 X110 Y5\nG1 X120 Y5\nM2\n")
    session = lcnc_session.run(program_text, {"motion.program-line": "s"}, timeout=120.0)
    assert "done" in session.display, session.output
    theirs = []
    for line in session.rows["motion.program-line"].astype(int):
        if line and (not theirs or theirs[-1] != line):
            theirs.append(line)
    path = tmp_path / "q.ngc"
    path.write_text(program_text)
    from deltakins.planner import Arc, Line, segments
    ours = [i.source.line for i in segments(interpret(path), start=[0, 0, 0, 0])
            if isinstance(i, (Line, Arc)) and i.length > 0]
    assert theirs == ours == [7, 8, 11, 12, 14]


def test_a_move_beyond_any_workspace_is_a_plan_error_at_its_line():
    """Ends 1e301 mm apart (a length that is not a finite number): refused at the
    move's line, never gridded or blended."""
    from deltakins.planner import Line, PlanError, Planner, Source
    near = Line(START.copy(), np.array([10.0, 0, -1000, 0]), False, 100.0, Source("p.ngc", 3))
    far = Line(near.end, np.array([1e301, 0, -1000, 0]), False, 100.0, Source("p.ngc", 4))
    with pytest.raises(PlanError, match=r"^p\.ngc:4: the move goes beyond any workspace") as err:
        list(Planner(ROBOT, LIMITS).plan([near, far]))
    assert err.value.kind == "workspace"
