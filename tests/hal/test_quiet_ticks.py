"""Quiet base ticks passed at once (dk_hal_quiet/dk_hal_pass of stepgen.make-pulses and
parport.N.read/write/reset): the same pins, registers, logs and C state as running every
tick, for random step types, timings, inversions, resets, commands and changes between
advances; and they are passed where a machine stands still or moves slowly."""
import math

import pytest
from hypothesis import example, given, settings, strategies as st

from deltakins._hal import ffi, lib
from deltakins.hal import Halcmd

OUTPUTS = {0: ("step", "dir"), 1: ("up", "down"), 2: ("phase-A", "phase-B")}
# the data pins (2-9) two per channel, pin 14 (hardware-inverted control) on channel 3
PORT_PINS = [(3, 2), (5, 4), (7, 6), (14, 9)]


def wiring(types, timing, inverts, resets, reset_time, base_order):
    lines = ["loadrt threads name1=base-thread period1=20000 name2=servo-thread period2=1000000",
             'loadrt hal_parport cfg="0x378 out"',
             "loadrt stepgen step_type=" + ",".join(map(str, types))]
    calls = {"read": "parport.0.read", "pulses": "stepgen.make-pulses",
             "write": "parport.0.write", "reset": "parport.0.reset"}
    lines += [f"addf {calls[name]} base-thread" for name in base_order]
    lines += ["addf stepgen.capture-position servo-thread", "addf stepgen.update-freq servo-thread",
              f"setp parport.0.reset-time {reset_time}"]
    for i, kind in enumerate(types):
        first, second = OUTPUTS[kind]
        a, b = PORT_PINS[i]
        lines += [f"net j{i}a stepgen.{i}.{first} => parport.0.pin-{a:02d}-out",
                  f"net j{i}b stepgen.{i}.{second} => parport.0.pin-{b:02d}-out",
                  f"net j{i}-enable stepgen.{i}.enable",
                  f"setp stepgen.{i}.position-scale {80 * (i + 1)}",
                  f"setp stepgen.{i}.maxaccel {3000 * (i + 1)}"]
        steplen, stepspace, dirsetup, dirhold = timing[i]
        hold = "dirhold" if kind == 0 else "dirdelay"
        lines += [f"setp stepgen.{i}.steplen {steplen}", f"setp stepgen.{i}.{hold} {dirhold}"]
        if kind < 2:
            lines.append(f"setp stepgen.{i}.stepspace {stepspace}")
        if kind == 0:
            lines.append(f"setp stepgen.{i}.dirsetup {dirsetup}")
        for pin, inv, res in zip((a, b), inverts[i], resets[i]):
            lines += [f"setp parport.0.pin-{pin:02d}-out-invert {int(inv)}",
                      f"setp parport.0.pin-{pin:02d}-out-reset {int(res)}"]
    lines.append("setp parport.0.pin-16-out 1")  # a pin on no signal
    return "\n".join(lines) + "\n"


def machine(text, batch, passing):
    cmd = Halcmd(out=lambda s: None)
    cmd.hal.batch, cmd.hal.passing = batch, passing
    cmd.run_text(text)
    return cmd.hal


def c_state(hal):
    """The C structs' bytes: accumulators, timers, everything make-pulses keeps."""
    stepgen = hal.components["stepgen"].changed.__self__
    (port,) = hal.parports
    p = port.regs.port
    return (bytes(ffi.buffer(stepgen.chans, ffi.sizeof("dk_stepgen") * stepgen.n)),
            p.data, p.control, p.written, p.wrote, p.last_write_ns, p.write_count)


def snapshot(hal):
    return ({n: p.value for n, p in hal.pins.items()}, {n: q.value for n, q in hal.params.items()},
            {n: t.ticks for n, t in hal.threads.items()}, hal.time_ns, c_state(hal))


def drive(hal, moves, events, spans):
    """Each channel to amplitude * sin(rate * t + phase) (rate 0: it stands), with the
    events (enable drops, setp of the unlinked pin 16, a steplen) between advances."""
    hal.start()
    for i in range(len(moves)):
        hal.sets(f"j{i}-enable", "1")
    states = []
    t = 0.0
    for n, span in enumerate(spans):
        for i, (amplitude, rate, phase) in enumerate(moves):
            hal.setp(f"stepgen.{i}.position-cmd", repr(amplitude * math.sin(rate * t + phase)))
        for what, at, channel in events:
            if at != n:
                continue
            if what == "disable":
                hal.sets(f"j{channel % len(moves)}-enable", "0")
            elif what == "enable":
                hal.sets(f"j{channel % len(moves)}-enable", "1")
            elif what == "pin16":
                hal.setp("parport.0.pin-16-out", str(channel % 2))
            elif what == "steplen":
                hal.setp(f"stepgen.{channel % len(moves)}.steplen", str(20000 * (1 + channel % 3)))
        hal.advance(span)
        t += span
        states.append(snapshot(hal))
    (port,) = hal.parports
    return states, list(port.regs.writes)


