"""From motion items to a timed trajectory sampled at the servo period.

Consecutive moves are planned together as a *chain* where the path lets them be: every
corner LinuxCNC blends under G64 is rounded inside the G64 P tolerance (line-line by a
circular blend, any corner with an arc by a tangent cubic, the extra axes smooth
through both: :mod:`.blend`), tangent junctions join as they are, and the chain is given one
time-optimal speed profile (TOPP-RA) that starts and ends at rest.  A chain ends where
LinuxCNC's motion stops: G61/G61.1, a dwell, a wait (M66), a program stop or end, a
command its task issues only once motion is done (M3/M4/M5, S, M7/M8/M9, M64/M65, M68,
an offset change), a corner that cannot be blended (a reversal).  At most MAX_CHAIN
moves are planned at once: when the window is full its first half is sampled and the
speed reached there is carried into the next plan (which, like every plan, could still
stop at its end), so a program of any length is planned in constant memory without
slowing at the window's edges.

Samples come out in blocks (:class:`Block`): times, tool points, joint angles and the
source line of each sample; events with their times, in the block holding the first
sample at or after each event's time (the servo sample that carries it out), sorted:

* ``"output"`` (index, on, "motion" | "aux"): M62/M63 (motion) and M64/M65 (aux);
* ``"analog"`` (index, value, "motion" | "aux"): M67 (motion) and M68 (aux);
* ``"spindle"`` (on, direction 1 / -1 / 0, speed rpm): M3, M4, M5 (and the program end's);
* ``"spindle-speed"`` (speed,): an S word while the spindle turns;
* ``"coolant"`` ("mist" | "flood", on): M7, M8, M9;
* ``"wait"`` (index, analog, mode, timeout), ``"dwell"`` (seconds,), ``"stop"`` (kind,).

Synchronised outputs (M62/M63, M67) do not end a chain: as LinuxCNC queues one with the
next move, it switches when that move begins, which inside a blended chain is where the
move's own path begins, at the end of the blend into it.  (LinuxCNC 2.9's planner gives
the output to the move and queues the blend arc ahead of it as a segment of its own,
so the output switches as the blend hands over to the move: tp.c, tpAddLine.)  A move
from rest carries it at its start.  With no move after it, such an output never
switches, as in LinuxCNC ("If there is no subsequent motion command, the queued output
changes won't happen").  The other events are timed at the stop their command makes,
TASK_LATENCY after the machine comes to rest.
"""
from __future__ import annotations

import math
from dataclasses import field
from typing import Iterable, Iterator, List, Optional, Tuple, Union

import numpy as np

from ..kinematics import Delta
from .blend import Blend, Cubic, corner
from .plan import STEP_PER_SPACING, joint_paths
from .path import (Analog, Arc, Barrier, Coolant, Dwell, Line, Output, PathMode, Source,
                       Spindle, Stop, Wait, bits, no_xyz_travel, path_key)
from .topp import Constraints, MotionLimits, duration, path_constraints, position_at, topp
from ..records import record

MAX_CHAIN = 64          # moves planned together at most (the look-ahead window)
BLOCK_SAMPLES = 65536   # servo samples in one block at most: long moves and dwells come
#                         out in pieces, so that memory does not grow with their length
TURN = 2.0 * math.pi    # an arc of more turns is planned one turn a piece (bounded grids)
ZERO_LENGTH = 1e-12     # mm (deg): a move no longer than this is no move (LinuxCNC sends
#                         none to its planner): it neither stops nor starts anything
#: s from the machine coming to rest to the moment a non-synchronised command (M3-M5, S,
#: M7-M9, M64/M65, M68) takes effect: LinuxCNC's task issues them once motion is done.
#: Their events are timed this long after the stop, the machine holding its point.
TASK_LATENCY = 0.0


class PlanError(ValueError):
    """A program the planner cannot time: ``source`` is the move or dwell at fault,
    ``kind`` what is wrong ("workspace", "feed", "time", "plan")."""

    def __init__(self, source: Source, message: str, kind: str = "plan"):
        self.source, self.kind, self.message = source, kind, message
        super().__init__(f"{source.file}:{source.line}: {message}")


@record
class Event:
    """Something the program does at a time of the plan (an output, a wait, a stop)."""
    time: float          # s, absolute, on the planner's clock
    kind: str            # see the module doc
    source: Source
    detail: tuple = ()


