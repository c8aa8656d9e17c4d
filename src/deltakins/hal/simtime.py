"""The simulated time of a :class:`~deltakins.hal.core.Hal`: ``advance`` runs every
thread's ticks in time order, a thread's run of ticks as one C call where it can, all
threads' in one where all are C, in stretches of bounded length; user components wake
where their sleeps end.  A mixin of Hal, as the interpreter's interp_*.py are of its
class, with no state of its own: the state (threads, time_ns, running, batch, passing,
users, the C threads' table) lives in ``Hal.__init__``."""
from __future__ import annotations

import math
from typing import List

from .._hal import ffi, lib
from .threads import Thread, _CRun
from .values import HalError, show_number

STRETCH_TICKS = 1 << 16  # ticks of the fastest thread in one stretch of Hal.advance


class _SimulatedTime:
    """Hal.advance and the threads' ticks it runs (a mixin of Hal)."""

    # -- simulated time ------------------------------------------------------------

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
        stretch = STRETCH_TICKS * self._threads_plan()[3]
        while self.time_ns < end:
            self._run_stretch(min(end, self.time_ns + stretch))

    def _threads_plan(self) -> tuple:
        """(layout, the threads by period, whether all are C, the fastest period), made
        again only when threads or their functions change (Hal.layout): a run asks for
        it every stretch."""
        plan = self._stretch_plan
        if plan is None or plan[0] != self.layout:
            threads = sorted(self.threads.values(), key=lambda t: t.period)
            plan = (self.layout, threads, all(t.all_c() for t in threads),
                    min(t.period for t in threads))
            self._stretch_plan = plan
        return plan

    def _run_stretch(self, end: int) -> None:
        _, threads, all_c, _ = self._threads_plan()
        # ticks are events ordered by (time, rank): rank puts the faster thread first
        due = [(self.time_ns // t.period + 1) * t.period for t in threads]
        if self.batch and all_c:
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
        if self._c_threads is None or self._c_threads[0] != self.layout:
            runs = [_CRun(t.functions) for t in threads]
            table = ffi.new("dk_hal_thread[]", len(threads))
            for row, t, run in zip(table, threads, runs):
                row.calls, row.n_calls, row.period_ns = run.calls, len(run.functions), t.period
            preparers = [[f.prepare for f in t.functions if f.prepare is not None]
                         for t in threads]
            self._c_threads = (self.layout, table, runs, ffi.new("ptrdiff_t[2]"), preparers)
        _, table, runs, failed, preparers = self._c_threads
        no_passing = not self.passing
        for row, t, when, prepares in zip(table, threads, due, preparers):
            row.next_ns, row.ticks, row.no_passing = when, t.ticks, no_passing
            if prepares:
                k = max((end - when) // t.period + 1, 0)  # its ticks in this stretch
                for prepare in prepares:
                    prepare(k)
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
