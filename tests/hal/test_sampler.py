"""LinuxCNC's sampler (the real-time FIFO, csrc/hal/components/dk_sampler.c) and halsampler (the user
program that prints it): conformance with LinuxCNC 2.9's halrun, the FIFO's full /
overrun / curr-depth behaviour, the reader API, and the errors."""
import math
import os
import re
import shutil
import tempfile
import textwrap
import time

import numpy as np
import pytest
from support.halrun import functions, halrun, table

from deltakins._hal import ffi, lib
from deltakins.hal import Halcmd, HalFileError
from deltakins.hal.core import HalError
from deltakins.hal.halsampler import Options, lines



def run_ours(text, cwd=None):
    """(hal, output lines) of a .hal text run by our halcmd (in cwd, as halrun runs it)."""
    out = []
    cmd = Halcmd(out=out.append)
    old = os.getcwd()
    if cwd is not None:
        os.chdir(cwd)
    try:
        cmd.run_text(textwrap.dedent(text), "test.hal")
    finally:
        os.chdir(old)
        cmd.hal.close()
    return cmd.hal, out


def run_halrun(text, cwd):
    """halrun on the text (in cwd); retried when another session's realtime is running."""
    path = os.path.join(cwd, "test.hal")
    with open(path, "w") as f:
        f.write(textwrap.dedent(text))
    for attempt in range(3):
        proc = halrun(path, cwd=cwd)
        if "Realtime already running" not in proc.stdout + proc.stderr:
            break
        time.sleep(5 + 5 * attempt)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


@pytest.fixture
def shared_dir():
    """A directory halrun's unprivileged uid can write in."""
    d = tempfile.mkdtemp(prefix="deltakins-sampler-", dir="/tmp")
    os.chmod(d, 0o777)
    yield d
    shutil.rmtree(d, ignore_errors=True)


def pins(text):
    """show pin's table (I/O pins included, as both write them)."""
    return table(text)


def sample_lines(output):
    """halsampler's lines in an output (show tables and notes left out)."""
    if isinstance(output, str):
        output = output.splitlines()
    return [s for s in output if s == "overrun" or re.fullmatch(r"(-?[0-9][0-9.]* )+", s)]


def read(path):
    with open(path) as f:
        return f.read()


# -- conformance with halrun --------------------------------------------------------------

CONSTANTS = """\
    loadrt threads name1=servo period1=1000000
    loadrt sampler depth=5000,50 cfg=fbsuFBSU,sf
    addf sampler.0 servo
    addf sampler.1 servo
    setp sampler.0.pin.0 1.5
    setp sampler.0.pin.1 TRUE
    setp sampler.0.pin.2 -2147483648
    setp sampler.0.pin.3 4294967295
    setp sampler.0.pin.4 -0.000123456
    setp sampler.0.pin.6 2147483647
    setp sampler.0.pin.7 7
    net big sampler.1.pin.1
    sets big 1e20
    setp sampler.1.pin.0 -5
    setp sampler.1.enable FALSE
    show pin sampler
    show param sampler
    show funct sampler
    start
    loadusr -w halsampler -t -n 300 tagged.txt
    loadusr -w halsampler -c 0 -n 5 plain.txt
    loadusr -w halsampler -n 3
    show pin sampler.1
"""


