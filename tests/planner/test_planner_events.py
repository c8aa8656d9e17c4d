"""The planner's events: synchronised outputs (M62/M63, M67) inside a blended chain at
the documented point (where the next move's own path begins, the end of the blend into
it), without a stop; every non-synchronised code (M3/M4/M5, S, M7/M8/M9, M64/M65, M68)
stopping the chain, its event at the stop with the details motion is given; every event
in the block whose samples carry it out, sorted, with its absolute time."""
import math

import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins.planner import PlanError, Planner, limits_from_ini, plan_program
from deltakins.planner.path import Analog, Line, Source, Spindle

SIM = ROOT / "configs" / "sim.ini"
ROBOT = dk.Delta.from_ini(SIM)
LIMITS = limits_from_ini(SIM)
START = [0.0, 0.0, -1000.0, 0.0]
T = 0.001  # sim.ini's servo period


def plan(tmp_path, body, header="G21 G90 G64 P0.5\nG0 X0 Y0 Z-1000\nF30000\n"):
    path = tmp_path / "p.ngc"
    path.write_text(header + body + "M2\n")
    return list(plan_program(path, ROBOT, LIMITS, start=START))


def events(blocks, kind=None):
    return [e for b in blocks for e in b.events if kind is None or e.kind == kind]


def assert_events_in_their_blocks(blocks):
    """Each event in the first block whose samples reach its time: the block holding the
    first sample at or after it, or, for an event of a stop (timed at the last sample
    of the motion before it, at rest), the block that follows that motion; sorted,
    times finite."""
    last = -math.inf
    for b in blocks:
        times = [e.time for e in b.events]
        assert all(math.isfinite(x) for x in times) and times == sorted(times)
        for e in b.events:
            if len(b.t):
                assert last - 1e-12 <= e.time <= b.t[-1] + 1e-12, (e, last, b.t[-1])
            else:
                assert e.time == pytest.approx(last, abs=1e-12), (e, last)
        if len(b.t):
            last = float(b.t[-1])


def motion(blocks):
    moving = [b for b in blocks if len(b.t)]
    return (moving, np.concatenate([b.t for b in moving]),
            np.concatenate([b.points for b in moving]))


def time_at_progress(t, points, origin, direction, distance):
    """When the tool passes ``distance`` mm along ``direction`` from ``origin``
    (interpolated between the servo samples)."""
    progress = (points[:, :3] - origin) @ direction
    k = int(np.argmax(progress >= distance))
    assert k > 0
    f = (distance - progress[k - 1]) / (progress[k] - progress[k - 1])
    return t[k - 1] + f * (t[k] - t[k - 1])


@pytest.mark.parametrize("code,kind,detail", [
    ("M62 P3", "output", (3, True, "motion")),
    ("M63 P3", "output", (3, False, "motion")),
    ("M67 E2 Q4.25", "analog", (2, 4.25, "motion")),
])
def test_a_synchronised_output_between_blended_moves_switches_where_the_next_move_begins(
        tmp_path, code, kind, detail):
    """Two lines at 90 degrees, G64 P0.5: LinuxCNC's blend arc takes cut = r tan 45 =
    r of each line, r = P / (sqrt 2 - 1); the output between them switches when the tool
    reaches the second line's own path, cut mm past the corner, inside the one chain."""
    blocks = plan(tmp_path, f"G1 X100\n{code}\nG1 X100 Y100\n")
    moving, t, points = motion(blocks)
    assert len(moving) == 1  # the blend kept: one plan, no stop
    (event,) = events(blocks, kind)
    assert event.detail == detail and event.source.line == 5
    cut = 0.5 / (math.sqrt(2.0) - 1.0)
    expected = time_at_progress(t, points, np.array([100.0, 0.0, -1000.0]),
                                np.array([0.0, 1.0, 0.0]), cut)
    blend_start = time_at_progress(t, points, np.array([0.0, 0.0, -1000.0]),
                                   np.array([1.0, 0.0, 0.0]), 100.0 - cut)
    assert event.time == pytest.approx(expected, abs=0.2 * T)
    assert t[0] < blend_start < event.time < t[-1]
    speed = np.linalg.norm(np.diff(points[:, :3], axis=0), axis=1) / np.diff(t)
    at = int(np.searchsorted(t, event.time))
    assert speed[at - 1] > 50.0  # switched on the move, at speed
    assert_events_in_their_blocks(blocks)


