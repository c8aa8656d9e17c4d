"""The HAL core, as LinuxCNC's: typed pins and parameters owned by components, signals
that connect pins with LinuxCNC's rules, functions run in order by threads.

Rules (LinuxCNC's, with its messages where it has one):
* a pin is on at most one signal; the types of a signal and its pins match;
* a signal has at most one writer (an OUT pin; IO pins may share it with other IO
  pins but not with an OUT pin);
* ``sets`` is refused on a signal that has a writer, ``setp`` on a pin that is on a
  signal or is an OUT pin; parameters are RO (``setp`` refused) or RW.
Values: bit is bool; float is a double; s32/u32/s64/u64 are integers checked against
their range.
"""
from __future__ import annotations

import math
from typing import Callable, Dict, List, Optional, Union

from .._kinematics import ffi, lib

BIT, FLOAT, S32, U32, S64, U64 = "bit", "float", "s32", "u32", "s64", "u64"
TYPES = (BIT, FLOAT, S32, U32, S64, U64)
IN, OUT, IO = "in", "out", "io"
RO, RW = "ro", "rw"
RANGES = {S32: (-2**31, 2**31 - 1), U32: (0, 2**32 - 1), S64: (-2**63, 2**63 - 1),
          U64: (0, 2**64 - 1)}

Value = Union[bool, float, int]


class HalError(ValueError):
    """A HAL rule broken, in LinuxCNC's words."""


def coerce(kind: str, value, name: str = "") -> Value:
    """A value of the HAL type ``kind``, from a Python value or halcmd text."""
    if isinstance(value, str):
        return parse(kind, value, name)
    if kind == BIT:
        return bool(value)
    if kind == FLOAT:
        v = float(value)
        return v
    v = int(value)
    lo, hi = RANGES[kind]
    if not lo <= v <= hi:
        raise HalError(f"value {value} out of range for {kind} {name}".rstrip())
    return v


def parse(kind: str, text: str, name: str = "") -> Value:
    """A halcmd value: TRUE/FALSE/1/0 for bits, C-style numbers for the others."""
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
            v = float(t)
            if not math.isfinite(v) and t.lower() not in ("inf", "-inf", "nan"):
                raise ValueError
            return v
        v = int(t, 0)
    except ValueError:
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

    @property
    def _value(self) -> Value:
        """The pin's own value (what it has when not on a signal)."""
        return self._own[0]

    @_value.setter
    def _value(self, v: Value) -> None:
        _put(self._own, self.type, v, self.name)

    def _point(self, cell) -> None:
        self._cell = cell
        if self._slot is not None:
            self._slot[0] = cell


class Param(_Valued):
    """A parameter; ``cell`` puts its value in a C struct's field."""

    __slots__ = ("dir", "owner")

    def __init__(self, name: str, kind: str, direction: str, owner: "Component", cell=None):
        self._typed("parameter", name, kind, direction, (RO, RW))
        self.dir, self.owner = direction, owner
        if cell is not None:
            _check_pointer(f"parameter {name}", cell, CTYPES[kind])
        self._cell = new_cell(kind) if cell is None else cell


class Function:
    """A HAL function: ``run(period_ns)`` in Python, or a C function (``c_call`` =
    (funct, arg) for dk_hal_run) that a thread of C functions runs many ticks at a
    time.  ``prepare(k)`` is called before k ticks of a C function (to make room in a
    log, say); ``explain(status)`` words a C function's failure; ``retry(status)``
    may fix its cause (load the next block of a trajectory, empty a full buffer) and
    returns True when it has: the thread then goes on from that tick and call, as if
    the call had not failed (the C function must fail before changing anything)."""

    __slots__ = ("name", "run", "owner", "thread", "c_call", "prepare", "explain", "retry")

    def __init__(self, name: str, run: Callable[[int], None], owner: "Component",
                 c_call=None, prepare: Optional[Callable[[int], None]] = None,
                 explain: Optional[Callable[[int], str]] = None,
                 retry: Optional[Callable[[int], bool]] = None):
        self.name, self.run, self.owner = name, run, owner
        self.thread: Optional["Thread"] = None
        self.c_call, self.prepare, self.explain, self.retry = c_call, prepare, explain, retry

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


