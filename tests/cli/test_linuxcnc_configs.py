"""LinuxCNC's own configurations run unchanged: its rotary delta sample
(sample-configs/sim/axis/rdelta.ini with hallib/sim_rdelta.hal, as Debian's
linuxcnc-uspace installs them), copied at test time, nothing edited.  Its geometry is
on rotarydeltakins' pins (``sets pfr 10``...), its units inches, its frame and joint
sign rotarydeltakins'; the joints deltakins runs are LinuxCNC's rotarydeltakins' own
inverse of the trace's points."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from support.hostile import deltakins, expect, program

SAMPLES = Path("/usr/share/doc/linuxcnc/examples/sample-configs/sim/axis")
HALLIB = Path("/usr/share/linuxcnc/hallib")
SYSTEM_PYTHON = "/usr/bin/python3"
MM = 25.4


PROGRAM = """G20 G90 G64 P0.001
G0 X0 Y0 Z-12
G1 X2 Y-1 Z-14 F30
G2 X2 Y1 I0 J1
G1 X-1.5 Y0.5 Z-13
G3 X-1.5 Y-0.5 I0 J-0.5
G4 P0.1
M2
"""


def sample(folder: Path) -> Path:
    """The sample's folder as a user copies it: its INI and tool table."""
    for name in ("rdelta.ini", "sim.tbl"):
        shutil.copy(SAMPLES / name, folder / name)
    return folder / "rdelta.ini"


def geometry(hal_text: str) -> dict:
    """The sample's geometry, as its HAL file sets it: sets pfr/tl/sl/fr."""
    return {m.group(1): float(m.group(2)) for m in re.finditer(r"^sets\s+(pfr|tl|sl|fr)\s+(\S+)",
                                                                hal_text, re.M)}


def run(folder: Path, ini: Path, text: str = PROGRAM):
    out = folder / "trace.csv"
    p = deltakins("run", program(folder, text), "--config", ini, "--trace", out, timeout=180)
    expect(p, 0)
    return p, np.genfromtxt(out, delimiter=",", names=True)


def lcnc_inverse(geo: dict, points: np.ndarray) -> np.ndarray:
    code = ("import json, sys\nimport rotarydeltakins as k\ng, pts = json.load(sys.stdin)\n"
            "k.set_geometry(g['pfr'], g['tl'], g['sl'], g['fr'])\n"
            "print(json.dumps([k.inverse(*p) for p in pts]))\n")
    proc = subprocess.run([SYSTEM_PYTHON, "-c", code], input=json.dumps([geo, points.tolist()]),
                          capture_output=True, text=True, check=True)
    return np.array(json.loads(proc.stdout), float)


@pytest.mark.linuxcnc("samples")
@pytest.mark.linuxcnc("python")
def test_linuxcncs_rotary_delta_sample_runs_unchanged(tmp_path):
    """rdelta.ini as LinuxCNC ships it: nine joints, inches, the geometry on the HAL
    pins, halui, the manual tool change, the vismach model.  Its joints are
    rotarydeltakins' inverse of the trace's points (mm in the trace, inches to the
    module) with the geometry of sim_rdelta.hal, to 1e-9 deg."""
    ini = sample(tmp_path)
    before = ini.read_bytes()
    p, rows = run(tmp_path, ini)
    assert ini.read_bytes() == before
    assert "[HAL]HALUI = halui: not loaded" in p.stderr  # said, in one line
    geo = geometry((HALLIB / "sim_rdelta.hal").read_text())
    assert geo == {"pfr": 10.0, "tl": 10.0, "sl": 18.0, "fr": 5.0}
    points = np.column_stack([rows["x"], rows["y"], rows["z"]]) / MM
    joints = np.column_stack([rows["j0"], rows["j1"], rows["j2"]])
    theirs = lcnc_inverse(geo, points)
    assert np.abs(joints - theirs).max() <= 1e-9
    assert np.ptp(joints, axis=0).min() > 5.0  # it moved the arms
    # the program's points in inches: the path passes the arc's end, X2 Y1 Z-14,
    # within its G64 P0.001 (inches), and ends at Y-0.5 Z-13
    assert np.abs(points - [2.0, 1.0, -14.0]).max(axis=1).min() < 0.0011
    assert np.abs(points[-1] - [-1.5, -0.5, -13.0]).max() < 1e-9
    # the first point is the homed pose: every arm at [JOINT_n]HOME = 1 deg
    np.testing.assert_allclose(joints[0], [1.0, 1.0, 1.0], atol=1e-3)


