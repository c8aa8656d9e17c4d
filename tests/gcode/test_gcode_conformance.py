"""Conformance of ``deltakins canon`` with LinuxCNC's standalone interpreter ``rs274 -g``.

Good programs (tests/gcode/good/*.ngc and the examples gcode/*.ngc) must give the same
sequence of COMPARED canonical calls, arguments compared as printed, and the same lines
printed by ``(PRINT,...)`` among them.  Bad programs
(tests/gcode/bad/*.ngc) must fail with exit status 2 and ``FILE:LINE: message`` on stderr,
LINE being where rs274 reports the error and MESSAGE rs274's message, word for word.  Both interpreters run in :func:`program_cwd`
(``subs/`` beside the good programs holds their subroutine files) on the absolute path.
rs274 without an INI looks for subroutine files in its current folder; deltakins never
does (the program's folder and its search path only), so it is given that folder as its
search path (``--path``), as SUBROUTINE_PATH would give it.
"""
import subprocess
import sys
from pathlib import Path

import pytest
from support.rs274 import parse_output, program_cwd, run_rs274

pytestmark = pytest.mark.linuxcnc("rs274")

ROOT = Path(__file__).resolve().parents[2]
GOOD = sorted((ROOT / "tests/gcode/good").glob("*.ngc")) + sorted((ROOT / "gcode").glob("*.ngc"))
BAD = sorted((ROOT / "tests/gcode/bad").glob("*.ngc"))
CANON = [sys.executable, "-m", "deltakins", "canon"]
CONTEXT = 3

#: The calls compared.  Not compared: ON_RESET (rs274's driver, not the program) and
#: SET_FEED_REFERENCE (emitted once at start-up); COMMENT calls are compared except the
#: interpreter's own notes ("interpreter: feed mode set to inverse time", ...).  PRINT: a
#: line ``(PRINT,...)`` printed (not a call: see support.rs274.parse_output).
COMPARED = {
    "STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED", "DWELL", "SET_FEED_RATE", "SET_FEED_MODE",
    "SELECT_PLANE", "USE_LENGTH_UNITS", "SET_G5X_OFFSET", "SET_G92_OFFSET", "SET_XY_ROTATION",
    "SET_MOTION_CONTROL_MODE", "SET_NAIVECAM_TOLERANCE", "SET_AUX_OUTPUT_BIT",
    "CLEAR_AUX_OUTPUT_BIT", "SET_MOTION_OUTPUT_BIT", "CLEAR_MOTION_OUTPUT_BIT",
    "PROGRAM_STOP", "OPTIONAL_PROGRAM_STOP", "PROGRAM_END", "PALLET_SHUTTLE",
    "SET_SPINDLE_SPEED", "START_SPINDLE_CLOCKWISE", "START_SPINDLE_COUNTERCLOCKWISE",
    "STOP_SPINDLE_TURNING", "SET_SPINDLE_MODE", "WAIT", "MESSAGE", "COMMENT",
    "SET_MOTION_OUTPUT_VALUE", "SET_AUX_OUTPUT_VALUE", "MIST_ON", "MIST_OFF", "FLOOD_ON",
    "FLOOD_OFF", "FINISH", "PRINT",
}


def ident(path):
    return str(path.relative_to(ROOT).with_suffix(""))


def compared(calls):
    return [(name, args) for name, args in calls if name in COMPARED
            and not (name == "COMMENT" and args and args[0].startswith('"interpreter: '))]


def show(call):
    return f"{call[0]}({', '.join(call[1])})"


def difference(expected, actual):
    """None if the call lists are equal, else a message around the first difference."""
    if expected == actual:
        return None
    i = next((k for k, (e, a) in enumerate(zip(expected, actual)) if e != a),
             min(len(expected), len(actual)))
    lo = max(0, i - CONTEXT)

    def around(calls):
        return "\n".join(f"  {'>' if k == i else ' '} {k:4d} {show(calls[k])}"
                         for k in range(lo, min(len(calls), i + CONTEXT + 1))) or "  (none)"

    return (f"first difference at compared call {i} "
            f"(rs274: {len(expected)} calls, deltakins: {len(actual)})\n"
            f"rs274:\n{around(expected)}\ndeltakins:\n{around(actual)}")


def run_canon(path):
    where = program_cwd(path)
    return subprocess.run(CANON + [str(path), "--path", str(where)], check=False, cwd=where,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=120)


def test_corpus_is_checked_by_rs274():
    assert len(GOOD) >= 45 and len(BAD) >= 25
    wrong = [f"{ident(p)}: rejected: {r.error}" for p in GOOD for r in [run_rs274(p)] if r.error]
    for p in BAD:
        r = run_rs274(p)
        if r.error is None:
            wrong.append(f"{ident(p)}: accepted")
        elif r.error_line is None or r.error_line < 2:
            wrong.append(f"{ident(p)}: error line {r.error_line} ({r.error!r})")
    assert not wrong, "\n".join(wrong)


def test_readme_states_the_corpus_as_it_is():
    """README's conformance paragraph counts the programs this test compares."""
    import re

    text = " ".join((ROOT / "README.md").read_text().split())
    good = re.search(r"(\d+) programs \((\d+) covering the language above and the (\w+) "
                     r"example programs", text)
    bad = re.search(r"(\d+) bad programs fail at the same line with the same message", text)
    assert good and bad, "README's conformance paragraph is not where this test looks"
    examples = len(GOOD) - len(sorted((ROOT / "tests/gcode/good").glob("*.ngc")))
    assert int(good.group(1)) == len(GOOD) and int(good.group(2)) == len(GOOD) - examples
    assert good.group(3) == {8: "eight"}.get(examples, str(examples))
    assert int(bad.group(1)) == len(BAD)


@pytest.mark.parametrize("path", GOOD, ids=ident)
def test_good_program(path):
    ref = run_rs274(path)
    assert ref.error is None, f"rs274 rejects {path}: {ref.error}"
    ours = run_canon(path)
    assert ours.returncode == 0, f"deltakins canon exit {ours.returncode}:\n{ours.stderr[-3000:]}"
    message = difference(compared(ref.events), compared(parse_output(ours.stdout)))
    if message:
        pytest.fail(message)


@pytest.mark.parametrize("path", BAD, ids=ident)
def test_bad_program(path):
    ref = run_rs274(path)
    assert ref.error is not None and ref.error_line is not None, "rs274 should reject it"
    ours = run_canon(path)
    assert "Traceback (most recent call last)" not in ours.stdout + ours.stderr, ours.stderr
    assert ours.returncode == 2, (f"exit {ours.returncode}, expected 2 "
                                  f"(rs274: line {ref.error_line}: {ref.error})\n{ours.stderr}")
    expected = f"{path}:{ref.error_line}: {ref.error}"
    got = ours.stderr.splitlines()[0] if ours.stderr.strip() else ""
    # rs274's message to the letter: parse_error strips its line of the blanks around it
    assert got.strip() == expected, f"expected {expected!r}\ngot      {ours.stderr[:500]!r}"
    assert ours.stderr == got + "\n", f"one line on stderr:\n{ours.stderr[:1000]}"
