"""The deltakins command on hostile motmod arguments, io and part-sensor lines, as a
user runs it (tests/support/hostile.py: a subprocess, bounded in time and memory, no
traceback): FILE:LINE errors with exit 2, faults with exit 1, never a hang."""
import pytest
from support.hostile import config, deltakins, expect, program

GOOD = "G21 G90\nG0 X0 Y0 Z-900\nG1 X10 F3000\nM2\n"


@pytest.mark.parametrize("args, words", [
    ("num_dio=65", "motmod: MOTION: num_dio is 65, must be between 1 and 64"),
    ("num_dio=-1", "motmod: MOTION: num_dio is -1, must be between 1 and 64"),
    ("num_aio=99999999999999999999", "motmod: MOTION: num_aio is 99999999999999999999"),
    ("num_dio=nan", "motmod: `nan' invalid for parameter `num_dio=nan'"),
    ("num_joints=0", "motmod: MOTION: num_joints is 0, must be between 1 and 16"),
    ("num_extrajoints=2", "deltakins' motion has no extra joints"),
    ("base_period_nsec=2000000", "base_period_nsec=2000000 is longer than the servo period"),
    ("colour=red", "motmod: Unknown parameter `colour=red'"),
])
def test_bad_motmod_arguments_are_the_hal_files_line(tmp_path, args, words):
    """[EMCMOT]EMCMOT = motmod ARGS: refused at sim.hal's loadrt line, before anything
    runs (check and run alike: check wires the machine as run does)."""
    ini = config(tmp_path, {"EMCMOT": {"EMCMOT": f"motmod {args}"}})
    p = program(tmp_path, GOOD)
    for command in ("check", "run") if args == "num_dio=65" else ("check",):
        r = deltakins(command, p, "--config", ini, timeout=120)
        # at sim.hal's loadrt [EMCMOT]EMCMOT line
        lines = (tmp_path / "sim.hal").read_text().splitlines()
        line = 1 + next(k for k, text in enumerate(lines) if text.startswith("loadrt [EMCMOT]EMCMOT"))
        expect(r, 2, f"{tmp_path / 'sim.hal'}:{line}: ", words)


def test_more_inputs_and_outputs_take_no_time(tmp_path):
    """num_dio=64 num_aio=64: the program runs as with the default 4."""
    ini = config(tmp_path, {"EMCMOT": {"EMCMOT": "motmod num_dio=64 num_aio=64"}})
    r = deltakins("run", program(tmp_path, GOOD), "--config", ini, timeout=120)
    expect(r, 0, "outputs switched: 0")


@pytest.mark.parametrize("lines, status, words", [
    ("loadusr io\nloadusr io\n", 2, ":2: io: component 'iocontrol' is loaded already"),
    ("loadusr -w io\n", 2, ":1: loadusr -w io: io runs until the HAL closes"),
    ("loadusr io --help\n", 2, ":1: io: unknown argument '--help'"),
    ("loadrt partsensor\nsetp partsensor.0.first nan\n", 2, ":2: value 'nan' is not a finite number"),
    ("loadrt partsensor count=0\n", 2, ":1: partsensor: count=0"),
    ("loadrt partsensor count=100000000\n", 2, ":1: the HAL is full"),
    ("loadrt partsensor\nsetp partsensor.0.out 1\n", 2, ":2: pin 'partsensor.0.out' is not writable"),
    ("loadrt threads name1=t period1=1000000\nloadrt partsensor\naddf partsensor.0 t\n"
     "setp partsensor.0.hold -1\nstart\nloadusr -w sleep 1\n", 1,
     "fault: partsensor.0: first 0.0, interval 0.0, hold -1.0 s"),
    ("loadrt threads name1=t period1=1000000\nloadrt partsensor\naddf partsensor.0 t\n"
     "setp partsensor.0.first 1e300\nsetp partsensor.0.interval 1e300\nstart\n"
     "loadusr -w sleep 2\ngetp partsensor.0.parts\n", 0, "0"),
])
def test_io_and_part_sensor_lines(tmp_path, lines, status, words):
    path = tmp_path / "io.hal"
    path.write_text(lines)
    r = deltakins("hal", path, timeout=60)
    expect(r, status, words)
    if status == 2:
        assert r.stderr.startswith(f"{path}:")


def test_a_long_simulated_wait_of_the_part_sensor_is_bounded(tmp_path):
    """A part sensor ticking for an hour of simulated time: seconds of wall clock, in
    bounded memory (the subprocess's address space is limited), a part every second."""
    path = tmp_path / "hour.hal"
    path.write_text("loadrt threads name1=t period1=1000000\nloadrt partsensor\n"
                    "addf partsensor.0 t\nsetp partsensor.0.first 0.5\n"
                    "setp partsensor.0.interval 1\nsetp partsensor.0.hold 0.25\nstart\n"
                    "loadusr -w sleep 3600\ngetp partsensor.0.parts\ngetp partsensor.0.missed\n")
    r = deltakins("hal", path, timeout=60, memory=2 * 2**30)
    expect(r, 0)
    assert r.stdout.split() == ["3600", "3600"]
