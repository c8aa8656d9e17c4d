"""Motion's I/O as LinuxCNC 2.9's: the pins (names, types, directions against halrun),
motmod's arguments, LinuxCNC's io, the events at their sample times (outputs, the
spindle, the coolant), M66 waits in every mode on inputs a part sensor raises and
lowers at set times (durations, the shift of what comes after, #5399, timeouts), the
shipped HAL files' end effector, and what motion does with hostile events, inputs
and arguments."""
import math
import re
import time

import numpy as np
import pytest
from support import ROOT
from support.halrun import halrun, table
from support.motion import T, ev, machine, move, run_out, sensor, still

from deltakins.config import Ini
from deltakins.hal import Hal, Halcmd, HalError, HalFileError
from deltakins.hal.motion import Motion, motmod_args, parse_args
from deltakins.planner.path import Source
from deltakins.run import wire

PERIOD = 1_000_000
SIM = ROOT / "configs" / "sim.ini"
PARPORT = ROOT / "configs" / "parport.ini"
SRC = Source("p.ngc", 12)


# -- pins, names, types, directions: LinuxCNC's -------------------------------------------

def our_table(text):
    out = []
    h = Hal()
    Halcmd(h, out=out.append, modules={"motmod": lambda hal: Motion(hal, iter(()))}).run_text(text)
    return table("\n".join(out)), h


FAMILIES = ("motion.digital-", "motion.analog-", "motion.misc-error-", "spindle.")


@pytest.mark.linuxcnc("halrun")
@pytest.mark.parametrize("args, inputs", [
    ("num_joints=4", 4),
    ("num_joints=3 num_dio=8 num_aio=2 num_spindles=2 num_misc_error=3", 8),
    ("num_joints=4 num_dio=0 num_aio=0 num_spindles=0", 4),
    ("num_joints=4 num_dio=64 num_aio=64", 64)])
def test_motmods_pins_are_linuxcncs(tmp_path, args, inputs):
    """Every pin motion makes has LinuxCNC's name, type and direction, and LinuxCNC's
    digital, analog, misc-error and spindle pins are all there, with their values (the
    brake off as motmod is loaded: on from the first tick, once the machine is on)."""
    path = tmp_path / "motmod.hal"
    path.write_text(f"loadrt trivkins\nloadrt homemod\nloadrt tpmod\nloadrt motmod {args}\n"
                    "show pin\n")
    proc = halrun(path)
    theirs = table(proc.stdout)
    assert len(theirs) > 100, proc.stdout + proc.stderr
    ours, _ = our_table(f"loadrt motmod {args}\nshow pin\n")
    for name, (kind, direction, _) in ours.items():
        assert name in theirs and theirs[name][:2] == (kind, direction), name
    family = lambda t: {n: v for n, v in t.items() if n.startswith(FAMILIES)}  # noqa: E731
    assert set(family(ours)) == set(family(theirs))
    assert family(ours) == family(theirs)
    assert len([n for n in ours if n.startswith("motion.digital-in-")]) == inputs


@pytest.mark.linuxcnc("halrun")
def test_motmods_threads_and_refusals_are_linuxcncs(tmp_path):
    """servo_period_nsec= and base_period_nsec= make LinuxCNC's threads; the arguments
    LinuxCNC refuses are refused (the module not loaded), with its words."""
    path = tmp_path / "threads.hal"
    path.write_text("loadrt trivkins\nloadrt homemod\nloadrt tpmod\n"
                    "loadrt motmod servo_period_nsec=500000 base_period_nsec=50000\nshow thread\n")
    proc = halrun(path)
    periods = sorted(int(line.split()[0]) for line in proc.stdout.splitlines()
                     if line.strip().endswith(("servo-thread (        0,        0 )",
                                               "base-thread (        0,        0 )")))
    assert periods == [50000, 500000], proc.stdout
    _, h = our_table("loadrt motmod servo_period_nsec=500000 base_period_nsec=50000\n")
    assert {n: t.period for n, t in h.threads.items()} == {"servo-thread": 500000, "base-thread": 50000}
    # no period at all: LinuxCNC's motmod still makes servo-thread, at 1 ms
    path.write_text("loadrt trivkins\nloadrt homemod\nloadrt tpmod\nloadrt motmod\nshow thread\n")
    proc = halrun(path)
    made = [line.split()[0] for line in proc.stdout.splitlines() if "-thread (" in line]
    assert made == ["1000000"], proc.stdout
    _, h = our_table("loadrt motmod\n")
    assert {n: t.period for n, t in h.threads.items()} == {"servo-thread": 1000000}
    for bad, words in (("num_dio=65", "num_dio is 65, must be between 1 and 64"),
                       ("num_dio=-1", "num_dio is -1, must be between 1 and 64"),
                       ("num_aio=65", "num_aio is 65, must be between 1 and 64"),
                       ("num_joints=17", "num_joints is 17, must be between 1 and 16"),
                       ("num_joints=0", "num_joints is 0, must be between 1 and 16"),
                       ("num_spindles=9", "num_spindles is 9, must be between 0 and 8"),
                       ("num_dio=abc", "`abc' invalid for parameter `num_dio=abc'"),
                       ("bogus=1", "Unknown parameter `bogus=1'")):
        path.write_text(f"loadrt trivkins\nloadrt homemod\nloadrt tpmod\nloadrt motmod {bad}\n")
        proc = halrun(path)
        assert proc.returncode != 0 and words in proc.stdout + proc.stderr, bad
        hal = Hal()
        with pytest.raises(HalFileError, match="^<halcmd>:1: motmod: .*" + re.escape(words)):
            Halcmd(hal, out=lambda s: None, modules={"motmod": lambda h: Motion(h, iter(()))}
                   ).run_text(f"loadrt motmod {bad}\n")
        assert "motmod" not in hal.components and not hal.pins  # not loaded at all


