"""The extra axes B C (joints 4, 5, deg) and U V W (joints 6-8, mm) pass through to
their joints as LinuxCNC's rotarydeltakins passes them (joint n = axis n), where
[TRAJ]COORDINATES and [KINS]JOINTS have them: planned with their joints' limits, checked against them, blended, on motion's
joint pins and in the trace.  Where the machine lacks an axis its word is refused at its
line, never dropped."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from support.hostile import SIM, config, deltakins, expect, program
import deltakins as dk
from deltakins.planner.blend import corner
from deltakins.planner.path import Line, Source, segments
from deltakins.gcode import interpret
from deltakins.run import run_program

_JOINT = ("TYPE = {type}\nHOME = 0.0\nMIN_LIMIT = {lo}\nMAX_LIMIT = {hi}\n"
          "MAX_VELOCITY = {v}\nMAX_ACCELERATION = {a}\nSCALE = 10.0\nFERROR = 1.0\n"
          "MIN_FERROR = 0.1\n")


def six_axes(tmp_path, b=None, c=None, joints=6, coordinates="XYZABC", hal=True, uvw=None):
    """sim.ini with joints 4 (B) and 5 (C), and with joints=9 6-8 (U V W): ``b``,
    ``c``, ``uvw`` dicts of limits (``uvw`` for each of U V W)."""
    limits = {"lo": -360, "hi": 360, "v": 360, "a": 3600}
    sections = [("ANGULAR", {**limits, **(b or {})}), ("ANGULAR", {**limits, **(c or {})})]
    sections += [("LINEAR", {**limits, **(uvw or {})})] * 3
    extra = "".join(f"\n[JOINT_{n}]\n{_JOINT.format(type=kind, **lim)}"
                    for n, (kind, lim) in zip(range(4, 9), sections) if n < max(joints, 6))
    loop = tmp_path / "extra.hal"
    loop.write_text("".join(f"net j{n}-pos joint.{n}.motor-pos-cmd => joint.{n}.motor-pos-fb\n"
                            for n in range(4, joints)))
    changes = {"KINS": {"JOINTS": str(joints)}, "TRAJ": {"COORDINATES": coordinates}}
    if hal:
        changes["HAL"] = {"HALFILE": f"sim.hal\nHALFILE = {loop}"}
    return config(tmp_path, changes, extra=extra)


def run_traced(tmp_path, ini, text):
    """The program ``text`` run on ``ini``: its summary and its trace's columns."""
    prog = program(tmp_path, text)
    trace = tmp_path / "t.csv"
    s = run_program(prog, ini, trace=str(trace))
    assert s.aborted is None
    return s, trace_rows(trace)


def trace_rows(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}


def test_b_and_c_follow_the_path_to_their_joints(tmp_path):
    """G1 X100 B90 C45: B and C move in proportion to the path, every servo sample
    (against the straight line's own parameter), and reach their ends; the summary's
    peak speeds of joints 4 and 5 are theirs."""
    ini = six_axes(tmp_path)
    s, t = run_traced(tmp_path, ini, "G21 G90 G61\nG0 X0 Y0 Z-900\nG1 X100 B90 C45 F6000\n"
                   "G1 X0 B0 C-30\nM2\n")
    assert list(t)[-3:] == ["line", "b", "c"]
    first = t["line"] == 3
    frac = t["x"][first] / 100.0
    # (the trace's 6 decimals)
    np.testing.assert_allclose(t["b"][first], 90.0 * frac, atol=2e-6)
    np.testing.assert_allclose(t["c"][first], 45.0 * frac, atol=2e-6)
    second = t["line"] == 4
    frac = 1.0 - t["x"][second] / 100.0
    np.testing.assert_allclose(t["c"][second], 45.0 - 75.0 * frac, atol=2e-6)
    assert t["b"][-1] == 0.0 and t["c"][-1] == -30.0
    # the tool moves 100 mm/s: B turns 90 deg/s, C 45 then 75 deg/s
    assert s.peak_joint_speed[4] == pytest.approx(90.0, rel=0.02)
    assert s.peak_joint_speed[5] == pytest.approx(75.0, rel=0.02)
    assert len(s.peak_joint_speed) == 6