def test_synchronised_outputs_keep_their_order_at_one_point_and_wait_for_a_move(tmp_path):
    """Several queued at once switch together, in program order; across a dwell they
    wait for the move after it (the dwell stops the machine first); with no move after
    them they never switch, as in LinuxCNC."""
    blocks = plan(tmp_path, "G1 X50\nM62 P0\nM67 E1 Q2\nM63 P2\nG4 P0.05\nG1 Y50\n"
                            "M62 P5\n")
    synced = [e for e in events(blocks) if e.kind in ("output", "analog")]
    assert [e.detail for e in synced] == [(0, True, "motion"), (1, 2.0, "motion"),
                                          (2, False, "motion")]
    assert len({e.time for e in synced}) == 1
    dwell = events(blocks, "dwell")[0]
    assert synced[0].time == pytest.approx(dwell.time + 0.05 + T, abs=1e-9)
    moving, t, points = motion(blocks)
    # the second move starts at the dwell's end: the outputs switch with its first step
    k = int(np.searchsorted(t, synced[0].time - 1e-12))
    assert points[k, 1] > 0.0 and np.all(points[:k, 1] == 0.0)
    assert not any(e.detail[0] == 5 for e in events(blocks, "output"))
    assert_events_in_their_blocks(blocks)


def test_a_synchronised_output_before_a_move_from_rest_switches_as_it_starts(tmp_path):
    blocks = plan(tmp_path, "M62 P1\nG1 X20\n", header="G21 G90 G61\nG0 X0 Y0 Z-1000\nF6000\n")
    (event,) = events(blocks, "output")
    moving, t, points = motion(blocks)
    # at the move's first servo sample, the first that commands it
    assert event.time == pytest.approx(t[0], abs=1e-12) and event in moving[0].events
    assert_events_in_their_blocks(blocks)


