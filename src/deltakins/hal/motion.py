"""The motion module (LinuxCNC's motmod), fed by the planner's trajectory.

``loadrt [EMCMOT]EMCMOT`` in a .hal file makes it; its function ``motion-controller``,
added to the servo thread, puts the next servo sample of the trajectory on the pins
each period, LinuxCNC 2.9's names, types and directions:

* ``joint.N.pos-cmd``, ``joint.N.motor-pos-cmd`` (deg; N = 0..3, 3 is the A axis),
  ``joint.N.motor-pos-fb`` (in, from the drives), ``joint.N.f-error``,
  ``joint.N.f-error-lim``, ``joint.N.f-errored``, ``joint.N.amp-enable-out``;
* ``axis.x.pos-cmd`` .. ``axis.a.pos-cmd`` (the commanded tool point),
  ``motion.program-line``, ``motion.current-vel``, ``motion.in-position``,
  ``motion.enable`` (in);
* ``motion.digital-out-NN`` (M62-M65), ``motion.digital-in-NN`` (M66 P),
  ``motion.analog-out-NN`` (M67/M68), ``motion.analog-in-NN`` (M66 E), NN below
  num_dio / num_aio; ``motion.misc-error-NN`` (in: TRUE aborts the program, as it
  turns LinuxCNC's machine off), NN below num_misc_error;
* ``spindle.M.*`` (M below num_spindles; M3/M4/M5 and S drive spindle 0):
  ``on``, ``forward``, ``reverse``, ``brake`` (FALSE as motmod is loaded, TRUE once the
  threads start, as LinuxCNC's once the machine is on, and after M5; an S word or
  M3/M4 releases it),
  ``speed-out`` (rpm, negative for M4),
  ``speed-out-abs``, ``speed-out-rps``, ``speed-out-rps-abs``, ``speed-cmd-rps``
  (rev/s); ``amp-fault-in`` (in: TRUE aborts the program).  LinuxCNC's other
  spindle pins exist with its types (``at-speed``, ``inhibit``, ``index-enable``,
  ``revs``, ``speed-in``, ``orient``, ``orient-angle``, ``orient-mode``,
  ``orient-fault``, ``is-oriented``, ``locked``) so that its HAL files can net them,
  but motion does not act on them: there is no spindle-synchronised motion, no
  orient (M19), and the vacuum needs no at-speed.

Module arguments, as motmod's (``loadrt motmod num_dio=8 ...``; C integers, 0x hex
too; LinuxCNC's bounds and words): ``num_joints=`` 1-16 (default: the run's 4),
``num_dio=`` and ``num_aio=`` 1-64 (default 4; 0 is the default, as LinuxCNC takes
it), ``num_spindles=`` 0-8 (default 1; 0: no spindle pins, and M3/M4/M5 abort),
``num_misc_error=`` 0-64, ``servo_period_nsec=`` and ``base_period_nsec=``: motmod
makes LinuxCNC's threads, ``servo-thread`` (default 1 ms, as LinuxCNC 2.9's motmod makes
it when given no period) and, for a base period > 0, ``base-thread``; ``traj_period_nsec=``, ``base_thread_fp=`` and
``key=`` are taken and mean nothing here; ``unlock_joints_mask=`` and
``num_extrajoints=`` only as 0.  Any other argument is refused.

motion-controller is C (csrc/hal/components/dk_motion.c), so that a servo thread of C functions runs
its ticks without Python.  Python feeds it the trajectory a block at a time: the C
function asks for the next block when it has used up the current one, for its trace
to be emptied when it is full, and for the events due when the next sample reaches
an event's time (it fails before changing anything, the HAL's retry runs this
module's loader, and the tick runs again).  The trace is a row per tick that
commanded a sample or held for a wait: what was commanded and what came back
(``trace()``), or, with a ``sink``, handed to it chunk by chunk as it is made
(memory stays bounded).

Events (the planner's Block.events, planned times on the trajectory's clock): each
takes effect at the first servo sample whose planned time is at or after its own,
before that sample is commanded (with no sample left, at the next tick), in order;
:attr:`Motion.events` lists them as applied, with the time they took effect.
Kinds: ``output`` (index, on, "motion"|"aux"), ``analog`` (index, value, ...),
``spindle`` (on, direction 1 M3 / -1 M4 / 0 M5, speed rpm), ``spindle-speed``
(speed), ``coolant`` ("mist"|"flood", on: ``iocontrol.0.coolant-mist`` /
``coolant-flood`` of LinuxCNC's io, which must be loaded, ``loadusr io``: an M7 with
no io aborts, as LinuxCNC does not run without its io), ``wait`` (index, analog, mode,
timeout: M66), ``dwell``, ``stop`` (recorded).  :attr:`Motion.switches` lists the
outputs they switched (a digital or analog output, the spindle on, off or reversed,
a coolant), what a run counts as its outputs switched.

Waits (M66): the program holds at a stop (the joints hold, a trace row per servo
period) until the input's condition (P digital: L0 at once, L1 a rise, L2 a fall,
L3 high, L4 low; E analog: L0 only) or the timeout Q (whole servo periods); every
later sample and event is then that much later.  No block after the wait is asked
for until it is over, so that the interpreter, which reads #5399 when the planner
asks it for the next line, reads its result: :attr:`Motion.wait_result` (the input's
value, 0/1 or the analog value, or -1 on the timeout, as LinuxCNC's #5399), with
:attr:`Motion.waits` (waits over) and :attr:`Motion.wait_log`.  A wait that would
hold past the HAL's time limit (Hal.max_time) aborts the program.

Faults (the program aborts, :attr:`Motion.aborted` says why, and :meth:`Hal.faults`
lists it): a joint's motor-pos-fb that is not finite, whether or not following errors
are checked (a NaN compares false with every limit); a planned sample that is not
finite, before any of it reaches a pin or the trace; an event motion cannot apply (a
value that is not finite, an output or input it does not have, an unknown coolant);
an analog input that is not finite when a wait reads it.
"""
from __future__ import annotations

