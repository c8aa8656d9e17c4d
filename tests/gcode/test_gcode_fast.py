"""Random programs of plain motion lines, valid and not: the C fast path and the
Python interpreter give the same commands, bit for bit, and the same errors."""
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deltakins.gcode import GCodeError, Interpreter

coordinate = st.one_of(st.integers(-400, 400).map(str),
                       st.floats(-400, 400, allow_nan=False).map(lambda v: f"{v:.3f}"),
                       st.sampled_from(["0", "-0", ".5", "5.", "+2", "1.2.3", "-", ""]))
letters = st.sampled_from(list("XYZABCIJKRF") + ["G0", "G1", "G2", "G3", "G80", "G17", "G18",
                                                  "G19", "G90", "G91", "G90.1", "G91.1", "N10"])


@st.composite
def plain_line(draw):
    words = draw(st.lists(st.tuples(letters, coordinate), min_size=0, max_size=6))
    spaced = draw(st.booleans())
    parts = []
    for letter, value in words:
        if letter.startswith(("G", "N")):
            parts.append(letter)
        else:
            parts.append(letter + value)
    return (" " if spaced else "").join(parts)


def run(path, fast):
    out = []
    try:
        for c in Interpreter(path, machine_units="mm", max_lines=10_000, fast=fast).run():
            out.append((c.name, c.args, c.line, c.n))
    except GCodeError as exc:
        out.append(("ERROR", str(exc)))
    return out


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(plain_line(), min_size=1, max_size=25), st.sampled_from(["G21", "G20"]))
def test_fast_path_equals_interpreter(tmp_path, lines, units):
    path = tmp_path / "p.ngc"
    path.write_text(f"{units} F200\n" + "\n".join(lines) + "\nM2\n")
    assert run(path, True) == run(path, False)


def test_an_absolute_centre_arc_wants_both_offsets_on_both_paths(tmp_path):
    """G90.1: an arc without one of its plane's offsets is LinuxCNC's error, not an
    offset of 0 (the fast path hands the line over, the interpreter refuses it)."""
    path = tmp_path / "p.ngc"
    for plane, arc, letter in (("G17", "G2 X1 I0.5", "J"), ("G17", "G2 X1 J0.5", "I"),
                               ("G18", "G2 X1 K0.5", "I"), ("G19", "G2 Y1 J0.5", "K")):
        path.write_text(f"G21 G90.1 {plane} F200\nG0 X0 Y0 Z0\n{arc}\nM2\n")
        for fast in (True, False):
            assert run(path, fast)[-1] == (
                "ERROR", f"{path}:3: {letter} word missing in absolute center arc"), (arc, fast)