def test_motmod_arguments_are_c_integers_with_linuxcncs_defaults():
    assert parse_args({}).num_dio == parse_args({"num_dio": "0"}).num_dio == 4
    assert parse_args({"num_dio": "0x10", "num_aio": "010"}).num_dio == 16
    assert parse_args({"num_aio": "010"}).num_aio == 8  # octal, as strtol reads it
    assert parse_args({"num_spindles": "0"}).num_spindles == 0  # none (halrun: no spindle pins)
    assert parse_args({"traj_period_nsec": "100000", "base_thread_fp": "1", "key": "111"}) == parse_args({})
    for bad in ({"num_dio": "99999999999999999999"}, {"num_dio": "1e3"}, {"num_dio": ""},
                {"unlock_joints_mask": "0x38"}, {"num_extrajoints": "2"},
                {"servo_period_nsec": "0"}, {"base_period_nsec": "-5"}):
        with pytest.raises(HalError, match="^motmod: "):
            parse_args(bad)
    with pytest.raises(HalFileError, match="base_period_nsec=2000000 is longer"):
        our_table("loadrt motmod base_period_nsec=2000000\n")
    hal, m = machine([move(0.0, 5), still([ev(0.005, "spindle", True, 1, 100.0)]), move(0.005, 5)],
                     args="num_spindles=0")
    run_out(hal, m)
    assert not [n for n in hal.pins if n.startswith("spindle.")]
    assert m.aborted.endswith("motion has no spindle (num_spindles=0): no spindle.0.* pins: not applied")

    class FakeIni:
        def __init__(self, value):
            self.value = value

        def get(self, section, key):
            return self.value
    assert motmod_args(FakeIni("motmod num_dio=12 num_aio=3")).num_aio == 3
    assert motmod_args(FakeIni(None)).num_dio == 4
    with pytest.raises(HalError, match="not NAME=VALUE"):
        motmod_args(FakeIni("motmod num_dio"))


# -- LinuxCNC's io -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def linuxcnc_io_pins():
    """iocontrol's pins as LinuxCNC's io makes them (it needs LinuxCNC's NML server:
    both run in a session of their own namespaces)."""
    from support import lcnc_session, linuxcnc
    linuxcnc.require("session")
    import os
    import subprocess
    import tempfile
    folder = tempfile.mkdtemp(prefix="deltakins-io-", dir="/tmp")
    os.chmod(folder, 0o777)
    with open(os.path.join(folder, "io.ini"), "w") as f:
        f.write("[EMC]\nDEBUG = 0\n[EMCIO]\nEMCIO = io\nCYCLE_TIME = 0.1\nTOOL_TABLE = io.tbl\n")
    open(os.path.join(folder, "io.tbl"), "w").close()
    with open(os.path.join(folder, "io.hal"), "w") as f:
        f.write(f"loadusr linuxcncsvr -ini {folder}/io.ini\nloadusr -w sleep 1\n"
                f"loadusr -Wn iocontrol io -ini {folder}/io.ini\nshow pin\n")
    script = (f"export RTAPI_UID=65534 RTAPI_FIFO_PATH={folder}/fifo PATH=/usr/bin:$PATH\n"
              f"ip link set lo up 2>/dev/null\ncd {folder}\nhalrun -f io.hal\n")
    proc = subprocess.run(["flock", lcnc_session.LOCK, "unshare", "--ipc", "--pid", "--fork",
                           "--net", "--mount", "--mount-proc", "bash", "-c", script],
                          capture_output=True, text=True, timeout=120)
    pins = table(proc.stdout)
    assert len(pins) == 16, proc.stdout + proc.stderr
    return pins


