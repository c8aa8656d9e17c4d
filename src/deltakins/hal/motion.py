"""The motion module (LinuxCNC's motmod), fed by the planner's trajectory.

``loadrt [EMCMOT]EMCMOT`` in a .hal file makes it; its function ``motion-controller``,
added to the servo thread, puts the next servo sample of the trajectory on the pins
each period, LinuxCNC's names:

* ``joint.N.pos-cmd``, ``joint.N.motor-pos-cmd`` (deg; N = 0..3, 3 is the A axis),
  ``joint.N.motor-pos-fb`` (in, from the drives), ``joint.N.f-error``,
  ``joint.N.amp-enable-out``;
* ``axis.x.pos-cmd`` .. ``axis.a.pos-cmd`` (the commanded tool point),
  ``motion.program-line``, ``motion.current-vel``, ``motion.in-position``,
  ``motion.digital-out-NN`` (M62-M65), ``motion.enable`` (in).
"""
from __future__ import annotations

import math

from typing import Iterator, List, Optional, Tuple

import numpy as np

from .core import BIT, FLOAT, IN, OUT, S32, Component, Hal

AXES = ("x", "y", "z", "a")
OUTPUTS = 4


class Motion:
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
            c.newpin(f"motion.digital-out-{k:02d}", BIT, OUT)
        c.export("motion-controller", self.tick)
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
            for e in b.events:
                self.events.append(e)
                if e.kind == "output" and e.detail[0] < OUTPUTS:
                    self.pins[f"motion.digital-out-{e.detail[0]:02d}"].value = bool(e.detail[1])
        row = self._rows[self._k]
        self._k += 1
        return row

    def tick(self, period: int) -> None:
        if self._wiring != self.hal.wiring:
            self._bind()
        enabled = self._enable[0]
        worst = self._max_ferror
        checked = self.ferror is not None and not self.done
        for n, (amp, cmd, fb, ferr, _, lim, errored) in enumerate(self._joint_cells):
            amp[0] = enabled
            fe = cmd[0] - fb[0]
            ferr[0] = fe
            if abs(fe) > worst[n]:
                worst[n] = abs(fe)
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
        if sample is None:
            self.done = True
            self._inpos[0] = True
            self._vel[0] = 0.0
            return
        t, point, joints, line = sample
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
            self._vel[0] = math.dist(point[:3], self.last[:3]) / dt
        self._line[0] = line
        self._inpos[0] = False
        self.last, self.time = point, t
