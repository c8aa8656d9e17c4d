"""The README's G-code language table, held to the code.

The table (README.md, section "G-code") is read at test time: every code of its
supported rows (motion, modes, coordinates, M codes; ranges such as ``G54–G59.3``
expanded, the words a code is listed with, ``G64 P Q``, ``M66 P/E L Q``, each taken
too) must have an observation here, and every one must change something a user can
see when the program runs on configs/sim.ini's machine: a pin, an event, the path,
a parameter.  Each is shown by two programs that differ only by the code (or by the
word's value, or by the code against its opposite), run through the whole pipeline
(interpreter, planner, the HAL of hal/sim.hal with its motion module, stepped servo
period by servo period): what differs between the two runs is the code's effect,
and each case also says what that effect must be.  The only codes that change
nothing are G40, G49, G98 and G99, documented as accepted: they cancel modes a delta
never enters; for them the canonical calls must be LinuxCNC's own (rs274 -g) and the
run must be the same as without them.

Every code of the "not supported" row is refused at its line (``FILE:LINE:``, by the
interpreter and by ``deltakins check``, exit 2), the message naming it; and every
code the interpreter knows is in the table, so that the table cannot drift from the
code in either direction.  Every axis letter of the motion row moves its axis (and an
extra axis its joint) on a machine that has it, and is refused at its line, by name,
on sim.ini where it lacks it.  The programs with the codes are LinuxCNC's too: rs274 -g
reads them into the same canonical calls.  A hypothesis test draws programs of
supported codes: each is interpreted, segmented and checked, or refused with a
``FILE:LINE:`` GCodeError, nothing else.
"""
from __future__ import annotations

import difflib
import hashlib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from support import linuxcnc
from support.hostile import ROOT, SIM, config, deltakins, expect
from support.rs274 import run_rs274

from deltakins.cli import main
from deltakins.gcode import GCodeError, interpret, rs274_lines
from deltakins.pipeline import Machine, plan, verify
from deltakins.planner import segments
from deltakins.run import ferror_limits, wire

README = ROOT / "README.md"
SUPPORTED_ROWS = ("motion", "modes", "coordinates", "M codes")
UNSUPPORTED_ROW = "not supported"

# -- the table, as the README has it -------------------------------------------------

CODE = r"[GM]\d+(?:\.\d+)?(?![\d.])"  # not G38 of G38.x
# a group of codes: G2/G3, G54–G59.3, G92/G92.1/G92.2/G92.3, then the words listed
# with them ("G64 P Q", "M66 P/E L Q", "G10 L2 / L20 P", "M67/M68 E Q"): capital
# letters, alone or with digits, not G or M (the next code), not followed by a dot (G5.x)
_GROUP = re.compile(rf"({CODE}(?:\s*[/\u2013\u2014-]\s*{CODE})*)"
                    r"((?:\s*/?\s*[A-FH-LN-Z]\d*(?![\w.]))*)")
_RANGE = re.compile(rf"({CODE})\s*[\u2013\u2014-]\s*({CODE})")
_WORD = re.compile(r"[A-FH-LN-Z]\d*")
# LinuxCNC's members of a family written with ".x"
FAMILIES = {"G38": ["G38.2", "G38.3", "G38.4", "G38.5"], "G5": ["G5", "G5.1", "G5.2", "G5.3"]}


def table_rows(text: Optional[str] = None) -> Dict[str, str]:
    """{row name: its supported and notes cells, joined by " | "} of the G-code
    section's table (backticks dropped)."""
    text = README.read_text() if text is None else text
    section = re.search(r"^## G-code\n(.*?)^## ", text, re.S | re.M)
    assert section, "README.md has no '## G-code' section"
    rows = {}
    for line in section.group(1).splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if line.startswith("|") and len(cells) >= 2 and cells[0]:
            rows[cells[0]] = " | ".join(cells[1:]).replace("`", "")  # (a word ends at a cell)
    return rows


def _number(code: str) -> Tuple[int, int]:
    whole, _, tenth = code[1:].partition(".")
    return int(whole), int(tenth or 0)


def expand(first: str, last: str) -> List[str]:
    """G54–G59.3: G54 .. G59, then G59.1 .. G59.3."""
    letter = first[0]
    (a, _), (b, tenth) = _number(first), _number(last)
    assert letter == last[0] and a <= b, (first, last)
    return ([f"{letter}{n}" for n in range(a, b + 1)]
            + [f"{letter}{b}.{k}" for k in range(1, tenth + 1)])


def codes_in(cell: str) -> List[str]:
    """The entries of a row: each code, and ``CODE WORD`` for each word listed with
    its group (``G64 P Q``: G64, G64 P, G64 Q; ``M67/M68 E Q``: M67, M68, M67 E, M68 E,
    M67 Q, M68 Q; ``M3/M4/M5 + S``: the S word on its own)."""
    entries: List[str] = []
    for m in _GROUP.finditer(cell):
        codes: List[str] = []
        for item in re.split(r"\s*/\s*", m.group(1)):
            r = _RANGE.fullmatch(item)
            codes.append(expand(r.group(1), r.group(2)) if r else [item])
        entries += [c for group in codes for c in group]
        for word in _WORD.findall(m.group(2)):
            entries += [f"{c} {word}" for group in codes for c in group]
    for m in re.finditer(r"\b([GM]\d+)\.x\b", cell):
        assert m.group(1) in FAMILIES, f"the test does not know the members of {m.group(0)}"
        entries += FAMILIES[m.group(1)]
    if re.search(r"\+\s*S\b", cell):
        entries.append("S")
    return list(dict.fromkeys(entries))


def supported_entries(rows: Optional[Dict[str, str]] = None) -> List[str]:
    rows = table_rows() if rows is None else rows
    missing = [r for r in SUPPORTED_ROWS if r not in rows]
    assert not missing, f"README's G-code table has no row {missing} (rows: {sorted(rows)})"
    return list(dict.fromkeys(e for r in SUPPORTED_ROWS for e in codes_in(rows[r])))


def axis_letters(cell: str) -> List[str]:
    """The single capital letters after "axes" up to the end of the clause ("axes X Y Z
    A (B, C accepted); ..."), or before "axes" ("U V W axes")."""
    after = re.search(r"\baxes\b([^;|]*)", cell)
    before = re.search(r"((?:\b[A-Z]\b[\s,]*)+)axes\b", cell)
    found = (after.group(1) if after else "") + " " + (before.group(1) if before else "")
    return list(dict.fromkeys(re.findall(r"\b[A-Z]\b", found)))


def unsupported_entries(rows: Optional[Dict[str, str]] = None) -> List[str]:
    """The not-supported row's codes, T (a word) and the axis letters it names."""
    rows = table_rows() if rows is None else rows
    assert UNSUPPORTED_ROW in rows, f"README's G-code table has no row {UNSUPPORTED_ROW!r}"
    cell = rows[UNSUPPORTED_ROW]
    entries = [e for e in codes_in(cell) if " " not in e]
    if re.search(r"\bT\b", cell):
        entries.append("T")
    return list(dict.fromkeys(entries + axis_letters(cell)))


