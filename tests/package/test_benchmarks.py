"""Benchmarks that cannot rot: every script in benchmarks/ runs in its quick mode
(``--quick``: small sizes) and its correctness checks hold.  No timing is asserted
here: the figures are the scripts' own, for the README."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest

from support.hostile import ROOT

BENCHMARKS = sorted(p.stem for p in (ROOT / "benchmarks").glob("bench_*.py"))


def quick(name: str) -> str:
    p = subprocess.run([sys.executable, str(ROOT / "benchmarks" / f"{name}.py"), "--quick"],
                       capture_output=True, text=True, timeout=300, cwd=ROOT)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-3000:]
    assert "Traceback" not in p.stderr
    return p.stdout


def number(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, (pattern, text[-2000:])
    return float(m.group(1))


def test_every_benchmark_has_a_quick_mode_tested_here():
    assert set(BENCHMARKS) == {n.__name__[len("test_"):] for n in
                               (test_bench_calibrate, test_bench_calibration_accuracy,
                                test_bench_gcode, test_bench_hal, test_bench_kinematics,
                                test_bench_planner, test_bench_run, test_bench_scurve,
                                test_bench_stepdir,
                                test_bench_virtual, test_bench_workspace)}


def test_bench_calibrate():
    out = quick("bench_calibrate")
    rms = [float(v) for v in re.findall(r"\|\s+([0-9.]+) mm \|", out)]
    assert len(rms) == 2 and max(rms) < 0.05  # the calibrated model predicts held-out poses


def test_bench_calibration_accuracy():
    out = quick("bench_calibration_accuracy")

    def row(label):  # the cells of the table row, as lists of numbers
        line = next(ln for ln in out.splitlines() if ln.startswith(f"| {label}"))
        return [[float(v) for v in re.findall(r"[0-9.]+(?= |$)", c)]
                for c in line.strip("|").split("|")[1:]]

    nominal, random, planned = row("held-out prediction error, RMS")
    assert nominal[0] > 1.0 and max(random + planned) < 0.03  # calibrated: ~1000x better
    nominal, random, planned = row("compensation: real tool vs target, RMS")
    assert nominal[0] > 1.0 and max(random + planned) < 0.03
    _, random, planned = row("condition number")
    assert planned[1] < random[0]           # the plan's poses are better conditioned
    assert "warnings: random 0, planned 0" in out and "cannot reach: 0" in out


def test_bench_gcode():
    out = quick("bench_gcode")
    if shutil.which("rs274"):  # plain motion and expression-heavy: the same calls, the same text
        assert out.count("outputs of rs274 and deltakins canon: identical") == 2, out
        assert out.count(", same text)") == 2, out


def test_bench_hal():
    out = quick("bench_hal")
    assert number(r"run_program end to end \(check\+plan\+HAL\)\s+([0-9.]+) x", out) > 1.0
    assert "servo-thread" in out


def test_bench_kinematics():
    out = quick("bench_kinematics")
    assert number(r"numpy vs C:\s+IK ([0-9.e+-]+) deg", out) < 1e-9
    assert number(r"numpy vs C:\s+IK [0-9.e+-]+ deg, FK ([0-9.e+-]+) mm", out) < 1e-8
    assert number(r"round trip inverse\(forward\(theta\)\) - theta: ([0-9.e+-]+) deg", out) < 1e-9


def test_bench_planner():
    out = quick("bench_planner")
    assert number(r"planned cycle time\s+([0-9.]+) ms", out) > 0
    if "planner vs bound" in out:  # (toppra installed)
        assert abs(number(r"planner vs bound: ([+-][0-9.]+) %", out)) < 5.0


def test_bench_run():
    out = quick("bench_run")
    # the run's own duration of the adept program: 30 cycles of 12 moves and 2 dwells
    row = re.search(r"\| adept30.ngc \| ([0-9.]+) s \| (.*) \|", out)
    assert row, out
    assert 20.0 < float(row.group(1)) < 120.0
    cells = re.findall(r"([0-9]+)x \(([0-9]+)x\)([*-]?)", row.group(2))
    assert len(cells) == 3  # sim.ini, parport.ini, parport.ini --vcd
    assert all(int(past) >= int(whole) > 0 for whole, past, _ in cells)
    # the marks: met (*) where the factor reaches the aim; out of reach (-) where the
    # aim's wall time is below Python and numpy's own start-up
    bare = number(r"Python and numpy alone: ([0-9]+) ms", out) / 1e3
    motion = float(row.group(1))
    for (whole, _, mark), aim in zip(cells, (200.0, 100.0, 25.0)):
        assert (int(whole) >= aim) if mark == "*" else (int(whole) <= aim)
        assert (mark == "-") == (mark != "*" and motion / aim < bare)


def test_bench_scurve():
    out = quick("bench_scurve")
    if "ruckig is not installed" not in out:
        assert number(r"worst against ruckig: ([+-][0-9.]+) %", out) <= 2.0
    zero = number(r"\| PLANNER_TYPE = 0 \(the lower bound\) \| ([0-9.]+) ms", out)
    one = number(r"\| PLANNER_TYPE = 1 \| ([0-9.]+) ms \| [0-9.e+]+ deg", out)
    assert one >= zero  # the acceleration-limited time is a lower bound
    joint = number(r"\| PLANNER_TYPE = 1 \| [0-9.]+ ms \| ([0-9.e+]+) deg/s\^3", out)
    tool = number(r"\| PLANNER_TYPE = 1 \| [0-9.]+ ms \| [0-9.e+]+ deg/s\^3 \| ([0-9.e+]+) mm", out)
    assert joint <= 1e5 * (1 + 1e-6) and tool <= 1e6 * (1 + 1e-6)
    assert number(r"jump of the step-rate change: ([0-9.]+) of", out) < 0.5


def test_bench_stepdir():
    out = quick("bench_stepdir")
    assert number(r"([0-9]+) register writes that change a line", out) > 1000


def test_bench_virtual():
    pytest.importorskip("rerun")
    out = quick("bench_virtual")
    assert number(r"the recording: ([0-9.]+) MB", out) > 0


def test_bench_workspace():
    out = quick("bench_workspace")
    assert number(r"flags identical at ([0-9.]+) %", out) >= 99.99
