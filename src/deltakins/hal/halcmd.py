"""halcmd files, read as LinuxCNC's halcmd reads them.

Lines: ``#`` comments, ``\\`` continuations, words split like a shell's (quotes keep
spaces), ``[SECTION]KEY`` from the INI and ``$VAR`` / ``${VAR}`` from the environment
substituted first.  Commands: loadrt, loadusr (Python user components, see
:mod:`.user`; ``-w sleep N`` advances simulated time by N seconds), unloadusr, net
(with ``=>`` / ``<=`` / ``<=>``), newsig, setp, sets, getp, gets, addf (with a
position), delf, start, stop, show, alias, source, unlinkp, echo, quit.
Errors are ``FILE:LINE: message`` (a file that cannot be read at all: ``FILE:
message``), with the control characters of what they quote escaped.

Files are read with bounds (:func:`deltakins.files.read_text`): a regular file of at
most MAX_TEXT_FILE_BYTES, so that ``/dev/zero``, a FIFO or a folder is an error, not a
hang.  Lines end at ``\\n`` only (a form feed or a \\x1c in a comment does not shift
the line numbers of the errors after it).  Every numeric argument is checked (thread
periods, counts, positions, sleeps), and so are names.
"""
from __future__ import annotations

import math
import os
import re
import shlex
from typing import Callable, Dict, List, Optional

from .. import files, limits
from . import components, user
from .core import (TYPES, Hal, HalError, c_float, c_integer, check_name, check_period,
                   escape, fmt)

_DIRECTION = {"in": "IN", "out": "OUT", "io": "I/O"}  # as halcmd's show prints them
_INI_REF = re.compile(r"\[([^\]]+)\]([A-Za-z0-9_]+)")
_ENV_REF = re.compile(r"\$(?:\{([A-Za-z_][A-Za-z0-9_]*)\}|([A-Za-z_][A-Za-z0-9_]*))")
# what makes a line more than words between blanks for shlex: its quotes, escape and
# comment characters, and whitespace other than its own (' \t\r\n': str.split would
# split at a form feed or a no-break space, shlex keeps them in the word)
_NOT_PLAIN = re.compile(r"['\"\\#]|(?![ \t\r\n])\s")


def split_words(text: str) -> List[str]:
    """The words of a command, as ``shlex.split(text, comments=True)`` gives them
    (ValueError for bad quoting), without shlex's character-by-character reader for
    the plain lines that are nearly all of a HAL file (shlex was most of its reading)."""
    if _NOT_PLAIN.search(text) is None:
        return text.split()
    return shlex.split(text, comments=True)


class HalFileError(ValueError):
    """``FILE:LINE: message`` (``FILE: message`` when line is None: the file itself
    could not be read)."""

    def __init__(self, file: str, line: Optional[int], message: str):
        self.file, self.line, self.message = file, line, escape(message)
        where = escape(str(file)) if line is None else f"{escape(str(file))}:{line}"
        super().__init__(f"{where}: {self.message}")