@pytest.mark.linuxcnc("halrun")
def test_the_same_file_under_halrun_gives_the_same_pins_and_samples(shared_dir):
    theirs = run_halrun(CONSTANTS, shared_dir)
    their_files = {name: read(os.path.join(shared_dir, name)) for name in ("tagged.txt", "plain.txt")}
    for name in their_files:
        os.remove(os.path.join(shared_dir, name))
    hal, out = run_ours(CONSTANTS, cwd=shared_dir)
    ours = "\n".join(out)
    first_theirs, first_ours = theirs.split("Realtime Threads")[0], ours
    # the pins, parameters (none but LinuxCNC's timing ones) and functions
    start_theirs = first_theirs.split("Component Pins:")[1].split("Parameters:")[0]
    start_ours = ours.split("Component Pins:")[1].split("Parameters:")[0]
    assert pins(start_ours) == pins(start_theirs)
    assert len(pins(start_ours)) == 5 * 2 + 8 + 2
    assert table(ours.split("Parameters:")[1].split("Exported")[0]) == {}
    assert table(theirs.split("Parameters:")[1].split("Exported")[0]) == {}
    assert functions(first_ours) == functions(first_theirs) == ["sampler.0", "sampler.1"]
    # the files: the same lines, the same values
    for name, text in their_files.items():
        assert read(os.path.join(shared_dir, name)) == text, name
    tagged = their_files["tagged.txt"].splitlines()
    assert len(tagged) == 300
    assert tagged[0] == "0 1.500000 1 -2147483648 4294967295 -0.000123 0 2147483647 7 "
    assert tagged[299].startswith("299 1.500000 ")
    # a second halsampler starts at sample 300, not 0: LinuxCNC's 'overrun' line first
    assert their_files["plain.txt"].splitlines()[0] == "overrun"
    assert their_files["plain.txt"].splitlines()[1] == tagged[0].split(" ", 1)[1]
    # without a file name it prints to halcmd's output
    assert sample_lines(out) == sample_lines(theirs)
    assert len(sample_lines(out)) == 4
    # the disabled FIFO took nothing, in both
    last_theirs = pins(theirs.split("Component Pins:")[-1])
    last_ours = pins(ours.split("Component Pins:")[-1])
    assert last_ours == last_theirs
    assert last_ours["sampler.1.curr-depth"][2] == "0"
    assert last_ours["sampler.1.full"][2] == "FALSE"


# depth 4: three rows fit.  The sleeps are long enough to fill it under halrun's real
# clock too, so the pins shown are the same in both (but the overrun counts).
FILL = """\
    loadrt threads name1=servo period1=1000000
    loadrt sampler depth=4 cfg=s
    addf sampler.0 servo
    start
    loadusr -w sleep 0.05
    setp sampler.0.enable 0
    loadusr -w sleep 0.01
    show pin sampler.0
    loadusr -w halsampler -t -n 2 first.txt
    loadusr -w sleep 0.01
    show pin sampler.0
    setp sampler.0.enable 1
    loadusr -w sleep 0.05
    setp sampler.0.enable 0
    loadusr -w sleep 0.01
    show pin sampler.0
    loadusr -w halsampler -t -n 1 second.txt
    loadusr -w sleep 0.01
    show pin sampler.0
"""


def depth_and_full(output):
    shows = output.split("Component Pins:")[1:]
    return [(pins(s)["sampler.0.curr-depth"][2], pins(s)["sampler.0.full"][2]) for s in shows]


# LinuxCNC's curr-depth: full (3 rows), 1 row, then after the ring wrapped one short of
# the rows held: 2 for 3 (with full TRUE), 1 for 2
FILL_STATES = [("3", "TRUE"), ("1", "FALSE"), ("2", "TRUE"), ("1", "FALSE")]


def test_a_small_fifo_fills_drops_and_counts_as_linuxcnc(tmp_path):
    hal, out = run_ours(FILL, cwd=tmp_path)
    assert depth_and_full("\n".join(out)) == FILL_STATES
    assert read(tmp_path / "first.txt") == "0 0 \n1 0 \n"
    assert read(tmp_path / "second.txt") == "overrun\n2 0 \n"
    s = hal.samplers[0]
    # 50 ticks: 3 rows, 47 dropped; then 50 more: 2 rows, 48 dropped
    assert s.overruns.value == 47 + 48 == s.overrun_count
    assert s.rows_waiting == 2


@pytest.mark.linuxcnc("halrun")
def test_a_small_fifo_under_halrun(shared_dir):
    theirs = run_halrun(FILL, shared_dir)
    assert depth_and_full(theirs) == FILL_STATES
    assert read(os.path.join(shared_dir, "first.txt")) == "0 0 \n1 0 \n"
    assert read(os.path.join(shared_dir, "second.txt")) == "overrun\n2 0 \n"


# -- the FIFO, tick by tick ---------------------------------------------------------------

def sampler_hal(depth=4, cfg="fs", period_ns=1_000_000):
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text(f"loadrt threads name1=servo period1={period_ns}\n"
                 f"loadrt sampler depth={depth} cfg={cfg}\naddf sampler.0 servo\nstart\n")
    return cmd.hal, cmd.hal.samplers[0]


def state(s):
    return s.curr_depth.value, s.full.value, s.overruns.value


