"""Hostile programs, outputs and signals for check, run and preview: each case ends with
a clear error or a clean abort, in bounded time and memory, the inputs untouched and
no output file left half-written."""
from __future__ import annotations

import csv
import signal
import time
from pathlib import Path

import pytest

from support.hostile import ROOT, SIM, config, deltakins, digests, expect, program, start

GOOD = "G21 G90 G64 P1\nG0 X0 Y0 Z-900\nG1 X100 F6000\nG1 Y100\nG0 X0 Y0\nM2\n"


def _rows(path: Path):
    with open(path, newline="") as fh:
        return list(csv.reader(fh))


# -- outputs never write over inputs -----------------------------------------------------

@pytest.mark.parametrize("what", ["program", "config", "halfile", "subroutine"])
def test_an_output_naming_an_input_is_refused_and_the_input_kept(tmp_path, what):
    (tmp_path / "lift.ngc").write_text("o<lift> sub\nG91 G0 Z10\nG90\no<lift> endsub\nM2\n")
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\no<lift> call\nM2\n")
    ini = config(tmp_path)
    target = {"program": prog, "config": ini, "halfile": tmp_path / "sim.hal",
              "subroutine": tmp_path / "lift.ngc"}[what]
    before = digests([prog, ini, tmp_path / "sim.hal", tmp_path / "lift.ngc"])
    p = deltakins("run", prog, "--config", ini, "--trace", target)
    expect(p, 2, f"{target}", "input of this run")
    assert digests(before) == before
    assert not list(tmp_path.glob(".*.part"))  # no temporary file left behind


def test_the_gtkw_beside_a_vcd_cannot_be_an_output_or_an_input(tmp_path):
    prog = program(tmp_path, GOOD)
    ini = config(tmp_path, base=ROOT / "configs" / "parport.ini")
    p = deltakins("run", prog, "--config", ini, "--vcd", tmp_path / "w.gtkw")
    expect(p, 2, "w.gtkw", "two outputs cannot share one file")
    assert not (tmp_path / "w.gtkw").exists()
    p = deltakins("run", prog, "--config", ini, "--vcd", tmp_path / "w.vcd", "--trace", tmp_path / "w.vcd")
    expect(p, 2, "two outputs cannot share one file")


def test_an_output_in_a_missing_folder_is_bad_input(tmp_path):
    prog = program(tmp_path, GOOD)
    p = deltakins("run", prog, "--trace", tmp_path / "nowhere" / "t.csv")
    expect(p, 2, "nowhere")


def test_a_refused_run_leaves_the_previous_trace(tmp_path):
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG1 Z-3000 F600\nM2\n")
    trace = tmp_path / "t.csv"
    trace.write_text("previous\n")
    p = deltakins("run", prog, "--trace", trace)
    expect(p, 1, f"{prog}:3:")
    assert trace.read_text() == "previous\n"


def test_two_runs_writing_one_trace_leave_one_whole_trace(tmp_path):
    prog = program(tmp_path, GOOD)
    trace = tmp_path / "t.csv"
    runs = [start("run", prog, "--trace", trace) for _ in range(2)]
    for r in runs:
        r.communicate(timeout=120)
        assert r.returncode == 0
    single = tmp_path / "single.csv"
    expect(deltakins("run", prog, "--trace", single), 0)
    assert trace.read_bytes() == single.read_bytes()


# -- signals -------------------------------------------------------------------------------

@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_mid_run_ends_it_cleanly_and_keeps_the_previous_output(tmp_path, sig, status):
    # a dwell of 58 simulated minutes ([TRAJ]MAX_PROGRAM_TIME is an hour): the run
    # writes 3.5 million trace rows, seconds after its first are written
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG4 P3500\nG1 X100 F600\nM2\n")
    trace = tmp_path / "t.csv"
    trace.write_text("previous\n")
    r = start("run", prog, "--trace", trace)
    deadline = time.monotonic() + 30
    while not _writing(tmp_path) and time.monotonic() < deadline and r.poll() is None:
        time.sleep(0.05)  # until the run is well into its motion, writing the trace
    assert r.poll() is None, "the run ended before it could be interrupted"
    r.send_signal(sig)
    out, err = r.communicate(timeout=60)
    assert r.returncode == status, err
    assert "Traceback" not in err
    assert "interrupted" in err or "terminated" in err
    assert f"{trace} kept as it was" in err
    assert trace.read_text() == "previous\n"
    assert not list(tmp_path.glob(".*.part"))