def _parsed(what: Callable[[], List[str]]) -> List[str]:
    """A parse for parametrisation: none where the README cannot be parsed (the tests
    of the parse itself say why)."""
    try:
        return what()
    except (AssertionError, OSError):
        return []


# -- a program run on the machine, and what a user sees of it -------------------------

START = "G0 X0 Y0 Z-900\n"  # the first move, from home: sim.ini's workspace, above the table
SERVO = 0.001  # s: sim.ini's servo period
# the output pins a program's codes may switch: the spindle's (the end effector), the
# coolant (LinuxCNC's io), motion's digital and analog outputs
WATCHED = ("spindle.0.on", "spindle.0.forward", "spindle.0.reverse", "spindle.0.brake",
           "spindle.0.speed-out", "iocontrol.0.coolant-mist", "iocontrol.0.coolant-flood",
           *(f"motion.digital-out-{k:02d}" for k in range(4)),
           *(f"motion.analog-out-{k:02d}" for k in range(4)))
ANALOG_IN_00 = 2.5  # what the test machine's extra HAL file sets motion.analog-in-00 to


@dataclass
class Run:
    """A program run as ``deltakins run`` runs it (verified, planned, the HAL of the
    machine's HAL files stepped servo period by servo period), as seen from outside."""

    text: str
    t: np.ndarray                # s: each servo row motion commanded (or held, waiting)
    points: np.ndarray           # (n, W): the commanded tool point x y z a (b c ...)
    joints: np.ndarray           # (n, W): the joints' commanded positions (joint.N.pos-cmd)
    lines: np.ndarray            # the program line of each row
    events: List[tuple]          # (kind, detail, line) as motion applied them
    event_times: List[float]
    pins: List[tuple]            # (t, pin, value): each change of a WATCHED pin, as seen
    #                              at the end of each servo period
    printed: List[str]           # the (PRINT, ...) texts, from the interpreter (#5399 as
    #                              the check takes it: none of these prints it)

    def line_of(self, fragment: str) -> int:
        """The number of the first program line holding ``fragment``."""
        return next(k for k, s in enumerate(self.text.splitlines(), 1) if fragment in s)

    def on_line(self, fragment: str) -> np.ndarray:
        return self.points[self.lines == self.line_of(fragment)]

    @property
    def end(self) -> np.ndarray:
        return self.points[-1]

    @property
    def duration(self) -> float:
        return float(self.t[-1])

    def switched(self, pin: str, value=True) -> List[float]:
        """When ``pin`` took ``value``."""
        return [t for t, p, v in self.pins if p == pin and v == value]

    def gap(self, corner) -> float:
        """The path's closest approach to a point (mm)."""
        return float(np.min(np.linalg.norm(self.points[:, :3] - np.asarray(corner), axis=1)))

    def kinds(self) -> List[tuple]:
        return [(kind, detail) for kind, detail, _ in self.events]


def differences(a: Run, b: Run) -> List[str]:
    """What a user sees differ between two runs: the path (its points or timing), the
    events (what and when: not their program lines, which an extra line shifts), the
    pins, the parameters printed."""
    out = []
    if a.points.shape != b.points.shape or not np.allclose(a.points, b.points, rtol=0, atol=1e-9):
        out.append("path")
    if a.kinds() != b.kinds() or not np.allclose(a.event_times, b.event_times, rtol=0, atol=1e-9):
        out.append("events")
    if a.pins != b.pins:
        out.append("pins")
    if a.printed != b.printed:
        out.append("parameters")
    return out


class Bench:
    """A machine (its INI in ``folder``), programs written to the folder, each run once."""

    def __init__(self, folder: Path, ini: Path):
        self.folder = folder
        self.ini = ini
        self.machine = Machine.from_config(ini)
        self._runs: Dict[str, Run] = {}

    def write(self, text: str) -> Path:
        path = self.folder / f"p{hashlib.sha1(text.encode()).hexdigest()[:12]}.ngc"
        path.write_text(text)
        return path

    def run(self, text: str) -> Run:
        if text not in self._runs:
            self._runs[text] = self._run(text)
        return self._runs[text]

    def _run(self, text: str) -> Run:
        machine, path = self.machine, self.write(text)
        verified = verify(machine, path, keep_samples=10**6)
        assert verified.ok, f"{text}\n{verified.violations}"
        live = {}
        blocks = plan(machine, path, verified, wait_result=lambda wait: _wait_result(live))
        hal, motion = wire(machine.ini, blocks, ferror_limits(machine.ini))
        live["motion"] = motion
        pins = [hal.pins[name] for name in WATCHED]
        before = [p.value for p in pins]
        changes = []
        try:
            hal.start()
            while not motion.done:
                hal.advance(SERVO)
                now = round(hal.time_ns * 1e-9, 6)
                for k, (name, pin) in enumerate(zip(WATCHED, pins)):
                    if pin.value != before[k]:
                        before[k] = pin.value
                        changes.append((now, name, pin.value))
                assert hal.time_ns < 30e9, "the run did not end"
            motion.flush()
            assert motion.aborted is None, motion.aborted
        finally:
            hal.close()
        t, joints, _fb, points, lines = motion.trace()
        printed = [c.args[0] for c in interpret(path, **machine.interp) if c.name == "PRINT"]
        return Run(text, t, points, joints, lines,
                   [(e.kind, tuple(e.detail), e.source.line) for e in motion.events],
                   [e.time for e in motion.events], changes, printed)


def _wait_result(live: dict) -> float:
    """#5399 after an M66, as the run gives it: what motion's wait ended with (asked
    only once the wait is over)."""
    result = live["motion"].wait_result
    assert result is not None, "the program went on before its wait was over"
    return result


_MACHINES: Dict[str, Machine] = {}


def _machine() -> Machine:
    """configs/sim.ini's machine, read once."""
    if "sim" not in _MACHINES:
        _MACHINES["sim"] = Machine.from_config(SIM)
    return _MACHINES["sim"]


def program(prelude: str, body: str) -> str:
    return START + prelude + body + "M2\n"


@pytest.fixture(scope="module")
def bench(tmp_path_factory) -> Bench:
    """sim.ini's machine, and one HAL line more: motion.analog-in-00 held at
    ANALOG_IN_00, an analog input for M66 E to read."""
    folder = tmp_path_factory.mktemp("language")
    extra = folder / "analog_input.hal"
    extra.write_text(f"setp motion.analog-in-00 {ANALOG_IN_00}\n")
    return Bench(folder, config(folder, {"HAL": {"HALFILE": f"sim.hal\nHALFILE = {extra}"}}))


AXES = "XYZABCUVW"  # LinuxCNC's axis letters: joint n is axis n on a delta (rotarydeltakins)


