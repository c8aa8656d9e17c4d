"""motion-controller in C (csrc/hal/components/dk_motion.c) against the Python motion module it
replaced (with the events applied at their samples' times, as motion applies them
since it has synchronised outputs, and LinuxCNC's I/O and spindle pins beside): the
same pins, trace, events, aborts and following errors, to the bit, on
the same blocks (a real program, an enable that drops, a following error that trips,
blocks of one sample and of none, a trace buffer far smaller than the run); and the
C function's refusals, and the HAL's retry of a C function."""
import itertools
import math
import random
import struct
import sys
from typing import Iterator, List, Optional, Tuple

import numpy as np
import pytest
from support import ROOT

from deltakins._hal import ffi, lib
from deltakins.config import Ini
from deltakins.gcode import interpret
from deltakins.hal import Hal, Halcmd
from deltakins.hal.core import BIT, FLOAT, IN, OUT, S32, Component, HalError, show_number
from deltakins.hal.motion import AXES, OUTPUTS, SPINDLE_OTHERS, SPINDLE_OUTPUTS, Motion
from deltakins.kinematics import Delta
from deltakins.planner import Planner, limits_from_ini, segments
from deltakins.planner.trajectory import Block, Event
from deltakins.run import ferror_limits, home_point

# The C's current-vel distance is a port of CPython 3.10/3.11's math.dist (correctly
# rounded in nearly every case, and the same bits as the Python tick it replaced).  Other
# Pythons have another math.dist (3.12 changed the algorithm): there the reference tick
# takes the C's distance, and the distance itself is held to 1 ulp of math.dist.
SAME_DIST = sys.version_info[:2] in ((3, 10), (3, 11))


def _dist(p, q) -> float:
    if SAME_DIST:
        return math.dist(p, q)
    out = ffi.new("double *")
    lib.dk_motion_dist(len(p), ffi.new("double[]", list(p)), ffi.new("double[]", list(q)), out)
    return out[0]

SIM = ROOT / "configs" / "sim.ini"
PARPORT = ROOT / "configs" / "parport.ini"
PROGRAM = ROOT / "gcode" / "pick_and_place.ngc"
PERIOD = 1_000_000  # ns, sim.ini's servo period
SIM_HAL = (ROOT / "hal" / "sim.hal").read_text()
# motion alone in a servo thread: nothing feeds the joints back (motor-pos-fb stays 0)
BARE_HAL = """loadrt [EMCMOT]EMCMOT servo_period_nsec=[EMCMOT]SERVO_PERIOD
addf motion-controller servo-thread
"""
BAD = -lib.DK_BAD_ARGUMENT


# -- the reference: the Python motion module as it was (src/deltakins/hal/motion.py
# before motion-controller became C), and run.py's trace-recorder beside it ----------

