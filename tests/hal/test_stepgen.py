"""stepgen (step type 0, position mode): the same pins, parameters and settled values as
LinuxCNC 2.9's halrun, and pulse trains that, decoded, give the counts and keep the
timing rules (steplen, stepspace, dirhold, dirsetup, the step-rate ceiling)."""
import math
import re

import pytest
from deltakins._hal import ffi, lib
from support.halrun import halrun
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deltakins.hal import Halcmd, HalFileError


BASE_NS, SERVO_NS = 20000, 1000000
THREADS = (f"loadrt threads name1=base period1={BASE_NS} fp1=0 "
           f"name2=servo period2={SERVO_NS}\n")
FUNCTIONS = """addf stepgen.make-pulses base
addf stepgen.update-freq servo
addf stepgen.capture-position servo
"""


def run_halrun(tmp_path, text):
    path = tmp_path / "stepgen.hal"
    path.write_text(text)
    proc = halrun(path)
    return proc.stdout + proc.stderr


def run_ours(text):
    out = []
    Halcmd(out=out.append).run_text(text)
    return "\n".join(out)


def table(text):
    """name -> (type, dir, value) of every pin and parameter line of 'show'."""
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\s*\d+\s+(bit|float|s32|u32|s64|u64)\s+(IN|OUT|I/O|RO|RW)\s+(\S+)\s+(\S+)$",
                     line)
        if m and not m.group(4).endswith((".time", ".tmax", ".tmax-increased")):
            rows[m.group(4)] = (m.group(1), m.group(2), m.group(3))
    return rows


# -- (a) conformance with halrun ------------------------------------------------------

# the threads start first: LinuxCNC's update-freq rounds the timing to its base period
# as make-pulses last saw it, a 50 us guess if the servo thread happens to tick first
SETTLE = THREADS + """loadrt stepgen step_type=0,0
""" + FUNCTIONS + """start
loadusr -w sleep 0.05
setp stepgen.0.position-scale 1000
setp stepgen.0.maxaccel 500
setp stepgen.0.maxvel 20
setp stepgen.0.position-cmd 2.5
setp stepgen.0.enable 1
setp stepgen.1.position-scale -250
setp stepgen.1.maxvel 100
setp stepgen.1.steplen 30000
setp stepgen.1.stepspace 25000
setp stepgen.1.dirsetup 0
setp stepgen.1.dirhold 0
setp stepgen.1.position-cmd 1.5
setp stepgen.1.enable 1
loadusr -w sleep 1
show pin
show param
"""

# The settled fraction of a count (and so the last dir) depends on how halrun's two
# non-realtime threads happened to interleave; counts and position-fb do not.
NOT_SETTLED = (".dir", ".step", ".frequency")


# LinuxCNC's timing parameters, written back rounded to the base period that
# make-pulses last measured: under load the servo thread can still tick first, and
# they are then rounded to a guess (a start-up race of LinuxCNC's, not a behaviour);
# a base tick that came late (60 us on a loaded machine) rounds them, and clamps maxvel
# (to the ceiling of that period, 8.33 for 20), for good
TIMING = (".steplen", ".stepspace", ".dirsetup", ".dirhold", ".maxvel")


@pytest.mark.linuxcnc("halrun")
def test_settled_values_match_halrun(tmp_path):
    ours = table(run_ours(SETTLE))
    for attempt in range(4):  # a session that lost LinuxCNC's start-up race is run again
        theirs = table(run_halrun(tmp_path, SETTLE))
        assert "stepgen.1.counts" in theirs
        keep = {k: v for k, v in theirs.items() if not k.endswith(NOT_SETTLED)}
        differ = {k for k in keep if ours.get(k) != keep[k]}
        if not differ or not all(k.endswith(TIMING) for k in differ):
            break
    assert {k: ours[k] for k in keep} == keep
    # the maxvel above the step-rate ceiling 1/(40 us + 40 us) is clamped, not refused
    assert ours["stepgen.1.maxvel"][2] == "50"
    assert ours["stepgen.0.counts"][2] == "2500" and ours["stepgen.1.counts"][2] == "-375"