@pytest.mark.linuxcnc("samples")
def test_the_sample_in_mm_with_its_geometry_scaled_gives_the_same_joints(tmp_path):
    """The same folder with LINEAR_UNITS = mm and every length times 25.4 (the INI's
    and the HAL file's, beside it: the config's folder comes before the hallib): the
    same joint angles for the same program (G20: inches either way)."""
    inch = tmp_path / "inch"
    inch.mkdir()
    _, a = run(inch, sample(inch))
    mm = tmp_path / "mm"
    mm.mkdir()
    ini = sample(mm)
    text = ini.read_text().replace("LINEAR_UNITS = inch", "LINEAR_UNITS = mm")
    sections = ("TRAJ", "AXIS_X", "AXIS_Y", "AXIS_Z", "AXIS_U", "AXIS_V", "AXIS_W", "DISPLAY")
    out, section = [], None
    for line in text.splitlines():
        m = re.match(r"\[(\w+)\]", line.strip())
        if m:
            section = m.group(1)
        key = line.split("=", 1)[0].strip()
        if section in sections and key in ("MAX_VELOCITY", "MAX_ACCELERATION", "MIN_LIMIT",
                                           "MAX_LIMIT", "MAX_LINEAR_VELOCITY",
                                           "DEFAULT_LINEAR_VELOCITY"):
            line = f"{key} = {float(line.split('=', 1)[1]) * MM!r}"
        out.append(line)
    ini.write_text("\n".join(out) + "\n")
    hal = (HALLIB / "sim_rdelta.hal").read_text()
    hal = re.sub(r"^(sets\s+(?:pfr|tl|sl|fr)\s+)(\S+)", lambda m: m.group(1) + repr(float(m.group(2)) * MM),
                 hal, flags=re.M)
    (mm / "sim_rdelta.hal").write_text(hal)
    _, b = run(mm, ini)
    assert len(a) == len(b)
    for c in ("j0", "j1", "j2"):
        np.testing.assert_allclose(b[c], a[c], rtol=0, atol=2e-8)
    for c in ("x", "y", "z"):
        np.testing.assert_allclose(b[c], a[c], rtol=0, atol=2e-7)


@pytest.mark.linuxcnc("samples")
def test_a_move_beyond_the_samples_axis_limits_is_refused(tmp_path):
    """[AXIS_X]MAX_LIMIT = 4 (inches): LinuxCNC's soft limit, refused before a step."""
    ini = sample(tmp_path)
    p = deltakins("run", program(tmp_path, "G20 G90\nG0 X0 Y0 Z-12\nG1 X4.5 F30\nM2\n"),
                  "--config", ini, timeout=120)
    expect(p, 1, "p.ngc:3", "[AXIS_X]MAX_LIMIT = 4")


@pytest.mark.linuxcnc("samples")
def test_the_samples_vismach_model_is_the_virtual_robot(tmp_path):
    """loadusr -W rotarydelta (LinuxCNC's vismach model): --rrd records the run with
    deltakins' virtual robot, drawn in the machine's frame and units: the platform's
    track is the trace's points (inches in the recording, mm in the trace)."""
    pytest.importorskip("rerun")
    from support.rrd import column, entities

    ini = sample(tmp_path)
    rrd, out = tmp_path / "run.rrd", tmp_path / "trace.csv"
    p = deltakins("run", program(tmp_path, PROGRAM), "--config", ini, "--rrd", rrd, "--trace", out,
                  timeout=180)
    expect(p, 0, "recording:")
    rows = np.genfromtxt(out, delimiter=",", names=True)
    times, positions = column(entities(rrd)["/robot/platform"], "Points3D:positions")
    assert len(times) > 100  # every [DISPLAY]SAMPLE_PERIOD (20 ms) of a run of seconds
    track = np.array([pos[0] for pos in positions]) * MM
    at = np.searchsorted(rows["t"], np.array(times) - 1e-9)
    trace = np.column_stack([rows["x"], rows["y"], rows["z"]])[at]
    np.testing.assert_allclose(track, trace, rtol=0, atol=1e-4)  # (float32 in the recording)


@pytest.mark.linuxcnc("samples")
def test_the_geometry_changed_mid_run_aborts_it(tmp_path):
    """A user component that sets the shin length's signal half a second into the run:
    the run aborts there (exit 1, the pin and both values named), where LinuxCNC's
    kinematics would change under the moving robot."""
    ini = sample(tmp_path)
    (tmp_path / "changer.py").write_text(
        "import hal, time\nh = hal.component('changer')\nh.ready()\ntime.sleep(0.5)\n"
        "hal.set_s('sl', '19')\nwhile True:\n    time.sleep(10)\n")
    hal = (HALLIB / "sim_rdelta.hal").read_text() + "loadusr -W python3 changer.py\n"
    (tmp_path / "sim_rdelta.hal").write_text(hal)  # (the config's folder before the hallib)
    p = deltakins("run", program(tmp_path, PROGRAM), "--config", ini, timeout=120)
    expect(p, 1, "aborted: rotarydeltakins.shinlength changed from 18.0 to 19.0 during the run")
    assert "0.500 s of motion" in p.stdout
