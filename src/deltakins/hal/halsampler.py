"""LinuxCNC's ``halsampler``: the user program that copies a sampler's FIFO to text,
as a user component in simulated time (``loadusr [-w] halsampler [-c CHAN] [-n COUNT]
[-t] [FILENAME]``; see :mod:`.user` and :mod:`.sampler`).

As LinuxCNC's: it makes the component ``halsamplerCHAN``, reads FIFO CHAN (0 by
default) row by row and prints a line per sample: with -t the sample number first,
then every pin in cfg order, each followed by one space, floats as C's ``%f``, bits
0/1, s32 and u32 as integers; a line ``overrun`` before a sample whose number is not
the one expected (the first it reads is expected to be 0: a halsampler started after
samples were taken says so).  With -n it ends after COUNT samples (so ``loadusr -w``
returns then), without it it runs until the HAL closes.  Lines go to FILENAME
(truncated first; relative to the working directory, as a program's are) or to
halcmd's output.

Polling, in simulated time: when the FIFO is empty LinuxCNC's sleeps and looks again
(a 10 ms sleep in its source, which uspace clamps to 10 us: it keeps up with any
thread).  Here the sleep lasts until the ticks of the sampler's thread can have
written the rows still wanted (at most the FIFO's room, at most 10 ms): the same rows
as a reader that keeps up, and a ``-w`` that returns at the tick of the last sample,
without a wake-up for every 10 us.  Waiting (-w) for samples that cannot come (the
function in no thread, the HAL not started, enable FALSE and unlinked) is an error
here, where LinuxCNC would wait for ever.
"""
from __future__ import annotations

import math
import sys
import time
from typing import List, Optional

from deltakins.hal import user
from deltakins.hal.core import BIT, FLOAT, Component, HalError

POLL_S = 0.010      # LinuxCNC's hal_stream_wait_readable between two looks at the FIFO
MAX_CHANNELS = 8    # LinuxCNC's MAX_SAMPLERS


class Options:
    def __init__(self, argv: List[str]):
        """halsampler's arguments, parsed as its C does: options until the first word
        that is not one, then at most one file name."""
        self.channel, self.count, self.tag, self.filename = 0, -1, False, None
        words, k = list(argv), 0
        while k < len(words) and words[k].startswith("-"):
            flag, rest = words[k][1:2], words[k][2:]
            if flag in ("c", "n"):
                if not rest:
                    k += 1
                    if k >= len(words):
                        raise HalError(f"halsampler: ERROR: -{flag} needs a number")
                    rest = words[k]
                try:
                    value = int(rest, 10)
                except ValueError:
                    value = None
                if flag == "c":
                    if value is None or not 0 <= value < MAX_CHANNELS:
                        raise HalError(f"halsampler: ERROR: invalid channel number '{rest}'")
                    self.channel = value
                else:
                    if value is None or value < 0:
                        raise HalError(f"halsampler: ERROR: invalid sample count '{rest}'")
                    self.count = value
            elif flag == "t":
                self.tag = True
            else:
                raise HalError(f"halsampler: ERROR: unknown option '{words[k][1:]}'")
            k += 1
        names = words[k:]
        if len(names) > 1:
            raise HalError("halsampler: ERROR: At most one filename may be specified")
        self.filename = names[0] if names else None


def _float(v: float) -> str:
    if v != v:  # C's printf shows the sign of a NaN
        return "-nan" if math.copysign(1.0, v) < 0 else "nan"
    return "%f" % v


def _bit(v: float) -> str:
    return "1" if v else "0"


def _int(v: float) -> str:
    return "%d" % int(v)


def formatters(types) -> list:
    """halsampler's text for each column of a row after the sample number."""
    return [_float if t == FLOAT else _bit if t == BIT else _int for t in types]


def lines(rows, types, tag: bool, expected: int):
    """The lines of rows (Sampler.read's), LinuxCNC's way, and the sample number
    expected next: a line ``overrun`` before a row that is not the one expected."""
    fmt = formatters(types)
    out = []
    for row in rows.tolist():
        num = int(row[0])
        if num != expected:
            out.append("overrun")
        expected = (num + 1) & 0xFFFFFFFF
        fields = ["%d" % (num - (1 << 32) if num >= 1 << 31 else num)] if tag else []
        fields += [f(v) for f, v in zip(fmt, row[1:])]
        out.append(" ".join(fields) + " ")
    return out, expected


def _wait_s(hal, sampler, wanted: int, waited_for: bool) -> float:
    """How long to sleep on an empty FIFO: until the sampler's ticks can have written
    the rows still wanted (at most its room, at most POLL_S), POLL_S when no tick is
    coming."""
    thread = sampler.function.thread
    if thread is None or not hal.running:
        if waited_for:
            why = ("is in no thread (addf it)" if thread is None else
                   "is in a thread that was not started (start)")
            raise HalError(f"halsampler: waiting for samples that cannot come: "
                           f"{sampler.function.name} {why}")
        return POLL_S
    enable = sampler.enable
    if (waited_for and enable.signal is None and not enable.value
            and not any(u.alive for u in hal.users if u is not user.current())):
        raise HalError(f"halsampler: waiting for samples that cannot come: "
                       f"{enable.name} is FALSE")
    period = thread.period
    now = hal.time_ns
    first = (now // period + 1) * period
    k = max(1, min(wanted, sampler.depth - 1, int(POLL_S * 1e9) // period))
    return (first + (k - 1) * period - now) * 1e-9


def main(argv: Optional[List[str]] = None) -> int:
    me = user.current()
    if me is None:
        raise HalError("halsampler runs as a user component: loadusr halsampler ...")
    opts = Options(sys.argv[1:] if argv is None else argv)
    if me.waited_for and opts.count < 0:
        raise HalError("halsampler: loadusr -w halsampler without -n COUNT never returns")
    hal = me.hal
    stream = open(opts.filename, "w", encoding="ascii", newline="\n") if opts.filename else None
    comp = None
    try:
        comp = Component(hal, f"halsampler{opts.channel}")
        comp.ready()
        samplers = getattr(hal, "samplers", [])
        if opts.channel >= len(samplers):
            raise HalError(f"halsampler: hal_stream_attach: no sampler.{opts.channel} "
                           "(loadrt sampler depth=D cfg=S first)")
        sampler = samplers[opts.channel]
        remaining, expected, stopping = opts.count, 0, False
        while remaining != 0:
            waiting = sampler.rows_waiting
            if waiting == 0:
                if stopping:
                    break
                wanted = remaining if remaining > 0 else sampler.depth
                try:
                    time.sleep(_wait_s(hal, sampler, wanted, me.waited_for))
                except KeyboardInterrupt:
                    # stopped (the HAL closes): LinuxCNC's, polling every few us, would
                    # have printed the rows taken up to now: so are they here
                    stopping = True
                continue
            rows = sampler.read(waiting if remaining < 0 else min(waiting, remaining))
            text, expected = lines(rows, sampler.types, opts.tag, expected)
            if stream is not None:
                stream.write("\n".join(text) + "\n")
                stream.flush()
            else:
                for line in text:
                    me.out(line)
            if remaining > 0:
                remaining -= len(rows)
    finally:
        if stream is not None:
            stream.close()
        if comp is not None:
            hal.components.pop(comp.name, None)  # hal_exit: the component is gone
    return 0


if __name__ == "__main__":
    main()