class Thread:
    __slots__ = ("name", "period", "functions", "ticks", "hal", "_plan")

    def __init__(self, name: str, period: int, hal: Optional["Hal"] = None):
        if period <= 0:
            raise HalError(f"thread {name}: period must be positive")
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
                step.run(period)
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
        if name in hal.components:
            raise HalError(f"duplicate component name '{name}'")
        self.hal, self.name = hal, name
        self.prefix = name if prefix is None else prefix
        self.pins: Dict[str, Pin] = {}
        self.params: Dict[str, Param] = {}
        self.is_ready = False
        hal.components[name] = self

    def _full(self, short: str) -> str:
        return f"{self.prefix}.{short}" if self.prefix else short

    def newpin(self, short: str, kind: str, direction: str, slot=None) -> Pin:
        name = self._full(short)
        if name in self.hal.pins:
            raise HalError(f"duplicate pin name '{name}'")
        pin = Pin(name, kind, direction, self, slot)
        self.pins[short] = pin
        self.hal.pins[name] = pin
        return pin

    def newparam(self, short: str, kind: str, direction: str = RW, cell=None) -> Param:
        name = self._full(short)
        if name in self.hal.params:
            raise HalError(f"duplicate parameter name '{name}'")
        param = Param(name, kind, direction, self, cell)
        self.params[short] = param
        self.hal.params[name] = param
        return param

    def export(self, short: str, run: Callable[[int], None]) -> Function:
        return self._add(Function(self._function_name(short), run, self))

    def export_c(self, short: str, funct: str, arg, prepare: Optional[Callable[[int], None]] = None,
                 explain: Optional[Callable[[int], str]] = None,
                 retry: Optional[Callable[[int], bool]] = None) -> Function:
        """A C function of csrc/ (``funct``, a dk_hal_funct of the library) on ``arg``
        (a pointer to the component's struct, kept alive by the component); prepare,
        explain and retry as Function's."""
        name = self._function_name(short)
        c_call = (ffi.addressof(lib, funct), ffi.cast("void *", arg))
        f = Function(name, lambda period: None, self, c_call, prepare, explain, retry)
        one = _CRun([f])
        f.run = lambda period: one.run(self.hal, self.hal.time_ns, 1, period) and None
        return self._add(f)

    def _function_name(self, short: str) -> str:
        name = self._full(short) if short else self.prefix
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
    """One HAL: the registry of everything, and halcmd's operations on it."""

    def __init__(self):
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
        self.wiring = 0  # counts links and unlinks (for caches of what is wired to what)
        self.users: list = []  # user components (hal.user.UserComponent), loadusr order
        self._c_threads = None  # (threads and functions, dk_hal_thread table, runs, failed)
        # what a run asks of its user components (deltakins run's --rrd, --viewer, the
        # INI): user components read it as `hal.run_options` (not in LinuxCNC's module)
        self.run_options: dict = {}

    def close(self) -> None:
        """Stop the user components (their sleep raises KeyboardInterrupt)."""
        for user in self.users:
            user.close()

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
        if kind not in TYPES:
            raise HalError(f"Unknown signal type '{kind}'")
        if name in self.signals or name in self.pins:
            raise HalError(f"duplicate signal name '{name}'" if name in self.signals
                           else f"signal name '{name}' is the name of a pin")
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
        pin._point(pin._own)
        if sig.writer is pin:
            sig.writer = None
        for group in (sig.readers, sig.bidirs):
            if pin in group:
                group.remove(pin)
        pin.signal = None
        self.wiring += 1

    def net(self, sig_name: str, pins: List[str]) -> None:
        """halcmd net: make the signal if needed (typed from its pins), link every pin.
        A signal named like a pin is refused; so is a second writer."""
        if sig_name in self.pins:
            raise HalError(f"signal name '{sig_name}' must not be the same as a pin")
        targets = [self.pin(p) for p in pins]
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
        if name in self.threads:
            raise HalError(f"duplicate thread name '{name}'")
        if self.threads and any(period < t.period and t.period % period for t in self.threads.values()):
            pass  # LinuxCNC needs faster threads to be made first; not needed here
        t = Thread(name, int(period), self)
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

    def stop(self) -> None:
        self.running = False

    def advance(self, seconds: float) -> None:
        """Simulated time: run every thread at its period for ``seconds`` (only while
        started), in time order, the faster thread first at a shared instant.  A thread
        that runs several ticks before any other is due runs them as one batch when
        it can (Thread.batchable): same results, far fewer Python calls."""
        end = self.time_ns + int(round(seconds * 1e9))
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
        """The threads' ticks after time_ns up to and including ``end``."""
        if not self.running or not self.threads:
            self.time_ns = end
            return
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
            row.next_ns, row.ticks = when, t.ticks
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
