"""``deltakins run`` end to end, as a user runs it: a fresh process per program.

    python benchmarks/bench_run.py [--repeats 3] [--quick]

For every shipped program (gcode/*.ngc that passes the check) and a 30-cycle Adept
program with dwells (25 mm up, 305 mm across, 25 mm down and back, G64 P1, 35 ms at
pick and at place: the everyday delta workload), on configs/sim.ini (the virtual
robot) and configs/parport.ini (stepgen, the emulated port and the drivers in a
20 us base thread), and on parport.ini with ``--vcd``: the simulated seconds of
motion per wall second of the whole command (Python's start-up, imports, the config,
the check, the plan, the HAL, the summary), best of REPEATS rounds (each round runs
every cell once, so that a slow spell of the machine does not cost one cell all its runs).

The processes run with Python's bytecode cache on (PYTHONDONTWRITEBYTECODE unset), as
an installed package has it (pip compiles it at install); one untimed run first fills
it.  Beside it, the reference floor measured in the same run: a fresh Python process that
only imports numpy and deltakins' command line (what any run pays before it reads its
program), and the factor the run would have without it.
"""
from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from programs import adept_program

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = {"sim.ini": ROOT / "configs" / "sim.ini", "parport.ini": ROOT / "configs" / "parport.ini"}

#: the Adept cycle, 30 times, with a 35 ms dwell at pick and at place
ADEPT30 = adept_program(30, "adept30: the Adept cycle 30 times, a 35 ms dwell at pick and at place",
                        park=True)


#: the processes' environment: with the bytecode cache
ENV = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def fresh(args, cwd=ROOT) -> tuple:
    """(wall s, stdout) of one fresh process."""
    t0 = time.perf_counter()
    p = subprocess.run(args, cwd=cwd, capture_output=True, text=True, stdin=subprocess.DEVNULL,
                       env=ENV)
    wall = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, args))}: exit {p.returncode}\n{p.stderr[-2000:]}")
    return wall, p.stdout


def motion_seconds(stdout: str) -> float:
    """The run's own figure: its first line says 'PROGRAM: S s of motion, ...'."""
    head = stdout.splitlines()[0]
    return float(head.split(": ", 1)[1].split(" s of motion")[0])


def one_run(program: Path, config: Path, extra=()) -> tuple:
    """(motion s, wall s) of ``deltakins run`` in a fresh process."""
    wall, out = fresh([sys.executable, "-m", "deltakins", "run", str(program),
                       "--config", str(config), *extra])
    return motion_seconds(out), wall


#: the aims: simulated s per wall s, by column
TARGETS = {"sim.ini": 200.0, "parport.ini": 100.0, "parport.ini --vcd": 25.0}


#: how the reference processes end: as the command does (deltakins.cli.main), their
#: objects left out of the collection Python makes at exit (gc.freeze), so that the
#: reference is the least such a process costs, not 10-20 ms of numpy's teardown more
_END_AS_THE_COMMAND = "; import gc; gc.freeze()"


def floor_run() -> float:
    """The least a fresh `deltakins run` costs before its program: Python, numpy and
    deltakins' command line imported."""
    return fresh([sys.executable, "-c", "import numpy, deltakins.cli" + _END_AS_THE_COMMAND])[0]


def python_run() -> float:
    """What the interpreter alone costs a fresh process: its start-up (site and any .pth
    files of its environment included), nothing imported."""
    return fresh([sys.executable, "-c", "pass"])[0]


def numpy_run() -> float:
    """The least any fresh Python process with numpy costs: Python and numpy alone."""
    return fresh([sys.executable, "-c", "import numpy" + _END_AS_THE_COMMAND])[0]


def best_of_rounds(jobs: list, repeats: int) -> tuple:
    """(floor s, {job: (motion s, best wall s)}): every job, and the floor, once a round,
    ``repeats`` rounds: a slow spell of the machine costs every cell one of its runs,
    not one cell all of them."""
    best: dict = {}
    floors, numpys, pythons = [], [], []
    for _ in range(repeats):
        floors.append(floor_run())
        numpys.append(numpy_run())
        pythons.append(python_run())
        for job in jobs:
            motion, wall = one_run(*job)
            best[job] = (motion, min(wall, best.get(job, (0.0, wall))[1]))
    return min(floors), min(numpys), min(pythons), best


def programs(tmp: Path, quick: bool) -> list:
    adept = tmp / "adept30.ngc"
    adept.write_text(ADEPT30)
    shipped = [p for p in sorted((ROOT / "gcode").glob("*.ngc")) if p.name != "check_fails.ngc"]
    return [adept] if quick else [*shipped, adept]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true",
                    help="one program, one repeat, as the test suite runs it (it completes "
                    "and its figures are consistent; no figure to keep)")
    args = ap.parse_args()
    repeats = 1 if args.quick else args.repeats
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        runs = programs(tmp, args.quick)
        one_run(runs[0], CONFIGS["sim.ini"])  # (the bytecode cache filled, untimed)
        vcd = tmp / "run.vcd"
        jobs = [(program, config, ()) for program in runs for config in CONFIGS.values()]
        jobs += [(program, CONFIGS["parport.ini"], ("--vcd", str(vcd))) for program in runs]
        base, bare, python, best = best_of_rounds(jobs, repeats)
        assert vcd.stat().st_size > 0, "the --vcd run wrote no waveform"
        print(f"deltakins run, a fresh process each, best of {repeats} rounds; "
              f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()} "
              f"({environment()})")
        print(f"reference: a fresh process importing numpy and deltakins.cli: {base * 1e3:.0f} ms; "
              f"Python and numpy alone: {bare * 1e3:.0f} ms; Python alone: {python * 1e3:.0f} ms")
        print()
        print("| program | motion | " + " | ".join(TARGETS) + " |")
        print("| --- | --- | --- | --- | --- |")
        for program in runs:
            cells = [best[(program, config, ())] for config in CONFIGS.values()]
            cells.append(best[(program, CONFIGS["parport.ini"], ("--vcd", str(vcd)))])
            motion = cells[0][0]
            row = " | ".join(cell(m, wall, base, bare, target)
                             for (m, wall), target in zip(cells, TARGETS.values()))
            print(f"| {program.name} | {motion:.1f} s | {row} |")
        print()
        print("each cell: simulated s of motion per wall s of the whole command, and in "
              "brackets without the reference's start-up; aims "
              + ", ".join(f"{v:.0f}x on {k}" for k, v in TARGETS.items())
              + f"; *: met; -: the aim leaves less wall time (motion / aim) than Python and "
              f"numpy alone take ({bare * 1e3:.0f} ms): no fresh process can meet it")


def environment() -> str:
    """Where the interpreter runs: a virtual environment (what ``pip install`` into a
    fresh venv gives) or the interpreter's own installation, whose site-packages may
    hold other packages' .pth files that every process runs at start-up."""
    if sys.prefix != sys.base_prefix:
        return f"a virtual environment, {sys.prefix}"
    return f"the interpreter's own site-packages, {sys.prefix}"


def cell(motion: float, wall: float, base: float, bare: float, target: float) -> str:
    """One cell: the factor, the factor above the reference, and whether the aim is
    met (*) or below what Python and numpy alone take (-)."""
    mark = "*" if motion / wall >= target else ("-" if motion / target < bare else "")
    return f"{motion / wall:.0f}x ({motion / max(wall - base, 1e-9):.0f}x){mark}"


if __name__ == "__main__":
    main()
