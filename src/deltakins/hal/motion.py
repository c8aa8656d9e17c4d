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

from typing import Iterator, List, Optional

import numpy as np

from .core import BIT, FLOAT, IN, OUT, S32, Component, Hal

AXES = ("x", "y", "z", "a")
OUTPUTS = 4


class Motion:
    def __init__(self, hal: Hal, blocks: Iterator, joints: int = 4):
        self.comp = c = Component(hal, "motmod", prefix="")
        self.joints = joints
        for n in range(joints):
            for name, kind, d in (("pos-cmd", FLOAT, OUT), ("motor-pos-cmd", FLOAT, OUT),
                                  ("motor-pos-fb", FLOAT, IN), ("f-error", FLOAT, OUT),
                                  ("amp-enable-out", BIT, OUT)):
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
        self.max_ferror = np.zeros(joints)
        self.events: List = []
        self.aborted: Optional[str] = None  # why the program stopped early

    def _next_sample(self):
        while self._block is None or self._k >= len(self._block.t):
            try:
                self._block = next(self._blocks)
            except StopIteration:
                return None
            self._k = 0
            for e in self._block.events:
                self.events.append(e)
                if e.kind == "output" and e.detail[0] < OUTPUTS:
                    self.pins[f"motion.digital-out-{e.detail[0]:02d}"].value = bool(e.detail[1])
        k = self._k
        self._k += 1
        b = self._block
        return b.t[k], b.points[k], b.joints[k], int(b.lines[k])

    def tick(self, period: int) -> None:
        p = self.pins
        enabled = p["motion.enable"].value
        for n in range(self.joints):
            p[f"joint.{n}.amp-enable-out"].value = enabled
            fe = p[f"joint.{n}.motor-pos-cmd"].value - p[f"joint.{n}.motor-pos-fb"].value
            p[f"joint.{n}.f-error"].value = fe
            self.max_ferror[n] = max(self.max_ferror[n], abs(fe))
        if self.done:
            return
        if not enabled:
            # as LinuxCNC's motion when the machine goes off or e-stop opens: the
            # program is aborted, the joints hold where they are
            self.aborted = f"motion.enable went false at t = {self.time:.3f} s"
            self.done = True
            p["motion.current-vel"].value = 0.0
            return
        sample = self._next_sample()
        if sample is None:
            self.done = True
            p["motion.in-position"].value = True
            p["motion.current-vel"].value = 0.0
            return
        t, point, joints, line = sample
        cmd = [joints[0], joints[1], joints[2], point[3]]
        for n in range(self.joints):
            p[f"joint.{n}.pos-cmd"].value = float(cmd[n])
            p[f"joint.{n}.motor-pos-cmd"].value = float(cmd[n])
        for i, a in enumerate(AXES):
            p[f"axis.{a}.pos-cmd"].value = float(point[i])
        if self.last is not None and t > self.time:
            p["motion.current-vel"].value = float(np.linalg.norm(point[:3] - self.last[:3]) / (t - self.time))
        p["motion.program-line"].value = line
        p["motion.in-position"].value = False
        self.last, self.time = point, t