def test_full_overrun_and_curr_depth_tick_by_tick():
    hal, s = sampler_hal(depth=4)
    seen = []
    for _ in range(5):
        hal.advance(0.001)
        seen.append(state(s))
    # three rows fit in depth 4; full is set by the first sample dropped, and
    # curr-depth is then depth
    assert seen == [(1, False, 0), (2, False, 0), (3, False, 0), (4, True, 1), (4, True, 2)]
    assert s.read().shape == (3, 3)
    hal.advance(0.001)
    # one row, written at the last slot: in wrapped to 0, out is 3, and LinuxCNC's
    # count (in - out + depth - 1) is 0
    assert state(s) == (0, False, 2) and s.rows_waiting == 1
    s.read()
    for _ in range(10):  # round and round the ring, read as it goes
        hal.advance(0.001)
        assert len(s.read()) == 1
    assert s.rows_waiting == 0 and s.overrun_count == 2


def test_curr_depth_is_linuxcncs_count_after_a_wrap():
    hal, s = sampler_hal(depth=4)
    hal.advance(0.003)                       # rows 0 1 2: in = 3
    s.read(2)                                # out = 2
    hal.advance(0.001)                       # in wraps to 0: 2 rows
    assert s.rows_waiting == 2 and s.curr_depth.value == 1   # LinuxCNC's: in - out + depth - 1
    hal.advance(0.001)                       # 3 rows: full, but full is not yet set
    assert s.rows_waiting == 3 and state(s) == (2, False, 0)
    hal.advance(0.001)
    assert state(s) == (4, True, 1)
    assert s.read()[:, 0].tolist() == [2, 3, 4]


def test_a_fifo_of_depth_1_holds_nothing():
    hal, s = sampler_hal(depth=1)
    hal.advance(0.005)
    assert state(s) == (1, True, 5) and s.rows_waiting == 0


def test_enable_false_takes_no_sample():
    hal, s = sampler_hal(depth=10)
    hal.setp("sampler.0.enable", "FALSE")
    hal.advance(0.005)
    assert s.rows_waiting == 0 and state(s) == (0, False, 0)
    hal.setp("sampler.0.enable", "TRUE")
    hal.advance(0.002)
    hal.setp("sampler.0.enable", "FALSE")
    hal.advance(0.003)
    times, rows = s.read(times=True)
    assert rows[:, 0].tolist() == [0, 1]     # sample numbers count the rows taken
    assert times.tolist() == [6_000_000, 7_000_000]


def test_sample_num_and_overruns_are_io_pins_that_the_function_leaves_or_counts():
    hal, s = sampler_hal(depth=2)
    hal.setp("sampler.0.sample-num", "100")  # LinuxCNC 2.9 never writes it
    hal.setp("sampler.0.overruns", "-7")
    hal.advance(0.003)
    assert s.sample_num.value == 100
    assert s.overruns.value == -7 + 2 and s.overrun_count == 2
    assert s.read()[:, 0].tolist() == [0]


# -- the reader API -----------------------------------------------------------------------

def test_read_returns_the_rows_in_order_with_their_hal_times():
    hal, s = sampler_hal(depth=8, cfg="fbsu")
    expected = []
    for k in range(20):
        hal.setp("sampler.0.pin.0", str(k / 4))
        hal.setp("sampler.0.pin.1", "TRUE" if k % 3 == 0 else "FALSE")
        hal.setp("sampler.0.pin.2", str(-k))
        hal.setp("sampler.0.pin.3", str(4_000_000_000 + k))
        hal.advance(0.001)
        expected.append(([k, k / 4, float(k % 3 == 0), -k, 4_000_000_000 + k], (k + 1) * 1_000_000))
        if k % 5 == 4:  # four or five rows at a time, through the ring's wrap
            assert s.rows_waiting == 5
            first = s.read(max_rows=2, times=True)
            rest = s.read(times=True)
            times = np.concatenate([first[0], rest[0]])
            rows = np.concatenate([first[1], rest[1]])
            assert rows.tolist() == [e[0] for e in expected]
            assert times.tolist() == [e[1] for e in expected] and times.dtype == np.int64
            assert rows.dtype == np.float64 and rows.shape == (5, 5)
            expected = []
    assert s.rows_waiting == 0
    empty = s.read()
    assert empty.shape == (0, 5)
    with pytest.raises(ValueError):
        s.read(max_rows=-1)


