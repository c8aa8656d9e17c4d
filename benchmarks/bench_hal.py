"""HAL runtime speed in simulated time, and wall-clock timing of the real-time pacer.

    python benchmarks/bench_hal.py [--seconds S]

(a) simulated seconds per wall second (the real-time factor; 1.0 is what --realtime
    runs at, so anything above it is headroom):
    * ``run_program`` of gcode/pick_and_place.ngc on configs/sim.ini, end to end (check,
      plan, HAL, summary);
    * the HAL of hal/sim.hal alone, its motion fed the same trajectory planned beforehand,
      driven by ``Hal.advance``;
    * reference: the same motion-controller calls as a plain Python loop, no HAL threads;
    * on configs/parport.ini (stepgen and the emulated parallel port in the base
      thread): ``run_program`` of the same program and of the short standard_cycle.ngc
      (where checking and planning weigh more), and its HAL alone, pre-planned;
(b) latency-test figures (an empty base and servo thread paced by hal.realtime) beside
    LinuxCNC's thresholds.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path


from deltakins.config import Ini
from deltakins.gcode import interpret
from deltakins.hal import Hal
from deltakins.hal.realtime import run_realtime
from deltakins.kinematics import Delta
from deltakins.planner import Planner, limits_from_ini, segments
from deltakins.run import home_point, run_program, wire

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "configs" / "sim.ini"
PARPORT = ROOT / "configs" / "parport.ini"
PROGRAM = ROOT / "gcode" / "pick_and_place.ngc"


#: rounds of the parport HAL with and without passing quiet ticks (best of each)
ROUNDS = 5


def planned_blocks(ini: Ini, period: float):
    robot = Delta.from_ini(ini)
    start = home_point(ini, robot)
    return list(Planner(robot, limits_from_ini(ini), period).plan(segments(interpret(PROGRAM), start=start)))


def sim_hal(ini: Ini, blocks):
    """hal/sim.hal as run_program wires it, motion fed ``blocks``."""
    hal, motion = wire(ini, iter(blocks))
    hal.start()
    return hal, motion


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=3.0, help="latency-test length")
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    if args.quick:
        args.seconds = 0.1
    ini = Ini.read(SIM)
    servo_ns = int(ini.number("EMCMOT", "SERVO_PERIOD"))
    base_ns = int(ini.number("EMCMOT", "BASE_PERIOD"))
    period = servo_ns * 1e-9

    t0 = time.perf_counter()
    s = run_program(PROGRAM, SIM)
    w_run = time.perf_counter() - t0

    blocks = planned_blocks(ini, period)
    hal, motion = sim_hal(ini, blocks)
    t0 = time.perf_counter()
    while not motion.done:
        hal.advance(1000 * period)
    w_hal = time.perf_counter() - t0
    ticks = hal.threads["servo-thread"].ticks

    # the reference: the same function, the same number of times, without the HAL
    hal2, motion2 = sim_hal(ini, blocks)
    tick = motion2.tick
    t0 = time.perf_counter()
    for _ in range(ticks):
        tick(servo_ns)
    w_loop = time.perf_counter() - t0

    print(f"(a) simulated s per wall s, {PROGRAM.name} ({s.duration:.3f} s of motion, "
          f"{ticks} servo periods of {servo_ns} ns)")
    # --realtime, measured: the short standard cycle paced to the wall clock
    short = ROOT / "gcode" / "standard_cycle.ngc"
    t0 = time.perf_counter()
    s_rt = run_program(short, SIM, realtime=True)
    w_rt = time.perf_counter() - t0
    rows = [("run_program end to end (check+plan+HAL)", s.duration / w_run, w_run, ticks),
            ("HAL of sim.hal, Hal.advance, pre-planned", ticks * period / w_hal, w_hal, ticks),
            ("reference: plain loop of motion.tick", ticks * period / w_loop, w_loop, ticks),
            (f"run_program --realtime, {short.name}", s_rt.duration / w_rt, w_rt, s_rt.samples)]
    for name, factor, wall, n in rows:
        print(f"    {name:<42} {factor:8.1f} x real time   ({wall:.3f} s wall, "
              f"{wall / n * 1e6:6.1f} us per servo period)")

    # the stepper machine: 50 base periods (stepgen, parport) a servo period as well
    pp_ini = Ini.read(PARPORT)
    base_pp = int(pp_ini.number("EMCMOT", "BASE_PERIOD"))
    print(f"    on parport.ini (stepgen and the emulated port in a base thread of {base_pp} ns, "
          f"{servo_ns // base_pp} base periods a servo period):")
    for program in (PROGRAM, ROOT / "gcode" / "standard_cycle.ngc"):
        t0 = time.perf_counter()
        sp = run_program(program, PARPORT)
        w_pp = time.perf_counter() - t0
        print(f"    {'run_program end to end, ' + program.name:<42} {sp.duration / w_pp:8.1f} x real "
              f"time   ({w_pp:.3f} s wall for {sp.duration:.3f} s, {w_pp / sp.samples * 1e6:6.1f} us "
              "per servo period)")
    # the HAL alone, with its quiet base ticks passed at once and (the reference, same
    # results) every base tick run: alternately, best of ROUNDS each
    results, walls, passed_share = {}, {False: [], True: []}, {}
    for _ in range(1 if args.quick else ROUNDS):
        for passing in (False, True):
            hal_pp, motion_pp = wire(pp_ini, iter(planned_blocks(pp_ini, period)))
            hal_pp.passing = passing
            hal_pp.start()
            t0 = time.perf_counter()
            while not motion_pp.done:
                hal_pp.advance(1000 * period)
            walls[passing].append(time.perf_counter() - t0)
            n = hal_pp.threads["servo-thread"].ticks
            base = hal_pp.threads["base-thread"]
            passed_share[passing] = (sum(row.passed for row in hal_pp._c_threads[1]), base.ticks)
            results[passing] = [int(p.value) for name, p in sorted(hal_pp.pins.items())
                                if name.endswith(".counts")]
            hal_pp.close()
    for passing in (False, True):
        w = min(walls[passing])
        passed, ticks = passed_share[passing]
        name = ("HAL of parport.hal, pre-planned" if passing
                else "reference: every base tick run")
        print(f"    {name:<42} {n * period / w:8.1f} x real time   ({w:.3f} s wall, "
              f"{w / n * 1e6:6.1f} us per servo period; {passed / ticks:.0%} of "
              f"{ticks} base ticks passed)")
    assert results[True] == results[False], "passing quiet ticks changed the step counts"

    lat = Hal()
    lat.newthread("base-thread", base_ns)
    lat.newthread("servo-thread", servo_ns)
    lat.start()
    st = run_realtime(lat, args.seconds)
    print(f"(b) latency-test, {args.seconds:g} s, SCHED_FIFO {'yes' if st.fifo else 'no'}, "
          f"one CPU {'yes' if st.affinity else 'no'}; LinuxCNC: max jitter under 20 us very "
          "good, 20-50 us usable for software stepping, more poor")
    for t in st.threads.values():
        verdict = "very good" if t.max_us < 20 else "usable" if t.max_us < 50 else "poor"
        print(f"    {t.name:<12} {t.period:>8} ns  {t.ticks:>7} ticks  {t.overruns:>4} overruns  "
              f"jitter p50 {t.p50_us:6.1f} us  p99 {t.p99_us:6.1f} us  max {t.max_us:8.1f} us"
              f"  -> {verdict}")


if __name__ == "__main__":
    main()
