"""The interpreter's settings from a machine's INI file, as LinuxCNC reads them.

``[RS274NGC]SUBROUTINE_PATH``: the folders searched for ``name.ngc`` after the program's
own, colon-separated, at most 10 (LinuxCNC ignores the ones after); a relative folder is
relative to the INI file's folder (LinuxCNC: "relative to the current directory for the
INI file", which is where LinuxCNC runs).  Empty entries are skipped, as LinuxCNC does; a
folder that does not exist is refused here (LinuxCNC skips it silently, and a misspelt
folder then shows only as a missing subroutine when the program runs).

``[RS274NGC]MAX_EXECUTED_LINES``: the executed-lines guard (deltakins' own key, default
:data:`deltakins.limits.MAX_EXECUTED_LINES`), an integer >= 1.
"""
from __future__ import annotations

import os
import re
from typing import Any, Dict, List

from .. import limits
from ..config import ConfigError, Ini

#: LinuxCNC's limit on SUBROUTINE_PATH's entries (its message: "too many entries in
#: SUBROUTINE_PATH, max=10").
MAX_SUBROUTINE_FOLDERS = 10

_INTEGER = re.compile(r"\+?[0-9]+")


def options_from_ini(ini: Ini) -> Dict[str, Any]:
    """``{"search_path": [...], "max_lines": N}``: keyword arguments of
    :func:`~deltakins.gcode.interpret` and :class:`~deltakins.gcode.Interpreter` from
    the INI's [RS274NGC] section (defaults where a key is absent).  A bad value is a
    :class:`~deltakins.config.ConfigError` naming the INI line."""
    from ..config import machine_units

    units = machine_units(ini)  # LinuxCNC's interpreter starts in the machine's units
    return {"search_path": _search_path(ini), "max_lines": _max_executed_lines(ini),
            "axes": _axes(ini), "machine_units": units, "units": units}


def _axes(ini: Ini) -> str:
    """The axes a program may name: [TRAJ]COORDINATES (validated with the INI), but an
    extra axis whose joint the machine does not have (rotarydeltakins: joint n is axis
    n of X Y Z A B C U V W, so A needs 4 joints, B 5, ... W 9); without the key, X Y Z
    and the extra axes of the machine's joints."""
    from ..config import joint_count

    joints = joint_count(ini)
    text = ini.get("TRAJ", "COORDINATES")
    order = "xyzabcuvw"
    axes = order[:joints] if text is None else "".join(c for c in text.lower() if not c.isspace())
    return "".join(c for c in axes if order.index(c) < max(3, joints))


def _search_path(ini: Ini) -> List[str]:
    hit = ini.find("RS274NGC", "SUBROUTINE_PATH")
    if hit is None:
        return []
    value, line = hit
    entries = [e for e in value.split(":") if e]
    if len(entries) > MAX_SUBROUTINE_FOLDERS:
        raise ConfigError(ini.path, line, f"[RS274NGC]SUBROUTINE_PATH has {len(entries)} "
                          f"folders, more than the {MAX_SUBROUTINE_FOLDERS} LinuxCNC reads")
    base = os.path.dirname(os.path.abspath(ini.path))
    folders = []
    for entry in entries:
        folder = os.path.normpath(os.path.join(base, entry))
        if not os.path.isdir(folder):
            raise ConfigError(ini.path, line, f"[RS274NGC]SUBROUTINE_PATH: {entry!r} is not "
                              f"a folder ({folder})")
        folders.append(folder)
    return folders


def _max_executed_lines(ini: Ini) -> int:
    hit = ini.find("RS274NGC", "MAX_EXECUTED_LINES")
    if hit is None:
        return limits.MAX_EXECUTED_LINES
    value, line = hit
    if not _INTEGER.fullmatch(value) or int(value) < 1:
        raise ConfigError(ini.path, line, f"[RS274NGC]MAX_EXECUTED_LINES = {value!r} is not "
                          "an integer >= 1 (lines executed before a program is stopped as an "
                          "endless loop)")
    return int(value)