class ReferenceMotion:
    def __init__(self, hal: Hal, blocks: Iterator, joints: int = 4,
                 ferror: Optional[List[Tuple[float, float, float]]] = None):
        """``ferror``: per joint (FERROR, MIN_FERROR, MAX_VELOCITY) as LinuxCNC's INI has
        them; a following error beyond the limit aborts the program (None: unchecked)."""
        self.hal = hal
        self.comp = c = Component(hal, "motmod", prefix="")
        self.ferror = ferror
        self.joints = joints
        for n in range(joints):
            for name, kind, d in (("pos-cmd", FLOAT, OUT), ("motor-pos-cmd", FLOAT, OUT),
                                  ("motor-pos-fb", FLOAT, IN), ("f-error", FLOAT, OUT),
                                  ("amp-enable-out", BIT, OUT), ("f-error-lim", FLOAT, OUT),
                                  ("f-errored", BIT, OUT)):
                c.newpin(f"joint.{n}.{name}", kind, d)
        for a in AXES:
            c.newpin(f"axis.{a}.pos-cmd", FLOAT, OUT)
        c.newpin("motion.program-line", S32, OUT)
        c.newpin("motion.current-vel", FLOAT, OUT)
        c.newpin("motion.in-position", BIT, OUT)
        c.newpin("motion.enable", BIT, IN).value = True
        for k in range(OUTPUTS):
            c.newpin(f"motion.digital-in-{k:02d}", BIT, IN)
            c.newpin(f"motion.digital-out-{k:02d}", BIT, OUT)
            c.newpin(f"motion.analog-in-{k:02d}", FLOAT, IN)
            c.newpin(f"motion.analog-out-{k:02d}", FLOAT, OUT)
        for name, kind, d in SPINDLE_OUTPUTS + SPINDLE_OTHERS:
            c.newpin(f"spindle.0.{name}", kind, d)
        c.pins["spindle.0.brake"].value = c.pins["spindle.0.at-speed"].value = True
        c.export("motion-controller", self.tick)
        c.export("motion-command-handler", lambda period: None)
        # loaded as motmod: its servo thread, as LinuxCNC's (and the C module) make it
        options = getattr(hal, "module_options", None) or {}
        if int(options.get("base_period_nsec", 0)):
            hal.newthread("base-thread", int(options["base_period_nsec"]))
        hal.newthread("servo-thread", int(options.get("servo_period_nsec", 1_000_000)))
        c.ready()
        self.pins = c.pins
        self._blocks = blocks
        self._block = None
        self._k = 0
        self.done = False
        self.time = 0.0
        self.last: Optional[np.ndarray] = None
        self._max_ferror = [0.0] * joints
        self._vel_cmd = [0.0] * joints  # deg/s, of the last command
        self._rows: list = []
        self._bind()
        self.events: List = []
        self._pending: List = []  # events loaded, not yet applied
        self.aborted: Optional[str] = None  # why the program stopped early

    def _bind(self) -> None:
        """The cells behind the pins each tick touches, looked up once per wiring (a
        pin's cell is the signal's once linked): a name lookup and a property per pin
        and tick would be most of the tick."""
        p = self.pins
        self._joint_cells = [tuple(p[f"joint.{n}.{name}"]._cell for name in
                                   ("amp-enable-out", "motor-pos-cmd", "motor-pos-fb", "f-error",
                                    "pos-cmd", "f-error-lim", "f-errored"))
                             for n in range(self.joints)]
        self._axis_cells = [p[f"axis.{a}.pos-cmd"]._cell for a in AXES]
        self._enable, self._vel, self._line, self._inpos = (
            p[name]._cell for name in ("motion.enable", "motion.current-vel",
                                       "motion.program-line", "motion.in-position"))
        self._wiring = self.hal.wiring

    @property
    def max_ferror(self) -> np.ndarray:
        """The largest |following error| of each joint so far, deg."""
        return np.array(self._max_ferror)

    def _next_sample(self):
        while self._block is None or self._k >= len(self._rows):
            try:
                self._block = next(self._blocks)
            except StopIteration:
                return None
            self._k = 0
            b = self._block
            # Python floats, row by row: indexing numpy arrays per tick costs more
            self._rows = list(zip(b.t.tolist(), b.points.tolist(), b.joints.tolist(),
                                  np.asarray(b.lines).tolist()))
            self._pending.extend(b.events)
        row = self._rows[self._k]
        self._k += 1
        return row

    def _apply_events(self, t: Optional[float], period: int) -> None:
        """The events due: at the first sample at or after their time, before it is
        commanded (with no sample left, all of them, at this tick's time), each
        recorded with the time it took effect."""
        if t is not None and not math.isfinite(t):
            return  # the sample aborts the program
        at = t if t is not None else self.time + period * 1e-9
        while self._pending and (t is None or not self._pending[0].time > t):
            e = self._pending.pop(0)
            self.events.append(Event(at, e.kind, e.source, tuple(e.detail)))
            if e.kind == "output":
                self.pins[f"motion.digital-out-{e.detail[0]:02d}"].value = bool(e.detail[1])

    def tick(self, period: int) -> None:
        if self._wiring != self.hal.wiring:
            self._bind()
        enabled = self._enable[0]
        worst = self._max_ferror
        running = not self.done
        checked = self.ferror is not None and running
        lost = None  # (joint, value): the first feedback that is not finite
        for n, (amp, cmd, fb, ferr, _, lim, errored) in enumerate(self._joint_cells):
            amp[0] = enabled
            feedback = fb[0]
            fe = cmd[0] - feedback
            ferr[0] = fe
            if abs(fe) > worst[n]:
                worst[n] = abs(fe)
            if running and lost is None and not math.isfinite(feedback):
                lost = (n, feedback)
            if checked:
                # LinuxCNC's rule: the limit grows with the commanded speed, from
                # MIN_FERROR at rest to FERROR at MAX_VELOCITY
                most, least, vmax = self.ferror[n]
                limit = max(least, most * abs(self._vel_cmd[n]) / vmax if vmax > 0 else most)
                lim[0] = limit
                if abs(fe) > limit:
                    errored[0] = True
                    self.aborted = (f"joint {n} following error: {fe:.4f} deg, beyond its limit "
                                    f"{limit:.4f} deg, at t = {self.time:.3f} s")
                    self.done = True
        if lost is not None:  # a fault, in place of any following error of this tick
            n, value = lost
            self.aborted = (f"joint {n} feedback (joint.{n}.motor-pos-fb) is {show_number(value)} "
                            f"at t = {self.time:.3f} s")
            self.done = True
        if self.done:
            return
        if not enabled:
            # as LinuxCNC's motion when the machine goes off or e-stop opens: the
            # program is aborted, the joints hold where they are
            self.aborted = f"motion.enable went false at t = {self.time:.3f} s"
            self.done = True
            self._vel[0] = 0.0
            return
        sample = self._next_sample()
        self._apply_events(sample[0] if sample is not None else None, period)
        if sample is None:
            self.done = True
            self._inpos[0] = True
            self._vel[0] = 0.0
            return
        t, point, joints, line = sample
        named = [("its time", t)] + list(zip("xyza", point[:4])) + \
            [(f"joint {n}", v) for n, v in enumerate(joints[:3])]
        bad = next(((what, v) for what, v in named if not math.isfinite(v)), None)
        if bad is not None:  # nothing of it is commanded
            self.aborted = (f"the planned sample after t = {self.time:.3f} s (program line "
                            f"{line}) has {bad[0]} = {show_number(bad[1])}: not commanded")
            self.done = True
            return
        dt = t - self.time
        moving = dt > 0 and self.last is not None
        vel_cmd = self._vel_cmd
        for n, (_, cmd, _, _, pos, _, _) in enumerate(self._joint_cells):
            value = joints[n] if n < 3 else point[3]
            if moving:
                vel_cmd[n] = (value - cmd[0]) / dt
            pos[0] = cmd[0] = value
        for cell, v in zip(self._axis_cells, point):
            cell[0] = v
        if moving:
            self._vel[0] = _dist(point[:3], self.last[:3]) / dt
        self._line[0] = line
        self._inpos[0] = False
        self.last, self.time = point, t


