"""stepgen step types 1 (up/down) and 2 (quadrature), as LinuxCNC 2.9's: the pins and
parameters each type has, the settled counts, position-fb and output pins under halrun,
LinuxCNC's own pulse trains (recorded by its sampler) decoded, and our trains decoded
independently: up/down pulses and Gray-code transitions give the counts and keep
steplen, stepspace and dirdelay."""
import math
from collections import Counter

import pytest
from deltakins._hal import ffi, lib
from support.halrun import halrun, table
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deltakins.hal import Halcmd, HalFileError


BASE_NS, SERVO_NS = 20000, 1000000
PER_SERVO = SERVO_NS // BASE_NS
THREADS = (f"loadrt threads name1=base period1={BASE_NS} fp1=0 "
           f"name2=servo period2={SERVO_NS}\n")
FUNCTIONS = """addf stepgen.make-pulses base
addf stepgen.update-freq servo
addf stepgen.capture-position servo
"""
# (A, B) of the quadrature states 0..3 (LinuxCNC's table: phase A is bit 0 of 1, 3, 2, 0)
GRAY = [(1, 0), (1, 1), (0, 1), (0, 0)]
STATE = {ab: s for s, ab in enumerate(GRAY)}


def run_halrun(tmp_path, text, name="stepgen.hal"):
    """(halrun() queues on a lock: one LinuxCNC session on the machine at a time.)"""
    path = tmp_path / name
    path.write_text(text)
    proc = halrun(path)
    return proc.stdout + proc.stderr


def run_ours(text):
    out = []
    cmd = Halcmd(out=out.append)
    cmd.run_text(text)
    return "\n".join(out), cmd


def periods(ns):
    return math.ceil(ns / BASE_NS)


# -- the pins and parameters of each type -----------------------------------------

COMMON_PINS = {"counts", "enable", "position-cmd", "position-fb"}
COMMON_PARAMS = {"frequency", "maxaccel", "maxvel", "position-scale", "rawcounts", "steplen"}
EXPECTED = {  # as `show pin stepgen` / `show param stepgen` of LinuxCNC 2.9 list them
    0: (COMMON_PINS | {"step", "dir"}, COMMON_PARAMS | {"stepspace", "dirsetup", "dirhold"}),
    1: (COMMON_PINS | {"up", "down"}, COMMON_PARAMS | {"stepspace", "dirdelay"}),
    2: (COMMON_PINS | {"phase-A", "phase-B"}, COMMON_PARAMS | {"dirdelay"}),
}
MIXED = "loadrt stepgen step_type=0,1,2,2,1\nshow pin\nshow param\n"


def test_each_type_has_its_pins_and_parameters():
    _, cmd = run_ours(MIXED)
    hal = cmd.hal
    for n, t in enumerate([0, 1, 2, 2, 1]):
        pins = {p[len(f"stepgen.{n}."):] for p in hal.pins if p.startswith(f"stepgen.{n}.")}
        params = {p[len(f"stepgen.{n}."):] for p in hal.params if p.startswith(f"stepgen.{n}.")}
        assert (pins, params) == EXPECTED[t], n
    # LinuxCNC's defaults: 1 ns for each timing parameter the type has
    assert hal.getp("stepgen.2.dirdelay") == 1 == hal.getp("stepgen.1.stepspace")
    assert hal.getp("stepgen.2.phase-A") is False  # before make-pulses has run


@pytest.mark.linuxcnc("halrun")
def test_pins_and_parameters_as_linuxcnc(tmp_path):
    theirs = table(run_halrun(tmp_path, MIXED))
    assert len(theirs) == 5 * 6 + 9 + 2 * 8 + 2 * 7  # 6 pins a channel, 9/8/7 parameters
    assert table(run_ours(MIXED)[0]) == theirs


def test_functions_are_shared_by_all_types():
    _, cmd = run_ours("loadrt stepgen step_type=1,2\n")
    assert {"stepgen.make-pulses", "stepgen.update-freq",
            "stepgen.capture-position"} <= set(cmd.hal.functions)


