"""deltakins calibrate / calibrate --plan / simulate-measurements: files, exit codes
0 / 1 / 2, and the plan program as LinuxCNC and deltakins check take it."""
import subprocess
import sys

import numpy as np
import pytest
from support import linuxcnc
from support import ROOT
from support.rs274 import run_rs274

import deltakins as dk
from deltakins.calibration import read_measurements
from deltakins.calibration.poses import program_poses
from deltakins.check import check_program
from deltakins.cli import main

SIM = ROOT / "configs" / "sim.ini"


def run(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "deltakins", *map(str, args)],
                          capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def plan_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.ngc"
    assert main(["calibrate", "--plan", "24", "--config", str(SIM), "-o", str(out),
                 "--dwell", "1.5"]) == 0
    return out


def test_simulate_then_calibrate_then_run(tmp_path, capsys):
    meas, truth, out = tmp_path / "meas.csv", tmp_path / "true.ini", tmp_path / "cal.ini"
    assert main(["simulate-measurements", "--config", str(SIM), "-o", str(meas), "--poses", "60",
                 "--seed", "4", "--truth", str(truth)]) == 0
    said = capsys.readouterr().out
    assert "60 poses" in said and "mm RMS" in said
    m = read_measurements(meas)
    true = dk.Delta.from_ini(truth)
    assert len(m) == 60 and true.is_exact
    # the measured points are the true robot's, within the noise
    err = np.linalg.norm(true.forward(m.joints) - m.points, axis=1)
    assert 0.005 < np.sqrt(np.mean(err ** 2)) < 0.03
    assert main(["calibrate", str(meas), "--config", str(SIM), "-o", str(out)]) == 0
    cap = capsys.readouterr()
    for text in ("rank 24", "PLATFORM_RADIUS", "condition number", "before RMS", "after RMS",
                 "cross-validation", "std error", "[CHAIN_2]THETA_OFFSET", f"wrote {out}"):
        assert text in cap.out, text
    assert cap.err == ""  # no warnings
    robot = dk.Delta.from_ini(out)
    assert robot.is_exact
    probe = m.joints[:10] + 1.0
    assert np.abs(robot.forward(probe) - true.forward(probe)).max() < 0.05
    # the calibrated config runs (the HAL files found from the new folder)
    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90\nG1 X50 Y50 Z-1000 F6000\nG1 X-50 Z-1100\nM2\n")
    proc = run("run", prog, "--config", out)
    assert proc.returncode == 0, proc.stderr