def all_axes_bench(folder: Path, letters: str) -> Bench:
    """sim.ini with every axis of ``letters`` ([TRAJ]COORDINATES, [KINS]JOINTS, a
    [JOINT_n] for each joint beyond sim.ini's four, its motor looped back as sim.hal
    loops the others)."""
    joints = max(4, 1 + max(AXES.index(a) for a in letters))
    sections = "".join(
        f"\n[JOINT_{n}]\nTYPE = {'ANGULAR' if n < 6 else 'LINEAR'}\nHOME = 0.0\n"
        "MIN_LIMIT = -360\nMAX_LIMIT = 360\nMAX_VELOCITY = 360\nMAX_ACCELERATION = 3600\n"
        "SCALE = 10.0\nFERROR = 1.0\nMIN_FERROR = 0.1\n" for n in range(4, joints))
    loop = folder / "loop.hal"
    loop.write_text("".join(f"net j{n}-pos joint.{n}.motor-pos-cmd => joint.{n}.motor-pos-fb\n"
                            for n in range(4, joints)))
    ini = config(folder, {"KINS": {"JOINTS": str(joints)},
                          "TRAJ": {"COORDINATES": "".join(a for a in AXES if a in letters)},
                          "HAL": {"HALFILE": f"sim.hal\nHALFILE = {loop}"}}, extra=sections)
    return Bench(folder, ini)


# -- each supported code: two programs, and what must differ between their runs -------

@dataclass
class Case:
    """``prelude`` (after START), then ``with_`` (the code) or ``control`` (the same
    without it, or with the word's other value, or the opposite code); ``effect``
    asserts what the code did, given both runs; ``what``: what a user sees change."""

    what: str
    prelude: str
    with_: str
    control: str
    effect: Callable[["Run", "Run"], None]
    #: a program without the code whose path (points and timing) must be the same
    equivalent: Optional[str] = None


def near(value: float, wanted: float, tolerance: float, what: str) -> None:
    assert abs(value - wanted) <= tolerance, f"{what}: {value!r}, wanted {wanted!r} +- {tolerance}"


def ends_at(with_x: float, control_x: float, axis: int = 0, tol: float = 1e-6):
    def effect(w: Run, c: Run) -> None:
        near(w.end[axis], with_x, tol, f"with the code, the end's {'xyza'[axis]}")
        near(c.end[axis], control_x, tol, f"without it, the end's {'xyza'[axis]}")
    return effect


def time_on(run: Run, fragment: str) -> float:
    """s the tool spends on the program line holding ``fragment``."""
    return len(run.on_line(fragment)) * SERVO


def speeds(run: Run) -> np.ndarray:
    return np.linalg.norm(np.diff(run.points[:, :3], axis=0), axis=1) / np.diff(run.t)


CORNER = (50.0, 0.0, -900.0)
SQUARE = "G1 X50 F6000\nY50\n"  # a 90 degree corner at CORNER


def stops_at_corner(stops: bool):
    """With the code the tool goes through the corner (it stops there), without it the
    corner is blended (or the other way round)."""
    def effect(w: Run, c: Run) -> None:
        stopping, blending = (w, c) if stops else (c, w)
        assert stopping.gap(CORNER) < 1e-6, f"exact stop: {stopping.gap(CORNER)} mm from the corner"
        assert blending.gap(CORNER) > 0.01, f"blended: {blending.gap(CORNER)} mm from the corner"
        closest = int(np.argmin(np.linalg.norm(blending.points[:, :3] - CORNER, axis=1)))
        assert speeds(blending)[closest - 1] > 1.0, "a blended corner is passed moving"
    return effect


def circle_fit(points2: np.ndarray) -> Tuple[float, float]:
    """(radius, worst residual) of the least-squares circle through 2-D points."""
    x, y = points2[:, 0], points2[:, 1]
    a = np.column_stack([x, y, np.ones_like(x)])
    (d, e, f), *_ = np.linalg.lstsq(a, -(x * x + y * y), rcond=None)
    cx, cy = -d / 2, -e / 2
    r = math.sqrt(cx * cx + cy * cy - f)
    return r, float(np.max(np.abs(np.hypot(x - cx, y - cy) - r)))


HELIX = "G2 X40 Y40 Z-940 R30 F3000\n"  # a 30 mm arc whose ends differ in every plane
PLANE_AXES = {"G17": (0, 1), "G18": (2, 0), "G19": (1, 2)}


def arc_in(plane: str):
    def effect(w: Run, c: Run) -> None:
        r, residual = circle_fit(w.on_line("G2 X40")[:, PLANE_AXES[plane]])
        near(r, 30.0, 0.01, f"{plane}: the arc's radius in its plane")
        assert residual < 0.01, f"{plane}: the arc is not a circle in its plane ({residual} mm)"
        r_other, residual_other = circle_fit(c.on_line("G2 X40")[:, PLANE_AXES[plane]])
        assert residual_other > 0.1 or abs(r_other - 30.0) > 0.1, "the control is in the same plane"
    return effect


FULL_CIRCLE = "G2 X10 Y0 I25 J0 F6000\n"  # from X10: centre X35 (I incremental) or X25


def reaches_x(with_max: float, control_max: float):
    def effect(w: Run, c: Run) -> None:
        near(w.points[:, 0].max(), with_max, 0.01, "with the code, the path's largest x")
        near(c.points[:, 0].max(), control_max, 0.01, "without it, the path's largest x")
    return effect


def lasts_longer(by: float):
    def effect(w: Run, c: Run) -> None:
        near(w.duration - c.duration, by, 2 * SERVO, "the program's duration, with less without")
    return effect


def has_event(kind: str, detail: tuple):
    def effect(w: Run, c: Run) -> None:
        assert (kind, detail) in w.kinds(), w.kinds()
        assert (kind, detail) not in c.kinds(), c.kinds()
    return effect


def dwells(seconds: float):
    def effect(w: Run, c: Run) -> None:
        lasts_longer(seconds)(w, c)
        has_event("dwell", (seconds,))(w, c)
    return effect


def printed(with_value: float, control_value: float):
    def effect(w: Run, c: Run) -> None:
        assert [float(s) for s in w.printed] == [with_value], w.printed
        assert [float(s) for s in c.printed] == [control_value], c.printed
    return effect


def feed_or_rapid(fragment: str, length: float, feed: float, rapid: bool):
    """The move on the line holding ``fragment`` (``length`` mm): at the feed (mm/s),
    never faster, so at least length / feed s, in one run; as a rapid, far faster,
    in the other (G0 with the code: ``rapid``)."""
    def effect(w: Run, c: Run) -> None:
        fed, fast = (c, w) if rapid else (w, c)
        on_fed = fed.lines[1:] == fed.line_of(fragment)
        assert speeds(fed)[on_fed].max() <= feed * (1 + 1e-9), "a feed move beyond its F"
        assert time_on(fed, fragment) >= length / feed - SERVO
        on_fast = fast.lines[1:] == fast.line_of(fragment)
        assert speeds(fast)[on_fast].max() > 5 * feed, "a rapid at the feed"
    return effect