@record
class Block:
    """Servo samples of one chain (or one dwell): t (k,), points (k, W), joints (k, W)
    (W the machine's width: x y z / joints 0-2, then the extra axes, see .segments),
    lines (k,) the source line of each sample, files the matching files."""

    t: np.ndarray
    points: np.ndarray
    joints: np.ndarray
    lines: np.ndarray
    files: List[str]
    events: List[Event] = field(default_factory=list)
    continued: bool = False   # its samples go on from the previous block's (one plan, split)
    continues: bool = False   # the next block's samples go on from its
    still: bool = False       # a dwell's or an event's: the machine holds a point


Piece = Union[Line, Arc, Blend]


class Chain:
    """Pieces joined end to end, evaluated by global arc length."""

    def __init__(self, pieces: List[Piece]):
        self.pieces = pieces
        self.ends = np.cumsum([p.length for p in pieces])
        self.length = float(self.ends[-1]) if pieces else 0.0
        self.starts = np.concatenate([[0.0], self.ends[:-1]])

    def locate(self, s: np.ndarray) -> np.ndarray:
        idx = np.searchsorted(self.ends, s, side="left")
        # (np.clip's answer, without its wrapper)
        return np.minimum(idx, len(self.pieces) - 1, out=idx) if idx.ndim else \
            np.clip(idx, 0, len(self.pieces) - 1)

    def at(self, s, idx: Optional[np.ndarray] = None) -> np.ndarray:
        """Points at arc lengths s; ``idx``: their pieces (locate(s)), where known."""
        s = np.asarray(s, dtype=float)
        if idx is None:
            idx = self.locate(s)
        out = np.empty(s.shape + (len(self.pieces[0].start),))
        starts = self.starts
        # the pieces present, ascending (np.unique's answer; np.unique imports numpy.ma,
        # 10 ms of a short run's start-up)
        counts = np.bincount(idx.ravel(), minlength=len(self.pieces))
        present = np.flatnonzero(counts).tolist()
        if s.ndim == 1 and (len(present) == 1 or bool((idx[1:] >= idx[:-1]).all())):
            # s ascending (a profile's samples): each piece's points are a stretch of them
            ends = np.cumsum(counts).tolist()
            for k in present:
                lo, hi = ends[k] - int(counts[k]), ends[k]
                out[lo:hi] = self.pieces[k].at(s[lo:hi] - starts[k])
            return out
        for k in present:
            sel = idx == k
            out[sel] = self.pieces[k].at(s[sel] - starts[k])
        return out


