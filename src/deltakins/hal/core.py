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
from typing import Callable, Dict, Iterable, List, Optional, Union

import numpy as np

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


class Signal:
    __slots__ = ("name", "type", "value", "writer", "readers", "bidirs")

    def __init__(self, name: str, kind: str):
        self.name, self.type = name, kind
        self.value: Value = False if kind == BIT else (0.0 if kind == FLOAT else 0)
        self.writer: Optional["Pin"] = None
        self.readers: List["Pin"] = []
        self.bidirs: List["Pin"] = []


class Pin:
    """A component's pin.  Reading ``value`` gives the signal's value when linked."""

    __slots__ = ("name", "type", "dir", "_value", "signal", "owner")

    def __init__(self, name: str, kind: str, direction: str, owner: "Component"):
        if kind not in TYPES:
            raise HalError(f"bad pin type {kind!r}")
        if direction not in (IN, OUT, IO):
            raise HalError(f"bad pin direction {direction!r}")
        self.name, self.type, self.dir, self.owner = name, kind, direction, owner
        self._value: Value = False if kind == BIT else (0.0 if kind == FLOAT else 0)
        self.signal: Optional[Signal] = None

    @property
    def value(self) -> Value:
        return self.signal.value if self.signal is not None else self._value

    @value.setter
    def value(self, v: Value) -> None:
        if self.signal is not None:
            if self.dir != IN:
                self.signal.value = v
        else:
            self._value = v


class Param:
    __slots__ = ("name", "type", "dir", "value", "owner")

    def __init__(self, name: str, kind: str, direction: str, owner: "Component"):
        if kind not in TYPES:
            raise HalError(f"bad parameter type {kind!r}")
        if direction not in (RO, RW):
            raise HalError(f"bad parameter direction {direction!r}")
        self.name, self.type, self.dir, self.owner = name, kind, direction, owner
        self.value: Value = False if kind == BIT else (0.0 if kind == FLOAT else 0)


class BatchForm:
    """How a function runs k consecutive ticks of its thread in one call.

    ``run(batch)`` does the k ticks' work.  ``reads``/``writes`` give the keys (signals,
    or private keys such as a port's last-write time) whose per-tick values it takes
    from / puts in the batch: the Hal batches a thread only when no function reads a
    key that it or a function after it writes, since per tick that reader would see
    the previous tick's value, which a batch cannot give it."""

    __slots__ = ("run", "reads", "writes")

    def __init__(self, run: Callable[["Batch"], None],
                 reads: Callable[[], Iterable] = tuple, writes: Callable[[], Iterable] = tuple):
        self.run, self.reads, self.writes = run, reads, writes


class Batch:
    """The shared context of one batch: k ticks from ``start_ns``, ``period`` apart.

    Producers put the per-tick values of what they drive in ``arrays`` (keyed by
    signal); anything not there is constant over the batch (its writer is in another
    thread, or is batched and holds it).  ``at_end`` callbacks run after every
    function, for work that must be merged across functions in tick order.  During
    a batch Hal.time_ns is its last tick's time: batch forms use times() instead."""

    __slots__ = ("start_ns", "period", "k", "arrays", "data", "_finish")

    def __init__(self, start_ns: int, period: int, k: int):
        self.start_ns, self.period, self.k = start_ns, period, k
        self.arrays: Dict[object, np.ndarray] = {}
        self.data: Dict[object, object] = {}
        self._finish: List[Callable[[], None]] = []

    def times(self) -> np.ndarray:
        return self.start_ns + self.period * np.arange(self.k, dtype=np.int64)

    def value(self, pin: "Pin"):
        """The pin's per-tick values (an array), or its one value if constant."""
        if pin.signal is not None and pin.signal in self.arrays:
            return self.arrays[pin.signal]
        return pin.value

    def publish(self, pin: "Pin", values: np.ndarray) -> None:
        """A pin driven with ``values`` over the batch: it ends at the last one, and
        readers of its signal later in the thread get them all."""
        pin.value = coerce(pin.type, values[-1].item())
        if pin.signal is not None and pin.dir != IN:
            self.arrays[pin.signal] = values

    def at_end(self, callback: Callable[[], None]) -> None:
        self._finish.append(callback)

    def finish(self) -> None:
        for callback in self._finish:
            callback()


