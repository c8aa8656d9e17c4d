"""Calibration and compensation, the whole loop on a simulated robot: errors of about
0.5 mm and 0.3 deg on every parameter, 60 poses, 0.01 mm noise; the calibrated model
predicts held-out poses and, in the controller, puts the real tool on its targets."""
import csv

import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins import calibration as cal
from deltakins.calibration import params as P
from deltakins.calibration.poses import candidates
from deltakins.config import Ini
from deltakins.run import run_program

SIM = ROOT / "configs" / "sim.ini"


def rms(e):
    return float(np.sqrt(np.mean(np.sum(np.asarray(e) ** 2, axis=-1))))


@pytest.fixture(scope="module")
def pool():
    """Valid poses of configs/sim.ini: 60 to measure, the rest held out."""
    return candidates(SIM, 260, np.random.default_rng(11))


def loop(pool, seed, n=60, noise=0.01):
    controller = dk.Delta.from_ini(SIM)
    rng = np.random.default_rng(seed)
    true = cal.perturb(controller, 0.5, 0.3, rng)
    _, targets = pool
    sim = cal.simulate(controller, targets, true=true, noise=noise, seed=seed)
    measured = sim.measurements.subset(np.arange(n))
    return controller, true, sim, cal.calibrate(measured, SIM)


@pytest.fixture(scope="module")
def calibrated(pool):
    return loop(pool, 2)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_simulated_loop_predicts_held_out_poses(pool, seed):
    controller, true, sim, c = loop(pool, seed)
    held = np.arange(60, len(sim.targets))
    joints = sim.measurements.joints[held]
    real = sim.exact_points[held]                 # where the real robot went
    nominal_err = rms(controller.forward(joints) - real)
    assert 2.0 < nominal_err < 10.0               # "off by about 4 mm"
    assert rms(c.robot.forward(joints) - real) <= 0.02
    # the report's numbers: before/after on the fitted poses, cross-validation
    assert c.before[0] == pytest.approx(rms(sim.measurements.points[:60]
                                            - controller.forward(sim.measurements.joints[:60])))
    assert c.after[0] < 0.025 and c.cv["rms"] < 0.03 and c.cv["folds"] == 5
    assert c.sigma == pytest.approx(0.01, rel=0.25)
    assert not c.warnings and not c.outliers
    # compensation: the calibrated IK's joints put the real tool on the targets
    targets = sim.targets[held]
    reached = true.forward(c.robot.inverse(targets))
    assert rms(reached - targets) <= 0.02
    assert rms(true.forward(controller.inverse(targets)) - targets) > 2.0


def test_standard_errors_cover_the_truth(calibrated):
    controller, true, sim, c = calibrated
    free = c.free
    # the invariants are what the data determine; compare the estimate's tool-level
    # error with its standard errors through the parameters that are their own invariants
    for f in ("axis_tilt", "theta_offset", "l1", "l2"):
        for i in range(3):
            k = P.index(f, i)
            assert free[k] and c.std[k] > 0
            assert abs(c.q[k] - P.vector(true.chains)[k]) < 5 * c.std[k], P.names()[k]
    assert (c.std[~free] == 0).all()


def test_the_output_config_is_the_exact_model(calibrated, tmp_path):
    controller, true, sim, c = calibrated
    out = tmp_path / "cal.ini"
    text = cal.write_config(out, c, config=str(SIM), data="MEAS.csv")
    robot = dk.Delta.from_ini(out)
    assert robot.is_exact and robot.chains == c.robot.chains and robot.lE == c.robot.lE
    theta = sim.measurements.joints
    np.testing.assert_array_equal(robot.forward(theta), c.robot.forward(theta))
    # everything else kept: every section and key of the input, with its value
    src, new = Ini.read(SIM), Ini.read(out)
    for section, entries in src.sections.items():
        for key, value, _ in entries:
            if (section, key) != ("HAL", "HALFILE"):
                assert new.get(section, key) == value, (section, key)
    # the HAL file is still found from the new folder
    assert new.get("HAL", "HALFILE") == str(ROOT / "hal" / "sim.hal")
    # the comment block: date, data file, residuals
    assert "# date: " in text and "MEAS.csv" in text and "before RMS" in text
    assert "cross-validation" in text and text.count("[CHAIN_") == 3
    # calibrating again replaces the block (one set of chains, the new one)
    again = tmp_path / "again.ini"
    text2 = cal.write_config(again, c, config=str(out), data="MEAS2.csv")
    assert text2.count("[CHAIN_") == 3 and text2.count("(begin)") == 1 and "MEAS2.csv" in text2
    assert dk.Delta.from_ini(again).chains == c.robot.chains
    # written without a config: [KINS] and the chains
    bare = tmp_path / "bare.ini"
    cal.write_config(bare, c)
    assert dk.Delta.from_ini(bare).chains == c.robot.chains


PROGRAM = """G21 G90 G61
G0 X0 Y0 Z-1000
G1 X150 Y-100 Z-1050 F6000
G1 X-120 Y160 Z-950
G2 X-120 Y160 I120 J-160 F3000
G1 X0 Y0 Z-1100
M2
"""


def test_compensation_through_run_program(calibrated, tmp_path):
    """deltakins run with the calibrated config: the real robot (the simulated one with
    errors), given the run's joint commands, puts its tool on the program's path."""
    controller, true, sim, c = calibrated
    out = tmp_path / "cal.ini"
    cal.write_config(out, c, config=str(SIM))
    prog = tmp_path / "path.ngc"
    prog.write_text(PROGRAM)

    def tool_error(config):
        trace = tmp_path / "trace.csv"
        run_program(prog, config, trace=str(trace))
        with open(trace) as fh:
            rows = list(csv.DictReader(fh))
        xyz = np.array([[float(r[k]) for k in ("x", "y", "z")] for r in rows])
        joints = np.array([[float(r[k]) for k in ("j0", "j1", "j2")] for r in rows])
        return np.linalg.norm(true.forward(joints) - xyz, axis=1)

    compensated = tool_error(out)
    assert len(compensated) > 1000
    assert rms(compensated[:, None]) <= 0.02 and compensated.max() <= 0.05
    assert rms(tool_error(SIM)[:, None]) > 2.0  # the nominal config: millimetres off


def test_planned_poses_calibrate_better_than_random_ones(pool):
    plan = cal.plan(SIM, 30, seed=3)
    controller = dk.Delta.from_ini(SIM)
    true = cal.perturb(controller, 0.5, 0.3, np.random.default_rng(9))
    planned = cal.simulate(controller, plan.points, true=true, noise=0.01, seed=1)
    random = cal.simulate(controller, pool[1][:30], true=true, noise=0.01, seed=1)
    a = cal.calibrate(planned.measurements, SIM, folds=0)
    b = cal.calibrate(random.measurements, SIM, folds=0)
    assert a.observability["O1"] > b.observability["O1"] and a.data.cond < b.data.cond
    # the uncertainty of the predicted tool point over the held-out pool
    _, held = pool
    joints = controller.inverse(held[30:])
    ea = rms(a.robot.forward(joints) - true.forward(joints))
    eb = rms(b.robot.forward(joints) - true.forward(joints))
    assert ea <= 0.02 and ea < eb * 1.5
    assert plan.observability["O1"] > plan.random["O1"]