def _writing(folder: Path) -> bool:
    """A run's trace, still a temporary file (outputs.claim's .NAME.part), has rows."""
    return any(part.stat().st_size > 100_000 for part in folder.glob(".*.part"))


def test_runs_killed_at_random_moments_leave_no_file_or_a_whole_one(tmp_path):
    import random

    prog = program(tmp_path, GOOD.replace("M2", "G4 P60\nM2"))
    whole = tmp_path / "whole.csv"
    expect(deltakins("run", prog, "--trace", whole), 0)
    rng = random.Random(13)
    for k in range(6):
        trace = tmp_path / f"t{k}.csv"
        r = start("run", prog, "--trace", trace)
        time.sleep(rng.uniform(0.0, 1.5))
        r.send_signal(rng.choice([signal.SIGINT, signal.SIGTERM, signal.SIGKILL]))
        r.communicate(timeout=60)
        if trace.exists():
            assert trace.read_bytes() == whole.read_bytes()
        assert "Traceback" not in (r.stderr.read() if r.stderr and not r.stderr.closed else "")


# -- resource bounds --------------------------------------------------------------------

@pytest.mark.parametrize("body, line", [
    ("G4 P100000\n", 3),                      # 28 hours of dwell
    ("G4 P1000000000\n", 3),
    ("G1 X100 F0.0001\n", 3),                 # 100 mm at 0.0001 mm/min
    ("G2 X0 Y0 I10 P100000 F6000\n", 3),      # 100000 turns
])
@pytest.mark.parametrize("command", ["check", "run"])
def test_a_program_longer_than_the_limit_is_refused_at_its_line_at_once(tmp_path, command, body, line):
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\n" + body + "M2\n")
    t0 = time.monotonic()
    p = deltakins(command, prog, timeout=60, memory=2 * 2**30)
    expect(p, 1, f"{prog}:{line}:", "[TRAJ]MAX_PROGRAM_TIME")
    assert time.monotonic() - t0 < 30


def test_the_program_time_limit_is_the_configs(tmp_path):
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG4 P1\nG4 P1\nG4 P1\nM2\n")
    ini = config(tmp_path, {"TRAJ": {"MAX_PROGRAM_TIME": "2.5"}})
    p = deltakins("check", prog, "--config", ini)
    expect(p, 1, f"{prog}:5:", "2.5 s allowed")
    ini = config(tmp_path, {"TRAJ": {"MAX_PROGRAM_TIME": "10"}}, name="ok.ini")
    expect(deltakins("check", prog, "--config", ini), 0, "ok")


def test_a_long_dwell_and_a_many_turn_arc_run_in_bounded_memory(tmp_path):
    """Within the limit, long dwells and arcs of many turns are streamed: the run's
    memory does not grow with them (600 MB of address space is not enough to hold
    them sample by sample with their trace)."""
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG4 P120\n"
                   "G2 X0 Y0 I10 P300 F30000\nM2\n")
    trace = tmp_path / "t.csv"
    p = deltakins("run", prog, "--trace", trace, timeout=300, memory=1500 * 2**20)
    expect(p, 0)
    rows = _rows(trace)
    assert float(rows[-1][0]) > 120 + 300 * 2 * 3.14159 * 10 / 500  # the dwell and the turns


@pytest.mark.parametrize("command", ["canon", "check", "run"])
def test_an_endless_loop_stops_at_the_line_limit(tmp_path, command):
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\no1 while [1]\nG1 X1 F600\nG1 X0\n"
                   "o1 endwhile\nM2\n")
    p = deltakins(command, prog, "--max-lines", "5000", timeout=60)
    expect(p, 2, f"{prog}:", "5000")


# -- check and run agree --------------------------------------------------------------------