def test_batched_and_tick_by_tick_runs_sample_the_same():
    results = []
    for batch in (True, False):
        cmd = Halcmd(out=lambda s: None)
        cmd.hal.batch = batch
        cmd.run_text("loadrt threads name1=fast period1=50000 name2=servo period2=1000000\n"
                     "loadrt sampler depth=500,500 cfg=f,f\nloadrt siggen\n"
                     "addf sampler.0 fast\naddf siggen.0.update servo\naddf sampler.1 servo\n"
                     "net wave siggen.0.sine sampler.0.pin.0 sampler.1.pin.0\nstart\n")
        cmd.hal.advance(0.01)
        results.append([s.read(times=True) for s in cmd.hal.samplers])
    for (t1, r1), (t2, r2) in zip(*results):
        assert np.array_equal(t1, t2) and np.array_equal(r1, r2)
    (fast_t, fast_rows), (servo_t, servo_rows) = results[0]
    assert len(fast_t) == 200 and len(servo_t) == 10
    # the fast thread's tick at a servo instant comes first: it sees the wave before
    # that servo tick's update
    assert fast_rows[20, 1] == servo_rows[0, 1] and fast_rows[19, 1] == 0.0 != servo_rows[0, 1]


# -- halsampler ---------------------------------------------------------------------------

def test_halsampler_with_n_returns_at_the_tick_of_its_last_sample(tmp_path):
    hal, out = run_ours("""\
        loadrt threads name1=servo period1=1000000
        loadrt sampler depth=100 cfg=f
        addf sampler.0 servo
        setp sampler.0.pin.0 0.25
        start
        loadusr -w halsampler -t -n 250 out.txt
        show pin sampler.0
    """, cwd=tmp_path)
    lines_ = read(tmp_path / "out.txt").splitlines()
    assert lines_ == [f"{k} 0.250000 " for k in range(250)]
    assert hal.time_ns == 250_000_000      # the 250th sample's tick
    assert hal.samplers[0].overruns.value == 0  # it kept up with a FIFO smaller than -n
    assert "halsampler0" not in hal.components  # gone with the program, as hal_exit does


def test_halsampler_prints_to_halcmds_output_and_stops_with_the_hal(tmp_path):
    hal, out = run_ours("""\
        loadrt threads name1=servo period1=1000000
        loadrt sampler depth=100 cfg=bu
        addf sampler.0 servo
        setp sampler.0.pin.1 0x10
        start
        loadusr halsampler
        loadusr -w sleep 0.0035
        setp sampler.0.pin.0 1
        loadusr -w sleep 0.002
    """, cwd=tmp_path)
    assert sample_lines(out) == ["0 16 "] * 3 + ["1 16 "] * 2
    assert not any(u.alive for u in hal.users)
    assert "halsampler0" not in hal.components


def test_halsampler_in_the_background_writes_its_file_as_the_hal_runs(tmp_path):
    cmd = Halcmd(out=lambda s: None)
    os.chdir(tmp_path)
    cmd.run_text("loadrt threads name1=servo period1=1000000\nloadrt sampler depth=50 cfg=s\n"
                 "addf sampler.0 servo\nstart\nloadusr halsampler -t bg.txt\n")
    assert "halsampler0" in cmd.hal.components
    cmd.hal.advance(0.1)
    cmd.hal.close()
    rows = read(tmp_path / "bg.txt").splitlines()
    assert rows == [f"{k} 0 " for k in range(100)]


def test_halsampler_reads_the_channel_it_is_given(tmp_path):
    hal, out = run_ours("""\
        loadrt threads name1=servo period1=1000000
        loadrt sampler depth=10,10 cfg=f,ss
        addf sampler.0 servo
        addf sampler.1 servo
        setp sampler.1.pin.0 -3
        setp sampler.1.pin.1 12
        start
        loadusr -w halsampler -c1 -n 2
        loadusr -w halsampler -c 1 -t -n 1
    """, cwd=tmp_path)
    # the second starts at sample 2, not 0: 'overrun' first
    assert sample_lines(out) == ["-3 12 ", "-3 12 ", "overrun", "2 -3 12 "]