def inverse_time(inverse: bool):
    """G1 X10 F600: 1/600 min in G93 (10 mm at 100 mm/s), 10 mm at 10 mm/s in G94:
    never less, and ten times as long in G94."""
    def effect(w: Run, c: Run) -> None:
        g93, g94 = (w, c) if inverse else (c, w)
        assert time_on(g93, "X10") >= 0.1 and time_on(g94, "X10") >= 1.0
        assert time_on(g94, "X10") > 5 * time_on(g93, "X10")
    return effect


def straight_merge(w: Run, c: Run) -> None:
    """G64 Q: the zigzag within Q of one line goes out as that line (no y at all);
    with Q0 (G64 P without Q is Q = P, as LinuxCNC's) every corner is followed, blended."""
    assert np.abs(w.points[:, 1]).max() < 1e-9, "G64 Q: the merged moves are one straight line"
    assert np.abs(c.points[:, 1]).max() > 0.01, "without Q the zigzag is followed"
    # the merged line carries the last move's line, as LinuxCNC's
    assert set(w.lines[w.lines > 2]) == {w.line_of("X40 Y0")}, set(w.lines)


def gap_within(tolerance: float):
    """G64 P: the blend comes within P of the corner (LinuxCNC's tolerance: the corner
    to the blend's middle), servo samples on it a little farther (0.01 mm at most
    here); G64 without P blends as far as the moves allow, much farther."""
    def effect(w: Run, c: Run) -> None:
        gap = w.gap(CORNER)
        assert tolerance / 2 < gap <= tolerance + 0.01, f"G64 P{tolerance}: {gap} mm"
        assert c.gap(CORNER) > 2 * tolerance, f"G64 without P: {c.gap(CORNER)} mm from the corner"
    return effect


def pin_takes(pin: str, value, after: Optional[str] = None):
    """With the code ``pin`` takes ``value`` (at the start of the line holding
    ``after`` where given), without it never."""
    def effect(w: Run, c: Run) -> None:
        times = w.switched(pin, value)
        assert times, f"{pin} never took {value!r}: {w.pins}"
        assert not c.switched(pin, value), f"{pin} took {value!r} without the code: {c.pins}"
        if after is not None:
            start = float(w.t[w.lines == w.line_of(after)][0])
            near(times[0], start, 2 * SERVO, f"{pin}: when it switched, against the move's start")
    return effect


def pin_earlier(pin: str, value, by: float):
    """``pin`` takes ``value`` ``by`` s earlier with the code than without."""
    def effect(w: Run, c: Run) -> None:
        tw, tc = w.switched(pin, value), c.switched(pin, value)
        assert tw and tc, (w.pins, c.pins)
        near(tc[0] - tw[0], by, 2 * SERVO, f"{pin} -> {value!r}: how much earlier with the code")
    return effect


def both(*effects):
    def effect(w: Run, c: Run) -> None:
        for e in effects:
            e(w, c)
    return effect


def stop_event(detail: str):
    def effect(w: Run, c: Run) -> None:
        assert ("stop", (detail,)) in w.kinds(), w.kinds()
        assert ("stop", (detail,)) not in c.kinds(), c.kinds()
        stops_at_corner(True)(w, c)
    return effect


def ends_program(w: Run, c: Run) -> None:
    """The lines after it are not run: the move after it is not made."""
    ends_at(0.0, 50.0)(w, c)
    assert w.kinds()[-1] == ("stop", ("end",))


# the part sensor of hal/sim.hal (conveyor.first): motion.digital-in-00 rises at 1 s
PART_AT = 1.0
THEN_OUT1 = "M64 P1\nG4 P0.05\n"  # marks when the program went on, on motion.digital-out-01


def went_on(run: Run) -> float:
    """When the program went on after its wait (or its first move): out-01 rose."""
    return run.switched("motion.digital-out-01", True)[0]


def wait_start(run: Run) -> float:
    return next(t for t, (kind, _) in zip(run.event_times, run.kinds()) if kind == "wait")


def first_move_end(run: Run) -> float:
    return float(run.t[run.lines == 1][-1])


def goes_on_at(with_at: Callable[[Run], float], control_at: Callable[[Run], float]):
    def effect(w: Run, c: Run) -> None:
        near(went_on(w), with_at(w), 2 * SERVO, "with the code, when the program went on")
        near(went_on(c), control_at(c), 2 * SERVO, "without it, when the program went on")
    return effect
# the program's way after a wait, by #5399
BRANCH = "o1 if [#5399 {test}]\nG1 X20 F3000\no1 else\nG1 X-20 F3000\no1 endif\n"
OFFSETS = "".join(f"G10 L2 P{k} X{5 * k}\n" for k in range(1, 10))  # G54 X5 .. G59.3 X45
SYSTEMS = ["G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3"]
G28_AT = "#5161=-50 #5162=0 #5163=-900 #5164=0\n"  # G28's stored position, machine mm
G30_AT = "#5181=-50 #5182=0 #5183=-900 #5184=0\n"
MOVE = "G1 X20 F3000\n"

