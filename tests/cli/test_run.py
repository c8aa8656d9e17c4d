"""deltakins run: a program through the HAL of configs/sim.ini (the virtual robot)."""
import csv
import subprocess
import sys

import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins.config import Ini
from deltakins.run import run_program

SIM = ROOT / "configs" / "sim.ini"


def test_run_writes_the_trace_the_architecture_names(tmp_path):
    trace = tmp_path / "t.csv"
    s = run_program(ROOT / "gcode" / "standard_cycle.ngc", SIM, trace=str(trace))
    with open(trace) as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0])[:13] == ["t", "x", "y", "z", "j0", "j1", "j2", "fb_j0", "fb_j1", "fb_j2",
                                  "fb_x", "fb_y", "fb_z"]
    data = np.array([[float(r[k]) for k in ("t", "x", "y", "z", "j0", "j1", "j2", "fb_j0", "fb_j1",
                                            "fb_j2", "fb_x", "fb_y", "fb_z")] for r in rows])
    t = data[:, 0]
    np.testing.assert_allclose(np.diff(t), 0.001, atol=1e-9)  # one row per servo period
    robot = dk.Delta.from_ini(SIM)
    # the commanded joints are the inverse kinematics of the commanded tool points
    np.testing.assert_allclose(data[:, 4:7], robot.inverse(data[:, 1:4]), atol=1e-5)
    # the virtual robot follows exactly: the fed-back pose is the commanded one
    np.testing.assert_allclose(data[:, 7:10], data[:, 4:7], atol=1e-12)
    np.testing.assert_allclose(data[:, 10:13], data[:, 1:4], atol=1e-5)
    assert s.duration == pytest.approx(t[-1]) and s.max_path_error < 1e-9
    assert (s.peak_joint_speed[:3] <= 250.0 * 1.01).all()
    # the vacuum: on at the pick, off at the place, three times
    assert [(pin, on) for _, pin, on in s.outputs] == [("motion.digital-out-00", True),
                                                       ("motion.digital-out-00", False)] * 3


def test_run_command_line(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "deltakins", "run", *args],
                              capture_output=True, text=True, cwd=ROOT)
    ok = run("gcode/adept_cycle.ngc")
    assert ok.returncode == 0 and "s of motion" in ok.stdout and "peak joint speeds" in ok.stdout
    out = tmp_path / "p.ngc"
    out.write_text("G21\nG0 X0 Y0 Z-1000\nG1 Z-2500 F600\nM2\n")
    proc = run(str(out))
    assert proc.returncode == 1, proc.stderr
    assert f"{out}:3: " in proc.stderr and "refused, nothing was sent" in proc.stderr
    bad = tmp_path / "b.ngc"
    bad.write_text("G21\nG1 X1 X2\nM2\n")
    proc = run(str(bad))
    assert proc.returncode == 2 and proc.stderr.startswith(f"{bad}:2: ")


def test_a_program_that_fails_its_check_never_reaches_the_hal(tmp_path, monkeypatch):
    """No HAL is made for it to run in, and the one its machine's wiring was read from
    (for its kinematics module's pins, before the check) is never started: it is
    closed as the run is refused."""
    from deltakins import run as run_module
    from deltakins.run import Refused

    prog = tmp_path / "table.ngc"  # the move goes down into the table of configs/sim.ini
    prog.write_text("G21 G90\nG0 X0 Y0 Z-1000\nG1 X100 Y0 Z-1260 F6000\nM2\n")
    built = []
    monkeypatch.setattr(run_module, "Hal", lambda: built.append(1) or pytest.fail("HAL built"))
    with pytest.raises(Refused) as exc:
        run_program(prog, SIM)
    assert exc.value.violations and all(v.line == 3 for v in exc.value.violations)
    assert not built


@pytest.mark.parametrize("config, record", [(SIM, False), (SIM, True),
                                            (ROOT / "configs" / "parport.ini", False)])
def test_a_run_wires_its_machine_once(tmp_path, monkeypatch, config, record):
    """The HAL a run reads its kinematics from is the one it runs: each HAL file is run
    once, not once for the kinematics and again for the run, a recording run's too
    (the virtual robot reads what the run asks of it as the threads start); and the
    run is, to the last digit of its trace and its recording's size, the one that
    wires the machine a second time."""
    from deltakins.hal import halcmd
    from deltakins.pipeline import Machine
    from deltakins.run import halfiles

    ran = []
    run_file = halcmd.Halcmd.run_file
    monkeypatch.setattr(halcmd.Halcmd, "run_file",
                        lambda self, path, *a, **k: ran.append(path) or run_file(self, path, *a, **k))
    program = ROOT / "gcode" / "conveyor_pick.ngc"
    once, twice = tmp_path / "once.csv", tmp_path / "twice.csv"
    rrds = [tmp_path / "once.rrd", tmp_path / "twice.rrd"] if record else [None, None]
    first = run_program(program, config, trace=str(once), rrd=rrds[0] and str(rrds[0]))
    files = halfiles(Ini.read(config))
    assert sorted(ran) == sorted(files)
    ran.clear()
    from_config = Machine.from_config.__func__
    monkeypatch.setattr(Machine, "from_config", classmethod(
        lambda cls, c, **kw: from_config(cls, c, **{**kw, "hal_options": None})))
    second = run_program(program, config, trace=str(twice), rrd=rrds[1] and str(rrds[1]))
    assert sorted(ran) == sorted(files * 2)
    assert once.read_text() == twice.read_text()
    if record:  # (the same frames: rerun's file holds times of its own, not the same bytes)
        from support.rrd import column, entities

        a, b = entities(rrds[0]), entities(rrds[1])
        assert sorted(a) == sorted(b)
        for path, component in (("/robot/platform", "Points3D:positions"),
                                ("/robot/arms/upper", "LineStrips3D:strips")):
            assert column(a[path], component) == column(b[path], component)
            assert len(column(a[path], component)[0]) > 100  # the frames are there
    assert (first.outputs, first.steps, first.duration) == (second.outputs, second.steps,
                                                            second.duration)


