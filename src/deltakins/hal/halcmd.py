"""halcmd files, read as LinuxCNC's halcmd reads them.

Lines: ``#`` comments, ``\\`` continuations, words split like a shell's (quotes keep
spaces), ``[SECTION]KEY`` from the INI and ``$VAR`` / ``${VAR}`` from the environment
substituted first.  Commands: loadrt, loadusr (Python user components, see
:mod:`.user`; ``-w sleep N`` advances simulated time by N seconds), unloadusr, net
(with ``=>`` / ``<=`` / ``<=>``), newsig, setp, sets, getp, gets, addf (with a
position), delf, start, stop, show, alias, source, unlinkp, echo, quit.
Errors are ``FILE:LINE: message``.
"""
from __future__ import annotations

import os
import re
import shlex
from typing import Callable, List, Optional

from . import components, user
from .core import TYPES, Hal, HalError, fmt

_DIRECTION = {"in": "IN", "out": "OUT", "io": "I/O"}  # as halcmd's show prints them
_INI_REF = re.compile(r"\[([^\]]+)\]([A-Za-z0-9_]+)")
_ENV_REF = re.compile(r"\$(?:\{([A-Za-z_][A-Za-z0-9_]*)\}|([A-Za-z_][A-Za-z0-9_]*))")


class HalFileError(ValueError):
    def __init__(self, file: str, line: int, message: str):
        self.file, self.line, self.message = file, line, message
        super().__init__(f"{file}:{line}: {message}")


class Halcmd:
    """Runs halcmd commands against a Hal; ``out`` receives what halcmd prints."""

    def __init__(self, hal: Optional[Hal] = None, ini=None, out: Callable[[str], None] = print,
                 modules: Optional[dict] = None):
        self.hal = hal or Hal()
        self.ini = ini
        self.out = out
        self.modules = modules or {}  # loadrt modules the runner provides (motmod)
        self.depth = 0
        self.path = "<halcmd>"  # the file being run: loadusr finds scripts beside it

    # -- files ---------------------------------------------------------------------

    def run_file(self, path: str) -> None:
        try:
            with open(path, encoding="utf-8") as fh:
                text = fh.read()
        except (OSError, UnicodeDecodeError) as exc:
            raise HalFileError(path, 0, f"cannot read: {getattr(exc, 'strerror', exc)}") from None
        self.run_text(text, path)

    def run_text(self, text: str, path: str = "<halcmd>") -> None:
        outer, self.path = self.path, path
        try:
            self._run_lines(text, path)
        finally:
            self.path = outer

    def _run_lines(self, text: str, path: str) -> None:
        pending, start = "", 0
        for number, raw in enumerate(text.splitlines(), start=1):
            if not pending:
                start = number
            if raw.rstrip().endswith("\\"):
                pending += raw.rstrip()[:-1] + " "
                continue
            line = pending + raw
            pending = ""
            try:
                self.command(line)
            except HalFileError:
                raise
            except (HalError, ValueError) as exc:
                raise HalFileError(path, start, str(exc)) from None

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
            words = shlex.split(text, comments=True)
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
            for k in range(1, 4):
                name, period = options.get(f"name{k}"), options.get(f"period{k}")
                if name is None and period is None:
                    continue
                if name is None or period is None:
                    raise HalError(f"threads: name{k} and period{k} go together")
                self.hal.newthread(name, int(period, 0))
            return
        if module in components.OPTION_MODULES:
            components.load(self.hal, module, options=options)
            return
        names = options.get("names")
        count = int(options.get("count", "1"), 0)
        components.load(self.hal, module, count=count,
                        names=names.split(",") if names else None, extra=self.modules)

    def cmd_loadusr(self, args: List[str]) -> None:
        words = [a for a in args if a not in ("-w", "-W", "-i")]
        if words[:1] == ["sleep"] and len(words) == 2:
            self.hal.advance(float(words[1]))
            return
        user.loadusr(self.hal, args, os.path.dirname(os.path.abspath(self.path)), out=self.out)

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
        self.hal.addf(args[0], args[1], int(args[2]) if len(args) == 3 else -1)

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
        self.hal.aliases[args[2]] = args[1]

    def cmd_source(self, args: List[str]) -> None:
        if len(args) != 1:
            raise HalError("source FILE")
        if self.depth > 20:
            raise HalError("source: too deeply nested")
        self.depth += 1
        try:
            self.run_file(args[0])
        finally:
            self.depth -= 1

    def cmd_echo(self, args: List[str]) -> None:
        self.out(" ".join(args))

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


def _options(words: List[str]) -> dict:
    out = {}
    for w in words:
        key, eq, value = w.partition("=")
        if not eq:
            raise HalError(f"module argument '{w}' is not NAME=VALUE")
        out[key] = value.strip('"')
    return out
