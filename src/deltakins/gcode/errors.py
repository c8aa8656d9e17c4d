"""The one exception a G-code program can raise."""
from __future__ import annotations


class GCodeError(ValueError):
    """A program LinuxCNC would refuse: ``FILE:LINE: message``.

    ``file`` is the path as given, ``line`` the 1-based line number (0 when the error is
    not on a line, e.g. an unreadable file), ``message`` the reason in LinuxCNC's words."""

    def __init__(self, file: str, line: int, message: str):
        self.file, self.line, self.message = file, line, message
        super().__init__(f"{file}:{line}: {message}" if line else f"{file}: {message}")


class ProgramError(Exception):
    """Raised inside the reader and interpreter with a message only; the interpreter
    turns it into a GCodeError carrying the file and line it was working on."""

    def __init__(self, message: str):
        super().__init__(message)
        self.message = message