def reference_recorder(hal, motion, thread="servo-thread"):
    """run.py's trace-recorder as it was: a Python function after motion in its thread,
    a row per tick from the pins.  Returns the lists it fills."""
    rec = ([], [], [], [], [])
    rec_t, rec_cmd, rec_pt, rec_fb, rec_line = rec
    p = motion.pins
    pins = ([p[f"joint.{n}.pos-cmd"] for n in range(4)], [p[f"joint.{n}.motor-pos-fb"] for n in range(4)],
            [p[f"axis.{a}.pos-cmd"] for a in "xyza"], p["motion.program-line"])
    cells: list = [None, None]

    def record(period_ns):
        if motion.done or motion.last is None:
            return
        if cells[0] != hal.wiring:
            cells[:] = [hal.wiring, ([q._cell for q in pins[0]], [q._cell for q in pins[1]],
                                     [q._cell for q in pins[2]], pins[3]._cell)]
        cmd, fb, pt, line = cells[1]
        rec_t.append(motion.time)
        rec_cmd.append([c[0] for c in cmd])
        rec_fb.append([c[0] for c in fb])
        rec_pt.append([c[0] for c in pt])
        rec_line.append(line[0])
    hal.components["motmod"].export("trace-recorder", record)
    hal.addf("trace-recorder", thread)
    return rec


def reference_trace(rec):
    """The recorded lists as run.py turned them into arrays."""
    rec_t, rec_cmd, rec_pt, rec_fb, rec_line = rec
    return (np.array(rec_t), np.array(rec_cmd).reshape(-1, 4), np.array(rec_fb).reshape(-1, 4),
            np.array(rec_pt).reshape(-1, 4), rec_line)


# -- machines, driven side by side ------------------------------------------------------


@pytest.fixture(scope="module")
def program_blocks():
    """pick_and_place.ngc planned on sim.ini, as run_program plans it."""
    ini = Ini.read(SIM)
    robot = Delta.from_ini(ini)
    start = home_point(ini, robot)
    return list(Planner(robot, limits_from_ini(ini), PERIOD * 1e-9).plan(
        segments(interpret(PROGRAM), start=start)))


def lag_feedback(hal, ticks):
    """A drive that follows the command ``ticks`` servo periods late: a Python
    function before motion in the servo thread (where LinuxCNC reads its feedback),
    motor-pos-cmd in, motor-pos-fb out.  (Not after it: the C trace has the feedback
    as motion left it, the old recorder as the last function of the thread did.)"""
    c = Component(hal, "lag")
    for n in range(4):
        c.newpin(f"{n}.in", FLOAT, IN)
        c.newpin(f"{n}.out", FLOAT, OUT)
        hal.net(f"cmd{n}", [f"joint.{n}.motor-pos-cmd", f"lag.{n}.in"])
        hal.net(f"fb{n}", [f"lag.{n}.out", f"joint.{n}.motor-pos-fb"])
    history: list = []

    def run(period):
        history.append([c.pins[f"{n}.in"].value for n in range(4)])
        late = history[max(len(history) - 1 - ticks, 0)]
        for n in range(4):
            c.pins[f"{n}.out"].value = late[n]
    c.export("run", run)
    hal.addf("lag.run", "servo-thread", 1)


def machine(reference, blocks, hal_text=SIM_HAL, ferror=None, setup=None, ini=SIM, **options):
    """A HAL of hal_text (its [SECTION]NAMES from ``ini``) with the C motion (or the
    reference and its recorder) fed ``blocks``; setup(hal) adds to it before the
    recorder is added."""
    hal = Hal()
    holder = {}

    def motmod(h):
        holder["motion"] = (ReferenceMotion(h, iter(blocks), ferror=ferror) if reference
                            else Motion(h, iter(blocks), ferror=ferror, **options))
    from deltakins.run import launcher

    cmd = Halcmd(hal, ini=Ini.read(ini), out=lambda s: None, modules={"motmod": motmod})
    if "iocontrol" in hal_text:  # io, as the INI's [EMCIO]EMCIO has a run load it first
        launcher(cmd.ini, cmd)
    cmd.run_text(hal_text)
    if setup is not None:
        setup(hal)
    motion = holder["motion"]
    rec = reference_recorder(hal, motion) if reference else None
    hal.start()
    return hal, motion, rec


