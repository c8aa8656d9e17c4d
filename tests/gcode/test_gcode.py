"""The G-code interpreter's own API: commands carry their source, switches, guards,
the canon command's exit codes.  (Conformance with rs274: test_gcode_conformance.py.)"""
import subprocess
import sys

import pytest
from support import ROOT

from deltakins.gcode import Canon, GCodeError, interpret, rs274_lines


def write(tmp_path, text, name="p.ngc"):
    path = tmp_path / name
    path.write_text(text)
    return path


def motions(path, **kw):
    return [c for c in interpret(path, **kw) if c.name in ("STRAIGHT_FEED", "STRAIGHT_TRAVERSE", "ARC_FEED")]


def test_commands_carry_file_and_line(tmp_path):
    path = write(tmp_path, "G21\n(move)\nG0 X1 Y2 Z-900\nG1 X3 F100\nG2 X5 Y2 I1 J0\nM2\n")
    moves = motions(path)
    assert [(m.name, m.line) for m in moves] == [("STRAIGHT_TRAVERSE", 3), ("STRAIGHT_FEED", 4),
                                                 ("ARC_FEED", 5)]
    assert all(m.file == str(path) for m in moves)
    assert moves[2].args == (5.0, 2.0, 4.0, 2.0, -1, -900.0, 0.0, 0.0, 0.0)
    assert moves[0] == Canon("STRAIGHT_TRAVERSE", (1.0, 2.0, -900.0, 0.0, 0.0, 0.0))


def test_a_subroutine_in_its_own_file(tmp_path):
    write(tmp_path, "o<up> sub\nG0 Z[#1]\no<up> endsub\nM2\n", "up.ngc")
    path = write(tmp_path, "G21\no<up> call [-850]\nM2\n")
    (move,) = motions(path)
    assert move.args[2] == -850.0 and move.file.endswith("up.ngc") and move.line == 2
    write(tmp_path, "o<bad> sub\nG0 Q\no<bad> endsub\n", "bad.ngc")
    path = write(tmp_path, "G21\no<bad> call\nM2\n", "main.ngc")
    with pytest.raises(GCodeError) as info:
        list(interpret(path))
    assert info.value.file.endswith("bad.ngc") and info.value.line == 2


def test_block_delete_is_off_by_default_as_in_rs274(tmp_path):
    path = write(tmp_path, "G21\n/G0 X5\nG0 X1\nM2\n")
    assert [m.args[0] for m in motions(path)] == [5.0, 1.0]
    assert [m.args[0] for m in motions(path, block_delete=True)] == [1.0]


def test_endless_loop_guard(tmp_path):
    path = write(tmp_path, "G21\no1 while [1]\nG0 X1\no1 endwhile\nM2\n")
    with pytest.raises(GCodeError, match="endless loop"):
        list(interpret(path, max_lines=1000))


def test_streaming_does_not_read_ahead(tmp_path):
    """Commands come out line by line, before a later error is reached."""
    path = write(tmp_path, "G21\nG0 X1\nG0 X2\nG0 Q\nM2\n")
    commands = interpret(path)
    seen = []
    with pytest.raises(GCodeError) as info:
        for c in commands:
            seen.append(c)
    assert info.value.line == 4
    assert [c.args[0] for c in seen if c.name == "STRAIGHT_TRAVERSE"] == [1.0, 2.0]


def test_metric_machine_units_for_the_controller(tmp_path):
    """deltakins machines keep the offset parameters in mm (rs274's standalone: inch)."""
    path = write(tmp_path, "G21\nG10 L2 P1 X25.4\n(DEBUG, #5221)\nM2\n")
    messages = [c.args[0] for c in interpret(path) if c.name == "MESSAGE"]
    assert messages == [" 25.400000"]
    messages = [c.args[0] for c in interpret(path, machine_units="in") if c.name == "MESSAGE"]
    assert messages == [" 1.000000"]


def test_rs274_line_format(tmp_path):
    path = write(tmp_path, "G21\nN30 G1 X1 F100\nM2\n")
    lines = list(rs274_lines(interpret(path)))
    assert lines[0] == "    1 N..... USE_LENGTH_UNITS(CANON_UNITS_MM)"
    assert "    8 N30    SET_FEED_RATE(100.0000)" in lines
    assert lines[-1] == "   18 N..... ON_RESET()"


def canon(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "deltakins", "canon", *args],
                          capture_output=True, text=True, cwd=cwd)


def test_canon_command_exit_codes(tmp_path):
    good = canon("gcode/pick_and_place.ngc")
    assert good.returncode == 0 and "PROGRAM_END()" in good.stdout
    bad = write(tmp_path, "G21\nG1 X1 Y2 X3\nM2\n")
    proc = canon(str(bad))
    assert proc.returncode == 2 and proc.stderr == f"{bad}:2: Multiple x words on one line\n"
    missing = tmp_path / "missing.ngc"
    proc = canon(str(missing))
    assert proc.returncode == 2 and proc.stderr == f"{missing}: cannot read: No such file or directory\n"
    junk = tmp_path / "junk.ngc"
    junk.write_bytes(bytes(range(256)) * 3)
    proc = canon(str(junk))
    assert proc.returncode == 2 and proc.stderr.startswith(f"{junk}:") and "Traceback" not in proc.stderr