@pytest.mark.parametrize("args, message", [
    ("step_type=0,3", "step type 3 for channel 1 is not supported"),
    ("step_type=14", "step type 14"), ("step_type=16", "bad stepping type '16'"),
    ("step_type=1,-2", "bad stepping type '-2'"), ("step_type=-1", "no channels")])
def test_other_types_are_refused(args, message):
    with pytest.raises(HalFileError, match=message):
        Halcmd(out=lambda s: None).run_text(f"loadrt stepgen {args}\n")


def test_minus_one_ends_the_list_as_in_linuxcnc():
    _, cmd = run_ours("loadrt stepgen step_type=2,1,-1,0\n")
    assert "stepgen.1.up" in cmd.hal.pins and "stepgen.2.counts" not in cmd.hal.pins


# -- settled values, against halrun ------------------------------------------------

# The parameters are set once make-pulses has run: LinuxCNC rounds the timing to its
# guess of the base period, 50 us, until then, and halrun's servo thread may tick first
# (1 ns would become 50 us, then 60 us).
SETTLE = THREADS + """loadrt stepgen step_type=1,2,0,2
""" + FUNCTIONS + """start
loadusr -w sleep 0.05
setp stepgen.0.position-scale 1000
setp stepgen.0.maxaccel 500
setp stepgen.0.maxvel 20
setp stepgen.0.steplen 0
setp stepgen.0.stepspace 30000
setp stepgen.0.dirdelay 0
setp stepgen.0.position-cmd 2.5
setp stepgen.0.enable 1
setp stepgen.1.position-scale -250
setp stepgen.1.maxvel 200
setp stepgen.1.maxaccel 4000
setp stepgen.1.steplen 30000
setp stepgen.1.dirdelay 0
setp stepgen.1.position-cmd 1.5
setp stepgen.1.enable 1
setp stepgen.2.position-scale 1000
setp stepgen.2.steplen 1
setp stepgen.2.stepspace 1
setp stepgen.2.dirsetup 1
setp stepgen.2.dirhold 1
setp stepgen.2.position-cmd 0.7
setp stepgen.2.enable 1
setp stepgen.3.position-cmd 5
setp stepgen.3.steplen 50000
setp stepgen.3.dirdelay 1
loadusr -w sleep 0.6
show pin
setp stepgen.0.position-cmd -0.75
setp stepgen.1.position-cmd -0.3
loadusr -w sleep 0.6
show pin
show param
"""
# The last direction of step/dir depends on how halrun's two non-realtime threads
# interleaved (the accumulator's fraction); up/down, phase-A/B and counts do not.  The
# fraction itself settles to within LinuxCNC's 1e-4 counts: position-fb to 1e-6 units.
NOT_SETTLED = ("stepgen.2.dir", ".frequency", ".position-fb")


def settled(text):
    """The two 'show pin' tables (after each move) and the final parameters."""
    first, _, rest = text.partition("Parameters:")
    pins = first.split("Component Pins:")
    return table(pins[1]), table(pins[2]), table(rest)


def test_settled_values():
    """Our run alone: the counts, and the output pins they imply."""
    after1, after2, params = settled(run_ours(SETTLE)[0])
    assert [after1[f"stepgen.{n}.counts"][2] for n in range(4)] == ["2500", "-375", "700", "0"]
    assert [after2[f"stepgen.{n}.counts"][2] for n in range(4)] == ["-750", "75", "700", "0"]
    # up/down are low between steps
    assert after1["stepgen.0.up"][2] == after1["stepgen.0.down"][2] == "FALSE"
    # quadrature: the state is counts mod 4 (-375 -> 1: A B = 11; 75 -> 3: 00; 0: 10)
    assert (after1["stepgen.1.phase-A"][2], after1["stepgen.1.phase-B"][2]) == ("TRUE", "TRUE")
    assert (after2["stepgen.1.phase-A"][2], after2["stepgen.1.phase-B"][2]) == ("FALSE", "FALSE")
    assert (after2["stepgen.3.phase-A"][2], after2["stepgen.3.phase-B"][2]) == ("TRUE", "FALSE")
    # the step-rate ceilings: type 1 1/(steplen + stepspace) = 1/(20 us + 40 us), type 2
    # 1/steplen = 1/40 us (dirdelay 0 is 1 ns for type 1, allowed for type 2)
    assert params["stepgen.0.maxvel"][2] == "16.66667" and params["stepgen.1.maxvel"][2] == "100"
    assert params["stepgen.0.dirdelay"][2] == "0x00004E20"
    assert params["stepgen.1.dirdelay"][2] == "0x00000000"
    assert params["stepgen.3.steplen"][2] == "0x0000EA60"  # rounded though disabled