class Function:
    __slots__ = ("name", "run", "owner", "thread", "batch")

    def __init__(self, name: str, run: Callable[[int], None], owner: "Component",
                 batch: Optional[BatchForm] = None):
        self.name, self.run, self.owner = name, run, owner  # run(period_ns)
        self.thread: Optional["Thread"] = None
        self.batch = batch  # None: this function can only run one tick at a time


class Thread:
    __slots__ = ("name", "period", "functions", "ticks", "_batchable")

    def __init__(self, name: str, period: int):
        if period <= 0:
            raise HalError(f"thread {name}: period must be positive")
        self.name, self.period = name, period  # ns
        self.functions: List[Function] = []
        self.ticks = 0
        self._batchable: tuple = (None, None, False)  # (wiring, functions, answer)

    def run(self) -> None:
        period = self.period
        for f in self.functions:
            f.run(period)
        self.ticks += 1

    def batchable(self, wiring: object = None) -> bool:
        """Every function has a batch form, and none reads what it or a later one writes.
        The answer is kept while ``wiring`` (Hal.wiring: bumped by every link and
        unlink) and the function list stay the same: it is asked every batch."""
        functions = tuple(self.functions)
        if wiring is not None and self._batchable[:2] == (wiring, functions):
            return self._batchable[2]
        answer = self._check_batchable()
        self._batchable = (wiring, functions, answer)
        return answer

    def _check_batchable(self) -> bool:
        written_later: set = set()
        for f in reversed(self.functions):
            if f.batch is None:
                return False
            # a function's own outputs count: per tick it reads them a tick late too
            written_later.update(f.batch.writes())
            if any(key in written_later for key in f.batch.reads()):
                return False
        return True

    def run_batch(self, start_ns: int, k: int) -> None:
        """k ticks from start_ns: each function's batch form in thread order."""
        batch = Batch(start_ns, self.period, k)
        for f in self.functions:
            f.batch.run(batch)
        batch.finish()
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

    def newpin(self, short: str, kind: str, direction: str) -> Pin:
        name = self._full(short)
        if name in self.hal.pins:
            raise HalError(f"duplicate pin name '{name}'")
        pin = Pin(name, kind, direction, self)
        self.pins[short] = pin
        self.hal.pins[name] = pin
        return pin

    def newparam(self, short: str, kind: str, direction: str = RW) -> Param:
        name = self._full(short)
        if name in self.hal.params:
            raise HalError(f"duplicate parameter name '{name}'")
        param = Param(name, kind, direction, self)
        self.params[short] = param
        self.hal.params[name] = param
        return param

    def export(self, short: str, run: Callable[[int], None],
               batch: Optional[BatchForm] = None) -> Function:
        name = self._full(short) if short else self.prefix
        if name in self.hal.functions:
            raise HalError(f"duplicate function name '{name}'")
        f = Function(name, run, self, batch)
        self.hal.functions[name] = f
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
        self.wiring = 0  # counts links and unlinks (Thread.batchable's cache key)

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
            sig.value = pin._value  # the writer's value becomes the signal's
        elif pin.dir == IO:
            if sig.writer is not None:
                raise HalError(f"Signal '{sig.name}' can not add I/O pin '{pin.name}', "
                               f"it already has OUT pin '{sig.writer.name}'")
            sig.bidirs.append(pin)
        else:
            sig.readers.append(pin)
        pin.signal = sig
        self.wiring += 1

    def unlink(self, pin_name: str) -> None:
        pin = self.pin(pin_name)
        sig = pin.signal
        if sig is None:
            return
        pin._value = sig.value  # LinuxCNC keeps the value the pin had through the signal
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
        t = Thread(name, int(period))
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
        if not self.running or not self.threads:
            self.time_ns = end
            return
        threads = sorted(self.threads.values(), key=lambda t: t.period)
        # ticks are events ordered by (time, rank): rank puts the faster thread first
        due = [(self.time_ns // t.period + 1) * t.period for t in threads]
        while True:
            rank = min(range(len(threads)), key=lambda r: (due[r], r))
            if due[rank] > end:
                break
            t = threads[rank]
            k = self._run_length(threads, due, rank, end)
            if k > 1 and self.batch and t.batchable(self.wiring):
                self.time_ns = due[rank] + (k - 1) * t.period
                t.run_batch(due[rank], k)
            else:
                k = 1
                self.time_ns = due[rank]
                t.run()
            due[rank] += k * t.period
        self.time_ns = end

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
