"""Canonical machining commands, LinuxCNC's interface between interpreter and motion.

Each command is a :class:`Canon`: its LinuxCNC name, its arguments in LinuxCNC's order
and the program's units (positions in program coordinates: offsets are separate
commands), and the file and line it came from.  ``text()`` prints it as LinuxCNC's
standalone interpreter ``rs274 -g`` does.

Positions are ``(x, y, z, a, b, c)``, as rs274's, and ``(x, y, z, a, b, c, u, v, w)``
from an interpreter whose machine has U V W axes.  ``ARC_FEED`` has LinuxCNC's arguments
``(first_end, second_end, first_axis, second_axis, rotation, axis_end_point, a, b, c
[, u, v, w])``:
in the XY plane first/second are x/y, in XZ they are z/x, in YZ y/z; ``rotation`` is
the signed number of turns, positive counter-clockwise (G3), negative clockwise (G2).
"""
from __future__ import annotations

from typing import Optional, Tuple

PLANES = {170: "XY", 180: "XZ", 190: "YZ"}


_F4 = {n: ", ".join(["%.4f"] * n) for n in range(1, 10)}


def _f4(values) -> str:
    return _F4[len(values)] % tuple(values)


def _quote(text: str) -> str:
    return f'"{text}"'


# name -> how rs274 prints the arguments (None: rs274 prints nothing for it)
_FORMAT = {
    "STRAIGHT_TRAVERSE": _f4,
    "STRAIGHT_FEED": _f4,
    "ARC_FEED": lambda a: "%.4f, %.4f, %.4f, %.4f, %d, " % a[:5] + _f4(a[5:]),
    "DWELL": _f4,
    "SET_FEED_RATE": _f4,
    "SET_FEED_MODE": lambda a: f"{a[0]:d}, {a[1]:d}",
    "SET_FEED_REFERENCE": lambda a: a[0],
    "SET_XY_ROTATION": _f4,
    "SELECT_PLANE": lambda a: f"CANON_PLANE_{a[0]}",
    "USE_LENGTH_UNITS": lambda a: "CANON_UNITS_MM" if a[0] == "mm" else "CANON_UNITS_INCHES",
    "SET_G5X_OFFSET": lambda a: f"{a[0]:d}, {_f4(a[1:])}",
    "SET_G92_OFFSET": _f4,
    "SET_MOTION_CONTROL_MODE": lambda a: (f"CANON_CONTINUOUS, {a[1]:f}" if a[0] == "CONTINUOUS"
                                          else f"CANON_{a[0]}"),
    "SET_NAIVECAM_TOLERANCE": _f4,
    "SET_MOTION_OUTPUT_BIT": lambda a: f"{a[0]:d}",
    "CLEAR_MOTION_OUTPUT_BIT": lambda a: f"{a[0]:d}",
    "SET_AUX_OUTPUT_BIT": lambda a: f"{a[0]:d}",
    "SET_MOTION_OUTPUT_VALUE": lambda a: "%d,%f" % a,   # M67: rs274 prints no space
    "SET_AUX_OUTPUT_VALUE": lambda a: "%d,%f" % a,      # M68
    "CLEAR_AUX_OUTPUT_BIT": lambda a: f"{a[0]:d}",
    "SET_SPINDLE_SPEED": lambda a: f"{a[0]:d}, {a[1]:.4f}",
    "START_SPINDLE_CLOCKWISE": lambda a: f"{a[0]:d}",
    "START_SPINDLE_COUNTERCLOCKWISE": lambda a: f"{a[0]:d}",
    "STOP_SPINDLE_TURNING": lambda a: f"{a[0]:d}",
    "SET_SPINDLE_MODE": lambda a: f"{a[0]:d} {a[1]:.4f}",
    "COMMENT": lambda a: _quote(a[0]),
    "MESSAGE": lambda a: _quote(a[0]),
    "PROGRAM_STOP": lambda a: "",
    "OPTIONAL_PROGRAM_STOP": lambda a: "",
    "PALLET_SHUTTLE": lambda a: "",
    "PROGRAM_END": lambda a: "",
    "FINISH": lambda a: "",  # a program ended by its closing %
    "ON_RESET": lambda a: "",
    "MIST_ON": lambda a: "",
    "MIST_OFF": lambda a: "",
    "FLOOD_ON": lambda a: "",
    "FLOOD_OFF": lambda a: "",
    "USE_TOOL_LENGTH_OFFSET": lambda a: "0.0000 0.0000 0.0000, 0.0000 0.0000 0.0000, "
                                        "0.0000 0.0000 0.0000",
    "WAIT": None,   # M66: (index, input type 0 digital / 1 analog, mode L, timeout s)
    "PRINT": None,  # (PRINT,...): rs274 writes the text itself, not as a call
}


class Canon:
    """One canonical command: ``name``, ``args``, and where it came from."""

    __slots__ = ("name", "args", "file", "line", "n")

    def __init__(self, name: str, args: Tuple = (), file: str = "", line: int = 0,
                 n: Optional[int] = None):
        self.name, self.args, self.file, self.line, self.n = name, args, file, line, n

    def text(self) -> Optional[str]:
        """``NAME(args)`` as rs274 -g prints it, or None if rs274 prints nothing."""
        fmt = _FORMAT[self.name]  # every command the interpreter makes is in the table
        if fmt is None:
            return None
        return f"{self.name}({fmt(self.args)})"

    def __repr__(self) -> str:
        where = f"{self.file}:{self.line}" if self.line else self.file
        return f"<{self.name}{self.args!r} at {where}>"

    def __eq__(self, other) -> bool:
        return (isinstance(other, Canon) and self.name == other.name and self.args == other.args)

    __hash__ = None  # type: ignore[assignment]
