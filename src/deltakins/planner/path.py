"""From canonical commands to motion segments in machine coordinates.

The interpreter's commands are in program coordinates and program units, with the
offsets as separate commands (LinuxCNC's canonical interface).  This applies what
LinuxCNC's canon layer applies (machine = R(p + g92) + g5x, R the XY rotation of the
coordinate system; inches to mm) and turns every move into a geometric segment that the
planner can sample by arc length:

* :class:`Line` (G0 / G1): ``start``, ``end`` as points ``(x, y, z, a, ...)``: x y z in mm,
  then the machine's extra axes as far as its width W (4 to 9: a b c in degrees, u v w
  in mm, in that order, joint n = coordinate n as rotarydeltakins passes them through);
* :class:`Arc` (G2 / G3, helices): centre, unit normal (the right-handed rotation axis:
  +z for G3 in G17), signed sweep, radii at both ends (LinuxCNC draws a spiral when
  they differ within the tolerance), axial travel;

and the non-motion items in order: :class:`Dwell`, :class:`Output` (M62-M65),
:class:`Analog` (M67, M68), :class:`Spindle` (M3/M4/M5, S), :class:`Coolant` (M7, M8,
M9), :class:`Wait` (M66), :class:`Stop` (M0, M1, M60, program end), :class:`Barrier`
(an offset change: LinuxCNC's task lets motion end first), :class:`PathMode`
(G61 / G61.1 / G64 P Q).  Every item carries the file and line of its command.

Under G64 with a Q tolerance this is also LinuxCNC's *naive CAM detector* (its canon
layer, emccanon.cc, does it there too; LinuxCNC 2.9's G64 documentation): consecutive
straight feed moves (G1, not G0) at one feed rate whose intermediate points all lie
within Q of the straight line from the first move's start to the last move's end go out
as that one line (at most 101 points a line, as LinuxCNC; a move of an extra axis is
never merged; the line carries the last move's source line, as LinuxCNC's).  An arc in the XY
plane (G17) that strays less than Q from its chord becomes two lines, start to its
middle and middle to end, which the detector then takes like any other.  Anything else
(a rapid, another arc, a feed change, a mode change, any command LinuxCNC's canon sends
on to the task) ends the line first.
"""
from __future__ import annotations

import math
from dataclasses import field
from functools import cached_property
from typing import Iterable, Iterator, List, Optional, Tuple, Union

import numpy as np

from ..gcode.canon import Canon
from ..records import record

MM_PER_INCH = 25.4
AXES = "xyzabcuvw"  # a point's coordinates in order, as far as its width W goes
WIDTH = 4           # W when nothing says otherwise: x y z a
_LINEAR = np.array([True, True, True, False, False, False, True, True, True])  # mm (inch)


@record(frozen=True)
class Source:
    """Where an item comes from: the file and line of the program."""
    file: str
    line: int


@record(frozen=True)
class Line:
    """A straight move in machine coordinates (G0, G1)."""
    start: np.ndarray       # (W,) x y z mm, then the extra axes (see the module doc)
    end: np.ndarray         # (W,)
    rapid: bool             # G0: at the traverse limit, not the programmed feed
    feed: float             # mm/s (0 for a rapid)
    source: Source

    @cached_property
    def length(self) -> float:
        """Path length as LinuxCNC measures it for the feed: the xyz distance; without
        one the UVW distance (mm); without either the ABC travel (deg)."""
        return move_length(self.end - self.start)

    def at(self, s) -> np.ndarray:
        """Points (..., W) at arc lengths s (0 .. length)."""
        s = np.asarray(s, dtype=float)
        frac = s / self.length if self.length > 0 else np.zeros_like(s)
        return self.start + frac[..., None] * (self.end - self.start)


