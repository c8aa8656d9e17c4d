"""The motion of the RS274/NGC interpreter (:mod:`deltakins.gcode.interp`): a line's
end point, G0/G1 and the arcs G2/G3 (R and IJK formats, LinuxCNC's checks and
tolerance), the feed rate checks, G93 inverse time and G94, and the path control mode
G61/G61.1/G64.  A mixin of :class:`~deltakins.gcode.interp.Interpreter`, with no state
of its own: the state lives in ``Interpreter.__init__``."""
from __future__ import annotations

import math
from typing import List, Tuple

from .._gcode import ffi, lib
from .errors import ProgramError
from .interp_offsets import _rotate
from .interp_words import AXES

# LinuxCNC 2.9's arc tolerances, by program units.  ARC_TOLERANCE (RADIUS_TOLERANCE
# there): an R arc may be this much short of reaching its end point, and an IJK arc
# with a radius below it is a zero-radius arc.  An IJK arc's end radius may differ
# from its start radius by up to ARC_SPIRAL_ABS (2 * 0.01 mm * sqrt 2, a centre
# rounded to 0.01 mm, or 0.001 in) or up to ARC_SPIRAL_REL of the larger radius: it
# is refused when it is past both, or past 100 times ARC_SPIRAL_ABS whatever the
# radius.  The arc then runs as given (centre, end).
ARC_TOLERANCE = {"mm": 0.00005 * 25.4, "in": 0.00005}
ARC_SPIRAL_ABS = {"mm": 2 * 0.01 * math.sqrt(2.0), "in": 2 * 0.001 * math.sqrt(2.0)}
ARC_SPIRAL_REL = 0.001


class _Motion:
    """Motion words and modes (a mixin of Interpreter)."""

    # -- feed mode and path control ----------------------------------------------------

    def _feed_mode(self, code: int) -> None:
        inverse = code == 930
        self.emit("COMMENT", "interpreter: feed mode set to "
                  + ("inverse time" if inverse else "units per minute"))
        self.emit("SET_FEED_MODE", 0, 0)
        if not inverse:
            self.feed = 0.0
            self.emit("SET_FEED_RATE", 0.0)
        self.inverse_time = inverse

    def _path_control(self, code: int, words) -> None:
        if code == 610:
            self.emit("SET_MOTION_CONTROL_MODE", "EXACT_PATH", 0.0)
        elif code == 611:
            self.emit("SET_MOTION_CONTROL_MODE", "EXACT_STOP", 0.0)
        else:
            # as LinuxCNC: a P below 0 (or none) is 0, a Q below 0 (or none) is P
            # (an absent word reads -1 there; -0 stays -0, as it prints)
            p = words.get("p", -1.0)
            p = 0.0 if p < 0 else p
            q = words.get("q", -1.0)
            self.emit("SET_MOTION_CONTROL_MODE", "CONTINUOUS", p)
            self.emit("SET_NAIVECAM_TOLERANCE", p if q < 0 else q)

    # -- motion ----------------------------------------------------------------------

    def _end_point(self, words, machine: bool) -> List[float]:
        end = list(self.pos)
        if machine:  # (G53 in G91 is refused before the line runs)
            # as LinuxCNC's find_ends: an axis not given stays where it is (X and Y turned
            # out of and back into the rotation, by the G92/G52 offsets alone)
            g5x, g92 = self.g5x, self.g92
            cx, cy = _rotate(end[0] + g92[0], end[1] + g92[1], self.rotation)
            x = words["x"] - g5x[0] if "x" in words else cx
            y = words["y"] - g5x[1] if "y" in words else cy
            x, y = _rotate(x, y, -self.rotation)
            end[0], end[1] = x - g92[0], y - g92[1]
            for i in range(2, 9):
                if AXES[i] in words:
                    end[i] = words[AXES[i]] - g5x[i] - g92[i]
            return end
        for i, a in enumerate(AXES):
            if a not in words:
                continue
            if self.absolute:
                end[i] = words[a]
            else:
                end[i] = self.pos[i] + words[a]
        return end

    def _motion(self, code: int, words, axes, machine: bool) -> None:
        if code == 800:
            return
        end = self._end_point(words, machine)
        if code == 0:
            self.emit("STRAIGHT_TRAVERSE", *end[:self.width])
        elif code == 10:
            self._feed_check("g1", words)
            if self.inverse_time:
                self.emit("SET_FEED_RATE", self._inverse_rate(self._straight_length(end), words))
            self.emit("STRAIGHT_FEED", *end[:self.width])
        else:
            self._arc(code, words, end)
        self.pos = end

    def _feed_check(self, name: str, words) -> None:
        if self.inverse_time:
            if "f" not in words:
                raise ProgramError(f"F word missing with inverse time {name} move")
        elif self.feed == 0.0:
            raise ProgramError(f"Cannot do {name} with zero feed rate")

    def _inverse_rate(self, length: float, words) -> float:
        """G93's feed rate, units per minute: the length times F (1 / minutes), at least
        0.1 as LinuxCNC makes it (so F0 moves at 0.1 units/min, it is not refused)."""
        rate = length * words["f"]
        if rate - rate != 0.0:  # before max(): max(0.1, nan) would hide it
            raise ProgramError(f"the inverse time feed rate is not finite ({rate}): the "
                               "move's length or F is out of range")
        return max(0.1, rate)

    def _straight_length(self, end) -> float:
        d = [end[i] - self.pos[i] for i in range(9)]
        try:
            linear = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            return linear if linear > 0 else math.sqrt(d[3] ** 2 + d[4] ** 2 + d[5] ** 2)
        except OverflowError:  # float ** raises where * would give inf: the length, then
            linear = math.hypot(d[0], d[1], d[2])  # (finite or not) as the rate decides
            return linear if linear > 0 else math.hypot(d[3], d[4], d[5])

    def _arc(self, code: int, words, end) -> None:
        name = "g2" if code == 20 else "g3"
        p1, p2, p3 = {170: (0, 1, 2), 180: (2, 0, 1), 190: (1, 2, 0)}[self.plane]
        off1, off2 = {170: ("i", "j"), 180: ("k", "i"), 190: ("j", "k")}[self.plane]
        other = ({"i", "j", "k"} - {off1, off2}).pop()
        ijk = "i" in words or "j" in words or "k" in words
        if "r" not in words and not ijk:
            raise ProgramError("R i j k words all missing for arc")
        if "r" in words and ijk:
            raise ProgramError("Mixed radius ijk format for arc")
        if self.inverse_time and "f" not in words:
            raise ProgramError("F word missing with inverse time arc move")
        if not self.inverse_time and self.feed == 0.0:
            raise ProgramError("Cannot make arc with zero feed rate")
        a1, a2 = AXES[p1], AXES[p2]
        # LinuxCNC names the planes xy, xz and yz, their axes in that order
        plane = {170: "xy", 180: "xz", 190: "yz"}[self.plane]
        if ijk:
            if other in words:
                raise ProgramError(f"{other.upper()} word given for arc in {plane} plane")
            if self.ijk_absolute:
                for letter in sorted((off1, off2)):
                    if letter not in words:
                        raise ProgramError(f"{letter.upper()} word missing in absolute center arc")
        elif a1 not in words and a2 not in words:
            raise ProgramError(f"{plane[0].upper()} and {plane[1]} words missing for arc in "
                               f"{plane} plane")
        turns = int(math.floor(words["p"] + 0.5)) if "p" in words else 1  # (checked before)
        tol = ARC_TOLERANCE[self.units]
        s1, s2, e1, e2 = self.pos[p1], self.pos[p2], end[p1], end[p2]
        if "r" in words:
            c1, c2 = _arc_center_r(code, s1, s2, e1, e2, words["r"], tol)
        else:
            i1, i2 = words.get(off1, 0.0), words.get(off2, 0.0)
            c1, c2 = (i1, i2) if self.ijk_absolute else (s1 + i1, s2 + i2)
            r1 = lib.dk_hypot(c1 - s1, c2 - s2)  # libm's, as LinuxCNC and the fast path
            r2 = lib.dk_hypot(c1 - e1, c2 - e2)
            A, B = a1.upper(), a2.upper()
            points = (f"start=({A}{s1:.4f},{B}{s2:.4f}) center=({A}{c1:.4f},{B}{c2:.4f}) "
                      f"end=({A}{e1:.4f},{B}{e2:.4f}) r1={r1:.4f} r2={r2:.4f}")
            if r1 < tol or r2 < tol:
                raise ProgramError(f"Zero-radius arc: {points}")
            error = abs(r1 - r2)
            spiral = ARC_SPIRAL_ABS[self.units]
            if error > spiral * 100.0 or (error / max(r1, r2) > ARC_SPIRAL_REL
                                          and error > spiral):
                raise ProgramError("Radius to end of arc differs from radius to start: "
                                   f"{points} abs_err={error:.4g} "
                                   f"rel_err={100.0 * error / max(r1, r2):.4f}%")
        rotation = -turns if code == 20 else turns
        if self.inverse_time:
            self.emit("SET_FEED_RATE", self._inverse_rate(
                _arc_length(s1, s2, c1, c2, rotation, e1, e2, end[p3] - self.pos[p3]), words))
        self.emit("ARC_FEED", e1, e2, c1, c2, rotation, end[p3], *end[3:self.width])