def test_calibrate_bad_input_exits_2(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("j0,j1,j2,x,y,z\n1,2,3,4,5,6\n1,2,oops,4,5,6\n")
    proc = run("calibrate", bad, "-o", tmp_path / "o.ini")
    assert proc.returncode == 2 and f"{bad}:3: j2 = 'oops' is not a number" in proc.stderr
    assert not (tmp_path / "o.ini").exists()
    few = tmp_path / "few.csv"
    few.write_text("j0,j1,j2,x,y,z\n" + "0,0,0,0,0,-1064\n" * 5)
    proc = run("calibrate", few, "-o", tmp_path / "o.ini")
    assert proc.returncode == 2 and "too few poses" in proc.stderr
    assert run("calibrate", bad).returncode == 2                       # no -o
    assert run("calibrate", "-o", tmp_path / "o.ini").returncode == 2  # no data
    assert run("calibrate", bad, "--plan", "5").returncode == 2        # both
    proc = run("calibrate", tmp_path / "missing.csv", "-o", tmp_path / "o.ini")
    assert proc.returncode == 2 and "cannot read" in proc.stderr
    badini = tmp_path / "bad.ini"
    badini.write_text("[KINS]\nR = x\n")
    proc = run("calibrate", "--plan", "5", "--config", badini)
    assert proc.returncode == 2 and f"{badini}:2:" in proc.stderr


def test_calibrate_warnings_go_to_stderr_and_still_write(tmp_path, capsys):
    controller = dk.Delta.from_ini(SIM)
    from deltakins import calibration as cal
    from deltakins.calibration.poses import candidates
    joints, _ = candidates(SIM, 40, np.random.default_rng(3))
    true = cal.perturb(controller, 0.5, 0.3, np.random.default_rng(3))
    x = true.forward(joints) + np.random.default_rng(4).normal(0, 0.01, joints.shape)
    x[4] += [1.0, 0.0, 0.0]
    meas = tmp_path / "m.csv"
    cal.write_measurements(meas, joints, x)
    assert main(["calibrate", str(meas), "--config", str(SIM), "-o", str(tmp_path / "o.ini")]) == 0
    err = capsys.readouterr().err
    assert f"deltakins calibrate: warning: {meas}:6: outlier left out" in err
    text = (tmp_path / "o.ini").read_text()
    assert "outlier left out" in text


def test_the_plan_is_a_program_linuxcnc_and_the_check_accept(plan_file):
    text = plan_file.read_text()
    assert text.splitlines()[5].startswith("G21 G90")
    assert text.count("G4 P1.5") == 24 and text.rstrip().endswith("M2")
    assert "(pose 7 of 24: joints " in text
    assert check_program(plan_file, SIM, start=tuple(np.append(
        dk.Delta.from_ini(SIM).forward([0.0, 0.0, 0.0]), 0.0))) == []
    assert run("check", plan_file, "--config", SIM).returncode == 0
    # the dwell points are the poses, within the config's limits and away from singularities
    robot = dk.Delta.from_ini(SIM)
    pts, lines = program_poses(plan_file, start=robot.forward([0.0, 0.0, 0.0]))
    assert len(pts) == 24 and len(set(lines)) == 24
    theta = robot.inverse(pts)
    assert (theta > -60).all() and (theta < 85).all()
    assert (1.0 / robot.condition_number(pts) > 0.05).all()
    if linuxcnc.present("rs274"):
        result = run_rs274(plan_file)
        assert result.error is None, result.error
        assert sum(1 for name, _ in result.calls if name == "DWELL") == 24


def test_simulate_measurements_at_the_plans_poses(plan_file, tmp_path):
    meas = tmp_path / "m.csv"
    proc = run("simulate-measurements", "--program", plan_file, "-o", meas, "--seed", "2")
    assert proc.returncode == 0, proc.stderr
    robot = dk.Delta.from_ini(SIM)
    m = read_measurements(meas)
    pts, _ = program_poses(plan_file, start=robot.forward([0.0, 0.0, 0.0]))
    np.testing.assert_allclose(m.joints, robot.inverse(pts), atol=1e-6)
    proc = run("calibrate", meas, "-o", tmp_path / "o.ini")
    assert proc.returncode == 0 and "warning" in proc.stderr  # 24 poses: "only 24 poses"


def test_plan_refused_exits_1(tmp_path):
    ini = tmp_path / "tight.ini"
    text = SIM.read_text().replace("MIN_LIMIT = -60.0", "MIN_LIMIT = 0.0").replace(
        "MAX_LIMIT = 85.0", "MAX_LIMIT = 1.0")
    ini.write_text(text)
    proc = run("calibrate", "--plan", "20", "--config", ini)
    assert proc.returncode == 1 and "deltakins calibrate --plan:" in proc.stderr
    assert run("calibrate", "--plan", "0").returncode == 2


def test_simulate_measurements_bad_input_exits_2(tmp_path):
    assert run("simulate-measurements").returncode == 2  # no -o
    assert run("simulate-measurements", "-o", tmp_path / "m.csv", "--noise", "-1").returncode == 2
    empty = tmp_path / "e.ngc"
    empty.write_text("G21 G90\nG1 X0 Y0 Z-1000 F600\nM2\n")
    proc = run("simulate-measurements", "-o", tmp_path / "m.csv", "--program", empty)
    assert proc.returncode == 2 and "dwells (G4) nowhere" in proc.stderr
