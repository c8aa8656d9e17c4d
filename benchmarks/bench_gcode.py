"""G-code interpretation speed: lines per second for a 100,000-line program of lines and
arcs, deltakins beside LinuxCNC's standalone interpreter ``rs274 -g`` in the same run.

    python benchmarks/bench_gcode.py [--lines N]

Rows: ``rs274 -g FILE`` (C++, printing every canonical call), ``deltakins canon FILE``
(the same output, whole command), and the interpreter alone in Python
(``deltakins.gcode.interpret``, no printing).  Best of 3 wall times.  The outputs of
rs274 and ``deltakins canon`` are compared before they are timed.
"""
from __future__ import annotations

import argparse
import math
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time

from deltakins.gcode import interpret, rs274_lines


def program(n: int) -> str:
    """n lines alternating straight moves and arcs (I/J centres exactly on the circle)."""
    rng = random.Random(1)
    lines = ["G21 G90 G17 G64 P0.1", "G0 X0 Y0 Z-900", "F3000"]
    x = y = 0.0
    for i in range(n):
        if i % 2 == 0:
            x, y = round(rng.uniform(-300, 300), 3), round(rng.uniform(-300, 300), 3)
            lines.append(f"G1 X{x} Y{y} Z{round(rng.uniform(-1100, -900), 3)}")
        else:
            cx, cy, a = x + 50, y, rng.uniform(0, 2 * math.pi)
            ex, ey = round(cx + 50 * math.cos(a), 4), round(cy + 50 * math.sin(a), 4)
            lines.append(f"G{rng.choice((2, 3))} X{ex} Y{ey} I50 J0")
            x, y = ex, ey
    lines.append("M2")
    return "\n".join(lines) + "\n"


def best(fn, repeats=3) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lines", type=int, default=100_000)
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    n = 2000 if args.quick else args.lines
    folder = tempfile.mkdtemp()
    path = os.path.join(folder, "bench.ngc")
    with open(path, "w") as fh:
        fh.write(program(n))
    total = n + 4

    canon_cmd = [sys.executable, "-m", "deltakins", "canon", path]
    ours = subprocess.run(canon_cmd, capture_output=True, text=True, check=True).stdout
    rs274 = shutil.which("rs274")
    rows = []
    if rs274:
        theirs = subprocess.run([rs274, "-g", path], capture_output=True, text=True).stdout
        same = "identical" if theirs == ours else "DIFFERENT"
        t = best(lambda: subprocess.run([rs274, "-g", path], capture_output=True))
        rows.append(("rs274 -g (LinuxCNC 2.9, C++)", t))
    else:
        same = "rs274 not installed"
    rows.append(("deltakins canon (whole command)",
                 best(lambda: subprocess.run(canon_cmd, capture_output=True))))
    rows.append(("deltakins.gcode.interpret (in process)",
                 best(lambda: sum(1 for _ in interpret(path, machine_units="in")))))
    rows.append(("interpret + rs274 formatting",
                 best(lambda: sum(1 for _ in rs274_lines(interpret(path, machine_units="in"))))))

    print(f"{total:,} lines (lines and arcs); outputs of rs274 and deltakins canon: {same}\n")
    print(f"{'':42}{'seconds':>10}{'lines/s':>12}")
    for name, t in rows:
        print(f"{name:42}{t:10.3f}{total / t:12,.0f}")
    if rs274:
        ratio = rows[1][1] / rows[0][1]
        print(f"\ndeltakins canon takes {ratio:.1f}x the time of rs274 (target: no slower)")


if __name__ == "__main__":
    main()
