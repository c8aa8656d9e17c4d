"""The spindle with S0 and the coolant at the program's end, against LinuxCNC 2.9's own
task, io and motion (headless, tests/support/lcnc_session.py): M3 S0 leaves spindle.0.on false
until an S makes it turn; M2 turns the coolant off.  The same program here switches the
same pins in the same order, the same dwell apart."""
import numpy as np
import pytest

from support import lcnc_session
from support import ROOT
from deltakins.run import run_program


BODY = "M3 S0\nG4 P0.2\nM3 S100\nG4 P0.2\nM5\nM7\nG4 P0.3\nM2\n"
PINS = {"spindle.0.on": "b", "iocontrol.0.coolant-mist": "b"}


def _switches(rows, period):
    """(time, pin, value) of every change, from per-servo-period samples."""
    out = []
    for pin, v in rows.items():
        for k in np.flatnonzero(v[1:] != v[:-1]) + 1:
            out.append((k * period, pin, bool(v[k])))
    return sorted(out)


@pytest.mark.linuxcnc("session")
def test_spindle_s0_and_coolant_at_the_end_as_linuxcnc(tmp_path):
    theirs = lcnc_session.run("G21 G90\nG0 X0 Y0 Z0\n" + BODY, PINS)
    assert "done" in theirs.display, theirs.output
    lcnc = _switches(theirs.rows, 0.001)
    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-900\n" + BODY)
    ours = run_program(prog, ROOT / "configs" / "sim.ini").outputs
    assert [(pin, on) for _, pin, on in ours] == [(pin, on) for _, pin, on in lcnc] == [
        ("spindle.0.on", True), ("spindle.0.on", False),
        ("iocontrol.0.coolant-mist", True), ("iocontrol.0.coolant-mist", False)]
    # the same dwells apart (LinuxCNC's io switches on its 0.1 s cycle: within it)
    for (t0, *_), (t1, *_), (u0, *_), (u1, *_) in zip(ours, ours[1:], lcnc, lcnc[1:]):
        assert abs((t1 - t0) - (u1 - u0)) <= 0.1 + 0.003