CASES: Dict[str, Case] = {
    # motion
    "G0": Case("path", "G1 X10 F3000\n", "G0 X60\n", "X60\n",
               both(ends_at(60, 60), feed_or_rapid("X60", 50.0, 50.0, rapid=True))),
    "G1": Case("path", "", "G1 X60 F3000\n", "X60 F3000\n",
               both(ends_at(60, 60), feed_or_rapid("X60", 60.0, 50.0, rapid=False))),
    "G2": Case("path", "", "G2 X50 Y0 R25 F3000\n", "G3 X50 Y0 R25 F3000\n",
               lambda w, c: (near(w.points[:, 1].max(), 25.0, 0.01, "G2's largest y"),
                             near(c.points[:, 1].min(), -25.0, 0.01, "G3's smallest y"))),
    "G3": Case("path", "", "G3 X50 Y0 R25 F3000\n", "G2 X50 Y0 R25 F3000\n",
               lambda w, c: (near(w.points[:, 1].min(), -25.0, 0.01, "G3's smallest y"),
                             near(c.points[:, 1].max(), 25.0, 0.01, "G2's largest y"))),
    "G17": Case("path", "G18\n", "G17\n" + HELIX, HELIX, arc_in("G17")),
    "G18": Case("path", "", "G18\n" + HELIX, HELIX, arc_in("G18")),
    "G19": Case("path", "", "G19\n" + HELIX, HELIX, arc_in("G19")),
    "G90.1": Case("path", "G0 X10\n", "G90.1\n" + FULL_CIRCLE, FULL_CIRCLE, reaches_x(40, 60)),
    "G91.1": Case("path", "G0 X10\nG90.1\n", "G91.1\n" + FULL_CIRCLE, FULL_CIRCLE,
                  reaches_x(60, 40)),
    "G4": Case("events, path", "", "G4 P0.3\n" + MOVE, MOVE, dwells(0.3)),
    "G4 P": Case("events, path", "", "G4 P0.6\n" + MOVE, "G4 P0.3\n" + MOVE,
                 both(lasts_longer(0.3), has_event("dwell", (0.6,)))),
    "G80": Case("parameter", "G1 X10 F3000\n", "G80\n(PRINT, #<_motion_mode>)\n",
                "(PRINT, #<_motion_mode>)\n", printed(800, 10)),
    # modes
    "G20": Case("path", "", "G20\nG1 X2 F100\n", "G1 X2 F100\n", ends_at(50.8, 2.0),
                equivalent=program("", "G1 X50.8 F2540\n")),
    "G21": Case("path", "G20\n", "G21\nG1 X2 F1000\n", "G1 X2 F1000\n", ends_at(2.0, 50.8)),
    "G61": Case("path", "", "G61\n" + SQUARE, SQUARE, stops_at_corner(True)),
    "G61.1": Case("path", "", "G61.1\n" + SQUARE, SQUARE, stops_at_corner(True)),
    "G64": Case("path", "G61\n", "G64\n" + SQUARE, SQUARE, stops_at_corner(False)),
    "G64 P": Case("path", "", "G64 P1\n" + SQUARE, "G64\n" + SQUARE, gap_within(1.0)),
    "G64 Q": Case("path", "", "G64 P0.5 Q0.5\nG1 X10 Y0.1 F6000\nX20 Y0\nX30 Y0.1\nX40 Y0\n",
                  "G64 P0.5 Q0\nG1 X10 Y0.1 F6000\nX20 Y0\nX30 Y0.1\nX40 Y0\n", straight_merge),
    "G90": Case("path", "G91\n", "G90\nG1 X10 F3000\nX20\n", "G1 X10 F3000\nX20\n",
                ends_at(20, 30)),
    "G91": Case("path", "", "G91\nG1 X10 F3000\nX10\n", "G1 X10 F3000\nX10\n", ends_at(20, 10),
                equivalent=program("", "G1 X10 F3000\nX20\n")),
    "G93": Case("path", "", "G93\nG1 X10 F600\n", "G1 X10 F600\n", inverse_time(True),
                equivalent=program("", "G1 X10 F6000\n")),
    "G94": Case("path", "G93\n", "G94\nG1 X10 F600\n", "G1 X10 F600\n", inverse_time(False),
                equivalent=program("", "G1 X10 F600\n")),
    # coordinates
    "G10": Case("path", "", "G10 L2 P1 R90\n" + MOVE, MOVE,
                both(ends_at(0, 20), ends_at(20, 0, axis=1))),
    "G10 L2": Case("path", "", "G10 L2 P1 X10\n" + MOVE, MOVE, ends_at(30, 20)),
    "G10 L20": Case("path", "", "G10 L20 P1 X10\n" + MOVE, MOVE, ends_at(10, 20)),
    "G10 P": Case("path", "", "G10 L2 P1 X10\n" + MOVE, "G10 L2 P2 X10\n" + MOVE, ends_at(30, 20)),
    "G28": Case("path", G28_AT, MOVE + "G28\n", MOVE, ends_at(-50, 20)),
    "G28.1": Case("path", G28_AT, "G0 X50\nG28.1\nG0 X0\nG28\n", "G0 X50\nG0 X0\nG28\n",
                  ends_at(50, -50)),
    "G30": Case("path", G30_AT, MOVE + "G30\n", MOVE, ends_at(-50, 20)),
    "G30.1": Case("path", G30_AT, "G0 X50\nG30.1\nG0 X0\nG30\n", "G0 X50\nG0 X0\nG30\n",
                  ends_at(50, -50)),
    "G53": Case("path", "G10 L2 P1 X10\n", "G53 " + MOVE, MOVE, ends_at(20, 30)),
    **{code: Case("path", OFFSETS + ("G55\n" if code == "G54" else ""), f"{code} " + MOVE, MOVE,
                  ends_at(20 + 5 * (k + 1), 30 if code == "G54" else 25))
       for k, code in enumerate(SYSTEMS)},
    "G92": Case("path", "", "G92 X10\n" + MOVE, MOVE, ends_at(10, 20)),
    # G52: the offsets themselves (G92's, #5211), the program's X20 is machine X30
    "G52": Case("path, parameter", "", "G52 X10\n(PRINT, #5211)\n" + MOVE,
                "(PRINT, #5211)\n" + MOVE, both(ends_at(30, 20), printed(10, 0))),
    # G92.1 clears the offset and its parameters (#5211 0), G92.2 the offset only
    "G92.1": Case("path, parameter", "G92 X10\n", "G92.1\n(PRINT, #5211)\n" + MOVE,
                  "(PRINT, #5211)\n" + MOVE, both(ends_at(20, 10), printed(0, -10))),
    "G92.2": Case("path, parameter", "G92 X10\n", "G92.2\n(PRINT, #5211)\n" + MOVE,
                  "(PRINT, #5211)\n" + MOVE, both(ends_at(20, 10), printed(-10, -10))),
    "G92.3": Case("path", "G92 X10\nG92.2\n", "G92.3\n" + MOVE, MOVE, ends_at(10, 20)),
    # M codes: stops and ends
    "M0": Case("events, path", "", "G1 X50 F6000\nM0\nY50\n", SQUARE, stop_event("stop")),
    "M1": Case("events, path", "", "G1 X50 F6000\nM1\nY50\n", SQUARE, stop_event("optional")),
    "M60": Case("events, path", "", "G1 X50 F6000\nM60\nY50\n", SQUARE, stop_event("stop")),
    "M2": Case("path", "", "M2\nG1 X50 F3000\n", "G1 X50 F3000\n", ends_program),
    "M30": Case("path", "", "M30\nG1 X50 F3000\n", "G1 X50 F3000\n", ends_program),
    "M99": Case("path", "", "M99\nG1 X50 F3000\n", "G1 X50 F3000\n", ends_program),
    # Fanuc-style subprograms: O<n> ... M99, called by M98 P<n>, L times
    "M98": Case("path", "", "M98 P7\nM2\nO7\n" + MOVE + "M99\n", "M2\nO7\n" + MOVE + "M99\n",
                ends_at(20, 0)),
    "M98 P": Case("path", "", "M98 P7\nM2\nO7\n" + MOVE + "M99\nO8\nG1 X-20 F3000\nM99\n",
                  "M98 P8\nM2\nO7\n" + MOVE + "M99\nO8\nG1 X-20 F3000\nM99\n",
                  ends_at(20, -20)),
    "M98 L": Case("path", "", "G91\nM98 P7 L3\nG90\nM2\nO7\nG1 X10 F3000\nM99\n",
                  "G91\nM98 P7 L1\nG90\nM2\nO7\nG1 X10 F3000\nM99\n", ends_at(30, 10)),
    # the end effector: the spindle's pins
    "M3": Case("pins", "", "S1000 M3\nG4 P0.1\n", "S1000\nG4 P0.1\n",
               both(pin_takes("spindle.0.on", True), pin_takes("spindle.0.forward", True),
                    pin_takes("spindle.0.speed-out", 1000.0))),
    "M4": Case("pins", "", "S1000 M4\nG4 P0.1\n", "S1000\nG4 P0.1\n",
               both(pin_takes("spindle.0.on", True), pin_takes("spindle.0.reverse", True),
                    pin_takes("spindle.0.speed-out", -1000.0))),
    "M5": Case("pins", "S1000 M3\nG4 P0.1\n", "M5\nG4 P0.3\n", "G4 P0.3\n",
               pin_earlier("spindle.0.on", False, 0.3)),
    "S": Case("pins", "M3 S1000\nG4 P0.1\n", "S2000\nG4 P0.1\n", "G4 P0.1\n",
              pin_takes("spindle.0.speed-out", 2000.0)),
    # coolant: LinuxCNC's io
    "M7": Case("pins", "", "M7\nG4 P0.1\n", "G4 P0.1\n",
               pin_takes("iocontrol.0.coolant-mist", True)),
    "M8": Case("pins", "", "M8\nG4 P0.1\n", "G4 P0.1\n",
               pin_takes("iocontrol.0.coolant-flood", True)),
    "M9": Case("pins", "M7\nM8\nG4 P0.1\n", "M9\nG4 P0.3\n", "G4 P0.3\n",
               both(pin_earlier("iocontrol.0.coolant-mist", False, 0.3),
                    pin_earlier("iocontrol.0.coolant-flood", False, 0.3))),
    # motion's digital outputs: with the next move (M62/M63), at once (M64/M65)
    "M62": Case("pins", "", "M62 P1\n" + MOVE, MOVE,
                pin_takes("motion.digital-out-01", True, after="G1 X20")),
    "M63": Case("pins", "M64 P1\nG4 P0.1\n", "M63 P1\n" + MOVE, MOVE,
                pin_takes("motion.digital-out-01", False, after="G1 X20")),
    "M64": Case("pins", "", "M64 P1\nG4 P0.1\n", "G4 P0.1\n",
                pin_takes("motion.digital-out-01", True)),
    "M65": Case("pins", "M64 P1\nG4 P0.1\n", "M65 P1\nG4 P0.1\n", "G4 P0.1\n",
                pin_takes("motion.digital-out-01", False)),
    **{f"{code} P": Case("pins", pre, f"{code} P1\n{rest}", f"{code} P2\n{rest}",
                         both(pin_takes("motion.digital-out-01", value),
                              lambda w, c, v=value: pin_takes("motion.digital-out-02", v)(c, w)))
       for code, pre, rest, value in (
           ("M62", "", MOVE, True), ("M63", "M64 P1\nM64 P2\nG4 P0.1\n", MOVE, False),
           ("M64", "", "G4 P0.1\n", True),
           ("M65", "M64 P1\nM64 P2\nG4 P0.1\n", "G4 P0.1\n", False))},
    # waits on inputs: the part sensor on motion.digital-in-00, the analog input 00
    "M66": Case("pins, events", "", "M66 P0 L3 Q5\n" + THEN_OUT1, THEN_OUT1,
                both(goes_on_at(lambda w: PART_AT, first_move_end),
                     has_event("wait", (0, False, 3, 5.0)))),
    # (input 01 is not wired: the wait on it times out)
    "M66 P": Case("pins", "", "M66 P1 L3 Q2\n" + THEN_OUT1, "M66 P0 L3 Q2\n" + THEN_OUT1,
                  goes_on_at(lambda w: wait_start(w) + 2.0, lambda c: PART_AT)),
    "M66 E": Case("path, parameter", "", "M66 E0 L0\n" + BRANCH.format(test="EQ 2.5"),
                  "M66 E1 L0\n" + BRANCH.format(test="EQ 2.5"), ends_at(20, -20)),
    "M66 L": Case("path, parameter", "", "M66 P0 L3 Q5\n" + BRANCH.format(test="EQ 1"),
                  "M66 P0 L0\n" + BRANCH.format(test="EQ 1"),
                  both(ends_at(20, -20), lambda w, c: near(w.duration - c.duration,
                                                           PART_AT - wait_start(w), 2 * SERVO,
                                                           "L3: the wait for the part"))),
    "M66 Q": Case("pins, parameter", "", "M66 P1 L3 Q0.3\n" + BRANCH.format(test="EQ -1"),
                  "M66 P1 L3 Q0.6\n" + BRANCH.format(test="EQ -1"),
                  both(ends_at(20, 20), lambda w, c: near(c.duration - w.duration, 0.3, 2 * SERVO,
                                                           "a 0.3 s longer timeout"))),
    # motion's analog outputs: with the next move (M67), at once (M68)
    "M67": Case("pins", "", "M67 E1 Q3.5\n" + MOVE, MOVE,
                pin_takes("motion.analog-out-01", 3.5, after="G1 X20")),
    "M68": Case("pins", "", "M68 E1 Q3.5\nG4 P0.1\n", "G4 P0.1\n",
                pin_takes("motion.analog-out-01", 3.5)),
    **{f"{code} {word}": Case("pins", "", f"{code} {with_words}\n{rest}",
                              f"{code} {control_words}\n{rest}", effect)
       for code, rest in (("M67", MOVE), ("M68", "G4 P0.1\n"))
       for word, with_words, control_words, effect in (
           ("E", "E1 Q3.5", "E2 Q3.5",
            both(pin_takes("motion.analog-out-01", 3.5),
                 lambda w, c: pin_takes("motion.analog-out-02", 3.5)(c, w))),
           ("Q", "E1 Q3.5", "E1 Q1.5",
            both(pin_takes("motion.analog-out-01", 3.5),
                 lambda w, c: pin_takes("motion.analog-out-01", 1.5)(c, w))))},
}

