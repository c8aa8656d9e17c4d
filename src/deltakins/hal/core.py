"""The HAL core, as LinuxCNC's: typed pins and parameters owned by components, signals
that connect pins with LinuxCNC's rules, functions run in order by threads.

Rules (LinuxCNC's, with its messages where it has one):
* a pin is on at most one signal; the types of a signal and its pins match;
* a signal has at most one writer (an OUT pin; IO pins may share it with other IO
  pins but not with an OUT pin);
* ``sets`` is refused on a signal that has a writer, ``setp`` on a pin that is on a
  signal or is an OUT pin; parameters are RO (``setp`` refused) or RW.
Values: bit is bool; float is a double; s32/u32/s64/u64 are integers checked against
their range.  halcmd's text of a number is C's (``strtol``: 0x hex and 0 octal;
``strtod``: hex floats too), but a float that is not finite (nan, inf, 1e400) is
refused where LinuxCNC's halcmd takes it: it would reach the motors.

Bounds (LinuxCNC's come from its shared memory; deltakins' are in :mod:`deltakins.limits`):
names of at most ``HAL_NAME_LEN`` characters, without spaces or control characters;
at most ``Hal.max_objects`` pins, parameters and signals; thread periods whole ns in
[MIN_THREAD_PERIOD_NS, MAX_THREAD_PERIOD_NS]; ``Hal.max_time`` seconds of simulated
time.

Faults: a component that meets a value it cannot act on (a stepgen's non-finite
command, motion's non-finite feedback, a user component stopped) keeps running safely
(holds, aborts the program) and says so in :meth:`Hal.faults`, which a run reads after
each stretch of simulated time.
"""
from __future__ import annotations

import math
import re
from typing import Callable, Dict, List, Optional, Tuple, Union

from .. import limits
from .._hal import ffi, lib

BIT, FLOAT, S32, U32, S64, U64 = "bit", "float", "s32", "u32", "s64", "u64"
STRETCH_TICKS = 1 << 16  # ticks of the fastest thread in one stretch of Hal.advance
TYPES = (BIT, FLOAT, S32, U32, S64, U64)
IN, OUT, IO = "in", "out", "io"
RO, RW = "ro", "rw"
RANGES = {S32: (-2**31, 2**31 - 1), U32: (0, 2**32 - 1), S64: (-2**63, 2**63 - 1),
          U64: (0, 2**64 - 1)}

Value = Union[bool, float, int]


_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def escape(text: str) -> str:
    """``text`` with its control characters as ``\\xNN``: what a message quotes of a
    file (a NUL, an ESC that would drive the terminal) is shown, not sent."""
    return _CONTROL.sub(lambda m: f"\\x{ord(m.group()):02x}", text)


class HalError(ValueError):
    """A HAL rule broken, in LinuxCNC's words (control characters escaped)."""

    def __init__(self, message: object = ""):
        super().__init__(escape(str(message)))


_BAD_NAME = re.compile(r"[\s\x00-\x1f\x7f-\x9f]")


def check_name(what: str, name: str) -> str:
    """A HAL name (component, pin, parameter, signal, function, thread, alias): 1 to
    HAL_NAME_LEN characters, none of them a space or a control character."""
    if not isinstance(name, str) or not name:
        raise HalError(f"{what} name {name!r}: a name is needed")
    if len(name) > limits.HAL_NAME_LEN:
        raise HalError(f"{what} name '{name[:60]}{'...' * (len(name) > 60)}' is too long "
                       f"({len(name)} characters, at most {limits.HAL_NAME_LEN})")
    if _BAD_NAME.search(name):
        raise HalError(f"{what} name '{name}' has a space or a control character")
    return name


def show_number(value: float) -> str:
    """A float in a fault's message: nan, inf, -inf, or its shortest digits."""
    return repr(float(value)) if math.isfinite(value) else str(float(value))


def coerce(kind: str, value, name: str = "") -> Value:
    """A value of the HAL type ``kind``, from a Python value or halcmd text (a Python
    float may be NaN: what a component computes is its own; halcmd text may not)."""
    if isinstance(value, str):
        return parse(kind, value, name)
    if kind == BIT:
        return bool(value)
    try:
        if kind == FLOAT:
            return float(value)
        v = int(value)
    except (TypeError, ValueError, OverflowError):
        raise HalError(f"value {value!r} invalid for {kind} {name}".rstrip()) from None
    lo, hi = RANGES[kind]
    if not lo <= v <= hi:
        raise HalError(f"value {value} out of range for {kind} {name}".rstrip())
    return v


_C_INTEGER = re.compile(r"[+-]?(0[xX][0-9a-fA-F]+|0[0-7]*|[1-9][0-9]*)")
_C_HEX_FLOAT = re.compile(r"[+-]?0[xX]([0-9a-fA-F]+\.?[0-9a-fA-F]*|\.[0-9a-fA-F]+)([pP][+-]?[0-9]+)?")


