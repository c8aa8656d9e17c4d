"""RS274/NGC G-code as LinuxCNC 2.9 reads it: a reader, an interpreter with LinuxCNC's
modal groups and order of execution, O-word control flow, parameters and expressions,
emitting canonical commands (:class:`Canon`) with their source file and line.

>>> from deltakins.gcode import interpret
>>> for cmd in interpret("gcode/pick_and_place.ngc"):
...     print(cmd.line, cmd.text())
"""
from __future__ import annotations

import os
from typing import Iterator, Optional, Sequence

from .canon import Canon
from .errors import GCodeError
from .interp import Interpreter

__all__ = ["Canon", "GCodeError", "Interpreter", "interpret", "options_from_ini", "rs274_lines"]


def __getattr__(name: str):
    # options_from_ini reads a machine's INI (deltakins.config): imported when first
    # used, so that the interpreter alone (deltakins canon) starts without it
    if name == "options_from_ini":
        from .options import options_from_ini

        globals()[name] = options_from_ini
        return options_from_ini
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def interpret(path: "str | os.PathLike[str]", *, search_path: Sequence[str] = (),
              block_delete: bool = False, machine_units: str = "mm",
              max_lines: Optional[int] = None, axes: Optional[str] = None,
              wait_result=None, units: str = "mm") -> Iterator[Canon]:
    """The canonical commands of a program, in order, as they are interpreted.

    Raises :class:`GCodeError` (``FILE:LINE: message``) where LinuxCNC would stop, and
    after ``max_lines`` executed lines (a guard against endless loops; None: the
    default, :data:`deltakins.limits.MAX_EXECUTED_LINES`).  Subroutine files are looked
    up in the program's folder, then in ``search_path``.  ``axes``: the machine's
    axis letters ([TRAJ]COORDINATES; None: all nine), a word for another axis is an
    error.  ``wait_result``: see :class:`Interpreter`.  The keyword arguments from a
    machine's INI: ``interpret(path, **options_from_ini(ini))``."""
    extra = {} if axes is None else {"axes": axes}
    return Interpreter(path, search_path=search_path, block_delete=block_delete,
                       machine_units=machine_units, max_lines=max_lines,
                       wait_result=wait_result, units=units, **extra).run()


def rs274_lines(commands) -> Iterator[str]:
    """The commands as LinuxCNC's ``rs274 -g`` prints them, numbered from 1."""
    from .canon import _FORMAT

    number = 0
    for cmd in commands:
        name = cmd.name
        fmt = _FORMAT[name]
        if fmt is None:
            if name == "PRINT":
                yield cmd.args[0]
            continue
        number += 1
        n = cmd.n
        yield (f"{number:5d} N..... {name}({fmt(cmd.args)})" if n is None
               else f"{number:5d} N{n:<6d}{name}({fmt(cmd.args)})")