@pytest.mark.linuxcnc("halrun")
def test_settled_values_match_halrun(tmp_path):
    theirs = settled(run_halrun(tmp_path, SETTLE))
    ours = settled(run_ours(SETTLE)[0])
    assert "stepgen.1.phase-A" in theirs[0]
    for t, o in zip(theirs, ours):
        keep = {k: v for k, v in t.items() if not k.endswith(NOT_SETTLED)}
        assert {k: o[k] for k in keep} == keep
        for k in (k for k in t if k.endswith(".position-fb")):
            assert float(o[k][2]) == pytest.approx(float(t[k][2]), abs=1e-6), k


# -- decoding the output pins ------------------------------------------------------

def runs(bits):
    """(value, start, length) of each run of equal values."""
    out, start = [], 0
    for k in range(1, len(bits) + 1):
        if k == len(bits) or bits[k] != bits[start]:
            out.append((bits[start], start, k - start))
            start = k
    return out


def up_down_steps(up, down):
    """(period, +1/-1) of each rising edge of up (+1) or down (-1)."""
    assert not any(u and d for u, d in zip(up, down)), "up and down high together"
    out = [(k, 1) for k in range(len(up)) if up[k] and (k == 0 or not up[k - 1])]
    out += [(k, -1) for k in range(len(down)) if down[k] and (k == 0 or not down[k - 1])]
    return sorted(out)


def check_up_down(up, down, steplen, stepspace, dirdelay):
    """The timing of an up/down train (in base periods); its steps."""
    steps = up_down_steps(up, down)
    for pin in (up, down):
        for value, start, length in runs(pin):
            if start + length == len(pin):
                continue  # cut by the end
            if value:
                assert length == steplen  # a pulse (they never run into each other)
            elif start > 0:
                assert length >= stepspace
    for (k0, d0), (k1, d1) in zip(steps, steps[1:]):
        assert k1 - k0 >= steplen + (stepspace if d0 == d1 else dirdelay)
    return steps


def quadrature_steps(a, b):
    """(period, +1/-1) of each state change of phase-A/phase-B, decoded as Gray code
    from state 0; a change by two states (not quadrature) fails."""
    states = [STATE[ab] for ab in zip(a, b)]
    assert states[0] in (0, 1, 3)  # at most one step in the first period
    out, prev = ([(0, 1 if states[0] == 1 else -1)] if states[0] else []), states[0]
    for k in range(1, len(states)):
        delta = (states[k] - prev) % 4
        assert delta != 2, f"a jump of two states at period {k}"
        if delta:
            out.append((k, 1 if delta == 1 else -1))
        prev = states[k]
    return out, states


def check_quadrature(a, b, steplen, dirdelay):
    steps, states = quadrature_steps(a, b)
    for (k0, d0), (k1, d1) in zip(steps, steps[1:]):
        assert k1 - k0 >= steplen + (0 if d0 == d1 else dirdelay)
    # a reversal goes back through the sequence: to the state before the last step
    for i in range(len(steps) - 1):
        if steps[i][1] != steps[i + 1][1]:
            before = states[steps[i - 1][0]] if i else 0
            assert states[steps[i + 1][0]] == before
    return steps, states


def least_intervals(steps):
    """The least time from a step to the next one the same way, and the other way."""
    same = [k1 - k0 for (k0, d0), (k1, d1) in zip(steps, steps[1:]) if d0 == d1]
    other = [k1 - k0 for (k0, d0), (k1, d1) in zip(steps, steps[1:]) if d0 != d1]
    return min(same), min(other)