@record(frozen=True)
class Arc:
    """A circular or helical move in machine coordinates (G2, G3)."""
    start: np.ndarray       # (W,)
    end: np.ndarray         # (W,)
    center: np.ndarray      # (3,) on the plane through the start point
    normal: np.ndarray      # (3,) unit: the sweep is right-handed about it
    sweep: float            # rad, > 0 (right-handed about normal); turns included
    r0: float               # radius at the start, mm
    r1: float               # radius at the end (differs within the tolerance)
    axial: float            # travel along the normal, mm (helix)
    feed: float             # mm/s
    source: Source

    @property
    def rapid(self) -> bool:
        return False  # arcs are feed moves

    @cached_property
    def length(self) -> float:
        """Helix length with the mean radius (exact for a circle or a helix)."""
        r = 0.5 * (self.r0 + self.r1)
        return math.hypot(r * self.sweep, self.axial)

    def _frame(self):
        u = self.start[:3] - self.center
        u = u - np.dot(u, self.normal) * self.normal
        u = u / np.linalg.norm(u)
        v = np.cross(self.normal, u)
        return u, v

    def at(self, s) -> np.ndarray:
        """Points (..., W) at arc lengths s (0 .. length): the extra axes move in
        proportion."""
        s = np.asarray(s, dtype=float)
        frac = s / self.length
        u, v = self._frame()
        angle = frac * self.sweep
        radius = self.r0 + frac * (self.r1 - self.r0)
        xyz = (self.center + (radius * np.cos(angle))[..., None] * u
               + (radius * np.sin(angle))[..., None] * v
               + (frac * self.axial)[..., None] * self.normal)
        extra = self.start[3:] + frac[..., None] * (self.end[3:] - self.start[3:])
        return np.concatenate([xyz, extra], axis=-1)


def bits(values) -> tuple:
    """An array's numbers exactly, as a key: equal keys, equal numbers."""
    a = np.asarray(values)
    return a.dtype.str, a.shape, a.tobytes()


def path_key(move: Union[Line, Arc]) -> tuple:
    """A move's path exactly (its numbers' bits), without its feed or source: what a
    check of the path depends on.  Made once a move (kept with it, as its length is:
    a move's numbers do not change)."""
    found = move.__dict__.get("_path_key")
    if found is not None:
        return found
    if isinstance(move, Line):
        key = ("line", bits(move.start), bits(move.end))
    else:
        key = ("arc", bits(move.start), bits(move.end), bits(move.center), bits(move.normal),
               move.sweep, move.r0, move.r1, move.axial)
    move.__dict__["_path_key"] = key
    return key


def remember(cache: dict, key, value, limit: int) -> None:
    """Keep ``key -> value`` in a cache of at most ``limit`` entries, the oldest going
    first (what a program repeats comes back soon; memory stays bounded)."""
    if len(cache) >= limit:
        cache.pop(next(iter(cache)))
    cache[key] = value


def with_source(move, source: "Source"):
    """A copy of a move (a Line, an Arc, a blend) at another source line: the same
    numbers (the same arrays: no one changes a move's), what it has computed of
    itself (its length, its path key) kept."""
    copy = object.__new__(type(move))
    copy.__dict__.update(move.__dict__)
    copy.__dict__["source"] = source
    return copy


@record(frozen=True)
class Dwell:
    """A dwell (G4)."""
    seconds: float
    source: Source


@record(frozen=True)
class Output:
    """A digital output switched (M62-M65)."""
    synchronized: bool      # M62/M63: switches at the start of the next move
    index: int
    on: bool
    source: Source


@record(frozen=True)
class Analog:
    """An analog output set (M67, M68)."""
    synchronized: bool      # M67: set at the start of the next move; M68 at once
    index: int
    value: float
    source: Source


@record(frozen=True)
class Spindle:
    """The spindle turned or its speed set (M3, M4, M5, S)."""
    direction: int          # 1 clockwise (M3), -1 counterclockwise (M4), 0 stopped (M5)
    speed: float            # rpm, as the last S word set it
    change: str             # "turn" (M3/M4/M5) or "speed" (an S word: the spindle as it is)
    source: Source


