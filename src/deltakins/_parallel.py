"""Running the C batch kernels on every core.

The kernels keep no state (csrc/ has no globals) and cffi releases the GIL around each
call, so a large batch splits into contiguous row ranges that threads process at once.
Small batches stay on the calling thread: below MIN_ROWS_PER_THREAD rows a thread costs
more than it saves.
"""
from __future__ import annotations

import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Optional

MIN_ROWS_PER_THREAD = 32768

_lock = threading.Lock()
_pool: Optional[ThreadPoolExecutor] = None
_threads: Optional[int] = None


def _default_threads() -> int:
    env = os.environ.get("DELTAKINS_NUM_THREADS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            raise ValueError(f"DELTAKINS_NUM_THREADS={env!r} is not a whole number") from None
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


def get_num_threads() -> int:
    """Threads a large batch is split over (default: DELTAKINS_NUM_THREADS, else the
    cores this process may run on)."""
    global _threads
    if _threads is None:
        _threads = _default_threads()
    return _threads


def set_num_threads(n: Optional[int]) -> None:
    """Use ``n`` threads for large batches (1: no threads); None restores the default."""
    global _threads, _pool
    if n is not None and (not isinstance(n, int) or n < 1):
        raise ValueError(f"number of threads must be a positive integer, not {n!r}")
    with _lock:
        _threads = n
        if _pool is not None:
            _pool.shutdown(wait=True)
            _pool = None


def _executor(workers: int) -> ThreadPoolExecutor:
    global _pool
    with _lock:
        if _pool is None or _pool._max_workers != workers:  # noqa: SLF001
            if _pool is not None:
                _pool.shutdown(wait=True)
            _pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="deltakins")
        return _pool


def _forget_pool_after_fork() -> None:
    # A forked child inherits the pool object but not its threads: work handed to it
    # would wait forever.  The child makes a new pool when it needs one.
    global _pool, _lock
    _pool = None
    _lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_pool_after_fork)


def run_split(n: int, call: Callable[[int, int], int]) -> int:
    """``call(lo, hi)`` over contiguous ranges covering ``[0, n)``, in parallel when the
    batch is large; returns the sum of the calls' results."""
    workers = min(get_num_threads(), n // MIN_ROWS_PER_THREAD)
    if workers <= 1:
        return call(0, n)
    edges = [n * k // workers for k in range(workers + 1)]
    pool = _executor(workers)
    futures = [pool.submit(call, lo, hi) for lo, hi in zip(edges[:-1], edges[1:])]
    return sum(f.result() for f in futures)
