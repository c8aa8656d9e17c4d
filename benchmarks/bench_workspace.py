"""Benchmark the workspace scan (csrc/workspace/dk_workspace.c) against the same scan in numpy,
and time the full ``deltakins workspace`` report for configs/sim.ini.

    python benchmarks/bench_workspace.py [--resolution MM] [--numpy-points N]

What is measured:

* ``C scan``: ``deltakins.workspace.scan`` over the voxel grid of configs/sim.ini at
  --resolution (default 5 mm): the inverse kinematics, the active and passive joint
  limits and the conditioning at every node, with the per-slice statistics (volumes,
  GCI, least speed and force); 1 thread and all threads.  ``C, every value``: the
  same kernel writing all five maps (conditioning, det J_x, det J_theta, speed,
  force) at every node the inverse kinematics solves (``dk_ws_grid`` all_values=1).
* ``numpy reference``: the same per-point quantities, vectorised numpy over blocks of
  65,536 points: the independent model of tests/support/reference.py for the inverse
  kinematics (tangent half-angle), then the passive angles, J_x and J_theta, the
  condition number by batched SVD, the determinants, speed and force, on the first
  --numpy-points nodes spread evenly over the same grid; its flags and values are
  compared with the
  C kernel's on those nodes (so that the race is fair).
* ``report``: ``deltakins.workspace.analyse`` for configs/sim.ini (scan, largest
  cylinder refined and verified, report dict), best of 3; then the PNG and the .rrd.
  Target: the report in <= 5 s on this machine.

Figures are points per second (and ns per point); the last column is the target.
"""
from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import deltakins as dk
from deltakins.workspace import WorkspaceLimits, analyse, evaluate, scan
from deltakins.workspace.grid import _grid

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from support.reference import RefDelta  # noqa: E402

from bench_kinematics import cpu_model  # noqa: E402  (the benchmarks' own folder)

SIM = ROOT / "configs" / "sim.ini"
TARGET_REPORT_S = 5.0
BLOCK = 65536


