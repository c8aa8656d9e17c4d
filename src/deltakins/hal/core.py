"""The HAL core, as LinuxCNC's: typed pins and parameters owned by components, signals
that connect pins with LinuxCNC's rules, functions run in order by threads.

Rules (LinuxCNC's, with its messages where it has one):
* a pin is on at most one signal; the types of a signal and its pins match;
* a signal has at most one writer (an OUT pin; IO pins may share it with other IO
  pins but not with an OUT pin);
* ``sets`` is refused on a signal that has a writer, ``setp`` on a pin that is on a
  signal or is an OUT pin; parameters are RO (``setp`` refused) or RW.
Values (:mod:`.values`): bit, float, s32, u32, s64, u64, and halcmd's text of them.

Bounds (LinuxCNC's come from its shared memory; deltakins' are in :mod:`deltakins.limits`):
names of at most ``HAL_NAME_LEN`` characters, without spaces or control characters;
at most ``Hal.max_objects`` pins, parameters and signals; thread periods whole ns in
[MIN_THREAD_PERIOD_NS, MAX_THREAD_PERIOD_NS]; ``Hal.max_time`` seconds of simulated
time.

Faults: a component that meets a value it cannot act on (a stepgen's non-finite
command, motion's non-finite feedback, a user component stopped) keeps running safely
(holds, aborts the program) and says so in :meth:`Hal.faults`, which a run reads after
each stretch of simulated time.

The parts are modules of their own, as LinuxCNC keeps the HAL's apart: :mod:`.values`
(the types and their text, HalError, names), :mod:`.pins` (signals, pins, parameters),
:mod:`.threads` (functions, threads), :mod:`.simtime` (Hal.advance: the threads' ticks
in simulated time, a mixin of Hal); here Component and Hal (the registry and halcmd's
operations on it).  Every name this module had before the split is importable from it.
"""
from __future__ import annotations

import math
from typing import Callable, Dict, List, Optional, Tuple

from .. import limits
from .._hal import ffi, lib
from .pins import Param, Pin, Signal
from .simtime import _SimulatedTime
from .threads import Function, Thread, _CRun
from .values import IO, OUT, RO, RW, TYPES, HalError, Value, check_name, coerce, escape, show_number

# (the module's names from before its split, still importable from it)
from .simtime import STRETCH_TICKS  # noqa: F401
from .threads import check_period  # noqa: F401
from .values import (BIT, CTYPES, FLOAT, IN, RANGES, S32, S64, U32, U64, c_float,  # noqa: F401
                     c_integer, fmt, new_cell, parse)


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


# Hal is one class; advance and the threads' ticks it runs (the speed-critical part) are
# its mixin _SimulatedTime's (simtime.py), apart from the registry and halcmd's operations.
class Hal(_SimulatedTime):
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
        # counts the threads made and the functions added to or taken from them (newthread,
        # addf, delf: what the caches of how the threads run are kept by)
        self.layout = 0
        self.users: list = []  # user components (hal.user.UserComponent), loadusr order
        self._c_threads = None  # (layout, dk_hal_thread table, runs, failed, preparers)
        self._stretch_plan = None  # (layout, threads by period, all C, the fastest period)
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
        if not found:  # (asked after every stretch of a run: mostly none)
            return []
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
        self.layout += 1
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
        self.layout += 1

    def delf(self, func: str, thread: str) -> None:
        f = self.functions.get(func)
        t = self.threads.get(thread)
        if f is None or t is None or f.thread is not t:
            raise HalError(f"function '{func}' not in thread '{thread}'")
        t.functions.remove(f)
        f.thread = None
        self.layout += 1

    def start(self) -> None:
        self.running = True
        for hook in self.start_hooks:
            hook()

    def stop(self) -> None:
        self.running = False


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