# -- the C fast path for plain motion lines agrees with the Python interpreter ------

def commands_of(path, fast):
    out = []
    try:
        for c in interpret(path, machine_units="in", max_lines=50_000) if fast else \
                _interp(path):
            out.append((c.name, c.args, c.file, c.line, c.n))
    except GCodeError as exc:
        out.append(("ERROR", str(exc)))
    return out


def _interp(path):
    from deltakins.gcode import Interpreter
    return Interpreter(path, machine_units="in", max_lines=50_000, fast=False).run()


CORPUS = sorted((ROOT / "tests" / "gcode").glob("*/*.ngc")) + sorted((ROOT / "gcode").glob("*.ngc"))


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: p.name)
def test_fast_path_equals_interpreter_on_the_corpus(path):
    assert commands_of(path, True) == commands_of(path, False)


def test_fast_path_is_used_on_plain_lines(tmp_path):
    from deltakins.gcode import Interpreter
    path = write(tmp_path, "G21\n" + "G1 X1 Y2 F100\nG0 X3\n" * 50 + "M2\n")
    it = Interpreter(path)
    calls = []
    original = it._fast_lines
    it._fast_lines = lambda frame: calls.append(original(frame)) or calls[-1]
    list(it.run())
    assert max(calls) == 100  # one call ran all the plain lines


# -- what LinuxCNC accepts and deltakins refuses by name (not in the bad corpus: rs274
# -- runs these lines), and the comments deltakins reads as LinuxCNC does

def error_at(path):
    with pytest.raises(GCodeError) as info:
        list(interpret(path))
    return info.value


@pytest.mark.parametrize("line, message", [
    ("G10 L1 P1 Z5 R2", "G10 L1 (tool table) is not supported"),
    ("G10 L10 P1 Z5", "G10 L10 (tool table) is not supported"),
    ("G10 L11 P3 Z5", "G10 L11 (tool table) is not supported"),
    ("M19 R90", "M19 (spindle orientation) is not supported"),
    ("M19", "M19 (spindle orientation) is not supported"),
    ("(LOG, x #1)", "(LOG,) (logging to a file) is not supported"),
    ("(logopen, /tmp/x.txt)", "(LOGOPEN,) (logging to a file) is not supported"),
    ("(LOGAPPEND,/tmp/x.txt)", "(LOGAPPEND,) (logging to a file) is not supported"),
    ("(LOGCLOSE)", "(LOGCLOSE) (logging to a file) is not supported"),
    ("(PY, import os)", "(PY,) (embedded Python) is not supported"),
    ("(pyrun, x = 1)", "(PYRUN,) (embedded Python) is not supported"),
    ("(PYRELOAD)", "(PYRELOAD) (embedded Python) is not supported"),
])
def test_features_a_delta_lacks_are_refused_by_name_at_their_line(tmp_path, line, message):
    path = write(tmp_path, f"G21 G90\nG0 X0 Y0 Z-900\n{line}\nG0 X1\nM2\n")
    error = error_at(path)
    assert (error.line, error.message) == (3, message)


def test_abort_comments(tmp_path):
    # the text as LinuxCNC expands it, blanks around it dropped; none: rs274's words
    for comment, message in [("(ABORT, at #<_x> %d#<_x>  )", "at 2.000000 2"),
                             ("(abort,)", "Unknown error, bad error code"),
                             ("(Abort,   \t )", "Unknown error, bad error code"),
                             ("(ABORT, cut short #<open)", "cut short")]:
        path = write(tmp_path, f"G21 G90\nG0 X2 Y0 Z-900\n{comment}\nG0 X1\nM2\n")
        error = error_at(path)
        assert (error.line, error.message) == (3, message), comment
        moves = []
        with pytest.raises(GCodeError):
            for c in interpret(path):
                moves += [c.args[0]] if c.name == "STRAIGHT_TRAVERSE" else []
        assert moves == [2.0]  # (stopped before the line after it)


def test_debug_and_print_text(tmp_path):
    # the text ends at a "#" or "#<" with no end (LinuxCNC stops expanding there)
    path = write(tmp_path, "#1=1.5\n(DEBUG, a #1 #)\n(PRINT, b %.3f#1 #<x)\n(DEBUG,#<_abs_z>)\n"
                           "G10 L2 P1 Z-5\n(DEBUG,%d#<_abs_z> #<_z>)\nM2\n")
    texts = [c.args[0] for c in interpret(path) if c.name in ("MESSAGE", "PRINT")]
    assert texts == [" a 1.500000 ", " b 1.500 ", "0.000000", "0 5"]
