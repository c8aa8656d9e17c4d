"""Machine configuration files in LinuxCNC's INI format.

LinuxCNC's rules rather than Python's configparser: keys are case-sensitive (the
geometry keys R and r differ only in case), a key may repeat (``HALFILE``), ``#`` and
``;`` start a comment line, the first occurrence of a key is its value.  Every error
names the file and line.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from typing import Dict, List, Optional, Tuple


class ConfigError(ValueError):
    """A configuration file that cannot be used; the message is ``FILE:LINE: ...``."""

    def __init__(self, path: str, line: Optional[int], message: str):
        self.path, self.line, self.message = path, line, message
        where = f"{path}:{line}" if line else path
        super().__init__(f"{where}: {message}")


@dataclass
class Ini:
    """A parsed INI file: ``ini.get("KINS", "R")``, ``ini.getall("HAL", "HALFILE")``."""

    path: str
    # section -> list of (key, value, line)
    sections: Dict[str, List[Tuple[str, str, int]]] = field(default_factory=dict)
    section_lines: Dict[str, int] = field(default_factory=dict)

    @classmethod
    def read(cls, path: "str | os.PathLike[str]") -> "Ini":
        path = os.fspath(path)
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except OSError as exc:
            raise ConfigError(path, None, f"cannot read: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise ConfigError(path, None, "not a text file (UTF-8)") from None
        return cls.parse(text, path)

    @classmethod
    def parse(cls, text: str, path: str = "<string>") -> "Ini":
        ini = cls(path)
        current: Optional[str] = None
        for number, raw in enumerate(text.splitlines(), start=1):
            line = raw.strip()
            if not line or line[0] in "#;":
                continue
            if line.startswith("["):
                if not line.endswith("]") or len(line) < 3:
                    raise ConfigError(path, number, f"bad section header {line!r}")
                current = line[1:-1].strip()
                ini.sections.setdefault(current, [])
                ini.section_lines.setdefault(current, number)
                continue
            key, eq, value = line.partition("=")
            if not eq or not key.strip():
                raise ConfigError(path, number, f"expected KEY = VALUE, got {line!r}")
            if current is None:
                raise ConfigError(path, number, "key outside any [SECTION]")
            ini.sections[current].append((key.strip(), value.strip(), number))
        return ini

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
        """``[section]key`` as a finite float, or ``default``; ConfigError if the key is
        missing and there is no default."""
        value = self.getfloat(section, key, default, required=default is None)
        assert value is not None
        return value

    def line_of(self, section: str, key: Optional[str] = None) -> Optional[int]:
        if key is None:
            return self.section_lines.get(section)
        hit = self.find(section, key)
        return hit[1] if hit else self.section_lines.get(section)