def bits(v):
    """v with every float as its bytes: == is then bit for bit (NaN equals NaN)."""
    if isinstance(v, float):
        return struct.pack("<d", v)
    if isinstance(v, np.ndarray):
        return (v.dtype.str, v.shape, v.tobytes())
    if isinstance(v, (list, tuple)):
        return [bits(x) for x in v]
    return v


def snapshot(motion):
    return {"pins": {name: bits(p.value) for name, p in motion.pins.items()},
            "done": motion.done, "time": bits(motion.time), "last": bits(motion.last),
            "max_ferror": bits(motion.max_ferror), "aborted": motion.aborted,
            "events": list(motion.events)}


CHUNKS = (1, 1, 2, 3, 5, 8, 13, 21, 34, 55, 89, 144, 1000)


def run_both(blocks, hal_text=SIM_HAL, ferror=None, setup=None, chunks=CHUNKS, actions=None,
             after=5, limit=100_000, ini=SIM, **options):
    """The C motion and the reference side by side, ``chunks`` servo periods at a time
    (the C thread runs them in one call where it can); ``actions`` {tick: f(hal)} run
    on both before that tick.  Compares everything after every chunk, and the traces
    at the end; runs ``after`` more ticks once both are done.  Returns the C machine."""
    c = machine(False, blocks, hal_text, ferror, setup, ini, **options)
    r = machine(True, blocks, hal_text, ferror, setup, ini)
    actions = dict(actions or {})
    tick, i, extra = 0, 0, None
    while extra is None or extra > 0:
        if tick + 1 in actions:
            for hal, _, _ in (c, r):
                actions[tick + 1](hal)
        n = chunks[i % len(chunks)]
        i += 1
        later = [k - 1 - tick for k in actions if k - 1 > tick]
        n = min([n] + later + ([extra] if extra is not None else []))
        for hal, _, _ in (c, r):
            hal.advance(n * PERIOD * 1e-9)
        tick += n
        assert snapshot(c[1]) == snapshot(r[1]), f"after tick {tick}"
        if extra is None and c[1].done and r[1].done:
            extra = after
        elif extra is not None:
            extra -= n
        assert tick < limit
    got, want = c[1].trace(), reference_trace(r[2])
    for g, w in zip(got[:4], want[:4]):
        assert bits(g) == bits(w)
    assert got[4].tolist() == want[4] and got[4].dtype == np.int32
    assert c[0].threads["servo-thread"].ticks == r[0].threads["servo-thread"].ticks == tick
    return c


# -- the C motion is the Python module, to the bit -------------------------------------


@pytest.mark.parametrize("checked, capacity", [(False, 4096), (True, 1000)])
def test_pick_and_place_is_the_python_modules(program_blocks, checked, capacity):
    ferror = ferror_limits(Ini.read(SIM)) if checked else None
    hal, motion, _ = run_both(program_blocks, ferror=ferror, trace_capacity=capacity)
    t, cmd, fb, point, line = motion.trace()
    assert len(t) == sum(len(b.t) for b in program_blocks) > 8 * capacity
    assert motion.aborted is None and hal.pins["motion.in-position"].value
    assert [e for e in motion.events if e.kind == "output"]  # the gripper's M64/M65
    np.testing.assert_array_equal(cmd, fb)  # sim.hal loops the command back


def test_the_stepper_machine_is_the_python_modules():
    """parport.ini's HAL: stepgens, the emulated port and the drivers behind it in the
    base thread, the feedback from the drivers; its following-error limits checked."""
    ini = Ini.read(PARPORT)
    robot = Delta.from_ini(ini)
    plan = Planner(robot, limits_from_ini(ini), PERIOD * 1e-9).plan(
        segments(interpret(PROGRAM), start=home_point(ini, robot)))
    blocks = list(itertools.islice(plan, 5))
    hal, motion, _ = run_both(blocks, hal_text=(ROOT / "hal" / "parport.hal").read_text(),
                              ferror=ferror_limits(ini), ini=PARPORT, trace_capacity=500,
                              chunks=(1, 7, 50, 333))
    assert motion.aborted is None and len(motion.trace()[0]) == sum(len(b.t) for b in blocks)
    assert 0 < motion.max_ferror[0] < 1.0


def first_tick_of_block(blocks, index):
    """The tick that commands the first sample of blocks[index] (tick k commands
    sample k - 1): the one that has to load it."""
    return sum(len(b.t) for b in blocks[:index]) + 1


@pytest.mark.parametrize("when", ["first tick", "mid-block", "block used up", "after an empty block"])
def test_dropping_enable_is_the_python_modules(program_blocks, when):
    empty = next(k for k, b in enumerate(program_blocks) if len(b.t) == 0)
    tick = {"first tick": 1, "mid-block": 700, "block used up": first_tick_of_block(program_blocks, 1),
            "after an empty block": first_tick_of_block(program_blocks, empty + 1)}[when]

    def drop(hal):
        hal.setp("motion.enable", "0")

    def raise_again(hal):
        hal.setp("motion.enable", "1")
    hal, motion, _ = run_both(program_blocks, ferror=ferror_limits(Ini.read(SIM)),
                              actions={tick: drop, tick + 3: raise_again}, trace_capacity=64)
    assert motion.aborted == f"motion.enable went false at t = {motion.time:.3f} s"
    assert len(motion.trace()[0]) == tick - 1
    assert motion.done and hal.pins["joint.0.amp-enable-out"].value  # enabled again, still over
    if when == "block used up":  # the next block was never asked for
        assert [(e.kind, e.detail) for e in motion.events] == \
            [(e.kind, e.detail) for e in program_blocks[0].events]


