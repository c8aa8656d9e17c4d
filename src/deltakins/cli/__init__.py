"""The ``deltakins`` command.

Exit status: 0 success, 1 checked and refused (e.g. a point outside the workspace),
2 bad input (usage, a config or program error).  Later subcommands plug into
:func:`build_parser` (in .parser; each subcommand's function in its module: kins, gcode,
run, latency, calibrate, workspace, linuxcnc).
"""
from __future__ import annotations

import gc
import os
import stat
import sys
from typing import List, Optional

from .argv import COMMANDS, direct

# what callers take from deltakins.cli: the command, its parser (and _Parser: tests/cli/test_cli.py),
# its exit statuses
__all__ = ["main", "build_parser", "COMMANDS", "_Parser", "Interrupted", "OUTPUT_OPTIONS",
           "EXIT_OK", "EXIT_REFUSED", "EXIT_BAD_INPUT"]

EXIT_OK, EXIT_REFUSED, EXIT_BAD_INPUT = 0, 1, 2


def __getattr__(name: str):
    """build_parser and _Parser, from .parser when first asked for: a command line that
    .argv reads (deltakins run FILE.ngc ...) imports no argparse."""
    if name in ("build_parser", "_Parser"):
        from . import parser
        return getattr(parser, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _parse(argv: List[str]):
    """The command line's namespace: read directly where it is one of the everyday
    forms (.argv), else by argparse (.parser), which words every error."""
    found = direct(argv)
    if found is not None:
        return found
    from .parser import _parse as parse
    return parse(argv)


class Interrupted(BaseException):
    """SIGTERM, raised in the main thread as SIGINT raises KeyboardInterrupt."""

    status = 143


def _on_sigterm(signum, frame):
    raise Interrupted()


#: the options whose value is a file the command writes
OUTPUT_OPTIONS = ("trace", "vcd", "rrd", "json", "png", "output", "truth")


def _outputs(args) -> dict:
    """Each output the command names, and the file there now (None: none): what it was
    before the command ran, for what an interrupt says of it."""
    found = {}
    for name in OUTPUT_OPTIONS:
        path = getattr(args, name, None)
        if isinstance(path, str) and path:
            try:
                st = os.stat(path)
            except OSError:
                found[path] = None
                continue
            # (a device or a FIFO is written in place as the command goes: the same one)
            found[path] = ((st.st_dev, st.st_ino, st.st_mtime_ns, st.st_size)
                           if stat.S_ISREG(st.st_mode) else (st.st_dev, st.st_ino))
    return found


def _kept(args, before: dict) -> str:
    """What an interrupted command left: each output as it was before (outputs are
    renamed into place only when complete), or, where the interrupt came once the
    command had put it in place, written whole."""
    parts = []
    for path, now in _outputs(args).items():
        if now != before.get(path):
            parts.append(f"{path} written (complete: the command had finished it)")
        else:
            parts.append(f"{path} {'kept as it was' if now is not None else 'not written'}")
    return "; ".join(parts) if parts else "nothing was written"


def _one_blas_thread() -> None:
    """numpy's BLAS on one thread, unless the environment says otherwise or numpy is
    in already (a script calling main): deltakins' matrices are small (3x3 Jacobians,
    calibration's few hundred rows), far below where a second BLAS thread pays, and
    OpenBLAS's idle threads spin after each call, taking the core a run's HAL and
    viewer threads share (measured: 7 % of a run's wall time on 2 cores)."""
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv: Optional[List[str]] = None) -> int:
    command = argv is None  # the process itself (a script calling main gives argv)
    if command:
        gc.disable()  # while it starts: see _started
    try:
        return _main(argv, command)
    finally:
        if command:  # it ends when main returns
            _no_collection_at_exit()


def _started(func):
    """The command's function, its module imported (a run's: numpy, the pipeline, the
    HAL: most of what start-up makes), then the collector on again with what start-up
    made left out of its passes (gc.freeze).  Measured on pick_and_place: the
    collections in a run were 7-8 ms of 170, in 49 passes over start-up's objects
    mostly; with them frozen, under 1 ms."""
    load = getattr(func, "load", None)
    if load is not None:
        func = load()
    gc.freeze()
    gc.enable()
    return func


def _no_collection_at_exit() -> None:
    """Leave every live object out of the collection Python makes as it exits: the
    process ends when main returns and its memory goes with it, and that last pass
    over numpy's and deltakins' objects is 12-25 ms of a 200 ms run (measured; a
    program's own outputs are closed by then, before main returns).  Only for the
    command itself (argv None): a script calling main keeps its collector whole."""
    gc.freeze()


def _main(argv: Optional[List[str]], command: bool = False) -> int:
    # Leading negative numbers ("deltakins ik 0 0 -900") are values, not options.
    args = _parse(sys.argv[1:] if argv is None else list(argv))
    before = _outputs(args)
    _one_blas_thread()
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return (_started(args.func) if command else args.func)(args)
    except _loaded("config", "ConfigError") as exc:  # FILE:LINE: message, as a program's errors
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except _loaded("kinematics", "WorkspaceError", "SingularPoseError") as exc:
        print(f"deltakins {args.command}: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except OSError as exc:  # an output file that cannot be written (a missing folder, say)
        if isinstance(exc, BrokenPipeError):  # the reader went away (deltakins canon | head)
            return _broken_pipe()
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"deltakins {args.command}: {where}cannot write: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"\ndeltakins {args.command}: interrupted (SIGINT): {_kept(args, before)}", file=sys.stderr)
        return 130
    except Interrupted:
        print(f"deltakins {args.command}: terminated (SIGTERM): {_kept(args, before)}", file=sys.stderr)
        return Interrupted.status


def _loaded(module: str, *names: str) -> tuple:
    """The exception classes ``names`` of ``deltakins.<module>`` if it was imported, else
    none: an exception of a module never imported cannot have been raised (and a command
    that does not need the module, ``deltakins canon``, does not import it, nor numpy)."""
    found = sys.modules.get(f"{__package__.rpartition('.')[0]}.{module}")
    return tuple(getattr(found, n) for n in names) if found is not None else ()


def _broken_pipe() -> int:
    try:  # nothing more can reach the reader: quiet the interpreter's own flush at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass
    return 141
