"""Canonical commands to machine-coordinate segments: offsets, units, rotation, arcs in
every plane, helices, events."""
import math

import numpy as np
import pytest
from support import ROOT

from deltakins.gcode import interpret
from deltakins.planner import Arc, Dwell, Line, Output, Wait, segments


def items(tmp_path, text):
    path = tmp_path / "p.ngc"
    path.write_text(text)
    return list(segments(interpret(path)))


def moves(its):
    return [i for i in its if isinstance(i, (Line, Arc))]


def test_lines_in_machine_coordinates_with_offsets_units_and_rotation(tmp_path):
    its = items(tmp_path, "G21\nG10 L2 P2 X100 Y-50 Z-900 R30\nG55\nG0 X10 Y0 Z0\n"
                          "G92 X0\nG1 X20 F600\nG20\nG1 Y1\nM2\n")
    a, b, c = moves(its)
    c30, s30 = math.cos(math.radians(30)), math.sin(math.radians(30))
    # G55: machine = R30 (p) + (100, -50, -900)
    np.testing.assert_allclose(a.end, [100 + 10 * c30, -50 + 10 * s30, -900, 0], atol=1e-12)
    assert a.rapid and a.feed == 0.0
    # G92 X0 at program X10 puts the G92 offset at 10: program X20 is X30 before rotation
    np.testing.assert_allclose(b.end, [100 + 30 * c30, -50 + 30 * s30, -900, 0], atol=1e-12)
    assert b.feed == pytest.approx(10.0) and not b.rapid and b.length == pytest.approx(20.0)
    # G20: Y1 inch; x stays (program x in inches now, the same machine point)
    q = np.array([30.0, 25.4])
    np.testing.assert_allclose(c.end[:2], [100 + q[0] * c30 - q[1] * s30, -50 + q[0] * s30 + q[1] * c30],
                               atol=1e-9)
    assert c.start is not b.end and np.allclose(c.start, b.end)
    assert c.feed == pytest.approx(10.0)  # F600 mm/min stays 600 mm/min: the number was mm


def test_g52_local_offsets_move_the_machine_as_g92_does(tmp_path):
    # G52 sets the axis offsets (LinuxCNC's G92 ones) to its values: machine =
    # R(p + g52) + g5x; G92 then shifts the same offsets, G92.1 clears them
    its = items(tmp_path, "G21\nG10 L2 P1 X100 Y-50 Z-900 R90\nG0 X0 Y0 Z0\n"
                          "G52 X10 Y5 Z-20\nG1 X1 Y2 F600\nG92 X0\nG1 X3\n"
                          "G20 G52 X1\nG1 X0.5\nG21 G92.1\nG1 X0 Y0 Z0\nM2\n")
    a, b, c, d, e = moves(its)
    np.testing.assert_allclose(a.end, [100, -50, -900, 0], atol=1e-12)
    # G52 X10 Y5 Z-20 moves nothing (the program point reads Z20 where it was Z0);
    # rotated 90 deg, program (1, 2) is (11, 7) before the rotation
    np.testing.assert_allclose(b.end, [100 - 7, -50 + 11, -900, 0], atol=1e-9)
    # G92 X0 at program X1 makes the X offset 11: program X3 is 14 before the rotation
    np.testing.assert_allclose(c.end, [100 - 7, -50 + 14, -900, 0], atol=1e-9)
    # G52 X1 in inches: the X offset is 25.4 mm; program X0.5 in is 12.7 mm
    np.testing.assert_allclose(d.end, [100 - 7, -50 + 38.1, -900, 0], atol=1e-9)
    # G92.1: no offsets, program (0, 0, 0) is the coordinate system's origin
    np.testing.assert_allclose(e.end, [100, -50, -900, 0], atol=1e-9)
    assert all(np.allclose(n.start, p.end) for p, n in zip([a, b, c, d], [b, c, d, e]))