def c_integer(text: str) -> int:
    """An integer as C's strtol(text, NULL, 0) reads a whole word: decimal, 0x hex, 0
    octal (ValueError otherwise; no Python 0b, 0o or underscores)."""
    t = text.strip()
    if not _C_INTEGER.fullmatch(t):
        raise ValueError(text)
    sign, digits = (-1, t[1:]) if t[0] == "-" else (1, t.lstrip("+"))
    if digits[:2].lower() == "0x":
        return sign * int(digits[2:], 16)
    if len(digits) > 1 and digits[0] == "0":
        return sign * int(digits[1:], 8)
    return sign * int(digits)


def c_float(text: str) -> float:
    """A number as C's strtod reads a whole word (decimal or hex, nan and inf too),
    ValueError otherwise (no Python underscores)."""
    t = text.strip()
    if "_" in t or not t:
        raise ValueError(text)
    if _C_HEX_FLOAT.fullmatch(t):
        return float.fromhex(t)
    return float(t)


def parse(kind: str, text: str, name: str = "") -> Value:
    """A halcmd value: TRUE/FALSE/1/0 for bits, C-style numbers for the others; a
    float that is not finite is refused."""
    t = text.strip()
    try:
        if kind == BIT:
            low = t.lower()
            if low in ("1", "true"):
                return True
            if low in ("0", "false"):
                return False
            raise ValueError
        if kind == FLOAT:
            v = c_float(t)
            if not math.isfinite(v):
                raise HalError(f"value '{text}' is not a finite number: refused for "
                               f"{' '.join(['float', name]).strip()} (NaN and infinity would "
                               "reach the motors)")
            return v
        v = c_integer(t)
    except ValueError as exc:
        if isinstance(exc, HalError):
            raise
        raise HalError(f"value '{text}' invalid for {kind.upper() if kind == BIT else kind} "
                       f"{name}".rstrip()) from None
    return coerce(kind, v, name)


def fmt(kind: str, value: Value) -> str:
    """As halcmd prints a value (getp, show)."""
    if kind == BIT:
        return "TRUE" if value else "FALSE"
    if kind == FLOAT:
        if not math.isfinite(value):
            return str(value)
        return f"{value:.7g}" if value != int(value) or abs(value) >= 1e7 else str(int(value))
    if kind == U32:  # halcmd shows unsigned values in hex
        return f"0x{value:08X}"
    if kind == U64:
        return f"0x{value:016X}"
    return str(value)


# Every pin, parameter and signal value is a C cell (LinuxCNC's HAL shared memory):
# C functions read and write them through pointers, Python through the cell.
CTYPES = {BIT: "_Bool *", FLOAT: "double *", S32: "int32_t *", U32: "uint32_t *",
          S64: "int64_t *", U64: "uint64_t *"}


def new_cell(kind: str):
    return ffi.new(CTYPES[kind])  # zeroed: FALSE, 0.0, 0


def _put(cell, kind: str, value, name: str) -> None:
    """value into a cell: as is when it is already of the cell's type (the fast path),
    else coerced (numpy scalars, floats for bits; out of range is a HalError)."""
    try:
        cell[0] = value
    except (TypeError, OverflowError):
        cell[0] = coerce(kind, value, name)


class _Valued:
    """A named, typed value in a C cell: what signals, pins and parameters share."""

    __slots__ = ("name", "type", "_cell")

    def _typed(self, what: str, name: str, kind: str, direction: str, directions) -> None:
        if kind not in TYPES:
            raise HalError(f"bad {what} type {kind!r}")
        if direction not in directions:
            raise HalError(f"bad {what} direction {direction!r}")
        self.name, self.type = name, kind

    @property
    def value(self) -> Value:
        return self._cell[0]

    @value.setter
    def value(self, v: Value) -> None:
        _put(self._cell, self.type, v, self.name)


def _check_pointer(what: str, pointer, ctype: str) -> None:
    """A C struct's field given for a pin or parameter must have its type."""
    if ffi.typeof(pointer) is not ffi.typeof(ctype):
        raise HalError(f"{what}: {ffi.typeof(pointer).cname} where {ctype} was needed")


class Signal(_Valued):
    __slots__ = ("writer", "readers", "bidirs")

    def __init__(self, name: str, kind: str):
        self.name, self.type = name, kind
        self._cell = new_cell(kind)
        self.writer: Optional["Pin"] = None
        self.readers: List["Pin"] = []
        self.bidirs: List["Pin"] = []


class Pin(_Valued):
    """A component's pin.  Its value is the signal's when linked: the pin then points
    at the signal's cell, and so does ``slot`` (the pin's pointer in a C component's
    struct, as LinuxCNC's components hold theirs) when the pin has one."""

    __slots__ = ("dir", "signal", "owner", "_own", "_slot")

    def __init__(self, name: str, kind: str, direction: str, owner: "Component", slot=None):
        self._typed("pin", name, kind, direction, (IN, OUT, IO))
        self.dir, self.owner = direction, owner
        self._own = self._cell = new_cell(kind)
        self.signal: Optional[Signal] = None
        self._slot = slot
        if slot is not None:
            _check_pointer(f"pin {name}", slot, CTYPES[kind] + "*")
            slot[0] = self._own

    @property
    def value(self) -> Value:
        return self._cell[0]

    @value.setter
    def value(self, v: Value) -> None:
        if self.signal is not None and self.dir == IN:
            return  # a linked input reads its signal; writing it changes nothing
        _put(self._cell, self.type, v, self.name)
        if self.signal is None:
            _changed(self.owner)  # a pin on no signal: the owner may hold its value

    @property
    def _value(self) -> Value:
        """The pin's own value (what it has when not on a signal)."""
        return self._own[0]

    @_value.setter
    def _value(self, v: Value) -> None:
        _put(self._own, self.type, v, self.name)
        _changed(self.owner)

    def _point(self, cell) -> None:
        self._cell = cell
        if self._slot is not None:
            self._slot[0] = cell
            _changed(self.owner)