def test_halsampler_formats_values_as_its_printf_does():
    rows = np.array([[0, 1.5, 1, -7, 4294967295.0],
                     [1, -0.0000004, 0, 2147483647, 0],
                     [3, math.inf, 1, -2147483648, 1],
                     [4, -math.inf, 0, 0, 2],
                     [5, math.nan, 0, 0, 3],
                     [6, -math.nan, 0, 0, 4],
                     [7, 1e20, 0, 0, 5],
                     [2**31, 0.1, 0, 0, 6]])
    text, expected = lines(rows, ["float", "bit", "s32", "u32"], True, 0)
    assert text == ["0 1.500000 1 -7 4294967295 ",
                    "1 -0.000000 0 2147483647 0 ",
                    "overrun",
                    "3 inf 1 -2147483648 1 ",
                    "4 -inf 0 0 2 ",
                    "5 nan 0 0 3 ",
                    "6 -nan 0 0 4 ",
                    "7 100000000000000000000.000000 0 0 5 ",
                    "overrun",
                    "-2147483648 0.100000 0 0 6 "]   # %d of an unsigned count, as its C
    assert expected == 2**31 + 1


def test_halsampler_options_as_its_c_parses_them():
    o = Options(["-t", "-c", "3", "-n5", "f.txt"])
    assert (o.tag, o.channel, o.count, o.filename) == (True, 3, 5, "f.txt")
    o = Options([])
    assert (o.tag, o.channel, o.count, o.filename) == (False, 0, -1, None)
    for argv, word in ((["-c", "8"], "invalid channel number '8'"), (["-cx"], "invalid channel"),
                       (["-n", "-1"], "invalid sample count"), (["-q"], "unknown option 'q'"),
                       (["a", "b"], "At most one filename"), (["-n"], "-n needs a number")):
        with pytest.raises(HalError, match=re.escape(word)):
            Options(argv)


@pytest.mark.parametrize("text, message", [
    ("loadrt threads name1=servo period1=1000000\nloadrt sampler depth=10 cfg=f\nstart\n"
     "loadusr -w halsampler -n 3\n", "sampler.0 is in no thread"),
    ("loadrt threads name1=servo period1=1000000\nloadrt sampler depth=10 cfg=f\n"
     "addf sampler.0 servo\nloadusr -w halsampler -n 3\n", "not started"),
    ("loadrt threads name1=servo period1=1000000\nloadrt sampler depth=10 cfg=f\n"
     "addf sampler.0 servo\nsetp sampler.0.enable 0\nstart\nloadusr -w halsampler -n 3\n",
     "sampler.0.enable is FALSE"),
    ("loadrt threads name1=servo period1=1000000\nloadrt sampler depth=10 cfg=f\n"
     "addf sampler.0 servo\nstart\nloadusr -w halsampler\n", "without -n COUNT never returns"),
    ("loadrt sampler depth=10 cfg=f\nloadusr -w halsampler -c 1 -n 1\n", "no sampler.1"),
    ("loadusr -w halsampler -n 1\n", "no sampler.0"),
    ("loadrt sampler depth=10 cfg=f\nloadusr -w halsampler -x\n", "unknown option 'x'"),
])
def test_halsampler_errors_are_clear_where_linuxcnc_would_wait_for_ever(tmp_path, text, message):
    with pytest.raises(HalFileError, match=re.escape(message)):
        run_ours(text, cwd=tmp_path)


# -- bad arguments ------------------------------------------------------------------------

@pytest.mark.parametrize("args, message", [
    ("depth=4 cfg=fx", "unknown type 'x', must be F, B, U, or S"),
    ("depth=4 cfg=l", "unknown type 'l'"),
    ("depth=4,4 cfg=f", "differ in length"),
    ("depth=4 cfg=f,b", "differ in length"),
    ("depth=0 cfg=f", "depth=0 for sampler.0"),
    ("depth=4,-2 cfg=f,f", "depth=-2 for sampler.1"),
    ("depth=four cfg=f", "'four' of sampler.0 is not a number"),
    ("depth=4", "no channels specified"),
    ("cfg=f", "no channels specified"),
    ("depth=4 cfg=", "no channels specified"),
    ("depth=4,4 cfg=f,", "empty cfg string"),
    ("depth=4 cfg=" + "f" * 22, "more than 21 items"),
    (" ".join(["depth=" + ",".join(["2"] * 9), "cfg=" + ",".join(["f"] * 9)]),
     "can only take 8 arguments"),
    ("depth=4 cfg=f count=2", "unknown module argument 'count'"),
    ("depth=100000000 cfg=ffff", "too large"),
])
def test_bad_module_arguments_are_clear_errors(args, message):
    cmd = Halcmd(out=lambda s: None)
    with pytest.raises(HalFileError, match=re.escape(message)):
        cmd.run_text(f"loadrt sampler {args}\n")
    assert "sampler" not in cmd.hal.components and not cmd.hal.pins