def test_io_has_linuxcncs_pins(linuxcnc_io_pins):
    ours, h = our_table("loadusr -Wn iocontrol io -ini x.ini\nshow pin\n")
    assert {n: v[:2] for n, v in ours.items()} == {n: v[:2] for n, v in linuxcnc_io_pins.items()}
    # the values of a machine that is on: out of E-stop, lube on
    on = {n for n in ours if ours[n][2] != linuxcnc_io_pins[n][2]}
    assert on == {"iocontrol.0.user-enable-out", "iocontrol.0.lube"}


def test_loading_io_is_checked():
    for text, words in (("loadusr io\nloadusr io\n", "loaded already"),
                        ("loadusr -w io\n", "would never end"),
                        ("loadusr -Wn io io\n", "makes the component 'iocontrol'"),
                        ("loadusr io -tooltable x\n", "unknown argument '-tooltable'")):
        hal = Hal()
        with pytest.raises(HalFileError, match=words):
            Halcmd(hal, out=lambda s: None).run_text(text)
        assert sum(n.startswith("iocontrol.") for n in hal.pins) in (0, 16)


def test_a_linuxcnc_core_sim_hal_runs_here():
    """LinuxCNC's core_sim.hal wiring (io loaded first, as its launcher does): motmod
    with its thread arguments, the estop and tool loops."""
    text = """loadusr -Wn iocontrol io -ini sim.ini
loadrt motmod base_period_nsec=0 servo_period_nsec=1000000 num_joints=3
addf motion-controller servo-thread
net Xpos joint.0.motor-pos-cmd => joint.0.motor-pos-fb
net estop-loop iocontrol.0.user-enable-out iocontrol.0.emc-enable-in
net tool-prep-loop iocontrol.0.tool-prepare iocontrol.0.tool-prepared
net tool-change-loop iocontrol.0.tool-change iocontrol.0.tool-changed
"""
    hal = Hal()
    made = {}
    Halcmd(hal, out=lambda s: None, modules={"motmod": lambda h: made.setdefault(
        "m", Motion(h, iter([move(0.0, 20)])))}).run_text(text)
    m = made["m"]
    assert m.joints == 3 and list(hal.threads) == ["servo-thread"]
    hal.start()
    run_out(hal, m)
    assert m.aborted is None and len(m.trace()[0]) == 20


# -- events at their sample times ------------------------------------------------------------

def test_events_take_effect_at_the_first_sample_at_or_after_their_time():
    """Synchronised outputs inside a block: each switches as the sample at or after its
    time is commanded, and is recorded with that sample's time."""
    events = [ev(0.0025, "output", 0, True, "motion"), ev(0.005, "output", 1, True, "motion"),
              ev(0.005, "analog", 2, -3.25, "motion"), ev(0.0071, "output", 0, False, "aux")]
    hal, m = machine([move(0.0, 10, events=events)])
    seen = []
    for _ in range(10):
        hal.advance(T)
        seen.append((round(m.time, 6), hal.pins["motion.digital-out-00"].value,
                     hal.pins["motion.digital-out-01"].value, hal.pins["motion.analog-out-02"].value))
    assert seen[1] == (0.002, False, False, 0.0) and seen[2] == (0.003, True, False, 0.0)
    assert seen[4] == (0.005, True, True, -3.25) and seen[6] == (0.007, True, True, -3.25)
    assert seen[7] == (0.008, False, True, -3.25)
    assert [(round(e.time, 6), e.kind) for e in m.events] == [
        (0.003, "output"), (0.005, "output"), (0.005, "analog"), (0.008, "output")]
    assert [(s.pin, s.value) for s in m.switches] == [
        ("motion.digital-out-00", True), ("motion.digital-out-01", True),
        ("motion.analog-out-02", -3.25), ("motion.digital-out-00", False)]