@record(frozen=True)
class Coolant:
    """Coolant switched (M7, M8, M9)."""
    which: str              # "mist" (M7) or "flood" (M8); M9 turns both off
    on: bool
    source: Source


@record(frozen=True)
class Barrier:
    """A command LinuxCNC's task carries out only once motion has ended (an offset or
    coordinate-system change): the moves before it and after it are not blended
    together."""
    reason: str             # the canonical command's name
    source: Source


@record(frozen=True)
class Wait:
    """A wait on an input (M66)."""
    index: int
    analog: bool
    mode: int               # L: 0 immediate, 1 rise, 2 fall, 3 high, 4 low
    timeout: float          # s
    source: Source


@record(frozen=True)
class Stop:
    """A program stop or end (M0, M1, M60, M2, M30)."""
    kind: str               # "stop" (M0, M60), "optional" (M1), "end" (M2, M30)
    source: Source


@record(frozen=True)
class PathMode:
    """The path control mode set (G61, G61.1, G64)."""
    mode: str               # "exact_path" (G61), "exact_stop" (G61.1), "blend" (G64)
    tolerance: float        # mm, G64 P (0: as fast as possible, LinuxCNC's G64)
    source: Source
    naivecam: float = 0.0   # mm, G64 Q: the naive CAM detector's tolerance (0: off)


Item = Union[Line, Arc, Dwell, Output, Analog, Spindle, Coolant, Wait, Stop, Barrier, PathMode]


@record
class _State:
    """The segmenter's state between commands: units, offsets, feed, position, mode."""
    per_unit: float = 1.0   # machine units per program unit (G20/G21 on the machine's)
    g5x: np.ndarray = field(default_factory=lambda: np.zeros(WIDTH))
    g92: np.ndarray = field(default_factory=lambda: np.zeros(WIDTH))
    rotation: float = 0.0   # deg
    feed: float = 0.0       # mm/s
    position: Optional[np.ndarray] = None  # machine, (W,)
    mode: str = "blend"     # the path mode (LinuxCNC starts in G64)
    tolerance: float = 0.0  # mm, G64 P
    naivecam: float = 0.0   # mm, G64 Q
    spindle: int = 0        # 1, -1 or 0 (stopped)
    speed: float = 0.0      # rpm, the last S


# first / second / third axis of the arc planes, as ARC_FEED orders them
_PLANE_AXES = {"XY": (0, 1, 2), "XZ": (2, 0, 1), "YZ": (1, 2, 0)}


class _NaiveCam:
    """LinuxCNC's naive CAM detector (see the module doc): the straight feeds queued so
    far, from ``start`` through ``points``, that may still go out as one line."""

    MAX_POINTS = 100  # LinuxCNC's: a run of more is not extended

    def __init__(self):
        self.start: Optional[np.ndarray] = None
        self.points: list = []      # (point (W,), Source)
        self.feed = 0.0

    def linkable(self, point: np.ndarray, tolerance: float) -> bool:
        """The run extended to ``point`` still holds every queued point within
        ``tolerance`` of one line (and moves no extra axis, and does not come back to
        where it started)."""
        if len(self.points) > self.MAX_POINTS or np.any(point[3:] != self.points[-1][0][3:]):
            return False
        with np.errstate(all="ignore"):  # points 1e300 mm apart: not finite, not merged
            chord = point[:3] - self.start[:3]
            length2 = float(chord @ chord)
            if not (length2 > 0.0 and math.isfinite(length2)):
                return False
            queued = np.array([p[:3] for p, _ in self.points]) - self.start[:3]
            # (np.clip's and np.linalg.norm's answers, without their wrappers)
            along = np.minimum(np.maximum(queued @ chord / length2, 0.0), 1.0)
            off = queued - along[:, None] * chord
            gaps = np.sqrt(np.add.reduce(off * off, axis=1))
            return bool(gaps.max() <= tolerance)

    def add(self, start: np.ndarray, point: np.ndarray, feed: float, source: Source,
            tolerance: float) -> List[Line]:
        """Queue a straight feed from ``start`` (where the queue ends) to ``point``: the
        lines that must go out first (none while the run goes on)."""
        out = self.flush() if self.points and not self.linkable(point, tolerance) else []
        if not self.points:
            self.start, self.feed = start.copy(), feed
        self.points.append((point.copy(), source))
        if np.any(point[3:] != self.start[3:]):  # a move of an extra axis goes out alone, at once
            out += self.flush()
        return out

    def flush(self) -> List[Line]:
        if not self.points:
            return []
        end, source = self.points[-1]
        line = Line(self.start, end, False, self.feed, source)
        self.start, self.points = end, []
        return [line]