class Halcmd:
    """Runs halcmd commands against a Hal; ``out`` receives what halcmd prints."""

    def __init__(self, hal: Optional[Hal] = None, ini=None, out: Callable[[str], None] = print,
                 modules: Optional[dict] = None):
        self.hal = hal or Hal()
        self.ini = ini
        if ini is not None:  # (the kinematics modules' pins start at its [KINS] geometry)
            self.hal.config_ini = ini
        self.out = out
        self.modules = modules or {}  # loadrt modules the runner provides (motmod)
        self.depth = 0
        self.path = "<halcmd>"  # the file being run: loadusr finds scripts beside it
        self.where: Optional[tuple] = None  # (FILE, LINE) of the command being run

    # -- files ---------------------------------------------------------------------

    def run_file(self, path: str) -> None:
        """Run a .hal file; HalFileError ``PATH: message`` when it cannot be read."""
        try:
            text = files.read_text(path, limits.MAX_TEXT_FILE_BYTES)
        except files.InputFileError as exc:
            raise HalFileError(exc.path, None, exc.message) from None
        self.run_text(text, os.fspath(path))

    def run_text(self, text: str, path: str = "<halcmd>") -> None:
        outer, self.path = self.path, path
        try:
            self._run_lines(text, path)
        finally:
            self.path = outer

    def _run_lines(self, text: str, path: str) -> None:
        pending, start, number = "", 0, 0
        for number, raw in enumerate(text.split("\n"), start=1):
            raw = raw[:-1] if raw.endswith("\r") else raw
            if not pending:
                start = number
            if raw.rstrip().endswith("\\"):
                pending += raw.rstrip()[:-1] + " "
                continue
            line, pending = pending + raw, ""
            self._run_line(line, path, start)
        if pending:  # a continuation on the last line: the command ends with the file
            self._run_line(pending, path, start)

    def _run_line(self, line: str, path: str, number: int) -> None:
        self.where = (path, number)
        try:
            self.command(line)
        except HalFileError:
            raise
        except user.UserComponentError as exc:  # at the line that loaded it
            if exc.file is None:
                raise HalFileError(path, number, exc.message) from None
            raise HalFileError(exc.file, exc.line, exc.message) from None
        except (HalError, ValueError) as exc:
            raise HalFileError(path, number, str(exc)) from None

    # -- one command -----------------------------------------------------------------

    def substitute(self, line: str) -> str:
        def ini(m):
            if self.ini is None:
                raise HalError(f"[{m.group(1)}]{m.group(2)}: no INI file given")
            value = self.ini.get(m.group(1), m.group(2))
            if value is None:
                raise HalError(f"INI entry [{m.group(1)}]{m.group(2)} not found")
            return value

        def env(m):
            name = m.group(1) or m.group(2)
            if name not in os.environ:
                raise HalError(f"environment variable '{name}' not set")
            return os.environ[name]

        return _ENV_REF.sub(env, _INI_REF.sub(ini, line))

    def command(self, line: str) -> None:
        text = self.substitute(line)
        try:
            words = split_words(text)
        except ValueError as exc:
            raise HalError(f"bad quoting: {exc}") from None
        if not words:
            return
        cmd, args = words[0], words[1:]
        handler = getattr(self, "cmd_" + cmd.replace("-", "_"), None)
        if handler is None:
            raise HalError(f"Unknown command '{cmd}'")
        handler(args)

    def cmd_loadrt(self, args: List[str]) -> None:
        if not args:
            raise HalError("loadrt needs a module name")
        module, options = args[0], _options(args[1:])
        if module == "threads":
            self._threads(options)
            return
        if module in components.OPTION_MODULES or module in self.modules:
            components.load(self.hal, module, options=options, extra=self.modules)
            return
        unknown = sorted(set(options) - {"count", "names"})
        if unknown:
            raise HalError(f"{module}: Unknown parameter `{unknown[0]}={options[unknown[0]]}'")
        if "count" in options and "names" in options:
            raise HalError(f"{module}: count= and names= are mutually exclusive")
        names = _names(module, options["names"]) if options.get("names") else None
        count = 1 if names else _count(module, options.get("count", "1"))
        components.load(self.hal, module, count=count, names=names, extra=self.modules)

    def _threads(self, options: Dict[str, str]) -> None:
        """``loadrt threads name1=N period1=P [fp1=0|1] ...`` (up to 3): every thread
        checked before any is made; a period without a name makes LinuxCNC's
        ``threadK``."""
        known = {f"{key}{k}" for key in ("name", "period", "fp") for k in (1, 2, 3)}
        unknown = sorted(set(options) - known)
        if unknown:
            raise HalError(f"threads: Unknown parameter `{unknown[0]}={options[unknown[0]]}'")
        made = []
        for k in (1, 2, 3):
            name, period = options.get(f"name{k}"), options.get(f"period{k}")
            if period is None:
                if name is not None:
                    raise HalError(f"threads: name{k}={name} without period{k}= (the period "
                                   "in ns)")
                continue
            name = check_name("thread", name if name is not None else f"thread{k}")
            try:
                ns = c_integer(period)
            except ValueError:
                raise HalError(f"threads: period{k}={period} is not a whole number of ns") from None
            if name in self.hal.threads or name in [n for n, _ in made]:
                raise HalError(f"threads: duplicate thread name {name}")
            made.append((name, ns))
        for name, ns in made:  # all checked before any is made
            check_period(name, ns)
        for name, ns in made:
            self.hal.newthread(name, ns)

    def cmd_loadusr(self, args: List[str]) -> None:
        words = [a for a in args if a not in ("-w", "-W", "-i")]
        if words[:1] == ["sleep"]:
            self.hal.advance(sleep_seconds(words[1:], self.hal.max_time))
            return
        user.loadusr(self.hal, args, os.path.dirname(os.path.abspath(self.path)), out=self.out,
                     where=self.where)

    def cmd_unloadusr(self, args: List[str]) -> None:
        if len(args) != 1:
            raise HalError("unloadusr NAME (or all)")
        users = [u for u in self.hal.users if args[0] in ("all", u.name)]
        if not users:
            raise HalError(f"unloadusr: no user component '{args[0]}'")
        for u in users:
            u.close()

    def cmd_net(self, args: List[str]) -> None:
        if len(args) < 2:
            raise HalError("net needs a signal and at least one pin")
        sig, rest = args[0], [a for a in args[1:] if a not in ("=>", "<=", "<=>")]
        self.hal.net(sig, rest)

    def cmd_newsig(self, args: List[str]) -> None:
        if len(args) != 2 or args[1] not in TYPES:
            raise HalError("newsig NAME TYPE (bit, float, s32, u32, s64, u64)")
        self.hal.newsig(args[0], args[1])

    def cmd_setp(self, args: List[str]) -> None:
        if len(args) != 2:
            raise HalError("setp NAME VALUE")
        self.hal.setp(args[0], args[1])

    def cmd_sets(self, args: List[str]) -> None:
        if len(args) != 2:
            raise HalError("sets SIGNAL VALUE")
        self.hal.sets(args[0], args[1])

    def cmd_getp(self, args: List[str]) -> None:
        if len(args) != 1:
            raise HalError("getp NAME")
        self.out(fmt(self.hal.ptype(args[0]), self.hal.getp(args[0])))

    def cmd_gets(self, args: List[str]) -> None:
        if len(args) != 1:
            raise HalError("gets SIGNAL")
        sig = self.hal.signal(args[0])
        self.out(fmt(sig.type, sig.value))

    def cmd_addf(self, args: List[str]) -> None:
        if len(args) not in (2, 3):
            raise HalError("addf FUNCTION THREAD [POSITION]")
        position = -1
        if len(args) == 3:
            try:
                position = c_integer(args[2])
            except ValueError:
                raise HalError(f"addf: position '{args[2]}' is not an integer") from None
        self.hal.addf(args[0], args[1], position)

    def cmd_delf(self, args: List[str]) -> None:
        if len(args) != 2:
            raise HalError("delf FUNCTION THREAD")
        self.hal.delf(args[0], args[1])

    def cmd_start(self, args: List[str]) -> None:
        self.hal.start()

    def cmd_stop(self, args: List[str]) -> None:
        self.hal.stop()

    def cmd_unlinkp(self, args: List[str]) -> None:
        for name in args:
            self.hal.unlink(name)

    def cmd_alias(self, args: List[str]) -> None:
        if len(args) != 3 or args[0] not in ("pin", "param"):
            raise HalError("alias pin|param NAME ALIAS")
        table = self.hal.pins if args[0] == "pin" else self.hal.params
        if args[1] not in table:
            raise HalError(f"{args[0]} '{args[1]}' not found")
        check_name("alias", args[2])
        if args[2] in self.hal.pins or args[2] in self.hal.params:
            raise HalError(f"alias '{args[2]}' is the name of a {args[0]}")
        self.hal.aliases[args[2]] = args[1]

    def cmd_source(self, args: List[str]) -> None:
        """``source FILE``: a file that cannot be read is this line's error."""
        if len(args) != 1:
            raise HalError("source FILE")
        if self.depth >= MAX_SOURCE_DEPTH:
            raise HalError(f"source {args[0]}: more than {MAX_SOURCE_DEPTH} files sourced one "
                           "in another (a file that sources itself?)")
        try:
            text = files.read_text(args[0], limits.MAX_TEXT_FILE_BYTES)
        except files.InputFileError as exc:
            raise HalError(f"source {exc}") from None
        self.depth += 1
        try:
            self.run_text(text, args[0])
        finally:
            self.depth -= 1

    def cmd_echo(self, args: List[str]) -> None:
        self.out(escape(" ".join(args)))

    def cmd_quit(self, args: List[str]) -> None:
        pass

    cmd_exit = cmd_quit

    def cmd_show(self, args: List[str]) -> None:
        what = args[0] if args else "all"
        pattern = args[1] if len(args) > 1 else ""
        if what in ("pin", "all"):
            self.out("Component Pins:")
            self.out("Owner   Type  Dir         Value  Name")
            for name in sorted(self.hal.pins):
                if not name.startswith(pattern):
                    continue
                p = self.hal.pins[name]
                link = ""
                if p.signal is not None:
                    arrow = {"out": "==>", "in": "<==", "io": "<=>"}[p.dir]
                    link = f" {arrow} {p.signal.name}"
                self.out(f"{_owner(self.hal, p.owner):>6}  {p.type:<5} {_DIRECTION[p.dir]:<3} "
                         f"{fmt(p.type, p.value):>13}  {name}{link}")
            self.out("")
        if what in ("param", "all"):
            self.out("Parameters:")
            self.out("Owner   Type  Dir         Value  Name")
            for name in sorted(self.hal.params):
                if not name.startswith(pattern):
                    continue
                q = self.hal.params[name]
                self.out(f"{_owner(self.hal, q.owner):>6}  {q.type:<5} {q.dir.upper():<3} "
                         f"{fmt(q.type, q.value):>13}  {name}")
            self.out("")
        if what in ("sig", "signal", "all"):
            self.out("Signals:")
            self.out("Type          Value  Name     (linked to)")
            for name in sorted(self.hal.signals):
                if not name.startswith(pattern):
                    continue
                s = self.hal.signals[name]
                self.out(f"{s.type:<6}{fmt(s.type, s.value):>13}  {name}")
                if s.writer is not None:
                    self.out(f"                         <== {s.writer.name}")
                for p in s.bidirs:
                    self.out(f"                         <=> {p.name}")
                for p in s.readers:
                    self.out(f"                         ==> {p.name}")
            self.out("")
        if what in ("funct", "function", "all"):
            self.out("Exported Functions:")
            self.out("Owner   CodeAddr  Arg       FP   Users  Name")
            for name in sorted(self.hal.functions):
                if not name.startswith(pattern):
                    continue
                f = self.hal.functions[name]
                users = sum(f in t.functions for t in self.hal.threads.values())
                # no code addresses here: the function's and its owner's ids stand in
                self.out(f" {int(_owner(self.hal, f.owner)):05d}  {id(f.run) & 0xFFFFFFFFFFFF:012x}  "
                         f"{id(f.owner) & 0xFFFFFFFFFFFF:012x}  YES  {users:>5}   {name}")
            self.out("")
        if what in ("thread", "all"):
            self.out("Realtime Threads:")
            self.out("     Period  FP     Name")
            for t in sorted(self.hal.threads.values(), key=lambda t: t.period):
                self.out(f"{t.period:>11}  YES    {t.name}")
                for k, f in enumerate(t.functions, start=1):
                    self.out(f"                 {k} {f.name}")
            self.out("")