def test_the_spindle_pins_are_linuxcncs():
    """M3 S1000, S1500 while on, M4 S600, M5, S2000 while off, as LinuxCNC 2.9's motion
    sets spindle.0.* (seen in its own session: test_linuxcnc_io_timeline)."""
    hal, m = machine([move(0.0, 2), still([ev(0.002, "spindle-speed", 1000.0),
                                           ev(0.002, "spindle", True, 1, 1000.0)]),
                      move(0.002, 2), still([ev(0.004, "spindle-speed", 1500.0)]),
                      move(0.004, 2), still([ev(0.006, "spindle-speed", 600.0),
                                             ev(0.006, "spindle", True, -1, 600.0)]),
                      move(0.006, 2), still([ev(0.008, "spindle", False, 0, 600.0)]),
                      move(0.008, 2), still([ev(0.010, "spindle-speed", 2000.0)]), move(0.010, 2)])
    names = ("on", "forward", "reverse", "brake", "speed-out", "speed-out-abs", "speed-out-rps",
             "speed-out-rps-abs", "speed-cmd-rps")
    pins = lambda: tuple(hal.pins[f"spindle.0.{n}"].value for n in names)  # noqa: E731
    assert pins() == (False, False, False, True, 0, 0, 0, 0, 0)  # the machine on: the brake on
    states = []
    for _ in range(12):
        hal.advance(T)
        states.append(pins())
    assert states[2] == (True, True, False, False, 1000.0, 1000.0, 1000 / 60, 1000 / 60, 1000 / 60)
    assert states[4] == (True, True, False, False, 1500.0, 1500.0, 25.0, 25.0, 25.0)
    assert states[6] == (True, False, True, False, -600.0, 600.0, -10.0, 10.0, -10.0)
    assert states[8] == (False, False, False, True, 0, 0, 0, 0, 0)
    assert states[10] == (False, False, False, False, 0, 0, 0, 0, 0)  # S releases the brake
    assert [(s.pin, s.value, round(s.time, 6)) for s in m.switches] == [
        ("spindle.0.on", True, 0.003), ("spindle.0.reverse", True, 0.007),
        ("spindle.0.on", False, 0.009)]


def test_coolant_needs_linuxcncs_io():
    blocks = lambda: [move(0.0, 2), still([ev(0.002, "coolant", "mist", True, line=30)]),  # noqa: E731
                      move(0.002, 2), still([ev(0.004, "coolant", "flood", True),
                                             ev(0.004, "coolant", "mist", False)]), move(0.004, 2)]
    io = "loadusr io\nnet estop iocontrol.0.user-enable-out => iocontrol.0.emc-enable-in"
    hal, m = machine(blocks(), extra=io)
    states = []
    for _ in range(6):
        hal.advance(T)
        states.append((hal.pins["iocontrol.0.coolant-mist"].value,
                       hal.pins["iocontrol.0.coolant-flood"].value))
    assert states == [(False, False)] * 2 + [(True, False)] * 2 + [(False, True)] * 2
    assert [s.pin for s in m.switches] == ["iocontrol.0.coolant-mist", "iocontrol.0.coolant-flood",
                                           "iocontrol.0.coolant-mist"]
    hal, m = machine(blocks())  # no io: LinuxCNC would not run; here the M7 aborts
    run_out(hal, m)
    assert m.aborted.startswith("p.ngc:30: the coolant event at t = 0.003 s: no "
                                "iocontrol.0.coolant-mist to switch")
    assert hal.faults() == [m.aborted] and len(m.trace()[0]) == 2


def test_the_e_stop_input_aborts_the_program():
    """iocontrol.0.emc-enable-in FALSE: LinuxCNC's machine goes off, the program aborts
    and the amplifiers are disabled; unwired it is FALSE from the start."""
    hal, m = machine([move(0.0, 50)], extra="loadusr io")
    hal.advance(T)
    assert m.done and m.aborted.startswith("E-stop: iocontrol.0.emc-enable-in is FALSE at t = 0.000 s")
    assert not hal.pins["joint.0.amp-enable-out"].value
    hal, m = machine([move(0.0, 50)], extra="loadusr io\n"
                     "net estop iocontrol.0.user-enable-out => iocontrol.0.emc-enable-in")
    hal.advance(0.01)
    assert not m.done and hal.pins["joint.0.amp-enable-out"].value
    hal.unlink("iocontrol.0.emc-enable-in")  # the E-stop button opens the loop
    hal.setp("iocontrol.0.emc-enable-in", "0")
    hal.advance(0.005)
    assert m.aborted.startswith("E-stop: iocontrol.0.emc-enable-in is FALSE at t = 0.010 s")
    assert len(m.trace()[0]) == 10 and hal.faults() == []


def test_misc_errors_and_spindle_amp_faults_abort():
    for pin, args in (("motion.misc-error-01", "num_misc_error=2"), ("spindle.1.amp-fault-in",
                                                                    "num_spindles=2")):
        hal, m = machine([move(0.0, 50)], args=args)
        hal.advance(0.005)
        hal.setp(pin, "1")
        hal.advance(0.005)
        assert m.aborted == f"{pin} is TRUE at t = 0.005 s: the machine goes off"
        assert len(m.trace()[0]) == 5


# -- waits ---------------------------------------------------------------------------------

def wait_program(*waits, after=20):
    """Still at x = 0 from t = 0.01 s: each wait (index, analog, mode, timeout) then an
    M64/M65 P1 toggle marking when it ended, a move of ``after`` samples at the end."""
    blocks, t = [move(0.0, 10, speed=0.0)], 0.01
    for k, (index, analog, mode, timeout) in enumerate(waits):
        blocks.append(still([ev(t, "wait", index, analog, mode, timeout, line=20 + 2 * k),
                             ev(t, "output", 1, k % 2 == 0, "aux", line=21 + 2 * k)]))
    blocks.append(move(t, after, events=[ev(t + 0.005, "output", 2, True, "motion")]))
    return blocks


