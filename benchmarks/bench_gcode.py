"""G-code interpretation speed, deltakins beside LinuxCNC's standalone interpreter
``rs274 -g`` in the same run, on two programs:

* plain motion: a 100,000-line program of lines and arcs (no parameters);
* expression-heavy: named and numbered parameters, arithmetic and functions, O-word
  loops (while, repeat, do/while, if/elseif/else) and subroutine calls with arguments
  and return values, 1,500 turns of a loop: some 100,000 executed lines.

    python benchmarks/bench_gcode.py [--lines N] [--turns N] [--quick]

Rows: ``rs274 -g FILE`` (C++, printing every canonical call) and ``deltakins canon FILE``
(the same output, whole command: a fresh process, Python start-up included), then the
interpreter alone in Python (``deltakins.gcode.interpret``, no printing, in process).
Best of 3 wall times.  The outputs of rs274 and ``deltakins canon`` are compared (every
canonical call, name and arguments as printed, and the whole text) before they are
timed.  Lines/s are executed lines (the interpreter's count: a loop's lines each time
they run) over the time.
"""
from __future__ import annotations

import argparse
import math
import os
import random
import re
import shutil
import subprocess
import sys
import tempfile
import time

from deltakins.gcode import Interpreter, interpret, rs274_lines


def plain_program(n: int) -> str:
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


def expression_program(turns: int) -> str:
    """A loop of ``turns`` turns: each computes a phase, branches three ways on it, calls
    a subroutine that repeats a call of another (arguments, locals, a return value, a
    global), and runs a do/while; every value goes through parameters and expressions."""
    return f"""\
(expression-heavy: parameters, arithmetic, functions, O-word loops and calls)
G21 G90 G17 G64 P0.1
#<_scale> = 1.5
#100 = 0
#101 = 0
F3000
G0 X0 Y0 Z-900
o<spot> sub
  #<r> = [#1 * #<_scale>]
  #<a> = #2
  #<z> = [-900 - ABS[#3] / 2 + #<r> MOD 7]
  G1 X[#<r> * COS[#<a>]] Y[#<r> * SIN[#<a>]] Z#<z>
  o<spot> return [#<r> + 1]
o<spot> endsub
o<ring> sub
  #<i> = 0
  o201 repeat [#1]
    #<i> = [#<i> + 1]
    #<ang> = [#<i> * 360 / #1 + #2]
    o<spot> call [#3 + #<i> MOD 5] [#<ang>] [#<i> ** 2 / 10]
    #101 = [#101 + #<_value>]
  o201 endrepeat
o<ring> endsub
#<n> = 0
o100 while [#<n> LT {turns}]
  #<phase> = [#<n> * 7.3 MOD 360]
  o101 if [#<n> MOD 3 EQ 0]
    G0 X[100 * COS[#<phase>]] Y[100 * SIN[#<phase>]]
  o101 elseif [#<n> MOD 3 EQ 1 AND #<phase> GT 180]
    G1 X[SQRT[#<n> + 1] * 10] Y[-#<n> / 4] Z[-950 + FIX[#<phase> / 10]]
  o101 else
    #100 = [#100 + ROUND[#<phase>] - FUP[#<n> / 7]]
  o101 endif
  o<ring> call [4] [#<phase>] [50 + #<n> MOD 50]
  #<k> = 0
  o102 do
    #100 = [#100 - 1]
    #<k> = [#<k> + 1]
  o102 while [#<k> LT 3]
  #<n> = [#<n> + 1]
o100 endwhile
G1 X[#100 / 1000] Y[#101 / 1000]
M2
"""


#: a canonical call as rs274 -g prints it (tests/support/rs274.py reads it the same way)
_CALL = re.compile(r"^\s*\d+ N(?:\.+|\d+) *([A-Z][A-Z0-9_]*)\((.*)\)\s*$", re.M)


def calls(text: str) -> list:
    return _CALL.findall(text)


def best(fn, repeats=3) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def executed_lines(path: str) -> int:
    interp = Interpreter(path, machine_units="in")
    for _ in interp.run():
        pass
    return interp.executed


def workload(title: str, path: str, rs274) -> float | None:
    """Compare and time one program; the ratio deltakins canon / rs274 (None: no rs274)."""
    canon_cmd = [sys.executable, "-m", "deltakins", "canon", path]
    ours = subprocess.run(canon_cmd, capture_output=True, text=True, check=True).stdout
    total = executed_lines(path)
    rows = []
    if rs274:
        theirs = subprocess.run([rs274, "-g", path], capture_output=True, text=True).stdout
        a, b = calls(theirs), calls(ours)
        same = (f"identical ({len(a):,} calls{', same text' if theirs == ours else ', TEXT DIFFERS'})"
                if a == b else f"DIFFERENT (rs274 {len(a):,} calls, deltakins {len(b):,})")
        rows.append(("rs274 -g (LinuxCNC 2.9, C++)",
                     best(lambda: subprocess.run([rs274, "-g", path], capture_output=True))))
    else:
        same = "rs274 not installed"
    rows.append(("deltakins canon (whole command)",
                 best(lambda: subprocess.run(canon_cmd, capture_output=True))))
    rows.append(("deltakins.gcode.interpret (in process)",
                 best(lambda: sum(1 for _ in interpret(path, machine_units="in")))))
    rows.append(("interpret + rs274 formatting",
                 best(lambda: sum(1 for _ in rs274_lines(interpret(path, machine_units="in"))))))
    print(f"{title}: {total:,} executed lines; outputs of rs274 and deltakins canon: {same}\n")
    print(f"{'':42}{'seconds':>10}{'lines/s':>12}")
    for name, t in rows:
        print(f"{name:42}{t:10.3f}{total / t:12,.0f}")
    if not rs274:
        print()
        return None
    ratio = rows[1][1] / rows[0][1]
    print(f"\ndeltakins canon takes {ratio:.2f}x the time of rs274 (target: no slower)\n")
    return ratio


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lines", type=int, default=100_000, help="lines of the plain program")
    ap.add_argument("--turns", type=int, default=1500,
                    help="turns of the expression-heavy program's loop")
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    lines, turns = (2000, 20) if args.quick else (args.lines, args.turns)
    folder = tempfile.mkdtemp()
    plain = os.path.join(folder, "plain.ngc")
    with open(plain, "w") as fh:
        fh.write(plain_program(lines))
    expr = os.path.join(folder, "expressions.ngc")
    with open(expr, "w") as fh:
        fh.write(expression_program(turns))
    rs274 = shutil.which("rs274")
    ratios = [workload(f"plain motion ({lines:,} lines of lines and arcs)", plain, rs274),
              workload(f"expression-heavy ({turns:,} turns of an O-word loop with calls)",
                       expr, rs274)]
    if rs274:
        print("deltakins canon / rs274 time: plain motion %.2fx, expression-heavy %.2fx"
              % tuple(ratios))


if __name__ == "__main__":
    main()