class Param(_Valued):
    """A parameter; ``cell`` puts its value in a C struct's field."""

    __slots__ = ("dir", "owner")

    def __init__(self, name: str, kind: str, direction: str, owner: "Component", cell=None):
        self._typed("parameter", name, kind, direction, (RO, RW))
        self.dir, self.owner = direction, owner
        if cell is not None:
            _check_pointer(f"parameter {name}", cell, CTYPES[kind])
        self._cell = new_cell(kind) if cell is None else cell

    def _set_value(self, v: Value) -> None:
        _put(self._cell, self.type, v, self.name)
        _changed(self.owner)  # a C component may work from it (hal_parport's plan)

    value = _Valued.value.setter(_set_value)


def _changed(owner: "Component") -> None:
    """A C component's pin was repointed, a pin on no signal set, or one of its
    parameters set: its ``changed`` hook (when it has one) refreshes what it works out
    from them once rather than every tick (hal_parport's plan of lines)."""
    hook = getattr(owner, "changed", None)
    if hook is not None:
        hook()


class Function:
    """A HAL function: ``run(period_ns)`` in Python, or a C function (``c_call`` =
    (funct, arg) for dk_hal_run) that a thread of C functions runs many ticks at a
    time.  ``prepare(k)`` is called before k ticks of a C function (to make room in a
    log, say); ``explain(status)`` words a C function's failure; ``retry(status)``
    may fix its cause (load the next block of a trajectory, empty a full buffer) and
    returns True when it has: the thread then goes on from that tick and call, as if
    the call had not failed (the C function must fail before changing anything)."""

    __slots__ = ("name", "run", "owner", "thread", "c_call", "prepare", "explain", "retry",
                 "c_quiet")

    def __init__(self, name: str, run: Callable[[int], None], owner: "Component",
                 c_call=None, prepare: Optional[Callable[[int], None]] = None,
                 explain: Optional[Callable[[int], str]] = None,
                 retry: Optional[Callable[[int], bool]] = None):
        self.name, self.run, self.owner = name, run, owner
        self.thread: Optional["Thread"] = None
        self.c_call, self.prepare, self.explain, self.retry = c_call, prepare, explain, retry
        self.c_quiet = None  # (dk_hal_quiet, dk_hal_pass) of a C function that has them

    def failure(self, status: int) -> HalError:
        """The error a C function's failed call is, in its own words where it has them."""
        why = self.explain(status) if self.explain is not None else f"failed with status {status}"
        return HalError(f"{self.name}: {why}")


class _CRun:
    """Consecutive C functions of a thread, as one dk_hal_run call."""

    __slots__ = ("functions", "calls", "failed")

    def __init__(self, functions: List[Function]):
        self.functions = functions
        self.calls = ffi.new("dk_hal_call[]", len(functions))
        for call, f in zip(self.calls, functions):
            call.funct, call.arg = f.c_call
            if f.c_quiet is not None:
                call.quiet, call.pass_ticks = f.c_quiet
        self.failed = ffi.new("ptrdiff_t *")

    def run(self, hal: Optional["Hal"], first_ns: int, k: int, period: int) -> int:
        """k ticks; returns k, or raises HalError naming the function that failed
        (hal.time_ns then is the time of its tick).  A failure its function's retry
        fixes is not one: the ticks go on from that call."""
        n, ticks = len(self.functions), k
        first_call = 0
        while True:
            for f in self.functions:
                if f.prepare is not None:
                    f.prepare(k)
            rc = lib.dk_hal_run_from(self.calls, n, k, first_call, first_ns, period, self.failed)
            if rc >= 0:
                return ticks
            at = self.failed[0]
            if at < 0:
                raise HalError(f"{self.functions[0].name}: bad thread call ({rc})")
            tick, index = divmod(at, n)
            f = self.functions[index]
            if f.retry is not None and self._retry(f, rc, hal, first_ns + tick * period):
                # the rest of the batch, from the call that failed
                first_ns, k, first_call = first_ns + tick * period, k - tick, index
                continue
            if hal is not None:
                hal.time_ns = first_ns + tick * period
            raise f.failure(rc)

    @staticmethod
    def _retry(f: Function, status: int, hal: Optional["Hal"], now_ns: int) -> bool:
        """f.retry at the time of the tick it fixes (a batch has hal.time_ns at its end)."""
        if hal is None:
            return bool(f.retry(status))
        batch_end, hal.time_ns = hal.time_ns, now_ns
        try:
            return bool(f.retry(status))
        finally:
            hal.time_ns = batch_end


