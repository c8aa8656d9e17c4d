"""The whole step/dir chain in simulated time, as a multiple of real time.

    python benchmarks/bench_stepdir.py [--program FILE.ngc]

interpreter -> check -> planner -> 1 kHz servo thread (motion, stepgen update-freq and
capture-position) -> 20 us base thread (stepgen make-pulses, parport read/write/reset)
-> the stepper drivers behind the port, for configs/parport.ini (three arms and the 4th
axis stepping), end to end as ``deltakins run`` does it:

* without the waveform, and with ``--vcd`` (the VCD and its GTKWave save file);
* the HAL alone (pre-planned), and the same HAL run tick by tick (every base tick its
  own C call from Python: what the batching of a thread of C functions saves);
* the reference: real time, as LinuxCNC runs the same chain: the short standard cycle
  with --realtime, measured.
Targets: >= 50x without the waveform, >= 10x with it.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from deltakins.config import Ini
from deltakins.gcode import interpret
from deltakins.kinematics import Delta
from deltakins.planner import Planner, limits_from_ini, segments
from deltakins.run import home_point, run_program, wire

ROOT = Path(__file__).resolve().parents[1]
PARPORT = ROOT / "configs" / "parport.ini"


def hal_alone(ini: Ini, program: Path, batch: bool) -> tuple:
    robot = Delta.from_ini(ini)
    period = ini.number("EMCMOT", "SERVO_PERIOD") * 1e-9
    blocks = list(Planner(robot, limits_from_ini(ini), period).plan(
        segments(interpret(program), start=home_point(ini, robot))))
    hal, motion = wire(ini, iter(blocks))
    hal.batch = batch
    hal.start()
    t0 = time.perf_counter()
    while not motion.done:
        hal.advance(0.1)
    wall = time.perf_counter() - t0
    return hal.threads["servo-thread"].ticks * period, wall


def _realtime():
    """(simulated s, wall s) of the short standard cycle paced to the wall clock."""
    t0 = time.perf_counter()
    s = run_program(ROOT / "gcode" / "standard_cycle.ngc", PARPORT, realtime=True)
    return s.duration, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--program", default=str(ROOT / "gcode" / "pick_and_place.ngc"))
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    if args.quick:
        args.program = str(ROOT / "gcode" / "standard_cycle.ngc")
    program = Path(args.program)
    ini = Ini.read(PARPORT)
    base = int(ini.number("EMCMOT", "BASE_PERIOD"))
    run_program(program, PARPORT)  # warm: imports, the C library, the caches

    t0 = time.perf_counter()
    s = run_program(program, PARPORT)
    w_plain = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        vcd = os.path.join(tmp, "run.vcd")
        t0 = time.perf_counter()
        sv = run_program(program, PARPORT, vcd=vcd)
        w_vcd = time.perf_counter() - t0
        size = os.path.getsize(vcd)
        writes = len(s.hal.parports[0].regs.writes)  # (the --vcd run drained its own)
    sim_on, w_on = hal_alone(ini, program, True)
    sim_off, w_off = hal_alone(ini, program, False)

    steps = ", ".join(f"{j.steps}" for j in s.joint_steps)
    print(f"{program.name} on {PARPORT.name}: {s.duration:.3f} s of motion, base period {base} ns "
          f"({int(ini.number('EMCMOT', 'SERVO_PERIOD')) // base} a servo period), steps per joint "
          f"{steps}, {writes} register writes that change a line")
    rows = [("deltakins run, end to end, no waveform", s.duration, w_plain, 50),
            ("deltakins run --vcd, end to end", sv.duration, w_vcd, 10),
            ("the HAL alone, pre-planned", sim_on, w_on, None),
            ("the HAL alone, every base tick on its own", sim_off, w_off, None),
            ("deltakins run --realtime, standard_cycle.ngc", *_realtime(), None)]
    for name, sim, wall, target in rows:
        goal = f"   target >= {target}x: {'met' if sim / wall >= target else 'NOT met'}" if target else ""
        print(f"    {name:<46} {sim / wall:8.1f} x real time  ({wall:.3f} s wall){goal}")
    print(f"    the VCD: {size / 1e6:.1f} MB, {(w_vcd - w_plain) * 1e3:.0f} ms to write")


if __name__ == "__main__":
    main()