def test_the_joints_pins_carry_b_and_c(tmp_path):
    """motion's joint.4 and joint.5 pins are the commanded B and C (rotarydeltakins'
    identity), axis.b/axis.c.pos-cmd too, at the end of the program."""
    from deltakins.config import Ini
    from deltakins.pipeline import Machine, plan, verify
    from deltakins.run import wire

    ini = six_axes(tmp_path)
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG1 X50 B-20 C33 F6000\nM2\n")
    machine = Machine.from_config(Ini.read(ini))
    verified = verify(machine, prog, keep_samples=10**6)
    hal, motion = wire(machine.ini, plan(machine, prog, verified))
    try:
        hal.start()
        while not motion.done and hal.time_ns < 5e9:
            hal.advance(0.05)
        assert motion.done and motion.aborted is None
        pins = hal.pins
        assert pins["joint.4.pos-cmd"].value == pins["axis.b.pos-cmd"].value == -20.0
        assert pins["joint.5.pos-cmd"].value == pins["axis.c.pos-cmd"].value == 33.0
        assert pins["joint.3.pos-cmd"].value == 0.0
    finally:
        hal.close()


def test_a_pure_b_move_takes_its_feed_in_degrees_per_minute(tmp_path):
    """A move of B alone: F is deg/min (LinuxCNC's rule for a rotary-only move)."""
    ini = six_axes(tmp_path)
    s, t = run_traced(tmp_path, ini, "G21 G90\nG0 X0 Y0 Z-900\nG1 B90 F600\nM2\n")
    rows = t["line"] == 3
    speed = np.diff(t["b"][rows]) / np.diff(t["t"][rows])
    assert speed.max() == pytest.approx(10.0, rel=1e-6)  # 90 deg at 10 deg/s
    # at least 9 s (the planner's grid ramps over its first 2 deg: 0.4 s more)
    assert 9.0 < t["t"][rows][-1] - t["t"][rows][0] < 9.5
    np.testing.assert_allclose(t["x"][rows], 0.0, atol=1e-6)  # the tool holds its point


def test_b_and_c_keep_to_their_joints_velocity_limits(tmp_path):
    """[JOINT_4]MAX_VELOCITY 30 deg/s: the tool slows so that B does not exceed it."""
    ini = six_axes(tmp_path, b={"v": 30})
    s, t = run_traced(tmp_path, ini, "G21 G90\nG0 X0 Y0 Z-900\nG1 X100 B90 F6000\nM2\n")
    speed = np.abs(np.diff(t["b"])) / np.diff(t["t"])
    assert speed.max() <= 30.0 * 1.02
    assert speed.max() > 25.0  # and it does go at about its limit
    assert s.duration > 3.0


def test_b_beyond_its_joint_limit_is_refused_at_its_line(tmp_path):
    ini = six_axes(tmp_path, b={"hi": 60})
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG1 X10 F600\nG1 B90\nM2\n")
    expect(deltakins("check", prog, "--config", ini), 1,
           "p.ngc:4: joint 4 at 90.000 deg is beyond [JOINT_4]MAX_LIMIT = 60")
    expect(deltakins("run", prog, "--config", ini), 1, "p.ngc:4:")


def test_offsets_and_inches_apply_to_b_as_linuxcnc(tmp_path):
    """G92 B10 makes the current B read 10; G20 scales X Y Z, never B (degrees)."""
    ini = six_axes(tmp_path)
    from deltakins.gcode import options_from_ini
    from deltakins.config import Ini

    prog = program(tmp_path, "G21 G90\nG92 B10\nG1 B20 F600\nG20\nG1 X1 B-5\nM2\n")
    items = [i for i in segments(interpret(prog, **options_from_ini(Ini.read(ini))),
                                 start=np.zeros(6)) if isinstance(i, Line)]
    assert items[0].end[4] == pytest.approx(10.0)   # program 20 - G92's 10
    assert items[1].end[0] == pytest.approx(25.4)
    assert items[1].end[4] == pytest.approx(-15.0)  # -5 deg, not inches