# -- LinuxCNC's own trains, recorded by its sampler ------------------------------------

RECORD_SH = """n=$(halcmd getp sampler.0.curr-depth)
halsampler -t -n "$n" {samples}
"""
RECORD = THREADS + """loadrt stepgen step_type=1,2
loadrt siggen
loadrt sampler depth=100000 cfg=bbbb
addf stepgen.make-pulses base
addf sampler.0 base
addf siggen.0.update servo
addf stepgen.update-freq servo
addf stepgen.capture-position servo
net up stepgen.0.up sampler.0.pin.0
net down stepgen.0.down sampler.0.pin.1
net a stepgen.1.phase-A sampler.0.pin.2
net b stepgen.1.phase-B sampler.0.pin.3
net cmd siggen.0.square => stepgen.0.position-cmd stepgen.1.position-cmd
start
loadusr -w sleep 0.05
setp siggen.0.frequency 230
setp siggen.0.amplitude 0.01
setp siggen.0.offset 0.0021
setp stepgen.0.position-scale 1000
setp stepgen.0.steplen 40000
setp stepgen.0.stepspace 20000
setp stepgen.0.dirdelay 60000
setp stepgen.1.position-scale 1000
setp stepgen.1.steplen 40000
setp stepgen.1.dirdelay 60000
setp stepgen.0.enable 1
setp stepgen.1.enable 1
loadusr -w sleep 0.5
setp stepgen.0.enable 0
setp stepgen.1.enable 0
loadusr -w sleep 0.05
setp sampler.0.enable 0
loadusr -w sh {script}
show pin stepgen
"""
STEPLEN, STEPSPACE, DIRDELAY = 2, 1, 3  # the recorded channels' timing, base periods
# (set once make-pulses has run, as SETTLE's)


@pytest.mark.linuxcnc("halsampler")
def test_linuxcnc_trains_decode_to_its_counts(tmp_path):
    """A square-wave command of +-10 counts at 230 Hz: hundreds of reversals, some
    soon after a step.  Every base period's pins, from LinuxCNC's sampler (after
    make-pulses in the base thread), decode to the counts it reports, with the timing
    our trains are held to below."""
    samples, script = tmp_path / "samples.txt", tmp_path / "record.sh"
    script.write_text(RECORD_SH.format(samples=samples))
    out = run_halrun(tmp_path, RECORD.format(script=script))
    rows = [[int(v) for v in line.split()] for line in samples.read_text().splitlines()]
    assert len(rows) > 10000, out
    assert [r[0] for r in rows] == list(range(rows[0][0], rows[0][0] + len(rows)))  # none lost
    up, down, a, b = ([r[i] for r in rows] for i in range(1, 5))
    pins = table(out)
    steps = check_up_down(up, down, STEPLEN, STEPSPACE, DIRDELAY)
    assert sum(d for _, d in steps) == int(pins["stepgen.0.counts"][2])
    qsteps, states = check_quadrature(a, b, STEPLEN, DIRDELAY)
    assert sum(d for _, d in qsteps) == int(pins["stepgen.1.counts"][2])
    assert states[-1] == int(pins["stepgen.1.counts"][2]) % 4
    reversals = sum(d0 != d1 for (_, d0), (_, d1) in zip(qsteps, qsteps[1:]))
    assert reversals > 100
    # at the ceiling: a step every steplen + stepspace (type 2: steplen)
    assert least_intervals(steps)[0] == STEPLEN + STEPSPACE
    assert least_intervals(qsteps)[0] == STEPLEN


# -- our trains --------------------------------------------------------------------

