"""The motion component: the planned trajectory onto joint pins, one sample a servo period."""
import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins.config import Ini
from deltakins.gcode import interpret
from deltakins.hal import Hal
from deltakins.hal.motion import Motion
from deltakins.planner import Planner, limits_from_ini, segments

SIM = ROOT / "configs" / "sim.ini"


def machine(tmp_path, program):
    path = tmp_path / "p.ngc"
    path.write_text(program)
    ini = Ini.read(SIM)
    robot = dk.Delta.from_ini(ini)
    start = np.append(robot.forward([0.0, 0.0, 0.0]), 0.0)
    planner = Planner(robot, limits_from_ini(ini), 0.001)
    blocks = list(planner.plan(segments(interpret(path), start=start)))
    h = Hal()
    motion = Motion(h, iter(blocks))
    h.newthread("servo-thread", 1_000_000)
    h.addf("motion-controller", "servo-thread")
    h.start()
    return h, motion, robot, blocks


def test_each_servo_period_puts_the_next_sample_on_the_pins(tmp_path):
    h, motion, robot, blocks = machine(tmp_path, "G21 G90\nG1 X20 Y10 Z-1000 F3000\nM2\n")
    t = np.concatenate([b.t for b in blocks])
    joints = np.concatenate([b.joints for b in blocks])
    h.advance(0.0105)  # ten periods and a half: ten samples out
    k = 9
    assert motion.time == pytest.approx(t[k])
    got = [h.pins[f"joint.{n}.pos-cmd"].value for n in range(3)]
    np.testing.assert_array_equal(got, joints[k, :3])
    assert h.pins["motion.program-line"].value == 2 and not h.pins["motion.in-position"].value
    h.advance(10.0)
    assert motion.done and h.pins["motion.in-position"].value and motion.aborted is None
    np.testing.assert_allclose(robot.forward([h.pins[f"joint.{n}.pos-cmd"].value for n in range(3)]),
                               [20.0, 10.0, -1000.0], atol=1e-9)


def test_following_error_is_command_minus_feedback(tmp_path):
    h, motion, robot, blocks = machine(tmp_path, "G21 G90\nG1 X20 Z-1000 F3000\nM2\n")
    h.advance(0.05)
    fb = h.pins["joint.0.motor-pos-fb"]  # nothing feeds back: the error is the command
    cmd = h.pins["joint.0.motor-pos-cmd"].value
    h.advance(0.001)
    assert fb.value == 0.0 and h.pins["joint.0.f-error"].value == pytest.approx(cmd)
    assert motion.max_ferror[0] >= abs(cmd)


def test_dropping_enable_aborts_the_program_and_holds_the_joints(tmp_path):
    h, motion, robot, blocks = machine(tmp_path, "G21 G90\nG1 X200 Z-1000 F3000\nM2\n")
    h.advance(0.1)
    held = [h.pins[f"joint.{n}.pos-cmd"].value for n in range(3)]
    h.setp("motion.enable", "0")
    h.advance(0.1)
    assert motion.done and motion.aborted and "motion.enable" in motion.aborted
    assert [h.pins[f"joint.{n}.pos-cmd"].value for n in range(3)] == held
    assert not h.pins["joint.0.amp-enable-out"].value


def test_a_trajectory_fed_later_runs_as_one_given_at_load(tmp_path):
    """Motion.feed (a HAL wired before its program is planned): the same samples on the
    pins as motion loaded with them; refused once motion has started, or with a sink
    that is not callable."""
    from deltakins.hal import HalError

    h, motion, _, blocks = machine(tmp_path, "G21 G90\nG1 X20 Y10 Z-1000 F3000\nM2\n")
    later = Hal()
    fed = Motion(later, iter(()))
    later.newthread("servo-thread", 1_000_000)
    later.addf("motion-controller", "servo-thread")
    with pytest.raises(HalError, match="not callable"):
        fed.feed(iter(blocks), sink=3)
    rows = []
    fed.feed(iter(blocks), sink=lambda t, *rest: rows.append(t.copy()))
    later.start()
    for hal in (h, later):
        hal.advance(0.0205)
    assert [h.pins[f"joint.{n}.pos-cmd"].value for n in range(3)] == \
        [later.pins[f"joint.{n}.pos-cmd"].value for n in range(3)]
    with pytest.raises(HalError, match="before motion starts"):
        fed.feed(iter(blocks))
    later.advance(10.0)
    fed.flush()
    last = max(b.t[-1] for b in blocks if len(b.t))  # the trace went to the sink, to its end
    assert fed.done and np.concatenate(rows)[-1] == pytest.approx(last, abs=2e-3)