def test_a_blend_with_b_moving_keeps_b_within_the_tolerance():
    """A G64 P corner where B changes its rate: B runs a cubic through the blend, its
    joint's speed continuous, within P of its programmed course."""
    src = Source("p.ngc", 1)
    p0, p1, p2 = (np.array(v, dtype=float) for v in (
        [0, 0, -900, 0, 0, 10], [100, 0, -900, 0, 30, 10], [100, 100, -900, 0, 90, 10]))
    l1, l2 = Line(p0, p1, False, 100.0, src), Line(p1, p2, False, 100.0, src)
    first, blend, second = corner(l1, l2, 0.5)
    assert blend is not None and blend.start.shape == (6,)
    f = np.linspace(0, 1, 401)
    pts = blend.at(f * blend.length)
    np.testing.assert_allclose(pts[0], first.end, atol=1e-9)
    np.testing.assert_allclose(pts[-1], second.start, atol=1e-9)
    # B's rate at the blend's ends is the lines' (0.3 and 0.6 deg/mm): no jump
    h = 1e-6
    rate0 = (blend.at(h)[4] - blend.at(0.0)[4]) / h
    rate1 = (blend.at(blend.length)[4] - blend.at(blend.length - h)[4]) / h
    assert rate0 == pytest.approx(0.3, rel=1e-4) and rate1 == pytest.approx(0.6, rel=1e-4)
    # C is constant through it; B within P of the programmed B at the same share
    np.testing.assert_allclose(pts[:, 5], 10.0, atol=1e-12)
    d = first.length and (l1.length - first.length)
    along = f * 2 * d
    programmed = np.where(along <= d, 30.0 - 0.3 * (d - along), 30.0 + 0.6 * (along - d))
    assert np.abs(pts[:, 4] - programmed).max() <= 0.5


def test_planned_corners_with_b_stay_within_the_joints_limits(tmp_path):
    """A zigzag in G64 P1 with B and C turning: the check's timing pass (finite
    differences of every servo sample against every joint's limits) passes and the
    tool does not stop at the corners."""
    ini = six_axes(tmp_path, b={"v": 120, "a": 1200})
    prog = program(tmp_path, "G21 G90 G64 P1\nG0 X0 Y0 Z-900\nF6000\n"
                   "G1 X50 Y0 B20 C5\nG1 X50 Y50 B60 C-5\nG1 X100 Y50 B0 C0\nM2\n")
    expect(deltakins("check", prog, "--config", ini), 0, "ok")
    trace = tmp_path / "t.csv"
    s = run_program(prog, ini, trace=str(trace))
    assert s.aborted is None
    t = trace_rows(trace)
    v = np.hypot(np.diff(t["x"]), np.diff(t["y"])) / np.diff(t["t"])
    corner_rows = np.isin(t["line"][1:], (5, 6)) & (np.arange(len(v)) > 10)
    assert v[corner_rows][:-20].min() > 1.0  # never at rest in the middle


@pytest.mark.parametrize("changes, text, fragment", [
    ({"COORDINATES": "XYZA"}, "G1 X10 B5 F600", "p.ngc:2: Bad character 'b' used"),
    ({"COORDINATES": "XYZAB"}, "G1 X10 C5 F600", "p.ngc:2: Bad character 'c' used"),
    ({"JOINTS": "5", "COORDINATES": "XYZABC"}, "G1 X10 C5 F600", "p.ngc:2: Bad character 'c' used"),
])
def test_a_word_for_an_axis_the_machine_lacks_is_refused(tmp_path, changes, text, fragment):
    ini = six_axes(tmp_path, joints=int(changes.get("JOINTS", 6)),
                   coordinates=changes["COORDINATES"])
    prog = program(tmp_path, f"G21 G90\n{text}\nM2\n")
    expect(deltakins("check", prog, "--config", ini), 2, fragment)
    expect(deltakins("run", prog, "--config", ini), 2, fragment)


@pytest.mark.parametrize("changes, fragment", [
    ({"KINS": {"JOINTS": "10"}}, "[KINS]JOINTS = 10 must be between 3 and 9"),
    ({"TRAJ": {"COORDINATES": "XYZABCQ"}}, "names 'Q', no axis"),
    ({"JOINT_3": {"TYPE": "LINEAR"}}, "[JOINT_3]TYPE = LINEAR must be 'ANGULAR'"),
    ({"TRAJ": {"COORDINATES": "XYZBB"}}, "twice"),
])
def test_configs_beyond_the_extra_axes_are_refused(tmp_path, changes, fragment):
    ini = config(tmp_path, changes)
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nM2\n")
    expect(deltakins("check", prog, "--config", ini), 2, fragment)