import collections
import math
import numbers
from typing import Callable, Deque, Dict, Iterator, List, NamedTuple, Optional, Tuple

import numpy as np

from .._hal import ffi, lib
from .core import (BIT, FLOAT, IN, IO, OUT, S32, Component, Hal, HalError, c_integer,
                   show_number)
from ..records import record

AXES = ("x", "y", "z", "a", "b", "c", "u", "v", "w")  # axis.L.* (LinuxCNC's nine)
DEFAULT_DIO = DEFAULT_AIO = 4  # motmod's num_dio, num_aio when not given
OUTPUTS = DEFAULT_DIO          # (the digital outputs of a motion module loaded plainly)
MAX_DIO, MAX_AIO = 64, 64      # LinuxCNC's EMCMOT_MAX_DIO, EMCMOT_MAX_AIO
MAX_SPINDLES, MAX_MISC_ERRORS = 8, 64
TRACE_ROWS = 4096  # rows of the C trace between two drains into Python (~0.5 MB)
INT64_MAX = 2**63 - 1

_JOINT_PINS = (("pos-cmd", FLOAT, OUT), ("motor-pos-cmd", FLOAT, OUT),
               ("motor-pos-fb", FLOAT, IN), ("f-error", FLOAT, OUT),
               ("amp-enable-out", BIT, OUT), ("f-error-lim", FLOAT, OUT),
               ("f-errored", BIT, OUT))
# LinuxCNC's spindle.M.* pins: (name, type, direction); the first group motion drives
SPINDLE_OUTPUTS = (("on", BIT, OUT), ("forward", BIT, OUT), ("reverse", BIT, OUT),
                   ("brake", BIT, OUT), ("speed-out", FLOAT, OUT),
                   ("speed-out-abs", FLOAT, OUT), ("speed-out-rps", FLOAT, OUT),
                   ("speed-out-rps-abs", FLOAT, OUT), ("speed-cmd-rps", FLOAT, OUT))
SPINDLE_OTHERS = (("amp-fault-in", BIT, IN), ("at-speed", BIT, IN), ("inhibit", BIT, IN),
                  ("index-enable", BIT, IO), ("is-oriented", BIT, IN), ("locked", BIT, OUT),
                  ("orient", BIT, OUT), ("orient-angle", FLOAT, OUT),
                  ("orient-fault", S32, IN), ("orient-mode", S32, OUT), ("revs", FLOAT, IN),
                  ("speed-in", FLOAT, IN))
_S32 = (-2**31, 2**31 - 1)
# the columns of a sample, as DK_MOTION_BAD_SAMPLE's abort_joint numbers them
def _sample_column(column: int, width: int) -> str:
    if column == lib.DK_MOTION_SAMPLE_TIME:
        return "its time"
    if 0 <= column < width:
        return AXES[column]
    if width <= column < width + 3:
        return f"joint {column - width}"
    return f"column {column}"
MAX_JOINTS = 16  # LinuxCNC's EMCMOT_MAX_JOINTS
WAIT_MODES = {0: "immediate", 1: "rise", 2: "fall", 3: "high", 4: "low"}
COOLANTS = {"mist": "iocontrol.0.coolant-mist", "flood": "iocontrol.0.coolant-flood"}
# a timeout this long or longer is none (the HAL's time limit ends it): 2**62 ns, 146 years
_FOREVER_NS = 2**62
#: motion's aborts that are faults of the HAL (a value not finite, an event or input it
#: cannot act on)
_HAL_FAULTS = frozenset((lib.DK_MOTION_NONFINITE_FB, lib.DK_MOTION_BAD_SAMPLE,
                         lib.DK_MOTION_BAD_EVENT, lib.DK_MOTION_BAD_INPUT))

Chunk = Tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]


# -- motmod's module arguments ------------------------------------------------------------

@record(frozen=True)
class MotmodArgs:
    """``loadrt motmod``'s arguments, read and checked as LinuxCNC's motmod does."""
    num_joints: Optional[int] = None   # None: the caller's default
    num_dio: int = DEFAULT_DIO
    num_aio: int = DEFAULT_AIO
    num_spindles: int = 1
    num_misc_error: int = 0
    servo_period_nsec: Optional[int] = None
    base_period_nsec: Optional[int] = None


_RANGES = {"num_joints": (1, MAX_JOINTS), "num_dio": (1, MAX_DIO), "num_aio": (1, MAX_AIO),
           "num_spindles": (0, MAX_SPINDLES), "num_misc_error": (0, MAX_MISC_ERRORS)}
_IGNORED = ("traj_period_nsec", "base_thread_fp", "key")
_ZERO_ONLY = {"unlock_joints_mask": "joint unlocking (joint.N.unlock pins)",
              "num_extrajoints": "extra joints"}