# canonical commands that neither end a naive-CAM run nor reach the planner (LinuxCNC's
# canon sends nothing on for them); every other command ends a run first
_QUIET = frozenset(("COMMENT", "PRINT", "SELECT_PLANE", "USE_LENGTH_UNITS",
                    "SET_NAIVECAM_TOLERANCE", "SET_FEED_REFERENCE", "SET_FEED_MODE",
                    "SET_SPINDLE_MODE"))
# commands LinuxCNC's task issues only when motion has ended (its preconditions: the
# offsets apply after the moves before them; a message, (MSG, ...) or (DEBUG, ...), is
# shown once the moves before it are done: LinuxCNC 2.9 stops there, a comment does not)
_BARRIERS = frozenset(("SET_G5X_OFFSET", "SET_G92_OFFSET", "SET_XY_ROTATION",
                       "USE_TOOL_LENGTH_OFFSET", "MESSAGE"))


class SegmentReader:
    """Turns canonical commands into :data:`Item` s, one pass, constant memory."""

    def __init__(self, start: Optional[Iterable[float]] = None, width: Optional[int] = None,
                 machine_units: str = "mm"):
        """``start``: the machine point (x y z, then the extra axes) the first move
        starts from (None: where the first move ends).  ``width``: the width W of every
        point (None: the start's, or 4, x y z a); a start of another width is cut or
        padded with zeros to it.  ``machine_units``: "mm" or "in", [TRAJ]LINEAR_UNITS:
        the items' lengths are in them, as LinuxCNC's motion's are."""
        if machine_units not in ("mm", "in"):
            raise ValueError(f"machine_units must be 'mm' or 'in', not {machine_units!r}")
        self.machine_units = machine_units
        start_point = None if start is None else np.asarray(start, dtype=float).ravel()
        if width is None:
            width = WIDTH if start_point is None else max(WIDTH, len(start_point))
        self.width = int(width)
        if not WIDTH <= self.width <= len(AXES):
            raise ValueError(f"points of {self.width} coordinates: {WIDTH} to {len(AXES)} (x y z a ... w)")
        self.state = _State(g5x=np.zeros(self.width), g92=np.zeros(self.width))
        self.plane = "XY"
        self.cam = _NaiveCam()
        self._mode_pending: Optional[Source] = None  # a G64 whose Q has not come yet
        if start_point is not None:
            self.state.position = self._padded(start_point)

    def _padded(self, values: np.ndarray) -> np.ndarray:
        q = np.zeros(self.width)
        n = min(len(values), self.width)
        q[:n] = values[:n]
        return q

    def _point(self, values) -> np.ndarray:
        """A canonical command's positions (x y z a b c [u v w], program units) as a
        point of the width W, lengths in mm (axes the command does not have are 0)."""
        q = self._padded(np.asarray(values, dtype=float))
        q[_LINEAR[:self.width]] *= self.state.per_unit
        return q

    # program point (x y z a ..., program units) -> machine (mm, deg)
    def to_machine(self, p) -> np.ndarray:
        st = self.state
        q = self._point(p) + st.g92
        if st.rotation:
            c, s = math.cos(math.radians(st.rotation)), math.sin(math.radians(st.rotation))
            q[0], q[1] = q[0] * c - q[1] * s, q[0] * s + q[1] * c
        return q + st.g5x

    def _offsets(self, args) -> np.ndarray:
        return self._point(args)

    def read(self, commands: Iterable[Canon]) -> Iterator[Item]:
        for cmd in commands:
            yield from self.convert_all(cmd)
        yield from self.finish()

    def finish(self) -> List[Item]:
        """What is still held at the end of the commands: a path mode, a naive-CAM run."""
        return self._mode_item() + self.cam.flush()

    def convert_all(self, cmd: Canon) -> List[Item]:
        """The items of one command, in order: a naive-CAM run it ends comes first."""
        out: List[Item] = []
        if self._mode_pending is not None and cmd.name != "SET_NAIVECAM_TOLERANCE":
            out += self._mode_item()
        if cmd.name == "STRAIGHT_FEED" and self._merging():
            end = self.to_machine(cmd.args)
            start = self._start(end)
            self.state.position = end
            return out + self.cam.add(start, end, self.state.feed, Source(cmd.file, cmd.line),
                                      self.state.naivecam)
        if cmd.name == "ARC_FEED" and self._merging():
            return out + self._arc_or_lines(cmd.args, Source(cmd.file, cmd.line))
        if cmd.name not in _QUIET and not (cmd.name == "SET_FEED_RATE"
                                            and self._feed_of(cmd) == self.state.feed):
            out += self.cam.flush()
        item = self.convert(cmd)
        return out + ([item] if item is not None else [])

    def _merging(self) -> bool:
        return self.state.mode == "blend" and self.state.naivecam > 0.0

    def _feed_of(self, cmd: Canon) -> float:
        return float(cmd.args[0]) * self.state.per_unit / 60.0

    def _mode_item(self) -> List[Item]:
        if self._mode_pending is None:
            return []
        st, src = self.state, self._mode_pending
        self._mode_pending = None
        return [PathMode(st.mode, st.tolerance, src, st.naivecam)]

    def convert(self, cmd: Canon) -> Optional[Item]:
        """The item of one command on its own (no naive-CAM detection), or None."""
        st, name, a = self.state, cmd.name, cmd.args
        src = Source(cmd.file, cmd.line)
        if name == "USE_LENGTH_UNITS":
            st.per_unit = (1.0 if a[0] == self.machine_units
                           else MM_PER_INCH if a[0] == "in" else 1.0 / MM_PER_INCH)
        elif name in _BARRIERS:
            self._setting(name, a)
            return Barrier(name, src)
        elif name == "SELECT_PLANE":
            self.plane = a[0]
        elif name == "SET_FEED_RATE":
            st.feed = self._feed_of(cmd)
        elif name in ("STRAIGHT_TRAVERSE", "STRAIGHT_FEED"):
            end = self.to_machine(a)
            start = self._start(end)
            st.position = end
            return Line(start, end, name == "STRAIGHT_TRAVERSE",
                        0.0 if name == "STRAIGHT_TRAVERSE" else st.feed, src)
        elif name == "ARC_FEED":
            return self._arc(a, src)[0]
        elif name == "DWELL":
            return Dwell(float(a[0]), src)
        elif name in ("SET_MOTION_OUTPUT_BIT", "CLEAR_MOTION_OUTPUT_BIT"):
            return Output(True, int(a[0]), name.startswith("SET"), src)
        elif name in ("SET_AUX_OUTPUT_BIT", "CLEAR_AUX_OUTPUT_BIT"):
            return Output(False, int(a[0]), name.startswith("SET"), src)
        elif name in ("SET_MOTION_OUTPUT_VALUE", "SET_AUX_OUTPUT_VALUE"):
            return Analog(name == "SET_MOTION_OUTPUT_VALUE", int(a[0]), float(a[1]), src)
        elif name in _SPINDLE:
            return self._spindle(name, a, src)
        elif name in _COOLANT:
            which, on = _COOLANT[name]
            return Coolant(which, on, src)
        elif name == "WAIT":
            return Wait(int(a[0]), bool(a[1]), int(a[2]), float(a[3]), src)
        elif name in ("PROGRAM_STOP", "OPTIONAL_PROGRAM_STOP", "PROGRAM_END"):
            kind = {"PROGRAM_STOP": "stop", "OPTIONAL_PROGRAM_STOP": "optional"}.get(name, "end")
            return Stop(kind, src)
        elif name == "SET_MOTION_CONTROL_MODE":
            return self._path_mode(a, src)
        elif name == "SET_NAIVECAM_TOLERANCE":
            st.naivecam = float(a[0]) * st.per_unit
            self._mode_pending = src if self._mode_pending is None else self._mode_pending
        return None

    def _setting(self, name: str, a) -> None:
        st = self.state
        if name == "SET_G5X_OFFSET":
            st.g5x = self._offsets(a[1:])
        elif name == "SET_G92_OFFSET":
            st.g92 = self._offsets(a)
        elif name == "SET_XY_ROTATION":
            st.rotation = float(a[0])

    def _path_mode(self, a, src: Source) -> Optional[PathMode]:
        """G61 / G61.1 at once; a G64 once its naive-CAM tolerance (the next command,
        SET_NAIVECAM_TOLERANCE, as LinuxCNC's interpreter sends them) is known."""
        st = self.state
        st.mode = {"EXACT_PATH": "exact_path", "EXACT_STOP": "exact_stop"}.get(a[0], "blend")
        st.tolerance = float(a[1]) * st.per_unit if st.mode == "blend" else 0.0
        if st.mode == "blend":
            self._mode_pending = src
            return None
        return PathMode(st.mode, 0.0, src, st.naivecam)

    def _spindle(self, name: str, a, src: Source) -> Spindle:
        st = self.state
        if name == "SET_SPINDLE_SPEED":
            st.speed = float(a[1])
            return Spindle(st.spindle, st.speed, "speed", src)
        st.spindle = _SPINDLE[name]
        return Spindle(st.spindle, st.speed, "turn", src)

    def _arc_or_lines(self, a, src: Source) -> List[Item]:
        """An arc under the naive CAM detector: two lines through its middle when it is in
        the XY plane and strays less than Q from its chord, else the arc (the run before
        it first)."""
        arc, principal = self._arc(a, src)
        st = self.state
        if self.plane == "XY" and arc.r0 * (1.0 - math.cos(principal / 2)) < st.naivecam:
            u, v = arc._frame()
            middle = np.empty(self.width)
            middle[:3] = arc.center + arc.r0 * (math.cos(principal / 2) * u
                                                + math.sin(principal / 2) * v)
            middle[2] = 0.5 * (arc.start[2] + arc.end[2])
            middle[3:] = 0.5 * (arc.start[3:] + arc.end[3:])
            return (self.cam.add(arc.start, middle, arc.feed, src, st.naivecam)
                    + self.cam.add(middle, arc.end, arc.feed, src, st.naivecam))
        return self.cam.flush() + [arc]

    def _start(self, end: np.ndarray) -> np.ndarray:
        if self.state.position is None:  # the first move starts where it ends
            self.state.position = end.copy()
        return self.state.position.copy()

    def _arc(self, a, src: Source) -> Tuple[Arc, float]:
        """ARC_FEED(first_end, second_end, first_axis, second_axis, rotation,
        axis_end_point, a, b, c [, u, v, w]) in the selected plane, to machine
        coordinates; and its sweep without the extra turns (rad)."""
        i1, i2, i3 = _PLANE_AXES[self.plane]
        end_p = np.zeros(self.width)
        centre_p = np.zeros(self.width)
        end_p[i1], end_p[i2], end_p[i3] = a[0], a[1], a[5]
        extra = a[6:6 + self.width - 3]
        end_p[3:3 + len(extra)] = extra
        end = self.to_machine(end_p)
        start = self._start(end)
        # the centre in program coordinates, on the plane through the start point: take
        # the start's third coordinate back from machine to program
        start_p = self._to_program(start)
        centre_p[:] = start_p
        centre_p[i1], centre_p[i2] = a[2], a[3]
        centre = self.to_machine(centre_p)[:3]
        normal_p = np.zeros(3)
        normal_p[i3] = 1.0  # first x second = third axis, in every plane
        normal = self._rotate(normal_p)
        rotation = int(a[4])
        u = start[:3] - centre
        w = end[:3] - centre
        axial = float(np.dot(end[:3] - start[:3], normal))
        u_in = u - np.dot(u, normal) * normal
        w_in = w - np.dot(w, normal) * normal
        angle = math.atan2(float(np.dot(np.cross(u_in, w_in), normal)), float(np.dot(u_in, w_in)))
        turns = abs(rotation)
        if rotation > 0:
            sweep = angle if angle > 1e-12 else angle + 2 * math.pi
        else:
            sweep = -angle if -angle > 1e-12 else -angle + 2 * math.pi
            normal = -normal
            axial = -axial
        principal = sweep
        sweep += 2 * math.pi * (turns - 1)
        self.state.position = end
        return Arc(start, end, centre, normal, sweep, float(np.linalg.norm(u_in)),
                   float(np.linalg.norm(w_in)), axial, self.state.feed, src), principal

    def _rotate(self, v: np.ndarray) -> np.ndarray:
        if not self.state.rotation:
            return v
        c, s = math.cos(math.radians(self.state.rotation)), math.sin(math.radians(self.state.rotation))
        return np.array([v[0] * c - v[1] * s, v[0] * s + v[1] * c, v[2]])

    def _to_program(self, m: np.ndarray) -> np.ndarray:
        st = self.state
        q = m - st.g5x
        if st.rotation:
            c, s = math.cos(math.radians(st.rotation)), math.sin(math.radians(st.rotation))
            q = q.copy()
            q[0], q[1] = q[0] * c + q[1] * s, -q[0] * s + q[1] * c
        q = q - st.g92
        q[_LINEAR[:self.width]] /= st.per_unit
        return q


