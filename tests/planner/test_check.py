"""deltakins check: every kind of violation found at its line, along the whole path
(an arc whose end points are reachable but whose middle is not), good programs pass."""
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from support import ROOT

import deltakins as dk
from deltakins.check import CheckConfig, check_program
from deltakins.config import Ini
from deltakins.planner import MotionLimits, limits_from_ini

SIM = (ROOT / "configs" / "sim.ini").read_text()
RELAXED = {"MIN_LIMIT = -60.0": "MIN_LIMIT = -90.0", "SWING_LIMIT = 35.0": "SWING_LIMIT = 60.0",
           "ELBOW_MAX = 170.0": "ELBOW_MAX = 179.0", "MIN_CONDITIONING = 0.05": "MIN_CONDITIONING = 0.0"}


def config(tmp_path, obstacles=False, **override):
    text = SIM if obstacles else SIM[:SIM.index("[OBSTACLE_0]")]
    for old, new in RELAXED.items():
        text = text.replace(old, new)
    for key, value in override.items():
        lines = [ln if not ln.startswith(f"{key} =") else f"{key} = {value}" for ln in text.splitlines()]
        text = "\n".join(lines)
    path = tmp_path / "m.ini"
    path.write_text(text)
    return path


def program(tmp_path, body):
    path = tmp_path / "p.ngc"
    path.write_text("G21 G90 G64\nG0 X0 Y0 Z-1000\n" + body + "\nM2\n")
    return path


def kinds(violations):
    return sorted({(v.line, v.kind.split("_")[0] if v.kind.startswith("joint") else v.kind)
                   for v in violations})


def test_good_programs_pass():
    for name in ("pick_and_place.ngc", "adept_cycle.ngc", "arcs.ngc", "calibration_poses.ngc"):
        assert check_program(ROOT / "gcode" / name, ROOT / "configs" / "sim.ini") == []


def test_an_arc_reachable_at_both_ends_but_not_in_the_middle(tmp_path):
    prog = program(tmp_path, "G1 X-600 Z-1200 F6000\nG18\nG2 X600 Z-1200 I600 K0\nG17")
    found = check_program(prog, config(tmp_path))
    assert {v.line for v in found} == {5}  # the end points (lines 3 and 5) are fine
    (out,) = [v for v in found if v.kind == "workspace"]
    assert "outside the workspace at (" in str(out) and str(out).startswith(f"{prog}:5: ")
    assert out.point[2] < -1700  # well down the arc
    from deltakins import Delta
    robot = Delta.from_ini(ROOT / "configs" / "sim.ini")
    robot.inverse([-600.0, 0.0, -1200.0]), robot.inverse([600.0, 0.0, -1200.0])  # reachable


def test_active_joint_limit(tmp_path):
    prog = program(tmp_path, "G1 Z-1700 F6000\nG1 Z-1000")
    found = check_program(prog, config(tmp_path, MIN_LIMIT=-60.0))
    # going down (line 3) and coming back up from there (line 4)
    assert {(v.line, v.kind) for v in found} == {(n, f"joint_limit_{j}") for n in (3, 4)
                                                 for j in range(3)}
    assert "beyond [JOINT_0]MIN_LIMIT = -60" in str(found[0])


def test_passive_limits(tmp_path):
    prog = program(tmp_path, "G1 X900 F6000\nG1 X0\nG1 Z-1745\nG1 Z-1000")
    found = check_program(prog, config(tmp_path, SWING_LIMIT=35.0, ELBOW_MAX=150.0))
    got = {(v.line, v.kind) for v in found}
    assert got == {(3, "swing"), (4, "swing"), (5, "elbow_max"), (6, "elbow_max")}


def test_singularity(tmp_path):
    prog = program(tmp_path, "G1 Z-1745 F6000")
    found = check_program(prog, config(tmp_path, MIN_CONDITIONING=0.15))
    assert [(v.line, v.kind) for v in found] == [(3, "singularity")]
    assert "too close to a singularity" in str(found[0])


def test_collisions_with_the_table_and_the_post(tmp_path):
    prog = program(tmp_path, "G1 Z-1240 F6000\nG0 Z-1000\nG0 X520 Y-520 Z-1000\nG0 X0 Y0")
    found = check_program(prog, config(tmp_path, obstacles=True))
    got = {(v.line, v.kind) for v in found}
    assert (3, "collision OBSTACLE_0") in got
    table = next(v for v in found if v.line == 3)
    assert "the tool, forearm 0, forearm 1 and forearm 2 collide with [OBSTACLE_0]" in str(table)
    assert any(line == 5 and kind.endswith("OBSTACLE_1") for line, kind in got)
    assert not any(line == 2 for line, _ in got)
    assert (4, "collision OBSTACLE_0") in got  # it starts down there