def toggles(m):
    return [round(s.time, 6) for s in m.switches if s.pin == "motion.digital-out-01"]


@pytest.mark.parametrize("mode, result, ends", [
    (0, 0.0, 0.011),   # L0: at once, the input as it is (low)
    (1, 1.0, 0.101),   # rise: the part comes at 0.1 s (seen by motion the next period)
    (2, 0.0, 0.201),   # fall: it goes at 0.2 s
    (3, 1.0, 0.101),   # high
    (4, 0.0, 0.011)])  # low: it is low already
def test_a_wait_in_every_mode(mode, result, ends):
    """Motion holds at a stop until the input's condition (the part sensor after
    motion in the thread: motion sees its change a period later), then goes on with
    every later sample and event shifted by the wait."""
    hal, m = machine(wait_program((0, False, mode, 5.0)), extra=sensor(0.1, hold=0.1))
    t, cmd, fb, point, line = run_out(hal, m)
    held = round((ends - 0.011) / T)
    assert m.waits == 1 and m.wait_result == result and toggles(m) == [ends]
    assert m.wait_time == pytest.approx(held * T, abs=1e-12) == m.waited
    assert len(t) == 10 + held + 20  # a row per servo period, the wait's too
    np.testing.assert_allclose(np.diff(t), T, atol=1e-12)
    waiting = slice(10, 10 + held)
    assert (point[waiting, 0] == 0.0).all() and (line[waiting] == 3).all()
    assert point[10 + held, 0] == pytest.approx(0.01 * 0.001 * 1000)  # the move's first sample
    synced = next(s for s in m.switches if s.pin == "motion.digital-out-02")
    assert synced.time == pytest.approx(0.015 + held * T)  # planned 0.015, shifted
    (record,) = m.wait_log
    assert (record.start, record.result, record.timed_out) == (pytest.approx(0.011), result, False)


def test_rise_and_fall_wait_for_an_edge_the_input_already_past():
    """LinuxCNC's rise waits for the input to be low first: with the part there already
    it waits for the next part (seen in LinuxCNC's own session); likewise a fall."""
    waits = [(0, False, 3, 5.0), (0, False, 1, 5.0), (0, False, 4, 5.0), (0, False, 2, 5.0)]
    hal, m = machine(wait_program(*waits), extra=sensor(0.1, interval=0.2, hold=0.1))
    run_out(hal, m)
    assert [w.result for w in m.wait_log] == [1.0, 1.0, 0.0, 0.0]
    # high at 0.1; rise: the part there, so the next (0.3); low: at 0.4; fall: the one after (0.6)
    assert toggles(m) == [0.101, 0.301, 0.401, 0.601]
    assert [round(w.duration, 6) for w in m.wait_log] == [0.09, 0.2, 0.1, 0.2]


@pytest.mark.parametrize("timeout", [0.25, 0.0, 1e-4])
def test_a_timeout_gives_minus_one_and_the_program_goes_on(timeout):
    """No part ever comes: after Q (whole servo periods, rounded up) #5399 is -1 and the
    program goes on, as LinuxCNC's (its session: the LOG after the timeout runs)."""
    hal, m = machine(wait_program((0, False, 3, timeout), (0, False, 0, 0.0)))
    run_out(hal, m)
    held = math.ceil(round(timeout / T, 9))
    assert [w.result for w in m.wait_log] == [-1.0, 0.0] and m.wait_log[0].timed_out
    assert m.wait_log[0].duration == pytest.approx(held * T) and m.aborted is None
    assert toggles(m) == [pytest.approx(0.011 + held * T)] * 2


def test_an_analog_wait_reads_the_value():
    hal, m = machine(wait_program((1, True, 0, 0.0)), extra="setp motion.analog-in-01 2.5")
    run_out(hal, m)
    assert m.wait_result == 2.5 and m.wait_time == 0.0 and toggles(m) == [0.011]


def test_the_block_after_a_wait_is_asked_for_once_it_is_over():
    """The interpreter reads #5399 when the planner asks it for the next line, which is
    when motion asks for the next block: only after the wait, its result there."""
    asked = []

    def blocks(hal_motion):
        for b in wait_program((0, False, 3, 5.0)):
            m = hal_motion.get("m")
            asked.append((round(m.hal.time_ns * 1e-9, 6), m.waits, m.wait_result) if m else None)
            yield b
    made = {}
    hal, m = machine(_Lazy(blocks, made), extra=sensor(0.05))
    made["m"] = m
    run_out(hal, m)
    # the wait's block comes with the move's, none after it until the part came
    assert asked[2:] == [(0.051, 1, 1.0)]


