"""Random programs, run the whole way as a user runs them (``deltakins check`` and
``deltakins run`` on the virtual robot and on the stepper machine): every one is
accepted, refused or aborted with one of the documented exit statuses, never a
traceback, and no NaN or infinity reaches a trace row; check and run agree on what
they refuse.  Small limits keep every example short."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from support.hostile import PARPORT, SIM, config
from deltakins.cli import main

HOSTILE = st.sampled_from(["[1/0]", "[0/0]", "[EXP[800]]", "[10**400]", "[SQRT[-1]]", "99999999",
                           "-99999999", "[#1]", "#<_x>", "[2**1000]", "1e3", "-0"])


def number(lo: float, hi: float):
    """Mostly a value in [lo, hi], now and then a hostile one."""
    plain = st.floats(lo, hi, allow_nan=False).map(lambda v: f"{v:.3f}")
    return st.integers(0, 24).flatmap(lambda k: HOSTILE if k == 0 else plain)


COORD = st.one_of(
    st.tuples(st.just("X"), number(-700, 700)), st.tuples(st.just("Y"), number(-700, 700)),
    st.tuples(st.just("Z"), number(-1400, -600)), st.tuples(st.just("A"), number(-500, 500)),
).map("".join)
FEED = st.integers(0, 24).flatmap(lambda k: st.sampled_from(
    ["F0", "F-5", "F1e9", "F0.0001", "F[0/0]"]) if k == 0 else number(100, 60000).map(lambda v: f"F{v}"))
LINE = st.one_of(
    st.tuples(st.sampled_from(["G0", "G1"]), st.lists(COORD, min_size=1, max_size=3, unique_by=lambda c: c[0]), FEED)
      .map(lambda t: " ".join([t[0], *t[1], t[2]])),
    st.tuples(st.sampled_from(["G2", "G3"]), st.lists(COORD, max_size=2, unique_by=lambda c: c[0]),
              st.sampled_from(["I10", "J-20", "R150", "I[0/0]", "R0", "I10 P3", "I10 P100000", "J5 P2"]), FEED)
      .map(lambda t: " ".join([t[0], *t[1], t[2], t[3]])),
    st.tuples(st.just("G4 P"), number(0, 2)).map("".join),
    st.sampled_from(["G61", "G64", "G64 P1", "G64 P0.01", "G91", "G90", "G20", "G21", "G93", "G94",
                     "M62 P0", "M63 P0", "M64 P0", "M65 P0", "M66 P0 L0", "M3 S100", "M5",
                     "#1=[#1+1]", "#<_x>=[EXP[710]]", "G92 X10", "G92.1", "G10 L2 P1 X5",
                     "G54", "G55", "(comment)", "(MSG, hello)", "/G0 X0", "M1"]),
    st.tuples(st.sampled_from(["o10 repeat [", "o10 while ["]), number(0, 50))
      .map(lambda t: f"{t[0]}{t[1]}]\nG1 X1 F6000\nG1 X0\no10 end{t[0].split()[1]}"),
)
PROGRAMS = st.lists(LINE, max_size=10).map(
    lambda lines: "G21 G90\nG0 X0 Y0 Z-900\n" + "\n".join(lines) + "\nM2\n")


@pytest.fixture(scope="module")
def machines(tmp_path_factory):
    folder = tmp_path_factory.mktemp("machines")
    small = {"TRAJ": {"MAX_PROGRAM_TIME": "4"}, "RS274NGC": {"MAX_EXECUTED_LINES": "3000"}}
    return {"sim": config(folder, small, base=SIM, name="sim.ini"),
            "parport": config(folder, small, base=PARPORT, name="parport.ini")}


def _status(argv) -> int:
    try:
        return main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        return int(exc.code)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=PROGRAMS, machine=st.sampled_from(["sim", "parport"]))
def test_random_programs_are_run_refused_or_aborted_cleanly(tmp_path, machines, capsys, text, machine):
    prog = Path(tmp_path) / "p.ngc"
    prog.write_text(text)
    trace = Path(tmp_path) / "t.csv"
    trace.unlink(missing_ok=True)
    ini = machines[machine]
    checked = _status(["check", prog, "--config", ini])
    ran = _status(["run", prog, "--config", ini, "--trace", trace])
    out = capsys.readouterr()
    assert checked in (0, 1, 2) and ran in (0, 1, 2), out.err
    assert "Traceback" not in out.err + out.out
    # what check refuses run refuses (run may still abort a program check passed:
    # the stepper machine's following error), and bad input is bad input to both
    if checked == 2:
        assert ran == 2, out.err
    if checked == 1:
        assert ran == 1 and "refused, nothing was sent" in out.err, out.err
    if ran == 0 or (ran == 1 and trace.exists()):
        with open(trace, newline="") as fh:
            rows = list(csv.reader(fh))[1:]
        for row in rows:
            assert all(math.isfinite(float(v)) for v in row), row
    else:
        assert not trace.exists()  # refused before the run: no trace at all


# -- check and run agree, with obstacles in the way ------------------------------------------

AROUND = st.floats(-350, 350).map(lambda v: round(v, 1))
DEPTH = st.floats(-1150, -850).map(lambda v: round(v, 1))
MOVE = st.one_of(
    st.tuples(st.sampled_from(["G0", "G1 F9000"]), AROUND, AROUND, DEPTH)
      .map(lambda t: f"{t[0]} X{t[1]} Y{t[2]} Z{t[3]}"),
    st.tuples(st.sampled_from(["G2", "G3"]), AROUND, AROUND, st.floats(500, 900).map(lambda v: round(v, 1)))
      .map(lambda t: f"{t[0]} X{t[1]} Y{t[2]} R{t[3]} F9000"),
    st.sampled_from(["G64 P1", "G61", "G4 P0.05", "M62 P0", "M63 P0"]),
)
BOX = st.tuples(AROUND, AROUND, DEPTH, st.floats(20, 200), st.floats(20, 200), st.floats(20, 150)).map(
    lambda b: ("TYPE = box\nMIN = {:.1f} {:.1f} {:.1f}\nMAX = {:.1f} {:.1f} {:.1f}\n"
               .format(b[0], b[1], b[2], b[0] + b[3], b[1] + b[4], b[2] + b[5])))
CYLINDER = st.tuples(AROUND, AROUND, st.floats(10, 120), DEPTH, st.floats(20, 300)).map(
    lambda c: ("TYPE = cylinder\nCENTER = {:.1f} {:.1f}\nRADIUS = {:.1f}\nZ_MIN = {:.1f}\nZ_MAX = {:.1f}\n"
               .format(c[0], c[1], c[2], c[3], c[3] + c[4])))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(moves=st.lists(MOVE, min_size=1, max_size=8),
       obstacles=st.lists(st.one_of(BOX, CYLINDER), max_size=3))
def test_check_and_run_refuse_and_accept_the_same_programs(tmp_path, capsys, moves, obstacles):
    """Random moves among random obstacles on the virtual robot: check and run give the
    same exit status; a program check refuses, run refuses before anything is sent, at
    the same line with the same message."""
    prog = Path(tmp_path) / "p.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-900\n" + "\n".join(moves) + "\nM2\n")
    extra = "".join(f"\n[OBSTACLE_{10 + k}]\n{text}" for k, text in enumerate(obstacles))
    ini = config(tmp_path, {"TRAJ": {"MAX_PROGRAM_TIME": "6"}}, base=SIM, extra=extra, name="obst.ini")
    checked = _status(["check", prog, "--config", ini])
    found = [line for line in capsys.readouterr().out.splitlines() if line.startswith(f"{prog}:")]
    ran = _status(["run", prog, "--config", ini])
    err = capsys.readouterr().err
    assert checked == ran, (checked, ran, found, err)
    if checked == 1:
        assert "refused, nothing was sent" in err, err
        assert found and found[0] in err, (found, err)