#: Accepted and no-ops by design: they cancel modes deltakins never enters (canned
#: cycles' return plane, cutter radius and tool length compensation: G73-G89, G41/G42
#: and G43 are refused).  Their canonical calls are LinuxCNC's (rs274 -g) and a run
#: with them is the run without them.
NO_OPS = {"G40": "cancels cutter radius compensation (G41/G42 are refused)",
          "G49": "cancels tool length compensation (G43 is refused)",
          "G98": "sets canned cycles' return to the old Z (canned cycles are refused)",
          "G99": "sets canned cycles' return to the R plane (canned cycles are refused)"}


# -- the tests ----------------------------------------------------------------------

def test_the_table_is_read_as_the_readme_has_it():
    """The parse itself (a broken parse would make every other test here vacuous): each
    supported row gives its codes, the whole table far more than a handful; the forms
    the table uses are understood."""
    rows = table_rows()
    for row in SUPPORTED_ROWS:
        assert len(codes_in(rows[row])) >= 5, f"row {row!r}: {codes_in(rows[row])}"
    entries = supported_entries(rows)
    assert len(entries) >= 50, f"only {len(entries)} supported codes parsed: {entries}"
    assert len(unsupported_entries(rows)) >= 25, unsupported_entries(rows)
    # the forms, on text of the table's own shape
    assert codes_in("G54–G59.3, G92/G92.1") == ["G54", "G55", "G56", "G57", "G58", "G59",
                                                "G59.1", "G59.2", "G59.3", "G92", "G92.1"]
    assert codes_in("M62–M65 P (outputs)") == ["M62", "M63", "M64", "M65",
                                               "M62 P", "M63 P", "M64 P", "M65 P"]
    assert codes_in("G61/G61.1, G64 P Q (P the tolerance), M66 P/E L Q (wait)") == [
        "G61", "G61.1", "G64", "G64 P", "G64 Q", "M66", "M66 P", "M66 E", "M66 L", "M66 Q"]
    assert codes_in("M67/M68 E Q (analog) | notes") == ["M67", "M68", "M67 E", "M68 E",
                                                        "M67 Q", "M68 Q"]
    assert codes_in("G10 L2 / L20 P (with R: XY rotation), M3/M4/M5 + S (x)") == [
        "G10", "G10 L2", "G10 L20", "G10 P", "M3", "M4", "M5", "S"]
    assert codes_in("probing (G38.x), splines (G5.x)") == FAMILIES["G38"] + FAMILIES["G5"]
    assert axis_letters("axes X Y Z A (B, C accepted); A is") == list("XYZABC")
    assert axis_letters("lathe modes, U V W axes") == list("UVW")