def test_a_hal_file_that_drops_enable_aborts_the_run(tmp_path):
    # a machine whose enable is wired to a signal held off: the run stops at once
    hal = tmp_path / "off.hal"
    wiring = (ROOT / "hal" / "sim.hal").read_text()
    hal.write_text(wiring + "net machine-on motion.enable\nsets machine-on 0\n")
    ini = tmp_path / "off.ini"
    ini.write_text(SIM.read_text().replace("HALFILE = sim.hal", f"HALFILE = {hal}"))
    s = run_program(ROOT / "gcode" / "standard_cycle.ngc", ini)
    assert s.aborted and "motion.enable" in s.aborted and s.samples == 0


PARPORT = ROOT / "configs" / "parport.ini"


def decode_steps(writes, step_bit, dir_bit, base=0x378):
    """Steps counted from the data register's writes alone: a rising edge of the step
    bit is one step, down when the direction bit is high (stepgen's dir: TRUE in reverse)."""
    count, level = 0, 0
    for _, address, value in writes:
        if address != base:
            continue
        step, down = value >> step_bit & 1, value >> dir_bit & 1
        if step and not level:
            count += -1 if down else 1
        level = step
    return count


def test_the_parport_machine_steps_the_joints_to_the_program(tmp_path):
    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-1000\nG1 X30 Y-20 Z-990 F6000\nG1 X-10 Z-1010\nM2\n")
    trace = tmp_path / "t.csv"
    s = run_program(prog, PARPORT, trace=str(trace))
    assert s.aborted is None
    ini = Ini.read(PARPORT)
    robot = dk.Delta.from_ini(ini)
    regs = s.hal.parports[0].regs
    # LinuxCNC's standard pinout: joint 0 step 3 / dir 2, 1: 5 / 4, 2: 7 / 6 (bit = pin - 2)
    steps = [decode_steps(regs.writes, step - 2, dirn - 2) for step, dirn in ((3, 2), (5, 4), (7, 6))]
    scale = [ini.number(f"JOINT_{j}", "SCALE") for j in range(3)]
    assert steps == [s.hal.pins[f"stepgen.{j}.counts"].value for j in range(3)] == s.steps[:3]
    end = robot.inverse([-10.0, -20.0, -1010.0])
    start = np.zeros(3)  # home
    np.testing.assert_allclose(np.array(steps) / scale + start, end, atol=1.0 / min(scale))
    rows = np.genfromtxt(trace, delimiter=",", names=True)
    ferror = np.abs(np.stack([rows[f"j{j}"] - rows[f"fb_j{j}"] for j in range(3)], axis=1))
    assert ferror.max() < ini.number("JOINT_0", "FERROR")
    assert len(rows) == round(s.duration / 0.001)


def test_a_following_error_beyond_ferror_aborts_the_run(tmp_path):
    # the stepgens' acceleration far below what the planner commands: they fall behind
    text = PARPORT.read_text().replace("STEPGEN_MAXACCEL = 3000.0", "STEPGEN_MAXACCEL = 100.0")
    ini = tmp_path / "slow.ini"
    ini.write_text(text.replace("HALFILE = parport.hal", f"HALFILE = {ROOT / 'hal' / 'parport.hal'}"))
    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-1000\nG1 X100 Z-1000 F12000\nM2\n")
    s = run_program(prog, ini)
    assert s.aborted and "following error" in s.aborted and "beyond its limit" in s.aborted
    joint = int(s.aborted.split()[1])
    assert s.hal.pins[f"joint.{joint}.f-errored"].value
    assert s.max_following_error[joint] > s.hal.pins[f"joint.{joint}.f-error-lim"].value >= 0.1


def test_a_config_error_is_bad_input_with_its_line(tmp_path):
    ini = tmp_path / "x.ini"
    ini.write_text(SIM.read_text().replace("HALFILE = sim.hal", "HALFILE = nothere.hal"))
    line = next(k for k, text in enumerate(ini.read_text().splitlines(), 1) if "nothere" in text)
    proc = subprocess.run([sys.executable, "-m", "deltakins", "run", "gcode/standard_cycle.ngc",
                           "--config", str(ini)], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and proc.stderr.startswith(f"{ini}:{line}: ")
    assert "nothere.hal not found" in proc.stderr