def check_period(name: str, period) -> int:
    """A thread period: a whole number of ns in [MIN_THREAD_PERIOD_NS,
    MAX_THREAD_PERIOD_NS] (1.0e6 is taken, 1.5 and nan are not)."""
    if isinstance(period, bool) or not isinstance(period, (int, float)):
        raise HalError(f"thread {name}: period {period!r} is not a number of ns")
    if isinstance(period, float) and not (math.isfinite(period) and period == int(period)):
        raise HalError(f"thread {name}: period {period!r} is not a whole number of ns")
    period = int(period)
    lo, hi = limits.MIN_THREAD_PERIOD_NS, limits.MAX_THREAD_PERIOD_NS
    if not lo <= period <= hi:
        raise HalError(f"thread {name}: period {period} ns is out of range: {lo} ns "
                       f"({lo // 1000} us) to {hi} ns ({hi // 10**9} s)")
    return period


class Thread:
    __slots__ = ("name", "period", "functions", "ticks", "hal", "_plan")

    def __init__(self, name: str, period: int, hal: Optional["Hal"] = None):
        period = check_period(name, period)
        self.name, self.period = name, period  # ns
        self.functions: List[Function] = []
        self.ticks = 0
        self.hal = hal
        self._plan: tuple = ((), [])  # (functions, steps): Python functions and _CRuns

    def _steps(self) -> list:
        functions = tuple(self.functions)
        if self._plan[0] != functions:
            steps: list = []
            for f in functions:
                if f.c_call is None:
                    steps.append(f)
                elif steps and isinstance(steps[-1], _CRun):
                    steps[-1] = _CRun(steps[-1].functions + [f])
                else:
                    steps.append(_CRun([f]))
            self._plan = (functions, steps)
        return self._plan[1]

    def run(self, now_ns: int) -> None:
        """One tick at now_ns (Hal.time_ns, which Python functions read, is set by the
        caller)."""
        period = self.period
        for step in self._steps():
            if step.__class__ is _CRun:
                step.run(self.hal, now_ns, 1, period)
            else:
                try:
                    step.run(period)
                except HalError:
                    raise
                except Exception as exc:  # a Python function's bug is the HAL's error
                    raise HalError(f"{step.name}: {type(exc).__name__}: {exc}") from exc
        self.ticks += 1

    def all_c(self) -> bool:
        """Every function (if any) is C: the thread can run in C with others."""
        return all(step.__class__ is _CRun for step in self._steps())

    def batchable(self) -> bool:
        """Every function is C: k ticks can run in one dk_hal_run call."""
        steps = self._steps()
        return len(steps) == 1 and steps[0].__class__ is _CRun

    def run_ticks(self, first_ns: int, k: int) -> None:
        """k ticks from first_ns in one C call (a batchable thread)."""
        (step,) = self._steps()
        try:
            step.run(self.hal, first_ns, k, self.period)
        except HalError:
            self.ticks += (self.hal.time_ns - first_ns) // self.period if self.hal else 0
            raise
        self.ticks += k


class Component:
    """A HAL component, with the API of LinuxCNC's Python ``hal.component``."""

    def __init__(self, hal: "Hal", name: str, prefix: Optional[str] = None):
        check_name("component", name)
        if name in hal.components:
            raise HalError(f"duplicate component name '{name}'")
        self.hal, self.name = hal, name
        self.prefix = name if prefix is None else prefix
        self.pins: Dict[str, Pin] = {}
        self.params: Dict[str, Param] = {}
        self.is_ready = False
        # called when a pin in a C struct is repointed or a parameter set (_changed)
        self.changed: Optional[Callable[[], None]] = None
        hal.components[name] = self

    def _full(self, short: str) -> str:
        return f"{self.prefix}.{short}" if self.prefix else short

    def newpin(self, short: str, kind: str, direction: str, slot=None) -> Pin:
        name = check_name("pin", self._full(short))
        if name in self.hal.pins:
            raise HalError(f"duplicate pin name '{name}'")
        self.hal.make_room(1)
        pin = Pin(name, kind, direction, self, slot)
        self.pins[short] = pin
        self.hal.pins[name] = pin
        return pin

    def newparam(self, short: str, kind: str, direction: str = RW, cell=None) -> Param:
        name = check_name("parameter", self._full(short))
        if name in self.hal.params:
            raise HalError(f"duplicate parameter name '{name}'")
        self.hal.make_room(1)
        param = Param(name, kind, direction, self, cell)
        self.params[short] = param
        self.hal.params[name] = param
        return param

    def export(self, short: str, run: Callable[[int], None]) -> Function:
        return self._add(Function(self._function_name(short), run, self))

    def export_c(self, short: str, funct: str, arg, prepare: Optional[Callable[[int], None]] = None,
                 explain: Optional[Callable[[int], str]] = None,
                 retry: Optional[Callable[[int], bool]] = None, quiet: bool = False) -> Function:
        """A C function of csrc/ (``funct``, a dk_hal_funct of the library) on ``arg``
        (a pointer to the component's struct, kept alive by the component); prepare,
        explain and retry as Function's.  ``quiet``: the library has its dk_hal_quiet
        and dk_hal_pass too, named with _quiet and _pass for _funct."""
        name = self._function_name(short)
        c_call = (ffi.addressof(lib, funct), ffi.cast("void *", arg))
        f = Function(name, lambda period: None, self, c_call, prepare, explain, retry)
        if quiet:
            stem = funct[:-len("_funct")]
            f.c_quiet = (ffi.addressof(lib, stem + "_quiet"), ffi.addressof(lib, stem + "_pass"))
        one = _CRun([f])
        f.run = lambda period: one.run(self.hal, self.hal.time_ns, 1, period) and None
        return self._add(f)

    def _function_name(self, short: str) -> str:
        name = check_name("function", self._full(short) if short else self.prefix)
        if name in self.hal.functions:
            raise HalError(f"duplicate function name '{name}'")
        return name

    def _add(self, f: Function) -> Function:
        self.hal.functions[f.name] = f
        return f

    def ready(self) -> None:
        self.is_ready = True

    def __getitem__(self, short: str) -> Value:
        if short in self.pins:
            return self.pins[short].value
        if short in self.params:
            return self.params[short].value
        raise KeyError(f"{self.prefix}: no pin or parameter {short!r}")

    def __setitem__(self, short: str, value) -> None:
        if short in self.pins:
            p = self.pins[short]
            p.value = coerce(p.type, value, p.name)
        elif short in self.params:
            q = self.params[short]
            q.value = coerce(q.type, value, q.name)
        else:
            raise KeyError(f"{self.prefix}: no pin or parameter {short!r}")


