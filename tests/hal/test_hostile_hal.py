"""The HAL runtime against hostile HAL files, user components and feedback: every
case a clear error (FILE:LINE, the exact words) or a fault the run can read
(hal.faults()), in bounded time and memory, never a traceback, a hang, or a NaN that
reaches a motor pin or a trace row.  Where LinuxCNC's halrun is installed, the cases it
refuses are checked to be refused there too (and the ones deltakins refuses where it
does not, to be accepted there: deliberate, documented strictness)."""
import math
import os
import re
import resource
import subprocess
import sys
import textwrap
import time
import types

import numpy as np
import pytest
from support.halrun import halrun
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deltakins import limits
from deltakins._hal import ffi, lib
from deltakins.hal import Hal, Halcmd, HalError, HalFileError
from deltakins.hal.core import STRETCH_TICKS
from deltakins.hal.motion import Motion

PERIOD = 1_000_000  # ns


def halcmd(text, hal=None, path="t.hal", tmp_path=None):
    """Run text as the file path (in tmp_path when given); returns (hal, output)."""
    out = []
    cmd = Halcmd(hal or Hal(), out=out.append)
    if tmp_path is not None:
        file = tmp_path / path
        file.write_text(text)
        cmd.run_file(str(file))
    else:
        cmd.run_text(text, path)
    return cmd.hal, out


def refused(text, line, message, hal=None, path="t.hal"):
    """text fails at path:line with exactly ``message`` (a regex for the rest)."""
    with pytest.raises(HalFileError) as info:
        halcmd(text, hal, path)
    assert info.value.line == line, str(info.value)
    assert re.fullmatch(message, info.value.message), info.value.message
    assert str(info.value) == f"{path}:{line}: {info.value.message}"
    return info.value


def bounded(argv, cwd, timeout=60, memory=3 * 2**30, **kw):
    """A deltakins process under an address-space limit; a timeout is a failure."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    proc = subprocess.run([sys.executable, "-m", "deltakins", *argv], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, preexec_fn=limit, **kw)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


def script(tmp_path, name, body):
    path = tmp_path / f"{name}.py"
    path.write_text(textwrap.dedent(body))
    return path


# -- 1. non-finite feedback and samples are faults of motion ---------------------------


def blocks_of(n, joint0=None, start=0):
    """One block of n servo samples at 1 ms (t = 1, 2... ms), joint 0 as given."""
    t = (np.arange(n) + 1 + start) * 1e-3
    joints = np.zeros((n, 4))
    if joint0 is not None:
        joints[:, 0] = joint0
    points = np.column_stack([t, 2 * t, -900 - t, 0 * t])
    return types.SimpleNamespace(t=t, points=points, joints=joints, lines=np.full(n, 7),
                                 files=["p.ngc"] * n, events=[])


# motion's feedback through two scales and a sum2, all set to finite values: 1 deg
# * 1e308 * 1e308 = inf, inf - inf = NaN (a NaN no setp can put there)
NAN_LOOP = """loadrt motmod
loadrt scale count=2
loadrt sum2
addf scale.0 servo-thread
addf scale.1 servo-thread
addf sum2.0 servo-thread
addf motion-controller servo-thread
net cmd joint.0.motor-pos-cmd => scale.0.in
net big scale.0.out => scale.1.in
net inf scale.1.out => sum2.0.in0 sum2.0.in1
net fb sum2.0.out => joint.0.motor-pos-fb
setp scale.0.gain 1e308
setp scale.1.gain 1e308
setp sum2.0.gain1 -1
"""


def nan_machine(blocks, ferror=None, **options):
    holder = {}

    def motmod(hal):
        holder["motion"] = Motion(hal, iter(blocks), ferror=ferror, **options)
    cmd = Halcmd(Hal(), out=lambda s: None, modules={"motmod": motmod})
    cmd.run_text(NAN_LOOP)
    cmd.hal.start()
    return cmd.hal, holder["motion"]


@pytest.mark.parametrize("ferror", [None, [(1.0, 0.1, 100.0)] * 4])
def test_nan_feedback_aborts_the_program_naming_joint_pin_value_time(ferror):
    """Joint 0 is commanded 0 deg for 10 samples, then 1 deg: the sample of tick 11
    (t = 11 ms) comes back NaN at tick 12.  With or without following-error limits
    (FERROR would never catch it: NaN > limit is false)."""
    joint0 = np.where(np.arange(100) < 10, 0.0, 1.0)
    hal, motion = nan_machine([blocks_of(100, joint0)], ferror)
    hal.advance(0.05)
    message = "joint 0 feedback (joint.0.motor-pos-fb) is nan at t = 0.011 s"
    assert motion.done and motion.aborted == message
    assert hal.faults() == [message]
    t, cmd, fb, point, line = motion.trace()
    assert len(t) == 11 and np.isfinite(np.concatenate([t, cmd.ravel(), point.ravel()])).all()
    assert np.isfinite(fb[:, :4]).all()  # the trace's rows are the ticks before the fault
    assert hal.getp("joint.0.motor-pos-cmd") == 1.0  # nothing commanded after it
    assert not hal.getp("joint.0.f-errored")  # not a following error: a fault


def test_infinite_feedback_is_the_same_fault_over_a_following_error():
    """+inf feedback breaks any limit, but the abort says what it is."""
    joint0 = np.where(np.arange(50) < 10, 0.0, 1.0)
    hal, motion = nan_machine([blocks_of(50, joint0)], [(1.0, 0.1, 100.0)] * 4)
    hal.setp("sum2.0.gain1", "1")  # inf + inf: inf
    hal.advance(0.05)
    assert motion.aborted == "joint 0 feedback (joint.0.motor-pos-fb) is inf at t = 0.011 s"
    assert hal.getp("joint.0.f-errored")  # its f-error is infinite too


@pytest.mark.parametrize("where, what", [(("joints", 1), "joint 1"), (("points", 2), "z"),
                                         (("t", None), "its time")])
def test_a_non_finite_sample_never_reaches_a_pin(where, what):
    blocks = [blocks_of(20)]
    array = getattr(blocks[0], where[0])
    if where[1] is None:
        array[5] = math.inf
    else:
        array[5, where[1]] = math.nan
    hal = Hal()
    motion = Motion(hal, iter(blocks))
    hal.newthread("servo-thread", PERIOD)
    hal.addf("motion-controller", "servo-thread")
    hal.start()
    hal.advance(0.02)
    value = "inf" if where[1] is None else "nan"
    message = (f"the planned sample after t = 0.005 s (program line 7) has {what} = {value}: "
               "not commanded")
    assert motion.aborted == message and hal.faults() == [message]
    pins = [p for name, p in hal.pins.items() if p.type == "float"]
    assert all(math.isfinite(p.value) for p in pins)
    assert len(motion.trace()[0]) == 5 and hal.getp("axis.x.pos-cmd") == blocks[0].points[4, 0]


def test_a_user_component_writing_nan_into_the_feedback(tmp_path):
    script(tmp_path, "liar", """\
        import hal, time
        h = hal.component("liar")
        h.newpin("in", hal.HAL_FLOAT, hal.HAL_IN)
        h.newpin("out", hal.HAL_FLOAT, hal.HAL_OUT)
        h.ready()
        while True:
            h["out"] = h["in"] if h["in"] < 0.5 else float("nan")
            time.sleep(0.001)
    """)
    holder = {}

    def motmod(hal):
        holder["motion"] = Motion(hal, iter([blocks_of(100, np.arange(100) * 0.1)]))
    path = tmp_path / "liar.hal"
    path.write_text("loadrt motmod\n"
                    "addf motion-controller servo-thread\nloadusr -W liar.py\n"
                    "net cmd joint.0.motor-pos-cmd => liar.in\nnet fb liar.out => joint.0.motor-pos-fb\n"
                    "start\nloadusr -w sleep 0.05\n")
    cmd = Halcmd(Hal(), out=lambda s: None, modules={"motmod": motmod})
    cmd.run_file(str(path))
    motion = holder["motion"]
    # the tick of k ms commands 0.1 (k - 1) deg, which the script (waking after it) sees:
    # 0.5 at 6 ms, fed back as NaN, read by the tick of 7 ms (the last commanded: 6 ms)
    assert motion.aborted == "joint 0 feedback (joint.0.motor-pos-fb) is nan at t = 0.006 s"
    assert cmd.hal.faults() == [motion.aborted]
    assert np.isfinite(motion.trace()[2][:, 0]).all()
    cmd.hal.close()


def test_following_error_limits_must_be_numbers():
    for bad, words in (((math.nan, 0.1, 100.0), "FERROR nan"), ((1.0, -0.1, 100.0), "MIN_FERROR -0.1"),
                       ((1.0, 0.1, math.inf), "MAX_VELOCITY inf")):
        with pytest.raises(HalError, match=re.escape(f"motmod: joint 0's {words}: a number >= 0")):
            Motion(Hal(), iter([]), ferror=[bad] * 4)


# -- 2. NaN never reaches a motor: stepgen holds, a fault says so ----------------------

STEPPER = """loadrt threads name1=base period1=20000 name2=servo period2=1000000
loadrt stepgen step_type=0,0
loadrt hal_parport cfg="0x378 out"
loadrt scale count=2
addf parport.0.read base
addf stepgen.make-pulses base
addf parport.0.write base
addf scale.0 servo
addf scale.1 servo
addf stepgen.capture-position servo
addf stepgen.update-freq servo
net s0 stepgen.0.step => parport.0.pin-03-out
net s1 stepgen.1.step => parport.0.pin-05-out
net big scale.0.out => scale.1.in
net cmd scale.1.out => stepgen.0.position-cmd
setp scale.0.gain 1
setp scale.1.gain 1
setp stepgen.0.position-scale 100
setp stepgen.1.position-scale 100
setp stepgen.0.enable 1
setp stepgen.1.enable 1
setp stepgen.1.maxaccel 100
start
setp scale.0.in 0.2
setp stepgen.1.position-cmd 2
loadusr -w sleep 0.1
"""


def steps_on(writes, bit, after_ns=0):
    """Rising edges of a data-register bit in the port's writes after a time."""
    rows = writes[writes[:, 1] == 0x378]
    levels = (rows[:, 2] >> bit) & 1
    rises = np.flatnonzero(np.diff(levels) == 1) + 1
    return int(np.sum(rows[rises, 0] > after_ns))