@pytest.mark.parametrize("plane,start,move,normal", [
    ("G17", "X100 Y0", "G3 X0 Y100 I-100 J0", [0, 0, 1]),
    ("G17", "X100 Y0", "G2 X0 Y-100 I-100 J0", [0, 0, -1]),
    ("G18", "X100 Y0", "G3 X0 Z-1100 I-100 K0", [0, 1, 0]),   # about +y: x turns into -z
    ("G19", "X0 Y100", "G3 Y0 Z-900 J-100 K0", [1, 0, 0]),    # about +x: y turns into +z
])
def test_arcs_in_every_plane(tmp_path, plane, start, move, normal):
    its = items(tmp_path, f"G21 F1200\nG0 {start} Z-1000\n{plane}\n{move}\nM2\n")
    arc = moves(its)[-1]
    assert isinstance(arc, Arc)
    np.testing.assert_allclose(arc.normal, normal, atol=1e-12)
    assert arc.sweep == pytest.approx(math.pi / 2) and arc.r0 == pytest.approx(100.0)
    s = np.linspace(0, arc.length, 101)
    pts = arc.at(s)
    np.testing.assert_allclose(pts[0], arc.start, atol=1e-9)
    np.testing.assert_allclose(pts[-1], arc.end, atol=1e-9)
    d = pts[:, :3] - arc.center
    np.testing.assert_allclose(np.linalg.norm(d - np.outer(d @ arc.normal, arc.normal), axis=1), 100.0)
    # the motion turns right-handed about the normal
    assert np.dot(np.cross(d[0], d[1]), arc.normal) > 0
    # arc length: a fine polyline agrees
    fine = arc.at(np.linspace(0, arc.length, 20001))
    assert np.sum(np.linalg.norm(np.diff(fine[:, :3], axis=0), axis=1)) == pytest.approx(arc.length, rel=1e-8)
    assert arc.feed == pytest.approx(20.0)


def test_helix_full_turns_and_a_axis(tmp_path):
    its = items(tmp_path, "G21 F600\nG0 X100 Y0 Z-1000 A0\nG17 G3 X100 Y0 Z-1060 I-100 J0 P3 A90\nM2\n")
    arc = moves(its)[-1]
    assert arc.sweep == pytest.approx(6 * math.pi)
    assert arc.axial == pytest.approx(-60.0)
    assert arc.length == pytest.approx(math.hypot(600 * math.pi, 60))
    mid = arc.at(arc.length / 2)
    np.testing.assert_allclose(mid, [-100, 0, -1030, 45], atol=1e-9)


def test_program_segments_are_continuous():
    its = list(segments(interpret(ROOT / "gcode" / "arcs.ngc")))
    ms = moves(its)
    assert len(ms) > 5
    for prev, nxt in zip(ms, ms[1:]):
        np.testing.assert_allclose(nxt.start, prev.end, atol=1e-9)
        np.testing.assert_allclose(prev.at(prev.length), prev.end, atol=1e-6)


def test_events_in_order_with_their_lines(tmp_path):
    its = items(tmp_path, "G21\nG64 P0.5 Q0.1\nG0 X1\nM62 P1\nG4 P0.035\nM65 P2\n"
                          "M66 P0 L3 Q2\nG61\nM0\nM2\n")
    kinds = [type(i).__name__ for i in its]
    # the interpreter's start-up offsets and the program end's (offsets, spindle off)
    # are barriers to blending and a spindle event, as LinuxCNC's task makes them
    assert kinds == ["Barrier"] * 3 + ["PathMode", "Line", "Output", "Dwell", "Output", "Wait",
                                       "PathMode", "Stop", "Barrier", "Barrier", "Spindle",
                                       "Stop"]
    its = its[3:]
    assert its[0].mode == "blend" and its[0].tolerance == 0.5 and its[0].source.line == 2
    assert its[0].naivecam == 0.1  # G64 Q, one PathMode with both tolerances
    assert its[2] == Output(True, 1, True, its[2].source) and its[4].synchronized is False
    assert its[3] == Dwell(0.035, its[3].source)
    assert its[5] == Wait(0, False, 3, 2.0, its[5].source)
    assert its[6].mode == "exact_path" and its[7].kind == "stop" and its[11].kind == "end"
    assert [b.reason for b in its[8:10]] == ["SET_G5X_OFFSET", "SET_XY_ROTATION"]
    assert (its[10].direction, its[10].change) == (0, "turn")