class Hal:
    """One HAL: the registry of everything, and halcmd's operations on it.

    ``max_time``: the simulated time (s) ``advance`` may reach (None: no limit);
    ``user_timeout``: the wall-clock time (s) a user component may keep control without
    sleeping before it is stopped (None: no limit); ``max_objects``: pins, parameters
    and signals at most."""

    def __init__(self, max_time: Optional[float] = limits.MAX_HAL_TIME,
                 user_timeout: Optional[float] = limits.USER_TIMEOUT,
                 max_objects: int = limits.MAX_HAL_OBJECTS):
        self.max_time = max_time
        self.user_timeout = user_timeout
        self.max_objects = max_objects
        # faults: (time ns, message) reported by Python code, and the components that
        # hold theirs (C state) as functions returning such pairs
        self._faults: List[Tuple[int, str]] = []
        self._fault_sources: List[Callable[[], List[Tuple[int, str]]]] = []
        self.components: Dict[str, Component] = {}
        self.pins: Dict[str, Pin] = {}
        self.params: Dict[str, Param] = {}
        self.signals: Dict[str, Signal] = {}
        self.functions: Dict[str, Function] = {}
        self.threads: Dict[str, Thread] = {}
        self.aliases: Dict[str, str] = {}
        self.running = False
        self.time_ns = 0
        self.batch = True  # False: every tick on its own (the reference for batching)
        # False: a batch runs its quiet ticks too (the reference for passing them)
        self.passing = True
        self.wiring = 0  # counts links and unlinks (for caches of what is wired to what)
        self.users: list = []  # user components (hal.user.UserComponent), loadusr order
        self._c_threads = None  # (threads and functions, dk_hal_thread table, runs, failed)
        # what a run asks of its user components (deltakins run's --rrd, --viewer, the
        # INI): user components read it as `hal.run_options` (not in LinuxCNC's module)
        self.run_options: dict = {}
        # the arguments of the loadrt line loading a runner's module (motmod), while it
        # is made; the motion module and LinuxCNC's io, once loaded (motion finds io)
        self.module_options: Optional[dict] = None
        self.motion = None
        self.iocontrol = None
        # the machine's INI (config.Ini) where halcmd runs with one: the kinematics
        # modules' pins start at its [KINS] geometry (hal.kins)
        self.config_ini = None
        # what the HAL files asked that deltakins does not do, a line each (a loadusr of
        # a GUI program skipped): a run says them
        self.notes: List[str] = []
        # called as the threads start (motion: the machine is on, the brake on)
        self.start_hooks: List[Callable[[], None]] = []

    def close(self) -> None:
        """Stop the user components (their sleep raises KeyboardInterrupt); what goes
        wrong as they stop is a fault (there is no caller left to raise it to)."""
        for user in self.users:
            user.close()

    # -- bounds ------------------------------------------------------------------------

    @property
    def max_time(self) -> Optional[float]:
        return self._max_time

    @max_time.setter
    def max_time(self, seconds: Optional[float]) -> None:
        self._max_time = _seconds_limit("max_time", seconds)

    @property
    def user_timeout(self) -> Optional[float]:
        return self._user_timeout

    @user_timeout.setter
    def user_timeout(self, seconds: Optional[float]) -> None:
        self._user_timeout = _seconds_limit("user_timeout", seconds)

    def make_room(self, n: int) -> None:
        """Refuse (HalError) n more pins, parameters or signals beyond max_objects."""
        used = len(self.pins) + len(self.params) + len(self.signals)
        if used + n > self.max_objects:
            raise HalError(f"the HAL is full: {used} pins, parameters and signals, and "
                           f"{n} more would pass the limit of {self.max_objects}")

    _TABLES = ("components", "pins", "params", "signals", "functions", "threads", "aliases")

    def mark(self) -> dict:
        """What the HAL holds now, for :meth:`undo`."""
        return {name: len(getattr(self, name)) for name in self._TABLES}

    def undo(self, mark: dict) -> None:
        """Remove what was added since ``mark`` (a module that failed half-way is gone
        whole, as LinuxCNC unloads a module whose rtapi_app_main failed).  Only for
        additions: nothing linked or added to a thread since."""
        for name, n in mark.items():
            table = getattr(self, name)
            while len(table) > n:
                table.popitem()  # the last added first

    # -- faults ------------------------------------------------------------------------

    def fault(self, message: str, time_ns: Optional[int] = None) -> None:
        """Report a fault (at time_ns, the HAL's time by default)."""
        self._faults.append((self.time_ns if time_ns is None else int(time_ns), escape(message)))

    def add_fault_source(self, source: Callable[[], List[Tuple[int, str]]]) -> None:
        """A component whose faults are in its own (C) state: ``source()`` gives them
        as (time ns, message) pairs, every time it is asked."""
        self._fault_sources.append(source)

    def faults(self) -> List[str]:
        """Every fault so far, in the order of their times: a value a component could
        not act on (a stepgen's non-finite command, scale, maxvel or maxaccel; motion's
        non-finite feedback or sample), a user component stopped or failing as the HAL
        closed.  Empty while all is well; a run aborts (exit 1) on the first."""
        found = list(self._faults)
        for source in self._fault_sources:
            found.extend(source())
        return [message for _, message in sorted(found, key=lambda pair: pair[0])]

    # -- lookup ------------------------------------------------------------------

    def pin(self, name: str) -> Pin:
        name = self.aliases.get(name, name)
        try:
            return self.pins[name]
        except KeyError:
            raise HalError(f"pin '{name}' not found") from None

    def param(self, name: str) -> Param:
        name = self.aliases.get(name, name)
        try:
            return self.params[name]
        except KeyError:
            raise HalError(f"parameter '{name}' not found") from None

    def signal(self, name: str) -> Signal:
        try:
            return self.signals[name]
        except KeyError:
            raise HalError(f"signal '{name}' not found") from None

    # -- signals -------------------------------------------------------------------

    def newsig(self, name: str, kind: str) -> Signal:
        check_name("signal", name)
        if kind not in TYPES:
            raise HalError(f"Unknown signal type '{kind}'")
        if name in self.signals or name in self.pins:
            raise HalError(f"duplicate signal name '{name}'" if name in self.signals
                           else f"signal name '{name}' is the name of a pin")
        self.make_room(1)
        sig = Signal(name, kind)
        self.signals[name] = sig
        return sig

    def link(self, pin_name: str, sig_name: str) -> None:
        pin, sig = self.pin(pin_name), self.signal(sig_name)
        if pin.signal is sig:
            return
        if pin.signal is not None:
            raise HalError(f"Pin '{pin.name}' was already linked to signal '{pin.signal.name}'")
        if pin.type != sig.type:
            raise HalError(f"Signal '{sig.name}' of type '{sig.type}' cannot add pin "
                           f"'{pin.name}' of type '{pin.type}'")
        if pin.dir == OUT:
            if sig.writer is not None or sig.bidirs:
                raise HalError(f"Signal '{sig.name}' can not add OUT pin '{pin.name}', "
                               "it already has " + ("OUT pin '" + sig.writer.name + "'"
                                                    if sig.writer else "I/O pins"))
            sig.writer = pin
            sig._cell[0] = pin._own[0]  # the writer's value becomes the signal's
        elif pin.dir == IO:
            if sig.writer is not None:
                raise HalError(f"Signal '{sig.name}' can not add I/O pin '{pin.name}', "
                               f"it already has OUT pin '{sig.writer.name}'")
            sig.bidirs.append(pin)
        else:
            sig.readers.append(pin)
        pin.signal = sig
        pin._point(sig._cell)
        self.wiring += 1

    def unlink(self, pin_name: str) -> None:
        pin = self.pin(pin_name)
        sig = pin.signal
        if sig is None:
            return
        pin._own[0] = sig._cell[0]  # LinuxCNC keeps the value the pin had through the signal
        pin.signal = None  # (before _point: the owner's hook sees the pin on no signal)
        pin._point(pin._own)
        if sig.writer is pin:
            sig.writer = None
        for group in (sig.readers, sig.bidirs):
            if pin in group:
                group.remove(pin)
        self.wiring += 1

    def net(self, sig_name: str, pins: List[str]) -> None:
        """halcmd net: make the signal if needed (typed from its pins), link every pin.
        A signal named like a pin is refused; so is a second writer."""
        if sig_name in self.pins:
            raise HalError(f"signal name '{sig_name}' must not be the same as a pin")
        targets = [self.pin(p) for p in pins]
        seen: set = set()
        for p in targets:  # (LinuxCNC's halcmd links such a pin once, without a word)
            if id(p) in seen:
                raise HalError(f"net {sig_name}: pin '{p.name}' is named twice")
            seen.add(id(p))
        if sig_name not in self.signals:
            if not targets:
                raise HalError(f"net {sig_name}: no pins to link")
            self.newsig(sig_name, targets[0].type)
        sig = self.signals[sig_name]
        new = [p for p in targets if p.dir == OUT and p is not sig.writer]
        first = sig.writer or (new[0] if new else None)
        extra = [p for p in new if p is not first]
        if extra:  # checked before anything is linked: net links all its pins or none
            raise HalError(f"Signal '{sig_name}' can not add OUT pin '{extra[0].name}', it "
                           f"already has OUT pin '{first.name}'")
        for p in targets:
            self.link(p.name, sig_name)

    # -- values ----------------------------------------------------------------------

    def setp(self, name: str, text) -> None:
        name = self.aliases.get(name, name)
        if name in self.params:
            q = self.params[name]
            if q.dir == RO:
                raise HalError(f"param '{name}' is not writable")
            q.value = coerce(q.type, text, name)
            return
        pin = self.pin(name)
        if pin.dir == OUT:
            raise HalError(f"pin '{name}' is not writable")
        if pin.signal is not None:
            raise HalError(f"pin '{name}' is connected to a signal")
        pin._value = coerce(pin.type, text, name)

    def getp(self, name: str) -> Value:
        name = self.aliases.get(name, name)
        if name in self.params:
            return self.params[name].value
        return self.pin(name).value

    def ptype(self, name: str) -> str:
        name = self.aliases.get(name, name)
        return self.params[name].type if name in self.params else self.pin(name).type

    def sets(self, name: str, text) -> None:
        sig = self.signal(name)
        if sig.writer is not None:
            raise HalError(f"signal '{name}' already has writer(s)")
        sig.value = coerce(sig.type, text, name)

    def gets(self, name: str) -> Value:
        return self.signal(name).value

    # -- threads -------------------------------------------------------------------

    def newthread(self, name: str, period: int) -> Thread:
        """A thread of ``period`` ns (a whole number, MIN_THREAD_PERIOD_NS to
        MAX_THREAD_PERIOD_NS).  (LinuxCNC also needs the faster threads made first, and
        rounds the others to multiples of the first: not needed here.)"""
        check_name("thread", name)
        if name in self.threads:
            raise HalError(f"duplicate thread name '{name}'")
        t = Thread(name, period, self)
        self.threads[name] = t
        return t

    def addf(self, func: str, thread: str, position: int = -1) -> None:
        try:
            f = self.functions[func]
        except KeyError:
            raise HalError(f"function '{func}' not found") from None
        try:
            t = self.threads[thread]
        except KeyError:
            raise HalError(f"thread '{thread}' not found") from None
        if f.thread is not None:
            raise HalError(f"function '{func}' already in thread '{f.thread.name}'")
        n = len(t.functions)
        if position > 0:
            index = min(position - 1, n)
        elif position < 0:
            index = max(n + position + 1, 0)
        else:
            raise HalError("bad position 0 for addf")
        t.functions.insert(index, f)
        f.thread = t

    def delf(self, func: str, thread: str) -> None:
        f = self.functions.get(func)
        t = self.threads.get(thread)
        if f is None or t is None or f.thread is not t:
            raise HalError(f"function '{func}' not in thread '{thread}'")
        t.functions.remove(f)
        f.thread = None

    def start(self) -> None:
        self.running = True
        for hook in self.start_hooks:
            hook()

    def stop(self) -> None:
        self.running = False

    def end_of(self, seconds) -> int:
        """The time (ns) ``advance(seconds)`` would reach; HalError for a span that is
        not a number of seconds >= 0, or that would pass max_time."""
        try:
            span = float(seconds)
        except (TypeError, ValueError):
            raise HalError(f"advance: {seconds!r} is not a number of seconds") from None
        if math.isnan(span) or span < 0:
            raise HalError(f"simulated time cannot advance by {show_number(span)} s "
                           "(a number of seconds >= 0 is needed)")
        now = self.time_ns * 1e-9
        if self.max_time is not None and now + span > self.max_time + 0.5e-9:
            raise HalError(f"simulated time would reach t = {now + span:.9g} s, beyond its "
                           f"limit of {self.max_time:g} s (Hal.max_time)")
        if not math.isfinite(span) or span > 2**62 * 1e-9:
            raise HalError(f"simulated time cannot advance by {span:g} s")
        return self.time_ns + int(round(span * 1e9))

    def advance(self, seconds: float) -> None:
        """Simulated time: run every thread at its period for ``seconds`` (only while
        started), in time order, the faster thread first at a shared instant.  A thread
        that runs several ticks before any other is due runs them as one batch when
        it can (Thread.batchable): same results, far fewer Python calls.  Refused
        (HalError, before anything runs): a span < 0 or NaN, one that would pass
        max_time."""
        self._advance(self.end_of(seconds))

    def advance_to(self, end_ns: int) -> None:
        """advance, to the time end_ns (ns, exactly); HalError before it is now, or
        past max_time."""
        end = int(end_ns)
        if end < self.time_ns:
            raise HalError(f"simulated time cannot go back from {self.time_ns} ns to {end} ns")
        if self.max_time is not None and end > self.max_time * 1e9 + 0.5:
            raise HalError(f"simulated time would reach t = {end * 1e-9:.9g} s, beyond its "
                           f"limit of {self.max_time:g} s (Hal.max_time)")
        self._advance(end)

    def _advance(self, end: int) -> None:
        # user components (loadusr) wake where their sleeps end, threads started or not
        while True:
            wake = min((u.wake_ns for u in self.users if u.wake_ns is not None), default=None)
            if wake is None or wake > end:
                break
            self._run_threads(wake)
            for user in [u for u in self.users if u.wake_ns == wake]:
                user.resume()
        self._run_threads(end)

    def _run_threads(self, end: int) -> None:
        """The threads' ticks after time_ns up to and including ``end``, in stretches
        of at most STRETCH_TICKS ticks of the fastest thread: what the C functions log
        between two drains (a parport's writes) stays bounded, however long the span."""
        end = max(end, self.time_ns)
        if not self.running or not self.threads:
            self.time_ns = end
            return
        stretch = STRETCH_TICKS * min(t.period for t in self.threads.values())
        while self.time_ns < end:
            self._run_stretch(min(end, self.time_ns + stretch))

    def _run_stretch(self, end: int) -> None:
        threads = sorted(self.threads.values(), key=lambda t: t.period)
        # ticks are events ordered by (time, rank): rank puts the faster thread first
        due = [(self.time_ns // t.period + 1) * t.period for t in threads]
        if self.batch and all(t.all_c() for t in threads):
            self._run_c_threads(threads, due, end)
            self.time_ns = end
            return
        while True:
            rank = min(range(len(threads)), key=lambda r: (due[r], r))
            if due[rank] > end:
                break
            t = threads[rank]
            k = self._run_length(threads, due, rank, end)
            if k > 1 and self.batch and t.batchable():
                self.time_ns = due[rank] + (k - 1) * t.period
                t.run_ticks(due[rank], k)
            else:
                k = 1
                self.time_ns = due[rank]
                t.run(due[rank])
            due[rank] += k * t.period
        self.time_ns = end

    def _run_c_threads(self, threads: List[Thread], due: List[int], end: int) -> None:
        """Every thread all C: the whole stretch in dk_hal_run_threads, the same ticks
        in the same order as the loop of _run_threads makes them."""
        key = tuple((t, tuple(t.functions)) for t in threads)
        if self._c_threads is None or self._c_threads[0] != key:
            runs = [_CRun(t.functions) for t in threads]
            table = ffi.new("dk_hal_thread[]", len(threads))
            for row, t, run in zip(table, threads, runs):
                row.calls, row.n_calls, row.period_ns = run.calls, len(run.functions), t.period
            self._c_threads = (key, table, runs, ffi.new("ptrdiff_t[2]"))
        _, table, runs, failed = self._c_threads
        for row, t, when in zip(table, threads, due):
            row.next_ns, row.ticks, row.no_passing = when, t.ticks, not self.passing
            k = max((end - when) // t.period + 1, 0)  # its ticks in this stretch
            for f in t.functions:
                if f.prepare is not None:
                    f.prepare(k)
        resume = (-1, -1)
        while True:
            rc = lib.dk_hal_run_threads(table, len(threads), end, resume[0], resume[1],
                                        failed, failed + 1)
            for row, t in zip(table, threads):
                t.ticks = row.ticks
            if rc >= 0:
                return
            r, c = failed[0], failed[1]
            if r < 0:
                raise HalError(f"threads {', '.join(t.name for t in threads)}: bad call ({rc})")
            f, now = runs[r].functions[c], table[r].next_ns
            if f.retry is not None and _CRun._retry(f, rc, self, now):
                resume = (r, c)
                continue
            self.time_ns = now
            raise f.failure(rc)

    @staticmethod
    def _run_length(threads: List[Thread], due: List[int], rank: int, end: int) -> int:
        """How many ticks thread ``rank`` runs, from due[rank], before another thread's
        tick comes (at the same instant, a thread of lower rank comes first)."""
        period = threads[rank].period
        limit = end
        for r, when in enumerate(due):
            if r != rank:
                # its ticks strictly before that thread's, or at the same time if it
                # outranks it
                limit = min(limit, when if r > rank else when - 1)
        return max((limit - due[rank]) // period + 1, 1)


def _seconds_limit(what: str, seconds) -> Optional[float]:
    """A limit in seconds: a number > 0 (inf allowed), or None for none."""
    if seconds is None:
        return None
    try:
        value = float(seconds)
    except (TypeError, ValueError):
        raise HalError(f"{what}: {seconds!r} is not a number of seconds") from None
    if not value > 0:
        raise HalError(f"{what}: {show_number(value)} s; a limit is a number of seconds > 0")
    return None if value == math.inf else value
