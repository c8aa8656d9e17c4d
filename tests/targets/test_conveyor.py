"""gcode/conveyor_pick.ngc on both shipped machines: M66 waits on the conveyor's part
sensor (motion.digital-in-00), the wait's result reaches the program as #5399 when it
runs, and the program takes the way the inputs give it (checked again on the way)."""
from __future__ import annotations

from pathlib import Path

import pytest

from support.hostile import PARPORT, ROOT, SIM, config, deltakins, expect
from deltakins.run import run_program

PROGRAM = ROOT / "gcode" / "conveyor_pick.ngc"


def _picks(s):
    return [t for t, pin, on in s.outputs if pin == "motion.digital-out-00" and on]


@pytest.mark.parametrize("machine", [SIM, PARPORT])
def test_each_part_is_picked_after_it_comes(machine):
    s = run_program(PROGRAM, machine)
    assert s.aborted is None
    picks = _picks(s)
    assert len(picks) == 4  # the program's #<wanted>
    # parts come at 1, 5, 9, 13 s (sim.hal's conveyor): each pick after its part came
    for k, t in enumerate(picks):
        assert t > 1.0 + 4.0 * k
    # and the robot does not wait for nothing: each pick within a move of its part
    assert all(t < 1.0 + 4.0 * k + 1.0 for k, t in enumerate(picks))


def test_a_wait_that_times_out_gives_the_program_minus_one(tmp_path):
    """A conveyor with a part only every 30 s: the second M66 times out after its 10 s,
    #5399 is -1 in the running program, and it ends after one part, as on LinuxCNC."""
    slow = tmp_path / "slow.hal"
    slow.write_text("setp conveyor.interval 30\n")
    ini = config(tmp_path, {"HAL": {"HALFILE": f"sim.hal\nHALFILE = {slow}"}})
    s = run_program(PROGRAM, ini)
    assert s.aborted is None
    assert len(_picks(s)) == 1
    assert 11.0 < s.duration < 14.0  # the part at 1 s, then a 10 s wait in vain


def test_check_follows_the_way_the_program_waits_for(tmp_path):
    """Off-line there is no input: check takes every wait as the program waits for it
    (a high for L3), so the loop ends after its four parts."""
    expect(deltakins("check", PROGRAM), 0, "ok")
    expect(deltakins("check", PROGRAM, "--config", PARPORT), 0, "ok")


def test_a_way_taken_after_a_wait_that_fails_the_check_is_stopped_before_it_is_sent(tmp_path):
    """After a timed-out wait the program goes out of the workspace: check (which
    takes the wait as the program hopes) passes it; the run checks the way it takes
    and stops before the bad move is sent (exit 1), its trace kept up to there."""
    prog = tmp_path / "p.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-900\nM66 P1 L3 Q0.5\no1 if [#5399 LT 0]\n"
                    "  G1 Z-3000 F600\no1 endif\nG0 X100\nM2\n")
    expect(deltakins("check", prog), 0, "ok")
    trace = tmp_path / "t.csv"
    p = deltakins("run", prog, "--trace", trace)
    expect(p, 1, f"aborted: {prog}:5:", "after a wait (M66) and it fails the check")
    rows = trace.read_text().splitlines()
    assert len(rows) > 500  # the move from home and the half-second wait
    assert all(float(r.split(",")[3]) > -1300 for r in rows[1:])  # z: never the bad move


@pytest.mark.parametrize("interval, readings", [(4.0, 1), (30.0, 2)])
def test_the_run_replays_its_check_while_the_waits_end_as_assumed(tmp_path, monkeypatch,
                                                                  interval, readings):
    """The check plans the program once, taking each wait as ending as the program hopes;
    the run sends those blocks while every wait does (a part every 4 s: the program is
    read once), and where one ends otherwise (a part every 30 s: the second wait times
    out) plans it again from there with what the waits gave (read twice).  Either way
    the trace is, to the last digit, that of a run that keeps nothing of its check and
    plans the whole program again as it goes."""
    import deltakins.pipeline as pipeline
    import deltakins.run as run

    speed = tmp_path / "conveyor.hal"
    speed.write_text(f"setp conveyor.interval {interval}\n")
    ini = config(tmp_path, {"HAL": {"HALFILE": f"sim.hal\nHALFILE = {speed}"}})
    read = []

    class Counted(pipeline.Program):
        def __init__(self, *args, **kw):
            read.append(args[1])
            super().__init__(*args, **kw)
    monkeypatch.setattr(pipeline, "Program", Counted)
    replayed, again = tmp_path / "replayed.csv", tmp_path / "again.csv"
    first = run_program(PROGRAM, ini, trace=str(replayed))
    assert len(read) == readings  # the check's reading, and the run's where it plans again
    monkeypatch.setattr(run, "KEEP_SAMPLES", 0)  # nothing kept: the run plans it all again
    second = run_program(PROGRAM, ini, trace=str(again))
    assert replayed.read_text() == again.read_text()
    assert first.outputs == second.outputs and first.duration == second.duration
    assert len(_picks(first)) == (4 if interval < 10 else 1)
