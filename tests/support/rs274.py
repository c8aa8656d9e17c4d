"""Run LinuxCNC's standalone G-code interpreter ``rs274 -g`` and parse what it prints.

``rs274 -g FILE`` prints one canonical call a line on stdout::

        12 N..... STRAIGHT_FEED(20.0000, 20.0000, -900.0000, 0.0000, 0.0000, 0.0000)
        13 N10    DWELL(1.5000)

(a running count, the block's N word or ``N.....``, the call).  ``(PRINT,...)`` text goes to
stdout too, on lines of its own, which are not calls: :func:`parse_output` gives them, in
order among the calls, as ``("PRINT", [text])``.  stderr always starts with a line
``executing``; on an error it goes on with the message and the text of the offending source
line, and the run stops.  The exit code is not reliable: the error is read from stderr.

rs274 looks for the file ``name.ngc`` of ``o<name> call`` in its current directory only
(without an INI file there is no SUBROUTINE_PATH; the program's own directory is not
searched).  :func:`program_cwd` gives the directory to run a program in: its ``subs/``
subdirectory where there is one, else its own directory.  The program is passed by its
absolute path, so any cwd works.

:func:`parse_canon` reads text in the same format, so that ``deltakins canon`` output is
parsed by the same code.
"""
from __future__ import annotations

import re
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

RS274 = "rs274"
TIMEOUT = 60
#: rs274 killed by a signal (a SIGBUS now and then when several run at once on a loaded
#: machine, before it prints anything of the program) is run again, this many times at most
CRASH_RETRIES = 5

Call = tuple[str, list[str]]

#: ``<count> N<number or .....><padding><NAME>(<args>)``; N100000 leaves no space.
_CALL = re.compile(r"^\s*\d+ N(?:\.+|\d+) *([A-Z][A-Z0-9_]*)\((.*)\)\s*$")
#: Line numbers that rs274 puts in some messages: "4: undefined O-word label: ...",
#: "EOF in file:x.ngc seeking o-word: o<x> from line: 4".
_LINE_IN_MESSAGE = (re.compile(r"^(\d+): "), re.compile(r"from line: (\d+)"))


@dataclass
class Result:
    calls: list[Call]  #: (name, argument strings) of each call, in order
    events: list[Call]  #: the calls and ("PRINT", [text]) for each other line, in order
    lines: list[str]  #: the raw call texts, e.g. "DWELL(1.5000)"
    error: str | None  #: rs274's error message, None if the program was accepted
    error_line: int | None  #: 1-based line of the error in the program, if found
    stdout: str
    stderr: str


def have_rs274() -> bool:
    return shutil.which(RS274) is not None


def program_cwd(path: str | Path) -> Path:
    """The directory to run a program in, so that rs274 finds its subroutine files."""
    here = Path(path).resolve().parent
    return here / "subs" if (here / "subs").is_dir() else here


def split_args(text: str) -> list[str]:
    """The arguments of a call as printed: a quoted string is one argument."""
    text = text.strip()
    if not text:
        return []
    if len(text) >= 2 and text[0] == text[-1] == '"':
        return [text]
    return [a.strip() for a in text.split(",")]


def _calls_and_lines(text: str) -> tuple[list[Call], list[str]]:
    calls, lines = [], []
    for raw in text.splitlines():
        m = _CALL.match(raw)
        if m:
            calls.append((m.group(1), split_args(m.group(2))))
            lines.append(f"{m.group(1)}({m.group(2)})")
    return calls, lines


def parse_output(text: str) -> list[Call]:
    """The calls, and ("PRINT", [line]) for each line that is not a call (what
    ``(PRINT,...)`` printed), in the order printed."""
    out: list[Call] = []
    for raw in text.splitlines():
        m = _CALL.match(raw)
        out.append((m.group(1), split_args(m.group(2))) if m else ("PRINT", [raw]))
    return out


def parse_canon(text: str) -> list[Call]:
    """The (name, argument strings) of each canonical call in ``rs274 -g`` format output."""
    return _calls_and_lines(text)[0]


def parse_error(stderr: str) -> tuple[str | None, str | None]:
    """(message, offending source text) from rs274's stderr; (None, None) if no error."""
    rest = [s for s in stderr.splitlines() if s.strip()]
    if rest and rest[0].strip() == "executing":
        rest = rest[1:]
    if not rest:
        return None, None
    return rest[0].strip(), (rest[-1] if len(rest) > 1 else None)


def find_error_line(path: str | Path, message: str, text: str | None) -> int | None:
    """The 1-based line of an error: from a line number in the message, else the unique
    line of the program whose text is the offending text."""
    for pattern in _LINE_IN_MESSAGE:
        m = pattern.search(message)
        if m:
            return int(m.group(1))
    if text is None:
        return None
    source = Path(path).read_text(errors="replace").splitlines()
    hits = [i for i, s in enumerate(source, 1) if s.strip() == text.strip()]
    if text.strip() == "%" and len(hits) >= 2:
        return hits[1]  # the closing "%", where rs274 stops (the first one opens the program)
    return hits[0] if len(hits) == 1 else None


def run_rs274(path: str | Path, cwd: str | Path | None = None) -> Result:
    """Run ``rs274 -g`` on a program, in ``cwd`` (default :func:`program_cwd`)."""
    path = Path(path).resolve()
    for _ in range(CRASH_RETRIES):
        proc = subprocess.run([RS274, "-g", str(path)], check=False,
                              cwd=cwd or program_cwd(path), stdin=subprocess.DEVNULL,
                              capture_output=True, text=True, errors="replace",
                              timeout=TIMEOUT)
        if proc.returncode >= 0:
            break
    calls, lines = _calls_and_lines(proc.stdout)
    error, text = parse_error(proc.stderr)
    line = find_error_line(path, error, text) if error else None
    return Result(calls, parse_output(proc.stdout), lines, error, line, proc.stdout,
                  proc.stderr)