def test_a_joint_without_its_section_has_linuxcncs_defaults(tmp_path):
    """[KINS]JOINTS = 5 and no [JOINT_4]: LinuxCNC's defaults, MAX_VELOCITY 1 and
    MAX_ACCELERATION 1 (units/s, /s^2), so B turns 2 deg in no less than 3 s (a
    triangle of 1 deg/s^2 reaches 1 deg/s at 1 deg, then back down)."""
    ini = six_axes(tmp_path, joints=5, coordinates="XYZAB")
    text = ini.read_text()
    cut, end = text.index("[JOINT_4]"), text.index("[JOINT_5]")
    ini.write_text(text[:cut] + text[end:])  # ([JOINT_5]: a joint past JOINTS, unread)
    assert "[JOINT_4]" not in ini.read_text()
    s, rows = run_traced(tmp_path, ini, "G21 G90\nG0 X0 Y0 Z-900\nG1 B2 F6000\nM2\n")
    assert s.duration >= 3.0 - 0.01
    assert abs(rows["b"][-1] - 2.0) < 1e-9


def test_motion_with_fewer_joints_than_the_machine_is_refused(tmp_path):
    """[KINS]JOINTS = 6 but motmod loaded for 4 (sim.hal's plain loadrt): joints 4
    and 5 would move nothing: a config error, not a run that drops B and C."""
    ini = six_axes(tmp_path, hal=False)
    slim = tmp_path / "slim.hal"
    text = (tmp_path / "sim.hal").read_text().replace("loadrt [EMCMOT]EMCMOT",
                                                      "loadrt [EMCMOT]EMCMOT num_joints=4")
    slim.write_text(text)
    ini.write_text(ini.read_text().replace("HALFILE = sim.hal", f"HALFILE = {slim}"))
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG1 B5 F600\nM2\n")
    expect(deltakins("run", prog, "--config", ini), 2, "num_joints=4", "joints 4-5")


@pytest.mark.parametrize("joints, word", [
    (6, "B1e300"), (6, "C-1e300"), (6, "B[1e200*1e200]"), (6, "C[0/0]"),
    (9, "U1e300"), (9, "W-1e300"), (9, "V[1e200*1e200]")])
def test_hostile_values_for_the_extra_axes(tmp_path, joints, word):
    """Huge and non-finite values: refused with their line, nothing reaches a motor."""
    ini = six_axes(tmp_path) if joints == 6 else nine_axes(tmp_path)
    prog = program(tmp_path, f"G21 G90\nG0 X0 Y0 Z-900\nG1 X10 {word} F600\nM2\n")
    p = deltakins("run", prog, "--config", ini, timeout=60)
    assert p.returncode in (1, 2), p.stderr
    assert "p.ngc:3" in p.stderr + p.stdout


def test_kinematics_pass_every_extra_column_through():
    """inverse/forward of (N, k), k = 4..9: the extra columns unchanged, a non-finite
    one makes its row NaN (a fault, as a non-finite x)."""
    robot = dk.Delta()
    rng = np.random.default_rng(4)
    for k in range(4, 10):
        pts = np.column_stack([rng.uniform(-100, 100, (20, 2)), np.full(20, -900.0),
                               rng.uniform(-360, 360, (20, k - 3))])
        th = robot.inverse(pts)
        assert th.shape == (20, k)
        np.testing.assert_array_equal(th[:, 3:], pts[:, 3:])
        np.testing.assert_array_equal(th[:, :3], robot.inverse(pts[:, :3]))
        back = robot.forward(th)
        np.testing.assert_allclose(back[:, :3], pts[:, :3], atol=1e-9)
        np.testing.assert_array_equal(back[:, 3:], pts[:, 3:])
        pts[3, k - 1] = math.nan
        assert np.isnan(robot.inverse(pts)[3]).all()
        assert not np.isnan(robot.inverse(pts)[4]).any()


# -- U V W: linear axes, joints 6-8 ------------------------------------------------------

def nine_axes(tmp_path, **kw):
    return six_axes(tmp_path, joints=9, coordinates="X Y Z A B C U V W", **kw)


def test_u_v_w_follow_the_path_in_mm_and_inches(tmp_path):
    """U V W are lengths: G20 scales them (W1 is 25.4 mm), B stays in degrees; each
    moves in proportion to the path, to joints 6-8."""
    ini = nine_axes(tmp_path)
    s, t = run_traced(tmp_path, ini, "G21 G90 G61\nG0 X0 Y0 Z-900\nG1 X100 U10 V-20 W5 B30 F6000\n"
                   "G20 G1 X0 W1\nM2\n")
    assert list(t)[-6:] == ["line", "b", "c", "u", "v", "w"]
    first = t["line"] == 3
    frac = t["x"][first] / 100.0
    for name, end in (("u", 10.0), ("v", -20.0), ("w", 5.0), ("b", 30.0)):
        np.testing.assert_allclose(t[name][first], end * frac, atol=2e-6)
    assert t["w"][-1] == pytest.approx(25.4) and t["b"][-1] == pytest.approx(30.0)
    assert t["u"][-1] == 10.0 and t["v"][-1] == -20.0
    assert len(s.peak_joint_speed) == 9


