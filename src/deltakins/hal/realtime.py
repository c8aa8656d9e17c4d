"""Wall-clock pacing of a :class:`~deltakins.hal.core.Hal`: the schedule of
``Hal.advance`` (every thread at its period, in time order, the faster thread first at a
shared instant), but each tick held to its real deadline, as LinuxCNC's RTAPI threads.

This is soft real time from a normal Python process: absolute deadlines
(``start + k * period`` on ``time.perf_counter_ns``, so lateness never accumulates into
drift), a coarse ``time.sleep`` to shortly before the deadline and a busy-spin for the
rest (the scheduler's wake-up latency is far larger than the spin), the garbage
collector frozen (a collection pause would be an overrun), and SCHED_FIFO plus a pinned
CPU when the process is allowed them.  What it achieved is measured, not assumed: the
per-tick jitter and the overruns come back in :class:`PacerStats`; what a measured jitter
means for a machine (LinuxCNC's latency-test verdict) is :func:`jitter_verdict` and
:func:`max_step_rate`.
"""
from __future__ import annotations

import gc
import math
import os
import time
from dataclasses import field
from typing import Callable, Dict, Optional

import numpy as np

from .core import Hal, HalError
from .. import limits
from ..records import record

# LinuxCNC's Integrator Manual (latency-test): max jitter under ~20 us is very good,
# 20-50 us still usable for software step generation, more is poor (use servo-only
# control or hardware step generation)
JITTER_GOOD_US, JITTER_USABLE_US = 20.0, 50.0

#: the longest latency test (s)
LATENCY_TEST_MAX_SECONDS = 86400.0


@record
class ThreadStats:
    """One HAL thread's pacing: its ticks, overruns and start jitter."""
    name: str
    period: int                 # ns
    ticks: int
    overruns: int
    jitter: np.ndarray          # ns, actual start - deadline, one per tick
    deadlines: np.ndarray       # ns from the run's start, one per tick

    def _pct(self, q: float) -> float:
        return float(np.percentile(self.jitter, q)) / 1e3 if self.ticks else 0.0

    @property
    def p50_us(self) -> float:
        return self._pct(50)

    @property
    def p99_us(self) -> float:
        return self._pct(99)

    @property
    def max_us(self) -> float:
        return float(self.jitter.max()) / 1e3 if self.ticks else 0.0


@record
class PacerStats:
    """A paced run's threads, and what the OS granted it (SCHED_FIFO, CPU affinity)."""
    threads: Dict[str, ThreadStats] = field(default_factory=dict)
    fifo: bool = False          # SCHED_FIFO was granted
    affinity: bool = False      # pinned to one CPU
    wall_s: float = 0.0
    stopped_early: bool = False  # ``until`` returned true before ``seconds`` ran out

    @property
    def overruns(self) -> int:
        return sum(t.overruns for t in self.threads.values())


class _Buf:
    """A growable int64 numpy array: preallocated so a tick costs one store."""

    def __init__(self, n: int):
        self.a, self.n = np.empty(max(n, 16), np.int64), 0

    def add(self, v: int) -> None:
        if self.n == len(self.a):
            self.a = np.concatenate([self.a, np.empty_like(self.a)])
        self.a[self.n] = v
        self.n += 1

    def array(self) -> np.ndarray:
        return self.a[:self.n].copy()


def _rt_share() -> float:
    """The CPU share Linux lets SCHED_FIFO tasks take before it throttles them
    (sched_rt_runtime_us / sched_rt_period_us; 1.0 when unlimited or unknown)."""
    try:
        with open("/proc/sys/kernel/sched_rt_runtime_us") as a, \
                open("/proc/sys/kernel/sched_rt_period_us") as b:
            runtime, period = int(a.read()), int(b.read())
    except (OSError, ValueError):
        return 1.0
    return 1.0 if runtime < 0 else runtime / period


def _realtime_on(priority: int, cpu: Optional[int], busy: float):
    """Ask for SCHED_FIFO and one CPU; refusal (no CAP_SYS_NICE, a container, not Linux)
    is normal and only recorded.  ``busy`` is the fraction of the CPU the spin takes:
    when it nears the kernel's RT share, FIFO is not asked for, since the throttle would
    then stop the process for tens of ms each second (measured: p99 jitter 37 ms with
    a spun 50 us base thread under FIFO, 0.4 us without).  Returns (fifo, affinity, undo)."""
    undo = []
    fifo = affinity = False
    try:
        if busy > 0.5 * _rt_share():
            raise OSError("the spin would be RT-throttled")
        old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        fifo = True
        undo.append(lambda: os.sched_setscheduler(0, old_policy, old_param))
    except (AttributeError, OSError):  # PermissionError is an OSError
        pass
    try:
        old_cpus = os.sched_getaffinity(0)
        # the last CPU: the one isolcpus= conventionally keeps free of other work
        os.sched_setaffinity(0, {max(old_cpus) if cpu is None else cpu})
        affinity = True
        undo.append(lambda: os.sched_setaffinity(0, old_cpus))
    except (AttributeError, OSError, ValueError):
        pass
    return fifo, affinity, undo


