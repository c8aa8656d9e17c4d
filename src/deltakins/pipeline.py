"""One pipeline for every command that reads a program: ``check``, ``run``, ``preview``
and the calibration plan's own check all go through :func:`verify`, so that a program
one of them accepts the others accept, with the same messages at the same lines.

    config  -> Machine (read and validated once: the robot, its limits, its home pose,
               the interpreter's options, the resource limits)
    program -> canonical commands (the interpreter, with its executed-line limit)
            -> motion items in machine coordinates, the first move from home
            -> each move verified along its whole path as it passes (the workspace,
               joint and passive limits, singularities, collisions), the program's
               least possible duration kept within [TRAJ]MAX_PROGRAM_TIME
            -> planned (time-optimal under the joint and tool limits), the planned
               samples verified again (joint speed and acceleration)

Everything streams: a program of any length, or with any dwell, is verified in
bounded memory; the planned trajectory is kept for the run only while it is short
(``keep_samples``), and planned again otherwise (the planner is deterministic).  A
program that reads its waits' results (#5399) runs what was kept while each wait ends
as the check assumed, and is planned again from the first that does not.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import field
from typing import Iterable, Iterator, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import limits as resource
from .check import (CheckConfig, MoveChecks, Report, Violation, check_block_jerk,
                    check_block_timing)
from .config import ConfigError, Ini, joint_count, mm_per_unit, point_width
from .kinematics import Delta
from .planner import Arc, Block, Dwell, Line, Planner, PlanError, Wait, limits_from_ini, segments
from .planner.plan import planner_note
from .planner.trajectory import Profiles
from .planner.path import Analog, Coolant, Output, no_xyz_travel
from .planner.topp import MotionLimits
from .records import record

HOME = "home"


@record
class Machine:
    """A config, read once: what every stage of the pipeline needs of it."""

    ini: Ini
    robot: Delta
    limits: MotionLimits
    period: float               # s: the servo period
    home: np.ndarray            # (x, y, z, a, ...): the tool at the joints' [JOINT_n]HOME
    check: CheckConfig
    interp: dict = field(default_factory=dict)  # the interpreter's keyword arguments
    max_program_time: float = resource.MAX_PROGRAM_TIME
    _io: Optional["MachineIO"] = None
    _profiles: Optional[tuple] = None  # (what they were planned for, planner.Profiles)
    _move_checks: Optional[MoveChecks] = None
    notes: List[str] = field(default_factory=list)  # what LinuxCNC would warn of the config
    # (hal, motion): the HAL its kinematics were read from, wired for a run and kept for
    # it (from_config's hal_options); the run takes it (take_wired) or it is closed
    wired: Optional[tuple] = field(default=None, repr=False)

    @classmethod
    def from_config(cls, config: "str | os.PathLike[str] | Ini", *,
                    max_lines: Optional[int] = None,
                    hal_options: Optional[dict] = None) -> "Machine":
        """``max_lines``: the interpreter's executed-line limit, over the config's
        [RS274NGC]MAX_EXECUTED_LINES.  ``hal_options``: what a run will ask of its
        user components (run.wire's options): where the kinematics are read from the
        HAL, that HAL is wired with them and kept for the run (``wired``), which then
        does not wire the machine a second time."""
        from .gcode import options_from_ini

        ini = config.validate() if isinstance(config, Ini) else Ini.read(config)
        robot, io, wired = machine_kinematics(ini, keep=hal_options)
        try:
            check = CheckConfig.from_ini(ini, robot=robot)
            robot = check.robot
            interp = options_from_ini(ini)
            if max_lines is not None:
                interp["max_lines"] = max_lines
            note = planner_note(ini)
            return cls(ini, robot, limits_from_ini(ini),
                       ini.number("EMCMOT", "SERVO_PERIOD", 1_000_000) * 1e-9,
                       home_point(ini, robot), check, interp,
                       ini.number("TRAJ", "MAX_PROGRAM_TIME", resource.MAX_PROGRAM_TIME), io,
                       notes=[note] if note else [], wired=wired)
        except BaseException:  # (a config refused after its HAL was wired: closed)
            if wired is not None:
                wired[0].close()
            raise

    def take_wired(self) -> Optional[tuple]:
        """(hal, motion) kept by from_config for the run (None: none kept, or taken)."""
        wired, self.wired = self.wired, None
        return wired

    def close_wired(self) -> None:
        """Close the HAL kept for a run that did not take it (it was refused)."""
        wired = self.take_wired()
        if wired is not None:
            wired[0].close()

    @property
    def io(self) -> "MachineIO":
        """What the HAL files give the program's I/O codes (read once, when a program
        first uses them: the HAL files are wired for it, without motion)."""
        if self._io is None:
            self._io = machine_io(self.ini)
        return self._io

    @property
    def move_checks(self) -> MoveChecks:
        """The geometric check of a move (check_move), each path checked once."""
        if self._move_checks is None or self._move_checks.cfg is not self.check:
            self._move_checks = MoveChecks(self.check)
        return self._move_checks

    @property
    def width(self) -> int:
        """Its points' width: x y z and the extra axes (config.point_width)."""
        return len(self.home)

    @property
    def units(self) -> str:
        """The machine's length unit, [TRAJ]LINEAR_UNITS: "mm" or "in"."""
        return self.check.units

    def planner(self, limits: Optional[MotionLimits] = None) -> Planner:
        # the planner's grid: about 2 mm, in the machine's unit
        spacing = 2.0 / mm_per_unit(self.units)
        # the chains' profiles are shared by the machine's planners (the check's and
        # the run's plan the same chains), not with one planning under other limits
        key = (id(self.robot), id(self.limits), self.period, self.max_program_time)
        if self._profiles is None or self._profiles[0] != key:
            self._profiles = (key, Profiles())
        return Planner(self.robot, limits or self.limits, self.period,
                       max_time=self.max_program_time, width=self.width, spacing=spacing,
                       profiles=self._profiles[1] if limits is None else None)