def parse_args(options: Optional[Dict[str, str]]) -> MotmodArgs:
    """The arguments of ``loadrt motmod WORD=VALUE...`` (HalError, in LinuxCNC's words
    where it has them, for one it refuses)."""
    values: Dict[str, int] = {}
    for key, text in (options or {}).items():
        if key not in _RANGES and key not in _IGNORED and key not in _ZERO_ONLY \
                and key not in ("servo_period_nsec", "base_period_nsec"):
            raise HalError(f"motmod: Unknown parameter `{key}={text}'")
        try:
            values[key] = c_integer(text)
        except ValueError:
            raise HalError(f"motmod: `{text}' invalid for parameter `{key}={text}'") from None
    for key, (lo, hi) in _RANGES.items():
        if key in ("num_dio", "num_aio") and values.get(key) == 0:
            continue  # LinuxCNC takes 0 for the default
        if key in values and not lo <= values[key] <= hi:
            raise HalError(f"motmod: MOTION: {key} is {values[key]}, must be between {lo} "
                           f"and {hi}")
    for key, what in _ZERO_ONLY.items():
        if values.get(key, 0) != 0:
            raise HalError(f"motmod: {key}={values[key]}: deltakins' motion has no {what}")
    for key in ("servo_period_nsec", "base_period_nsec"):
        if key in values and values[key] < 0:
            raise HalError(f"motmod: {key}={values[key]}: a period in ns is >= 0")
    if values.get("servo_period_nsec") == 0:
        raise HalError("motmod: servo_period_nsec=0: the servo thread needs a period")
    return MotmodArgs(
        num_joints=values.get("num_joints"),
        num_dio=values.get("num_dio") or DEFAULT_DIO,  # 0: the default, as LinuxCNC
        num_aio=values.get("num_aio") or DEFAULT_AIO,
        num_spindles=values.get("num_spindles", 1),
        num_misc_error=values.get("num_misc_error", 0),
        servo_period_nsec=values.get("servo_period_nsec"),
        base_period_nsec=values.get("base_period_nsec"))


def motmod_args(ini) -> MotmodArgs:
    """The arguments [EMCMOT]EMCMOT gives motmod (``EMCMOT = motmod num_dio=8``), for
    a caller that needs num_dio/num_aio before the HAL is made (HalError for bad
    ones).  A HAL file may give motmod other arguments on its loadrt line: the motion
    module a run makes (:attr:`Motion.num_dio`) is the one that counts."""
    words = (ini.get("EMCMOT", "EMCMOT") or "motmod").split()[1:]
    options: Dict[str, str] = {}
    for w in words:
        key, eq, value = w.partition("=")
        if not eq or not key:
            raise HalError(f"motmod: argument '{w}' is not NAME=VALUE")
        options[key] = value.strip('"')
    return parse_args(options)


# -- what motion records -----------------------------------------------------------------

# (NamedTuple's call form: its class form compiles each string annotation at start-up)
Switch = NamedTuple("Switch", [("time", float), ("pin", str), ("value", object),
                               ("event", object)])
Switch.__doc__ = """An output an event switched: when (s, the trajectory's clock), the pin (its
    main one: the spindle's on, forward or reverse), its new value, the event."""


@record
class WaitRecord:
    """A wait (M66) as it went: its event, when it started (s), how long it held the
    program (s, whole servo periods) and its result (#5399), once it is over."""
    event: object
    start: float
    duration: Optional[float] = None
    result: Optional[float] = None
    timed_out: Optional[bool] = None


class _BadEvent(Exception):
    """An event motion cannot apply: the words of why."""


def _recorded(event, time: float):
    """The event as applied: the planner's, with the time it took effect."""
    return type(event)(time, event.kind, event.source, tuple(event.detail))