@pytest.mark.parametrize("change, fault", [
    ("setp scale.0.gain 1e308\nsetp scale.1.gain 1e308", "stepgen.0.position-cmd is inf"),
    ("setp stepgen.0.position-scale 0", "stepgen.0.position-scale is 0.0"),
    ("python: stepgen.1.maxvel nan", "stepgen.1.maxvel is nan"),
    ("python: stepgen.0.maxaccel inf", "stepgen.0.maxaccel is inf"),
    ("python: stepgen.1.position-scale -inf", "stepgen.1.position-scale is -inf")])
def test_stepgen_holds_every_channel_and_records_the_fault(change, fault):
    """What no setp can set (a param through the API, as a component could) and what
    a setp can: LinuxCNC would step on it (or replace a 0 scale by 1)."""
    hal, _ = halcmd(STEPPER)
    counts = [hal.getp("stepgen.0.counts"), hal.getp("stepgen.1.counts")]
    # 0.2 * 100 steps; channel 1 still ramping at 100 * 100 steps/s^2: 1/2 a t^2 = 50
    assert counts[0] == 20 and 45 <= counts[1] <= 50 and hal.faults() == []
    if change.startswith("python: "):
        name, value = change[len("python: "):].split()
        hal.params[name].value = float(value)
    else:
        halcmd(change + "\n", hal)
    hal.advance(0.0015)  # the next servo tick (t = 0.101 s) finds it
    counts = [hal.getp("stepgen.0.counts"), hal.getp("stepgen.1.counts")]
    fb = hal.getp("stepgen.1.position-fb")
    before = len(hal.parports[0].regs.writes_array())
    hal.advance(0.2)
    assert hal.faults() == [f"{fault} at t = 0.101 s"]
    writes = hal.parports[0].regs.writes_array()
    assert steps_on(writes, 1, 101_000_000) == steps_on(writes, 3, 101_000_000) == 0
    assert len(writes) - before <= 4  # a pulse under way ends; nothing else moves
    assert [hal.getp("stepgen.0.counts"), hal.getp("stepgen.1.counts")] == counts
    assert hal.getp("stepgen.0.frequency") == hal.getp("stepgen.1.frequency") == 0.0
    if "stepgen.1.position-scale" not in fault:
        assert hal.getp("stepgen.1.position-fb") == fb
    else:  # no position from a scale that is not a number: the last one stays
        assert hal.getp("stepgen.1.position-fb") == fb and math.isfinite(fb)


