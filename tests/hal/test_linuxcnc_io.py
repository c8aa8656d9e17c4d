"""LinuxCNC 2.9's own task, io and motion run a program with M3/M4/M5, M7/M9, M62-M65
and M66 in every mode, headless, a row of its pins per servo period (tests/
lcnc_session.py); what they do is what deltakins' motion is built to:

* the spindle and coolant codes switch at a stop, after the move before them has
  stopped and before the next one starts, with LinuxCNC's pin values (speed-out in
  rpm, signed by the direction, -rps in rev/s, the brake on after M5);
* M62/M63 switch with the next move, without a stop; M64/M65 at a stop;
* M66 ends at the first edge or level its mode asks for (a rise needs the input low
  first), #5399 is the input (0/1, the analog value) or -1 on the timeout Q, and the
  program goes on after a timeout.

Motion, given the same waits on the same input (deltakins' part sensor making the
square wave LinuxCNC's siggen makes), ends each at the same edge with the same #5399.
Skips where LinuxCNC cannot run (not root, no LinuxCNC, no unshare)."""
import numpy as np
import pytest

from support import lcnc_session
from support.motion import T, ev, machine, move, run_out, sensor, still

pytestmark = pytest.mark.linuxcnc("session")

PROGRAM = """(LOGOPEN,{log})
G21 G90 G64 P0.01
G0 X0 Y0 Z0
F1200
G1 X10
M3 S1000
G1 X20
M7
G1 X30
M4 S600
G1 X40
M9
M5
G1 X50
M62 P0
G1 X60
M63 P0
G1 X70
M64 P0
G1 X80
M65 P0
M66 P0 L0
(LOG,#5399)
M66 P0 L1 Q5
M64 P1
(LOG,#5399)
M66 P0 L1 Q5
M65 P1
(LOG,#5399)
M66 P0 L2 Q5
M64 P1
(LOG,#5399)
M66 P0 L3 Q5
M65 P1
(LOG,#5399)
M66 P0 L4 Q5
M64 P1
(LOG,#5399)
M66 P1 L3 Q0.3
M65 P1
(LOG,#5399)
M66 E0 L0
(LOG,#5399)
M2
"""
# the M66s after the L0: (mode, Q); the input: siggen's clock, low for 1 s, high for 1 s
WAITS = [(1, 5.0), (1, 5.0), (2, 5.0), (3, 5.0), (4, 5.0)]
TIMEOUT = 0.3
INPUT = """loadrt siggen
addf siggen.0.update servo-thread
setp siggen.0.frequency 0.5
net part siggen.0.clock => motion.digital-in-00
setp motion.analog-in-00 2.5
"""
SPINDLE = ("spindle.0.on", "spindle.0.forward", "spindle.0.reverse", "spindle.0.brake",
           "spindle.0.speed-out", "spindle.0.speed-out-abs", "spindle.0.speed-out-rps",
           "spindle.0.speed-out-rps-abs", "spindle.0.speed-cmd-rps")
PINS = {"=>part": "b", **{p: ("b" if k < 4 else "f") for k, p in enumerate(SPINDLE)},
        "iocontrol.0.coolant-mist": "b", "iocontrol.0.coolant-flood": "b",
        "motion.digital-out-00": "b", "motion.digital-out-01": "b",
        "motion.in-position": "b", "motion.current-vel": "f", "motion.program-line": "s"}


@pytest.fixture(scope="module")
def session():
    s = lcnc_session.run(PROGRAM, PINS, extra_hal=INPUT)
    assert "done" in s.display, s.output + "\n".join(s.display)
    assert len(s.rows["part"]) > 5000, s.output
    return s


def changes(values):
    """The samples where a pin's value changes (the first sample of the new value)."""
    v = np.asarray(values)
    return list(np.flatnonzero(v[1:] != v[:-1]) + 1)