class _Lazy:
    def __init__(self, make, made):
        self.it, self.made = None, made
        self.make = make

    def __iter__(self):
        return self

    def __next__(self):
        if self.it is None:
            self.it = self.make(self.made)
        return next(self.it)


def test_waiting_100_s_of_simulated_time_costs_little_wall_time():
    """A 100 s wait on the shipped virtual robot (its sampler and display thread too)."""
    ini = Ini.read(SIM)
    hal, m = wire(ini, iter(wait_program((1, False, 3, 100.0))))
    hal.max_time = 200
    hal.start()
    start = time.perf_counter()
    while not m.done:
        hal.advance(0.1)
    wall = time.perf_counter() - start
    hal.close()
    assert m.wait_result == -1.0 and m.waited == pytest.approx(100.0)
    assert wall < 1.0, wall


# -- the shipped HAL files: the end effector, the conveyor -----------------------------------

VACUUM_CODES = [
    # (M3 S1: LinuxCNC's spindle.0.on needs a speed, M3 S0 leaves it off)
    ("M3/M5", [ev(0.01, "spindle-speed", 1.0), ev(0.01, "spindle", True, 1, 1.0)],
     [ev(0.03, "spindle", False, 0, 1.0)]),
    ("M4/M5", [ev(0.01, "spindle", True, -1, 100.0)], [ev(0.03, "spindle", False, 0, 0.0)]),
    ("M7/M9", [ev(0.01, "coolant", "mist", True)],
     [ev(0.03, "coolant", "mist", False), ev(0.03, "coolant", "flood", False)]),
    ("M8/M9", [ev(0.01, "coolant", "flood", True)],
     [ev(0.03, "coolant", "mist", False), ev(0.03, "coolant", "flood", False)]),
    ("M64/M65 P0", [ev(0.01, "output", 0, True, "aux")], [ev(0.03, "output", 0, False, "aux")]),
    ("M62/M63 P0", [ev(0.015, "output", 0, True, "motion")], [ev(0.035, "output", 0, False, "motion")]),
]


@pytest.mark.parametrize("config", [SIM, PARPORT], ids=["sim", "parport"])
@pytest.mark.parametrize("code, on, off", VACUUM_CODES, ids=[c[0] for c in VACUUM_CODES])
def test_every_vacuum_code_drives_the_vacuum(config, code, on, off):
    """sim.hal's vacuum signal (the virtual robot's tool tip, sampler pin 12) and
    parport.hal's pin 14: on from the code's sample to its off's; the servo thread
    all in C."""
    blocks = [move(0.0, 10), still(on if on[0].time == 0.01 else []),
              move(0.01, 20, events=on if on[0].time != 0.01 else []),
              still(off if off[0].time == 0.03 else []),
              move(0.03, 20, events=off if off[0].time != 0.03 else [])]
    hal, m = wire(Ini.read(config), iter(blocks))
    assert hal.threads["servo-thread"].all_c()
    hal.start()
    vacuum = []
    while not m.done:
        hal.advance(T)
        vacuum.append((round(hal.time_ns * 1e-9, 6), hal.signals["vacuum"].value))
    hal.close()
    changes = [t for (t, v), (_, before) in zip(vacuum[1:], vacuum) if v != before]
    first = 0.011 if on[0].time == 0.01 else 0.015
    last = 0.031 if off[0].time == 0.03 else 0.035
    assert changes == [first, last] and m.aborted is None
    if config == PARPORT:
        assert hal.pins["parport.0.pin-14-out"].signal is hal.signals["vacuum"]


def test_the_vacuum_is_the_or_of_its_codes():
    blocks = [move(0.0, 10), still([ev(0.01, "output", 0, True, "aux"),
                                    ev(0.01, "spindle", True, 1, 10.0)]),
              move(0.01, 10), still([ev(0.02, "output", 0, False, "aux")]),
              move(0.02, 10), still([ev(0.03, "spindle", False, 0, 0.0)]), move(0.03, 10)]
    hal, m = wire(Ini.read(SIM), iter(blocks))
    hal.start()
    seen = []
    for _ in range(40):
        hal.advance(T)
        seen.append(hal.signals["vacuum"].value)
    hal.close()
    assert seen[:10] == [False] * 10 and seen[10:30] == [True] * 20 and seen[30:] == [False] * 10