@record(frozen=True)
class MachineIO:
    """The HAL's I/O as a program sees it: motion's digital and analog pins (motmod's
    num_dio, num_aio) and whether LinuxCNC's io (the coolant pins) is loaded."""

    num_dio: int
    num_aio: int
    coolant: bool


def machine_io(ini: Ini) -> MachineIO:
    from .run import wire  # (run builds on this module)

    hal, motion = wire(ini, iter(()))
    try:
        return MachineIO(motion.num_dio, motion.num_aio, hal.iocontrol is not None)
    finally:
        hal.close()


_LOADS_KINS = re.compile(r"^\s*loadrt\s+(\[KINS\]KINEMATICS|rotarydeltakins|deltakins)\b",
                         re.M | re.I)


def machine_kinematics(ini: Ini, keep: Optional[dict] = None
                       ) -> Tuple[Delta, Optional[MachineIO], Optional[tuple]]:
    """(robot, io, wired): the machine's kinematics: where its HAL files load a
    kinematics module (``loadrt [KINS]KINEMATICS``, as LinuxCNC's configs do), the
    module's pins once the files are run (hal.kins: a geometry there from setp or
    sets, [KINS]'s otherwise), with the HAL's I/O found on the way; else [KINS]'s.
    ``keep``: the options of the run the HAL is wired for, kept open for it as
    ``wired`` (hal, motion: its motion module fed nothing yet, Motion.feed); without,
    the HAL is closed once read (wired None)."""
    from .hal.kins import robot_from_hal
    from .run import ferror_limits, halfiles, wire

    try:
        files = halfiles(ini)
    except ConfigError:  # no HAL files (a config for the check alone): [KINS]'s
        return Delta.from_ini(ini), None, None
    if not any(_LOADS_KINS.search(_text(f)) for f in files):
        return Delta.from_ini(ini), None, None
    # the machine's wiring, read: a HAL never started, no motion through it yet
    from .hal.core import Hal
    hal, motion = wire(ini, iter(()), ferror_limits(ini) if keep is not None else None, keep,
                       hal=Hal())
    try:
        try:
            robot = robot_from_hal(hal)
        except ValueError as exc:
            raise ConfigError(ini.path, ini.line_of("KINS", "KINEMATICS"),
                              f"the kinematics module's pins make no robot: {exc}") from None
        io = MachineIO(motion.num_dio, motion.num_aio, hal.iocontrol is not None)
    except BaseException:
        hal.close()
        raise
    if keep is None:
        hal.close()
    robot = robot if robot is not None else Delta.from_ini(ini)
    return robot, io, ((hal, motion) if keep is not None else None)


