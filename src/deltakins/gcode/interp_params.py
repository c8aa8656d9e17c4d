"""The parameters of the RS274/NGC interpreter (:mod:`deltakins.gcode.interp`):
numbered, named (local and global) and the read-only specials (#5420-#5428, #<_x>,
#<_motion_mode>...), read and set, and the call arguments #1-#30 saved and restored
around a call.  A mixin of :class:`~deltakins.gcode.interp.Interpreter`, with no state
of its own: the state lives in ``Interpreter.__init__``."""
from __future__ import annotations

import math
import operator
from typing import Optional

from . import interp_words
from .errors import ProgramError
from .reader import INFINITY, NOT_A_NUMBER, ParamKey

# bound, not imported by name: AXES.index(...) compiles with LOAD_METHOD (see interp.py)
AXES = interp_words.AXES

_CALL_PARAMS = range(1, 31)  # a call's arguments, saved and restored around it
_CALL_SAVE = operator.itemgetter(*_CALL_PARAMS)
_CALL_ZEROS = dict.fromkeys(_CALL_PARAMS, 0.0)
_ZEROS = (0.0,) * 30


class _Parameters:
    """Reading and setting parameters (a mixin of Interpreter)."""

    # -- parameters ----------------------------------------------------------------

    def get_param(self, key: ParamKey) -> float:
        value = self._param(key)
        if value - value != 0.0:  # a stored offset that overflowed: never read as a number
            raise ProgramError(NOT_A_NUMBER if value != value else INFINITY)  # (LinuxCNC's words)
        return value

    def _param(self, key: ParamKey) -> float:
        if isinstance(key, int):
            if 5420 <= key <= 5428:  # x y z a b c u v w
                return self.pos[key - 5420]
            return self.params.get(key, 0.0)
        special = self._named_special(key)
        if special is not None:
            return special
        scope = self.globals if key.startswith("_") else self.frames[-1].locals
        if key not in scope:
            raise ProgramError(f"Named parameter #<{key}> not defined")
        return scope[key]

    def _named_special(self, key: str) -> Optional[float]:
        if not key.startswith("_"):
            return None
        k = key[1:]
        if len(k) == 1 and k in AXES:
            return self.pos[AXES.index(k)]
        if k[:4] == "abs_" and len(k) == 5 and k[4] in "xyzabc":
            return self._absolute_position(AXES.index(k[4]))
        # (the values LinuxCNC 2.9's standalone rs274 gives those it has no state for)
        table = {
            "line": float(self.line),
            "motion_mode": float(self.motion if self.motion is not None else 800),
            "plane": float(self.plane),
            "metric": 1.0 if self.units == "mm" else 0.0,
            "imperial": 1.0 if self.units == "in" else 0.0,
            "absolute": 1.0 if self.absolute else 0.0,
            "incremental": 0.0 if self.absolute else 1.0,
            "inverse_time": 1.0 if self.inverse_time else 0.0,
            "units_per_minute": 0.0 if self.inverse_time else 1.0,
            "feed": self.feed,
            "rpm": self.speed,
            "coord_system": float(500 + 10 * (self.g5x_index + 3) if self.g5x_index <= 6
                                  else {7: 591, 8: 592, 9: 593}[self.g5x_index]),
            "ijk_absolute_mode": 1.0 if self.ijk_absolute else 0.0,
            "call_level": float(len(self.frames) - 1),
            "ccomp": 400.0,
            "retract_old_z": 1.0 if self.retract_old_z else 0.0,
            "retract_r_plane": 0.0 if self.retract_old_z else 1.0,
            "vmajor": 2.9, "vminor": 0.0,
            "spindle_on": 1.0 if self.spindle_on else 0.0, "spindle_cw": 0.0,
            "mist": 1.0 if self.mist else 0.0, "flood": 1.0 if self.flood else 0.0,
            "speed_override": 1.0, "feed_override": 1.0, "adaptive_feed": 0.0,
            "feed_hold": 1.0, "current_tool": 0.0, "current_pocket": 1.0,
            "selected_tool": 0.0, "selected_pocket": -1.0, "task": 0.0, "remap_level": 0.0,
            "tool_offset": 0.0, "lathe_diameter_mode": 0.0, "lathe_radius_mode": 1.0,
            "units_per_rev": 0.0, "spindle_rpm_mode": 1.0, "spindle_css_mode": 0.0,
            "u": 0.0, "v": 0.0, "w": 0.0,
        }
        return table.get(k)

    def _absolute_position(self, i: int) -> float:
        """#<_abs_x>..#<_abs_c>: the position in machine coordinates, in the program's
        units (LinuxCNC's: the G92 offset added, then the XY rotation, then the
        coordinate system's offset)."""
        if i > 1:
            return self.pos[i] + self.g92[i] + self.g5x[i]
        x, y = self.pos[0] + self.g92[0], self.pos[1] + self.g92[1]
        if self.rotation:
            t = math.radians(self.rotation)
            x, y = x * math.cos(t) - y * math.sin(t), x * math.sin(t) + y * math.cos(t)
        return (x, y)[i] + self.g5x[i]

    def named_exists(self, key: str) -> bool:
        if self._named_special(key) is not None:
            return True
        scope = self.globals if key.startswith("_") else self.frames[-1].locals
        return key in scope

    def set_param(self, key: ParamKey, value: float) -> None:
        if isinstance(key, int):
            if 5400 <= key <= 5413 or 5420 <= key <= 5428:
                raise ProgramError("Parameter is readonly")  # as LinuxCNC says it
            if 5161 <= key <= 5390 or 5400 <= key <= 5601:
                # the interpreter's own, which LinuxCNC lets a program write: deltakins
                # keeps the coordinate system number and #5391-#5601 read-only
                if key == 5220 or not (5161 <= key <= 5390):
                    raise ProgramError(f"Cannot set read-only parameter #{key}")
            self.params[key] = value
            return
        if self._named_special(key) is not None or key in ("_value", "_value_returned"):
            raise ProgramError(f"Cannot assign to read-only parameter #<{key}>")
        scope = self.globals if key.startswith("_") else self.frames[-1].locals
        scope[key] = value