def test_check_verifies_the_move_from_home_as_run_does(tmp_path):
    """An obstacle between the home pose and the first point: both refuse the first
    move, with the same message at the same line."""
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-1150\nG0 X0 Y300 Z-1150\nM2\n")
    ini = config(tmp_path, extra="\n[OBSTACLE_9]\nTYPE = box\nMIN = -50 -50 -1100\nMAX = 50 50 -1000\n")
    c = deltakins("check", prog, "--config", ini)
    r = deltakins("run", prog, "--config", ini)
    expect(c, 1, f"{prog}:2:", "OBSTACLE_9")
    expect(r, 1, f"{prog}:2:", "OBSTACLE_9")
    first = [line for line in c.stdout.splitlines() if line.startswith(str(prog))]
    assert all(line in r.stderr for line in first)


def test_a_zero_inverse_time_feed_is_reported_at_its_line_by_both(tmp_path):
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG1 X10 F600\nG1 X20\nG93 G1 X40 F0\nM2\n")
    c = deltakins("check", prog)
    r = deltakins("run", prog)
    assert c.returncode == r.returncode and c.returncode in (1, 2)
    expect(c, c.returncode, f"{prog}:5:")
    expect(r, r.returncode, f"{prog}:5:")


def test_nan_feedback_aborts_the_run(tmp_path):
    """A scale of gain NaN between the command and the feedback of joint 0: the run
    aborts (exit 1) naming the joint and the time, and no trace row has a NaN."""
    hal = (ROOT / "hal" / "sim.hal").read_text().replace(
        "net j0-pos joint.0.motor-pos-cmd => joint.0.motor-pos-fb",
        "loadrt scale count=1\naddf scale.0 servo-thread\n"
        "net j0-cmd joint.0.motor-pos-cmd => scale.0.in\nnet j0-pos scale.0.out => joint.0.motor-pos-fb")
    # the gain goes from 1 to NaN half a second into the run, from a user component
    (tmp_path / "poison.py").write_text(
        "import hal, time\nc = hal.component('poison')\nc.newpin('gain', hal.HAL_FLOAT, hal.HAL_OUT)\n"
        "c['gain'] = 1.0\nc.ready()\ntime.sleep(0.5)\nc['gain'] = float('nan')\ntry:\n"
        "    while True:\n        time.sleep(1)\nexcept KeyboardInterrupt:\n    pass\n")
    (tmp_path / "nan.hal").write_text(hal + "\nloadusr -Wn poison python3 poison.py\n"
                                      "net gain poison.gain => scale.0.gain\n")
    ini = config(tmp_path, {"HAL": {"HALFILE": "nan.hal"}})
    prog = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG4 P0.4\nG1 X100 F600\nM2\n")
    trace = tmp_path / "t.csv"
    p = deltakins("run", prog, "--config", ini, "--trace", trace)
    expect(p, 1, "aborted", "joint 0")
    rows = _rows(trace)[1:]
    assert rows and all("nan" not in ",".join(r).lower() for r in rows)
    assert float(rows[-1][0]) < 1.0


def test_canon_shows_control_characters_escaped(tmp_path):
    prog = program(tmp_path, "G21\n(MSG, hi \x1b[31m red)\n(a\x07b\tc)\nM2\n")
    p = deltakins("canon", prog)
    expect(p, 0)
    assert "\x1b" not in p.stdout and "\x07" not in p.stdout
    assert 'MESSAGE(" hi \\x1b[31m red")' in p.stdout and 'COMMENT("a\\x07b\tc")' in p.stdout


def test_a_user_component_that_never_sleeps_is_stopped_in_a_run(tmp_path):
    (tmp_path / "spin.py").write_text("import hal\nc = hal.component('spin')\nc.ready()\nwhile True:\n    pass\n")
    hal = (ROOT / "hal" / "sim.hal").read_text() + "\nloadusr -W python3 spin.py\n"
    (tmp_path / "spin.hal").write_text(hal)
    ini = config(tmp_path, {"HAL": {"HALFILE": "spin.hal", "USER_TIMEOUT": "1"}})
    t0 = time.monotonic()
    p = deltakins("run", program(tmp_path, GOOD), "--config", ini, timeout=60)
    expect(p, 2, "spin.hal:", "'spin'", "without sleeping")
    assert time.monotonic() - t0 < 20


