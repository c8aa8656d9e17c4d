"""``deltakins latency-test``: the HAL threads' timing jitter, as LinuxCNC's latency-test
(its verdict is deltakins.hal.realtime's)."""
from __future__ import annotations

import math
import sys
from typing import List

from . import EXIT_BAD_INPUT, EXIT_OK
from .common import _default_config


def cmd_latency_test(args) -> int:
    from ..config import Ini
    from ..hal import Hal
    from ..hal.realtime import (JITTER_GOOD_US, JITTER_USABLE_US, jitter_verdict,
                                latency_problem, max_step_rate, run_realtime)

    ini = Ini.read(args.config or str(_default_config()))
    base = int(args.base_period if args.base_period is not None
               else ini.number("EMCMOT", "BASE_PERIOD", 25000))
    servo = int(args.servo_period if args.servo_period is not None
                else ini.number("EMCMOT", "SERVO_PERIOD", 1000000))
    problem = latency_problem(base, servo, args.seconds)
    if problem:
        print(f"deltakins latency-test: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    hal = Hal(max_time=None)  # as LinuxCNC's latency-test: two threads with nothing in them
    if base:  # BASE_PERIOD = 0: a machine without a base thread, as motmod reads it
        hal.newthread("base-thread", base)
    hal.newthread("servo-thread", servo)
    hal.start()
    st = run_realtime(hal, args.seconds)
    print(f"latency-test: {args.seconds:g} s, SCHED_FIFO {'yes' if st.fifo else 'no'}, "
          f"pinned to one CPU {'yes' if st.affinity else 'no'}")
    for name in [n for n in ("base-thread", "servo-thread") if n in st.threads]:
        t = st.threads[name]
        print(f"  {name:<12} period {t.period:>8} ns: {t.ticks} ticks, {t.overruns} overruns, "
              f"jitter p50 {t.p50_us:.1f} µs, p99 {t.p99_us:.1f} µs, max {t.max_us:.1f} µs")
    jmax = max(t.max_us for t in st.threads.values())
    print(f"  max jitter: {jmax:.1f} µs")
    print("  servo-thread jitter histogram:")
    for line in _jitter_histogram(st.threads["servo-thread"].jitter / 1e3):
        print(line)
    verdict, rate = jitter_verdict(jmax), max_step_rate(base, jmax)
    print(f"  {verdict} (LinuxCNC: under {JITTER_GOOD_US:g} µs very good, "
          f"{JITTER_GOOD_US:g}-{JITTER_USABLE_US:g} µs usable for software stepping)")
    print(f"  software stepgen max step rate ~ 1/(2*(base_period + max jitter)) = {rate:,.0f} steps/s")
    return EXIT_OK


def _jitter_histogram(jitter_us, width: int = 40) -> List[str]:
    """The lines of the jitter's (us) histogram as latency-test prints it."""
    import numpy as np

    edges = [0, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, math.inf]
    counts = np.histogram(np.clip(jitter_us, 0, None), bins=edges[:-1] + [1e300])[0]
    top = max(int(counts.max()), 1)
    lines = []
    for lo, hi, n in zip(edges, edges[1:], counts):
        label = f"{lo:>5g}-{hi:<5g} µs" if hi != math.inf else f"{lo:>5g}+      µs"
        bar = "#" * (math.ceil(width * n / top) if n else 0)
        lines.append(f"    {label} {int(n):>7} {bar}".rstrip())
    return lines