def machine_robot(config: "str | os.PathLike[str] | Ini") -> Delta:
    """The machine's kinematics as every command takes them (machine_kinematics): the
    kinematics module's HAL pins where its HAL files load one, else [KINS]."""
    ini = config if isinstance(config, Ini) else Ini.read(config)
    return machine_kinematics(ini)[0]


def _text(path: str) -> str:
    from .files import read_text

    return read_text(path, resource.MAX_TEXT_FILE_BYTES)


def _io_problem(machine: Machine, item) -> Optional[str]:
    """Why the machine cannot do an I/O item (an input or output beyond motmod's pins,
    coolant without io), or None."""
    if isinstance(item, (Wait, Output, Analog)):
        analog = isinstance(item, Analog) or (isinstance(item, Wait) and item.analog)
        count = machine.io.num_aio if analog else machine.io.num_dio
        if item.index >= count:
            what = ("analog input E" if isinstance(item, Wait) else "analog output E") if analog \
                else ("digital input P" if isinstance(item, Wait) else "digital output P")
            return (f"{what}{item.index}: the machine has {count} (motion."
                    f"{'analog' if analog else 'digital'}-{'in' if isinstance(item, Wait) else 'out'}-00"
                    f"..{count - 1:02d}, motmod's {'num_aio' if analog else 'num_dio'}={count})")
    elif isinstance(item, Coolant) and not machine.io.coolant:
        return ("M7/M8/M9 switch LinuxCNC's io (iocontrol.0.coolant-mist, coolant-flood), "
                "which the machine's HAL files do not load (loadusr io)")
    return None


def home_point(ini: Ini, robot: Delta) -> np.ndarray:
    """The tool point (x, y, z, then the extra axes: config.point_width) at the joints'
    [JOINT_n]HOME: where a run starts."""
    home = [ini.number(f"JOINT_{j}", "HOME", 0.0) for j in range(3)]
    joints = joint_count(ini)
    extra = [ini.number(f"JOINT_{j}", "HOME", 0.0) if j < joints else 0.0
             for j in range(3, point_width(ini))]
    return np.append(robot.forward(home), extra)


class Program:
    """A program as the pipeline reads it: its motion items (streaming), and the files
    the interpreter read on the way (the program, its subroutine files)."""

    def __init__(self, machine: Machine, path, start: Union[str, Sequence[float], None] = HOME,
                 **interp):
        from .gcode import Interpreter

        self.path = os.fspath(path)
        self.start = machine.home if isinstance(start, str) and start == HOME else start
        self.width = machine.width
        self.interpreter = Interpreter(self.path, **{**machine.interp, **interp})

    def items(self) -> Iterator:
        return segments(self.interpreter.run(), start=self.start, width=self.width,
                        machine_units=self.interpreter.machine_units)

    @property
    def files(self) -> List[str]:
        return [self.path, *self.interpreter.files_read]


@record
class Verified:
    """What :func:`verify` found: the violations, and the planned trajectory where it
    was kept (None: not kept, or it could not be planned)."""

    violations: List[Violation]
    blocks: Optional[List[Block]]
    duration: float             # s of planned motion (NaN where it could not be planned)
    planned: bool
    files: List[str]
    waits: int = 0              # M66 waits: their time is known only when the program runs
    wait_time: float = 0.0      # s: their timeouts added up (the longest they may take)
    # each wait result the program read (#5399), in order: (blocks planned before it was
    # read, the wait, the result the check assumed); what the run replays the kept
    # blocks against (:func:`plan`)
    reads: List[tuple] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.violations


class _Hopeless(Exception):
    """The program cannot be within the limits whatever comes next: stop reading it."""