def test_joint_speed_and_acceleration_of_the_planned_trajectory(tmp_path):
    """The planner keeps to the limits; planned with twice the machine's limits, the
    trajectory is caught at the lines where it is too fast."""
    cfg = CheckConfig.from_ini(config(tmp_path))
    machine = limits_from_ini(cfg.ini)
    doubled = MotionLimits([2 * v for v in machine.joint_velocity], [2 * a for a in machine.joint_acceleration],
                     2 * machine.linear_velocity, 2 * machine.linear_acceleration)
    prog = program(tmp_path, "G1 X-300 Y-300 Z-1100 F60000\nG4 P0.1\nG1 X300 Y300 Z-900\nG4 P0.1")
    found = check_program(prog, cfg, planner_limits=doubled)
    got = {(v.line, v.kind.split("_")[0]) for v in found}
    assert (3, "velocity") in got or (3, "acceleration") in got
    assert (5, "velocity") in got or (5, "acceleration") in got
    assert check_program(prog, cfg) == []  # planned with the machine's own limits: fine


def test_command_line_exit_codes(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "deltakins", "check", *args],
                              capture_output=True, text=True, cwd=ROOT)
    ok = run("gcode/adept_cycle.ngc")
    assert ok.returncode == 0 and ok.stdout.strip().endswith(": ok")
    bad = program(tmp_path, "G1 Z-1240 F6000")
    proc = run(str(bad), "--config", "configs/sim.ini")
    assert proc.returncode == 1 and f"{bad}:3: the tool, forearm 0" in proc.stdout
    assert all(line.startswith(f"{bad}:3: ") for line in proc.stdout.splitlines())
    broken = tmp_path / "broken.ngc"
    broken.write_text("G21\nG1 X1 X2\nM2\n")
    proc = run(str(broken))
    assert proc.returncode == 2 and proc.stderr.startswith(f"{broken}:2: ")
    proc = run("gcode/adept_cycle.ngc", "--config", str(tmp_path / "none.ini"))
    assert proc.returncode == 2 and "cannot read" in proc.stderr


def test_the_failing_example_fails_where_it_says():
    found = check_program(ROOT / "gcode" / "check_fails.ngc", ROOT / "configs" / "sim.ini")
    by_line = {}
    for v in found:
        by_line.setdefault(v.line, set()).add(v.kind)
    assert "workspace" in by_line[8]
    assert "collision OBSTACLE_0" in by_line[10]
    assert "joint_limit_0" in by_line[12]
    assert not ({7, 9} & set(by_line))  # the moves to the start points are fine


def test_preview_draws_the_path_and_marks_the_violations(tmp_path):
    import pytest
    pytest.importorskip("matplotlib")
    from deltakins.preview import preview
    out = tmp_path / "p.png"
    result = preview(ROOT / "gcode" / "adept_cycle.ngc", ROOT / "configs" / "sim.ini", out)
    assert out.stat().st_size > 10_000 and result["violations"] == []
    assert 5.0 < result["duration"] < 20.0
    result = preview(ROOT / "gcode" / "check_fails.ngc", ROOT / "configs" / "sim.ini", out)
    assert len(result["violations"]) >= 3 and result["duration"] != result["duration"]  # NaN