def test_the_program_runs_to_its_end_and_sets_5399_as_documented(session):
    values = [float(line) for line in session.log]
    assert len(values) == 8  # the program went on after the timeout, to its end
    first, rest = values[0], values[1:]
    assert first in (0.0, 1.0)
    assert rest == [1.0, 1.0, 0.0, 1.0, 0.0, -1.0, 2.5]


def stopped_at(s, k):
    """The machine is at rest at sample k: in position, no speed."""
    return bool(s.rows["motion.in-position"][k]) and s.rows["motion.current-vel"][k] == 0.0


def next_move_starts(s, k):
    """The first sample after k where the program line is a move's again (nonzero)."""
    line = s.rows["motion.program-line"]
    return k + int(np.flatnonzero(line[k:] != 0)[0])


def _switches_at_stops(s) -> bool:
    on, reverse = changes(s.rows["spindle.0.on"]), changes(s.rows["spindle.0.reverse"])
    mist = changes(s.rows["iocontrol.0.coolant-mist"])
    if len(on) != 2 or len(mist) != 2 or len(reverse) < 2:
        return False  # (the assertions below say what is missing)
    return all(stopped_at(s, k) and stopped_at(s, k - 1) and next_move_starts(s, k) > k
               for k in (on[0], reverse[0], mist[0], mist[1], on[1]))


def test_spindle_and_coolant_switch_at_a_stop_with_linuxcncs_values(session):
    s = session
    # LinuxCNC's own session on a loaded machine: a servo tick late in its uspace thread
    # can show a switch a sample before motion reports the stop (CI, once); its
    # timeline is taken from a session run again, up to 3 more times
    for _ in range(3):
        if _switches_at_stops(s):
            break
        s = lcnc_session.run(PROGRAM, PINS, extra_hal=INPUT)
    on = changes(s.rows["spindle.0.on"])
    reverse = changes(s.rows["spindle.0.reverse"])
    mist = changes(s.rows["iocontrol.0.coolant-mist"])
    assert len(on) == 2 and len(mist) == 2 and len(reverse) >= 2  # M3 ... M5, M7 ... M9
    for k in (on[0], reverse[0], mist[0], mist[1], on[1]):
        assert stopped_at(s, k) and stopped_at(s, k - 1), k  # the move before has stopped
        assert next_move_starts(s, k) > k  # and the next one has not started
    # the values, sample by sample, as motion sets them
    m3 = [s.rows[p][on[0]] for p in SPINDLE]
    m4 = [s.rows[p][reverse[0]] for p in SPINDLE]
    m5 = [s.rows[p][on[1]] for p in SPINDLE]
    np.testing.assert_allclose(m3, [1, 1, 0, 0, 1000, 1000, 1000 / 60, 1000 / 60, 1000 / 60], atol=1e-6)
    np.testing.assert_allclose(m4, [1, 0, 1, 0, -600, 600, -10, 10, -10], atol=1e-6)
    np.testing.assert_allclose(m5, [0, 0, 0, 1, 0, 0, 0, 0, 0], atol=1e-6)
    # the brake: on once the machine is on, off the period before M3's on (its S)
    brake = s.rows["spindle.0.brake"]
    assert brake[on[0] - 5] == 1 and brake[on[0] - 1] == 0
    # the same codes on deltakins' motion, between the same moves
    ours = spindle_on_deltakins()
    np.testing.assert_allclose(ours, [m3, m4, m5], atol=1e-6)


def spindle_on_deltakins():
    """spindle.0.* after M3 S1000, M4 S600, M5 (the interpreter's events: S, then the
    spindle), each at a stop between two moves."""
    blocks = [move(0.0, 5), still([ev(0.005, "spindle-speed", 1000.0), ev(0.005, "spindle", True, 1, 1000.0)]),
              move(0.005, 5), still([ev(0.01, "spindle-speed", 600.0), ev(0.01, "spindle", True, -1, 600.0)]),
              move(0.01, 5), still([ev(0.015, "spindle", False, 0, 600.0)]), move(0.015, 5)]
    hal, m = machine(blocks)
    values = []
    for tick in range(20):
        hal.advance(T)
        if tick in (5, 10, 15):  # the ticks of the moves after the codes
            values.append([float(hal.pins[p].value) for p in SPINDLE])
    return values


