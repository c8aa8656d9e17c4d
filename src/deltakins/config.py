"""Machine configuration files in LinuxCNC's INI format.

LinuxCNC's rules rather than Python's configparser: keys are case-sensitive (the
geometry keys R and r differ only in case), a key may repeat (``HALFILE``), ``#`` and
``;`` start a comment line, the first occurrence of a key is its value, a line ending
in ``\\`` goes on on the next one (at most 20 times).  Refused, where LinuxCNC would
read something else than it seems to say: a section given twice (LinuxCNC reads only
the first), ``#INCLUDE`` (LinuxCNC's launcher expands it; deltakins does not), control
characters.  Every error names the file and line.

``Ini.read`` also checks every key deltakins reads (its type, sign, range and the
rules between keys: :mod:`deltakins.config_schema`), once, so that the readers get
values that mean something.
"""
from __future__ import annotations

import math
import os
import re
from dataclasses import field
from typing import Dict, Iterator, List, Optional, Tuple

from . import files, limits
from .records import record

#: LinuxCNC's inifile.cc: at most this many lines joined by trailing backslashes.
MAX_EXTEND_LINES = 20

_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")
_HEADER = re.compile(r"\[([^\[\]]*)\]\s*(?:[#;].*)?\Z")


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message is ``FILE:LINE: ...``."""

    def __init__(self, path: str, line: Optional[int], message: str):
        self.path, self.line, self.message = path, line, message
        where = f"{path}:{line}" if line else path
        super().__init__(f"{where}: {message}")


@record
class Ini:
    """A parsed INI file: ``ini.get("KINS", "R")``, ``ini.getall("HAL", "HALFILE")``."""

    path: str
    # section -> list of (key, value, line)
    sections: Dict[str, List[Tuple[str, str, int]]] = field(default_factory=dict)
    section_lines: Dict[str, int] = field(default_factory=dict)

    @classmethod
    def read(cls, path: "str | os.PathLike[str]", *, validate: bool = True) -> "Ini":
        """The file, read with bounds (a regular UTF-8 file of at most
        limits.MAX_TEXT_FILE_BYTES: ``/dev/zero``, a FIFO or a folder is a ConfigError at
        once) and, with ``validate``, checked against :mod:`deltakins.config_schema`
        (every key deltakins reads: its type, sign and range, at its line)."""
        path = os.fspath(path)
        try:
            text = files.read_text(path, limits.MAX_TEXT_FILE_BYTES)
        except files.InputFileError as exc:
            raise ConfigError(exc.path, None, exc.message) from None
        return cls.parse(text, path, validate=validate)

    @classmethod
    def parse(cls, text: str, path: str = "<string>", *, validate: bool = False) -> "Ini":
        """The INI text's sections and keys (LinuxCNC's syntax, see the module doc);
        ``validate``: also check it as :meth:`read` does."""
        ini = cls(path)
        current: Optional[str] = None
        for number, line in _logical_lines(text, path):
            if line.startswith("["):
                current = _section_name(line, path, number)
                if current in ini.section_lines:
                    raise ConfigError(path, number, f"[{current}] is given again (first at line "
                                      f"{ini.section_lines[current]}; LinuxCNC reads only the "
                                      "first): merge the two")
                ini.sections[current] = []
                ini.section_lines[current] = number
                continue
            key, eq, value = line.partition("=")
            if not eq or not key.strip():
                raise ConfigError(path, number, f"expected KEY = VALUE, got {_quoted(line)}")
            if current is None:
                raise ConfigError(path, number, "key outside any [SECTION]")
            ini.sections[current].append((key.strip(), value.strip(), number))
        return ini.validate() if validate else ini

    def validate(self) -> "Ini":
        """Check every key deltakins reads (:func:`deltakins.config_schema.validate`), as
        :meth:`read` does; for an Ini made by :meth:`parse`.  Returns self."""
        from .config_schema import validate

        return validate(self)

    def has_section(self, section: str) -> bool:
        return section in self.sections

    def find(self, section: str, key: str) -> Optional[Tuple[str, int]]:
        """The first (value, line) of ``[section]key``, or None."""
        for k, v, line in self.sections.get(section, ()):
            if k == key:
                return v, line
        return None

    def get(self, section: str, key: str, default: Optional[str] = None) -> Optional[str]:
        hit = self.find(section, key)
        return hit[0] if hit else default

    def getall(self, section: str, key: str) -> List[str]:
        return [v for k, v, _ in self.sections.get(section, ()) if k == key]

    def getfloat(self, section: str, key: str, default: Optional[float] = None,
                 *, required: bool = False) -> Optional[float]:
        """``[section]key`` as a finite float; ConfigError names the line if it is not."""
        hit = self.find(section, key)
        if hit is None:
            if required:
                where = self.section_lines.get(section)
                what = f"[{section}] has no {key}" if where else f"no [{section}] section"
                raise ConfigError(self.path, where, f"{what} (needed: {key} = number)")
            return default
        value, line = hit
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(self.path, line, f"[{section}]{key} = {value!r} is not a number") from None
        if not math.isfinite(number):
            raise ConfigError(self.path, line, f"[{section}]{key} = {value!r} is not finite")
        return number

    def number(self, section: str, key: str, default: Optional[float] = None) -> float:
        """``[section]key`` as a finite float, or ``default``, or LinuxCNC's own default
        for it (LINUXCNC_DEFAULTS: a [JOINT_n]MAX_VELOCITY LinuxCNC reads as 1, say);
        ConfigError if the key is missing and there is none."""
        if default is None:
            default = LINUXCNC_DEFAULTS.get((section.rstrip("0123456789"), key))
        value = self.getfloat(section, key, default, required=default is None)
        assert value is not None
        return value

    def line_of(self, section: str, key: Optional[str] = None) -> Optional[int]:
        if key is None:
            return self.section_lines.get(section)
        hit = self.find(section, key)
        return hit[1] if hit else self.section_lines.get(section)


# -- the text, line by line -----------------------------------------------------------------

def _quoted(text: str, most: int = 60) -> str:
    return repr(text if len(text) <= most else text[:most - 3] + "...")


def _physical(raw: str, path: str, number: int) -> str:
    """A line without its CR (DOS line ends); a control character is refused."""
    line = raw[:-1] if raw.endswith("\r") else raw
    bad = _CONTROL.search(line)
    if bad:
        raise ConfigError(path, number, f"control character {bad.group()!r} in column "
                          f"{bad.start() + 1}: not a line of text")
    return line


def _logical_lines(text: str, path: str) -> Iterator[Tuple[int, str]]:
    """(number, text) of each line that is not blank or a comment, stripped, with its
    continuation lines joined (LinuxCNC: the backslash goes, nothing replaces it)."""
    physical = (text[1:] if text.startswith("\ufeff") else text).split("\n")
    k = 0
    while k < len(physical):
        start = k + 1
        line = _physical(physical[k], path, start)
        extends = 0
        while line.endswith("\\") and k + 1 < len(physical):
            extends += 1
            if extends > MAX_EXTEND_LINES:
                raise ConfigError(path, start, f"more than {MAX_EXTEND_LINES} lines joined by "
                                  "trailing backslashes (LinuxCNC's limit)")
            k += 1
            following = _physical(physical[k], path, k + 1)
            if following.lstrip().startswith("["):
                raise ConfigError(path, k, "the trailing backslash joins the next line, a "
                                  "[SECTION] header, to this one")
            line = line[:-1] + following
        k += 1
        line = line.strip()
        if line.startswith("#INCLUDE"):
            raise ConfigError(path, start, "#INCLUDE is not supported (LinuxCNC's launcher "
                              "expands it, deltakins does not): put the included lines here")
        if line and line[0] not in "#;":
            yield start, line


def _section_name(line: str, path: str, number: int) -> str:
    m = _HEADER.match(line)
    if not m or not m.group(1).strip():
        raise ConfigError(path, number, f"bad section header {_quoted(line)}")
    return m.group(1).strip()


#: (section without its number, key) -> the value LinuxCNC 2.9 takes where the INI has
#: none (its inijoint.cc, iniaxis.cc and emccfg.h)
LINUXCNC_DEFAULTS = {
    ("JOINT_", "MAX_VELOCITY"): 1.0, ("JOINT_", "MAX_ACCELERATION"): 1.0,
    ("JOINT_", "MIN_LIMIT"): -1e99, ("JOINT_", "MAX_LIMIT"): 1e99,
    ("JOINT_", "FERROR"): 1.0, ("JOINT_", "HOME"): 0.0,
}


MM_PER_INCH = 25.4


def mm_per_unit(units: str) -> float:
    """mm in one of the machine's length units ("mm" or "in", as machine_units)."""
    return MM_PER_INCH if units == "in" else 1.0