def simulate(step_type, commands, scale=100.0, maxvel=0.0, maxaccel=0.0, timing=None):
    """One channel run as the HAL's threads do (a servo period of base periods, then
    update-freq): its two output pins every base period, the counts after each servo
    period's base periods, and the parameters as update-freq left them."""
    sg, p = ffi.new("dk_stepgen *"), ffi.new("dk_stepgen_params *")
    assert lib.dk_stepgen_init_type(sg, p, step_type) == lib.DK_OK
    p.position_scale, p.maxvel, p.maxaccel = scale, maxvel, maxaccel
    for name, ns in (timing or {}).items():
        setattr(p, name, ns)
    sg.enable = 1
    o0, o1 = ffi.new("uint8_t[]", PER_SERVO), ffi.new("uint8_t[]", PER_SERVO)
    out0, out1, counts = [], [], []
    c = ffi.new("int32_t *")
    for cmd in commands:
        assert lib.dk_stepgen_make_pulses(sg, 1, PER_SERVO, BASE_NS, o0, o1) == lib.DK_OK
        out0 += list(o0)
        out1 += list(o1)
        lib.dk_stepgen_capture_position(sg, p, c, ffi.NULL)
        counts.append(c[0])
        assert lib.dk_stepgen_update_freq(sg, p, cmd, 1, SERVO_NS) == lib.DK_OK
    return out0, out1, counts, p


def running_counts(steps, n_servo):
    """The decoded count at the end of each servo period's base periods."""
    out, total, i = [], 0, 0
    for s in range(n_servo):
        while i < len(steps) and steps[i][0] < (s + 1) * PER_SERVO:
            total += steps[i][1]
            i += 1
        out.append(total)
    return out


SINE = [2.0 * math.sin(2 * math.pi * k / 700) for k in range(1400)] + [-0.3] * 300
SQUARE = [0.0021 + (0.01 if math.sin(2 * math.pi * 230 * k * 1e-3) >= 0 else -0.01)
          for k in range(500)] + [0.0021] * 50


def test_up_down_decodes_to_the_counts_and_keeps_the_timing():
    up, down, counts, p = simulate(1, SINE, scale=200, maxvel=40, maxaccel=400,
                                   timing=dict(steplen=30000, stepspace=50000, dirhold=45000))
    assert (p.steplen, p.stepspace, p.dirsetup, p.dirhold) == (40000, 60000, 0, 60000)
    steps = check_up_down(up, down, 2, 3, 3)
    assert len(steps) > 2000 and running_counts(steps, len(SINE)) == counts
    assert counts[-1] == -60  # settled on the command


def test_quadrature_decodes_to_the_counts_and_keeps_the_timing():
    a, b, counts, p = simulate(2, SINE, scale=200, maxvel=40, maxaccel=400,
                               timing=dict(steplen=30000, dirhold=45000))
    assert (p.steplen, p.stepspace, p.dirsetup, p.dirhold) == (40000, 0, 0, 60000)
    steps, states = check_quadrature(a, b, 2, 3)
    assert len(steps) > 2000 and running_counts(steps, len(SINE)) == counts
    assert counts[-1] == -60 and states[-1] == -60 % 4


def test_square_wave_as_recorded_from_linuxcnc():
    """The command of the LinuxCNC recording above, on our channels."""
    up, down, counts, _ = simulate(1, SQUARE, scale=1000,
                                   timing=dict(steplen=40000, stepspace=20000, dirhold=60000))
    steps = check_up_down(up, down, STEPLEN, STEPSPACE, DIRDELAY)
    assert running_counts(steps, len(SQUARE)) == counts and counts[-1] == 2
    a, b, counts, _ = simulate(2, SQUARE, scale=1000, timing=dict(steplen=40000, dirhold=60000))
    qsteps, _ = check_quadrature(a, b, STEPLEN, DIRDELAY)
    assert running_counts(qsteps, len(SQUARE)) == counts and counts[-1] == 2
    assert least_intervals(steps)[0] == STEPLEN + STEPSPACE
    assert least_intervals(qsteps)[0] == STEPLEN
    assert sum(d0 != d1 for (_, d0), (_, d1) in zip(qsteps, qsteps[1:])) > 200