def verify(machine: Machine, program, *, start: Union[str, Sequence[float], None] = HOME,
           timing: bool = True, keep_samples: int = 0,
           planner_limits: Optional[MotionLimits] = None) -> Verified:
    """Every violation of the program on this machine (see the module doc).  Raises
    GCodeError for a program that cannot be read, ConfigError for a bad config.
    ``keep_samples``: keep the planned blocks while they hold at most this many servo
    samples (for the run that follows).  ``planner_limits``: plan with other limits
    than the machine's (a test of the timing checks)."""
    reads: List[tuple] = []
    planned_blocks = [0]  # blocks the planner has given so far (where a result is read)

    def assumed(wait: tuple) -> float:
        value = assumed_wait_result(wait)
        reads.append((planned_blocks[0], wait, value))
        return value
    prog = Program(machine, program, start, wait_result=assumed)
    report = Report()
    waits = _Waits()
    items = _verified_items(machine, prog.items(), report, waits)
    kept: Optional[List[Block]] = [] if keep_samples > 0 else None
    samples, planned, duration = 0, True, math.nan
    planner = machine.planner(planner_limits)
    previous: Optional[Block] = None
    sampled: Optional[Block] = None  # the last block with samples (the jerk's lead)
    try:
        try:
            for block in planner.plan(items):
                if timing:
                    check_block_timing(machine.check, machine.limits, block, previous, report)
                    check_block_jerk(machine.check, machine.limits, block, sampled, report)
                previous = block
                if len(block.t):
                    sampled = block
                samples += len(block.t)
                if kept is not None:
                    kept.append(block)
                    if samples > keep_samples:
                        kept = None
                planned_blocks[0] += 1
            duration = planner.time
        except PlanError as exc:
            planned = False
            if not (exc.kind == "workspace" and report.has_kind("workspace")):
                report.add(exc.source.file, exc.source.line, exc.kind, math.inf, exc.message,
                           planner.position if planner.position is not None else (0.0, 0.0, 0.0))
            for _ in items:  # the rest still verified along its path, not planned
                pass
    except _Hopeless:
        planned = False
    violations = report.violations()
    # a program that waits on inputs may take another way when it runs (#5399): the run
    # replays what was kept while each wait ends as assumed here (:func:`plan`)
    keep = planned and not violations
    return Verified(violations, kept if keep else None, duration, planned, prog.files,
                    waits.count, waits.seconds, reads)


def assumed_wait_result(wait: tuple) -> float:
    """#5399 where no input can be read (the check, before a run): each M66 ends as
    the program waits for it to, a rise or a high (L1, L3) reads 1, a fall or a low
    (L2, L4) 0, an immediate read (L0) 0.  The run reads the real inputs and checks
    again whatever way they take the program (:func:`plan`)."""
    _index, _analog, mode, _timeout = wait
    return 1.0 if mode in (1, 3) else 0.0


class _Waits:
    """The M66 waits of a program as it passes: how many, their timeouts added up."""

    def __init__(self):
        self.count, self.seconds = 0, 0.0

    def add(self, item: Wait) -> None:
        self.count += 1
        if item.timeout > 0 and math.isfinite(item.timeout):
            self.seconds += item.timeout


def _verified_items(machine: Machine, items: Iterable, report: Report,
                    waits: Optional[_Waits] = None) -> Iterator:
    """The items, each move verified along its path as it passes; the program's least
    possible duration (each move at its fastest, every dwell) is kept within
    [TRAJ]MAX_PROGRAM_TIME, so that a move that would take years is refused before
    it is sampled."""
    least = 0.0
    for item in items:
        if isinstance(item, (Line, Arc)):
            least += _least_time(machine, item)
        elif isinstance(item, Dwell) and item.seconds > 0:
            least += item.seconds
        elif isinstance(item, Wait) and waits is not None:
            waits.add(item)
        if isinstance(item, (Wait, Output, Analog, Coolant)):
            problem = _io_problem(machine, item)
            if problem:
                report.add(item.source.file, item.source.line, "io", 1.0, problem, machine.home)
        if least > machine.max_program_time:
            src = item.source
            report.add(src.file, src.line, "time", math.inf,
                       f"the program's motion would last at least {_fmt_time(least)} here, more "
                       f"than the {_fmt_time(machine.max_program_time)} allowed "
                       "([TRAJ]MAX_PROGRAM_TIME)", machine.home)
            raise _Hopeless
        if isinstance(item, (Line, Arc)):  # after the time: a move of years is not sampled
            machine.move_checks.check(item, report)
        yield item


def _least_time(machine: Machine, item: Union[Line, Arc]) -> float:
    """A lower bound on the move's duration: its length at the fastest the tool (or,
    for a move of the extra axes alone, those axes together) may go."""
    # no xyz travel: every square of its differences is 0 (what their norm being 0
    # comes to, in floats, overflow and NaN included)
    rotary = isinstance(item, Line) and no_xyz_travel(item)
    if rotary:
        # the extra axes' travel (its norm, the move's length) at most at the norm of
        # their joints' top speeds
        extra = np.asarray(machine.limits.joint_velocity, float)[3:]
        fastest = float(np.linalg.norm(extra))
    else:
        fastest = machine.limits.linear_velocity
    if not getattr(item, "rapid", False):
        fastest = min(fastest, item.feed) if item.feed > 0 else 0.0
    if "length" in item.__dict__:  # (computed already: no overflow to keep quiet)
        length = item.length
    else:
        with np.errstate(over="ignore"):
            length = item.length
    if not math.isfinite(length):
        return 0.0  # beyond any workspace: the geometric check says so, not the clock
    if fastest <= 0:
        return math.inf if length > 0 else 0.0
    return length / fastest