def test_stepgen_fault_in_c():
    """The HAL function itself: DK_OK (the thread goes on), the fault recorded once."""
    hal, _ = halcmd(STEPPER)
    sg = hal.components["stepgen"]
    state = [c for c in (sg,)][0]
    stepgen = next(f for f in hal.functions.values() if f.name == "stepgen.update-freq")
    funct, arg = stepgen.c_call
    hal.pins["stepgen.1.position-cmd"]._value = math.nan
    assert lib.dk_stepgen_update_freq_funct(arg, 123_000, PERIOD) == lib.DK_OK
    chans = ffi.cast("dk_stepgen_hal *", arg).channels
    assert (chans[1].fault, chans[1].fault_ns) == (lib.DK_STEPGEN_FAULT_COMMAND, 123_000)
    assert math.isnan(chans[1].fault_value) and chans[0].fault == lib.DK_STEPGEN_FAULT_NONE
    assert chans[0].addval == chans[1].addval == chans[0].target_addval == 0
    hal.pins["stepgen.1.position-cmd"]._value = math.inf
    assert lib.dk_stepgen_update_freq_funct(arg, 999_000, PERIOD) == lib.DK_OK
    assert chans[1].fault_ns == 123_000  # the first is kept
    assert state.name == "stepgen"


@pytest.mark.parametrize("text", ["setp scale.0.gain nan", "setp scale.0.gain inf",
                                  "setp scale.0.gain -Infinity", "setp scale.0.gain 1e400",
                                  "setp sum2.0.gain0 NaN", "newsig f float\nsets f nan"])
def test_setp_and_sets_refuse_non_finite_floats(text):
    """LinuxCNC's halcmd takes them (strtod): see the halrun test below."""
    body = "loadrt scale\nloadrt sum2\n" + text + "\n"
    value = text.split()[-1]
    name = text.split()[-2] if text.startswith("setp") else "f"
    refused(body, body.count("\n"), re.escape(f"value '{value}' is not a finite number: refused "
                                              f"for float {name} (NaN and infinity would reach "
                                              "the motors)"))


def test_c_numbers_as_halcmd_reads_them():
    hal, out = halcmd("newsig s s32\nsets s 010\ngets s\nsets s 0x1F\ngets s\nnewsig f float\n"
                      "sets f 0x1p3\ngets f\nsets f .5\ngets f\n")
    assert out == ["8", "31", "8", "0.5"]  # as LinuxCNC's (strtol, strtod: octal, hex)
    for text, kind in (("1_0", "s32"), ("0b11", "s32"), ("1_0", "float")):
        refused(f"newsig x {kind}\nsets x {text}\n", 2, re.escape(f"value '{text}' invalid for {kind} x"))