def test_a_synchronised_output_in_a_long_chain_is_timed_across_the_look_ahead_window(tmp_path):
    """Three hundred blended moves (several look-ahead windows): an output queued before
    move 200 switches when the tool reaches move 200's path, not at a window's edge."""
    from deltakins.planner import trajectory
    n = 5 * trajectory.MAX_CHAIN
    ang = np.linspace(0, 2 * np.pi, n + 1)[1:]
    moves = [f"G1 X{200 * np.cos(a):.4f} Y{200 * np.sin(a):.4f}" for a in ang]
    moves.insert(199, "M62 P7")
    blocks = plan(tmp_path, "\n".join(moves) + "\n",
                  header="G21 G90 G64 P0.5 Q0\nG0 X200 Y0 Z-1000\nF60000\nG1 X200 Y0\n")
    (event,) = events(blocks, "output")
    moving, t, points = motion(blocks[1:])  # after the G0 to the polygon's start
    assert len(moving) >= 3  # windows, handed on at speed: the tool never stops
    speed = np.linalg.norm(np.diff(points[:, :3], axis=0), axis=1) / np.diff(t)
    assert speed[len(speed) // 10: -len(speed) // 10].min() > 0.5 * speed.max()
    # move 200 runs from polygon vertex 199 to vertex 200: the output switches just
    # past vertex 199 (after the blend there), before the middle of the move
    vertex = 200 * np.array([np.cos(ang[198]), np.sin(ang[198])])
    k = int(np.searchsorted(t, event.time))
    assert np.linalg.norm(points[k, :2] - vertex) < 3.0
    assert event.source.line == 4 + 199 + 1
    assert_events_in_their_blocks(blocks)


NON_SYNCHRONISED = [
    ("S1200 M3", [("spindle", (True, 1, 1200.0))]),
    ("M4", [("spindle", (True, -1, 0.0))]),
    ("M3 S900\nS1500", [("spindle", (True, 1, 900.0)), ("spindle-speed", (1500.0,))]),
    ("M5", [("spindle", (False, 0, 0.0))]),
    ("S700", []),  # the spindle stopped: a stop (LinuxCNC's task waits), nothing switched
    ("M7", [("coolant", ("mist", True))]),
    ("M8", [("coolant", ("flood", True))]),
    ("M9", [("coolant", ("mist", False)), ("coolant", ("flood", False))]),
    ("M64 P4", [("output", (4, True, "aux"))]),
    ("M65 P4", [("output", (4, False, "aux"))]),
    ("M68 E3 Q-2.5", [("analog", (3, -2.5, "aux"))]),
]


@pytest.mark.parametrize("code,expected", NON_SYNCHRONISED)
def test_every_non_synchronised_code_stops_the_chain_and_switches_at_the_stop(
        tmp_path, code, expected):
    """Between two lines that would blend: the machine stops at the corner, the
    events come at the stop (the task issues them once motion is done), then the
    second line starts from rest."""
    blocks = plan(tmp_path, f"G1 X100\n{code}\nG1 X100 Y100\n")
    moving, t, points = motion(blocks)
    assert len(moving) == 2 and not moving[1].continued
    np.testing.assert_allclose(moving[0].points[-1, :3], [100, 0, -1000], atol=1e-9)
    kinds = {"spindle", "spindle-speed", "coolant", "output", "analog"}
    got = [(e.kind, e.detail) for e in events(blocks) if e.kind in kinds]
    # the program's end adds its own spindle stop (LinuxCNC's M2 turns it off), and
    # turns off the coolant left on (its MIST_OFF / FLOOD_OFF, as rs274's)
    left_on = [("coolant", (which, False)) for which in ("mist", "flood")
               if ("coolant", (which, True)) in expected]
    assert got[:len(expected)] == expected
    tail = got[len(expected):]
    assert len(tail) == 1 + len(left_on) and tail[0][0] == "spindle"
    assert tail == [("spindle", (False, 0, tail[0][1][2]))] + left_on
    for e in events(blocks):
        if e.kind in kinds and e.source.line < 7:
            assert e.time == pytest.approx(moving[0].t[-1], abs=1e-12)
            assert e.time < moving[1].t[0]
    assert_events_in_their_blocks(blocks)


def test_offsets_changed_between_moves_stop_the_machine(tmp_path):
    """LinuxCNC's task applies G92 and G54..G59.3 only once the moves before have
    ended: no blend across them."""
    blocks = plan(tmp_path, "G1 X100\nG92 X0\nG1 X0 Y100\n")
    moving, t, points = motion(blocks)
    assert len(moving) == 2 and not moving[1].continued


def test_a_wait_and_the_stops_end_the_chain_with_their_events(tmp_path):
    blocks = plan(tmp_path, "G1 X100\nM66 P0 L3 Q2\nG1 X100 Y100\nM0\nG1 X0\nM1\nG1 Y0\n")
    moving, t, points = motion(blocks)
    assert len(moving) == 4
    assert [(e.kind, e.detail) for e in events(blocks) if e.kind in ("wait", "stop")] == [
        ("wait", (0, False, 3, 2.0)), ("stop", ("stop",)), ("stop", ("optional",)),
        ("stop", ("end",))]
    assert_events_in_their_blocks(blocks)


def test_zero_length_moves_neither_stop_nor_take_an_output(tmp_path):
    """A move to where the tool is sends LinuxCNC's planner nothing: the blend across it
    is kept, and an output queued before it switches with the next real move."""
    blocks = plan(tmp_path, "G1 X100\nM62 P1\nG1 X100\nG1 X100 Y100\n")
    moving, t, points = motion(blocks)
    assert len(moving) == 1
    (event,) = events(blocks, "output")
    assert t[0] < event.time < t[-1]
    k = int(np.searchsorted(t, event.time))
    assert points[k, 1] > 0.5  # on the second line's own path


def test_task_latency_delays_the_non_synchronised_events_holding_the_point(tmp_path):
    """The latency is one setting: its events come that long after the stop, the
    machine holding its point meanwhile (a change checked against LinuxCNC's timing)."""
    path = tmp_path / "p.ngc"
    path.write_text("G21 G90 G64 P0.5\nG0 X0 Y0 Z-1000\nF30000\nG1 X50\nM64 P0\nG1 Y50\nM2\n")
    from deltakins.gcode import interpret
    from deltakins.planner import segments
    planner = Planner(ROBOT, LIMITS, T)
    planner.task_latency = 0.02
    blocks = list(planner.plan(segments(interpret(path), start=START)))
    (event,) = events(blocks, "output")
    moving, t, points = motion(blocks)
    stop = moving[0].t[-1]
    assert event.time == pytest.approx(stop + 0.02, abs=1e-9)
    held = (t > stop) & (t <= event.time)
    assert held.sum() == 20 and np.ptp(points[held], axis=0).max() == 0.0
    assert_events_in_their_blocks(blocks)


@pytest.mark.parametrize("item", [
    Analog(False, 0, math.nan, Source("p.ngc", 7)), Analog(True, 0, math.inf, Source("p.ngc", 7)),
    Spindle(1, -math.inf, "turn", Source("p.ngc", 7)),
])
def test_a_non_finite_value_for_an_output_is_a_plan_error_at_its_line(item):
    line = Line(np.array(START), np.array([50.0, 0, -1000, 0]), False, 100.0, Source("p.ngc", 6))
    with pytest.raises(PlanError, match=r"^p\.ngc:7: .*not a number"):
        list(Planner(ROBOT, LIMITS, T).plan([line, item, line]))


def test_m62_switches_where_linuxcncs_own_planner_switches_it(tmp_path):
    """LinuxCNC 2.9's task and motion, headless (tests/support/lcnc_session.py, a trivkins
    machine), run two lines at 90 degrees under G64 P0.5 with M62 between them: its
    output goes on where the path comes back onto the second line, at the end of the
    blend arc (cut = P / (sqrt 2 - 1) past the corner); ours at the same point."""
    from support import lcnc_session, linuxcnc
    linuxcnc.require("session")
    body = "G1 X50\nM62 P0\nG1 X50 Y50\n"
    session = lcnc_session.run("G21 G90 G64 P0.5\nG0 X0 Y0 Z0\nF2400\n" + body + "M2\n",
                               {"joint.0.pos-cmd": "f", "joint.1.pos-cmd": "f",
                                "motion.digital-out-00": "b"}, timeout=120.0)
    assert "done" in session.display, session.output
    x, y, out = (session.rows[k] for k in ("joint.0.pos-cmd", "joint.1.pos-cmd",
                                           "motion.digital-out-00"))
    cut = 0.5 / (math.sqrt(2.0) - 1.0)
    k = int(np.argmax(out > 0.5))
    step = np.hypot(x[k] - x[k - 1], y[k] - y[k - 1])  # mm a servo period there
    assert 0 < k and abs(x[k] - 50.0) < 0.01 and abs(y[k] - cut) < 3 * step + 1e-3
    assert 50.0 - x[np.argmax(np.abs(y) > 1e-6)] == pytest.approx(cut, abs=step + 1e-3)
    # ours, the same program on the delta (its tool point where the output switches)
    blocks = plan(tmp_path, body, header="G21 G90 G64 P0.5\nG0 X0 Y0 Z-1000\nF2400\n")
    (event,) = events(blocks, "output")
    moving, t, points = motion(blocks)
    at = int(np.searchsorted(t, event.time - 1e-12))
    ours = points[at, :2]
    assert abs(ours[0] - 50.0) < 1e-6 and abs(ours[1] - cut) < 3 * step + 1e-3
    assert abs(ours[1] - y[k]) < 3 * step + 1e-3


@pytest.mark.parametrize("between, stops", [("(MSG, hello)\n", True), ("(DEBUG, #1)\n", True),
                                            ("(a comment)\n", False), ("", False)])
def test_a_message_stops_the_machine_a_comment_does_not(tmp_path, between, stops):
    """LinuxCNC 2.9's task shows a message once the moves before it are done (its own
    session: speed 0 at the message, none at a comment)."""
    blocks = plan(tmp_path, "G1 X100\n" + between + "G1 X100 Y100\n")
    moving, t, points = motion(blocks)
    assert len(moving) == (2 if stops else 1)


def test_a_rapid_and_a_feed_move_are_not_blended(tmp_path):
    """As LinuxCNC's planner: no blend between a rapid and a feed move (a stop there),
    while two feeds (or two rapids) are blended."""
    for body, chains in (("G0 X100\nG1 X100 Y100\n", 2), ("G1 X100\nG0 X100 Y100\n", 2),
                         ("G1 X100\nG1 X100 Y100\n", 1), ("G0 X100\nG0 X100 Y100\n", 1)):
        moving, t, points = motion(plan(tmp_path, body))
        assert len(moving) == chains, body