_SPINDLE = {"START_SPINDLE_CLOCKWISE": 1, "START_SPINDLE_COUNTERCLOCKWISE": -1,
            "STOP_SPINDLE_TURNING": 0, "SET_SPINDLE_SPEED": None}
_COOLANT = {"MIST_ON": ("mist", True), "MIST_OFF": ("mist", False),
            "FLOOD_ON": ("flood", True), "FLOOD_OFF": ("flood", False)}


def segments(commands: Iterable[Canon], start: Optional[Iterable[float]] = None,
             width: Optional[int] = None, machine_units: str = "mm") -> Iterator[Item]:
    """The motion items of a command stream (see the module doc), streaming."""
    return SegmentReader(start, width, machine_units).read(commands)


def move_length(d: np.ndarray) -> float:
    """The length LinuxCNC's feed applies to, of a move by ``d`` (W,): the xyz distance;
    without one the UVW distance; without either the ABC travel."""
    with np.errstate(over="ignore"):  # ends 1e300 mm apart: inf, which the check refuses
        for part in (d[:3], d[6:9], d[3:6]):
            length = norm(part) if len(part) else 0.0
            if length > 0.0:
                return length
    return 0.0


def no_xyz_travel(move) -> bool:
    """Whether a move's (or a blend's) x y z differences all square to 0: what the norm
    of its xyz travel being 0 comes to in floats (its overflow and NaNs included: inf
    and NaN are not 0), without numpy's calls (Python's floats overflow quietly)."""
    (x0, y0, z0), (x1, y1, z1) = move.start[:3].tolist(), move.end[:3].tolist()
    dx, dy, dz = x1 - x0, y1 - y0, z1 - z0
    return dx * dx + dy * dy + dz * dz == 0.0


def norm(v: np.ndarray) -> float:
    """np.linalg.norm of a 1-d float64 array, as it computes it (the square root of
    v.dot(v)), without its wrapper."""
    return math.sqrt(v.dot(v))