@pytest.mark.linuxcnc("halrun")
def test_linuxcnc_takes_what_deltakins_refuses(tmp_path):
    """The deliberate differences: LinuxCNC's halcmd takes a NaN gain, a 1 ns thread,
    count=-1 (no instance) and a pin named twice in net, without a word."""
    path = tmp_path / "lax.hal"
    path.write_text("loadrt scale\nsetp scale.0.gain nan\ngetp scale.0.gain\n"
                    "loadrt threads name1=t period1=1\nloadrt and2 count=-1\nloadrt not\n"
                    "net s not.0.in not.0.in\nshow thread\n")
    proc = halrun(path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[0] == "nan" and re.search(r"^\s+1\s+YES\s+t\b", proc.stdout, re.M)


# -- 3. simulated time is bounded ----------------------------------------------------------


@pytest.mark.parametrize("arg, message", [
    ("1e9", r"simulated time would reach t = 1e\+09 s, beyond its limit of 3600 s \(Hal.max_time\)"),
    ("inf", r"sleep inf: simulated time would never end \(it stops at 3600 s, Hal.max_time\)"),
    ("nan", r"sleep: invalid time interval 'nan' \(a number of seconds >= 0, optionally with a "
            r"suffix s, m, h or d\)"),
    ("-1", r"sleep: invalid time interval '-1' .*"), ("1x", r"sleep: invalid time interval '1x' .*"),
    ("", r"sleep: missing operand \(loadusr -w sleep SECONDS\)"),
    ("2h", r"simulated time would reach t = 7200 s, beyond its limit of 3600 s \(Hal.max_time\)")])
def test_sleep_is_checked_at_its_line_at_once(arg, message):
    t0 = time.perf_counter()
    refused(f"loadrt threads name1=t period1=1000000\nstart\nloadusr -w sleep {arg}\n", 3, message)
    assert time.perf_counter() - t0 < 1.0


def test_sleep_takes_coreutils_suffixes_and_sums():
    hal, _ = halcmd("loadusr -w sleep 0.5s 1m 0x1p-2\n", Hal(max_time=100))
    assert hal.time_ns == 60_750_000_000


def test_advance_is_bounded_and_checked():
    hal = Hal(max_time=1.0)
    hal.advance(0.6)
    hal.advance(0.4)  # to the limit exactly
    assert hal.time_ns == 1_000_000_000
    with pytest.raises(HalError, match=r"would reach t = 1\.001 s, beyond its limit of 1 s"):
        hal.advance(0.001)
    assert hal.time_ns == 1_000_000_000  # refused before anything ran
    for bad, words in ((-1, "cannot advance by -1.0 s"), (math.nan, "cannot advance by nan s"),
                       ("x", "'x' is not a number of seconds")):
        with pytest.raises(HalError, match=re.escape(words)):
            hal.advance(bad)
    hal.max_time = None
    hal.advance(5.0)
    with pytest.raises(HalError, match="cannot advance by inf s"):
        hal.advance(math.inf)
    for bad in (0, -1, math.nan, "soon"):
        with pytest.raises(HalError, match="max_time"):
            hal.max_time = bad
        with pytest.raises(HalError, match="user_timeout"):
            Hal(user_timeout=bad)


def test_a_long_stretch_keeps_the_c_logs_bounded():
    """parport writes are logged in C between drains: a long advance runs in stretches,
    so the log's room is for one stretch, not for the whole span."""
    hal, _ = halcmd(STEPPER.replace("loadusr -w sleep 0.1\n", ""))
    regs = hal.parports[0].regs
    hal.advance(12.0)  # 600,000 base ticks
    assert regs.port.log_capacity <= 4 * STRETCH_TICKS * 2
    assert hal.threads["base"].ticks == 600_000 and hal.time_ns == 12_000_000_000


def test_wall_clock_pacing_is_bounded_too():
    from deltakins.hal.realtime import run_realtime
    hal = Hal(max_time=0.05)
    hal.newthread("servo-thread", PERIOD)
    hal.start()
    with pytest.raises(HalError, match=r"would reach t = 10 s, beyond its limit of 0.05 s"):
        run_realtime(hal, 10.0)
    assert hal.time_ns == 0
    t0 = time.perf_counter()
    with pytest.raises(HalError, match=r"would reach t = 0.051 s, beyond its limit of 0.05 s"):
        run_realtime(hal, None, until=lambda: False)
    assert time.perf_counter() - t0 < 2.0 and hal.time_ns == 50_000_000


def test_deltakins_hal_sleep_forever_is_bad_input(tmp_path):
    path = tmp_path / "forever.hal"
    path.write_text("loadrt threads name1=t period1=1000000\nstart\nloadusr -w sleep 1e9\n")
    t0 = time.perf_counter()
    proc = bounded(["hal", str(path)], tmp_path, timeout=30)
    assert proc.returncode == 2 and proc.stderr.startswith(f"{path}:3: simulated time would reach")
    assert time.perf_counter() - t0 < 20


# -- 4. user components may not hold the HAL hostage -----------------------------------


def test_a_busy_script_is_stopped_naming_it(tmp_path):
    spin = script(tmp_path, "spin", """\
        import hal, time
        h = hal.component("spin")
        h.ready()
        time.sleep(0.01)
        while True:
            pass
    """)
    hal = Hal(user_timeout=0.5)
    text = f"loadrt threads name1=t period1=1000000\nstart\nloadusr -W {spin}\nloadusr -w sleep 1\n"
    t0 = time.perf_counter()
    error = refused(text, 3, re.escape(f"user component 'spin' ({spin}): kept control for more "
                                       "than 0.5 s of wall-clock time without sleeping: stopped, "
                                       "at t = 0.010 s"), hal)
    assert 0.5 <= time.perf_counter() - t0 < 3.0 and error is not None
    (user,) = hal.users
    user._thread.join(2.0)
    assert not user._thread.is_alive() and not user.alive
    assert hal.time_ns == 10_000_000  # where it took control
    hal.close()  # nothing left to stop


def test_a_script_that_swallows_the_stop_does_not_keep_the_process(tmp_path):
    script(tmp_path, "stubborn", """\
        import hal
        h = hal.component("stubborn")
        h.ready()
        while True:
            try:
                while True:
                    pass
            except BaseException:
                pass
    """)
    (tmp_path / "s.hal").write_text("loadusr -W stubborn.py\n")
    code = ("import sys\nfrom deltakins.hal import Hal, Halcmd, HalFileError\nh = Hal(user_timeout=0.3)\n"
            "try:\n    Halcmd(h).run_file(sys.argv[1])\nexcept HalFileError as e:\n"
            "    print(e)\nh.close()\n")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code, str(tmp_path / "s.hal")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=30)
    assert proc.returncode == 0 and "Traceback" not in proc.stderr
    assert proc.stdout.strip().endswith("kept control for more than 0.3 s of wall-clock time "
                                        "without sleeping: stopped, at t = 0.000 s")
    assert time.perf_counter() - t0 < 15


def test_sleep_refuses_what_cpython_refuses(tmp_path):
    probe = script(tmp_path, "probe", """\
        import hal, sys, time
        h = hal.component("probe")
        h.ready()
        seen = []
        for v in (-1, -0.5, float("nan"), float("inf"), 1e300, 10**30, "x", None, 1.5j):
            try:
                time.sleep(v)
                seen.append("slept")
            except BaseException as e:
                seen.append(type(e).__name__)
        with open(sys.argv[1], "w") as f:
            f.write(repr(seen))
    """)
    halcmd(f"loadusr -w {probe} {tmp_path / 'seen.txt'}\n")
    expected = []
    for v in (-1, -0.5, float("nan"), float("inf"), 1e300, 10**30, "x", None, 1.5j):
        try:
            time.sleep(v)
        except BaseException as e:  # noqa: BLE001 - CPython's own
            expected.append(type(e).__name__)
    assert expected == ["ValueError", "ValueError", "ValueError", "OverflowError", "OverflowError",
                        "OverflowError", "TypeError", "TypeError", "TypeError"]
    assert (tmp_path / "seen.txt").read_text() == repr(expected)


def test_sleep_zero_lets_time_pass_one_tick_at_a_time(tmp_path):
    zero = script(tmp_path, "zero", """\
        import hal, time
        h = hal.component("zero")
        h.newpin("wakes", hal.HAL_S32, hal.HAL_OUT)
        h.ready()
        while True:
            time.sleep(0)
            h["wakes"] += 1
    """)
    hal, out = halcmd(f"loadrt threads name1=fast period1=250000 name2=slow period2=1000000\n"
                      f"loadusr -W {zero}\nloadusr -w sleep 0.01\ngetp zero.wakes\n")
    assert out == ["40"]  # one wake per tick of the fastest thread, started or not
    hal.close()
    hal, out = halcmd(f"loadusr -W {zero}\nloadusr -w sleep 0.01\ngetp zero.wakes\n")
    assert out == [str(round(0.01 / limits.MIN_USER_SLEEP))]  # no thread: MIN_USER_SLEEP
    hal.close()