@pytest.mark.parametrize("config", [SIM, PARPORT], ids=["sim", "parport"])
def test_the_conveyor_waits_for_the_gripper(config):
    """The shipped part sensor on motion.digital-in-00: a part at 1 s, held until the
    vacuum picks it; the next (4 s later) waits behind it; M66 P0 L3 sees each."""
    blocks = [move(0.0, 10, speed=0.0),
              still([ev(0.01, "wait", 0, False, 3, 30.0)]),
              move(0.01, 10, speed=0.0), still([ev(0.02, "output", 0, True, "aux")]),
              move(0.02, 10, speed=0.0), still([ev(0.03, "output", 0, False, "aux"),
                                                ev(0.03, "wait", 0, False, 3, 30.0)]),
              move(0.03, 10, speed=0.0)]
    hal, m = wire(Ini.read(config), iter(blocks))
    hal.max_time = 60
    hal.start()
    run_out(hal, m)
    hal.close()
    assert [w.result for w in m.wait_log] == [1.0, 1.0]
    assert m.wait_log[0].start + m.wait_log[0].duration == pytest.approx(1.001)
    assert m.wait_log[1].start + m.wait_log[1].duration == pytest.approx(5.001)
    assert hal.getp("conveyor.parts") == 2 and hal.getp("conveyor.picked") == 1


# -- hostile events, inputs and limits ---------------------------------------------------------

@pytest.mark.parametrize("event, words", [
    (ev(0.01, "wait", 4, False, 3, 1.0), "digital input 4: motion has 4 (num_dio=4), "
                                         "motion.digital-in-00 to motion.digital-in-03"),
    (ev(0.01, "wait", -1, False, 3, 1.0), "digital input -1: motion has 4"),
    (ev(0.01, "wait", 99, True, 0, 0.0), "analog input 99: motion has 4 (num_aio=4)"),
    (ev(0.01, "wait", 0, True, 3, 1.0), "an analog input (M66 E) waits in mode L0 only, not L3"),
    (ev(0.01, "wait", 0, False, 5, 1.0), "wait mode L5"),
    (ev(0.01, "wait", 0, False, 3, math.nan), "timeout Q nan: not a number of seconds"),
    (ev(0.01, "wait", 0, False, 3, -1.0), "timeout Q -1.0 s: a timeout is >= 0 s"),
    (ev(0.01, "wait", 1.5, False, 3, 1.0), "digital input 1.5: not a whole number"),
    (ev(0.01, "output", 4, True, "aux"), "digital output 4: motion has 4 (num_dio=4)"),
    (ev(0.01, "analog", 0, math.nan, "aux"), "its value is nan, not a finite number"),
    (ev(0.01, "analog", 0, math.inf, "aux"), "its value is inf, not a finite number"),
    (ev(0.01, "spindle", True, 1, math.nan), "the spindle speed is nan"),
    (ev(0.01, "spindle", True, 2, 100.0), "direction 2 (1 M3, -1 M4, 0 M5)"),
    (ev(0.01, "spindle-speed", -5.0), "spindle speed -5 rpm: a speed is >= 0"),
    (ev(0.01, "spindle-speed", math.inf), "the spindle speed is inf"),
    (ev(0.01, "coolant", "lava", True), "coolant 'lava' (mist or flood)"),
    (ev(math.nan, "output", 0, True, "aux"), "its time is nan, not a number of seconds"),
    (ev(0.01, "output", 0), "has fewer than 2 values"),
])
def test_an_event_motion_cannot_apply_aborts_at_its_line(event, words):
    """The pipeline refuses these at the program's line first; motion, its last guard,
    applies nothing of them and aborts, FILE:LINE first, a fault of the HAL."""
    hal, m = machine([move(0.0, 10), still([event]), move(0.01, 10)])
    t, cmd, fb, point, line = run_out(hal, m)
    assert m.aborted.startswith("p.ngc:12: the ") and words in m.aborted, m.aborted
    assert hal.faults() == [m.aborted] and len(t) == 10 and m.events == []
    assert np.isfinite(point).all() and np.isfinite(cmd[:, :3]).all()
    values = [p.value for n, p in hal.pins.items() if p.type == "float"]
    assert all(math.isfinite(v) for v in values)


def test_a_wait_that_never_ends_stops_at_the_time_limit():
    """An infinite (or huge) timeout on an input nothing drives: the program holds until
    the HAL's time limit, then aborts, saying which wait."""
    for timeout in (math.inf, 1e300, 1e12):
        hal, m = machine(wait_program((2, False, 4 if False else 3, timeout)), max_time=0.5)
        while not m.done:
            hal.advance(min(0.05, 0.5 - hal.time_ns * 1e-9))
        assert m.aborted == ("p.ngc:20: M66 P2 L3 Q" + f"{timeout:g}" + " held the program from "
                             "t = 0.011 s to t = 0.499 s, the HAL's time limit being 0.5 s "
                             "(Hal.max_time): its input never came")
        assert hal.time_ns == 500_000_000 and m.waits == 0 and hal.faults() == []


