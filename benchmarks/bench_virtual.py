"""The cost of recording the virtual robot: ``deltakins run`` with and without ``--rrd``.

    python benchmarks/bench_virtual.py [--program FILE.ngc]

(a) in one process (rerun imported by a first run): the steady cost, what a long
    session or a notebook pays per run;
(b) as the command line runs it, a fresh process each time: the import of rerun-sdk
    (pyarrow and all) is paid on top.
Target: with / without <= 1.5x.  Also: the file's size per simulated second, and the
frames recorded (one each [DISPLAY]SAMPLE_PERIOD).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from deltakins.config import Ini
from deltakins.run import run_program

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "configs" / "sim.ini"


def best(f, n=3):
    times = []
    for _ in range(n):
        t0 = time.perf_counter()
        f()
        times.append(time.perf_counter() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--program", default=str(ROOT / "gcode" / "pick_and_place.ngc"))
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    if args.quick:
        args.program = str(ROOT / "gcode" / "standard_cycle.ngc")
    program = Path(args.program)
    period = Ini.read(SIM).number("DISPLAY", "SAMPLE_PERIOD") * 1e-9
    with tempfile.TemporaryDirectory() as tmp:
        rrd = os.path.join(tmp, "run.rrd")
        s = run_program(program, SIM, rrd=rrd)  # warm: rerun imported, caches filled
        w_plain = best(lambda: run_program(program, SIM))
        w_rrd = best(lambda: run_program(program, SIM, rrd=rrd))
        size = os.path.getsize(rrd)
        cli = [sys.executable, "-m", "deltakins", "run", str(program)]
        c_plain = best(lambda: subprocess.run(cli, check=True, capture_output=True), 2)
        c_rrd = best(lambda: subprocess.run(cli + ["--rrd", rrd], check=True, capture_output=True), 2)
    print(f"{program.name} on {SIM.name}: {s.duration:.3f} s of motion, a frame every "
          f"{period * 1e3:g} ms ({int(s.duration / period)} frames)")
    print(f"    (a) in one process:   without {w_plain:.3f} s, with --rrd {w_rrd:.3f} s  ->  "
          f"{w_rrd / w_plain:.2f}x   (target <= 1.5x: {'met' if w_rrd / w_plain <= 1.5 else 'NOT met'})")
    print(f"    (b) deltakins run:    without {c_plain:.3f} s, with --rrd {c_rrd:.3f} s  ->  "
          f"{c_rrd / c_plain:.2f}x   (importing rerun-sdk is part of it)")
    print(f"    the recording: {size / 1e6:.2f} MB, {size / s.duration / 1e3:.1f} kB per simulated second")


if __name__ == "__main__":
    main()