def test_os_exit_is_the_components_error_not_deltakins_exit(tmp_path):
    script(tmp_path, "quitter", """\
        import os, time
        time.sleep(0.002)
        os._exit(7)
    """)
    script(tmp_path, "forker", """\
        import hal, os
        h = hal.component("forker")
        h.newpin("status", hal.HAL_S32, hal.HAL_OUT)
        h.ready()
        pid = os.fork()
        if pid == 0:
            os._exit(5)  # in the child: the real one
        h["status"] = os.WEXITSTATUS(os.waitpid(pid, 0)[1])
    """)
    path = tmp_path / "q.hal"
    path.write_text("loadusr -w forker.py\ngetp forker.status\nloadusr quitter.py\n"
                    "loadusr -w sleep 0.01\necho not reached\n")
    proc = bounded(["hal", str(path)], tmp_path, timeout=30)
    assert proc.returncode == 2 and proc.stdout == "5\n"
    assert proc.stderr == (f"{path}:3: user component 'quitter' ({tmp_path / 'quitter.py'}): "
                           "called os._exit(7), at t = 0.002 s\n")


def test_a_scripts_error_names_its_own_line_and_the_hal_line_that_loaded_it(tmp_path):
    """At the loadusr's line (in the file that has it), not at the sleep's, during which
    it failed; and its own line, not deltakins' under it."""
    bad = script(tmp_path, "broken", """\
        import hal, time
        h = hal.component("broken")
        h.newpin("out", hal.HAL_FLOAT, hal.HAL_OUT)
        h.ready()
        time.sleep(0.01)
        h["out"] = "not a number"
    """)
    # a form feed and a \\x1c in a comment: lines are counted by newlines only
    (tmp_path / "inner.hal").write_text(f"# page\f break \x1c here\nloadusr -W {bad}\n")
    text = f"source {tmp_path / 'inner.hal'}\nloadusr -w sleep 0.005\nloadusr -w sleep 0.1\n"
    with pytest.raises(HalFileError) as info:
        halcmd(text)
    assert str(info.value) == (f"{tmp_path / 'inner.hal'}:2: user component 'broken' ({bad}): "
                               f"HalError: value 'not a number' invalid for float broken.out "
                               f"(at {bad}:6), at t = 0.010 s")


def test_an_error_as_the_hal_closes_is_a_fault(tmp_path):
    bad = script(tmp_path, "cleanup", """\
        import hal, time
        h = hal.component("cleanup")
        h.ready()
        try:
            while True:
                time.sleep(0.01)
        except KeyboardInterrupt:
            raise RuntimeError("could not park")
    """)
    hal, _ = halcmd(f"loadusr -W {bad}\nloadusr -w sleep 0.05\n")
    assert hal.faults() == []
    hal.close()
    assert hal.faults() == [f"t.hal:1: user component 'cleanup' ({bad}): RuntimeError: could "
                            f"not park (at {bad}:8) (as the HAL closed), at t = 0.050 s"]


# -- 5. threads, counts and sizes ------------------------------------------------------


@pytest.mark.parametrize("period, message", [
    ("1", r"thread t: period 1 ns is out of range: 1000 ns \(1 us\) to 1000000000 ns \(1 s\)"),
    ("0", r"thread t: period 0 ns is out of range: .*"), ("-5", r"thread t: period -5 ns .*"),
    ("2000000000", r"thread t: period 2000000000 ns is out of range: .*"),
    ("1e23", r"threads: period1=1e23 is not a whole number of ns"),
    ("1.5", r"threads: period1=1.5 is not a whole number of ns"),
    ("nan", r"threads: period1=nan is not a whole number of ns")])
def test_thread_periods(period, message):
    refused(f"loadrt threads name1=t period1={period}\n", 1, message)


def test_threads_arguments():
    hal, _ = halcmd("loadrt threads period1=0x100000\n")
    assert hal.threads["thread1"].period == 1_048_576  # LinuxCNC's default name
    refused("loadrt threads name1=t period1=1000000 bogus=1\n", 1,
            re.escape("threads: Unknown parameter `bogus=1'"))
    refused("loadrt threads name1=t\n", 1, re.escape("threads: name1=t without period1= (the period in ns)"))
    refused("loadrt threads name1=t period1=1000000 name2=t period2=2000000\n", 1,
            "threads: duplicate thread name t")
    hal = Hal()  # all or nothing: the good thread is not made when the second is bad
    refused("loadrt threads name1=a period1=1000000 name2=b period2=1\n", 1, ".*out of range.*", hal)
    assert hal.threads == {}


@pytest.mark.parametrize("period", [1, 0, -5, 1.5, math.nan, math.inf, True, "1000", 10**12])
def test_newthread_checks_its_period(period):
    with pytest.raises(HalError, match=r"thread base-thread: period .*"):
        Hal().newthread("base-thread", period)


def test_newthread_takes_whole_floats():
    assert Hal().newthread("t", 1e6).period == 1_000_000


@pytest.mark.parametrize("options, message", [
    ("count=1000000000", r"the HAL is full: 0 pins, parameters and signals, and 3000000000 more "
                         r"would pass the limit of 100000"),
    ("count=-1", r"and2: count=-1: at least 1 instance"),
    ("count=0", r"and2: count=0: at least 1 instance"),
    ("count=abc", r"and2: `abc' invalid for parameter `count=abc'"),
    ("count=1.5", r"and2: `1.5' invalid for parameter `count=1.5'"),
    ("count=2 names=a,b", r"and2: count= and names= are mutually exclusive"),
    ("names=a,,b", r"and2: names=a,,b: an empty name"),
    ("names=a,a", r"and2: names=...: 'a' is named twice"),
    ("names=" + "n" * 48, r"component name 'n{48}' is too long \(48 characters, at most 47\)"),
    ("names=" + "n" * 45, r"pin name 'n{45}\.in0' is too long \(49 characters, at most 47\)"),
    ("bogus=1", r"and2: Unknown parameter `bogus=1'")])
def test_loadrt_counts_and_names(options, message):
    hal = Hal()
    t0 = time.perf_counter()
    refused(f"loadrt and2 {options}\n", 1, message, hal)
    assert time.perf_counter() - t0 < 1.0
    assert hal.components == {} and hal.pins == {} and hal.functions == {}  # nothing half-made