@pytest.mark.parametrize("lag", [None, 3, 20])
def test_following_error_trips_as_the_python_modules(program_blocks, lag):
    """sim.ini's limits.  None: nothing feeds back, and 20 servo periods of lag: the
    arms trip together at the first acceleration (the last of them is reported); 3:
    the A axis alone, seconds into the program."""
    setup = None if lag is None else (lambda hal: lag_feedback(hal, lag))
    hal, motion, _ = run_both(program_blocks, hal_text=BARE_HAL, ferror=ferror_limits(Ini.read(SIM)),
                              setup=setup, trace_capacity=100)
    assert motion.aborted is not None and "following error" in motion.aborted
    tripped = [n for n in range(4) if hal.pins[f"joint.{n}.f-errored"].value]
    assert tripped and f"joint {tripped[-1]} following error" in motion.aborted
    assert len(tripped) == (1 if lag == 3 else 3)  # the arms move alike: they trip alike
    if lag == 3:
        assert motion.time > 5.0 and tripped == [3]


def samples(blocks, start, n, events=(), t=None):
    """A block of n samples of the program's from sample ``start`` on (at other times
    when t is given), with the given events."""
    t_all = np.concatenate([b.t for b in blocks])
    pts = np.concatenate([b.points for b in blocks])
    joints = np.concatenate([b.joints for b in blocks])
    lines = np.concatenate([b.lines for b in blocks])
    sl = slice(start, start + n)
    return Block(t_all[sl] if t is None else np.asarray(t, float), pts[sl], joints[sl], lines[sl],
                 ["p.ngc"] * n, list(events))


def _t(blocks, k):
    """The time of the program's k-th sample, whichever block holds it."""
    return np.concatenate([b.t for b in blocks])[k]


def output(time, index, value):
    return Event(time, "output", None, (index, value, "aux"))


@pytest.mark.parametrize("capacity", [1, 2, 3, 4096])
def test_blocks_of_one_sample_and_of_none(program_blocks, capacity):
    b = program_blocks
    blocks = [samples(b, 0, 0, [output(0.0, 0, True), output(0.0, OUTPUTS - 1, True)]),
              samples(b, 0, 1),
              samples(b, 1, 0), samples(b, 1, 0, [output(0.001, 1, True)]),
              samples(b, 500, 3),
              samples(b, 503, 1, [output(0.5, 0, False), Event(0.5, "dwell", None, (0.1,))]),
              samples(b, 504, 1, t=[_t(b, 503)]),  # no time since the last sample: not moving
              samples(b, 505, 2, t=[_t(b, 502), 0.6]),  # back in time, then a long step
              samples(b, 700, 1),
              samples(b, 0, 0, [output(0.7, 3, True)])]
    run_both(blocks, chunks=(1, 2, 1, 5, 1, 13), trace_capacity=capacity)
    run_both(blocks, ferror=[(0.5, 0.05, 250.0)] * 4, chunks=(1,), trace_capacity=capacity)


def test_a_following_error_as_the_block_is_used_up(program_blocks):
    """The tick that trips is the one that would need the next block: the block is not
    asked for (its events do not come out)."""
    b = program_blocks
    blocks = [samples(b, 0, 1, t=[0.001]), samples(b, 0, 0, [output(0.002, 0, True)]),
              samples(b, 1, 5)]
    blocks[0].joints[:] = 5.0  # deg: nothing feeds back, the next tick is 5 deg off
    hal, motion, _ = run_both(blocks, hal_text=BARE_HAL, ferror=[(1.0, 0.1, 250.0)] * 4,
                              trace_capacity=1)
    assert motion.aborted.startswith("joint 2 following error: 5.0000 deg") and motion.events == []
    assert not hal.pins["motion.digital-out-00"].value


def poisoned_feedback(hal):
    """A drive that passes motor-pos-cmd back as motor-pos-fb, but for the joints and
    values in hal.poison ({joint: value}), which it feeds back instead."""
    c = Component(hal, "drive")
    hal.poison = {}
    for n in range(4):
        c.newpin(f"{n}.in", FLOAT, IN)
        c.newpin(f"{n}.out", FLOAT, OUT)
        hal.net(f"cmd{n}", [f"joint.{n}.motor-pos-cmd", f"drive.{n}.in"])
        hal.net(f"fb{n}", [f"drive.{n}.out", f"joint.{n}.motor-pos-fb"])

    def run(period):
        for n in range(4):
            c.pins[f"{n}.out"].value = hal.poison.get(n, c.pins[f"{n}.in"].value)
    c.export("run", run)
    hal.addf("drive.run", "servo-thread", 1)