def test_an_analog_input_that_is_not_a_number_is_a_fault():
    hal, m = machine(wait_program((0, True, 0, 0.0)))
    hal.pins["motion.analog-in-00"].value = math.nan  # a component's own computation
    run_out(hal, m)
    assert m.aborted == ("motion.analog-in-00 is nan at t = 0.010 s, when p.ngc:20: M66 E0 L0 "
                         "Q0 read it: no value for #5399")
    assert hal.faults() == [m.aborted] and m.wait_result is None


def test_the_c_function_refuses_a_broken_wait_or_input():
    from deltakins._hal import ffi, lib
    hal, m = machine([move(0.0, 5)])
    hal.advance(T)
    c = m._c
    for field, value in (("index", 4), ("index", -1), ("mode", 5), ("timeout_ns", -2),
                         ("held_ns", -1)):
        c.wait.active, c.wait.mode, c.wait.index, c.wait.timeout_ns, c.wait.held_ns = True, 3, 0, -1, 0
        setattr(c.wait, field, value)
        assert lib.dk_motion_funct(c, 0, PERIOD) == -lib.DK_BAD_ARGUMENT, field
    c.wait.active, c.wait.analog, c.wait.mode = True, True, 1
    assert lib.dk_motion_funct(c, 0, PERIOD) == -lib.DK_BAD_ARGUMENT
    c.wait.active = False
    assert lib.dk_motion_funct(c, 0, 0) == -lib.DK_BAD_ARGUMENT  # no period
    for field in ("din", "ain", "misc"):
        old = getattr(c, field)
        setattr(c, field, ffi.NULL)
        assert lib.dk_motion_funct(c, 0, PERIOD) == -lib.DK_BAD_ARGUMENT, field
        setattr(c, field, old)
    old = c.din[1]
    c.din[1] = ffi.NULL
    assert lib.dk_motion_funct(c, 0, PERIOD) == -lib.DK_BAD_ARGUMENT
    c.din[1] = old
    c.time_limit_ns = -1
    assert lib.dk_motion_funct(c, 0, PERIOD) == -lib.DK_BAD_ARGUMENT
    c.time_limit_ns = 2**63 - 1
    assert lib.dk_motion_funct(c, 0, PERIOD) == lib.DK_OK and m.time == pytest.approx(0.002)


@pytest.mark.parametrize("name, value", [("first", "-1"), ("interval", "-0.5"), ("hold", "-2")])
def test_a_part_sensor_with_times_that_mean_nothing_holds_and_says_so(name, value):
    hal, m = machine([move(0.0, 300)], extra=sensor(0.1, interval=0.1, hold=0.05))
    hal.advance(0.12)
    assert hal.getp("sensor.out") and hal.getp("sensor.parts") == 1
    hal.setp(f"sensor.{name}", value)
    hal.advance(0.1)
    assert hal.getp("sensor.out") and hal.getp("sensor.parts") == 1  # held as it was
    (fault,) = hal.faults()
    assert fault.startswith("sensor: first") and "times are finite and >= 0" in fault
    with pytest.raises(HalFileError, match="not a finite number"):
        Halcmd(hal, out=lambda s: None).run_text("setp sensor.first nan\n")


def test_the_part_sensor_schedule():
    """Parts at first + k * interval, each for hold s, or until picked; a part due while
    one is there waits behind it; max-parts; enable FALSE stops the conveyor."""
    hal, m = machine([move(0.0, 2000)], extra=sensor(0.1, interval=0.1, hold=0.03) +
                     "\nsetp sensor.max-parts 3")
    out = []
    for _ in range(600):
        hal.advance(T)
        out.append(hal.getp("sensor.out"))
    rises = [k + 1 for k in range(1, len(out)) if out[k] and not out[k - 1]]
    falls = [k + 1 for k in range(1, len(out)) if not out[k] and out[k - 1]]
    assert rises == [100, 200, 300] and falls == [130, 230, 330]
    assert (hal.getp("sensor.parts"), hal.getp("sensor.missed")) == (3, 3)
    hal, m = machine([move(0.0, 2000)], extra=sensor(0.05, interval=0.05) + "\nloadrt not\n"
                     "addf not.0 servo-thread\nnet grip not.0.out => sensor.pick")
    hal.setp("not.0.in", "1")
    hal.advance(0.2)  # a part at 0.05 held (nothing picks), the next ones behind it
    assert hal.getp("sensor.parts") == 1 and hal.getp("sensor.out")
    hal.setp("not.0.in", "0")  # the gripper closes: picked; the next one at once
    hal.advance(0.003)
    assert (hal.getp("sensor.picked"), hal.getp("sensor.parts")) == (1, 2)
    hal.setp("sensor.enable", "0")
    hal.setp("not.0.in", "1")
    hal.setp("not.0.in", "0")
    hal.advance(0.5)
    assert hal.getp("sensor.parts") == 2