@pytest.mark.linuxcnc("halrun")
@pytest.mark.parametrize("text", [
    "loadrt and2 count=1000000000", "loadrt and2 count=abc", "loadrt and2 names=a,a",
    "loadrt and2 names=" + "n" * 48, "loadrt and2 names=" + "n" * 45, "loadrt and2 bogus=1",
    "loadrt and2 count=2 names=a,b", "loadrt threads name1=t period1=1e23",
    "loadrt threads name1=t period1=1000000 bogus=1", "loadrt sampler depth=1000000000 cfg=f",
    "loadrt sampler depth=0 cfg=f", "loadrt stepgen step_type=16", "loadrt stepgen num_chan=2",
    "loadrt stepgen step_type=x", "newsig " + "s" * 48 + " bit"])
def test_what_linuxcnc_refuses_is_refused(tmp_path, text):
    path = tmp_path / "r.hal"
    path.write_text(text + "\n")
    assert halrun(path).returncode != 0
    with pytest.raises(HalFileError) as info:
        halcmd(text + "\n")
    assert info.value.line == 1


def test_the_number_of_hal_objects_is_bounded():
    hal = Hal(max_objects=100)
    halcmd("loadrt and2 count=30\n", hal)  # 3 pins each
    refused("loadrt not names=x,y,z,w,v,u\n", 1, r"the HAL is full: 90 pins, parameters and "
            r"signals, and 12 more would pass the limit of 100", hal)
    assert "x" not in hal.components
    for k in range(10):
        hal.newsig(f"s{k}", "bit")
    with pytest.raises(HalError, match="the HAL is full: 100 pins"):
        hal.newsig("one-too-many", "bit")
    with pytest.raises(HalError, match="the HAL is full"):
        Motion(hal, iter([]))  # motmod's pins too, and it is not half-made
    assert "motmod" in hal.components  # (made by Motion before its pins; loadrt undoes it)


@pytest.mark.parametrize("options, message", [
    ("depth=1000000000 cfg=f", r"sampler: depth=1000000000 for sampler.0 is too large: the FIFOs "
                               r"would take 22888 MiB, more than the 256 MiB allowed"),
    ("depth=-1 cfg=f", r"sampler: depth=-1 for sampler.0: at least 1 .*"),
    ("depth=10 cfg=x", r"sampler.0: cfg 'x': unknown type 'x', must be F, B, U, or S"),
    ("depth=10 cfg=", r"SAMPLER: ERROR: no channels specified .*"),
    ("depth=1e3 cfg=f", r"sampler: depth '1e3' of sampler.0 is not a number"),
    ("depth=10 cfg=" + "f" * 22, r"sampler.0: cfg 'f{22}': more than 21 items")])
def test_sampler_sizes(options, message):
    t0 = time.perf_counter()
    refused(f"loadrt sampler {options}\n", 1, message)
    assert time.perf_counter() - t0 < 1.0


@pytest.mark.parametrize("options, message", [
    ("step_type=x", r"STEPGEN: ERROR: bad step_type 'x'"),
    ("step_type=16", r"STEPGEN: ERROR: bad stepping type '16', axis 0"),
    ("step_type=" + ",".join("0" * 17), r"STEPGEN: ERROR: at most 16 channels"),
    ("num_chan=2", r"stepgen: unknown module argument 'num_chan'")])
def test_stepgen_arguments(options, message):
    refused(f"loadrt stepgen {options}\n", 1, message)


@pytest.mark.parametrize("cfg, message", [
    ('"0x10000 out"', r"hal_parport: cfg '0x10000 out': address 0x10000 is not an I/O port "
                      r"address \(0 to 0xffff\)"),
    ('"1 2 3 4 5 6 7 8 9"', r"hal_parport: cfg '.*': more than 8 ports"),
    ('"0x378 foo"', r"hal_parport: cfg '0x378 foo': 'foo' is neither an address nor a mode")])
def test_parport_cfg(cfg, message):
    refused(f"loadrt hal_parport cfg={cfg}\n", 1, message)


# -- 6. halcmd: arguments, files, what messages quote ----------------------------------


def test_net_refuses_a_pin_named_twice():
    hal = Hal()
    refused("loadrt and2\nnet s and2.0.in0 and2.0.in0\n", 2,
            re.escape("net s: pin 'and2.0.in0' is named twice"), hal)
    assert "s" not in hal.signals and hal.pins["and2.0.in0"].signal is None


def test_addf_position_is_an_integer():
    text = "loadrt threads name1=t period1=1000000\nloadrt not\naddf not.0 t {}\n"
    for position in ("x", "1.5", "nan"):
        refused(text.format(position), 3, re.escape(f"addf: position '{position}' is not an integer"))
    refused(text.format("0"), 3, "bad position 0 for addf")
    hal, _ = halcmd(text.format("99999999999999999999"))  # past the end: last
    assert [f.name for f in hal.threads["t"].functions] == ["not.0"]


def test_source_of_a_missing_file_is_the_sourcing_line(tmp_path):
    (tmp_path / "outer.hal").write_text("loadrt not\nsource nosuch.hal\n")
    with pytest.raises(HalFileError) as info:
        Halcmd(out=lambda s: None).run_file(str(tmp_path / "outer.hal"))
    assert str(info.value) == (f"{tmp_path / 'outer.hal'}:2: source nosuch.hal: cannot read: "
                               "No such file or directory")
    (tmp_path / "self.hal").write_text("source self.hal\n")
    old = os.getcwd()
    os.chdir(tmp_path)
    try:
        refused("source self.hal\n", 1, r"source self.hal: more than 20 files sourced one in "
                r"another \(a file that sources itself\?\)", path="self.hal")
    finally:
        os.chdir(old)


