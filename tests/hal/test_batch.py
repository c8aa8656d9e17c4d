"""Batched base threads (Hal.advance runs the base periods between two servo ticks of a
thread of C functions in one dk_hal_run call) give exactly what running every tick on
its own gives."""
import math

import pytest

from deltakins.hal import Halcmd, core
from support.ticks import count_batches

# hal/parport.hal's wiring without the motion module: the test drives the commands
WIRING = """
loadrt threads name1=base-thread period1=20000 name2=servo-thread period2=1000000
loadrt hal_parport cfg="0x378 out"
loadrt stepgen step_type=0,0,0,0
setp parport.0.reset-time 2000
{base}
addf stepgen.capture-position servo-thread
addf stepgen.update-freq servo-thread
net j0-step stepgen.0.step => parport.0.pin-03-out
net j0-dir  stepgen.0.dir  => parport.0.pin-02-out
net j1-step stepgen.1.step => parport.0.pin-05-out
net j1-dir  stepgen.1.dir  => parport.0.pin-04-out
net j2-step stepgen.2.step => parport.0.pin-07-out
net j2-dir  stepgen.2.dir  => parport.0.pin-06-out
net j3-step stepgen.3.step => parport.0.pin-09-out
net j3-dir  stepgen.3.dir  => parport.0.pin-08-out
setp parport.0.pin-03-out-reset 1
setp parport.0.pin-05-out-reset 1
setp parport.0.pin-07-out-reset 1
setp parport.0.pin-09-out-reset 1
setp parport.0.pin-04-out-invert 1
setp parport.0.pin-16-out 1
net enable stepgen.0.enable stepgen.1.enable stepgen.2.enable stepgen.3.enable parport.0.pin-01-out
{extra}
"""
STEPGEN = "".join(f"setp stepgen.{i}.position-scale 80\nsetp stepgen.{i}.maxaccel 3000\n"
                  f"setp stepgen.{i}.steplen 2000\nsetp stepgen.{i}.stepspace 0\n"
                  f"setp stepgen.{i}.dirsetup 1000\nsetp stepgen.{i}.dirhold 1000\n"
                  for i in range(4))
STANDARD = ("addf parport.0.read base-thread\naddf stepgen.make-pulses base-thread\n"
            "addf parport.0.write base-thread\naddf parport.0.reset base-thread")


def machine(batch, base=STANDARD, extra="", setup=None):
    cmd = Halcmd(out=lambda s: None)
    cmd.hal.batch = batch
    if setup is not None:  # components of the test's own, before the wiring
        setup(cmd.hal)
    cmd.run_text(WIRING.format(base=base, extra=extra) + STEPGEN)
    return cmd.hal


def drive(hal):
    """Commands that speed up, reverse and stop; advances of odd lengths, so that
    batches start and end at every phase of the servo period; the enable drops once."""
    hal.sets("enable", "1")
    hal.start()
    snapshots = []
    for n in range(120):
        t = n * 0.0037
        for i in range(4):
            hal.setp(f"stepgen.{i}.position-cmd", str(20 * (i + 1) * math.sin(7 * t + i)))
        if n == 60:
            hal.sets("enable", "0")
        if n == 63:
            hal.sets("enable", "1")
        hal.advance(0.0037 if n % 3 else 0.00101)
        snapshots.append(state(hal))
    return snapshots


def state(hal):
    (port,) = hal.parports
    return ({name: p.value for name, p in hal.pins.items()},
            {name: q.value for name, q in hal.params.items()},
            {name: s.value for name, s in hal.signals.items()},
            {name: t.ticks for name, t in hal.threads.items()},
            hal.time_ns, port.regs.data, port.regs.control, port.regs.write_count,
            port.last_write_ns, len(port.regs.writes))


def run_both(monkeypatch, **wiring):
    batches = []
    count_batches(monkeypatch, batches)
    on, off = machine(True, **wiring), machine(False, **wiring)
    on_states = drive(on)
    used = len(batches)
    assert drive(off) == on_states
    assert len(batches) == used  # batch = False never batches
    (port_on,), (port_off,) = on.parports, off.parports
    assert port_on.regs.writes == port_off.regs.writes
    return on, used, on_states