LIMITED = THREADS + """loadrt stepgen step_type=0
""" + FUNCTIONS + """setp stepgen.0.position-scale 100
setp stepgen.0.maxvel 50
setp stepgen.0.maxaccel 1000
setp stepgen.0.position-cmd 100
setp stepgen.0.enable 1
start
loadusr -w sleep 0.5
show pin
"""


@pytest.mark.linuxcnc("halrun")
def test_velocity_limited_move_matches_halrun_loosely(tmp_path):
    """Mid-move, at maxvel: 100 steps/unit * (50 units/s * 0.499 s - 50^2 / 2000) = 2370
    counts in simulated time (the first servo period only computes the frequency);
    halrun's real-time sleep is only roughly 0.5 s."""
    theirs = int(table(run_halrun(tmp_path, LIMITED))["stepgen.0.counts"][2])
    ours = int(table(run_ours(LIMITED))["stepgen.0.counts"][2])
    assert ours == 2370, theirs
    assert abs(theirs - ours) < 0.15 * ours


# -- (c) the same pins and parameters ------------------------------------------------

@pytest.mark.linuxcnc("halrun")
def test_pins_and_parameters_as_linuxcnc(tmp_path):
    text = "loadrt stepgen step_type=0,0,0\nshow pin\nshow param\n"
    theirs = table(run_halrun(tmp_path, text))
    assert len(theirs) == 3 * 15  # 6 pins and 9 parameters a channel
    assert table(run_ours(text)) == theirs


def test_functions_and_channels():
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text("loadrt stepgen step_type=0,0,0\n")
    assert {"stepgen.make-pulses", "stepgen.update-freq",
            "stepgen.capture-position"} <= set(cmd.hal.functions)
    assert "stepgen.2.position-cmd" in cmd.hal.pins and "stepgen.3.step" not in cmd.hal.pins


@pytest.mark.parametrize("args, message", [
    ("step_type=0,3", "step type 3"), ("step_type=16", "bad stepping type"),
    ("", "no channels"), ("step_type=0 ctrl_type=v", "ctrl_type 'v'")])
def test_unsupported_configurations_are_refused(args, message):
    with pytest.raises(HalFileError, match=message):
        Halcmd(out=lambda s: None).run_text(f"loadrt stepgen {args}\n")


def test_non_finite_command_names_the_pin():
    """A NaN command is not followed (LinuxCNC's would step on it): setp refuses it at
    its line; one that comes down a signal (a scale's 1e308 * 1e308 - inf) stops the
    stepgen where it is, a fault naming the pin, its value and the time."""
    text = THREADS + "loadrt stepgen step_type=0\n" + FUNCTIONS + \
        "setp stepgen.0.position-cmd nan\n"
    with pytest.raises(HalFileError, match="^<halcmd>:6: value 'nan' is not a finite number"):
        Halcmd(out=lambda s: None).run_text(text)
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text(THREADS + "loadrt stepgen step_type=0\nloadrt scale count=2\n"
                 "addf scale.0 servo\naddf scale.1 servo\n" + FUNCTIONS +
                 "net big scale.0.out => scale.1.in\nnet cmd scale.1.out => stepgen.0.position-cmd\n"
                 "setp scale.0.gain 1\nsetp scale.1.gain 1\nsetp stepgen.0.position-scale 100\n"
                 "setp stepgen.0.enable 1\nstart\nsetp scale.0.in 0.5\nloadusr -w sleep 0.01\n")
    hal = cmd.hal
    counts = hal.getp("stepgen.0.counts")
    assert counts == 50 and hal.faults() == []
    cmd.run_text("setp scale.0.gain 1e308\nsetp scale.1.gain 1e308\nloadusr -w sleep 0.01\n")
    assert hal.faults() == ["stepgen.0.position-cmd is inf at t = 0.011 s"]
    assert hal.getp("stepgen.0.counts") == counts and hal.getp("stepgen.0.frequency") == 0.0
    cmd.run_text("setp scale.0.gain 1\nsetp scale.1.gain 1\nsetp scale.0.in 2\n"
                 "loadusr -w sleep 0.01\n")
    assert hal.getp("stepgen.0.counts") == counts  # for good: a fault is not forgotten
    assert hal.faults() == ["stepgen.0.position-cmd is inf at t = 0.011 s"]