def _arc_center_r(code: int, s1: float, s2: float, e1: float, e2: float, radius: float,
                  tol: float) -> Tuple[float, float]:
    """The centre of an R-format arc (LinuxCNC's construction: on the perpendicular
    bisector of the chord; negative R for the arc over a half circle), in C so that the
    fast path and this interpreter agree to the bit."""
    c = ffi.new("double[2]")
    status = lib.dk_arc_center_r(code, s1, s2, e1, e2, radius, tol, c, c + 1)
    if status == lib.DK_ARC_SAME_POINT:
        raise ProgramError("Current point same as end point of arc")
    if status == lib.DK_ARC_RADIUS_TOO_SMALL:
        raise ProgramError("Arc radius too small to reach end point")
    if c[0] - c[0] != 0.0 or c[1] - c[1] != 0.0:  # R0 with the end within the tolerance
        raise ProgramError("Zero radius arc" if radius == 0.0 else
                           f"the arc's centre is not finite ({c[0]}, {c[1]})")
    return c[0], c[1]


def _arc_length(s1, s2, c1, c2, rotation, e1, e2, dz) -> float:
    r = math.hypot(s1 - c1, s2 - c2)
    a0 = math.atan2(s2 - c2, s1 - c1)
    a1 = math.atan2(e2 - c2, e1 - c1)
    if rotation > 0:
        sweep = a1 - a0
        if sweep <= 0:
            sweep += 2 * math.pi
        sweep += 2 * math.pi * (rotation - 1)
    else:
        sweep = a0 - a1
        if sweep <= 0:
            sweep += 2 * math.pi
        sweep += 2 * math.pi * (-rotation - 1)
    return math.hypot(r * sweep, dz)