def run_realtime(hal: Hal, seconds: Optional[float], *, until: Optional[Callable[[], bool]] = None,
                 spin_ns: int = 200_000, priority: int = 50, cpu: Optional[int] = None) -> PacerStats:
    """Run ``hal``'s threads for ``seconds`` of wall time (None: until ``until()``), each
    tick at its deadline.  ``until`` is polled after every instant; a true result stops
    the run there (``hal.time_ns`` is then the last instant run).  Simulated time is
    bounded by ``hal.max_time`` as Hal.advance bounds it: HalError (seconds that would
    pass it are refused before anything runs)."""
    if seconds is None and until is None:
        raise ValueError("run_realtime needs seconds or until")
    span = math.inf if seconds is None else hal.end_of(seconds) - hal.time_ns
    max_ns = math.inf if hal.max_time is None else hal.max_time * 1e9 + 0.5
    stats = PacerStats()
    threads = sorted(hal.threads.values(), key=lambda t: t.period)
    if not hal.running or not threads:
        hal.time_ns += 0 if span == math.inf else span
        return stats
    t_sim0 = hal.time_ns
    due = {t.name: (t_sim0 // t.period + 1) * t.period for t in threads}
    expect = 1024 if span == math.inf else int(span // threads[-1].period) + 2
    jit = {t.name: _Buf(expect * (threads[-1].period // t.period)) for t in threads}
    dls = {t.name: _Buf(expect * (threads[-1].period // t.period)) for t in threads}
    over = {t.name: 0 for t in threads}
    clock, sleep = time.perf_counter_ns, time.sleep
    gc_was = gc.isenabled()
    gc.collect()  # garbage now would otherwise stay frozen for the whole run
    gc.freeze()   # everything alive now is out of the collector's reach...
    gc.disable()  # ...and nothing new triggers a collection mid-run
    fifo, affinity, undo = _realtime_on(priority, cpu, min(1.0, spin_ns / threads[0].period))
    stats.fifo, stats.affinity = fifo, affinity
    t_wall0 = clock()
    try:
        while True:
            instant = min(due.values())
            if instant - t_sim0 > span:
                break
            if instant > max_ns:
                raise HalError(f"simulated time would reach t = {instant * 1e-9:.9g} s, beyond its "
                               f"limit of {hal.max_time:g} s (Hal.max_time)")
            deadline = t_wall0 + (instant - t_sim0)
            wait = deadline - spin_ns - clock()
            if wait > 0:
                sleep(wait * 1e-9)
            while clock() < deadline:  # the last stretch spins: sleep wakes too late
                pass
            hal.time_ns = instant
            for t in threads:
                if due[t.name] != instant:
                    continue
                started = clock()
                t.run(instant)
                ended = clock()
                late = started - deadline
                jit[t.name].add(late)
                dls[t.name].add(instant - t_sim0)
                # an overrun: started a whole period late, or still running at the next
                # deadline (that tick then starts late): counted once per tick
                if late > t.period or ended > deadline + t.period:
                    over[t.name] += 1
                due[t.name] = instant + t.period
            for user in hal.users:  # user components, at the first instant past their sleep
                if user.wake_ns is not None and user.wake_ns <= instant:
                    user.resume()
            if until is not None and until():
                stats.stopped_early = True
                break
        if not stats.stopped_early:
            hal.time_ns = t_sim0 + span
    finally:
        stats.wall_s = (clock() - t_wall0) * 1e-9
        for u in reversed(undo):
            try:
                u()
            except OSError:
                pass
        gc.unfreeze()
        if gc_was:
            gc.enable()
    for t in threads:
        j = jit[t.name].array()
        stats.threads[t.name] = ThreadStats(t.name, t.period, len(j), over[t.name], j,
                                            dls[t.name].array())
    return stats


def latency_problem(base: int, servo: int, seconds: float) -> Optional[str]:
    """What is wrong with a latency test of a base and a servo thread of these periods
    (ns; base 0: none) run for ``seconds`` (worded for deltakins latency-test), or None."""
    lo, hi = limits.MIN_THREAD_PERIOD_NS, limits.MAX_THREAD_PERIOD_NS
    for name, period in (("base", base), ("servo", servo)):
        if not lo <= period <= hi and not (name == "base" and period == 0):
            return f"the {name} period {period} ns is not within {lo}..{hi} ns" + (
                " (or 0: no base thread)" if name == "base" else "")
    if base >= servo:
        return f"the base period ({base} ns) must be shorter than the servo period ({servo} ns)"
    if not 0 < seconds <= LATENCY_TEST_MAX_SECONDS:
        return f"--seconds {seconds:g} is not within (0, {LATENCY_TEST_MAX_SECONDS:g}]"
    return None


def jitter_verdict(max_jitter_us: float) -> str:
    """What the threads' max jitter (us) means, by LinuxCNC's measure."""
    return ("very good" if max_jitter_us < JITTER_GOOD_US else
            "usable for software step generation" if max_jitter_us < JITTER_USABLE_US else
            "poor: use servo-thread-only control or hardware step generation")


def max_step_rate(base_period: int, max_jitter_us: float) -> float:
    """Software stepgen's highest step rate (steps/s) on a base thread of this period
    (ns) with this max jitter (us)."""
    # software stepgen makes at most one step edge per base period and a step needs a
    # high and a low, each of which may come late by the jitter J: so at best one step
    # per 2 * (base_period + J), i.e. max step rate = 1 / (2 * (base_period + J))
    return 1.0 / (2.0 * (base_period * 1e-9 + max_jitter_us * 1e-6))