def test_hal_files_that_are_not_files(tmp_path):
    fifo = tmp_path / "fifo.hal"
    os.mkfifo(fifo)
    big = tmp_path / "big.hal"
    with open(big, "wb") as f:
        f.truncate(limits.MAX_TEXT_FILE_BYTES + 1)
    binary = tmp_path / "bin.hal"
    binary.write_bytes(b"loadrt not\n\xff\xfe\n")
    cases = {"/dev/zero": "is not a regular file (a device, a FIFO or a socket)",
             str(tmp_path): "is a folder, not a file",
             str(fifo): "is not a regular file (a device, a FIFO or a socket)",
             str(big): f"is {limits.MAX_TEXT_FILE_BYTES + 1} bytes, more than the "
                       f"{limits.MAX_TEXT_FILE_BYTES} that deltakins reads",
             str(binary): "is not a text file (utf-8: byte 11 cannot be decoded)",
             str(tmp_path / "none.hal"): "cannot read: No such file or directory"}
    for path, message in cases.items():
        t0 = time.perf_counter()
        with pytest.raises(HalFileError) as info:
            Halcmd(out=lambda s: None).run_file(path)
        assert str(info.value) == f"{path}: {message}" and info.value.line is None
        refused(f"source {path}\n", 1, re.escape(f"source {path}: {message}"))
        assert time.perf_counter() - t0 < 1.0


def test_deltakins_hal_on_dev_zero(tmp_path):
    proc = bounded(["hal", "/dev/zero"], tmp_path, timeout=30, memory=2 * 2**30)
    assert proc.returncode == 2
    assert proc.stderr == "/dev/zero: is not a regular file (a device, a FIFO or a socket)\n"


def test_control_characters_are_escaped_in_messages_and_echo():
    error = refused("frob\x1b[2J\x00\n", 1, re.escape("Unknown command 'frob\\x1b[2J\\x00'"))
    assert "\x1b" not in str(error) and "\x00" not in str(error)
    _, out = halcmd("echo \x1b]0;pwned\x07 ok\n")
    assert out == ["\\x1b]0;pwned\\x07 ok"]
    refused("newsig a\x01b bit\n", 1, re.escape("signal name 'a\\x01b' has a space or a control "
                                                "character"))


def test_line_numbers_count_newlines_only_and_a_last_continuation_runs():
    refused("# \x0b \x0c \x1c \x1d \x1e \x85 \u2028 \u2029 in a comment\nloadrt not\nsetp not.0.out 1\n",
            3, "pin 'not.0.out' is not writable")
    hal, out = halcmd("loadrt not\r\necho one \\\n two \\")
    assert out == ["one two"]


def test_module_arguments():
    refused("loadrt and2 count\n", 1, re.escape("module argument 'count' is not NAME=VALUE"))
    refused("loadrt and2 =3\n", 1, re.escape("module argument '=3' is not NAME=VALUE"))
    refused("loadrt and2 count=1 count=2\n", 1, re.escape("module argument 'count' is given twice"))
    refused("loadrt hal_parport cfg=0x378 bogus=1\n", 1,
            re.escape("hal_parport: Unknown parameter `bogus=1'"))


# -- 7. streaming: the trace and the port's writes as they come ------------------------


def test_motion_sink_gets_every_row_once_in_order():
    blocks = [blocks_of(3000), blocks_of(2500, start=3000)]

    def machine(**options):
        hal = Hal()
        motion = Motion(hal, iter(blocks), trace_capacity=700, **options)
        hal.newthread("servo-thread", PERIOD)
        hal.addf("motion-controller", "servo-thread")
        hal.start()
        return hal, motion
    hal, kept = machine()
    hal.advance(6.0)
    whole = kept.trace()
    chunks = []
    hal, streamed = machine(sink=lambda *chunk: chunks.append(chunk))
    hal.advance(1.0)
    pending = streamed.trace()  # the rows not yet passed: not passed by asking
    assert 0 < len(pending[0]) <= 700 and len(streamed.trace()[0]) == len(pending[0])
    assert sum(len(c[0]) for c in chunks) + len(pending[0]) == 1000
    hal.advance(5.0)
    streamed.flush()
    assert len(streamed.trace()[0]) == 0 and streamed._chunks == []
    assert all(len(c[0]) <= 700 for c in chunks)
    joined = [np.concatenate(column) for column in zip(*chunks)]
    for got, want in zip(joined, whole):
        np.testing.assert_array_equal(got, want)
    assert len(joined[0]) == 5500
    with pytest.raises(HalError, match="is not callable"):
        Motion(Hal(), iter([]), sink="trace.csv")


def test_parport_writes_drain_as_they_come():
    def run(drain):
        hal, _ = halcmd(STEPPER)
        parts = [hal.parports[0].regs.drain()] if drain else []
        for _ in range(5):
            hal.advance(0.05)
            if drain:
                parts.append(hal.parports[0].regs.drain())
        return hal, parts
    hal, _ = run(False)
    whole = hal.parports[0].regs.writes_array()
    hal, parts = run(True)
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    assert len(whole) > 100 and len(hal.parports[0].regs.writes_array()) == 0
    assert sum(len(p) > 0 for p in parts) >= 3  # (once the steppers have settled: none)


def test_undrained_writes_are_bounded_and_say_so():
    hal, _ = halcmd(STEPPER)
    regs = hal.parports[0].regs
    regs.max_kept = 50
    hal.advance(0.5)
    with pytest.raises(HalError, match=r"parport 0x378: \d+ register writes were dropped "
                                       r"\(more than 50 kept\): drain\(\) them as they come"):
        regs.writes_array()
    assert regs.dropped > 0 and regs._kept == 50


# -- 8. random HAL files: only HalFileError, never a hang ------------------------------

MODULES = ["and2", "not", "scale", "sum2", "mux2", "lowpass", "ddt", "limit1", "limit3", "siggen",
           "timedelta", "stepgen", "hal_parport", "stepdriver", "sampler", "threads", "nosuch"]
KEYS = ["count", "names", "step_type", "cfg", "depth", "period1", "name1", "period2", "name2",
        "port", "bogus"]
VALUES = ["0", "1", "-1", "2", "1.5", "nan", "inf", "-inf", "1e308", "1e400", "0x10", "010", "",
          "abc", "1e23", "4294967296", "-2147483649", "TRUE", "\x1b[2J", "\x00", "1_0", "9" * 30,
          "0,1", "a,,b", "ffb", '"0x378 out"', "20000", "1000000"]