def _fmt_time(seconds: float) -> str:
    from .planner.trajectory import _duration
    return _duration(seconds)


class Unverified(ValueError):
    """A run's program took a way its check did not (after an M66 wait) and that way
    fails the check: stopped before any of it was sent.  ``violations``: what fails."""

    def __init__(self, violations: List[Violation]):
        self.violations = violations
        first = violations[0]
        super().__init__(f"{first}: the program took this way after a wait (M66) and it fails "
                         "the check: stopped before it was sent")


def plan(machine: Machine, program, verified: Verified,
         start: Union[str, Sequence[float], None] = HOME, **interp) -> Iterator[Block]:
    """The trajectory of a program that :func:`verify` passed: its kept blocks, or the
    program planned again as it goes.  A program that waits on inputs is checked again
    as it is planned (its way may depend on them, #5399): a move that fails is
    Unverified, raised before it is planned.  ``interp``: more of the interpreter's
    options (the run's source of #5399)."""
    if verified.blocks is not None:
        if not verified.reads or interp.get("wait_result") is None:
            return iter(verified.blocks)  # (no input to read: the way the check assumed)
        return _replayed(machine, program, verified, start, interp)
    return _planned_again(machine, program, start, interp, recheck=bool(verified.waits))


def _planned_again(machine: Machine, program, start, interp: dict, recheck: bool
                   ) -> Iterator[Block]:
    """The program read and planned again as it runs; ``recheck``: each move checked
    again before it is planned (_rechecked: its way may depend on its inputs)."""
    items = Program(machine, program, start, **interp).items()
    return machine.planner().plan(_rechecked(machine, items) if recheck else items)


def _replayed(machine: Machine, program, verified: Verified, start, interp: dict
              ) -> Iterator[Block]:
    """The kept blocks of a program that reads its waits' results (#5399), while every
    wait ends with the result the check assumed: the program reads the same values,
    so it takes the same way and the planner (deterministic, the waits' time apart:
    motion holds the later samples back by it) gives the same blocks.  Where a wait
    ends otherwise, the program from there is what it now reads: it is planned again
    from its start with the results its waits had (the blocks already sent passed
    over), and checked again on the way (_rechecked), as a program whose blocks were
    not kept."""
    live = interp["wait_result"]
    results: List[float] = []
    reads = iter(verified.reads)
    read = next(reads, None)
    for index, block in enumerate([*verified.blocks, None]):
        while read is not None and read[0] <= index:
            results.append(float(live(read[1])))
            if not results[-1] == read[2]:  # (NaN: not as assumed either)
                yield from _replanned(machine, program, start, interp, results,
                                      verified.blocks[:index])
                return
            read = next(reads, None)
        if block is not None:
            yield block


def _replanned(machine: Machine, program, start, interp: dict, results: List[float],
               sent: List[Block]) -> Iterator[Block]:
    """The program planned again with its waits' results so far (then the live ones),
    checked again as it goes, from the block after ``sent`` (the blocks it gave
    before the wait that ended otherwise than assumed: it gives them again)."""
    known = list(results)
    live = interp["wait_result"]

    def result(wait: tuple) -> float:
        return known.pop(0) if known else live(wait)
    blocks = _planned_again(machine, program, start, {**interp, "wait_result": result},
                            recheck=True)
    for before in sent:
        again = next(blocks, None)
        if again is None or not np.array_equal(again.t, before.t):
            from .hal.values import HalError  # (what stops a run mid-way: its abort)
            raise HalError("the program planned again after a wait gave other samples "
                           "before it than its check did")
    yield from blocks


def _rechecked(machine: Machine, items: Iterable) -> Iterator:
    report = Report()
    try:
        for item in _verified_items(machine, items, report):
            if report.worst:
                raise Unverified(report.violations())
            yield item
    except _Hopeless:
        raise Unverified(report.violations()) from None
