"""Planner speed and the standard cycle's time, on configs/sim.ini.

    python benchmarks/bench_planner.py

* throughput: a 2,000-move program of random lines and arcs over the workspace, planned
  into 1 ms servo samples: moves per second and seconds of trajectory per wall second;
* the standard pick-and-place cycle (gcode/standard_cycle.ngc: 25 mm up, 305 mm across,
  25 mm down and back, vacuum on/off with 35 ms dwells, at a feed far above the limits):
  its cycle time beside the time-optimal bound (toppra on the same blended joint paths,
  joint limits only, plus the dwells), and cycles per minute.
"""
from __future__ import annotations

import math
import os
import random
import tempfile
import time
from pathlib import Path


import deltakins as dk
from deltakins.gcode import interpret
from deltakins.planner import MotionLimits, Line, Planner, limits_from_ini, plan_program, segments
from deltakins.planner.reference import toppra_time
from deltakins.planner.trajectory import Chain

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "configs" / "sim.ini"


def random_program(n: int) -> str:
    rng = random.Random(2)
    lines = ["G21 G90 G64 P1", "G0 X0 Y0 Z-1000", "F60000"]
    for i in range(n):
        x, y, z = rng.uniform(-250, 250), rng.uniform(-250, 250), rng.uniform(-1150, -900)
        lines.append(f"G1 X{x:.3f} Y{y:.3f} Z{z:.3f}" if i % 3 else f"G0 X{x:.3f} Y{y:.3f} Z{z:.3f}")
    lines.append("M2")
    return "\n".join(lines) + "\n"


def throughput(robot, limits, n: int = 2000):
    folder = tempfile.mkdtemp()
    path = os.path.join(folder, "random.ngc")
    with open(path, "w") as fh:
        fh.write(random_program(n))
    t = time.perf_counter()
    last = 0.0
    samples = 0
    for block in plan_program(path, robot, limits, start=[0, 0, -1000, 0]):
        last = block.t[-1] if len(block.t) else last
        samples += len(block.t)
    wall = time.perf_counter() - t
    return n, wall, last, samples


def toppra_bound(robot, limits, chain_pieces):
    return toppra_time(robot, limits, Chain(chain_pieces))


def standard_cycle(robot, machine):
    prog = ROOT / "gcode" / "standard_cycle.ngc"
    blocks = list(plan_program(prog, robot, machine, start=[-152.5, 0, -1000, 0]))
    total = max(b.t[-1] for b in blocks if len(b.t))
    cycle = total / 3
    # the bound: the same blended chains, joint limits only, time-optimal by toppra
    joint_only = MotionLimits(machine.joint_velocity, machine.joint_acceleration)
    planner = Planner(robot, joint_only, traverse=machine.linear_velocity)
    planner.tolerance = 5.0
    moves = [i for i in segments(interpret(prog)) if isinstance(i, Line)][1:]
    bound = 0.0
    ours_joint_only = 0.0
    for k in (0, 3):  # the two chains of one cycle: pick -> place, place -> pick
        chain = [moves[k]]
        for m in moves[k + 1:k + 3]:
            planner._extend(chain, m)
        block = planner.plan_chain(list(chain))
        ours_joint_only += block.t[-1] - block.t[0]
        try:
            bound += toppra_bound(robot, joint_only, chain)
        except ImportError:
            bound = math.nan
    return cycle, ours_joint_only + 2 * 0.035, bound + 2 * 0.035


def main():
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    robot = dk.Delta.from_ini(SIM)
    limits = limits_from_ini(SIM)
    n, wall, traj, samples = throughput(robot, limits, 200 if args.quick else 2000)
    print(f"throughput: {n:,} moves planned in {wall:.2f} s: {n / wall:,.0f} moves/s, "
          f"{traj / wall:.1f} s of trajectory per wall second ({samples:,} samples of 1 ms)")
    cycle, joint_only, bound = standard_cycle(robot, limits)
    print("\nstandard cycle on configs/sim.ini (joints 250 deg/s, 2500 deg/s^2; tool 2 m/s, "
          "20 m/s^2):")
    print(f"  planned cycle time           {cycle * 1000:8.1f} ms   {60 / cycle:6.1f} cycles/min")
    print(f"  with the joint limits only   {joint_only * 1000:8.1f} ms")
    print(f"  time-optimal bound (toppra)  {bound * 1000:8.1f} ms   (same paths, joint limits only)")
    if math.isfinite(bound):
        print(f"  planner vs bound: {100 * (joint_only / bound - 1):+.2f} %")


if __name__ == "__main__":
    main()