def test_the_largest_configurations_load():
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text("loadrt sampler depth=" + ",".join(["3"] * 8) + " cfg=" + ",".join(["f" * 21] * 8))
    assert len(cmd.hal.samplers) == 8 and len(cmd.hal.samplers[7].pins) == 21
    assert cmd.hal.pin("sampler.7.pin.20").type == "float"
    with pytest.raises(HalFileError, match="already loaded"):
        cmd.run_text("loadrt sampler depth=4 cfg=f\n")


def test_the_c_functions_check_their_arguments():
    bad = -lib.DK_BAD_ARGUMENT
    s = ffi.new("dk_sampler *")
    rows, times = ffi.new("double[]", 8), ffi.new("int64_t[]", 4)
    assert lib.dk_sampler_init(ffi.NULL, b"f", 4, rows, times) == bad
    assert lib.dk_sampler_init(s, ffi.NULL, 4, rows, times) == bad
    assert lib.dk_sampler_init(s, b"f", 4, ffi.NULL, times) == bad
    assert lib.dk_sampler_init(s, b"f", 4, rows, ffi.NULL) == bad
    assert lib.dk_sampler_init(s, b"f", 0, rows, times) == bad
    assert lib.dk_sampler_init(s, b"", 4, rows, times) == bad
    assert lib.dk_sampler_init(s, b"fz", 4, rows, times) == bad and s.n_pins == 0
    assert lib.dk_sampler_init(s, b"f" * 22, 4, rows, times) == bad
    assert lib.dk_sampler_init(s, b"F", 4, rows, times) == 1
    assert s.types[0] == lib.DK_SAMPLER_FLOAT
    # the function: every pin pointer is needed
    assert lib.dk_sampler_funct(ffi.NULL, 0, 1000) == bad
    assert lib.dk_sampler_funct(s, 0, 1000) == bad
    cells = {name: ffi.new(kind) for name, kind in (("enable", "_Bool *"), ("full", "_Bool *"),
                                                     ("curr_depth", "int32_t *"),
                                                     ("overruns", "int32_t *"),
                                                     ("sample_num", "int32_t *"))}
    for name, cell in cells.items():
        setattr(s, name, cell)
    assert lib.dk_sampler_funct(s, 0, 1000) == bad  # pin.0 still NULL
    value = ffi.new("double *", 2.5)
    s.f[0] = value
    cells["enable"][0] = True
    assert lib.dk_sampler_funct(s, 7, 1000) == 0
    assert lib.dk_sampler_rows(s) == 1
    s.types[0] = 9
    assert lib.dk_sampler_funct(s, 8, 1000) == bad
    s.types[0] = lib.DK_SAMPLER_FLOAT
    s.write_at = 4
    assert lib.dk_sampler_funct(s, 8, 1000) == bad and lib.dk_sampler_rows(s) == bad
    s.write_at = 1
    # reading
    out, stamps = ffi.new("double[]", 2), ffi.new("int64_t[]", 1)
    assert lib.dk_sampler_rows(ffi.NULL) == bad
    assert lib.dk_sampler_read(ffi.NULL, out, stamps, 1) == bad
    assert lib.dk_sampler_read(s, ffi.NULL, stamps, 1) == bad
    assert lib.dk_sampler_read(s, out, stamps, -1) == bad
    assert lib.dk_sampler_read(s, ffi.NULL, ffi.NULL, 0) == 0
    assert lib.dk_sampler_read(s, out, ffi.NULL, 5) == 1 and list(out) == [0.0, 2.5]
    assert lib.dk_sampler_read(s, out, stamps, 5) == 0