def test_a_move_of_u_v_w_alone_is_fed_along_their_path(tmp_path):
    """Without X Y Z, F applies to the U V W distance (mm/min), the rotary axes moving
    along (LinuxCNC's rule); with X Y Z, to the X Y Z distance alone."""
    ini = nine_axes(tmp_path)
    s, t = run_traced(tmp_path, ini, "G21 G90\nG0 X0 Y0 Z-900\nG1 U30 V40 B90 F600\n"
                   "G1 X50 U0 V0 F3000\nM2\n")
    rows = t["line"] == 3
    uvw = np.hypot(np.diff(t["u"][rows]), np.diff(t["v"][rows])) / np.diff(t["t"][rows])
    assert uvw.max() == pytest.approx(10.0, rel=1e-6)  # 50 mm at 600 mm/min
    rows = t["line"] == 4
    xyz = np.abs(np.diff(t["x"][rows])) / np.diff(t["t"][rows])
    assert xyz.max() == pytest.approx(50.0, rel=1e-6)  # 50 mm at 3000 mm/min


def test_u_beyond_its_joint_limit_is_refused_in_mm(tmp_path):
    ini = nine_axes(tmp_path, uvw={"hi": 50})
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG1 U80 F600\nM2\n")
    expect(deltakins("check", prog, "--config", ini), 1,
           "p.ngc:3: joint 6 at 80.000 mm is beyond [JOINT_6]MAX_LIMIT = 50")


def test_canon_shows_u_v_w_on_a_machine_with_them_and_refuses_them_as_rs274_without(tmp_path):
    from deltakins.config import Ini
    from deltakins.gcode import options_from_ini, rs274_lines

    prog = program(tmp_path, "G21 G90\nG1 X1 U2 V3 W4 F100\nM2\n")
    ini = nine_axes(tmp_path)
    lines = list(rs274_lines(interpret(prog, **options_from_ini(Ini.read(ini)))))
    assert any(line.endswith("STRAIGHT_FEED(1.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000, "
                             "2.0000, 3.0000, 4.0000)") for line in lines)
    with pytest.raises(dk.gcode.GCodeError, match="p.ngc:2: Bad character 'u' used"):
        list(interpret(prog))


def test_u_v_w_parameters_and_offsets_are_linuxcncs(tmp_path):
    """#5426-#5428 read U V W, G92 and G10 L2 offset them, G28.1 stores #5167-#5169."""
    prog = program(tmp_path, "G21 G90\nG1 U3 V4 W5 F100\nG92 U0\nG10 L2 P1 V10\n"
                   "(DEBUG, #5426 #5427 #5428)\nG28.1\n(DEBUG, #5167 #5168 #5169)\nM2\n")
    messages = [c.args[0] for c in interpret(prog, axes="xyzabcuvw") if c.name == "MESSAGE"]
    # U: G92 makes it 0; V: the new G5X offset of 10 makes the same machine V -6
    assert messages == [" 0.000000 -6.000000 5.000000", " 3.000000 4.000000 5.000000"]


def test_canon_takes_the_machines_axes_from_its_config(tmp_path):
    prog = program(tmp_path, "G21 G90\nG1 X1 U2 V3 W4 F100\nM2\n")
    nine = nine_axes(tmp_path)
    p = deltakins("canon", prog, "--config", nine)
    expect(p, 0, "STRAIGHT_FEED(1.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 2.0000, "
                 "3.0000, 4.0000)")
    assert "SET_G92_OFFSET(0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000, " \
           "0.0000)" in p.stdout
    expect(deltakins("canon", prog), 2, "p.ngc:2: Bad character 'u' used")
    expect(deltakins("canon", prog, "--config", SIM), 2, "p.ngc:2: Bad character 'u' used")


def test_a_linear_axis_joint_must_say_so(tmp_path):
    ini = nine_axes(tmp_path)
    text = ini.read_text()
    at = text.index("[JOINT_6]")
    ini.write_text(text[:at] + text[at:].replace("TYPE = LINEAR", "TYPE = ANGULAR", 1))
    prog = program(tmp_path, "G21 G90\nM2\n")
    expect(deltakins("check", prog, "--config", ini), 2, "[JOINT_6]TYPE = ANGULAR must be 'LINEAR'")