def _owner(hal: Hal, comp) -> int:
    return list(hal.components).index(comp.name) + 1 if comp is not None else 0


MAX_SOURCE_DEPTH = 20  # files sourced one in another
_SLEEP_UNITS = {"": 1.0, "s": 1.0, "m": 60.0, "h": 3600.0, "d": 86400.0}


def sleep_seconds(words: List[str], limit: Optional[float] = None) -> float:
    """The seconds of ``sleep WORD...`` as coreutils' sleep reads them (each a number
    >= 0 with an optional suffix s, m, h or d; their sum); HalError for what it
    refuses (no word, a negative or NaN interval) and for an interval that never ends
    (inf)."""
    if not words:
        raise HalError("sleep: missing operand (loadusr -w sleep SECONDS)")
    total = 0.0
    for w in words:
        number, unit = (w[:-1], w[-1]) if w[-1:] in "smhd" and w[-1:] else (w, "")
        try:
            value = c_float(number) * _SLEEP_UNITS[unit]
        except ValueError:
            value = math.nan
        if math.isnan(value) or value < 0 or w.startswith("-"):
            raise HalError(f"sleep: invalid time interval '{w}' (a number of seconds >= 0, "
                           "optionally with a suffix s, m, h or d)")
        total += value
    if math.isinf(total):
        where = f" (it stops at {limit:g} s, Hal.max_time)" if limit is not None else ""
        raise HalError(f"sleep {' '.join(words)}: simulated time would never end{where}")
    return total


def _count(module: str, text: str) -> int:
    """count=N: a whole number >= 1 (LinuxCNC makes one instance for 0 and none for a
    negative count, without a word: both refused here)."""
    try:
        n = c_integer(text)
    except ValueError:
        raise HalError(f"{module}: `{text}' invalid for parameter `count={text}'") from None
    if n < 1:
        raise HalError(f"{module}: count={n}: at least 1 instance")
    return n


def _names(module: str, text: str) -> List[str]:
    """names=a,b: each a component name, no name twice, none empty."""
    names = text.split(",")
    for name in names:
        if not name:
            raise HalError(f"{module}: names={text}: an empty name")
        check_name("component", name)
    seen: set = set()
    for name in names:
        if name in seen:
            raise HalError(f"{module}: names=...: '{name}' is named twice")
        seen.add(name)
    return names


def _options(words: List[str]) -> dict:
    out: Dict[str, str] = {}
    for w in words:
        key, eq, value = w.partition("=")
        if not eq or not key:
            raise HalError(f"module argument '{w}' is not NAME=VALUE")
        if key in out:
            raise HalError(f"module argument '{key}' is given twice")
        out[key] = value.strip('"')
    return out