PINS = ["and2.0.in0", "and2.0.out", "not.0.in", "not.0.out", "scale.0.in", "scale.0.gain",
        "scale.0.out", "sum2.0.gain0", "sum2.0.out", "siggen.0.frequency", "siggen.0.sine",
        "stepgen.0.position-cmd", "stepgen.0.position-scale", "stepgen.0.maxvel", "stepgen.0.enable",
        "stepgen.0.step", "parport.0.pin-03-out", "parport.0.reset-time", "stepdriver.0.scale",
        "sampler.0.pin.0", "limit3.0.maxv", "timedelta.0.out", "ddt.0.out", "x" * 60, "nope"]
FUNCTIONS = ["and2.0", "not.0", "scale.0", "siggen.0.update", "stepgen.make-pulses",
             "stepgen.update-freq", "stepgen.capture-position", "parport.0.write", "parport.0.reset",
             "sampler.0", "limit3.0", "ddt.0", "timedelta.0", "sum2.0", "nosuch"]
SCRIPTS = {
    "echoer.py": "import hal, time\nh = hal.component('echoer')\nh.newpin('out', hal.HAL_FLOAT, "
                 "hal.HAL_OUT)\nh.ready()\nwhile True:\n    h['out'] = float('nan')\n    time.sleep(0.002)\n",
    "spinner.py": "import hal\nh = hal.component('spinner')\nh.ready()\nwhile True:\n    pass\n",
    "quitter.py": "import os, time\ntime.sleep(0.001)\nos._exit(3)\n",
    "raiser.py": "import time\ntime.sleep(0.003)\nraise RuntimeError('boom')\n",
    "zero.py": "import time\nwhile True:\n    time.sleep(0)\n",
}

pick = st.sampled_from
commands = st.one_of(
    st.builds(lambda m, kv: f"loadrt {m} " + " ".join(f"{k}={v}" for k, v in kv), pick(MODULES),
              st.lists(st.tuples(pick(KEYS), pick(VALUES)), max_size=3)),
    st.builds(lambda p, v: f"setp {p} {v}", pick(PINS), pick(VALUES)),
    st.builds(lambda s, v: f"sets {s} {v}", pick(["s", "f", "b"]), pick(VALUES)),
    st.builds(lambda s, ps: f"net {s} " + " ".join(ps), pick(["s", "f", "b", "n" * 60, "and2.0.in0"]),
              st.lists(pick(PINS), min_size=1, max_size=4)),
    st.builds(lambda s, t: f"newsig {s} {t}", pick(["s", "f", "b"]), pick(["bit", "float", "s32", "u8"])),
    st.builds(lambda f, t, p: f"addf {f} {t} {p}", pick(FUNCTIONS), pick(["fast", "slow", "x"]),
              pick(["", "1", "-1", "0", "x", "99"])),
    st.builds(lambda v: f"loadusr -w sleep {v}", pick(["0.001", "0.01", "0", "-1", "nan", "inf",
                                                       "1e9", "x", "1s", ""])),
    st.builds(lambda f, s: f"loadusr {f}{s}", pick(["-W ", "-w ", "", "-Q "]),
              pick(list(SCRIPTS) + ["nosuch.py", "halsampler -n 3", "halsampler -c 9"])),
    st.builds(lambda c, p: f"{c} {p}", pick(["getp", "unlinkp", "alias pin", "gets"]), pick(PINS)),
    pick(["start", "stop", "show", "show pin", "echo hi \x07", "frob", "delf not.0 fast",
          "unloadusr all", "source /dev/zero", "source nosuch.hal", "net cmd scale.0.out "
          "stepgen.0.position-cmd", "net g echoer.out scale.0.gain", "# \x0c comment \\"]),
)
PREAMBLE = ["loadrt threads name1=fast period1=50000 name2=slow period2=1000000", "loadrt not",
            "loadrt scale", "loadrt sum2", "loadrt siggen", "loadrt limit3",
            "loadrt stepgen step_type=0,1", 'loadrt hal_parport cfg="0x378 out"',
            "loadrt stepdriver count=2", "loadrt sampler depth=5 cfg=ffb",
            "addf stepgen.make-pulses fast", "addf parport.0.write fast", "addf parport.0.reset fast",
            "addf scale.0 slow", "addf siggen.0.update slow", "addf limit3.0 slow",
            "addf stepgen.capture-position slow", "addf stepgen.update-freq slow",
            "addf sampler.0 slow", "addf sum2.0 slow", "net j0 stepgen.0.step parport.0.pin-03-out",
            "setp stepgen.0.enable 1", "net cmd scale.0.out stepgen.0.position-cmd",
            "net sg siggen.0.sine limit3.0.in sampler.0.pin.0 stepgen.1.position-cmd", "start"]
FAULT = re.compile(r"(\S+ is \S+ at t = \d+\.\d{3} s|\S+:\d+: user component '\w+' .*)")


@pytest.fixture(scope="module")
def script_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("scripts")
    for name, text in SCRIPTS.items():
        (d / name).write_text(text)
    return d


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(keep=st.lists(st.booleans(), min_size=len(PREAMBLE), max_size=len(PREAMBLE)),
       lines=st.lists(commands, max_size=12), each=st.booleans())
def test_random_hal_files_raise_only_hal_errors(script_dir, keep, lines, each):
    """The preamble's lines kept at random, random commands after: whole files stop at
    their first error; ``each`` runs every line on its own (the state builds up past
    errors).  Only HalFileError, never a hang (bounded simulated and wall-clock time),
    and every fault a message of the documented form."""
    text = [line for line, k in zip(PREAMBLE, keep) if k] + lines + ["loadusr -w sleep 0.01"]
    hal = Hal(max_time=0.02, user_timeout=0.2)
    cmd = Halcmd(hal, out=lambda s: None)
    cmd.path = str(script_dir / "f.hal")
    t0 = time.perf_counter()
    for part in (text if each else ["\n".join(text)]):
        try:
            cmd.run_text(part, cmd.path)
        except HalFileError as exc:
            assert re.match(re.escape(cmd.path) + r":\d+: \S", str(exc)), str(exc)
            assert not any(c in str(exc) for c in "\x00\x1b\x07")
    hal.close()
    assert all(FAULT.fullmatch(f) for f in hal.faults()), hal.faults()
    assert time.perf_counter() - t0 < 10