def test_up_down_is_step_dir_without_dirsetup():
    """Type 1 is type 0 with dirsetup 0 (where ours is LinuxCNC's exactly) and
    dirhold = dirdelay, its pulse put on up or down by the direction."""
    timing = dict(steplen=30000, stepspace=10000, dirhold=70000)
    up, down, counts1, _ = simulate(1, SINE, 150, 50, 900, timing)
    step, direction, counts0, _ = simulate(0, SINE, 150, 50, 900, dict(timing, dirsetup=0))
    assert counts1 == counts0
    assert up == [s & (1 - d) for s, d in zip(step, direction)]
    assert down == [s & d for s, d in zip(step, direction)]


def test_stepspace_zero_merges_up_pulses_but_not_steps():
    """stepspace 0: a step can come as the last one ends, up stays high; each step is
    still steplen of high, so the high time over steplen is the count."""
    commands = [k * 0.05 for k in range(200)] + [10.0] * 400
    up, down, counts, p = simulate(1, commands, scale=1000, timing=dict(steplen=40000,
                                                                       stepspace=0))
    assert p.stepspace == 0 and p.maxvel == 0.0  # the ceiling: 1 / 40 us
    assert max(length for value, _, length in runs(up) if value) > 100 * 2  # merged
    assert sum(up) == 2 * counts[-1] and not any(down) and counts[-1] == 10000


def test_quadrature_can_step_every_base_period():
    """With steplen one base period (and no stepspace) a state lasts one period at the
    ceiling 1 / 20 us, twice type 0's and 1's least 1 / (20 us + 20 us)."""
    a, b, counts, p = simulate(2, [0.0] + [5.0] * 200, scale=1000, maxvel=1e9,
                               timing=dict(steplen=1))
    assert p.maxvel == pytest.approx(1e9 / BASE_NS / 1000)
    steps, _ = check_quadrature(a, b, 1, periods(p.dirhold))
    assert counts[-1] == 5000 == len(steps)
    assert Counter(k1 - k0 for (k0, _), (k1, _) in zip(steps, steps[1:]))[1] > 4500


def drive(step_type, addvals, timing):
    """Base periods with the DDS increment set directly (as update-freq would set it),
    to place a reversal right after a step; the two output pins of each period."""
    sg, p = ffi.new("dk_stepgen *"), ffi.new("dk_stepgen_params *")
    lib.dk_stepgen_init_type(sg, p, step_type)
    for name, ns in timing.items():
        setattr(p, name, ns)
    sg.base_period_ns = BASE_NS
    assert lib.dk_stepgen_update_freq(sg, p, 0.0, 0, SERVO_NS) == 0  # rounds the timing
    sg.enable = 1
    o0, o1 = ffi.new("uint8_t[]", 1), ffi.new("uint8_t[]", 1)
    out0, out1 = [], []
    for addval in addvals:
        sg.target_addval = addval
        lib.dk_stepgen_make_pulses(sg, 1, 1, BASE_NS, o0, o1)
        out0.append(o0[0])
        out1.append(o1[0])
    return out0, out1


HALF = 1 << (lib.DK_STEPGEN_PICKOFF - 1)  # half a count: a step every other period


@pytest.mark.parametrize("dirdelay", [0, 20000, 60000])
def test_quadrature_reverses_after_steplen_plus_dirdelay_exactly(dirdelay):
    """Forward at a step every two periods, then at once backwards: the step back
    comes steplen + dirdelay after the last step forward (the man page's rule), to the
    state before it."""
    a, b = drive(2, [HALF] * 9 + [-HALF] * 15, dict(steplen=40000, dirhold=dirdelay))
    steps, states = check_quadrature(a, b, 2, periods(dirdelay))
    k = next(i for i in range(1, len(steps)) if steps[i][1] < 0)
    assert steps[k][0] - steps[k - 1][0] == 2 + periods(dirdelay)
    assert states[steps[k][0]] == states[steps[k - 2][0]]


@pytest.mark.parametrize("dirdelay, gap", [(0, 1), (20000, 1), (70000, 4)])
def test_up_down_reverses_after_dirdelay_exactly(dirdelay, gap):
    """The down pulse rises dirdelay (at least one period) after the up pulse fell."""
    up, down = drive(1, [HALF] * 9 + [-HALF] * 15, dict(steplen=20000, stepspace=20000,
                                                        dirhold=dirdelay))
    last_fall = max(k for k in range(1, len(up)) if up[k - 1] and not up[k])
    first_down = down.index(1)
    assert first_down - last_fall == gap


