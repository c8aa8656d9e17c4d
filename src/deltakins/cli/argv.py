"""The command line of the everyday commands read without argparse: ``deltakins run
FILE.ngc`` and ``deltakins check FILE.ngc``, with their options written out in full.

argparse, its gettext lookups and the locale module they import, and the two parsers
built for one subcommand take 4-8 ms of every start-up, as long as a whole short run's
planning.  :func:`direct` reads the forms a user types (``--config INI``,
``--config=INI``, the flags, the program anywhere among them) into the namespace
argparse would give; anything else (``-h``, an abbreviation, an unknown or repeated
positional, a value that argparse would refuse or read otherwise) it leaves to the
full parser (:mod:`.parser`), which parses it and words its errors as always.
``tests/cli/test_cli.py`` checks that the two give the same namespace, and that these
options are the ones build_parser declares.
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import Callable, List, Optional

#: the subcommands, as build_parser adds them (tests/cli/test_cli.py checks the two agree)
COMMANDS = ("ik", "fk", "canon", "check", "preview", "hal", "run", "latency-test", "calibrate",
            "simulate-measurements", "workspace", "design", "linuxcnc")


def _command(module: str, name: str, needs: tuple = ()) -> Callable[[object], int]:
    """The subcommand function ``name`` of this package's ``module``, imported when it is
    called (a parser's func): parsing a command line imports no command's module.
    ``needs``: the package's modules the function imports as it runs (``deltakins.X``),
    imported with it by ``load`` (what the command's start-up is: cli._started)."""
    def load() -> Callable[[object], int]:
        from importlib import import_module

        for need in needs:
            import_module(f"{__package__.rpartition('.')[0]}.{need}")
        return getattr(import_module(f".{module}", __package__), name)

    def command(args) -> int:
        return load()(args)
    command.__name__ = command.__qualname__ = name
    command.load = load  # (main imports the module first: its start-up, see cli._started)
    return command


#: the functions of the subcommands read here (build_parser sets the same ones)
RUN = _command("run", "cmd_run")
CHECK = _command("gcode", "cmd_check", needs=("pipeline", "run"))


def _count(text: str) -> Optional[int]:
    """--max-lines' value as argparse's type takes it (int(text, 10), at least 1), else
    None: the full parser then words the refusal."""
    try:
        value = int(text, 10)
    except ValueError:
        return None
    return value if value >= 1 else None


#: per subcommand: its function, its positional, its options with a value (and how the
#: value is read), its flags; every option's default is None, every flag's False
SPECS = {
    "run": (RUN, "program", {"--config": str, "--trace": str, "--vcd": str, "--rrd": str,
                             "--max-lines": _count}, ("--viewer", "--realtime")),
    "check": (CHECK, "program", {"--config": str, "--max-lines": _count}, ()),
}


def _dest(option: str) -> str:
    return option[2:].replace("-", "_")


def direct(argv: List[str]) -> Optional[SimpleNamespace]:
    """argv's namespace, as the full parser would give it, where argv is one of the
    forms read here; else None."""
    if not argv or argv[0] not in SPECS:
        return None
    func, positional, valued, flags = SPECS[argv[0]]
    found = {"command": argv[0], **{_dest(o): None for o in valued},
             **{_dest(f): False for f in flags}}
    given = None
    words = iter(argv[1:])
    for word in words:
        if not word.startswith("-"):
            if given is not None:
                return None  # (a second positional: the full parser's error)
            given = word
            continue
        option, equals, value = word.partition("=")
        if option in flags and not equals:
            found[_dest(option)] = True
            continue
        if option not in valued:
            return None  # -h, --help, an abbreviation, an unknown option, "--", "-x"...
        if not equals:
            value = next(words, None)
            if value is None or value.startswith("-"):
                return None  # (argparse: "expected one argument", or a negative number)
        read = valued[option](value)
        if read is None:
            return None
        found[_dest(option)] = read
    if given is None:
        return None
    found[positional] = given
    found["func"] = func
    return SimpleNamespace(**found)
