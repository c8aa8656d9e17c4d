"""The motion calls' text printed in C (csrc/gcode/dk_canon_text.c, in batches) against
the same calls printed in Python, one % at a time (each argument ``"%.4f" % x``, the
rotation ``"%d"``): the same lines, to the character, for any value; and the lines
around an interpreter's error all printed before it."""
import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deltakins.gcode import GCodeError, rs274_lines
from deltakins.gcode.__init__ import _BATCH, _python_line
from deltakins.gcode.canon import _FORMAT, Canon


def python_lines(cmds):
    out, number = [], 0
    for cmd in cmds:
        number += 1
        out.append(_python_line(number, cmd, _FORMAT[cmd.name]))
    return out


# the values whose text is decided at a tie or near one: (k + 1/2) / 10^4 and its
# neighbours, the large, the tiny, the signed zeros, the non-finite
def near_ties():
    out = []
    for k in (0, 1, 2, 12344, 99999, 123456789, 10 ** 10, 10 ** 11 - 1):
        tie = (k + 0.5) / 1e4
        out += [tie, math.nextafter(tie, 0), math.nextafter(tie, math.inf), -tie]
    return out + [0.0, -0.0, 1e-300, -1e-300, -0.00004999, -0.00005, 0.00005, 1e15 / 1e4,
                  1e11, 1e12, 1.7976931348623157e308, -1.7976931348623157e308, 5e-324,
                  math.inf, -math.inf, math.nan, -math.nan, 2.0 ** 53, 0.1, 0.2, 0.3,
                  1.00005, 2.00005, 1.23455, 1.23465]


VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                   st.floats(-1e6, 1e6), st.sampled_from(near_ties()),
                   st.integers(-10 ** 6, 10 ** 6).map(lambda k: (k + 0.5) / 1e4))


@st.composite
def motion_calls(draw):
    name = draw(st.sampled_from(["STRAIGHT_TRAVERSE", "STRAIGHT_FEED", "ARC_FEED"]))
    count = draw(st.sampled_from([6, 9] if name != "ARC_FEED" else [10, 13]))
    args = draw(st.lists(VALUES, min_size=count, max_size=count))
    if name == "ARC_FEED":
        args[4] = draw(st.integers(-10 ** 6, 10 ** 6).filter(bool))
    n = draw(st.one_of(st.none(), st.integers(0, 10 ** 9)))
    return Canon(name, tuple(args), "p.ngc", 1, n)


@settings(max_examples=300, deadline=None)
@given(st.lists(motion_calls(), min_size=1, max_size=40))
def test_c_text_is_pythons(cmds):
    assert list(rs274_lines(cmds)) == python_lines(cmds)


def test_every_near_tie_value_prints_as_python_prints_it():
    values = near_ties()
    values += [(k + 0.5) / 1e4 for k in range(-20000, 20000)]
    values += [k / 1e4 for k in range(-20000, 20000)]
    cmds = [Canon("STRAIGHT_FEED", tuple(values[i:i + 6] + [0.0] * (6 - len(values[i:i + 6]))))
            for i in range(0, len(values), 6)]
    assert list(rs274_lines(cmds)) == python_lines(cmds)


def test_values_c_cannot_take_are_printed_in_python():
    arc = Canon("ARC_FEED", (1.0, 2.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0))  # rotation float
    small_int = Canon("STRAIGHT_FEED", (3, -0.0, 7, 0.0, 0.0, 0.0))
    cmds = [Canon("STRAIGHT_FEED", (1.0,) * 6), arc, small_int, Canon("STRAIGHT_FEED", (2.0,) * 6)]
    assert list(rs274_lines(cmds)) == python_lines(cmds)
    big = Canon("STRAIGHT_FEED", (10 ** 400, 0.0, 0.0, 0.0, 0.0, 0.0))  # beyond a double
    with pytest.raises(OverflowError):  # as Python's own "%.4f" refuses it
        list(rs274_lines([big]))


def test_lines_before_an_error_are_all_printed_first():
    def commands():
        for k in range(2 * _BATCH + 7):
            yield Canon("STRAIGHT_FEED", (float(k),) + (0.0,) * 5, "p.ngc", k + 1)
        raise GCodeError("p.ngc", 9, "boom")

    got = []
    with pytest.raises(GCodeError):
        for line in rs274_lines(commands()):
            got.append(line)
    assert len(got) == 2 * _BATCH + 7 and got[-1].startswith(f"{2 * _BATCH + 7:5d} N..... ")
    assert got[-1].endswith(f"STRAIGHT_FEED({2 * _BATCH + 6}.0000, 0.0000, 0.0000, 0.0000, "
                            "0.0000, 0.0000)")


def test_other_calls_keep_their_place_and_numbering():
    cmds = [Canon("STRAIGHT_FEED", (1.0,) * 6), Canon("DWELL", (0.5,)),
            Canon("PRINT", ("hello",)), Canon("WAIT", (1, 0, 1, 2.0)),
            Canon("ARC_FEED", (1.0, 2.0, 0.0, 0.0, -3, 0.0, 0.0, 0.0, 0.0), n=17),
            Canon("STRAIGHT_TRAVERSE", (3.0,) * 9, n=0)]
    assert list(rs274_lines(cmds)) == [
        "    1 N..... STRAIGHT_FEED(1.0000, 1.0000, 1.0000, 1.0000, 1.0000, 1.0000)",
        "    2 N..... DWELL(0.5000)", "hello",
        "    3 N17    ARC_FEED(1.0000, 2.0000, 0.0000, 0.0000, -3, 0.0000, 0.0000, 0.0000, "
        "0.0000)",
        "    4 N0     STRAIGHT_TRAVERSE(3.0000, 3.0000, 3.0000, 3.0000, 3.0000, 3.0000, "
        "3.0000, 3.0000, 3.0000)"]