def test_batched_base_thread_matches_tick_by_tick(monkeypatch):
    hal, used, _ = run_both(monkeypatch)
    assert used > 100  # the standard base thread was batched
    counts = [hal.getp(f"stepgen.{i}.counts") for i in range(4)]
    assert all(c != 0 for c in counts)  # it did move, both ways
    (port,) = hal.parports
    assert len(port.regs.writes) > 1000 and port.regs.write_count > len(port.regs.writes)


def python_and(hal):
    """An and gate in Python (LinuxCNC's and2 is C here): a thread with it in runs
    tick by tick."""
    c = core.Component(hal, "pyand")
    for name in ("in0", "in1"):
        c.newpin(name, core.BIT, core.IN)
    c.newpin("out", core.BIT, core.OUT)
    c.export("", lambda period: setattr(c.pins["out"], "value", c.pins["in0"].value and c.pins["in1"].value))
    c.ready()


@pytest.mark.parametrize("gate", ["pyand", "and2.0"])
def test_a_python_function_in_the_thread_runs_it_tick_by_tick(monkeypatch, gate):
    """A gate between the step and pin 14, in Python (tick by tick) or in C (and2:
    batched): the same states either way."""
    base = ("loadrt and2 count=1\n" if gate == "and2.0" else "") + STANDARD.replace(
        "addf parport.0.write", f"addf {gate} base-thread\naddf parport.0.write")
    extra = (f"net j0-step => {gate}.in0\nnet enable => {gate}.in1\n"
             f"net gated {gate}.out => parport.0.pin-14-out\n")
    hal, used, states = run_both(monkeypatch, base=base, extra=extra,
                                 setup=python_and if gate == "pyand" else None)
    assert (used == 0) == (gate == "pyand")
    assert hal.threads["base-thread"].batchable() == (gate == "and2.0")
    # the gate followed the steps tick by tick: pin 14 (inverted by the hardware) moved
    (port,) = hal.parports
    assert len({v & 0b10 for t, a, v in port.regs.writes if a == 0x37A}) == 2


def test_a_function_reading_its_own_output_in_a_batch(monkeypatch):
    # channel 1 enabled by channel 0's step: per tick make-pulses sees last tick's step,
    # and so it does in a batch (the C runs the ticks one after the other)
    extra = "unlinkp stepgen.1.enable\nnet j0-step => stepgen.1.enable\n"
    hal, used, states = run_both(monkeypatch, extra=extra)
    assert used > 100
    # channel 0 stepped, and channel 1 saw its enable only at steps (never at a servo
    # tick, so update-freq never gave it a speed)
    assert any(pins["stepgen.0.counts"] != 0 for pins, *_ in states)
    assert all(pins["stepgen.1.counts"] == 0 for pins, *_ in states)


def test_a_reader_before_its_writer_in_a_batch(monkeypatch):
    # write sees the previous period's step/dir, batched or not
    base = ("addf parport.0.write base-thread\naddf parport.0.reset base-thread\n"
            "addf stepgen.make-pulses base-thread\naddf parport.0.read base-thread")
    hal, used, _ = run_both(monkeypatch, base=base)
    assert used > 100


def probes(batch, capacity=100_000, emptied=None,
           threads=(("base-thread", 20000), ("servo-thread", 1000000))):
    """A base and a servo thread (or ``threads``: (name, period)), each with a C probe
    noting (time, thread) in one log; with ``emptied`` (a list), a full log is emptied
    into it by the probes' retry."""
    from deltakins._hal import ffi
    hal = core.Hal()
    hal.batch = batch
    log = ffi.new("dk_hal_probe_log *")
    entries = ffi.new("int64_t[]", 2 * capacity)
    log.entries, log.capacity = entries, capacity
    comp = core.Component(hal, "probe")
    keep = [log, entries]
    for tag, (name, period) in enumerate(threads):
        probe = ffi.new("dk_hal_probe *", {"log": log, "tag": tag})
        keep.append(probe)
        retry = None
        if emptied is not None:
            def retry(status):
                emptied.extend(ffi.unpack(entries, 2 * log.len))
                log.len = 0
                return True
        comp.export_c(f"p{tag}", "dk_hal_probe_funct", probe, retry=retry)
        hal.newthread(name, period)
        hal.addf(f"probe.p{tag}", name)
    comp.keep = keep
    hal.start()
    return hal, log, entries