@pytest.mark.parametrize("checked", [False, True])
@pytest.mark.parametrize("values", [{2: math.nan}, {1: math.inf}, {3: -math.inf, 0: math.nan}])
def test_non_finite_feedback_aborts_as_the_python_modules(program_blocks, checked, values):
    """Mid-program (tick 700), with and without following-error limits: the first joint
    whose feedback is not finite is named, in place of any following error (an infinite
    one trips its limit too); the feedback made finite again changes nothing."""
    def poison(hal):
        hal.poison.update(values)

    def heal(hal):
        hal.poison.clear()
    ferror = ferror_limits(Ini.read(SIM)) if checked else None
    hal, motion, _ = run_both(program_blocks[:3], hal_text=BARE_HAL, ferror=ferror,
                              setup=poisoned_feedback, actions={700: poison, 702: heal},
                              trace_capacity=64)
    joint = min(values)
    assert motion.aborted == (f"joint {joint} feedback (joint.{joint}.motor-pos-fb) is "
                              f"{show_number(values[joint])} at t = {motion.time:.3f} s")
    # the drive runs before motion: tick 700 reads the poison, tick 699 commanded the last
    assert len(motion.trace()[0]) == 699 and motion.time == _t(program_blocks, 698)
    assert hal.faults() == [motion.aborted]
    assert hal.pins[f"joint.{joint}.f-errored"].value == (checked and math.isinf(values[joint]))


@pytest.mark.parametrize("column", ["t", "x", "a", "joint 0", "joint 2"])
def test_a_non_finite_sample_aborts_as_the_python_modules(program_blocks, column):
    b = program_blocks
    blocks = [samples(b, 0, 300), samples(b, 300, 10), samples(b, 310, 20)]
    where = {"t": ("t", None), "x": ("points", 0), "a": ("points", 3), "joint 0": ("joints", 0),
             "joint 2": ("joints", 2)}[column]
    array = getattr(blocks[1], where[0])
    if where[1] is None:
        array[4] = math.nan
    else:
        array[4, where[1]] = math.inf
    hal, motion, _ = run_both(blocks, trace_capacity=50)
    what = {"t": "its time"}.get(column, column)
    value = "nan" if column == "t" else "inf"
    assert motion.aborted == (f"the planned sample after t = {motion.time:.3f} s (program line "
                              f"{blocks[1].lines[4]}) has {what} = {value}: not commanded")
    assert len(motion.trace()[0]) == 304 and motion.time == blocks[1].t[3]
    assert all(math.isfinite(p.value) for p in motion.pins.values() if p.type == FLOAT)


def test_no_blocks_at_all():
    hal, motion, _ = run_both([])
    assert motion.done and motion.last is None and motion.aborted is None
    assert all(len(a) == 0 for a in motion.trace())


def test_tick_outside_a_thread_is_the_python_modules(program_blocks):
    """Motion.tick(period), as bench_hal's plain loop calls it."""
    blocks = program_blocks[:4]
    c = machine(False, blocks, trace_capacity=5)
    r = machine(True, blocks)
    for _ in range(sum(len(b.t) for b in blocks) + 3):
        c[1].tick(PERIOD)
        r[1].tick(PERIOD)
        assert snapshot(c[1]) == snapshot(r[1])
    assert c[1].done and len(c[1].trace()[0]) == sum(len(b.t) for b in blocks)


def test_the_trace_drains_and_can_be_off(program_blocks):
    blocks = program_blocks[:3]
    n = sum(len(b.t) for b in blocks)
    hal, motion, _ = machine(False, blocks, trace_capacity=7)
    hal.advance(0.1)
    first = motion.trace()
    assert len(first[0]) == 100 and len(motion.trace()[0]) == 100  # asking twice: the same rows
    while not motion.done:
        hal.advance(0.1)
    whole = motion.trace()
    assert len(whole[0]) == n
    assert all(bits(a[:100]) == bits(b) for a, b in zip(whole, first))
    assert whole[0].shape == (n,) and whole[1].shape == whole[2].shape == whole[3].shape == (n, 4)
    np.testing.assert_array_equal(whole[0], np.concatenate([b.t for b in blocks]))

    hal, motion, _ = machine(False, blocks, record=False)
    hal.advance(0.05)
    assert not motion.recording and len(motion.trace()[0]) == 0
    motion.recording = True
    hal.advance(0.01)
    t = motion.trace()[0]
    assert len(t) == 10 and t[0] == _t(blocks, 50)


def test_fewer_joints_than_the_trace_has():
    """A module of three joints: the trace's joint 3 columns are NaN."""
    blocks = [samples_of(3)]
    hal = Hal()
    motion = Motion(hal, iter(blocks), joints=3)
    hal.newthread("servo-thread", PERIOD)
    hal.addf("motion-controller", "servo-thread")
    hal.start()
    hal.advance(0.01)
    t, cmd, fb, point, line = motion.trace()
    assert len(t) == 3 and np.isnan(cmd[:, 3]).all() and np.isnan(fb[:, 3]).all()
    np.testing.assert_array_equal(cmd[:, :3], blocks[0].joints[:, :3])
    assert "joint.3.pos-cmd" not in hal.pins and len(motion.max_ferror) == 3