def test_synchronised_outputs_switch_without_a_stop_immediate_ones_at_a_stop(session):
    s = session
    out = changes(s.rows["motion.digital-out-00"])
    assert len(out) == 4  # M62, M63, M64, M65 on P0
    line = s.rows["motion.program-line"]
    for k in out[:2]:  # M62/M63: moving, and the next move's line within two periods
        assert s.rows["motion.current-vel"][k] > 0 and not s.rows["motion.in-position"][k]
        assert line[k + 2] != line[k - 1] and line[k + 2] != 0
    for k in out[2:]:  # M64/M65: at a stop
        assert stopped_at(s, k)


def test_waits_end_at_the_same_edges_with_the_same_5399_on_deltakins(session):
    """The M65 P0 before the L0 marks the waits' start; each wait's end is marked by the
    M64/M65 P1 after it.  LinuxCNC's task ends each a few ms after its edge, motion a
    servo period after it; both at the same edge, and the timeout after Q."""
    s = session
    part = s.rows["part"].astype(bool)
    start = changes(s.rows["motion.digital-out-00"])[3]
    marks = changes(s.rows["motion.digital-out-01"])
    assert len(marks) == len(WAITS) + 1
    theirs = [float(v) for v in s.log]
    assert theirs[0] == float(part[start])  # L0: the input as it was
    ours, our_marks = waits_on_deltakins(start * T, bool(part[start]))
    assert ours == theirs[1:]
    edges = changes(part)
    # LinuxCNC's task (not real time) ends a wait some ms after the edge, tens of ms on
    # a loaded machine: the edges are 1 s apart, so 200 periods still name the edge
    late = 200
    for k, (mode, _) in enumerate(WAITS):
        lcnc = marks[k]
        edge = max(e for e in edges if e <= lcnc)  # the edge that ended it
        assert 0 <= lcnc - edge <= late and part[edge] == (mode in (1, 3)), (k, lcnc, edge)
        mine = round(our_marks[k] / T)  # (sample n of LinuxCNC's is about tick n + 1)
        assert abs(mine - edge) <= 3, (k, mine, edge)
    timed = marks[-1] - marks[-2]
    assert TIMEOUT / T <= timed <= TIMEOUT / T + late
    assert our_marks[-1] - our_marks[-2] == pytest.approx(TIMEOUT, abs=1e-9)


def waits_on_deltakins(start, level):
    """The program's M66s on motion from ``start`` s, the input the same square wave
    (the part sensor: a part at 1 s and every 2 s, for 1 s): their #5399s and the times
    of the markers after them."""
    t0 = round(start / T) * T
    blocks = [move(0.0, round(t0 / T), speed=0.0), still([ev(t0, "wait", 0, False, 0, 0.0)])]
    for k, (mode, q) in enumerate(WAITS + [(3, TIMEOUT)]):
        index = 1 if k == len(WAITS) else 0
        blocks.append(still([ev(t0, "wait", index, False, mode, q),
                             ev(t0, "output", 1, k % 2 == 0, "aux")]))
    blocks += [still([ev(t0, "wait", 0, True, 0, 0.0)]), move(t0, 2, speed=0.0)]
    hal, m = machine(blocks, extra=sensor(1.0, interval=2.0, hold=1.0) +
                     "\nsetp motion.analog-in-00 2.5")
    run_out(hal, m)
    assert m.wait_log[0].result == float(level)
    return ([w.result for w in m.wait_log[1:]],
            [sw.time for sw in m.switches if sw.pin == "motion.digital-out-01"])
