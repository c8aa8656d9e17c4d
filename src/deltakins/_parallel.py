"""Running the C batch kernels on every core.

The kernels keep no state (csrc/ has no globals) and cffi releases the GIL around each
call, so a large batch splits into contiguous row ranges that threads process at once.
Small batches stay on the calling thread: below MIN_ROWS_PER_THREAD rows a thread costs
more than it saves.  A point's answer does not depend on the split, so results are bit
for bit those of one thread.

Any number of Python threads may call at once, and :func:`set_num_threads` may be
called meanwhile: a pool is never shut down under a call that uses it.  Changing the
number of threads retires the pool (new calls get a new one), and the last call still
using the retired pool shuts it down.
"""
from __future__ import annotations

import os
import threading
from typing import Callable, List, Optional

from . import limits

MIN_ROWS_PER_THREAD = 32768

_lock = threading.Lock()
_threads: Optional[int] = None


class _Pool:
    """A thread pool and how many calls are using it."""

    def __init__(self, threads: int):
        self.threads = threads
        # (imported here: concurrent.futures brings logging, which a run without a
        # large batch never needs)
        from concurrent.futures import ThreadPoolExecutor

        # the calling thread works on one range itself: the pool needs one thread fewer
        self.executor = ThreadPoolExecutor(max_workers=max(1, threads - 1),
                                           thread_name_prefix="deltakins")
        self.users = 0
        self.retired = False

    def retire(self) -> None:
        """No new calls (under _lock); shut down now if no call is using it."""
        self.retired = True
        if self.users == 0:
            self.executor.shutdown(wait=False)


_pool: Optional[_Pool] = None


def _check_threads(n, what: str) -> int:
    if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= limits.MAX_KINEMATICS_THREADS:
        raise ValueError(f"{what} must be a whole number from 1 to "
                         f"{limits.MAX_KINEMATICS_THREADS}, not {n!r}")
    return n


def _default_threads() -> int:
    env = os.environ.get("DELTAKINS_NUM_THREADS", "").strip()
    if env:
        try:
            value = int(env)
        except ValueError:
            raise ValueError(f"DELTAKINS_NUM_THREADS={env!r} is not a whole number") from None
        return min(max(1, value), limits.MAX_KINEMATICS_THREADS)
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return min(max(1, cores), limits.MAX_KINEMATICS_THREADS)


def get_num_threads() -> int:
    """Threads a large batch is split over (default: DELTAKINS_NUM_THREADS, else the
    cores this process may run on; at most limits.MAX_KINEMATICS_THREADS)."""
    global _threads
    n = _threads
    if n is None:
        n = _threads = _default_threads()
    return n


def set_num_threads(n: Optional[int]) -> None:
    """Use ``n`` threads for large batches (1: no threads); None restores the default.
    Safe while other threads are computing: their calls finish on the pool they began
    with."""
    global _threads, _pool
    if n is not None:
        _check_threads(n, "the number of threads")
    with _lock:
        _threads = n
        if _pool is not None:
            _pool.retire()
            _pool = None


def _acquire(threads: int) -> _Pool:
    global _pool
    with _lock:
        if _pool is None or _pool.threads != threads:
            if _pool is not None:
                _pool.retire()
            _pool = _Pool(threads)
        _pool.users += 1
        return _pool


def _release(pool: _Pool) -> None:
    with _lock:
        pool.users -= 1
        if pool.retired and pool.users == 0:
            pool.executor.shutdown(wait=False)


def _forget_pool_after_fork() -> None:
    # A forked child inherits the pool object but not its threads: work handed to it
    # would wait forever.  The child makes a new pool when it needs one.
    global _pool, _lock
    _pool = None
    _lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool_after_fork)


def run_split(n: int, call: Callable[[int, int], int], min_rows: int = MIN_ROWS_PER_THREAD) -> int:
    """``call(lo, hi)`` over contiguous ranges covering ``[0, n)``, in parallel when the
    batch is large (at least ``min_rows`` rows a thread); returns the sum of the calls'
    results.  Returns (or raises) only when every range is done: no thread still
    writes into the caller's arrays."""
    threads = get_num_threads()
    workers = min(threads, n // max(1, min_rows))
    if workers <= 1:
        return call(0, n)
    edges = [n * k // workers for k in range(workers + 1)]
    ranges = list(zip(edges[:-1], edges[1:]))
    pool = _acquire(threads)
    try:
        jobs: List[_Job] = []
        try:
            inline = []
            for lo, hi in ranges[1:]:
                job = _Job(call, lo, hi)
                jobs.append(job)  # (before it is handed over: see _Job)
                try:
                    pool.executor.submit(job.run)
                except RuntimeError:  # the interpreter is shutting down: no new threads
                    job.cancel()
                    inline.append((lo, hi))
            total = call(*ranges[0]) + sum(call(lo, hi) for lo, hi in inline)
        finally:
            _wait_all(jobs)
        return total + sum(job.result() for job in jobs if not job.dropped)
    finally:
        _release(pool)


class _Job:
    """One range handed to the pool, known to the caller before it is handed over: an
    interrupt at any point of run_split (even inside the pool's submit) leaves every
    range either run to its end, which the caller waits for, or never run (cancel: it
    will not start), never one still writing into arrays the caller has let go."""

    __slots__ = ("call", "lo", "hi", "lock", "started", "dropped", "finished", "value", "error")

    def __init__(self, call, lo: int, hi: int):
        self.call, self.lo, self.hi = call, lo, hi
        self.lock = threading.Lock()
        self.started = self.dropped = False
        self.finished = threading.Event()
        self.value, self.error = 0, None

    def run(self) -> None:
        with self.lock:
            if self.dropped:
                return
            self.started = True
        try:
            self.value = self.call(self.lo, self.hi)
        except BaseException as exc:  # noqa: BLE001 - the caller's, from result()
            self.error = exc
        finally:
            self.finished.set()

    def cancel(self) -> bool:
        """Never start it (False: it has started)."""
        with self.lock:
            if not self.started:
                self.dropped = True
            return self.dropped

    def result(self) -> int:
        if self.error is not None:
            raise self.error
        return self.value


def _wait_all(jobs: List[_Job]) -> None:
    """Until every range is done or dropped, through a KeyboardInterrupt or any
    exception a signal handler raises meanwhile (raised again afterwards, the ranges
    not yet started then dropped): the workers write into the caller's arrays, which
    must outlive them (unwound early, the caller's frame would free them under the C
    code: a segfault)."""
    interrupted: Optional[BaseException] = None
    for job in jobs:
        while True:
            try:
                if interrupted is not None and job.cancel():
                    break  # (interrupted: what has not started never will)
                job.finished.wait()
                break
            except BaseException as exc:  # noqa: BLE001 - raised again below
                interrupted = interrupted or exc
    if interrupted is not None:
        raise interrupted
