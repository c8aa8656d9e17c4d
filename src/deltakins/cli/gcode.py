"""``deltakins canon``, ``check`` and ``preview``: a G-code program interpreted, verified,
drawn."""
from __future__ import annotations

import re
import sys
from typing import List

from . import EXIT_BAD_INPUT, EXIT_OK, EXIT_REFUSED
from .common import _default_config


def _canon_options(args) -> dict:
    """The interpreter's options of ``deltakins canon``: rs274's, or with --config the
    machine's (the flags over them)."""
    from ..gcode.interp_words import RS274_LENGTH_UNITS

    # rs274's machine: inches, by its own (rounded) factor, unless the units are given
    options = {"search_path": list(args.path), "block_delete": args.block_delete,
               "machine_units": args.machine_units or "in", "max_lines": args.max_lines,
               "length_units": None if args.machine_units else RS274_LENGTH_UNITS}
    if args.config is not None:
        from ..config import Ini
        from ..gcode import options_from_ini

        machine = options_from_ini(Ini.read(args.config))
        options.update(search_path=[*args.path, *machine["search_path"]],
                       machine_units=args.machine_units or "mm", axes=machine["axes"],
                       length_units=None,
                       max_lines=args.max_lines if args.max_lines is not None
                       else machine["max_lines"])
    return options


def cmd_canon(args) -> int:
    from ..gcode import GCodeError, interpret, rs274_lines

    out = sys.stdout
    chunk: List[str] = []
    # a comment's or message's control characters (ESC, NUL...) are not sent to the
    # terminal raw, as rs274 sends them: shown as \xNN (a tab stays a tab)
    controls = {c: f"\\x{c:02x}" for c in (*range(0x20), 0x7F, *range(0x80, 0xA0)) if c != 0x09}
    # (found by one regex scan: translate() looks up every character of every line)
    has_control = re.compile("[\x00-\x08\x0a-\x1f\x7f-\x9f]").search
    try:
        # rs274's standalone interpreter keeps its parameters in inches: so do we here,
        # so that the two outputs can be compared line for line; with a machine's
        # config, as that machine's interpreter (its axes, SUBROUTINE_PATH, limits, mm)
        options = _canon_options(args)
        for text in rs274_lines(interpret(args.program, **options)):
            chunk.append(text.translate(controls) if has_control(text) else text)
            if len(chunk) >= 4096:
                out.write("\n".join(chunk) + "\n")
                chunk.clear()
    except GCodeError as exc:
        if chunk:
            out.write("\n".join(chunk) + "\n")
        out.flush()
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    if chunk:
        out.write("\n".join(chunk) + "\n")
    return EXIT_OK


def cmd_check(args) -> int:
    from ..gcode import GCodeError
    from ..hal import HalError, HalFileError
    from ..pipeline import Machine, verify
    from ..run import preflight

    config = args.config or str(_default_config())
    try:
        machine = Machine.from_config(config, max_lines=args.max_lines)
        for note in machine.notes:
            print(note, file=sys.stderr)
        violations = verify(machine, args.program).violations
        preflight(machine.ini)  # what run refuses of the machine itself, check refuses
    except (GCodeError, HalFileError, HalError) as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    for v in violations:
        print(v)
    if violations:
        print(f"{args.program}: {len(violations)} violation{'s' if len(violations) > 1 else ''}",
              file=sys.stderr)
        return EXIT_REFUSED
    print(f"{args.program}: ok")
    return EXIT_OK


def cmd_preview(args) -> int:
    from ..gcode import GCodeError

    try:
        from ..preview import preview
        result = preview(args.program, args.config or str(_default_config()), args.png,
                         max_lines=args.max_lines)
    except GCodeError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ImportError:
        print("deltakins preview needs matplotlib: pip install 'deltakins[viz]'", file=sys.stderr)
        return EXIT_BAD_INPUT
    n = len(result["violations"])
    motion = (f"{result['duration']:.3f} s of motion" if result["duration"] == result["duration"]
              else "cannot be planned")
    print(f"{args.png}: {motion}, {n} violation{'s' * (n != 1)} marked")
    return EXIT_OK
