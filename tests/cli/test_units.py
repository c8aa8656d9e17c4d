"""[TRAJ]LINEAR_UNITS = inch, as LinuxCNC honours it: every length of the INI (the
geometry, the limits, the speeds, the obstacles) and of the HAL in inches, a program
in inches until its G21; the trace in mm, as every trace.  Checked against the same machine in
millimetres: the same joints, the points 25.4 times smaller."""
from __future__ import annotations

import numpy as np
import pytest

from support.hostile import SIM, config, deltakins, expect, program

MM = 25.4
# the sim.ini keys that are lengths (or lengths per second, per second squared)
LENGTHS = {"KINS": ("R", "r", "l1", "l2", "lE", "LINK_RADIUS", "PARALLELOGRAM_WIDTH"),
           "TRAJ": ("MAX_LINEAR_VELOCITY", "MAX_LINEAR_ACCELERATION"),
           "OBSTACLE_0": ("MIN", "MAX"), "OBSTACLE_1": ("CENTER", "RADIUS", "Z_MIN", "Z_MAX")}


def inch_machine(folder):
    """sim.ini with every length divided by 25.4 and LINEAR_UNITS = inch."""
    from deltakins.config import Ini

    ini = Ini.read(SIM)
    changes = {s: {k: " ".join(repr(float(v) / MM) for v in ini.get(s, k).replace(",", " ").split())
                   for k in keys} for s, keys in LENGTHS.items()}
    changes["TRAJ"]["LINEAR_UNITS"] = "inch"
    return config(folder, changes, name="inch.ini")


def trace(folder, ini, text, name):
    prog = program(folder, text, f"{name}.ngc")
    out = folder / f"{name}.csv"
    p = deltakins("run", prog, "--config", ini, "--trace", out, timeout=120)
    expect(p, 0)
    rows = np.genfromtxt(out, delimiter=",", names=True)
    return p, rows


MOVES = """G0 X0 Y0 Z-900
G1 X150 Y-60 Z-1050 F3000
G2 X150 Y60 I0 J60
G1 X-100 Y80 Z-950 A30
G4 P0.1
M2
"""


def test_an_inch_machine_runs_a_metric_program_as_the_metric_machine(tmp_path):
    """G21 on the inch machine: the same joints, sample for sample, as on the metric
    machine; the trace in mm (its contract) on both."""
    _, mm = trace(tmp_path, SIM, "G21 G90\n" + MOVES, "mm")
    p, inch = trace(tmp_path, inch_machine(tmp_path), "G21 G90\n" + MOVES, "in")
    assert "the machine's lengths in in ([TRAJ]LINEAR_UNITS), the trace's in mm" in p.stdout
    assert len(mm) == len(inch) > 1000
    # the same plan to its rounding (the planner's arithmetic in inches rounds
    # otherwise than in mm) and the trace's last digit
    for c in ("j0", "j1", "j2", "a"):
        np.testing.assert_allclose(inch[c], mm[c], rtol=0, atol=2e-8)
    for c in ("x", "y", "z"):
        np.testing.assert_allclose(inch[c], mm[c], rtol=0, atol=2e-7)
    assert np.abs(mm["j0"]).max() > 5.0


def test_an_inch_machine_reads_a_program_in_inches_until_g21(tmp_path):
    """No G20/G21: the machine's unit, inches, as LinuxCNC's interpreter starts; the
    same motion as the metric program."""
    inch_moves = "\n".join(
        " ".join(w[0] + repr(float(w[1:]) / MM) if w[0] in "XYZIJ" and not w.startswith("G") else w
                 for w in line.split()) for line in MOVES.replace("F3000", "F" + repr(3000 / MM)).splitlines())
    _, mm = trace(tmp_path, SIM, "G21 G90\n" + MOVES, "mm")
    _, inch = trace(tmp_path, inch_machine(tmp_path), "G90\n" + inch_moves + "\n", "in")
    assert len(mm) == len(inch)
    np.testing.assert_allclose(inch["j0"], mm["j0"], rtol=0, atol=2e-8)
    np.testing.assert_allclose(inch["x"], mm["x"], rtol=0, atol=2e-7)


def test_the_inch_machines_limits_are_in_inches(tmp_path):
    """An obstacle and the workspace in inches: a move the metric machine refuses is
    refused on the inch machine at the same line, its message in inches."""
    text = "G21 G90\nG0 X0 Y0 Z-900\nG1 Z-1280 F3000\nM2\n"  # into sim.ini's floor box
    p_mm = deltakins("check", program(tmp_path, text), "--config", SIM, timeout=60)
    p_in = deltakins("check", program(tmp_path, text), "--config", inch_machine(tmp_path), timeout=60)
    assert p_mm.returncode == p_in.returncode == 1, (p_mm.stdout + p_mm.stderr, p_in.stdout + p_in.stderr)
    assert "OBSTACLE_0" in p_in.stdout + p_in.stderr and " in" in p_in.stdout + p_in.stderr


@pytest.mark.parametrize("value", ["cm", "0.1", "nan", "inches"])
def test_an_unknown_length_unit_is_refused(tmp_path, value):
    ini = config(tmp_path, {"TRAJ": {"LINEAR_UNITS": value}})
    p = deltakins("check", program(tmp_path, "G0 X0 Y0 Z-900\nM2\n"), "--config", ini, timeout=60)
    expect(p, 2, "LINEAR_UNITS", "metric or inch")


@pytest.mark.parametrize("command", [["workspace"], ["design", "--diameter", "500", "--height", "100"],
                                     ["simulate-measurements", "-o", "m.csv"]])
def test_the_analyses_in_mm_refuse_an_inch_machine(tmp_path, command):
    """Their figures are mm (and m^3): an inch machine is refused, not labelled wrong."""
    p = deltakins(*command, "--config", inch_machine(tmp_path), timeout=60, cwd=tmp_path)
    expect(p, 2, "[TRAJ]LINEAR_UNITS is inch")
    assert not (tmp_path / "m.csv").exists()


def test_the_linuxcnc_configuration_of_an_inch_machine_is_in_inches(tmp_path):
    """deltakins linuxcnc config: LINEAR_UNITS = inch, and the module's pins set to the
    machine's geometry in inches."""
    from deltakins.config import Ini

    ini = inch_machine(tmp_path)
    expect(deltakins("linuxcnc", "config", "--config", ini, "-o", tmp_path / "out", timeout=60), 0)
    written = Ini.read(tmp_path / "out" / "inch.ini")
    assert written.get("TRAJ", "LINEAR_UNITS") == "inch"
    hal = (tmp_path / "out" / "inch.hal").read_text()
    assert f"setp deltakins.shinlength {1244.0 / MM!r}" in hal
