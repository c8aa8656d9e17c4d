"""Calibration: bad data get a clear error (FILE:LINE where there is a line) or a
warning, never a silent wrong model."""
import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins import calibration as cal
from deltakins.calibration import CalibrationError, read_measurements
from deltakins.calibration.poses import candidates

SIM = ROOT / "configs" / "sim.ini"


@pytest.fixture(scope="module")
def world():
    controller = dk.Delta.from_ini(SIM)
    true = cal.perturb(controller, 0.5, 0.3, np.random.default_rng(21))
    joints, _ = candidates(SIM, 200, np.random.default_rng(22))
    x = true.forward(joints)
    noisy = x + np.random.default_rng(23).normal(0, 0.01, x.shape)
    return controller, true, joints, x, noisy


def csv_text(joints, points):
    rows = ["j0,j1,j2,x,y,z"] + [",".join(f"{v:.9f}" for v in (*j, *p))
                                 for j, p in zip(joints, points)]
    return "\n".join(rows) + "\n"


def write(tmp_path, text, name="meas.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_reads_columns_by_name_in_any_order_with_extra_columns(tmp_path, world):
    _, _, joints, _, noisy = world
    lines = ["# from the tracker, base frame", "pose,z,y,x,j2,j1,j0"]
    for k, (j, p) in enumerate(zip(joints[:3], noisy[:3])):
        lines.append(f"P{k}," + ",".join(f"{v:.9f}" for v in (p[2], p[1], p[0], j[2], j[1], j[0])))
    lines.insert(3, "")
    m = read_measurements(write(tmp_path, "\n".join(lines) + "\n"))
    np.testing.assert_allclose(m.joints, joints[:3], atol=1e-9)
    np.testing.assert_allclose(m.points, noisy[:3], atol=1e-9)
    assert list(m.lines) == [3, 5, 6] and m.extra == ["pose"]


def test_a_spreadsheets_byte_order_mark_is_not_part_of_the_header(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_bytes(b"\xef\xbb\xbfj0,j1,j2,x,y,z\r\n1,2,3,4,5,-6\r\n")
    m = read_measurements(path)
    assert m.joints.tolist() == [[1.0, 2.0, 3.0]] and m.points.tolist() == [[4.0, 5.0, -6.0]]


@pytest.mark.parametrize("text, line, what", [
    ("", None, "empty"),
    ("j0,j1,j2,x,y\n1,2,3,4,5\n", 1, "missing column z"),
    ("j0,j1,j2,x,y,z,x\n1,2,3,4,5,6,7\n", 1, "x named twice"),
    ("1,2,3,4,5,6\n", 1, "no header"),
    ("j0,j1,j2,x,y,z\n1,2,3,4,5,6\n1,2,3,four,5,6\n", 3, "x = 'four' is not a number"),
    ("j0,j1,j2,x,y,z\n1,2,3,4,5,6\n1,2,3,4,5\n", 3, "5 values"),
    ("j0,j1,j2,x,y,z\n1,2,nan,4,5,6\n", 2, "is not finite"),
])
def test_file_errors_name_the_file_and_line(tmp_path, text, line, what):
    path = write(tmp_path, text)
    with pytest.raises(CalibrationError) as info:
        read_measurements(path)
    where = f"{path}:{line}: " if line else f"{path}: "
    assert str(info.value).startswith(where) and what in str(info.value)
    with pytest.raises(CalibrationError, match="cannot read"):
        read_measurements(tmp_path / "missing.csv")


def test_too_few_poses_is_an_error(world):
    _, _, joints, _, noisy = world
    m = cal.Measurements(joints[:10], noisy[:10], np.arange(10) + 2, "m.csv")
    with pytest.raises(CalibrationError, match="too few poses: 10, at least 12"):
        cal.calibrate(m, SIM)
    few = cal.calibrate(cal.Measurements(joints[:16], noisy[:16], np.arange(16) + 2, "m.csv"), SIM)
    assert any("only 16 poses" in w for w in few.warnings)


def test_unreachable_rows_are_an_error_naming_the_line(tmp_path, world):
    _, _, joints, _, noisy = world
    j = joints[:40].copy()
    j[7] = [180.0, 0.0, 0.0]     # no robot can be assembled there
    path = write(tmp_path, csv_text(j, noisy[:40]))
    with pytest.raises(CalibrationError) as info:
        cal.calibrate(read_measurements(path), SIM)
    assert str(info.value).startswith(f"{path}:9: ") and "cannot be assembled" in str(info.value)


def test_wrong_columns_or_units_are_an_error(tmp_path, world):
    _, _, joints, _, noisy = world
    # x and y swapped: every point far from where the joints put the tool
    swapped = noisy[:40][:, [1, 0, 2]]
    with pytest.raises(CalibrationError, match="columns in the wrong order"):
        cal.calibrate(read_measurements(write(tmp_path, csv_text(joints[:40], swapped))), SIM)
    # metres instead of millimetres
    with pytest.raises(CalibrationError, match="units other than deg and mm"):
        cal.calibrate(read_measurements(write(tmp_path, csv_text(joints[:40], noisy[:40] / 1000))), SIM)
    # joints in radians: some cannot be assembled, or the points are far off
    with pytest.raises(CalibrationError):
        cal.calibrate(read_measurements(write(tmp_path, csv_text(np.radians(joints[:40]),
                                                                 noisy[:40]))), SIM)


def test_outliers_are_left_out_and_named(tmp_path, world):
    controller, true, joints, x, noisy = world
    pts = noisy[:60].copy()
    pts[5] += [0.0, 2.0, 0.0]     # a bad reading
    pts[40] += [0.3, 0.0, -0.3]   # a smaller one
    pts[50] += [0.0, 0.0, 80.0]   # a gross one (beyond the start model's errors)
    path = write(tmp_path, csv_text(joints[:60], pts))
    c = cal.calibrate(read_measurements(path), SIM)
    assert sorted(k for k, _ in c.outliers) == [5, 40, 50]
    assert int(c.used.sum()) == 57
    for line in (7, 42, 52):
        assert any(w.startswith(f"{path}:{line}: outlier left out") for w in c.warnings)
    held = joints[60:]
    err = np.linalg.norm(c.robot.forward(held) - true.forward(held), axis=1)
    assert np.sqrt(np.mean(err ** 2)) <= 0.02
    # kept on request: then reported as suspicious, never silently
    kept = cal.calibrate(read_measurements(path), SIM, reject_outliers=False)
    assert int(kept.used.sum()) == 59  # the gross one is always left out
    assert any(w.startswith(f"{path}:7: suspicious") for w in kept.warnings)


def test_too_many_outliers_is_an_error(world):
    _, _, joints, _, noisy = world
    pts = noisy[:40].copy()
    rng = np.random.default_rng(5)
    pts[:12] += rng.normal(0, 1.0, (12, 3))
    with pytest.raises(CalibrationError, match="outliers"):
        cal.calibrate(cal.Measurements(joints[:40], pts, np.arange(40) + 2, "m.csv"), SIM)


def test_data_that_cannot_pin_the_model_down_are_an_error(world):
    controller, true, joints, _, _ = world
    j = joints[:60].copy()
    j[:, 0] = 20.0                # joint 0 never moved: its chain is a single sphere
    x = true.forward(j)
    ok = ~np.isnan(x).any(axis=1)
    m = cal.Measurements(j[ok], x[ok], np.arange(ok.sum()) + 2, "m.csv")
    with pytest.raises(CalibrationError, match="cannot pin the model down") as info:
        cal.calibrate(m, SIM)
    assert "_0" in str(info.value) and "_1" not in str(info.value)


def test_badly_spread_poses_get_a_warning(world):
    controller, true, joints, _, _ = world
    rng = np.random.default_rng(8)
    j = joints[0] + rng.uniform(-5.0, 5.0, (40, 3))   # all within a few degrees
    x = true.forward(j) + rng.normal(0, 0.01, (40, 3))
    c = cal.calibrate(cal.Measurements(j, x, np.arange(40) + 2, "m.csv"), SIM)
    text = " ".join(c.warnings)
    assert "badly spread poses" in text and "do not cover the workspace" in text
    assert c.data.cond > 2000 and c.uncertainty > 0.1
    # well-spread poses: no warning, a small uncertainty
    good = cal.calibrate(cal.Measurements(joints[:60], true.forward(joints[:60]) + rng.normal(
        0, 0.01, (60, 3)), np.arange(60) + 2, "m.csv"), SIM)
    assert not good.warnings and good.uncertainty < 0.01


def test_unmodelled_errors_get_a_warning(world):
    controller, true, joints, x, _ = world
    sag = x[:60].copy()
    sag[:, 2] -= 2e-5 * (sag[:, 0] ** 2 + sag[:, 1] ** 2)       # a deflection the model lacks
    sag[:, 0] += 0.3 * np.sin(np.radians(joints[:60, 0]) * 7)    # a periodic (gear) error
    c = cal.calibrate(cal.Measurements(joints[:60], sag, np.arange(60) + 2, "m.csv"), SIM,
                      reject_outliers=False)
    assert any("errors the exact model does not have" in w for w in c.warnings)


def test_joints_beyond_the_limits_get_a_warning(world):
    controller, true, joints, _, _ = world
    j = joints[:40].copy()
    j[3, 1] = -65.0               # [JOINT_1]MIN_LIMIT = -60
    x = true.forward(j) + np.random.default_rng(1).normal(0, 0.01, (40, 3))
    c = cal.calibrate(cal.Measurements(j, x, np.arange(40) + 2, "m.csv"), SIM)
    assert any(w.startswith("m.csv:5: joint angles") and "limits" in w for w in c.warnings)