def numpy_scan(ref: RefDelta, lim: WorkspaceLimits, P: np.ndarray):
    """flags and (conditioning, det_x, det_theta, speed, force) of tool points P (n, 3),
    in numpy, with the reference model."""
    theta = ref.inverse(P)
    ok = ~np.isnan(theta).any(axis=1)
    th = np.where(ok[:, None], theta, 0.0)
    Pp = P + np.array([0.0, 0.0, ref.lE])
    F, U, G, DA = [], [], [], []
    passive = np.ones(len(P), bool)
    for i, c in enumerate(ref.chains):
        t = np.radians(th[:, i] + c.offset)[:, None]
        a = np.cos(t) * c.e1 + np.sin(t) * c.e2
        da = -np.sin(t) * c.e1 + np.cos(t) * c.e2
        f = Pp + c.p - (c.b + c.l1 * a)
        swing = np.degrees(np.arctan2(f @ c.axis, np.hypot(f @ c.e1, f @ c.e2)))
        elbow = np.degrees(np.arctan2(np.cross(a, f) @ c.axis, -np.einsum("ij,ij->i", a, f)))
        passive &= (np.abs(swing) <= lim.swing_limit) & (elbow >= lim.elbow_min) & (elbow <= lim.elbow_max)
        u = f / np.linalg.norm(f, axis=1)[:, None]
        F.append(f)
        U.append(u)
        DA.append(da)
        G.append(np.einsum("ij,ij->i", u, da))
    Jx = np.stack(F, axis=1)                                     # rows f_i
    jt = np.stack([c.l1 * np.einsum("ij,ij->i", f, da) for c, f, da in zip(ref.chains, F, DA)], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        Jinv = Jx / jt[:, :, None]
        sv = np.linalg.svd(np.where(ok[:, None, None], Jinv, np.eye(3)), compute_uv=False)
        cinv = sv[:, -1] / sv[:, 0]                              # 1/cond(J)
        J = np.linalg.inv(np.where(ok[:, None, None], Jinv, np.eye(3)))
    g = np.stack(G, axis=1)
    det_x = np.linalg.det(np.stack(U, axis=1))
    det_t = g.prod(axis=1)
    vmax = np.radians(np.array(lim.max_velocity or (np.degrees(1.0),) * 3))
    l1 = np.array([c.l1 for c in ref.chains])
    speed = (vmax * l1 * np.abs(g)).min(axis=1)
    tau = 1000.0 * np.array(lim.max_torque or (1.0,) * 3)
    force = (tau / np.linalg.norm(J, axis=1)).min(axis=1)
    joints = np.all((th >= lim.joint_min) & (th <= lim.joint_max), axis=1)
    flags = (ok * (1 + 2 * joints + 4 * passive + 8 * (cinv >= lim.min_conditioning))).astype(np.uint8)
    values = [np.where(ok, v, np.nan) for v in (cinv, det_x, det_t, speed, force)]
    return flags, values


def grid_points(ws, n: int) -> np.ndarray:
    """n nodes of a scan's grid spread evenly over it (every (N / n)-th in its order)."""
    k = np.linspace(0, ws.points - 1, min(n, ws.points)).astype(np.int64)
    nx, ny = len(ws.x), len(ws.y)
    return np.column_stack([ws.x[k % nx], ws.y[(k // nx) % ny], ws.z[k // (nx * ny)]])


def best(call, repeats: int) -> float:
    call()
    return min(_timed(call) for _ in range(repeats))


def _timed(call) -> float:
    t = time.perf_counter()
    call()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--resolution", type=float, default=5.0, help="voxel size, mm (default 5)")
    ap.add_argument("--numpy-points", type=int, default=1_000_000,
                    help="grid nodes timed through numpy (default 1e6)")
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    if args.quick:
        args.resolution, args.numpy_points = 25.0, 20_000

    robot = dk.Delta.from_ini(SIM)
    lim = WorkspaceLimits.from_ini(SIM)
    ref = RefDelta.from_chains(robot.chains, robot.lE)
    threads = dk.get_num_threads()
    ws = scan(robot, lim, args.resolution)
    n = ws.points
    x, y, z = ws.x, ws.y, ws.z

    t = {}
    dk.set_num_threads(1)
    t["c1"] = best(lambda: _grid(robot, lim, x, y, z), 2)
    dk.set_num_threads(threads)
    t["cN"] = best(lambda: _grid(robot, lim, x, y, z), 3)
    t["scan"] = best(lambda: scan(robot, lim, args.resolution), 3)
    t["all"] = best(lambda: _grid(robot, lim, x, y, z, maps=("conditioning", "det_x", "det_theta",
                                                             "speed", "force"), all_values=True), 2)

    pts = grid_points(ws, args.numpy_points)
    m = len(pts)

    def run_numpy():
        out = [numpy_scan(ref, lim, pts[s:s + BLOCK]) for s in range(0, m, BLOCK)]
        return np.concatenate([o[0] for o in out]), [np.concatenate([o[1][j] for o in out]) for j in range(5)]

    t0 = time.perf_counter()
    np_flags, np_values = run_numpy()
    t["numpy"] = time.perf_counter() - t0
    ev = evaluate(robot, lim, pts)
    t["evaluate"] = best(lambda: evaluate(robot, lim, pts), 3)
    same_flags = float(np.mean(np_flags == ev.flags))
    solved = (ev.flags & 1) != 0
    diffs = {name: float(np.nanmax(np.abs(a[solved] - b[solved]) / np.maximum(np.abs(b[solved]), 1e-300)))
             if solved.any() else float("nan")
             for name, a, b in zip(("conditioning", "det_x", "det_theta", "speed", "force"),
                                   (ev.conditioning, ev.det_x, ev.det_theta, ev.speed, ev.force), np_values)}

    # the full report, as deltakins workspace makes it
    rep_t = []
    for _ in range(3):
        t0 = time.perf_counter()
        ws_r, cyl, rep = analyse(SIM, resolution_mm=5.0)
        rep_t.append(time.perf_counter() - t0)
    with tempfile.TemporaryDirectory() as tmp:
        extra = {}
        try:
            from deltakins.workspace.plots import plot_report
            t0 = time.perf_counter()
            plot_report(ws_r, cyl, rep, os.path.join(tmp, "ws.png"))
            extra["png"] = time.perf_counter() - t0
        except ImportError:
            pass
        try:
            from deltakins.workspace.record import record
            t0 = time.perf_counter()
            record(ws_r, cyl, rep, os.path.join(tmp, "ws.rrd"))
            extra["rrd"] = time.perf_counter() - t0
        except ImportError:
            pass

    print(f"deltakins {dk.__version__}  numpy {np.__version__}  Python {platform.python_version()}  "
          f"CPU: {cpu_model()} ({os.cpu_count()} cpus)")
    print(f"configs/sim.ini, grid {args.resolution:g} mm: {len(x)} x {len(y)} x {len(z)} = {n:,} nodes; "
          f"numpy and evaluate() on {m:,} of them, spread evenly\n")
    row = "{:<46}{:>14}{:>12}   {}"
    print(row.format("", "points/s", "ns/point", "note"))

    def line(label, seconds, count, note=""):
        print(row.format(label, f"{count / seconds / 1e6:,.1f}M", f"{seconds / count * 1e9:.1f}", note))

    line("C scan (flags + slice statistics), 1 thread", t["c1"], n)
    line(f"C scan, {threads} threads", t["cN"], n, "dk_ws_grid, all_values=0")
    line(f"scan() with the box search, {threads} threads", t["scan"], n, "what deltakins workspace runs")
    line(f"C, every value at every node, {threads} threads", t["all"], n, "five float32 maps")
    line(f"evaluate(points), {threads} threads", t["evaluate"], m, "dk_ws_points, five float64 values")
    line("numpy reference, 1 thread", t["numpy"], m, "tests/support/reference.py IK + numpy SVD")
    per_np = t["numpy"] / m
    print(row.format("speed-up C scan vs numpy, 1 thread", f"{per_np / (t['c1'] / n):.0f}x", "", ""))
    print(row.format(f"speed-up C scan vs numpy, {threads} threads", f"{per_np / (t['cN'] / n):.0f}x",
                     "", ""))
    print(f"\nchecks, C vs numpy on {m:,} nodes: flags identical at {100 * same_flags:.4f} % of them; "
          "max relative difference " + ", ".join(f"{k} {v:.1e}" for k, v in diffs.items()))

    rt = min(rep_t)
    ok = "ok" if rt <= TARGET_REPORT_S else "MISSED"
    c = rep["cylinder"]
    print(f"\nreport for configs/sim.ini at 5 mm (scan, cylinder refined and verified, JSON dict): "
          f"{rt:.2f} s best of 3 (target <= {TARGET_REPORT_S:g} s: {ok}); "
          + ", ".join(f"{k} {v:.2f} s" for k, v in rep["timing_s"].items() if k != "total"))
    if extra:
        print("  then " + ", ".join(f"{k} {v:.2f} s" for k, v in extra.items())
              + f": {rt + sum(extra.values()):.2f} s with the files")
    print(f"  workspace {rep['volume_mm3'] / 1e9:.4f} m³, usable {rep['usable_volume_mm3'] / 1e9:.4f} m³, "
          f"cylinder Ø{c['diameter_mm']:.2f} x {c['height_mm']:.2f} mm (z {c['z_bottom_mm']:.2f} .. "
          f"{c['z_top_mm']:.2f}), GCI {rep['gci']:.4f} (usable {rep['conditioning']['gci_usable']:.4f}, "
          f"cylinder {rep['conditioning']['gci_cylinder']:.4f})")


if __name__ == "__main__":
    main()