def samples_of(n):
    t = np.arange(1, n + 1) * 0.001
    points = np.column_stack([t, 2 * t, -t - 900.0, 3 * t])
    return Block(t, points, points * 0.5, np.full(n, 7), ["p.ngc"] * n, [])


def test_blocks_it_cannot_take_are_refused():
    hal = Hal()
    motion = Motion(hal, iter([Block(np.zeros(2), np.zeros((2, 3)), np.zeros((2, 4)), np.zeros(2, int),
                                     [], [])]))
    with pytest.raises(HalError, match="x y z a"):
        motion.tick(PERIOD)
    hal = Hal()
    motion = Motion(hal, iter([Block(np.zeros(1), np.zeros((1, 4)), np.zeros((1, 4)),
                                     np.array([2**40]), [], [])]))
    with pytest.raises(HalError, match="out of range for s32"):
        motion.tick(PERIOD)
    with pytest.raises(HalError, match="limits for 3 joints"):
        Motion(Hal(), iter([]), ferror=[(1.0, 0.1, 100.0)] * 3)


# -- the C function's statuses -----------------------------------------------------------


def c_state(motion):
    """Everything dk_motion_funct may change: the pins and the struct."""
    m = motion._c
    joints = [bytes(ffi.buffer(motion._cjoints + n)) for n in range(motion.joints)]
    return snapshot(motion), bytes(ffi.buffer(m)), joints


def test_starved_and_full_change_nothing(program_blocks):
    hal, motion, _ = machine(False, program_blocks[:1], trace_capacity=3)
    m = motion._c
    before = c_state(motion)
    assert lib.dk_motion_funct(m, 0, PERIOD) == -lib.DK_MOTION_STARVED  # no block yet
    assert c_state(motion) == before
    hal.advance(0.003)  # a block, three rows: the trace is full
    assert m.trace_len == 3 and m.next_sample == 3
    before = c_state(motion)
    assert lib.dk_motion_funct(m, 0, PERIOD) == -lib.DK_MOTION_TRACE_FULL
    assert c_state(motion) == before
    m.record = False  # no row to record: the tick runs
    assert lib.dk_motion_funct(m, 0, PERIOD) == lib.DK_OK and m.next_sample == 4
    m.record, m.next_sample = True, m.n_samples  # used up, but the tick would not need a sample:
    hal.setp("motion.enable", "0")              # it aborts, without asking for a block
    assert lib.dk_motion_funct(m, 0, PERIOD) == lib.DK_OK and motion.done and motion.aborted
    m.trace_len = 0
    hal.setp("motion.enable", "1")
    m.done, m.abort = False, lib.DK_MOTION_RUNNING
    m.ended = True  # the program has ended: done and in position, no block asked for
    assert lib.dk_motion_funct(m, 0, PERIOD) == lib.DK_OK
    assert motion.done and hal.pins["motion.in-position"].value and motion.aborted is None


def test_bad_arguments_are_refused():
    hal, motion, _ = machine(False, [samples_of(3)], trace_capacity=2)
    m = motion._c
    assert lib.dk_motion_funct(ffi.NULL, 0, PERIOD) == BAD
    hal.advance(0.001)
    good = c_state(motion)

    def refused(field, value, target=None):
        target = m if target is None else target
        old = getattr(target, field)
        setattr(target, field, value)
        try:
            assert lib.dk_motion_funct(m, 0, PERIOD) == BAD, field
            assert c_state(motion)[0] == good[0], field  # no pin changed
        finally:
            setattr(target, field, old)
    refused("n_joints", -1)
    refused("joints", ffi.NULL)
    for field in ("amp_enable_out", "pos_cmd", "motor_pos_cmd", "motor_pos_fb", "f_error",
                  "f_error_lim", "f_errored"):
        refused(field, ffi.NULL, motion._cjoints + 2)
    for field in ("program_line", "current_vel", "in_position", "enable"):
        refused(field, ffi.NULL)
    old = m.axis[3]
    m.axis[3] = ffi.NULL
    assert lib.dk_motion_funct(m, 0, PERIOD) == BAD
    m.axis[3] = old
    refused("n_samples", -1)
    refused("next_sample", -1)
    refused("next_sample", 4)  # past the block's 3 samples
    for field in ("t", "points", "joint_samples", "lines"):
        refused(field, ffi.NULL)
    refused("trace_len", -1)
    refused("trace_len", 3)  # more rows than the trace has room for
    refused("trace_capacity", 0)  # recording into no room at all
    refused("trace_capacity", -1)
    for field in ("trace_t", "trace_cmd", "trace_fb", "trace_point", "trace_line"):
        refused(field, ffi.NULL)
    assert c_state(motion) == good
    m.record = False  # not recording: no trace needed
    m.trace_t = ffi.NULL
    assert lib.dk_motion_funct(m, 0, PERIOD) == lib.DK_OK
    # through the HAL: a refusal is a HalError naming the function
    m.n_samples = -1
    with pytest.raises(HalError, match="motion-controller: bad motion state"):
        hal.advance(0.001)


# -- the HAL's retry of a C function ------------------------------------------------------