def passed(hal):
    return sum(row.passed for row in hal._c_threads[1])


ns = st.integers(0, 70000)
channel = st.tuples(st.sampled_from([0, 1, 2]), st.tuples(ns, ns, ns, ns),
                    st.tuples(st.booleans(), st.booleans()), st.tuples(st.booleans(), st.booleans()),
                    st.tuples(st.sampled_from([0.0, 0.05, 2.0, 30.0]),
                              st.sampled_from([0.0, 0.3, 4.0, 40.0]), st.floats(0, 6.3)))
event = st.tuples(st.sampled_from(["disable", "enable", "pin16", "steplen"]),
                  st.integers(0, 11), st.integers(0, 7))


@settings(max_examples=40, deadline=None)
@given(st.lists(channel, min_size=1, max_size=4), st.integers(0, 40000),
       st.permutations(["read", "pulses", "write", "reset"]), st.lists(event, max_size=5),
       st.lists(st.sampled_from([0.00002, 0.00101, 0.0037, 0.013]), min_size=4, max_size=12))
def test_passing_quiet_ticks_changes_nothing(chans, reset_time, order, events, spans):
    types = [c[0] for c in chans]
    text = wiring(types, [c[1] for c in chans], [c[2] for c in chans], [c[3] for c in chans],
                  reset_time, order)
    moves = [c[4] for c in chans]
    on = machine(text, True, True)
    reference = drive(machine(text, True, False), moves, events, spans)
    assert drive(on, moves, events, spans) == reference
    assert reference == drive(machine(text, False, False), moves, events, spans)


def standard(passing):
    text = wiring([0, 0, 0, 0], [(2000, 2000, 1000, 1000)] * 4, [(False, False)] * 4,
                  [(True, False)] * 4, 2000, ["read", "pulses", "write", "reset"])
    return machine(text, True, passing)