def test_timing_is_rounded_and_limits_clamped_as_linuxcnc():
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text(THREADS + "loadrt stepgen step_type=0\n" + FUNCTIONS +
                 "setp stepgen.0.steplen 0\nsetp stepgen.0.stepspace 20001\n"
                 "setp stepgen.0.maxvel -3\nsetp stepgen.0.maxaccel 1e9\n"
                 "setp stepgen.0.enable 1\nstart\nloadusr -w sleep 0.002\n")
    get = cmd.hal.getp
    assert get("stepgen.0.steplen") == BASE_NS and get("stepgen.0.stepspace") == 2 * BASE_NS
    assert get("stepgen.0.maxvel") == 0.0
    # full speed (1 / 60 us) in one servo period
    assert get("stepgen.0.maxaccel") == pytest.approx(1 / 60e-6 / 1e-3)


def test_c_rejects_bad_arguments():
    sg, p = ffi.new("dk_stepgen *"), ffi.new("dk_stepgen_params *")
    bad = -lib.DK_BAD_ARGUMENT
    assert lib.dk_stepgen_init(ffi.NULL, p) == bad
    assert lib.dk_stepgen_init(sg, p) == lib.DK_OK
    assert lib.dk_stepgen_update_freq(sg, p, 1.0, 1, 0) == bad
    assert lib.dk_stepgen_update_freq(sg, ffi.NULL, 1.0, 1, SERVO_NS) == bad
    assert lib.dk_stepgen_update_freq(sg, p, math.inf, 1, SERVO_NS) == bad
    for field in ("position_scale", "maxvel", "maxaccel"):  # nothing follows from NaN
        setattr(p, field, math.nan)
        before = bytes(ffi.buffer(sg))
        assert lib.dk_stepgen_update_freq(sg, p, 1.0, 1, SERVO_NS) == bad, field
        assert bytes(ffi.buffer(sg)) == before
        lib.dk_stepgen_init(sg, p)
    assert lib.dk_stepgen_make_pulses(sg, -1, 1, BASE_NS, ffi.NULL, ffi.NULL) == bad
    assert lib.dk_stepgen_make_pulses(sg, 1, 1, 0, ffi.NULL, ffi.NULL) == bad
    assert lib.dk_stepgen_capture_position(ffi.NULL, p, ffi.NULL, ffi.NULL) == bad


# -- (b) the pulse train, decoded -----------------------------------------------------

def simulate(commands, scale=100.0, maxvel=0.0, maxaccel=0.0, timing=(1, 1, 1, 1)):
    """Run one channel as the HAL's threads do (a servo period of base periods, then
    update-freq); the step and dir pin of every base period, and the final counts."""
    sg, p = ffi.new("dk_stepgen *"), ffi.new("dk_stepgen_params *")
    lib.dk_stepgen_init(sg, p)
    p.position_scale, p.maxvel, p.maxaccel = scale, maxvel, maxaccel
    p.steplen, p.stepspace, p.dirsetup, p.dirhold = timing
    sg.enable = 1
    n = SERVO_NS // BASE_NS
    step, direction = ffi.new("uint8_t[]", n), ffi.new("uint8_t[]", n)
    steps, dirs = [], []
    for cmd in commands:
        assert lib.dk_stepgen_make_pulses(sg, 1, n, BASE_NS, step, direction) == 0
        steps += list(step)
        dirs += list(direction)
        assert lib.dk_stepgen_update_freq(sg, p, cmd, 1, SERVO_NS) == 0
    counts = ffi.new("int32_t *")
    lib.dk_stepgen_capture_position(sg, p, counts, ffi.NULL)
    return steps, dirs, counts[0], p


def runs(bits):
    """(value, start, length) of each run of equal values."""
    out, start = [], 0
    for k in range(1, len(bits) + 1):
        if k == len(bits) or bits[k] != bits[start]:
            out.append((bits[start], start, k - start))
            start = k
    return out


