"""One pass over a program: what is worked out once for a path and given again where
the program repeats it (a chain's speed profile, a corner's blend, a move's geometric
check) is exactly what working it out again gives, bit for bit and message for
message; and a program checked, then run, is planned once."""
from __future__ import annotations

import numpy as np
import pytest

from support import ROOT
from deltakins.check import Report, check_move
from deltakins.pipeline import Machine, Program, verify
from deltakins.planner import Arc, Line
from deltakins.planner.trajectory import Profiles

SIM = ROOT / "configs" / "sim.ini"

#: a cycle repeated with a dwell (each cycle planned from rest: the same chains again)
#: and without (one long blended chain: look-ahead windows handing on their speed)
CYCLE = """G21 G90 G64 P1
G0 X-150 Y0 Z-1000
F30000
o10 repeat [{n}]
  G1 Z-975
  G1 X150
  G1 Z-1000
  {dwell}
  G1 Z-975
  G2 X-150 Y0 I-150 J0
  G1 Z-1000
o10 endrepeat
G0 X0 Y0 Z-900
M2
"""


class _Forgetful(Profiles):
    """Profiles that keep nothing: every chain and corner worked out afresh."""

    class _NoCuts(dict):
        def __setitem__(self, key, value):
            pass

    def __init__(self):
        super().__init__()
        self.cuts = self._NoCuts()

    def put(self, key, profile):
        pass


def _blocks(machine: Machine, path, profiles=None):
    planner = machine.planner()
    if profiles is not None:
        planner.profiles = profiles
    return list(planner.plan(Program(machine, path).items())), planner


@pytest.mark.parametrize("dwell", ["G4 P0.035", ""], ids=["dwells", "blended"])
def test_a_repeated_chain_is_planned_exactly_as_afresh(tmp_path, dwell):
    path = tmp_path / "cycle.ngc"
    path.write_text(CYCLE.format(n=12, dwell=dwell))
    machine = Machine.from_config(SIM)
    kept, planner = _blocks(machine, path)
    fresh, _ = _blocks(machine, path, _Forgetful())
    assert len(kept) == len(fresh) > 12
    for a, b in zip(kept, fresh):
        for name in ("t", "points", "joints", "lines"):
            assert np.array_equal(getattr(a, name), getattr(b, name)), name
        assert a.files == b.files and a.continued == b.continued and a.continues == b.continues
        assert [(e.time, e.kind, e.source, e.detail) for e in a.events] == \
               [(e.time, e.kind, e.source, e.detail) for e in b.events]
    # it was worked out once: far fewer profiles and corners kept than planned
    assert len(planner.profiles._kept) < len(kept) / 3
    # (cuts holds the blends' sizes searched and the corners joined, each corner once)
    cuts = planner.profiles.cuts
    corners = [k for k in cuts if k[0] == "corner"]
    assert 0 < len(cuts) - len(corners) <= 8 and 0 < len(corners) <= 8


def test_repeated_moves_are_reported_at_each_of_their_lines(tmp_path):
    # the same failing moves (beyond a joint limit, into the table) on several lines
    path = tmp_path / "bad.ngc"
    path.write_text("G21 G90\nG0 X0 Y0 Z-1000\n" + "G1 X-800 Z-1150 F6000\nG0 X0 Z-1000\n"
                    "G1 X0 Y0 Z-1240\nG0 Z-1000\n" * 3 + "M2\n")
    machine = Machine.from_config(SIM)
    ours = verify(machine, path, timing=False).violations
    # the reference: every move checked on its own, nothing kept
    report = Report()
    for item in Program(machine, path).items():
        if isinstance(item, (Line, Arc)):
            check_move(machine.check, item, report)
    reference = report.violations()
    assert [str(v) for v in ours] == [str(v) for v in reference]
    lines = {v.line for v in ours}
    assert {3, 5, 7, 9, 11, 13} <= lines  # each repetition at its own line


def test_a_program_checked_then_run_is_planned_once(tmp_path):
    path = tmp_path / "cycle.ngc"
    path.write_text(CYCLE.format(n=4, dwell="G4 P0.01"))
    machine = Machine.from_config(SIM)
    verify(machine, path)
    profiles = machine.planner().profiles
    before = dict(profiles._kept)
    planned_again = list(machine.planner().plan(Program(machine, path).items()))
    assert planned_again and profiles._kept.keys() == before.keys()  # nothing new planned


def test_what_is_kept_stays_bounded(tmp_path):
    profiles = Profiles()
    profiles.MAX_POINTS = 1000
    for k in range(50):
        profiles.put(k, (np.zeros(300), np.zeros(300), [300]))
    assert profiles._points <= 1000 and len(profiles._kept) == 3
    assert profiles.get(49) is not None and profiles.get(0) is None
    profiles.put("huge", (np.zeros(5000), np.zeros(5000), [5000]))  # never kept
    assert profiles.get("huge") is None