class Motion:
    def __init__(self, hal: Hal, blocks: Iterator, joints: int = 4,
                 ferror: Optional[List[Tuple[float, float, float]]] = None,
                 record: bool = True, trace_capacity: int = TRACE_ROWS,
                 sink: Optional[Callable[..., None]] = None,
                 options: Optional[Dict[str, str]] = None, axes: int = 4):
        """``ferror``: per joint (FERROR, MIN_FERROR, MAX_VELOCITY) as LinuxCNC's INI has
        them, finite and >= 0; a following error beyond the limit aborts the program
        (None: unchecked).  ``record``: keep the trace (``trace()``); ``trace_capacity``:
        its rows in C between two drains into Python.  ``sink``: called with every
        chunk of the trace as it is drained, in order, ``sink(t, cmd, fb, point,
        line)`` (arrays as trace() returns them), which then keeps none of it; the
        last rows reach it with :meth:`flush`.  ``axes``: the width of the blocks'
        points (x y z a, then b c u v w: 4 to 9), joint n >= 3 taking coordinate n.  ``options``: motmod's module
        arguments (text, as ``loadrt`` gives them); None: those of the ``loadrt``
        line that is loading it (Hal.module_options), or none."""
        # loaded by a HAL file's loadrt line: LinuxCNC's motmod, which always makes its
        # servo thread; made from Python (options given, or no loadrt): the caller's threads
        loadrt = options is None and getattr(hal, "module_options", None) is not None
        if options is None:
            options = getattr(hal, "module_options", None) or {}
        args = parse_args(options)
        if args.num_joints is not None:
            joints = args.num_joints
        if isinstance(joints, bool) or not isinstance(joints, numbers.Integral) \
                or not 0 <= joints <= MAX_JOINTS:
            raise HalError(f"motmod: {joints!r} joints (0 to {MAX_JOINTS})")
        if ferror is not None and len(ferror) < joints:
            raise HalError(f"motmod: following-error limits for {len(ferror)} joints, "
                           f"not {joints}")
        for n in range(joints if ferror is not None else 0):
            for what, v in zip(("FERROR", "MIN_FERROR", "MAX_VELOCITY"), ferror[n]):
                if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                    raise HalError(f"motmod: joint {n}'s {what} {v!r}: a number >= 0 is needed")
        if isinstance(trace_capacity, bool) or not isinstance(trace_capacity, int) \
                or not 1 <= trace_capacity <= 1 << 24:
            raise HalError(f"motmod: a trace of {trace_capacity!r} rows (1 to {1 << 24})")
        if isinstance(axes, bool) or not isinstance(axes, numbers.Integral) or not \
                lib.DK_MOTION_MIN_AXES <= axes <= lib.DK_MOTION_AXES:
            raise HalError(f"motmod: points of {axes!r} coordinates "
                           f"({lib.DK_MOTION_MIN_AXES} to {lib.DK_MOTION_AXES})")
        if sink is not None and not callable(sink):
            raise HalError(f"motmod: the trace's sink {sink!r} is not callable")
        self.sink = sink
        self.hal = hal
        self.args = args
        self.num_dio, self.num_aio = args.num_dio, args.num_aio
        self.num_spindles, self.num_misc_error = args.num_spindles, args.num_misc_error
        self.comp = c = Component(hal, "motmod", prefix="")
        self.ferror = ferror
        self.joints = joints = int(joints)
        self._cjoints = ffi.new("dk_motion_joint[]", max(joints, 1))
        self._c = m = ffi.new("dk_motion *")
        m.n_joints, m.joints = joints, self._cjoints
        self.axes = m.n_axes = int(axes)
        m.time_limit_ns = INT64_MAX
        self._make_threads(args, always=loadrt)
        for n in range(joints):
            j = self._cjoints + n
            for name, kind, d in _JOINT_PINS:
                c.newpin(f"joint.{n}.{name}", kind, d, ffi.addressof(j, name.replace("-", "_")))
            if ferror is not None:
                j.ferror, j.min_ferror, j.max_velocity = ferror[n]
        m.check_ferror = ferror is not None
        for k, a in enumerate(AXES):
            c.newpin(f"axis.{a}.pos-cmd", FLOAT, OUT, m.axis + k)
        c.newpin("motion.program-line", S32, OUT, ffi.addressof(m, "program_line"))
        c.newpin("motion.current-vel", FLOAT, OUT, ffi.addressof(m, "current_vel"))
        c.newpin("motion.in-position", BIT, OUT, ffi.addressof(m, "in_position"))
        c.newpin("motion.enable", BIT, IN, ffi.addressof(m, "enable")).value = True
        self._make_io_pins()
        self._make_spindle_pins()
        # the trace's C buffer, emptied into _chunks whenever it is full and by trace()
        w = self.axes
        self._trace = (np.zeros(trace_capacity), np.zeros((trace_capacity, w)),
                       np.zeros((trace_capacity, w)), np.zeros((trace_capacity, w)),
                       np.zeros(trace_capacity, np.int32))
        m.trace_t, m.trace_cmd, m.trace_fb, m.trace_point = (
            ffi.from_buffer("double[]", a) for a in self._trace[:4])
        m.trace_line = ffi.from_buffer("int32_t[]", self._trace[4])
        m.trace_capacity, m.record = trace_capacity, record
        self._chunks: list = []
        self._function = c.export_c("motion-controller", "dk_motion_funct", m,
                                    explain=self._why, retry=self._retry)
        # LinuxCNC's motmod has it too (its configs addf it before motion-controller):
        # there it takes task's commands; here the planner feeds motion-controller
        c.export_c("motion-command-handler", "dk_hal_nothing_funct", m)
        c.ready()
        self.pins = c.pins
        self._blocks = blocks
        self._block = None  # the block in C, and its arrays (alive while C reads them)
        self._arrays: tuple = ()
        self._pending: Deque = collections.deque()  # events loaded, not yet applied
        self.events: List = []
        self.switches: List[Switch] = []
        self.wait_log: List[WaitRecord] = []
        self._bad_event: Optional[str] = None
        self._io = None  # LinuxCNC's io (hal.iocontrol), found at the first tick
        self._started = False
        # the commanded direction (M3 1, M4 -1, M5 0) and speed; it turns (on) while both
        # are nonzero, as LinuxCNC's motion sets spindle.0.on (M3 S0: not on)
        self._spindle = {"on": False, "command": 0, "direction": 0, "speed": 0.0, "brake": True}
        hal.add_fault_source(self._faults)
        hal.start_hooks.append(self._machine_on)
        hal.motion = self

    def _machine_on(self) -> None:
        """The threads start: the machine is on, LinuxCNC's brake on (it is off as
        motmod is loaded)."""
        if not self._started:
            for s in range(self.num_spindles):
                self.comp.pins[f"spindle.{s}.brake"].value = self._spindle["brake"]

    def _make_threads(self, args: MotmodArgs, always: bool) -> None:
        """LinuxCNC's motmod makes servo-thread (1 ms where no period is given) and
        base-thread for a base period; ``always`` False (made from Python): only where
        a period is given, the caller making its threads."""
        if not always and args.servo_period_nsec is None and args.base_period_nsec is None:
            return
        base = args.base_period_nsec or 0
        servo = args.servo_period_nsec if args.servo_period_nsec is not None else 1_000_000
        if base > servo:
            raise HalError(f"motmod: base_period_nsec={base} is longer than the servo period "
                           f"{servo} ns")
        if base > 0:
            self.hal.newthread("base-thread", base)
        self.hal.newthread("servo-thread", servo)

    def _make_io_pins(self) -> None:
        """motion.digital-in/out-NN, analog-in/out-NN, misc-error-NN; the C reads the
        inputs (the spindles' amp-fault-in pins follow the misc errors in its array)."""
        c, m = self.comp, self._c
        self._din = ffi.new("_Bool *[]", self.num_dio)
        self._ain = ffi.new("double *[]", self.num_aio)
        self._misc = ffi.new("_Bool *[]", self.num_misc_error + self.num_spindles)
        for k in range(self.num_dio):
            c.newpin(f"motion.digital-in-{k:02d}", BIT, IN, self._din + k)
            c.newpin(f"motion.digital-out-{k:02d}", BIT, OUT)
        for k in range(self.num_aio):
            c.newpin(f"motion.analog-in-{k:02d}", FLOAT, IN, self._ain + k)
            c.newpin(f"motion.analog-out-{k:02d}", FLOAT, OUT)
        for k in range(self.num_misc_error):
            c.newpin(f"motion.misc-error-{k:02d}", BIT, IN, self._misc + k)
        m.n_din, m.din = self.num_dio, self._din
        m.n_ain, m.ain = self.num_aio, self._ain
        m.n_misc, m.misc = self.num_misc_error + self.num_spindles, self._misc

    def _make_spindle_pins(self) -> None:
        c = self.comp
        for s in range(self.num_spindles):
            for name, kind, d in SPINDLE_OUTPUTS:
                c.newpin(f"spindle.{s}.{name}", kind, d)
            for name, kind, d in SPINDLE_OTHERS:
                slot = self._misc + self.num_misc_error + s if name == "amp-fault-in" else None
                c.newpin(f"spindle.{s}.{name}", kind, d, slot)
            # at-speed reads TRUE until something drives it; the brake is off until
            # the machine is on (the threads start), as LinuxCNC's motmod has them
            c.pins[f"spindle.{s}.at-speed"].value = True

    # -- the C state -----------------------------------------------------------------

    def feed(self, blocks: Iterator, sink: Optional[Callable[..., None]] = None) -> None:
        """The trajectory to follow, and where its trace goes (see __init__), given
        after the module was loaded (a HAL wired before its program was planned);
        refused once motion has started."""
        if self._started or self._block is not None:
            raise HalError("motmod: the trajectory is given before motion starts")
        if sink is not None and not callable(sink):
            raise HalError(f"motmod: the trace's sink {sink!r} is not callable")
        self._blocks, self.sink = blocks, sink

    @property
    def done(self) -> bool:
        """The program is over: ended, or aborted."""
        return bool(self._c.done)

    @done.setter
    def done(self, value: bool) -> None:
        self._c.done = bool(value)

    @property
    def time(self) -> float:
        """s: the time of the last sample commanded (or tick held)."""
        return self._c.time

    @property
    def last(self) -> Optional[List[float]]:
        """The last point commanded (x, y, z, a, ...: ``axes`` wide), None before the
        first."""
        return list(self._c.last)[:self.axes] if self._c.has_last else None

    @property
    def max_ferror(self) -> np.ndarray:
        """The largest |following error| of each joint so far, deg."""
        return np.array([self._cjoints[n].max_ferror for n in range(self.joints)])

    @property
    def waiting(self) -> bool:
        """A wait (M66) holds the program now."""
        return bool(self._c.wait.active)

    @property
    def waits(self) -> int:
        """Waits that are over."""
        return int(self._c.waits)

    @property
    def wait_result(self) -> Optional[float]:
        """The last wait's result, what LinuxCNC puts in #5399: the input's value when
        it ended (digital 0.0 or 1.0, the analog value), or -1.0 on its timeout; None
        before the first wait is over."""
        return float(self._c.wait.result) if self._c.waits else None

    @property
    def wait_time(self) -> float:
        """s: how long the last wait held the program (0 before any)."""
        return self._c.last_wait_ns * 1e-9

    @property
    def waited(self) -> float:
        """s: how long every wait held the program, in all (what later samples and
        events are shifted by)."""
        return self._c.held_ns * 1e-9

    @property
    def aborted(self) -> Optional[str]:
        """Why the program stopped early (None: it has not)."""
        m = self._c
        at = f"at t = {m.abort_time:.3f} s"
        if m.abort == lib.DK_MOTION_ENABLE_LOST:
            return f"motion.enable went false {at}"
        if m.abort == lib.DK_MOTION_FERROR:
            return (f"joint {m.abort_joint} following error: {_deg(m.abort_ferror)} deg, beyond its "
                    f"limit {_deg(m.abort_limit)} deg, {at}")
        if m.abort == lib.DK_MOTION_NONFINITE_FB:
            n = m.abort_joint
            return (f"joint {n} feedback (joint.{n}.motor-pos-fb) is {show_number(m.abort_value)} "
                    f"{at}")
        if m.abort == lib.DK_MOTION_BAD_SAMPLE:
            what = _sample_column(m.abort_joint, self.axes)
            return (f"the planned sample after t = {m.abort_time:.3f} s (program line "
                    f"{m.abort_line}) has {what} = {show_number(m.abort_value)}: not commanded")
        if m.abort == lib.DK_MOTION_BAD_EVENT:
            return self._bad_event
        if m.abort == lib.DK_MOTION_ESTOP:
            return (f"E-stop: iocontrol.0.emc-enable-in is FALSE {at} (LinuxCNC's machine "
                    "goes off; its configs loop iocontrol.0.user-enable-out to it)")
        if m.abort == lib.DK_MOTION_MISC_ERROR:
            k = m.abort_joint
            pin = (f"motion.misc-error-{k:02d}" if k < self.num_misc_error
                   else f"spindle.{k - self.num_misc_error}.amp-fault-in")
            return f"{pin} is TRUE {at}: the machine goes off"
        if m.abort == lib.DK_MOTION_WAIT_LIMIT:
            record = self._sync_waits() or (self.wait_log[-1] if self.wait_log else None)
            what = _wait_words(record.event) if record is not None else "a wait"
            limit = self.hal.max_time
            return (f"{what} held the program from t = {record.start if record else 0:.3f} s "
                    f"to t = {m.abort_time:.3f} s, the HAL's time limit being "
                    f"{limit if limit is not None else math.inf:g} s (Hal.max_time): its input "
                    "never came")
        if m.abort == lib.DK_MOTION_BAD_INPUT:
            record = self.wait_log[-1] if self.wait_log else None
            what = _wait_words(record.event) if record is not None else "a wait"
            return (f"motion.analog-in-{m.abort_joint:02d} is {show_number(m.abort_value)} "
                    f"{at}, when {what} read it: no value for #5399")
        return None

    def _faults(self) -> List[Tuple[int, str]]:
        """The abort as a fault of the HAL, when it is one (a value not finite, an
        event or input motion cannot act on)."""
        if self._c.abort in _HAL_FAULTS:
            return [(int(round(self._c.abort_time * 1e9)), self.aborted)]
        return []

    @property
    def recording(self) -> bool:
        """Ticks that command a sample add a row to the trace."""
        return bool(self._c.record)

    @recording.setter
    def recording(self, value: bool) -> None:
        self._c.record = bool(value)

    # -- running -----------------------------------------------------------------------

    def tick(self, period: int) -> None:
        """motion-controller once, at the HAL's time."""
        self._function.run(period)

    def trace(self) -> Chunk:
        """The rows recorded so far: (t[n], cmd[n, W], fb[n, W], point[n, W], line[n]),
        W the points' width (``axes``): the sample's time, joint.N.pos-cmd and
        joint.N.motor-pos-fb of joints 0 to W - 1 (NaN for a joint the module does not
        have), axis.x.pos-cmd.. (x y z a ...) and program-line, as
        the pins were at the end of the tick (a feedback looped back to motor-pos-cmd
        reads the new command).  With a sink: only the rows not yet passed to it
        (they stay to be passed, in order)."""
        if self.sink is not None:
            n = self._c.trace_len
            return tuple(a[:n].copy() for a in self._trace)  # type: ignore[return-value]
        self._drain()
        if len(self._chunks) != 1:
            parts = self._chunks or [tuple(a[:0].copy() for a in self._trace)]
            self._chunks = [tuple(np.concatenate(column) for column in zip(*parts))]
        return tuple(a.copy() for a in self._chunks[0])  # type: ignore[return-value]

    def flush(self) -> None:
        """The rows in C to the sink now (without one: into the kept trace)."""
        self._drain()
        self._sync_waits()

    def _drain(self) -> None:
        m = self._c
        if m.trace_len:
            chunk = tuple(a[:m.trace_len].copy() for a in self._trace)
            m.trace_len = 0  # first: a sink that fails does not get these rows twice
            if self.sink is not None:
                self.sink(*chunk)
            else:
                self._chunks.append(chunk)

    def _retry(self, status: int) -> bool:
        if not self._started:
            self._start()
        self._sync_waits()
        if status == -lib.DK_MOTION_STARVED:
            self._next_block()
            return True
        if status == -lib.DK_MOTION_TRACE_FULL:
            self._drain()
            return True
        if status == -lib.DK_MOTION_EVENT:
            self._apply_due()
            return True
        return False

    def _why(self, status: int) -> str:
        return f"bad motion state (status {status})"

    def _start(self) -> None:
        """At the first tick: LinuxCNC's io, if the HAL has one (its E-stop input
        then stops the machine; its coolant pins are M7/M8/M9's)."""
        self._started = True
        self._io = getattr(self.hal, "iocontrol", None)
        if self._io is not None:
            self._c.estop = self._io.estop_slot

    def _next_block(self) -> None:
        """The next block into C, its events queued, or the end of the program when
        there is none.  Blocks without samples are passed over to the next one, but
        never past a wait: what comes after it is asked for once it is over."""
        m = self._c
        while True:
            if any(e.kind == "wait" for e in self._pending):
                self._set_block(None)
                break
            try:
                b = next(self._blocks)
            except StopIteration:
                m.ended = True
                self._set_block(None)
                break
            self._pending.extend(b.events)
            if self._set_block(b):
                break
        self._next_event()

    def _set_block(self, b) -> int:
        """b's samples into C (None: none); returns how many."""
        m = self._c
        if b is None:
            self._block, self._arrays = None, ()
            m.n_samples, m.next_sample = 0, 0
            return 0
        # C's layout: float64 rows, x y z a ... (W) and joints 0-2 (joint n >= 3 is the
        # point's coordinate n)
        w = self.axes
        t = np.ascontiguousarray(b.t, dtype=np.float64)
        points = np.asarray(b.points, dtype=np.float64)
        if points.ndim == 2 and 4 <= points.shape[1] < w:  # a block of fewer extra axes
            points = np.pad(points, ((0, 0), (0, w - points.shape[1])))
        points = np.ascontiguousarray(points[:, :w] if points.ndim == 2 else points)
        joints = np.ascontiguousarray(np.asarray(b.joints, dtype=np.float64)[:, :3])
        lines = np.asarray(b.lines)
        if lines.dtype.kind not in "iub" and len(lines) and not (
                np.isfinite(lines).all() and (lines == np.round(lines)).all()):
            raise HalError("motion.program-line: a block's line numbers are not whole numbers")
        if t.ndim != 1 or points.ndim != 2 or points.shape[1] < w or joints.shape[1] < 3:
            raise HalError(f"motmod: a block of t {t.shape}, points {points.shape}, joints "
                           f"{joints.shape}: samples need x y z a and joints 0-2")
        if len(lines) and (lines.min() < _S32[0] or lines.max() > _S32[1]):
            raise HalError(f"motion.program-line: line {lines.max()} out of range for s32")
        lines = np.ascontiguousarray(lines, dtype=np.int32)
        n = min(len(t), len(points), len(joints), len(lines))
        self._block, self._arrays = b, (t, points, joints, lines)
        m.t, m.points, m.joint_samples = (ffi.from_buffer("double[]", a) for a in (t, points, joints))
        m.lines = ffi.from_buffer("int32_t[]", lines)
        m.n_samples, m.next_sample = n, 0
        return n

    def _next_event(self) -> None:
        """C's view of the queue: whether an event is pending, and its planned time (an
        event whose time is not a number is due at once: it is refused as it comes)."""
        m = self._c
        m.has_event = bool(self._pending)
        if self._pending:
            t = self._pending[0].time
            ok = isinstance(t, numbers.Real) and not isinstance(t, bool) and math.isfinite(t)
            m.next_event = float(t) if ok else -math.inf

    def _apply_due(self) -> None:
        """The events due at this tick (those at or before the next sample's planned
        time; with no sample, all), in order, up to a wait that starts."""
        m = self._c
        at = m.event_time
        if not math.isfinite(at):
            # the sample itself is not finite: it aborts the program as it is commanded
            m.has_event = False
            return
        sample = m.next_sample < m.n_samples
        planned = m.t[m.next_sample] if sample else math.inf
        while self._pending and not m.done and not m.wait.active:
            e = self._pending[0]
            t = e.time
            if sample and isinstance(t, numbers.Real) and math.isfinite(t) and t > planned:
                break
            self._pending.popleft()
            self._apply(e, at)
        self._next_event()

    def _apply(self, e, at: float) -> None:
        handler = _HANDLERS.get(e.kind, Motion._note)
        try:
            t = e.time
            if isinstance(t, bool) or not isinstance(t, numbers.Real) or not math.isfinite(t):
                raise _BadEvent(f"its time is {t!r}, not a number of seconds")
            handler(self, e, at)
        except _BadEvent as exc:
            self._refuse(e, str(exc))
            return
        self.events.append(_recorded(e, at))

    def _refuse(self, e, why: str) -> None:
        m = self._c
        where = _where(e)
        self._bad_event = f"{where}the {e.kind} event at t = {m.event_time:.3f} s: {why}: not applied"
        m.abort = lib.DK_MOTION_BAD_EVENT
        m.abort_time = m.time
        m.done = True

    # -- the events ----------------------------------------------------------------------

    def _note(self, e, at: float) -> None:
        """dwell, stop and the others: nothing to switch (the planner timed them)."""

    def _switched(self, at: float, pin: str, value, e) -> None:
        self.switches.append(Switch(at, pin, value, _recorded(e, at)))

    def _output(self, e, at: float) -> None:
        index, on = _detail(e, 2)[:2]
        index = _index(index, self.num_dio, "num_dio", "digital output", "motion.digital-out")
        pin = f"motion.digital-out-{index:02d}"
        self.pins[pin].value = bool(on)
        self._switched(at, pin, bool(on), e)

    def _analog(self, e, at: float) -> None:
        index, value = _detail(e, 2)[:2]
        index = _index(index, self.num_aio, "num_aio", "analog output", "motion.analog-out")
        value = _finite(value, "its value")
        pin = f"motion.analog-out-{index:02d}"
        self.pins[pin].value = value
        self._switched(at, pin, value, e)

    def _spindle_event(self, e, at: float) -> None:
        on, direction, speed = _detail(e, 3)[:3]
        self._has_spindle()
        if direction not in (-1, 0, 1) or isinstance(direction, float) and not direction.is_integer():
            raise _BadEvent(f"direction {direction!r} (1 M3, -1 M4, 0 M5)")
        speed = _speed(speed)
        command = int(direction) if on else 0
        self._spindle.update(command=command, speed=speed, brake=not command)
        self._spindle_changed(e, at)

    def _spindle_speed(self, e, at: float) -> None:
        """S: the speed, and the brake off even with the spindle off (LinuxCNC 2.9's
        motion releases it on every speed command: seen in its own session)."""
        (speed,) = _detail(e, 1)[:1]
        self._has_spindle()
        self._spindle.update(speed=_speed(speed), brake=False)
        self._spindle_changed(e, at)

    def _spindle_changed(self, e, at: float) -> None:
        """The pins from the command and the speed: on (and forward or reverse) while
        both are nonzero (LinuxCNC 2.9: M3 S0 leaves spindle.0.on false, an S after it
        turns it on: seen in its own session); the switches recorded."""
        s = self._spindle
        before = (s["on"], s["direction"])
        running = s["command"] != 0 and s["speed"] != 0
        s.update(on=running, direction=s["command"] if running else 0)
        self._set_spindle()
        if before[0] != running:
            self._switched(at, "spindle.0.on", running, e)
        elif running and before[1] != s["direction"]:
            pin = "spindle.0.forward" if s["direction"] > 0 else "spindle.0.reverse"
            self._switched(at, pin, True, e)

    def _stop(self, e, at: float) -> None:
        """The program's end (M2, M30) turns the coolant off, as LinuxCNC's task does
        (the interpreter stops the spindle itself)."""
        if tuple(e.detail[:1]) != ("end",) or self._io is None:
            return
        for pin in COOLANTS.values():
            if pin in self.hal.pins and self.hal.pins[pin].value:
                self.hal.pins[pin].value = False
                self._switched(at, pin, False, e)

    def _has_spindle(self) -> None:
        if self.num_spindles < 1:
            raise _BadEvent("motion has no spindle (num_spindles=0): no spindle.0.* pins")

    def _set_spindle(self) -> None:
        """spindle.0.* from the spindle's state, as LinuxCNC's motion sets them: off,
        every speed 0 (the brake on after M5); on, the speed signed by the direction
        (rpm; rev/s for the -rps pins and speed-cmd-rps), the brake off."""
        s, p = self._spindle, self.pins
        signed = s["direction"] * s["speed"] if s["on"] else 0.0
        values = {"on": s["on"], "forward": s["on"] and s["direction"] > 0,
                  "reverse": s["on"] and s["direction"] < 0, "brake": s["brake"],
                  "speed-out": signed, "speed-out-abs": abs(signed),
                  "speed-out-rps": signed / 60.0, "speed-out-rps-abs": abs(signed) / 60.0,
                  "speed-cmd-rps": signed / 60.0}
        for name, value in values.items():
            p[f"spindle.0.{name}"].value = value

    def _coolant(self, e, at: float) -> None:
        which, on = _detail(e, 2)[:2]
        if which not in COOLANTS:
            raise _BadEvent(f"coolant {which!r} (mist or flood)")
        pin = COOLANTS[which]
        if self._io is None or pin not in self.hal.pins:
            raise _BadEvent(f"no {pin} to switch: LinuxCNC's coolant pins are its io's "
                            "(loadusr io in a HAL file, or [EMCIO]EMCIO = io)")
        self.hal.pins[pin].value = bool(on)
        self._switched(at, pin, bool(on), e)

    def _wait(self, e, at: float) -> None:
        index, analog, mode, timeout = _detail(e, 4)[:4]
        if isinstance(mode, bool) or mode not in WAIT_MODES \
                or isinstance(mode, float) and not mode.is_integer():
            raise _BadEvent(f"wait mode L{mode!r} (0 immediate, 1 rise, 2 fall, 3 high, 4 low)")
        mode = int(mode)
        analog = bool(analog)
        if analog and mode != 0:
            raise _BadEvent(f"an analog input (M66 E) waits in mode L0 only, not L{mode} "
                            "(as LinuxCNC)")
        if analog:
            index = _index(index, self.num_aio, "num_aio", "analog input", "motion.analog-in")
        else:
            index = _index(index, self.num_dio, "num_dio", "digital input", "motion.digital-in")
        w = self._c.wait
        w.timeout_ns = 0 if mode == 0 else _timeout_ns(timeout)
        w.analog, w.mode, w.index = analog, mode, index
        w.held_ns, w.armed, w.timed_out, w.result = 0, False, False, 0.0
        self._c.time_limit_ns = _limit_ns(self.hal.max_time)
        w.active = True
        self.wait_log.append(WaitRecord(_recorded(e, at), at))

    def _sync_waits(self) -> Optional[WaitRecord]:
        """The last wait's record, completed once C says it is over (None: none open)."""
        if not self.wait_log:
            return None
        record = self.wait_log[-1]
        m = self._c
        if record.duration is None and not m.wait.active and m.waits >= len(self.wait_log):
            record.duration = m.last_wait_ns * 1e-9
            record.result = float(m.wait.result)
            record.timed_out = bool(m.wait.timed_out)
        return record


