"""The jerk-limited planner ([TRAJ]PLANNER_TYPE = 1) against its references.

    python benchmarks/bench_scurve.py [--quick]

* straight moves, only the tool's limits binding (configs/sim.ini's 2 m/s, 20 m/s^2,
  a jerk of 1000 m/s^3; the joints' limits set far above): the planned time beside
  ruckig's time-optimal jerk-limited motion (rounded up to the 1 ms servo clock, as the
  planner's samples are) and the acceleration-limited planner's;
* the Adept cycle (25 mm up, 305 mm across, 25 mm down and back, G64 P1, 35 ms dwells)
  on configs/sim.ini with jerk limits at the joints (1e5 deg/s^3) and the tool (1000 m/s^3):
  its cycle time against the acceleration-limited planner's, which is a lower bound
  (the jerk-limited motion keeps to the same speed and acceleration limits, under which
  that planner is time-optimal to its grid), and the largest jerk of the samples;
* the stepper machine (configs/parport.ini, the same cycle): from the run's trace, the
  step rate motion asks of each motor (its joint command times SCALE): its largest
  change from one servo period to the next (the acceleration the drivers must follow),
  the largest jump of that change from one period to the next (the jerk: where the
  motors are kicked), and the largest following error of stepgen's fed-back
  position, with and without the jerk limits.
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from deltakins.pipeline import Machine, Program  # noqa: E402
from programs import adept_program  # noqa: E402
from deltakins.planner.path import Line, Source  # noqa: E402

PERIOD = 0.001
LINEAR_JERK = 1e6   # mm/s^3
JOINT_JERK = 1e5    # deg/s^3

ADEPT_TITLE = "the Adept cycle, {} times, G64 P1, 35 ms dwells at pick and at place"


def with_jerk(config: Path, folder: Path, joints: bool = True) -> Path:
    """The config with PLANNER_TYPE = 1 and the jerk limits, its HAL files named by
    where the original finds them (the copy is elsewhere)."""
    from deltakins.config import Ini
    from deltakins.run import halfiles

    found = iter(halfiles(Ini.read(config)))
    text = re.sub(r"^HALFILE = .*$", lambda m: f"HALFILE = {next(found)}", config.read_text(),
                  flags=re.M)
    text = text.replace("[TRAJ]\n", f"[TRAJ]\nPLANNER_TYPE = 1\nMAX_LINEAR_JERK = {LINEAR_JERK:g}\n", 1)
    if joints:
        for j in range(4):
            text = re.sub(rf"\[JOINT_{j}\]\n", f"[JOINT_{j}]\nMAX_JERK = {JOINT_JERK:g}\n", text)
    out = folder / f"jerk_{config.name}"
    out.write_text(text)
    return out


def straight_moves(folder: Path, lengths) -> None:
    try:
        import ruckig
    except ImportError:
        print("straight moves: ruckig is not installed (pip install ruckig): skipped")
        return
    machine = Machine.from_config(with_jerk(ROOT / "configs" / "sim.ini", folder, joints=False))
    lim = dataclasses.replace(machine.limits, joint_velocity=[1e6] * 4, joint_acceleration=[1e9] * 4)
    trapezoid = dataclasses.replace(lim, linear_jerk=math.inf)
    print(f"straight moves, the tool's limits alone: {lim.linear_velocity:g} mm/s, "
          f"{lim.linear_acceleration:g} mm/s^2, {lim.linear_jerk:g} mm/s^3")
    print()
    print("| move | ruckig (to the 1 ms clock) | PLANNER_TYPE = 1 | vs ruckig | PLANNER_TYPE = 0 |")
    print("| --- | --- | --- | --- | --- |")
    worst = 0.0
    for length in lengths:
        inp = ruckig.InputParameter(1)
        inp.current_position, inp.target_position = [0.0], [float(length)]
        inp.current_velocity = inp.current_acceleration = [0.0]
        inp.target_velocity = inp.target_acceleration = [0.0]
        inp.max_velocity, inp.max_acceleration = [lim.linear_velocity], [lim.linear_acceleration]
        inp.max_jerk = [lim.linear_jerk]
        traj = ruckig.Trajectory(1)
        ruckig.Ruckig(1).calculate(inp, traj)
        best = math.ceil(traj.duration / PERIOD - 1e-9) * PERIOD
        ours, zero = (_straight(machine, length, limits) for limits in (lim, trapezoid))
        worst = max(worst, ours / best - 1.0)
        print(f"| {length:g} mm | {best * 1e3:.0f} ms | {ours * 1e3:.0f} ms | "
              f"{100 * (ours / best - 1):+.1f} % | {zero * 1e3:.0f} ms |")
    print()
    print(f"worst against ruckig: {100 * worst:+.1f} %")


def _straight(machine, length, limits) -> float:
    """The move's time: from its start to the first sample at its end point (after it,
    the machine holds the point)."""
    planner = machine.planner(limits)
    a = np.array([-length / 2, 0.0, -1000.0, 0.0])
    b = np.array([length / 2, 0.0, -1000.0, 0.0])
    blocks = list(planner.plan([Line(a, b, False, 1e9, Source("bench", 1))]))
    t = np.concatenate([bl.t for bl in blocks])
    x = np.concatenate([bl.points[:, 0] for bl in blocks])
    return float(t[np.flatnonzero(x == b[0])[0]])


def planned(config: Path, program: Path):
    machine = Machine.from_config(config)
    planner = machine.planner()
    blocks = [b for b in planner.plan(Program(machine, program).items()) if len(b.t)]
    points = np.concatenate([b.points for b in blocks])
    joints = np.concatenate([b.joints for b in blocks])
    return planner.time, points, joints


def jerks(points, joints):
    """(largest joint jerk deg/s^3, largest tool jerk mm/s^3) by third differences."""
    th = np.concatenate((joints[:, :3], points[:, 3:]), axis=1)
    joint = np.abs(np.diff(th, n=3, axis=0)).max() / PERIOD ** 3
    tool = np.linalg.norm(np.diff(points[:, :3], n=3, axis=0), axis=1).max() / PERIOD ** 3
    return joint, tool


def adept_cycle(folder: Path, cycles: int) -> None:
    program = folder / "adept.ngc"
    program.write_text(adept_program(cycles, ADEPT_TITLE.format(cycles)))
    sim = ROOT / "configs" / "sim.ini"
    zero, p0, j0 = planned(sim, program)
    one, p1, j1 = planned(with_jerk(sim, folder), program)
    jz, tz = jerks(p0, j0)
    jo, to = jerks(p1, j1)
    print(f"the Adept cycle x{cycles} on configs/sim.ini (jerk: joints {JOINT_JERK:g} deg/s^3, "
          f"tool {LINEAR_JERK:g} mm/s^3)")
    print()
    print("| planner | cycle time | largest joint jerk | largest tool jerk |")
    print("| --- | --- | --- | --- |")
    print(f"| PLANNER_TYPE = 0 (the lower bound) | {zero / cycles * 1e3:.1f} ms | {jz:.3g} deg/s^3 | "
          f"{tz:.3g} mm/s^3 |")
    print(f"| PLANNER_TYPE = 1 | {one / cycles * 1e3:.1f} ms | {jo:.3g} deg/s^3 | {to:.3g} mm/s^3 |")
    print()
    print(f"jerk-limited cycle: {100 * (one / zero - 1):+.1f} % over the bound")


def stepper(folder: Path, cycles: int) -> None:
    program = folder / "adept_steps.ngc"
    program.write_text(adept_program(cycles, ADEPT_TITLE.format(cycles)))
    parport = ROOT / "configs" / "parport.ini"
    scale = [float(v) for v in re.findall(r"^SCALE = (\S+)", parport.read_text(), flags=re.M)[:3]]
    rows = []
    for label, config in (("PLANNER_TYPE = 0", parport),
                          ("PLANNER_TYPE = 1", with_jerk(parport, folder))):
        trace = folder / f"{config.stem}.csv"
        p = subprocess.run([sys.executable, "-m", "deltakins", "run", str(program), "--config",
                            str(config), "--trace", str(trace)], capture_output=True, text=True,
                           cwd=ROOT)
        if p.returncode != 0:
            raise SystemExit(f"{label}: exit {p.returncode}\n{p.stdout[-1500:]}{p.stderr[-1500:]}")
        with open(trace) as fh:
            data = list(csv.DictReader(fh))
        cmd = np.array([[float(r[f"j{j}"]) for j in range(3)] for r in data])
        fb = np.array([[float(r[f"fb_j{j}"]) for j in range(3)] for r in data])
        rate = np.diff(cmd * scale, axis=0) / PERIOD   # the step rate motion asks, each period
        change = np.diff(rate, axis=0)                 # its change from one period to the next
        step = np.abs(np.diff(change, axis=0)).max()   # how suddenly that change changes
        ferror = np.abs(cmd - fb).max()
        seconds = float(data[-1]["t"])
        rows.append((label, seconds / cycles, np.abs(change).max(), step, ferror))
    print(f"the stepper machine (configs/parport.ini, the Adept cycle x{cycles}; the step rates "
          "motion asks, stepgen's fed-back positions)")
    print()
    print("| planner | cycle time | largest step-rate change per servo period | largest jump "
          "of that change, period to period | largest following error |")
    print("| --- | --- | --- | --- | --- |")
    for label, cycle, change, step, ferror in rows:
        print(f"| {label} | {cycle * 1e3:.1f} ms | {change:.0f} steps/s | {step:.0f} steps/s | "
              f"{ferror:.4f} deg |")
    print()
    print(f"jump of the step-rate change: {rows[1][3] / rows[0][3]:.3f} of the acceleration-limited "
          f"planner's; following error {rows[1][4] / rows[0][4]:.2f} of its")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer moves and cycles (the test suite's)")
    args = ap.parse_args()
    lengths = (3.0, 305.0) if args.quick else (0.5, 3.0, 12.0, 40.0, 150.0, 305.0, 900.0)
    cycles = 1 if args.quick else 10
    with tempfile.TemporaryDirectory() as d:
        folder = Path(d)
        straight_moves(folder, lengths)
        print()
        adept_cycle(folder, cycles)
        print()
        stepper(folder, cycles)


if __name__ == "__main__":
    main()