# properties over random commands and timing

command_lists = st.lists(st.floats(-3, 3, allow_nan=False), min_size=1, max_size=8).map(
    lambda knots: [knots[k // 25] for k in range(25 * len(knots))] + [knots[-1]] * 150)
SCALES = st.sampled_from([50.0, -120.0, 400.0])


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(commands=command_lists, scale=SCALES, maxvel=st.floats(0, 100),
       maxaccel=st.floats(0, 5000),
       timing=st.tuples(st.integers(0, 60000), st.integers(1, 60000), st.integers(0, 60000)))
def test_property_up_down(commands, scale, maxvel, maxaccel, timing):
    steplen, stepspace, dirdelay = timing
    up, down, counts, p = simulate(1, commands, scale, maxvel, maxaccel,
                                   dict(steplen=steplen, stepspace=stepspace, dirhold=dirdelay))
    assert p.dirsetup == 0 and p.dirhold >= BASE_NS  # type 1: dirdelay at least a period
    steps = check_up_down(up, down, max(periods(steplen), 1), periods(stepspace),
                          periods(p.dirhold))
    assert running_counts(steps, len(commands)) == counts
    assert abs(p.maxvel * scale) <= 1e9 / (p.steplen + p.stepspace) * (1 + 1e-12)


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(commands=command_lists, scale=SCALES, maxvel=st.floats(0, 100),
       maxaccel=st.floats(0, 5000),
       timing=st.tuples(st.integers(0, 60000), st.integers(0, 60000)))
def test_property_quadrature(commands, scale, maxvel, maxaccel, timing):
    steplen, dirdelay = timing
    a, b, counts, p = simulate(2, commands, scale, maxvel, maxaccel,
                               dict(steplen=steplen, dirhold=dirdelay, stepspace=30000))
    assert p.stepspace == 0 and p.dirsetup == 0  # not parameters of type 2
    steps, states = check_quadrature(a, b, max(periods(steplen), 1), periods(dirdelay))
    assert running_counts(steps, len(commands)) == counts
    assert states[-1] == counts[-1] % 4
    assert abs(p.maxvel * scale) <= 1e9 / p.steplen * (1 + 1e-12)


def test_type_0_is_unchanged_beside_other_types():
    """Channels of types 0, 1 and 2 in one make-pulses: the step/dir channel's pins are
    those it has alone."""
    chans, params = ffi.new("dk_stepgen[]", 3), ffi.new("dk_stepgen_params[]", 3)
    alone, alone_p = ffi.new("dk_stepgen *"), ffi.new("dk_stepgen_params *")
    for c, t in enumerate([1, 0, 2]):
        lib.dk_stepgen_init_type(chans + c, params + c, t)
        params[c].position_scale, chans[c].enable = 300.0, 1
    lib.dk_stepgen_init(alone, alone_p)
    alone_p.position_scale, alone.enable = 300.0, 1
    s3, d3 = ffi.new("uint8_t[]", 3 * PER_SERVO), ffi.new("uint8_t[]", 3 * PER_SERVO)
    s1, d1 = ffi.new("uint8_t[]", PER_SERVO), ffi.new("uint8_t[]", PER_SERVO)
    for cmd in SINE[:400]:
        lib.dk_stepgen_make_pulses(chans, 3, PER_SERVO, BASE_NS, s3, d3)
        lib.dk_stepgen_make_pulses(alone, 1, PER_SERVO, BASE_NS, s1, d1)
        assert list(s3)[1::3] == list(s1) and list(d3)[1::3] == list(d1)
        for c in range(3):
            lib.dk_stepgen_update_freq(chans + c, params + c, cmd, 1, SERVO_NS)
        lib.dk_stepgen_update_freq(alone, alone_p, cmd, 1, SERVO_NS)
    assert chans[1].rawcount == alone.rawcount != 0


def test_hal_runs_the_types_through_their_pins():
    """The HAL function writes each channel's own pins: during a move up or down
    pulses and the phases change; their counts as the C decodes them."""
    text = THREADS + "loadrt stepgen step_type=1,2\n" + FUNCTIONS + """
setp stepgen.0.position-scale 100
setp stepgen.1.position-scale 100
setp stepgen.0.position-cmd -1
setp stepgen.1.position-cmd 1
setp stepgen.0.enable 1
setp stepgen.1.enable 1
"""
    _, cmd = run_ours(text + "start\n")
    hal = cmd.hal
    names = ["stepgen.0.up", "stepgen.0.down", "stepgen.1.phase-A", "stepgen.1.phase-B"]
    trace = []
    for _ in range(20 * PER_SERVO):
        hal.advance(BASE_NS * 1e-9)
        trace.append([int(hal.getp(name)) for name in names])
    up, down, a, b = ([row[i] for row in trace] for i in range(4))
    steps = check_up_down(up, down, 1, 1, 1)
    assert not any(up) and sum(d for _, d in steps) == hal.getp("stepgen.0.counts") == -100
    qsteps, _ = check_quadrature(a, b, 1, 1)
    assert sum(d for _, d in qsteps) == hal.getp("stepgen.1.counts") == 100


# -- the C interface -----------------------------------------------------------------

def test_c_defaults_per_type():
    p = ffi.new("dk_stepgen_params *")
    sg = ffi.new("dk_stepgen *")
    got = []
    for t in (0, 1, 2):
        assert lib.dk_stepgen_init_type(sg, p, t) == lib.DK_OK and sg.step_type == t
        got.append((p.steplen, p.stepspace, p.dirsetup, p.dirhold))
    assert got == [(1, 1, 1, 1), (1, 1, 0, 1), (1, 0, 0, 1)]
    assert lib.dk_stepgen_init_type(sg, ffi.NULL, 2) == lib.DK_OK


def test_c_rejects_bad_arguments():
    sg, p = ffi.new("dk_stepgen *"), ffi.new("dk_stepgen_params *")
    bad = -lib.DK_BAD_ARGUMENT
    for t in (-1, 3, 15):
        assert lib.dk_stepgen_init_type(sg, p, t) == bad
    assert lib.dk_stepgen_init_type(ffi.NULL, p, 1) == bad
    assert lib.dk_stepgen_init_type(sg, p, 2) == lib.DK_OK
    assert lib.dk_stepgen_update_freq(sg, p, math.nan, 1, SERVO_NS) == bad
    assert lib.dk_stepgen_update_freq(sg, p, 1.0, 1, -1) == bad
    sg.step_type = 3  # a channel's type out of range: refused, nothing run
    assert lib.dk_stepgen_update_freq(sg, p, 1.0, 1, SERVO_NS) == bad
    out = ffi.new("uint8_t[]", [7])
    assert lib.dk_stepgen_make_pulses(sg, 1, 1, BASE_NS, out, ffi.NULL) == bad
    assert out[0] == 7 and sg.base_period_ns != BASE_NS
    sg.step_type = -1
    assert lib.dk_stepgen_make_pulses(sg, 1, 1, BASE_NS, ffi.NULL, ffi.NULL) == bad
    # the HAL functions, on a type-1 channel without its output pins
    sg.step_type = 1
    enable, cmd = ffi.new("_Bool *"), ffi.new("double *")
    fb, counts = ffi.new("double *"), ffi.new("int32_t *")
    pins = ffi.new("dk_stepgen_pins *", {"enable": enable, "position_cmd": cmd,
                                         "position_fb": fb, "counts": counts})
    hal = ffi.new("dk_stepgen_hal *", {"n_channels": 1, "channels": sg, "params": p,
                                       "pins": pins})
    assert lib.dk_stepgen_make_pulses_funct(hal, 0, BASE_NS) == bad
    up, down = ffi.new("_Bool *"), ffi.new("_Bool *")
    pins.step, pins.dir = up, down
    assert lib.dk_stepgen_make_pulses_funct(hal, 0, BASE_NS) == lib.DK_OK