def test_every_supported_code_of_the_table_has_an_observation_here():
    """So that a code added to the table without a test of what it does fails here."""
    missing = [e for e in supported_entries() if e not in CASES and e not in NO_OPS]
    assert not missing, f"README lists {missing} as supported: no observation of them here"


def test_every_code_the_interpreter_knows_is_in_the_table(tmp_path):
    """Every G code G0..G99.9 and M code M0..M199 on a line of its own: those the
    interpreter knows (it runs the line, or refuses it for a reason other than an
    unknown or unsupported code) must be the table's supported codes, no more and no
    fewer: the table cannot drift from the code."""
    # (G5.3 alone gets LinuxCNC's own refusal: deltakins refuses the G5.2 it needs)
    unknown = ("Unknown g code used", "Unknown m code used", "is not supported",
               "Cannot use G5.3 without G5.2 first")
    path = tmp_path / "probe.ngc"
    known = []
    codes = ([f"G{n}" for n in range(100)] + [f"G{n}.{d}" for n in range(100) for d in range(1, 10)]
             + [f"M{n}" for n in range(200)])
    for code in codes:
        path.write_text(f"{START}{code}\nM2\n")
        try:
            list(interpret(path, axes="xyza"))
        except GCodeError as exc:
            if any(u in str(exc) for u in unknown):
                continue
        known.append(code)
    table = {e for e in supported_entries() if " " not in e}
    assert len(known) >= 50  # the probe itself works
    assert not [c for c in known if c not in table], (
        f"the interpreter accepts {[c for c in known if c not in table]}, which README's "
        "G-code table does not list")
    assert not [c for c in table if c.startswith(("G", "M")) and c not in known], (
        f"README lists {[c for c in table if c.startswith(('G', 'M')) and c not in known]} "
        "as supported: the interpreter does not know them")


SUPPORTED = sorted(set(_parsed(supported_entries)) | set(CASES) | set(NO_OPS))


@pytest.mark.parametrize("entry", [e for e in SUPPORTED if e not in NO_OPS])
def test_a_supported_code_changes_what_a_user_sees(bench, entry):
    """The run with the code against the run without it: something a user sees differs
    (the path, its timing, an event, a pin, a parameter), and it is the code's effect."""
    if entry not in CASES:
        pytest.fail(f"README lists {entry} as supported, and nothing here shows what it does")
    case = CASES[entry]
    with_ = bench.run(program(case.prelude, case.with_))
    control = bench.run(program(case.prelude, case.control))
    seen = differences(with_, control)
    assert seen, (f"{entry} changes nothing a user sees ({case.what} should change): the run "
                  f"with it\n{with_.text}\nand without it\n{control.text}\nhave the same path, "
                  "events, pins and parameters")
    case.effect(with_, control)
    if case.equivalent is not None:
        same = bench.run(case.equivalent)
        assert with_.points.shape == same.points.shape and np.allclose(
            with_.points, same.points, rtol=0, atol=1e-6), (
            f"{entry}: the path is not that of\n{same.text}")


@pytest.mark.parametrize("code", sorted(NO_OPS))
def test_an_accepted_no_op_is_linuxcncs_and_changes_nothing(bench, code, tmp_path):
    """G40, G49, G98, G99: listed as accepted; the canonical calls are rs274's own for
    the same program, and the run is the run without the code."""
    assert code in _parsed(supported_entries), f"README's table does not list {code} as accepted"
    body = "G4 P0.1{}\n" + MOVE  # on the dwell's line: the lines are the same
    with_, control = program("", body.format(f" {code}")), program("", body.format(""))
    changed = differences(bench.run(with_), bench.run(control))
    assert changed == [], f"{code} ({NO_OPS[code]}) changed the {changed}"
    if not linuxcnc.present("rs274"):
        return  # (only the comparison with LinuxCNC needs it)
    path = tmp_path / "p.ngc"
    path.write_text(with_)
    same_as_rs274(path)


def same_as_rs274(path: Path) -> None:
    """The program's canonical calls here (in inch machine units, rs274's) are those
    LinuxCNC's rs274 -g prints, line for line."""
    reference = run_rs274(path)
    assert reference.error is None, reference.stderr
    assert reference.stdout.strip(), f"rs274 printed nothing: {reference.stderr!r}"
    ours = list(rs274_lines(interpret(path, machine_units="in")))
    theirs = reference.stdout.splitlines()
    assert ours == theirs, "not rs274's calls:\n" + "\n".join(
        difflib.unified_diff(theirs, ours, "rs274 -g", "deltakins", lineterm=""))


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("entry", sorted(CASES))
def test_the_programs_here_mean_what_they_mean_to_linuxcnc(tmp_path, entry):
    """Each program with a code, interpreted here and by LinuxCNC's rs274 -g (inch
    machine units, as rs274's): the same canonical calls, so that the effects above are
    those of LinuxCNC's reading of the code."""
    case = CASES[entry]
    path = tmp_path / "p.ngc"
    path.write_text(program(case.prelude, case.with_))
    same_as_rs274(path)


# -- what is not supported is refused, at its line, by name ---------------------------

#: a line for each, with the words LinuxCNC would want (the refusal must come first)
UNSUPPORTED_LINES = {"T": "T1", "M61": "M61 Q1", "G43": "G43 H1", "G41": "G41 D1",
                     "G42": "G42 D1", "G33": "G33 Z-950 K1", "G38.2": "G38.2 Z-950 F100",
                     "G81": "G81 X10 Y0 Z-950 R-900 F100", "G96": "G96 S100 D1000",
                     "G5": "G5 X10 Y10 I1 J1 P1 Q1 F100", "M50": "M50 P0"}


def unsupported_line(entry: str) -> str:
    if len(entry) == 1 and entry != "T":
        return f"G1 {entry}10 F3000"  # an axis word
    return UNSUPPORTED_LINES.get(entry, entry)