def test_hal_run_from_starts_the_first_tick_at_first_call():
    hal, motion, _ = machine(False, [samples_of(5)], hal_text=BARE_HAL)
    motion._c.ended = True  # ... and no block: a tick just ends the program
    calls = ffi.new("dk_hal_call[2]")
    calls[0].funct = lib.dk_parport_write_funct  # on NULL: refused
    calls[0].arg = ffi.NULL
    calls[1].funct = lib.dk_motion_funct
    calls[1].arg = motion._c
    failed = ffi.new("ptrdiff_t *")
    assert lib.dk_hal_run_from(calls, 2, 1, 1, 0, PERIOD, failed) == lib.DK_OK  # call 0 skipped
    assert motion.done
    assert lib.dk_hal_run_from(calls, 2, 2, 1, 0, PERIOD, failed) == BAD and failed[0] == 2  # tick 1
    assert lib.dk_hal_run_from(calls, 2, 2, 0, 0, PERIOD, failed) == BAD and failed[0] == 0
    assert lib.dk_hal_run(calls, 2, 2, 0, PERIOD, failed) == BAD and failed[0] == 0
    for first in (-1, 2):
        assert lib.dk_hal_run_from(calls, 2, 1, first, 0, PERIOD, failed) == BAD
    assert lib.dk_hal_run_from(calls, 0, 1, 0, 0, PERIOD, failed) == lib.DK_OK
    assert lib.dk_hal_run_from(calls, 0, 1, 1, 0, PERIOD, failed) == BAD


def test_a_retried_call_resumes_its_tick(program_blocks):
    """parport.0.write before motion in one thread of C functions: every block loaded
    and every trace drained mid-batch, and write still runs once per tick."""
    blocks = [samples_of(1)] * 40 + [samples_of(0)] * 3 + program_blocks[:2]
    wiring = BARE_HAL.replace("addf motion-controller", 'loadrt hal_parport cfg="0x378 out"\n'
                              "addf parport.0.write servo-thread\naddf motion-controller")
    hal, motion, _ = machine(False, blocks, hal_text=wiring, trace_capacity=2)
    alone = Halcmd(Hal(), ini=Ini.read(SIM), out=lambda s: None)
    alone.run_text('loadrt threads name1=servo-thread period1=[EMCMOT]SERVO_PERIOD\n'
                   'loadrt hal_parport cfg="0x378 out"\naddf parport.0.write servo-thread\n')
    alone.hal.start()
    assert hal.threads["servo-thread"].batchable()
    for h in (hal, alone.hal):
        h.advance(2.0)
    assert motion.done and len(motion.trace()[0]) == 40 + sum(len(b.t) for b in program_blocks[:2])
    assert hal.parports[0].regs.write_count == alone.hal.parports[0].regs.write_count > 0
    assert hal.threads["servo-thread"].ticks == 2000


def test_a_retry_that_cannot_fix_it_fails():
    hal, motion, _ = machine(False, [], hal_text=BARE_HAL)
    f = hal.functions["motion-controller"]
    f.retry = lambda status: False
    with pytest.raises(HalError, match="motion-controller: bad motion state .status -16"):
        hal.advance(0.005)
    assert hal.time_ns == PERIOD  # the tick that failed


# -- current-vel's distance is math.dist's -------------------------------------------------


def test_distance_is_math_dist_to_the_bit():
    rng = random.Random(3)
    out = ffi.new("double *")
    specials = [0.0, -0.0, 5e-324, -5e-324, 1e-310, 2.2250738585072014e-308, 1.0, 1e308,
                -1e308, math.inf, -math.inf, math.nan]
    for _ in range(20000):
        n = rng.choice([0, 1, 2, 3, 3, 3, 4, 6])
        kind = rng.random()
        if kind < 0.5:  # successive servo samples: small steps between large coordinates
            p = [rng.uniform(-1000, 1000) for _ in range(n)]
            q = [x + rng.gauss(0, 0.5) for x in p]
        elif kind < 0.8:  # any magnitudes, subnormals included
            p = [rng.uniform(-1, 1) * 2.0 ** rng.randint(-1074, 1023) for _ in range(n)]
            q = [rng.uniform(-1, 1) * 2.0 ** rng.randint(-1074, 1023) for _ in range(n)]
        else:
            p = [rng.choice(specials) for _ in range(n)]
            q = [rng.choice(specials) for _ in range(n)]
        assert lib.dk_motion_dist(n, ffi.new("double[]", p), ffi.new("double[]", q), out) == lib.DK_OK
        want = math.dist(p, q)
        if SAME_DIST or not math.isfinite(want) or want == 0.0:
            assert bits(out[0]) == bits(want) or (math.isnan(out[0]) and math.isnan(want)), (p, q)
        else:
            assert abs(out[0] - want) <= math.ulp(want), (p, q)
    assert lib.dk_motion_dist(-1, ffi.NULL, ffi.NULL, out) == BAD
    assert lib.dk_motion_dist(2, ffi.NULL, ffi.new("double[2]"), out) == BAD
    assert lib.dk_motion_dist(0, ffi.NULL, ffi.NULL, out) == lib.DK_OK and out[0] == 0.0
