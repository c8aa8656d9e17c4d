"""The units and coordinate systems of the RS274/NGC interpreter
(:mod:`deltakins.gcode.interp`): G20/G21 and machine units, G54-G59.3 and their XY
rotation, G10 L2/L20, G52 and G92 and their parameters, G28/G30 and G28.1/G30.1, and the
conversions between program and machine points.  A mixin of
:class:`~deltakins.gcode.interp.Interpreter`, with no state of its own: the state
lives in ``Interpreter.__init__``."""
from __future__ import annotations

import math
from typing import List, Sequence, Tuple

from .errors import ProgramError
from .interp_words import AXES, LINEAR, MM_PER_INCH


class _Offsets:
    """Units, coordinate systems and offsets (a mixin of Interpreter)."""

    # -- units and coordinate systems ------------------------------------------------

    def _to_machine(self, v: float) -> float:
        """A length in program units in the machine's (the parameters' units), as
        LinuxCNC's PROGRAM_TO_USER_LEN computes it: to mm, then times the machine's
        units per mm (``length_units``; rs274's own is not quite 1/25.4)."""
        return (v * MM_PER_INCH if self.units == "in" else v) * self.length_units

    def _from_machine(self, v: float) -> float:
        """USER_TO_PROGRAM_LEN: the inverse, computed as LinuxCNC does."""
        mm = v / self.length_units
        return mm / MM_PER_INCH if self.units == "in" else mm

    def _units(self, units: str) -> None:
        self.emit("USE_LENGTH_UNITS", units)
        if units == self.units:
            return
        k = MM_PER_INCH if units == "mm" else 1.0 / MM_PER_INCH
        for v in (self.pos, self.g5x, self.g92):
            for i in LINEAR:
                v[i] *= k
        self.units = units

    def _system_params(self, index: int) -> List[float]:
        base = 5221 + 20 * (index - 1)
        return [self._from_machine(self.params.get(base + i, 0.0)) if i in LINEAR
                else self.params.get(base + i, 0.0) for i in range(9)]

    def _coordinate_system(self, code: int) -> None:
        index = {540: 1, 550: 2, 560: 3, 570: 4, 580: 5, 590: 6, 591: 7, 592: 8, 593: 9}[code]
        if index == self.g5x_index:
            self.emit("COMMENT", "interpreter: continuing to use same coordinate system")
            return
        self._select_system(index)
        self.emit("SET_G5X_OFFSET", index, *self.g5x[:self.width])
        self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        self.emit("SET_XY_ROTATION", self.rotation)

    def _select_system(self, index: int) -> None:
        self.pos = self._current_in_system(index)  # (before the system changes)
        self.g5x = self._system_params(index)
        self.rotation = self.params.get(5230 + 20 * (index - 1), 0.0)
        self.g5x_index = index
        self.params[5220] = float(index)

    # -- G10, G28, G30, G92 --------------------------------------------------------

    def _to_machine_point(self, p: Sequence[float], g5x=None, rotation=None) -> List[float]:
        """Program point to machine point: m = R (p + g92) + g5x (LinuxCNC's order)."""
        g5x = self.g5x if g5x is None else g5x
        rotation = self.rotation if rotation is None else rotation
        q = [p[i] + self.g92[i] for i in range(9)]
        # (turned by a rotation of 0 too, as LinuxCNC: a -0 comes out +0 as there)
        q[0], q[1] = _rotate(q[0], q[1], rotation)
        return [q[i] + g5x[i] for i in range(9)]

    def _to_program_point(self, m: Sequence[float], g5x=None, rotation=None) -> List[float]:
        g5x = self.g5x if g5x is None else g5x
        rotation = self.rotation if rotation is None else rotation
        q = [m[i] - g5x[i] for i in range(9)]
        q[0], q[1] = _rotate(q[0], q[1], -rotation)
        return [q[i] - self.g92[i] for i in range(9)]

    def _machine_pos(self) -> List[float]:
        return self._to_machine_point(self.pos)

    def _group0(self, code: int, words, axes) -> None:
        if code == 100:
            self._g10(words, axes)
        elif code in (280, 300):
            self._home(code, words, axes)
        elif code in (281, 301):
            base = 5161 if code == 281 else 5181
            machine = self._machine_pos()
            for i in range(9):
                self.params[base + i] = self._to_machine(machine[i]) if i in LINEAR else machine[i]
        elif code in (520, 920):
            if not axes:
                raise ProgramError("All axes missing with g52 or g92")
            # G92: the offsets that make the current point read the given values; G52
            # (local offsets): the given values are the offsets.  LinuxCNC's one set of
            # axis offsets for both (SET_G92_OFFSET, #5210-#5219, cleared by G92.1/.2)
            for i, a in enumerate(AXES):
                if a not in words:
                    continue
                if code == 520:
                    self.pos[i] += self.g92[i] - words[a]
                    self.g92[i] = words[a]
                else:
                    self.g92[i] = self.pos[i] + self.g92[i] - words[a]
                    self.pos[i] = words[a]
            self._store_g92(True)
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        elif code in (921, 922):
            for i in range(9):
                self.pos[i] += self.g92[i]
                self.g92[i] = 0.0
            self.params[5210] = 0.0  # (G92.2 keeps #5211-#5219, G92.1 zeroes them)
            if code == 921:
                self._store_g92(False)
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        elif code == 923:
            self.params[5210] = 1.0
            for i in range(9):
                stored = self.params.get(5211 + i, 0.0)
                value = self._from_machine(stored) if i in LINEAR else stored
                self.pos[i] += self.g92[i] - value
                self.g92[i] = value
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])

    def _store_g92(self, on: bool) -> None:
        self.params[5210] = 1.0 if on else 0.0
        for i in range(9):
            self.params[5211 + i] = self._to_machine(self.g92[i]) if i in LINEAR else self.g92[i]

    @staticmethod
    def _g10_p(words) -> int:
        """G10's P as LinuxCNC rounds it (no P reads -1)."""
        p = words.get("p", -1.0)
        return int(p + 0.5) if p >= 0 else int(p - 0.5)

    def _g10_check(self, words) -> None:
        """LinuxCNC's checks of a G10 line's L and P, before the line runs."""
        l_word = int(words.get("l", -1))  # (the reader keeps L a whole number)
        if l_word not in (0, 1, 2, 10, 11, 20):
            raise ProgramError("Line with G10 does not have L0, L1, L10, L11, L2, or L20")
        p_int = self._g10_p(words)
        if (words.get("p", -1.0) + 0.0001) - p_int > 0.0002:
            raise ProgramError("P value not an integer with G10")
        if l_word in (2, 20) and not 0 <= p_int <= 9:
            raise ProgramError(f"P value out of range (0-9) with G10 L{l_word}")
        if l_word in (1, 10, 11) and p_int < 1:
            raise ProgramError(f"P value out of range with G10 L{l_word}")

    def _g10(self, words, axes) -> None:
        l_word = int(words["l"])
        if l_word not in (2, 20):
            raise ProgramError(f"G10 L{l_word} (tool table) is not supported")
        if l_word == 2 and ("i" in words or "j" in words):
            raise ProgramError("I J words not allowed with G10 L2")
        if l_word == 20 and "r" in words:
            raise ProgramError("R not allowed in G10 L20")
        index = int(words["p"] + 0.0001)  # as rs274 picks the system: P1.5 is G54
        if index == 0:
            index = self.g5x_index
        base = 5221 + 20 * (index - 1)
        here = self._current_in_system(index)
        if "r" in words:
            rotation = self.params[base + 9] = words["r"]
        else:
            rotation = self.params.get(base + 9, 0.0)
        stored = self._system_params(index)
        new = list(stored)
        written = [i for i, a in enumerate(AXES) if a in words]
        if l_word == 20:
            # as LinuxCNC: the point wanted and the point now, both turned out of the
            # system's rotation; X and Y are set together (under a rotation an X alone
            # moves both), the other axes one by one
            old_x, old_y = _rotate(here[0], here[1], rotation)
            x, y = _rotate(words.get("x", here[0]), words.get("y", here[1]), rotation)
            new[0] = old_x + stored[0] - x
            new[1] = old_y + stored[1] - y
            for i in written:
                if i > 1:
                    new[i] = here[i] + stored[i] - words[AXES[i]]
            written = sorted({0, 1, *written})
            if index == self.g5x_index:
                self.pos[0], self.pos[1] = _rotate(self.pos[0], self.pos[1], self.rotation)
                self.rotation = 0.0
        else:
            for i in written:
                new[i] = words[AXES[i]]
        for i in written:
            self.params[base + i] = self._to_machine(new[i]) if i in LINEAR else new[i]
        if index == self.g5x_index:
            # LinuxCNC moves the current point out of the old system and into the new
            # one by the rotations and the origins alone (the G92 offsets stay out of it)
            self.pos[0], self.pos[1] = _rotate(self.pos[0], self.pos[1], self.rotation)
            for i in range(9):
                self.pos[i] = self.pos[i] + self.g5x[i] - new[i]
            self.g5x = new
            self.emit("SET_G5X_OFFSET", index, *self.g5x[:self.width])
            self.pos[0], self.pos[1] = _rotate(self.pos[0], self.pos[1], -rotation)
            self.rotation = rotation
            self.emit("SET_XY_ROTATION", self.rotation)
        else:
            self.emit("COMMENT", "interpreter: setting coordinate system origin")

    def _current_in_system(self, index: int) -> List[float]:
        """The current point in coordinate system ``index`` as LinuxCNC finds it: into
        machine coordinates by the live offsets and rotation, out by the system's stored
        ones, less the stored G92 offsets (#5211-#5219) where #5210 is set."""
        q = [self.pos[i] + self.g92[i] for i in range(9)]
        q[0], q[1] = _rotate(q[0], q[1], self.rotation)
        q = [q[i] + self.g5x[i] for i in range(9)]
        stored = self._system_params(index)
        q = [q[i] - stored[i] for i in range(9)]
        q[0], q[1] = _rotate(q[0], q[1], -self.params.get(5230 + 20 * (index - 1), 0.0))
        if self.params.get(5210, 0.0):
            for i in range(9):
                g92 = self.params.get(5211 + i, 0.0)
                q[i] -= self._from_machine(g92) if i in LINEAR else g92
        return q

    def _home(self, code: int, words, axes) -> None:
        """G28/G30: through the given point to the stored position (given axes only)."""
        target = list(self.pos)
        for i, a in enumerate(AXES):
            if a in words:
                target[i] = words[a] if self.absolute else self.pos[i] + words[a]
        self.emit("STRAIGHT_TRAVERSE", *target[:self.width])
        self.pos = target
        base = 5161 if code == 280 else 5181
        stored = [self.params.get(base + i, 0.0) for i in range(9)]
        home = self._to_program_point([self._from_machine(v) if i in LINEAR else v
                                       for i, v in enumerate(stored)])
        if axes:  # only those axes go to the stored position; the others stay as they are
            home = [home[i] if a in words else target[i] for i, a in enumerate(AXES)]
        self.emit("STRAIGHT_TRAVERSE", *home[:self.width])
        self.pos = home


def _rotate(x: float, y: float, degrees: float) -> Tuple[float, float]:
    """(x, y) turned by ``degrees`` about the origin, as LinuxCNC's Interp::rotate."""
    t = math.radians(degrees)
    return x * math.cos(t) - y * math.sin(t), x * math.sin(t) + y * math.cos(t)