_HANDLERS = {"output": Motion._output, "analog": Motion._analog,
             "spindle": Motion._spindle_event, "spindle-speed": Motion._spindle_speed,
             "coolant": Motion._coolant, "wait": Motion._wait, "stop": Motion._stop}


def _where(e) -> str:
    source = getattr(e, "source", None)
    file, line = getattr(source, "file", None), getattr(source, "line", None)
    return f"{file}:{line}: " if file is not None and line is not None else ""


def _detail(e, n: int) -> tuple:
    detail = e.detail
    if not isinstance(detail, (tuple, list)) or len(detail) < n:
        raise _BadEvent(f"its detail {detail!r} has fewer than {n} values")
    return tuple(detail)


def _index(index, count: int, arg: str, what: str, prefix: str) -> int:
    if isinstance(index, bool) or not isinstance(index, numbers.Integral):
        if not (isinstance(index, float) and index.is_integer()):
            raise _BadEvent(f"{what} {index!r}: not a whole number")
    index = int(index)
    if not 0 <= index < count:
        raise _BadEvent(f"{what} {index}: motion has {count} ({arg}={count}), "
                        f"{prefix}-00 to {prefix}-{count - 1:02d}")
    return index


def _finite(value, what: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise _BadEvent(f"{what} is {value!r}, not a finite number")
    return float(value)


def _speed(speed) -> float:
    speed = _finite(speed, "the spindle speed")
    if speed < 0:
        raise _BadEvent(f"spindle speed {speed:g} rpm: a speed is >= 0 (M4 reverses)")
    return speed


def _timeout_ns(timeout) -> int:
    """Q in s as whole ns (a huge or infinite one: none)."""
    if isinstance(timeout, bool) or not isinstance(timeout, numbers.Real) or math.isnan(timeout):
        raise _BadEvent(f"timeout Q {timeout!r}: not a number of seconds")
    if timeout < 0:
        raise _BadEvent(f"timeout Q {show_number(timeout)} s: a timeout is >= 0 s")
    if timeout * 1e9 >= _FOREVER_NS:
        return lib.DK_MOTION_NO_TIMEOUT
    return int(round(timeout * 1e9))


def _limit_ns(max_time: Optional[float]) -> int:
    if max_time is None or not math.isfinite(max_time) or max_time * 1e9 >= INT64_MAX / 2:
        return INT64_MAX
    return max(int(round(max_time * 1e9)), 0)


def _wait_words(event) -> str:
    """A wait as the program wrote it: FILE:LINE M66 P0 L3 Q5."""
    index, analog, mode, timeout = (tuple(event.detail) + (None,) * 4)[:4]
    q = f" Q{timeout:g}" if isinstance(timeout, (int, float)) and not isinstance(timeout, bool) else ""
    return f"{_where(event)}M66 {'E' if analog else 'P'}{index} L{mode}{q}"


def _deg(value: float) -> str:
    """An angle for a message: four decimals, or four figures where it is huge."""
    return f"{value:.4f}" if abs(value) < 1e6 else f"{value:.4g}"
