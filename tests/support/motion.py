"""Motion fed by hand: blocks as the planner makes them (planned times on the servo grid),
events, a HAL with only motmod (and what a test adds), run to its end; a part sensor's
lines.  For the tests of motion's I/O here and against LinuxCNC's own session."""
import numpy as np

from deltakins.hal import Hal, Halcmd
from deltakins.hal.motion import Motion
from deltakins.planner.path import Source
from deltakins.planner.trajectory import Block, Event

T = 0.001  # s: the servo period of every machine here


# -- blocks as the planner makes them: planned times on the servo grid -------------------

def move(t0, n, x0=0.0, speed=10.0, events=(), line=3):
    """n samples after t0 (planned time, s) moving x from x0 at speed mm/s."""
    t = (round(t0 / T) + np.arange(1, n + 1)) * T  # whole servo periods, as the planner's
    points = np.zeros((n, 4))
    points[:, 0] = x0 + speed * (t - t0)
    points[:, 2] = -900.0
    joints = np.zeros((n, 4))
    joints[:, 0] = points[:, 0]
    return Block(t, points, joints, np.full(n, line), ["p.ngc"] * n, list(events))


def still(events):
    """A block of events only (a stop: M3, M7, M64, M66 between two moves)."""
    return Block(np.zeros(0), np.zeros((0, 4)), np.zeros((0, 4)), np.zeros(0, int), [], list(events))


def ev(time, kind, *detail, line=12):
    return Event(time, kind, Source("p.ngc", line), tuple(detail))


BARE = """loadrt motmod {args}
addf motion-controller servo-thread
{extra}
"""


def machine(blocks, args="", extra="", max_time=None, **options):
    """A HAL with motion (motmod's arguments ``args``) fed ``blocks``; ``extra``: more
    halcmd lines (components after motion in the servo thread)."""
    hal = Hal(max_time=max_time)
    made = {}

    def motmod(h):
        made["motion"] = Motion(h, iter(blocks), **options)
    Halcmd(hal, out=lambda s: None, modules={"motmod": motmod}).run_text(
        BARE.format(args=args, extra=extra))
    hal.start()
    return hal, made["motion"]


def run_out(hal, motion, limit=30.0):
    while not motion.done:
        assert hal.time_ns * 1e-9 < limit
        hal.advance(0.05)
    motion.flush()
    return motion.trace()


def sensor(first, interval=0.0, hold=0.0, name="sensor", pin="motion.digital-in-00", pick=None):
    """partsensor lines: a part (the input high) from first, every interval, for hold s."""
    lines = [f"loadrt partsensor names={name}", f"addf {name} servo-thread",
             f"setp {name}.first {first!r}", f"setp {name}.interval {interval!r}",
             f"setp {name}.hold {hold!r}", f"net {name}-out {name}.out => {pin}"]
    if pick:
        lines.append(f"net {name}-pick {pick} => {name}.pick")
    return "\n".join(lines)