def machine_units(ini: Ini) -> str:
    """[TRAJ]LINEAR_UNITS as "mm" or "in" (mm where it is not given)."""
    from .config_schema import linear_unit

    text = ini.get("TRAJ", "LINEAR_UNITS")
    return "mm" if text is None else linear_unit(text)


def joint_count(ini: Ini) -> int:
    """The machine's joints: [KINS]JOINTS, 3 (the arms) to 9 (and the extra axes A B C
    U V W, joint n = axis n as rotarydeltakins passes them through); without the key,
    4 where there is a [JOINT_3] section, else 3."""
    if ini.get("KINS", "JOINTS") is not None:
        return int(ini.number("KINS", "JOINTS"))
    return 4 if ini.has_section("JOINT_3") else 3


def point_width(ini: Ini) -> int:
    """The width W of the machine's points and joint vectors: x y z (joints 0-2), then
    the extra axes a b c u v w in joint order; at least 4 (x y z a: a machine without the
    4th joint keeps A at 0)."""
    return max(4, joint_count(ini))


def passive_limits(ini: Ini) -> Tuple[float, float, float, float]:
    """[KINS] SWING_LIMIT, ELBOW_MIN, ELBOW_MAX, MIN_CONDITIONING (deg, deg, deg, 1/cond(J)),
    a missing one no limit: read here for the check, the workspace and the virtual robot
    alike, so that none of them flags a pose another accepts.  Raises ConfigError (FILE:LINE)
    where they contradict each other."""
    swing = ini.number("KINS", "SWING_LIMIT", math.inf)
    elbow_min = ini.number("KINS", "ELBOW_MIN", -math.inf)
    elbow_max = ini.number("KINS", "ELBOW_MAX", math.inf)
    conditioning = ini.number("KINS", "MIN_CONDITIONING", 0.0)
    if not 0.0 <= conditioning <= 1.0:
        raise ConfigError(ini.path, ini.line_of("KINS", "MIN_CONDITIONING"),
                          "[KINS]MIN_CONDITIONING must be in [0, 1] (it is 1/cond(J))")
    if elbow_min > elbow_max:
        raise ConfigError(ini.path, ini.line_of("KINS", "ELBOW_MIN"), "[KINS]ELBOW_MIN is above ELBOW_MAX")
    return swing, elbow_min, elbow_max, conditioning