def test_a_slow_machine_passes_most_of_its_base_ticks():
    # one joint creeping at 4 steps/s, two standing, one at up to 1.9 kHz: most base
    # ticks are quiet, and passing them gives the same
    moves = [(0.05, 1.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (3.0, 2.0, 0.0)]
    on, off = standard(True), standard(False)
    spans = [0.05] * 10
    assert drive(on, moves, [], spans) == drive(off, moves, [], spans)
    ticks = on.threads["base-thread"].ticks
    assert ticks == 25000 and passed(off) == 0
    assert passed(on) > 0.7 * ticks
    # they were passed, not run: the port was written on every tick all the same
    (port,) = on.parports
    # write and reset, each of both registers (pin 14 is on the control register)
    assert port.regs.port.write_count == 4 * ticks


def test_a_change_between_advances_ends_the_quiet():
    # pin 16 (on no signal) set while the machine stands: the next tick writes it
    on = standard(True)
    drive(on, [(0.0, 0.0, 0.0)] * 4, [("pin16", 1, 0)], [0.01, 0.01, 0.01])
    (port,) = on.parports
    control = [(t, v) for t, a, v in port.regs.writes if a == 0x37A]
    assert [t for t, _ in control][-1] == 10_000_000 + 20000  # the first tick after it
    assert passed(on) > 0.9 * on.threads["base-thread"].ticks


@pytest.mark.parametrize("maxaccel", [3000, 100])
def test_a_moving_machine_runs_only_its_steps_ticks(maxaccel):
    # one channel at up to 6.4 kHz (2,500 steps in 25,000 base ticks), its stepgen
    # following at once (maxaccel 3000) or ramping its rate all the time (100): only the
    # tick of each step and the one its pulse ends in are run, every other tick (the
    # direction's hold and reversal timers counting down, addval ramping to its target,
    # the accumulator short of the next step) is passed, with the same results
    text = wiring([0], [(2000, 2000, 1000, 1000)], [(False, False)], [(True, False)], 2000,
                  ["read", "pulses", "write", "reset"])
    text = text.replace("setp stepgen.0.maxaccel 3000", f"setp stepgen.0.maxaccel {maxaccel}")
    on, off = machine(text, True, True), machine(text, True, False)
    moves, spans = [(40.0, 2.0, 0.0)], [0.05] * 10
    assert drive(on, moves, [], spans) == drive(off, moves, [], spans)
    ticks, steps = on.threads["base-thread"].ticks, on.pins["stepgen.0.counts"].value
    assert ticks == 25000 and steps > 500  # (one way: the counts are the steps)
    assert ticks - passed(on) <= 2 * steps + 20


class _Channel:
    """One stepgen channel as make-pulses sees it, in C structs of its own."""

    def __init__(self, state: dict, step_type: int, enable: bool):
        self.chan = ffi.new("dk_stepgen[]", 1)
        lib.dk_stepgen_init_type(self.chan, ffi.NULL, step_type)
        for name, value in state.items():
            setattr(self.chan[0], name, value)
        self.cells = {k: ffi.new("_Bool *", v) for k, v in
                      (("enable", enable), ("step", self.chan[0].step), ("dir", self.chan[0].dir))}
        self.pins = ffi.new("dk_stepgen_pins[]", 1)
        for k, cell in self.cells.items():
            setattr(self.pins[0], k, cell)
        self.hal = ffi.new("dk_stepgen_hal *", {"n_channels": 1, "channels": self.chan,
                                                "pins": self.pins, "pulse_pins_checked": 1})

    def tick(self, now):
        assert lib.dk_stepgen_make_pulses_funct(self.hal, now, PERIOD) == 0

    def seen(self):
        return (bytes(ffi.buffer(self.chan, ffi.sizeof("dk_stepgen"))),
                self.cells["step"][0], self.cells["dir"][0])


PERIOD = 20000
ONE = 1 << lib.DK_STEPGEN_PICKOFF
counts = st.integers(-3, 3)
channel_state = st.fixed_dictionaries({
    "accum": st.integers(-4 * ONE, 4 * ONE),
    "addval": st.one_of(st.integers(-ONE // 3, ONE // 3), st.sampled_from([0, 1, -1, ONE - 1])),
    "target_addval": st.one_of(st.integers(-ONE // 3, ONE // 3), st.just(0)),
    "deltalim": st.one_of(st.integers(0, ONE // 50), st.integers(-ONE // 50, -1), st.just(0)),
    # (a running step pulse, reversal wait or held accumulator is busy: mostly not)
    "timer_step": st.sampled_from([0, 0, 0, 1, 2]), "timer_setup": st.sampled_from([0, 0, 0, 2]),
    "hold_dds": st.sampled_from([0, 0, 0, 1]),
    "timer_dir": counts.map(abs), "timer_reverse": counts.map(abs),
    "curr_dir": st.sampled_from([-1, 0, 1]),
    "step_len": st.integers(1, 3), "dir_hold": st.integers(0, 3), "dir_setup": st.integers(0, 3),
})


@settings(max_examples=400, deadline=None)
@given(channel_state, st.sampled_from([0, 1, 2]), st.booleans(), st.integers(1, 60),
       st.sampled_from(["kept", "at addval", "new"]), st.integers(-ONE // 3, ONE // 3))
# (a negative deltalim, which update-freq never sets, moves even an addval at its
# target: those ticks are not the accumulator's steady ones)
@example(dict(accum=0, addval=1000, target_addval=1000, deltalim=-5, timer_step=0, timer_dir=0,
              timer_reverse=0, timer_setup=0, hold_dds=0, curr_dir=1, step_len=1, dir_hold=1,
              dir_setup=1), 0, True, 10, "at addval", 0)
# (a ramp up, its dir-hold timer running from the last step)
@example(dict(accum=ONE // 2, addval=ONE // 100, target_addval=ONE // 20, deltalim=ONE // 1000,
              timer_step=0, timer_dir=2, timer_reverse=3, timer_setup=0, hold_dds=0, curr_dir=1,
              step_len=1, dir_hold=1, dir_setup=1), 0, True, 40, "kept", 0)
def test_a_channels_quiet_ticks_passed_are_its_ticks_run(state, step_type, enable, most,
                                                         retarget, target):
    # any state of a channel (timers running, a ramp either way, a negative deltalim, a
    # held accumulator, the rawcount behind): the ticks its quiet hook says are quiet,
    # passed at once and then run one by one, leave it byte for byte as running them all
    run, passed = _Channel(state, step_type, enable), _Channel(state, step_type, enable)
    for c in (run, passed):
        c.tick(0)  # (a first tick: the pins and the rawcount as make-pulses leaves them)
        # then, as update-freq between two base ticks, a target: the rate it has or another
        if retarget != "kept":
            c.chan[0].target_addval = c.chan[0].addval if retarget == "at addval" else target
    q = lib.dk_stepgen_make_pulses_quiet(passed.hal, PERIOD, PERIOD, most)
    assert q <= most
    n = max(q, 0)
    if n:
        lib.dk_stepgen_make_pulses_pass(passed.hal, PERIOD, PERIOD, n)
    for k in range(n, most):
        passed.tick((k + 1) * PERIOD)
    for k in range(most):
        run.tick((k + 1) * PERIOD)
    assert passed.seen() == run.seen()