def order_log(batch, seconds):
    from deltakins._hal import ffi
    hal, log, entries = probes(batch)
    hal.advance(seconds)
    hal.advance(seconds)
    flat = ffi.unpack(entries, 2 * log.len)
    ticks = {name: t.ticks for name, t in hal.threads.items()}
    return list(zip(flat[::2], flat[1::2])), ticks, hal.time_ns


@pytest.mark.parametrize("seconds", [0.00002, 0.000999, 0.001, 0.00102, 0.0105])
def test_thread_order_at_shared_instants(seconds, monkeypatch):
    """All threads in C (dk_hal_run_threads) tick in the order of the tick-by-tick loop:
    time order, the faster thread first at a shared instant."""
    batches = []
    count_batches(monkeypatch, batches)
    log, ticks, end = order_log(True, seconds)
    assert batches  # the threads ran together in C
    assert (log, ticks, end) == order_log(False, seconds)
    assert [t for t, _ in log] == sorted(t for t, _ in log)
    servo = [t for t, tag in log if tag == 1]
    assert len(servo) == ticks["servo-thread"] == int(2 * seconds * 1000 + 1e-9)
    for t in servo:  # the base tick of the same instant came first
        k = log.index((t, 1))
        assert log[k - 1] == (t, 0)


@pytest.mark.parametrize("periods", [(20000, 30000, 70000), (30000, 20000, 50000),
                                     (1000, 1300, 9100), (20000, 20000, 40000)])
def test_thread_order_with_periods_that_share_few_instants(periods, monkeypatch):
    """dk_hal_run_threads runs a thread's ticks in one loop until another thread is
    due: with periods that are not multiples of each other (and equal ones), the
    order is still the tick-by-tick loop's, tie by tie."""
    from deltakins._hal import ffi

    def run(batch):
        threads = [(f"t{k}", p) for k, p in enumerate(periods)]
        hal, log, entries = probes(batch, threads=threads)
        for span in (0.000123, 0.00107, 0.0000001, 0.0021):
            hal.advance(span)
        flat = ffi.unpack(entries, 2 * log.len)
        return list(zip(flat[::2], flat[1::2])), {n: t.ticks for n, t in hal.threads.items()}

    batches = []
    count_batches(monkeypatch, batches)
    batched = run(True)
    assert batches
    assert batched == run(False)
    times = [t for t, _ in batched[0]]
    assert times == sorted(times) and len(set(tag for _, tag in batched[0])) == 3


def test_a_failing_c_function_stops_the_threads_at_its_tick():
    # a log with room for 7 notes: the 8th call fails, at the base thread's 8th tick
    hal, log, _ = probes(True, capacity=7)
    with pytest.raises(core.HalError, match="probe.p0: failed with status"):
        hal.advance(0.001)
    assert hal.time_ns == 8 * 20000 and hal.threads["base-thread"].ticks == 7


def test_a_retried_failure_goes_on_from_the_same_call():
    # the servo probe's retry empties the full log: nothing is lost or repeated
    from deltakins._hal import ffi
    seen = []
    hal, log, entries = probes(True, capacity=64, emptied=seen)
    reference, _, _ = order_log(False, 0.0105)
    hal.advance(0.0105)
    hal.advance(0.0105)
    assert len(seen) > 10 * 2 * 64  # it was full many times
    flat = seen + ffi.unpack(entries, 2 * log.len)
    assert list(zip(flat[::2], flat[1::2])) == reference


