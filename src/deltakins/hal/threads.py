"""HAL functions and threads, as LinuxCNC's: a function is Python or C (a component's
export), a thread runs its functions in order at its period; consecutive C functions run
as one dk_hal_run call (_CRun), many ticks at a time.  Running the threads in simulated
time is the Hal's (:mod:`.simtime`)."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Callable, List, Optional

from .. import limits
from .._hal import ffi, lib
from .values import HalError

if TYPE_CHECKING:  # pragma: no cover
    from .core import Component, Hal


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