class Planner:
    """Plans motion items into servo-period sample blocks."""

    def __init__(self, robot: Delta, limits: MotionLimits, period: float = 0.001,
                 traverse: Optional[float] = None, spacing: float = 2.0,
                 max_time: float = math.inf, width: int = 4,
                 profiles: Optional["Profiles"] = None):
        """``max_time``: the program's motion may last this many seconds at most (dwells
        included): a move or dwell that would end later is a PlanError at its line.
        ``width``: the points' (x y z and the extra axes), before the first move.
        ``profiles``: the chains' profiles planned so far, shared by planners of the
        same machine and limits (a program checked, then run, is planned once)."""
        if not (period > 0 and math.isfinite(period)):
            raise ValueError(f"the servo period must be a positive number of seconds, not {period!r}")
        self.robot, self.limits, self.period = robot, limits, period
        self.max_time = max_time
        self.width = width
        self.traverse = traverse if traverse is not None else limits.linear_velocity
        if not math.isfinite(self.traverse):
            raise ValueError("a traverse speed (G0) is needed: [TRAJ]MAX_LINEAR_VELOCITY")
        self.spacing = spacing
        self.time = 0.0
        self.tolerance: Optional[float] = 0.0  # G64 by default; None for exact stop
        self.carry = 0.0  # (ds/dt)^2 handed from one look-ahead window to the next
        self.position: Optional[np.ndarray] = None
        self.task_latency = TASK_LATENCY
        self._timed_events: List[Event] = []  # events timed, not yet put in a block
        self.profiles = profiles if profiles is not None else Profiles()
        # [TRAJ]PLANNER_TYPE = 1: the moving average that limits the jerk (scurve.py)
        self.smoother = None
        if limits.jerk_limited:
            from .scurve import Smoother, window
            self.smoother = Smoother(window(limits, period))

    # -- chains -----------------------------------------------------------------

    def _speeds(self, chain: Chain, s: np.ndarray) -> np.ndarray:
        idx = chain.locate(s)
        speed = np.array([self.traverse if getattr(p, "rapid", False) or not math.isfinite(p.feed)
                          else p.feed for p in chain.pieces])
        return speed[idx]

    def _plan_chain(self, pieces: List[Piece], commit: Optional[int] = None,
                    marks: Iterable[Tuple[int, Event]] = ()) -> Iterator[Block]:
        """Plan the chain from the carried speed to rest at its end; sample all of it,
        or with ``commit`` only its first pieces, carrying the speed there on to the
        next plan (the look-ahead window moving on).  The samples come in blocks of at
        most BLOCK_SAMPLES.  ``marks``: events due where piece k starts, k within the
        sampled pieces: timed there and put in the block that carries them out."""
        if not pieces:
            return
        if self.smoother is not None:  # [TRAJ]PLANNER_TYPE = 1: jerk-limited (scurve.py)
            from .scurve import plan_chain
            yield from plan_chain(self, pieces, commit, marks)
            return
        chain = Chain(pieces)
        # the profile depends on the pieces' geometry and feeds and on the speed carried
        # in, not on their source lines: a chain the program repeats (a pick-and-place
        # cycle in a loop) is planned once and its profile sampled again where it recurs
        key = (self.carry, tuple(_piece_key(p) for p in pieces))
        profile = self.profiles.get(key)
        if profile is None:
            profile = self._profile(chain, pieces)
            self.profiles.put(key, profile)
        s, x, lengths = profile
        first_row = np.cumsum([0] + lengths[:-1])
        end = len(s)
        if commit is not None and commit < len(pieces):
            end = sum(lengths[:commit])
        s, x = s[:end], x[:end]
        t = self.profiles.time(key, end)  # (the profile's times to ``end``, found before)
        if t is None:
            try:
                t = duration(s, x)
            except ValueError as exc:
                raise PlanError(pieces[0].source, f"the move cannot be timed: {exc}") from None
            self.profiles.put_time(key, end, t)
        self._within_time(chain, pieces, s, t)
        rests = commit is None or commit >= len(pieces)
        start_time, last_sample = self.time, None
        self.carry = float(x[-1])
        # (an event at the plan's very start: at its first sample, the first commanding it)
        first_sample = (math.floor(start_time / self.period + 1e-9) + 1) * self.period
        for k, event in marks:
            row = first_row[k] if k < len(first_row) else len(t) - 1  # (k past the end: at it)
            event.time = max(start_time + float(t[min(row, len(t) - 1)]), first_sample)
            self._timed_events.append(event)
        self._timed_events.sort(key=lambda e: e.time)
        piece_lines = np.array([p.source.line for p in pieces], dtype=np.int64)
        piece_files = np.array([p.source.file for p in pieces], dtype=object)
        for times, pos, first, last in self._grid(s, x, t, rests, start_time):
            owners = chain.locate(pos)
            pts = chain.at(pos, owners)
            th = self.robot.inverse(pts)
            lines = piece_lines[owners]
            files = piece_files[owners].tolist()
            last_sample = float(times[-1])
            yield Block(times, pts, th, lines, files, self._due(last_sample),
                        continued=not first, continues=not last)
        # at rest the machine holds its end point to the servo sample after it; a
        # window handed on mid-motion keeps its exact end time for the next one
        self.time = last_sample if rests and last_sample is not None else start_time + float(t[-1])
        self.position = chain.at(np.array([s[-1]]))[0]

    def _profile(self, chain: Chain, pieces: List[Piece]) -> Tuple[np.ndarray, np.ndarray, List[int]]:
        """(s, x, grid points of each piece): the chain's grid and its time-optimal
        profile x = (ds/dt)^2 from the carried speed to rest."""
        s, cons, lengths, _ = self._constraints(chain, pieces)
        return s, self._timed(chain, pieces, s, cons), lengths

    def _timed(self, chain: Chain, pieces: List[Piece], s: np.ndarray, cons: Constraints
               ) -> np.ndarray:
        """The time-optimal x on the grid s under cons, from the carried speed to rest."""
        try:
            x = topp(s, cons, x_start=self.carry)
        except ValueError as exc:
            k = int(chain.locate(s[:1])[0])
            raise PlanError(pieces[k].source, f"the move cannot be timed: {exc}") from None
        if x[0] < self.carry * (1 - 1e-9) - 1e-9:  # never a jump in speed, not silently
            raise PlanError(pieces[0].source, "the look-ahead window could not keep the speed "
                                              "it carried")
        return x

    def _constraints(self, chain: Chain, pieces: List[Piece]) -> tuple:
        """(s, the constraints at its points, grid points of each piece, (d2 theta/ds2,
        d2 point/ds2) there): the chain's grid and the limits there."""
        # each piece on its own grid, its derivatives from its own geometry: at a
        # junction the grid has the point twice, once with each side's curvature, so
        # that a jump in curvature (a line into a blend) is seen from both sides
        starts = chain.starts
        grids = [np.linspace(0.0, piece.length, self._grid_points(piece)) for piece in pieces]
        # from and to rest the speed ramps within a fraction of a grid step: finer steps
        # there, else the profile (one acceleration a step) ramps over the whole step
        if self.carry == 0.0:
            grids[0] = _refined_at(grids[0], 0, self._ramp(pieces[0]))
        grids[-1] = _refined_at(grids[-1], -1, self._ramp(pieces[-1]))
        paths = joint_paths(self.robot, list(zip(pieces, grids)), self.spacing * STEP_PER_SPACING)
        parts = [(local + offset, path) for local, offset, path in zip(grids, starts, paths)]
        s = np.concatenate([p[0] for p in parts])
        points, joints, dtheta, ddtheta, curvature, dpoint, ddpoint = (
            np.concatenate([p[1][k] for p in parts]) for k in range(7))
        if not np.isfinite(joints).all():
            k = int(np.argmax(~np.isfinite(joints).all(axis=1)))
            src = pieces[int(chain.locate(s[k:k + 1])[0])].source
            bad = points[k]
            raise PlanError(src, f"the path leaves the workspace at ({bad[0]:.3f}, {bad[1]:.3f}, "
                                 f"{bad[2]:.3f}) mm", "workspace")
        rotary = np.linalg.norm(np.diff(points[:, :3], axis=0)).sum() == 0.0
        lim = self.limits if not rotary else MotionLimits(self.limits.joint_velocity,
                                                    self.limits.joint_acceleration)
        cons = path_constraints(dtheta, ddtheta, curvature, lim, math.inf, dpoint, ddpoint)
        # (a feed beyond any machine's, F1e300, is capped before it is squared)
        cons.x_max = np.minimum(cons.x_max, np.minimum(self._speeds(chain, s), 1e100) ** 2)
        # where a joint's rate d theta/ds jumps (the A axis between a turning and a
        # straight move, a corner left sharp), its speed jumps by |jump| ds/dt in one
        # servo period: keep that to a quarter of the acceleration the joint may have
        junction = np.nonzero(np.diff(s) == 0.0)[0]
        if len(junction):
            jump = np.abs(dtheta[junction + 1] - dtheta[junction])
            acc = np.asarray(self.limits.joint_acceleration, float)[:jump.shape[1]]
            with np.errstate(divide="ignore"):
                kink = np.min(np.where(jump > 1e-12, (0.25 * acc * self.period / jump) ** 2, np.inf),
                              axis=1)
            for rows in (junction, junction + 1):
                cons.x_max[rows] = np.minimum(cons.x_max[rows], kink)
        varying = np.concatenate([np.full(len(p[0]), isinstance(q, Blend) and q.varying)
                                  for p, q in zip(parts, pieces)])
        cons = _held_to_the_interval_end(s, cons, varying, 2 * dtheta.shape[1])
        return s, cons, [len(p[0]) for p in parts], (ddtheta, ddpoint)

    def _ramp(self, piece: Piece) -> float:
        """About the shortest distance (mm, deg) in which the piece's speed cap can be
        reached from rest: cap^2 / (2 acceleration), the tool's acceleration or, for
        the extra axes alone, the fastest of their joints'."""
        cap = self.traverse if getattr(piece, "rapid", False) else piece.feed
        cap = min(cap, self.limits.linear_velocity, 1e100)
        acc = self.limits.linear_acceleration
        axes = self.limits.axis_acceleration
        if not math.isfinite(acc) and axes is not None:  # [AXIS_X..Z]: the slowest's
            acc = float(np.min(np.asarray(axes[:3], float)))
        if not math.isfinite(acc) or no_xyz_travel(piece):
            acc = float(np.max(np.asarray(self.limits.joint_acceleration, float)))
        if not (math.isfinite(acc) and acc > 0 and math.isfinite(cap)):
            return 0.0
        return cap * cap / (2.0 * acc)

    def _grid_points(self, piece: Piece) -> int:
        """Grid points on a piece: every ``spacing`` mm, and every degree its tangent
        turns (an arc, a blend: their curvature is sampled where it changes)."""
        n = max(4, int(math.ceil(piece.length / self.spacing)) + 1)
        turn = piece.sweep if isinstance(piece, Arc) else getattr(piece, "turn", 0.0)
        if isinstance(piece, Blend) and piece.varying:
            n = max(n, 16)
        return max(n, int(math.ceil(turn / math.radians(1.0))) + 1)

    def _due(self, until: float) -> List[Event]:
        """The timed events carried out by a block whose last sample is at ``until``."""
        k = 0
        while k < len(self._timed_events) and self._timed_events[k].time <= until:
            k += 1
        due, self._timed_events = self._timed_events[:k], self._timed_events[k:]
        return due

    def plan_chain(self, pieces: List[Piece]) -> Optional[Block]:
        """The chain planned from the carried speed to rest, as one block (None: no
        motion); for analysis and tests, the stream is :meth:`plan`."""
        blocks = list(self._plan_chain([p for p in pieces if p.length > ZERO_LENGTH]))
        if not blocks:
            return None
        return Block(np.concatenate([b.t for b in blocks]), np.concatenate([b.points for b in blocks]),
                     np.concatenate([b.joints for b in blocks]), np.concatenate([b.lines for b in blocks]),
                     [f for b in blocks for f in b.files])

    def _within_time(self, chain: Chain, pieces: List[Piece], s: np.ndarray, t: np.ndarray) -> None:
        """The program's motion must end within max_time: refused, at the piece where
        it would pass it, before a sample of it is made."""
        if not math.isfinite(float(t[-1])):
            raise PlanError(pieces[0].source, "the move cannot be timed (its speed is 0 or not "
                                              "finite somewhere)", "time")
        if self.time + float(t[-1]) > self.max_time:
            k = int(np.searchsorted(self.time + t, self.max_time))
            src = pieces[int(chain.locate(s[min(k, len(s) - 1):][:1])[0])].source
            raise PlanError(src, _too_long(self.time + float(t[-1]), self.max_time), "time")

    def _next_tick(self) -> int:
        """The servo clock's first sample k (at k*period) after self.time."""
        return math.floor(self.time / self.period + 1e-9) + 1

    def _grid(self, s, x, t, rests: bool, start_time: float) -> Iterator[tuple]:
        """(times, s, first, last) of the profile at the servo clock's samples k*period that fall in
        (start_time, end], plus, where the motion ends at rest between two samples, the
        next sample holding the end point: every block on one global grid; in pieces
        of at most BLOCK_SAMPLES samples."""
        T, eps = self.period, 1e-9
        first = math.floor(start_time / T + eps) + 1
        last = math.floor((start_time + t[-1]) / T + eps)
        if rests:
            last = max(last, math.ceil((start_time + t[-1]) / T - eps))
        for lo in range(first, last + 1, BLOCK_SAMPLES):
            ticks = np.arange(lo, min(lo + BLOCK_SAMPLES, last + 1), dtype=np.int64)
            times = ticks * T
            pos = position_at(s, x, t, times - start_time)
            if rests and ticks[-1] == last:
                pos[-1] = s[-1]
            yield times, pos, lo == first, ticks[-1] == last

    # -- the stream -------------------------------------------------------------

    def plan(self, items: Iterable) -> Iterator[Block]:
        """The trajectory of ``items`` (segments and events, as :func:`.path.segments`
        gives them) in sample blocks, as it is planned: a look-ahead chain at a time."""
        stream = _Stream()
        for item in items:
            if isinstance(item, (Line, Arc)):
                yield from self._move(stream, item)
            elif isinstance(item, PathMode):
                self.tolerance = None if item.mode != "blend" else item.tolerance
            elif isinstance(item, (Output, Analog)) and item.synchronized:
                # M62/M63, M67: queued with the next move, switched as it begins
                stream.waiting.append(_event_of(item))
            elif isinstance(item, Barrier) or (isinstance(item, Spindle) and item.change == "speed"
                                               and item.direction == 0):
                yield from self._flush(stream)   # motion ends first; nothing to switch
            else:
                yield from self._flush(stream)
                yield from self._event_block(item)
        yield from self._flush(stream)
        # synchronised outputs with no move after them never switch (as in LinuxCNC)

    def _move(self, stream: "_Stream", item: Union[Line, Arc]) -> Iterator[Block]:
        _feedable(item)
        if not math.isfinite(item.length):  # ends 1e300 mm apart: no grid, no blend spans it
            raise PlanError(item.source, "the move goes beyond any workspace (its length is "
                                         "not a finite number of mm)", "workspace")
        if not item.length > ZERO_LENGTH:
            return  # LinuxCNC plans no move to where it is: no stop, no output switched
        pieces = _turns(item)
        if stream.pending and not self._extend(stream.pending, pieces[0]):
            yield from self._flush(stream)
        if not stream.pending:
            stream.pending.append(pieces[0])
        stream.marks += [(len(stream.pending) - 1, e) for e in stream.waiting]
        stream.waiting = []
        for piece in pieces[1:]:  # one move's turns: tangent, never a stop between
            if len(stream.pending) >= MAX_CHAIN:
                yield from self._flush(stream, MAX_CHAIN // 2)
            stream.pending.append(piece)
        if len(stream.pending) >= MAX_CHAIN:  # the window is full: move it on, keep speed
            yield from self._flush(stream, MAX_CHAIN // 2)

    def _flush(self, stream: "_Stream", commit: Optional[int] = None) -> Iterator[Block]:
        """Plan the pending chain (all of it, to rest; or its first ``commit`` pieces,
        the rest staying pending) with the events due at its pieces' starts."""
        chain, marks = stream.pending, stream.marks
        if commit is None:
            stream.pending, stream.marks = [], []
            now = marks
        else:
            stream.pending = chain[commit:]
            now = [(k, e) for k, e in marks if k < commit]
            stream.marks = [(k - commit, e) for k, e in marks if k >= commit]
        # a piece of no length (none is made; never grid one): its events go with the next
        kept = np.cumsum([0] + [p.length > ZERO_LENGTH for p in chain])
        if kept[-1] < len(chain):
            now = [(int(kept[k]), e) for k, e in now]
            commit = None if commit is None else int(kept[commit])
            chain = [p for p in chain if p.length > ZERO_LENGTH]
        yield from self._plan_chain(chain, commit, now)  # planned whole, sampled to commit

    def _extend(self, pending: List[Piece], item: Piece) -> bool:
        """Join item to the chain (blending the corner if it is one): False where the
        junction needs a stop, so that the chain must end before item."""
        if self.tolerance is None:
            return False  # G61 / G61.1: stop at every junction
        if getattr(pending[-1], "rapid", False) != getattr(item, "rapid", False):
            return False  # as LinuxCNC's tp: no blend between a rapid and a feed move
        joined = corner(pending[-1], item, self.tolerance, self.profiles.cuts,
                        smooth=self.smoother is not None)
        if joined is None:
            return False
        first, blend, second = joined
        pending[-1] = first
        if blend is not None:
            pending.append(blend)
        pending.append(second)
        return True

    def _still(self, events: List[Event], n: int = 0, line: int = 0, file: str = "") -> Block:
        """n servo samples holding the current point (none: a block of events only),
        after any event timed before them."""
        p = self.position if self.position is not None else np.zeros(self.width)
        first = self._next_tick()
        t = (first + np.arange(n, dtype=np.int64)) * self.period
        th = self.robot.inverse(p[None, :])
        return Block(t, np.repeat(p[None, :], n, axis=0), np.repeat(th, n, axis=0),
                     np.full(n, line, dtype=np.int64), [file] * n, self._due(math.inf) + events,
                     still=True)

    def _event_block(self, item) -> Iterator[Block]:
        if isinstance(item, Dwell):
            yield from self._dwell(item)
            return
        event = _event_of(item)
        if event is None:
            return
        if event.kind in _TASK_ISSUED and self.task_latency > 0:
            yield from self._hold(self.task_latency, item.source)
        event.time = self.time
        yield self._still([event])

    def _dwell(self, item: Dwell) -> Iterator[Block]:
        seconds = item.seconds
        if not (seconds >= 0 and math.isfinite(seconds)):
            raise PlanError(item.source, f"dwell of {seconds!r} s: a dwell is a finite "
                                         "number of seconds, 0 or more", "time")
        if self.time + seconds > self.max_time:
            raise PlanError(item.source, _too_long(self.time + seconds, self.max_time), "time")
        yield from self._hold(seconds, item.source, [Event(self.time, "dwell", item.source,
                                                           (seconds,))])

    def _hold(self, seconds: float, source: Source, events: Optional[List[Event]] = None
              ) -> Iterator[Block]:
        """Whole servo periods holding the point, as the servo clock counts them, in
        blocks of at most BLOCK_SAMPLES (a long dwell is not materialised at once)."""
        events = events or []
        n = max(1, int(round(seconds / self.period)))
        for done in range(0, n, BLOCK_SAMPLES):
            block = self._still(events, min(BLOCK_SAMPLES, n - done), source.line, source.file)
            events = []
            self.time = float(block.t[-1])
            yield block


class Profiles:
    """The profiles of the chains planned last, by what they depend on (_piece_key and
    the speed carried in), kept to at most MAX_POINTS grid points in all (the oldest
    go first): memory stays bounded whatever the program.  And the blends' sizes of
    the corners met (``cuts``, blend.corner)."""

    MAX_POINTS = 2_000_000

    def __init__(self):
        self._kept: dict = {}
        self._times: dict = {}  # key: {end: the profile's times to grid point end}
        self._points = 0
        self.cuts: dict = {}  # the corners' blend sizes (blend.corner's cuts)

    def get(self, key):
        return self._kept.get(key)

    def put(self, key, profile) -> None:
        size = len(profile[0])
        if size > self.MAX_POINTS:
            return
        while self._kept and self._points + size > self.MAX_POINTS:
            old = next(iter(self._kept))
            self._points -= len(self._kept.pop(old)[0])
            self._points -= sum(len(t) for t in self._times.pop(old, {}).values())
        self._kept[key] = profile
        self._points += size

    def time(self, key, end: int) -> Optional[np.ndarray]:
        """The times (topp.duration) of a kept profile's first ``end`` grid points, where
        found before."""
        found = self._times.get(key)
        return None if found is None else found.get(end)

    def put_time(self, key, end: int, t: np.ndarray) -> None:
        """Keep the times of a kept profile (they go with it; counted as its points are)."""
        if key not in self._kept or self._points + len(t) > self.MAX_POINTS:
            return
        self._times.setdefault(key, {})[end] = t
        self._points += len(t)


def _piece_key(piece: Piece) -> tuple:
    """Everything a piece's grid and profile depend on, exactly (its numbers' bits):
    its kind, geometry and feed, not its source line.  Made once a piece (kept with it:
    a piece's numbers do not change)."""
    found = piece.__dict__.get("_piece_key")
    if found is not None:
        return found
    if isinstance(piece, (Line, Arc)):
        key = (path_key(piece), piece.rapid, piece.feed)
    else:
        curve = piece.curve
        shape = (("cubic", bits(curve.c)) if isinstance(curve, Cubic) else
                 ("circle", bits(curve.centre), bits(curve.u), bits(curve.v), curve.radius,
                  curve.angle))
        key = ("blend", shape, tuple(bits(a) for a in piece._a), piece.turn, piece.feed,
               piece.rapid, piece.varying)
    piece.__dict__["_piece_key"] = key
    return key


#: grid steps at a chain's end at rest: halved down to this share of the ramp distance
RAMP_SHARE = 1.0 / 16
MAX_RAMP_POINTS = 30


def _refined_at(grid: np.ndarray, end: int, ramp: float) -> np.ndarray:
    """``grid`` with points at h/2, h/4, ... from its first (``end`` 0) or last (-1)
    point, h its step there, down to RAMP_SHARE of ``ramp`` (at most MAX_RAMP_POINTS)."""
    if len(grid) < 2 or not ramp > 0:
        return grid
    h = float(grid[1] - grid[0]) if end == 0 else float(grid[-1] - grid[-2])
    smallest = RAMP_SHARE * ramp
    if not (h > 2 * smallest and math.isfinite(h)):
        return grid
    count = min(MAX_RAMP_POINTS, int(math.ceil(math.log2(h / smallest))))
    offsets = h * 0.5 ** np.arange(1, count + 1)
    extra = grid[0] + offsets if end == 0 else grid[-1] - offsets
    return sorted_unique(np.concatenate([grid, extra]))


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """np.unique of a 1-d float array, without np.unique (which imports numpy.ma at
    its first call: 10 ms of a short run's start-up): sorted, equal neighbours once."""
    out = np.sort(values)
    if len(out) and math.isnan(out[-1]):
        return np.unique(values)  # NaNs: np.unique's own rule (equal_nan)
    keep = np.empty(len(out), dtype=bool)
    keep[:1] = True
    np.not_equal(out[1:], out[:-1], out=keep[1:])
    return out[keep]


def _held_to_the_interval_end(s: np.ndarray, cons: Constraints, curved: np.ndarray,
                              rows: int) -> Constraints:
    """The joint-acceleration rows (the first ``rows``) of each grid point where
    ``curved`` (a blend whose curvature or A rate changes along it) enforced at the end
    of its interval too.  TOPP-RA holds u constant from s_i to s_i+1 and checks the
    limits at s_i; where a joint's rates change fast along the path (the A axis' cubic
    through a blend) its acceleration drifts past the limit before s_i+1 (by about
    3 u theta'' ds: 10 % and more).  With x_i+1 = x_i + 2 ds u the limit at s_i+1 is
    linear in (u, x_i): (a' + 2 ds b') u + b' x_i <= c'.  Other points, and a piece's
    last point, get rows that bind nothing (the C passes skip them)."""
    n = len(s)
    if not curved.any():
        return cons
    a = np.zeros((n, rows))
    b = np.zeros((n, rows))
    c = np.ones((n, rows))
    delta = np.diff(s)
    here = np.nonzero(curved[:-1] & curved[1:] & (delta > 0))[0]
    a[here] = cons.a[here + 1, :rows] + 2 * delta[here, None] * cons.b[here + 1, :rows]
    b[here] = cons.b[here + 1, :rows]
    c[here] = cons.c[here + 1, :rows]
    return Constraints(np.concatenate([cons.a, a], axis=1), np.concatenate([cons.b, b], axis=1),
                       np.concatenate([cons.c, c], axis=1), cons.x_max)


@record
class _Stream:
    """What :meth:`Planner.plan` holds between items: the chain being built, the events
    due at its pieces' starts, the synchronised outputs waiting for the next move."""

    pending: List[Piece] = field(default_factory=list)
    marks: List[Tuple[int, Event]] = field(default_factory=list)
    waiting: List[Event] = field(default_factory=list)


# events LinuxCNC's task issues itself, once motion has ended
_TASK_ISSUED = frozenset(("output", "analog", "spindle", "spindle-speed", "coolant"))


def _event_of(item) -> Optional[Event]:
    """The event of a non-motion item (its time set where it is planned), or None."""
    src = item.source
    if isinstance(item, Output):
        return Event(math.nan, "output", src, (item.index, item.on,
                                               "motion" if item.synchronized else "aux"))
    if isinstance(item, Analog):
        _finite(item.value, src, "the analog output's value (Q)")
        return Event(math.nan, "analog", src, (item.index, item.value,
                                               "motion" if item.synchronized else "aux"))
    if isinstance(item, Spindle):
        _finite(item.speed, src, "the spindle speed (S)")
        if item.change == "speed":
            return Event(math.nan, "spindle-speed", src, (item.speed,)) if item.direction else None
        return Event(math.nan, "spindle", src, (item.direction != 0, item.direction, item.speed))
    if isinstance(item, Coolant):
        return Event(math.nan, "coolant", src, (item.which, item.on))
    if isinstance(item, Wait):
        return Event(math.nan, "wait", src, (item.index, item.analog, item.mode, item.timeout))
    if isinstance(item, Stop):
        return Event(math.nan, "stop", src, (item.kind,))
    return None


def _finite(value: float, source: Source, what: str) -> None:
    if not math.isfinite(value):
        raise PlanError(source, f"{what} is {value!r}: not a number the machine can be given")


def _too_long(end: float, limit: float) -> str:
    return (f"the program's motion would pass the {_duration(limit)} allowed here "
            f"([TRAJ]MAX_PROGRAM_TIME), {_duration(end)} from its start")


def _duration(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "forever"
    if seconds < 120:
        return f"{seconds:.3g} s"
    if seconds < 7200:
        return f"{seconds / 60:.3g} min"
    if seconds < 3 * 86400:
        return f"{seconds / 3600:.3g} h"
    return f"{seconds / 86400:.3g} days"


def _feedable(item: Union[Line, Arc]) -> None:
    """A feed move needs a feed rate the machine can move at: > 0 and finite (a rapid
    goes at the traverse speed)."""
    if getattr(item, "rapid", False):
        return
    feed = item.feed
    if not (feed > 0 and math.isfinite(feed)):
        raise PlanError(item.source, f"feed rate {feed * 60:g} mm/min: a feed move needs a feed "
                                     "rate greater than 0 (F)", "feed")


def _turns(item: Union[Line, Arc]) -> List[Union[Line, Arc]]:
    """The move as pieces of at most one turn (an arc of P turns becomes P arcs, so that
    no plan grids more than a turn of it at once); a line or a short arc as it is."""
    if not isinstance(item, Arc) or item.sweep <= TURN * (1 + 1e-9):
        return [item]
    n = int(math.ceil(item.sweep / TURN - 1e-9))
    out = []
    for k in range(n):
        f0, f1 = k / n, (k + 1) / n
        p0 = item.start if k == 0 else item.at(f0 * item.length)
        p1 = item.end if k == n - 1 else item.at(f1 * item.length)
        out.append(Arc(p0, p1, item.center + f0 * item.axial * item.normal, item.normal,
                       item.sweep / n, item.r0 + f0 * (item.r1 - item.r0),
                       item.r0 + f1 * (item.r1 - item.r0), item.axial / n, item.feed, item.source))
    return out