def test_parameters_changed_between_batches_are_followed(monkeypatch):
    """The parameters are the C's own fields: what setp puts there between advances,
    and what update-freq rounds or clamps, is followed batched or not."""
    def run(batch):
        hal = machine(batch)
        hal.sets("enable", "1")
        hal.start()
        snapshots = []
        for n in range(40):
            for i in range(4):
                hal.setp(f"stepgen.{i}.position-cmd", str(15 * (i + 1) * math.sin(0.3 * n + i)))
            if n == 10:
                hal.setp("stepgen.1.steplen", "3001")        # rounded up by update-freq
                hal.setp("stepgen.2.maxvel", "-0.0")         # clamped to 0.0, sign and all
                hal.setp("parport.0.pin-02-out-invert", "1")
            if n == 20:
                hal.setp("stepgen.0.position-scale", "0")    # replaced by 1 (capture, update)
                hal.setp("stepgen.3.maxaccel", "1e9")        # clamped to the ceiling
                hal.setp("parport.0.pin-05-out-reset", "0")
                hal.setp("parport.0.reset-time", "30000")
            if n == 30:
                hal.setp("stepgen.0.position-scale", "80")
                hal.setp("stepgen.1.steplen", "3001")        # the same value again
            hal.advance(0.0023)
            snapshots.append(repr(state(hal)))
        return snapshots, hal.parports[0].regs.writes

    batches = []
    count_batches(monkeypatch, batches)
    on = run(True)
    assert len(batches) >= 40  # every advance batched
    assert on == run(False)


def test_run_threads_checks_its_arguments():
    from deltakins._hal import ffi, lib
    bad = -lib.DK_BAD_ARGUMENT
    threads = ffi.new("dk_hal_thread[2]")
    failed = ffi.new("ptrdiff_t[2]")
    for row, period in zip(threads, (20000, 1000000)):
        row.period_ns, row.next_ns = period, period
    assert lib.dk_hal_run_threads(threads, 2, 0, -1, -1, failed, failed + 1) == lib.DK_OK
    assert lib.dk_hal_run_threads(ffi.NULL, 2, 0, -1, -1, failed, failed + 1) == bad
    assert lib.dk_hal_run_threads(threads, 0, 0, -1, -1, failed, failed + 1) == bad
    assert lib.dk_hal_run_threads(threads, 2, 0, -1, -1, ffi.NULL, failed) == bad
    assert lib.dk_hal_run_threads(threads, 2, 0, 2, 0, failed, failed + 1) == bad   # no thread 2
    assert lib.dk_hal_run_threads(threads, 2, 0, 0, 0, failed, failed + 1) == bad   # no call 0
    threads[1].n_calls = 1  # a call without its array
    assert lib.dk_hal_run_threads(threads, 2, 0, -1, -1, failed, failed + 1) == bad
    threads[1].n_calls, threads[0].period_ns = 0, 0
    assert lib.dk_hal_run_threads(threads, 2, 0, -1, -1, failed, failed + 1) == bad
    # empty threads tick (nothing to call) up to the end, in order
    threads[0].period_ns = 20000
    assert lib.dk_hal_run_threads(threads, 2, 2_000_000, -1, -1, failed, failed + 1) == lib.DK_OK
    assert (threads[0].ticks, threads[1].ticks) == (100, 2)
    assert threads[0].next_ns == 2_020_000 and threads[1].next_ns == 3_000_000


@pytest.mark.parametrize("batch", [True, False])
def test_functions_added_and_taken_between_advances_run_from_the_next(batch):
    """The threads' plan is kept between advances (Hal.layout): a function added to a
    thread, a function taken from it, a thread made, all run (or stop) from the next
    advance on, in C and tick by tick alike."""
    from deltakins.hal import Hal

    hal = Hal()
    hal.batch = batch
    cmd = Halcmd(hal)
    cmd.run_text("loadrt threads name1=slow period1=1000000\nloadrt not count=2\n"
                 "addf not.0 slow\nsetp not.0.in 0\nsetp not.1.in 0\n")
    hal.start()
    hal.advance(0.0101)
    assert hal.pins["not.0.out"].value is True and hal.pins["not.1.out"].value is False
    cmd.run_text("addf not.1 slow\n")
    hal.advance(0.001)
    assert hal.pins["not.1.out"].value is True  # added: it ran
    cmd.run_text("delf not.0 slow\nsetp not.0.in 1\n")
    hal.advance(0.001)
    assert hal.pins["not.0.out"].value is True  # taken: it no longer runs
    cmd.run_text("loadrt threads name1=fast period1=100000\naddf not.0 fast\n")
    hal.advance(0.001)
    assert hal.pins["not.0.out"].value is False  # in the new thread: it runs again
    assert hal.threads["fast"].ticks == 10 and hal.threads["slow"].ticks == 13
