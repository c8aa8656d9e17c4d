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
              wait_result=None, units: str = "mm",
              length_units: Optional[float] = None) -> Iterator[Canon]:
    """The canonical commands of a program, in order, as they are interpreted.

    Raises :class:`GCodeError` (``FILE:LINE: message``) where LinuxCNC would stop, and
    after ``max_lines`` executed lines (a guard against endless loops; None: the
    default, :data:`deltakins.limits.MAX_EXECUTED_LINES`).  Subroutine files are looked
    up in the program's folder, then in ``search_path``.  ``axes``: the machine's
    axis letters ([TRAJ]COORDINATES; None: all nine), a word for another axis is an
    error.  ``wait_result``, ``length_units``: see :class:`Interpreter`.  The keyword arguments from a
    machine's INI: ``interpret(path, **options_from_ini(ini))``."""
    extra = {} if axes is None else {"axes": axes}
    return Interpreter(path, search_path=search_path, block_delete=block_delete,
                       machine_units=machine_units, max_lines=max_lines,
                       wait_result=wait_result, units=units, length_units=length_units,
                       **extra).run()


#: the motion calls printed in C, in batches (csrc/gcode/dk_canon_text.c)
_MOTION_KINDS = {"STRAIGHT_TRAVERSE": 0, "STRAIGHT_FEED": 1, "ARC_FEED": 2}
_BATCH = 512


def rs274_lines(commands) -> Iterator[str]:
    """The commands as LinuxCNC's ``rs274 -g`` prints them, numbered from 1."""
    from .canon import _FORMAT

    pending: list = []  # motion calls not printed yet
    number = 0
    commands = iter(commands)
    while True:
        try:
            cmd = next(commands)
        except StopIteration:
            break
        except BaseException:  # what came before an error is printed before it
            yield from _motion_lines(pending, number + 1)
            raise
        name = cmd.name
        if name in _MOTION_KINDS and (name != "ARC_FEED" or type(cmd.args[4]) is int):
            pending.append(cmd)
            if len(pending) >= _BATCH:
                yield from _motion_lines(pending, number + 1)
                number += len(pending)
                pending = []
            continue
        if pending:
            yield from _motion_lines(pending, number + 1)
            number += len(pending)
            pending = []
        fmt = _FORMAT[name]
        if fmt is None:
            if name == "PRINT":
                yield cmd.args[0]
            continue
        number += 1
        yield _python_line(number, cmd, fmt)
    yield from _motion_lines(pending, number + 1)


def _python_line(number: int, cmd, fmt) -> str:
    n = cmd.n
    return (f"{number:5d} N..... {cmd.name}({fmt(cmd.args)})" if n is None
            else f"{number:5d} N{n:<6d}{cmd.name}({fmt(cmd.args)})")


def _motion_lines(cmds: list, first: int) -> Iterator[str]:
    """The lines of a run of motion calls, numbered from ``first``: printed in C, or
    in Python where a value is not a number C can take (an int beyond a double)."""
    if not cmds:
        return
    from .._gcode import ffi, lib
    from .canon import _FORMAT

    values: list = []
    counts = []
    for cmd in cmds:
        values.extend(cmd.args)
        counts.append(len(cmd.args))
    try:
        if max(counts) > lib.DK_CANON_MAX_VALUES:
            raise OverflowError
        c_values = ffi.new("double[]", values)
    except (TypeError, OverflowError):
        for k, cmd in enumerate(cmds):
            yield _python_line(first + k, cmd, _FORMAT[cmd.name])
        return
    kinds = [_MOTION_KINDS[cmd.name] for cmd in cmds]
    n_words = [-1 if cmd.n is None else cmd.n for cmd in cmds]
    # a line's fixed text is under 64 characters; a number's at most 330 (1.8e308 "%.4f")
    capacity = 64 * len(cmds) + 340 * len(values) + 1
    out = ffi.new("char[]", capacity)
    length = lib.dk_canon_lines(kinds, n_words, counts, len(cmds), c_values, first, out,
                                capacity)
    if length < 0:
        raise RuntimeError(f"internal: dk_canon_lines failed ({-length})")
    yield from ffi.unpack(out, length).decode("ascii").splitlines()
