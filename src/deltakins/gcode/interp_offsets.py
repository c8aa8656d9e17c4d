"""The units and coordinate systems of the RS274/NGC interpreter
(:mod:`deltakins.gcode.interp`): G20/G21 and machine units, G54-G59.3 and their XY
rotation, G10 L2/L20, G92 and its parameters, G28/G30 and G28.1/G30.1, and the
conversions between program and machine points.  A mixin of
:class:`~deltakins.gcode.interp.Interpreter`, with no state of its own: the state
lives in ``Interpreter.__init__``."""
from __future__ import annotations

import math
from typing import List, Sequence

from .errors import ProgramError
from .interp_words import AXES, LINEAR, MM_PER_INCH


class _Offsets:
    """Units, coordinate systems and offsets (a mixin of Interpreter)."""

    # -- units and coordinate systems ------------------------------------------------

    def _to_machine(self, v: float) -> float:
        if self.units == self.machine_units:
            return v
        return v * MM_PER_INCH if self.units == "in" else v / MM_PER_INCH

    def _from_machine(self, v: float) -> float:
        if self.units == self.machine_units:
            return v
        return v / MM_PER_INCH if self.units == "in" else v * MM_PER_INCH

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
        machine = self._machine_pos()
        self.g5x = self._system_params(index)
        self.rotation = self.params.get(5230 + 20 * (index - 1), 0.0)
        self.g5x_index = index
        self.params[5220] = float(index)
        self.pos = self._to_program_point(machine)

    # -- G10, G28, G30, G92 --------------------------------------------------------

    def _to_machine_point(self, p: Sequence[float], g5x=None, rotation=None) -> List[float]:
        """Program point to machine point: m = R (p + g92) + g5x (LinuxCNC's order)."""
        g5x = self.g5x if g5x is None else g5x
        rotation = self.rotation if rotation is None else rotation
        q = [p[i] + self.g92[i] for i in range(9)]
        if rotation:
            c, s_ = math.cos(math.radians(rotation)), math.sin(math.radians(rotation))
            q[0], q[1] = q[0] * c - q[1] * s_, q[0] * s_ + q[1] * c
        return [q[i] + g5x[i] for i in range(9)]

    def _to_program_point(self, m: Sequence[float], g5x=None, rotation=None) -> List[float]:
        g5x = self.g5x if g5x is None else g5x
        rotation = self.rotation if rotation is None else rotation
        q = [m[i] - g5x[i] for i in range(9)]
        if rotation:
            c, s_ = math.cos(math.radians(rotation)), math.sin(math.radians(rotation))
            q[0], q[1] = q[0] * c + q[1] * s_, -q[0] * s_ + q[1] * c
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
        elif code == 920:
            if not axes:
                raise ProgramError("All axes missing with g52 or g92")
            for i, a in enumerate(AXES):
                if a in words:
                    self.g92[i] = self.pos[i] + self.g92[i] - words[a]
                    self.pos[i] = words[a]
            self._store_g92(True)
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        elif code in (921, 922):
            for i in range(9):
                self.pos[i] += self.g92[i]
                self.g92[i] = 0.0
            if code == 921:
                self._store_g92(False)
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        elif code == 923:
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
        current = self._system_params(index)
        rotation = self.params.get(base + 9, 0.0)
        if "r" in words:
            rotation = words["r"]
        if int(round(l_word)) == 2:
            for i, a in enumerate(AXES):
                if a in words:
                    current[i] = words[a]
        else:  # L20: the offsets that make the current point read the given values
            machine = self._machine_pos()
            wanted = list(self._to_program_point(machine, current, rotation))
            for i, a in enumerate(AXES):
                if a in words:
                    wanted[i] = words[a]
            placed = self._to_machine_point(wanted, [0.0] * 9, rotation)
            for i, a in enumerate(AXES):
                if a in words:
                    current[i] = machine[i] - placed[i]
        for i in range(9):
            self.params[base + i] = self._to_machine(current[i]) if i in LINEAR else current[i]
        self.params[base + 9] = rotation
        if index == self.g5x_index:
            machine = self._machine_pos()
            self.g5x, self.rotation = current, rotation
            self.pos = self._to_program_point(machine)
            self.emit("SET_G5X_OFFSET", index, *self.g5x[:self.width])
            self.emit("SET_XY_ROTATION", self.rotation)
        else:
            self.emit("COMMENT", "interpreter: setting coordinate system origin")

    def _home(self, code: int, words, axes) -> None:
        """G28/G30: through the given point to the stored position (given axes only)."""
        target = list(self.pos)
        for i, a in enumerate(AXES):
            if a in words:
                target[i] = words[a] if self.absolute else self.pos[i] + words[a]
        self.emit("STRAIGHT_TRAVERSE", *target[:self.width])
        self.pos = target
        base = 5161 if code == 280 else 5181
        machine = self._machine_pos()
        for i, a in enumerate(AXES):
            if axes and a not in words:
                continue
            stored = self.params.get(base + i, 0.0)
            machine[i] = self._from_machine(stored) if i in LINEAR else stored
        home = self._to_program_point(machine)
        self.emit("STRAIGHT_TRAVERSE", *home[:self.width])
        self.pos = home