def names(message: str, entry: str) -> bool:
    return re.search(rf"(?<![\w.]){re.escape(entry)}(?![\w.])", message, re.I) is not None


UNSUPPORTED = _parsed(unsupported_entries)


@pytest.mark.parametrize("entry", UNSUPPORTED)
def test_an_unsupported_code_is_refused_at_its_line_by_name(tmp_path, capsys, entry):
    """By the interpreter (GCodeError, FILE:LINE: at its line, the code named, as the
    README promises: "each is refused with a clear error naming it") and by
    ``deltakins check`` (exit 2, the same message)."""
    path = tmp_path / "p.ngc"
    path.write_text(f"{START}G4 P0.1\n{unsupported_line(entry)}\nM2\n")
    with pytest.raises(GCodeError) as refused:
        list(interpret(path, **_machine().interp))
    message = str(refused.value)
    assert message.startswith(f"{path}:3: "), message
    assert names(message, entry), f"{entry} is refused without being named: {message!r}"
    assert main(["check", str(path), "--config", str(SIM)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{path}:3: ") and message in err, err


def test_deltakins_check_refuses_them_as_a_user_runs_it(tmp_path):
    """The command itself, in a subprocess: exit 2, FILE:LINE, no traceback."""
    for line in ("T1 M6", "G1 U10 F3000"):
        path = tmp_path / "p.ngc"
        path.write_text(f"{START}{line}\nM2\n")
        expect(deltakins("check", path, "--config", SIM), 2, f"{path}:2: ")


AXIS_TARGET = {"Z": -910.0}  # where a word moves its axis (10 for the others)
MOTION_AXES = _parsed(lambda: axis_letters(table_rows()["motion"]))


def moves_its_axis(bench: Bench, letter: str) -> None:
    target = AXIS_TARGET.get(letter, 10.0)
    run = bench.run(program("", f"G1 {letter}{target:g} F3000\n"))
    assert differences(run, bench.run(program("", "G1 F3000\n"))), f"{letter} changes nothing"
    axis = AXES.index(letter)
    near(run.end[axis], target, 1e-6, f"where {letter}{target:g} ends")
    if axis >= 3:  # an extra axis: its joint is the axis
        near(run.joints[-1, axis], target, 1e-6, f"joint {axis} after {letter}{target:g}")


@pytest.mark.parametrize("letter", MOTION_AXES)
def test_an_axis_word_moves_or_is_refused_never_dropped(bench, letter):
    """An axis word of the table's motion row, on sim.ini (COORDINATES XYZA): a letter
    of the machine's axes moves it; another is refused at its line, by name."""
    if letter.lower() in bench.machine.interp["axes"]:
        moves_its_axis(bench, letter)
        return
    path = bench.write(program("", f"G1 {letter}10 F3000\n"))
    with pytest.raises(GCodeError) as refused:
        list(interpret(path, **bench.machine.interp))
    message = str(refused.value)
    assert message.startswith(f"{path}:2: ") and names(message, letter), message


def test_every_axis_of_the_table_moves_on_a_machine_that_has_it(tmp_path):
    """A machine with every axis the motion row names: each word moves its axis, to
    its joint (joint n = axis n, as LinuxCNC's rotarydeltakins)."""
    assert MOTION_AXES, "no axis letters in the motion row"
    bench = all_axes_bench(tmp_path, "".join(MOTION_AXES))
    for letter in MOTION_AXES:
        moves_its_axis(bench, letter)


# -- random programs of supported codes ----------------------------------------------

#: a line for each supported code, its numbers drawn: x y z (mm), r i j (arc), p q (dwell,
#: tolerance, timeout), f (feed), s (speed), k (an index: system, output, input), l (L)
LINES = {
    "G0": "G0 X{x} Y{y} Z{z}", "G1": "G1 X{x} Y{y} F{f}", "G2": "G2 X{x} Y{y} R{r} F{f}",
    "G3": "G3 X{x} Y{y} I{i} J{j} F{f}", "G4": "G4 P{p}", "G10": "G10 L{g10} P{k} X{x} R{r}",
    "G28": "G28", "G30": "G30 Z{z}", "G53": "G53 G0 X{x}", "G64": "G64 P{p} Q{q}",
    "G52": "G52 X{x} Y{y}", "G92": "G92 X{x} Y{y}", "M3": "M3 S{s}", "S": "S{s}", "M62": "M62 P{k}", "M63": "M63 P{k}",
    "M64": "M64 P{k}", "M65": "M65 P{k}", "M66": "M66 P{k} L{l} Q{q}", "M67": "M67 E{k} Q{q}",
    "M68": "M68 E{k} Q{q}", "M98": "M98 P{k} L0",
}
FIELDS = "xyzrijpqfs"
number = st.one_of(st.integers(-1200, 1200), st.floats(-1200, 1200, allow_nan=False).map(
    lambda v: round(v, 4)))
DRAWN = sorted({e for e in (_parsed(supported_entries) or CASES) if " " not in e})


def line_of(code: str, values: List[float], index: int) -> str:
    words = dict(zip(FIELDS, (f"{v:.4f}".rstrip("0").rstrip(".") for v in values)))
    return LINES.get(code, code).format(k=index % 6, l=index % 6, g10=(2, 20, 1)[index % 3],
                                        **words)


ORDINARY = [10, 10, -900, 10, 5, 5, 0.5, 0.5, 3000, 1000]  # x y z r i j p q f s


def test_each_line_of_the_random_programs_is_one_the_interpreter_takes(tmp_path):
    """So that the random programs exercise every supported code (a code whose line
    were always refused would be tested for its refusal only)."""
    path = tmp_path / "p.ngc"
    for code in DRAWN:
        path.write_text(f"{START}{line_of(code, ORDINARY, 0)}\nM2\n")
        list(interpret(path, **_machine().interp))  # raises for a line it refuses


@settings(max_examples=50, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.sampled_from(DRAWN), st.lists(number, min_size=10, max_size=10),
                          st.integers(0, 11)), min_size=1, max_size=12))
def test_a_program_of_supported_codes_runs_or_is_refused_at_a_line(tmp_path, lines):
    """Interpreted and segmented (the planner's first stage) and checked (violations
    at their lines, or none), or a GCodeError at one of the program's lines: never
    another exception, never a line number outside the program."""
    text = START + "".join(line_of(code, values, k) + "\n" for code, values, k in lines) + "M2\n"
    path = tmp_path / "p.ngc"
    path.write_text(text)
    machine = _machine()
    try:
        for item in segments(interpret(path, **machine.interp), start=machine.home):
            assert np.isfinite(getattr(item, "end", np.zeros(4))).all(), item
        verified = verify(machine, path)  # and checked: violations, or none
        event("checked ok" if verified.ok else "accepted, refused by the check")
        for v in verified.violations:
            assert str(v).startswith(f"{path}:"), str(v)
    except GCodeError as exc:
        m = re.match(rf"{re.escape(str(path))}:(\d+): \S", str(exc))
        assert m and 1 <= int(m.group(1)) <= text.count("\n"), str(exc)
        event("refused")