def check_train(steps, dirs, counts, p):
    periods = [math.ceil(v / BASE_NS) for v in (p.steplen, p.stepspace, p.dirsetup, p.dirhold)]
    steplen, stepspace, dirsetup, dirhold = periods
    rises = [k for k in range(len(steps)) if steps[k] and (k == 0 or not steps[k - 1])]
    falls = [k for k in range(1, len(steps)) if steps[k - 1] and not steps[k]]
    assert sum(-1 if dirs[k] else 1 for k in rises) == counts
    for value, _, length in runs(steps)[1:-1]:  # whole runs only
        assert length >= (steplen if value else stepspace)
    # never faster than the step-rate ceiling 1/(steplen + stepspace)
    assert all(b - a >= steplen + stepspace for a, b in zip(rises, rises[1:]))
    for _, change, _ in runs(dirs)[1:]:
        assert dirsetup == 0 or not steps[change]  # with no setup a step may rise with dir
        last_fall = max((f for f in falls if f <= change), default=None)
        if last_fall is not None:
            assert change - last_fall >= dirhold
        next_rise = min((r for r in rises if r >= change), default=None)
        if next_rise is not None:
            assert next_rise - change >= dirsetup


def test_decoded_pulses_give_the_counts_and_keep_the_timing():
    commands = [2.0 * math.sin(2 * math.pi * k / 800) for k in range(1200)] + [-2.0] * 300
    steps, dirs, counts, p = simulate(commands, scale=200, maxvel=60, maxaccel=400,
                                      timing=(30000, 50000, 45000, 25000))
    assert sum(steps) > 1000
    check_train(steps, dirs, counts, p)
    assert counts == round(commands[-1] * 200)  # settled on the command


def test_reversal_at_a_step_boundary_waits_dirsetup():
    """Settled just past a step boundary, then reversed: the step back is due at once.
    LinuxCNC would raise step in the period dir changes; we wait dirsetup."""
    commands = [0.5001] * 300 + [-5.0] * 300
    steps, dirs, counts, p = simulate(commands, scale=1.0, timing=(20000, 20000, 40000, 20000))
    change = runs(dirs)[1][1]
    first = min(k for k in range(change, len(steps)) if steps[k])
    assert first - change == 2 and counts == -5
    check_train(steps, dirs, counts, p)


@st.composite
def near_boundaries(draw, scale):
    """Commands that settle within a hundredth of a count of a step boundary."""
    knots = draw(st.lists(st.tuples(st.integers(-20, 20), st.floats(-0.01, 0.01)),
                          min_size=2, max_size=6))
    values = [(n + 0.5 + d) / scale for n, d in knots]
    return [v for v in values for _ in range(60)]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), scale=st.sampled_from([1.0, -3.0, 10.0]),
       timing=st.tuples(st.integers(1, 60000), st.integers(1, 60000), st.integers(0, 90000),
                        st.integers(0, 60000)))
def test_property_reversals_near_step_boundaries(data, scale, timing):
    commands = data.draw(near_boundaries(scale))
    steps, dirs, counts, p = simulate(commands, scale, timing=timing)
    check_train(steps, dirs, counts, p)


command_lists = st.lists(st.floats(-3, 3, allow_nan=False), min_size=1, max_size=8).map(
    lambda knots: [knots[k // 25] for k in range(25 * len(knots))] + [knots[-1]] * 150)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(commands=command_lists, scale=st.sampled_from([50.0, -120.0, 400.0]),
       maxvel=st.floats(0, 100), maxaccel=st.floats(0, 5000),
       timing=st.tuples(st.integers(1, 60000), st.integers(1, 60000), st.integers(0, 60000),
                        st.integers(0, 60000)))
def test_property_random_commands(commands, scale, maxvel, maxaccel, timing):
    steps, dirs, counts, p = simulate(commands, scale, maxvel, maxaccel, timing)
    check_train(steps, dirs, counts, p)
    limit = 1e9 / (p.steplen + p.stepspace)
    assert abs(p.maxvel * scale) <= limit * (1 + 1e-12)