def test_a_machine_without_the_4th_axis_runs_xyz_and_refuses_a(tmp_path):
    import re

    text = re.sub(r"\[JOINT_3\].*?(?=\n#|\n\[)", "", SIM.read_text(), flags=re.S)
    ini = tmp_path / "three.ini"
    ini.write_text(text.replace("JOINTS = 4", "JOINTS = 3").replace("HALFILE = sim.hal",
                                                                   f"HALFILE = {ROOT / 'hal' / 'sim.hal'}"))
    assert "[JOINT_3]" not in ini.read_text()
    expect(deltakins("run", program(tmp_path, GOOD), "--config", ini), 0)
    turn = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nG1 A10 F600\nM2\n", "a.ngc")
    # the interpreter refuses the word, as LinuxCNC's does for an axis the machine has not
    expect(deltakins("check", turn, "--config", ini), 2, f"{turn}:3: Bad character 'a' used")


@pytest.mark.parametrize("word", ["B5", "C3"])
def test_a_word_for_an_axis_the_machine_has_not_is_refused_never_dropped(tmp_path, word):
    """sim.ini's [TRAJ]COORDINATES = XYZA: a B or C word is refused at its line by check
    and run (LinuxCNC's "Bad character"), while canon, without a machine, reads all six
    axes as LinuxCNC's standalone rs274 does."""
    prog = program(tmp_path, f"G21 G90\nG0 X0 Y0 Z-900\nG1 X10 {word} F600\nM2\n")
    for command in ("check", "run"):
        expect(deltakins(command, prog), 2, f"{prog}:3: Bad character '{word[0].lower()}' used")
    expect(deltakins("canon", prog), 0)


def test_coordinates_naming_an_axis_deltakins_has_not_are_refused(tmp_path):
    ini = config(tmp_path, {"TRAJ": {"COORDINATES": "XYZAD"}})
    expect(deltakins("check", program(tmp_path, GOOD), "--config", ini), 2,
           "[TRAJ]COORDINATES = XYZAD names 'D', no axis (LinuxCNC's are X Y Z A B C U V W)")
    # W named, but the machine's 4 joints have none for it (joint 8): its word is refused
    ini = config(tmp_path, {"TRAJ": {"COORDINATES": "XYZAW"}})
    expect(deltakins("check", program(tmp_path, "G21 G90\nG1 X1 W2 F600\nM2\n"), "--config", ini),
           2, "p.ngc:2: Bad character 'w' used")
    # B named, but the machine's 4 joints have none for it: a B word is refused
    ini = config(tmp_path, {"TRAJ": {"COORDINATES": "XYZAB"}})
    expect(deltakins("check", program(tmp_path, GOOD), "--config", ini), 0, "ok")
    expect(deltakins("check", program(tmp_path, "G21 G90\nG1 X1 B2 F600\nM2\n"), "--config", ini),
           2, "p.ngc:2: Bad character 'b' used")


def test_check_refuses_a_machine_its_stepgens_cannot_follow_as_run_does(tmp_path):
    ini = config(tmp_path, {"JOINT_0": {"MAX_VELOCITY": "700"}}, base=ROOT / "configs" / "parport.ini")
    prog = program(tmp_path, GOOD)
    c, r = deltakins("check", prog, "--config", ini), deltakins("run", prog, "--config", ini)
    expect(c, 2, "[JOINT_0]MAX_VELOCITY 700 x SCALE 80 = 56000 steps/s")
    expect(r, 2)
    assert c.stderr.strip() == r.stderr.strip()


def test_a_trace_to_a_fifo_streams_into_it_and_leaves_it_a_fifo(tmp_path):
    """A FIFO (or /dev/stdout) is written as the run goes, never replaced by a file."""
    import os
    import stat
    import threading

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()))
    reader.start()
    p = deltakins("run", program(tmp_path, GOOD), "--trace", fifo)
    reader.join(timeout=60)
    expect(p, 0)
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)
    lines = got[0].splitlines()
    assert lines[0].startswith("t,x,y,z") and len(lines) > 1000