def test_a_link_through_a_thin_obstacle_is_caught_whatever_its_length():
    """The segments are tested whole: a 10 mm plate crossed by a long link between two
    of any fixed number of sample points is still a collision."""
    from deltakins.check import Obstacle
    plate = Obstacle("plate", "box", np.array([-500.0, -500.0, -5.0]), np.array([500.0, 500.0, 5.0]))
    post = Obstacle("post", "cylinder", np.array([0.0, 0.0, -100.0]), np.array([3.0, 0.0, 100.0]))
    # through it, stopping 1 mm short, beside it, wholly inside it
    a = np.array([[0.0, 0.0, -2000.0], [10.0, 10.0, -2000.0], [600.0, 0.0, -1.0], [0.0, 0.0, -2.0]])
    b = np.array([[0.0, 0.0, 1999.0], [10.0, 10.0, -6.0], [800.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    assert plate.hits(a, b, 0.0).tolist() == [True, False, False, True]
    assert plate.hits(a, b, 1.5).tolist() == [True, True, False, True]  # 1 mm short, 1.5 of margin
    # the post: crossed at its axis, passed 4 mm beside it, above it, inside it
    c = np.array([[-50.0, 0.0, 0.0], [-50.0, 4.0, 0.0], [-50.0, 0.0, 150.0], [1.0, 0.0, -90.0]])
    d = np.array([[50.0, 0.0, 0.0], [50.0, 4.0, 0.0], [50.0, 0.0, 150.0], [1.0, 0.0, 90.0]])
    assert post.hits(c, d, 0.0).tolist() == [True, False, False, True]
    assert post.hits(c, d, 1.5).tolist() == [True, True, False, True]


def grazing_segments(rng, n, lo, hi):
    """Random segments, a third of them parallel to an axis (d = 0 in the slab test),
    some starting or ending exactly on a face of [lo, hi] grown by 5 (the margin)."""
    a = rng.uniform(-250, 250, (n, 3))
    b = rng.uniform(-250, 250, (n, 3))
    axis = rng.integers(0, 3, n)
    parallel = rng.random(n) < 0.33
    b[parallel, axis[parallel]] = a[parallel, axis[parallel]]
    on_face = rng.random(n) < 0.2
    face = np.where(rng.random(n) < 0.5, np.asarray(lo)[axis] - 5.0, np.asarray(hi)[axis] + 5.0)
    a[on_face, axis[on_face]] = face[on_face]
    return a, b


def test_the_c_obstacle_test_decides_as_the_numpy_form():
    """dk_obstacle.c against the check's former numpy form (tests/support/reference.py), every
    decision the same, grazing and axis-parallel segments included."""
    from deltakins.check import Obstacle
    from support.reference import segments_hit
    rng = np.random.default_rng(11)
    shapes = [("box", [-100.0, -60.0, -30.0], [80.0, 90.0, 20.0]),
              ("box", [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]),          # a point
              ("cylinder", [20.0, -10.0, -50.0], [40.0, 0.0, 70.0]),
              ("cylinder", [0.0, 0.0, 5.0], [0.0, 0.0, 5.0])]      # a line, a point
    for kind, lo, hi in shapes:
        ob = Obstacle(kind, kind, np.array(lo), np.array(hi))
        a, b = grazing_segments(rng, 20000, lo if kind == "box" else [lo[0], lo[1], lo[2]],
                                hi if kind == "box" else [hi[0], hi[0], hi[2]])
        for margin in (0.0, 5.0, 120.0):
            ours = ob.hits(a, b, margin)
            assert ours.shape == (20000,)
            assert np.array_equal(ours, segments_hit(kind, lo, hi, a, b, margin)), (kind, margin)
        # any shape of leading axes: the check's (N, 7, 3) bodies
        assert np.array_equal(ob.hits(a.reshape(100, 200, 3), b.reshape(100, 200, 3), 5.0),
                              segments_hit(kind, lo, hi, a, b, 5.0).reshape(100, 200))


@pytest.mark.parametrize("bad, box_refused, cylinder_refused", [
    ("nan_point", True, True), ("inf_point", True, True), ("negative_margin", True, True),
    ("nan_margin", True, True), ("inverted_box", True, True),  # also z_min > z_max
    ("negative_radius", False, True)])
def test_the_obstacle_test_refuses_what_is_not_a_segment_or_an_obstacle(bad, box_refused,
                                                                        cylinder_refused):
    from deltakins._kins import ffi, lib
    a, b = np.zeros((2, 3)), np.ones((2, 3))
    lo, hi, margin, radius = np.array([-1.0, -1.0, -1.0]), np.array([1.0, 1.0, 1.0]), 1.0, 2.0
    if bad == "nan_point":
        a[1, 2] = np.nan
    elif bad == "inf_point":
        b[0, 0] = -np.inf
    elif bad == "negative_margin":
        margin = -0.5
    elif bad == "nan_margin":
        margin = np.nan
    elif bad == "inverted_box":
        lo[1] = 3.0
    elif bad == "negative_radius":
        radius = -1.0
    pa, pb = ffi.from_buffer("double[]", a), ffi.from_buffer("double[]", b)
    for refused, call in (
            (box_refused, lambda out: lib.dk_segments_hit_box(
                pa, pb, 2, ffi.from_buffer("double[]", lo), ffi.from_buffer("double[]", hi),
                margin, out)),
            (cylinder_refused, lambda out: lib.dk_segments_hit_cylinder(
                pa, pb, 2, 0.0, 0.0, lo[1], hi[1], radius, margin, out))):
        hit = np.full(2, 7, dtype=np.uint8)
        rc = call(ffi.from_buffer("uint8_t[]", hit))
        assert (rc == -lib.DK_BAD_ARGUMENT) == refused
        assert (hit.tolist() == [7, 7]) == refused  # nothing written on a refusal
    out = ffi.from_buffer("uint8_t[]", np.zeros(2, dtype=np.uint8))
    for n, first in ((2, ffi.NULL), (-1, pa)):
        assert lib.dk_segments_hit_box(first, pb, n, ffi.from_buffer("double[]", hi),
                                       ffi.from_buffer("double[]", hi), 1.0, out) == -lib.DK_BAD_ARGUMENT


def test_exact_segments_agree_with_dense_sampling():
    from deltakins.check import Obstacle
    rng = np.random.default_rng(7)
    box = Obstacle("box", "box", np.array([-100.0, -60.0, -30.0]), np.array([80.0, 90.0, 20.0]))
    cyl = Obstacle("cyl", "cylinder", np.array([20.0, -10.0, -50.0]), np.array([40.0, 0.0, 70.0]))
    a = rng.uniform(-250, 250, (3000, 3))
    b = rng.uniform(-250, 250, (3000, 3))
    f = np.linspace(0.0, 1.0, 4001)[None, :, None]
    samples = a[:, None] + f * (b - a)[:, None]
    for ob in (box, cyl):
        exact = ob.hits(a, b, 5.0)
        dense = ob.inside(samples, 5.0).any(axis=1)
        assert np.all(exact >= dense)                 # never misses what the samples see
        assert (exact != dense).sum() <= 3            # and only grazing segments differ
        assert 300 < exact.sum() < 2900


def _c_rates(t, th, vmax, amax, skip_first, skip_last):
    from deltakins.check import _worst_rates

    speed, accel = _worst_rates(t, th, vmax, amax, skip_first=skip_first, skip_last=skip_last)
    return tuple((r.excess, r.value, r.sample, r.column) for r in (speed, accel))


@settings(max_examples=300, deadline=None)
@given(data=st.data(), n=st.integers(0, 40), w=st.integers(1, 9),
       skip_first=st.integers(0, 1), skip_last=st.integers(0, 1))
def test_the_c_rates_are_the_numpy_forms(data, n, w, skip_first, skip_last):
    """The check's joint rates (csrc/planner/dk_rates.c) against their former numpy
    form (reference.worst_rates): the same worst excess, value, sample and column to
    the bit, with repeated times (one sample) and ties (the first kept)."""
    from support.reference import worst_rates

    steps = data.draw(st.lists(st.sampled_from([0.0, 1e-13, 0.001, 0.001, 0.0005]),
                               min_size=n, max_size=n))
    t = np.cumsum(np.array([0.0] + steps))[:n] if n else np.zeros(0)
    values = st.floats(-1e3, 1e3, allow_nan=False) | st.sampled_from([0.0, 1.0, -1.0])
    th = np.array(data.draw(st.lists(st.lists(values, min_size=w, max_size=w),
                                     min_size=n, max_size=n))).reshape(n, w)
    limit = st.floats(1e-3, 1e6) | st.just(float("inf"))
    vmax = np.array(data.draw(st.lists(limit, min_size=w, max_size=w)))
    amax = np.array(data.draw(st.lists(limit, min_size=w, max_size=w)))
    assert _c_rates(t, th, vmax, amax, skip_first, skip_last) == \
        worst_rates(t, th, vmax, amax, skip_first, skip_last)


def test_a_rate_that_is_not_finite_is_the_worst():
    """A planned sample that is not finite is a violation, not a figure left out (the
    numpy form's argmax would have named it, its comparison not reported it)."""
    t = np.arange(6) * 0.001
    th = np.zeros((6, 3))
    th[:, 1] = np.arange(6) * 0.5  # 500 deg/s: over a 100 deg/s limit
    th[3, 2] = np.nan
    speed, accel = _c_rates(t, th, np.full(3, 100.0), np.full(3, 1e9), 1, 1)
    assert speed[0] == np.inf and speed[2:] == (3, 2)
    assert accel[0] == np.inf and accel[3] == 2


@pytest.mark.parametrize("change", ["columns", "zero limit", "nan limit", "negative limit",
                                    "negative skip", "nan margin", "negative n"])
def test_the_rates_refuse_what_is_not_a_block(change):
    from deltakins._planner import ffi, lib

    n, w = 5, 3
    t, th = np.arange(n) * 0.001, np.zeros((n, w))
    vmax, amax = np.full(w, 10.0), np.full(w, 10.0)
    args = dict(n=n, w=w, skip=0, margin=1.02)
    if change == "columns":
        args["w"] = lib.DK_RATES_MAX_COLUMNS + 1
        th = np.zeros((n, args["w"]))
        vmax = amax = np.full(args["w"], 10.0)
    elif change == "zero limit":
        vmax[1] = 0.0
    elif change == "nan limit":
        amax[2] = np.nan
    elif change == "negative limit":
        vmax[0] = -1.0
    elif change == "negative skip":
        args["skip"] = -1
    elif change == "nan margin":
        args["margin"] = np.nan
    elif change == "negative n":
        args["n"] = -1
    speed, accel = ffi.new("dk_rate_worst *"), ffi.new("dk_rate_worst *")
    status = lib.dk_rates_worst(args["n"], ffi.from_buffer("double[]", t),
                                ffi.from_buffer("double[]", th), args["w"],
                                ffi.from_buffer("double[]", vmax), ffi.from_buffer("double[]", amax),
                                args["margin"], 1.05, args["skip"], 0, speed, accel)
    assert status == -lib.DK_BAD_ARGUMENT


@pytest.mark.parametrize("conditioning", [True, False])
def test_the_checks_figures_are_the_kinematics_own(conditioning):
    """dk_check_points gives at each point what the kinematics' functions give one by
    one (inverse_status, passive_angles, condition_number: to the bit; links: the
    bodies' segments, to rounding of the trigonometry), NaN where the point has no pose,
    in blocks across its 64-point stride."""
    import dataclasses

    from deltakins.check import BODIES, _figures

    cfg = CheckConfig.from_ini(Ini.read(ROOT / "configs" / "sim.ini"))
    cfg = dataclasses.replace(cfg, min_conditioning=0.05 if conditioning else 0.0)
    robot = cfg.robot
    rng = np.random.default_rng(5)
    pts = np.column_stack([rng.uniform(-500, 500, (300, 2)), rng.uniform(-1400, -500, 300),
                           rng.uniform(-90, 90, 300)])
    pts[7, 1] = np.nan
    pts[8] = [0.0, 0.0, -100.0, 0.0]  # above the base: no pose
    at = _figures(cfg, pts)
    theta, status = robot.inverse_status(pts[:, :3])
    assert np.array_equal(at.status, status) and (status != 0).sum() > 10
    assert np.array_equal(at.theta, theta, equal_nan=True)
    ok = status == 0
    swing, elbow = robot.passive_angles(pts[ok, :3])
    assert np.array_equal(at.swing[ok], np.abs(swing).max(axis=1))
    assert np.array_equal(at.elbow_lo[ok], elbow.min(axis=1))
    assert np.array_equal(at.elbow_hi[ok], elbow.max(axis=1))
    if conditioning:
        assert np.array_equal(at.cond[ok], robot.condition_number(pts[ok, :3]))
    else:
        assert at.cond is None
    links = robot.links(pts[ok], theta[ok])
    n = int(ok.sum())
    tool = pts[ok, :3]
    starts = np.stack([tool] + [a for i in range(3) for a in
                                (np.broadcast_to(links.base[i], (n, 3)), links.elbow[:, i])], axis=1)
    ends = np.stack([tool + [0.0, 0.0, robot.lE]] + [b for i in range(3) for b in
                                                     (links.elbow[:, i], links.joint[:, i])], axis=1)
    assert at.starts.shape == at.ends.shape == (300, BODIES, 3)
    assert np.allclose(at.starts[ok], starts, rtol=0, atol=1e-9)
    assert np.allclose(at.ends[ok], ends, rtol=0, atol=1e-9)
    for values in (at.swing, at.elbow_lo, at.elbow_hi, at.starts, at.ends):
        assert np.isnan(values[~ok]).all()


def test_the_checks_figures_refuse_a_bad_call():
    from deltakins._kins import ffi, lib

    robot = dk.Delta.from_ini(Ini.read(ROOT / "configs" / "sim.ini"))
    n = 3
    xyz = np.zeros((n, 3))
    bufs = [np.empty(n * k) for k in (3, 1, 1, 1, 1, 21, 21)]
    status = np.empty(n, np.int32)
    ptr = [ffi.from_buffer("double[]", b) for b in bufs]

    def call(model=robot._model, count=n, branch=lib.DK_ELBOW_OUT, points=None):
        return lib.dk_check_points(model, count, points if points is not None else
                                   ffi.from_buffer("double[]", xyz), branch, ptr[0],
                                   ffi.from_buffer("int32_t[]", status), *ptr[1:])

    assert call() == n  # three points at the origin of the base: none reachable
    for bad in (dict(model=ffi.NULL), dict(count=-1), dict(branch=7), dict(points=ffi.NULL)):
        assert call(**bad) == -lib.DK_BAD_ARGUMENT, bad
