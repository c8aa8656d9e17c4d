"""G-code properties (hypothesis): no input makes the interpreter raise anything but
GCodeError; numbers and expressions read back to what they mean."""
import math
import operator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deltakins.gcode import GCodeError, interpret
from deltakins.gcode.reader import LineReader

CORPUS = sorted((Path(__file__).parent / "good").glob("*.ngc"))
SETTINGS = settings(max_examples=300, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])


def run(tmp_path, data: bytes):
    path = tmp_path / "p.ngc"
    path.write_bytes(data)
    try:
        for _ in interpret(path, max_lines=20_000):
            pass
    except GCodeError as exc:
        assert exc.file == str(path) and exc.line >= 0 and exc.message
        assert str(exc).startswith(f"{path}:")


@SETTINGS
@given(st.binary(max_size=400))
def test_random_bytes_give_commands_or_a_gcode_error(tmp_path, data):
    run(tmp_path, data)


gcode_chars = st.sampled_from(list("GMXYZABCIJKRPQFSLEN#<>[]()=+-*/.;%o 0123456789\n")
                              + ["sin", "atan", "mod", "eq", " sub", " call", " if", " endif",
                                 " while", " endwhile", " do", " repeat", " endrepeat",
                                 " return", " endsub", " break", " continue", "#<_x>"])


@SETTINGS
@given(st.sampled_from(CORPUS), st.lists(st.tuples(st.integers(0, 10_000), gcode_chars,
                                                   st.sampled_from(["insert", "replace", "delete"])),
                                         min_size=1, max_size=6))
def test_mutated_programs_give_commands_or_a_gcode_error(tmp_path, program, edits):
    text = program.read_text()
    for position, piece, how in edits:
        k = position % (len(text) + 1)
        if how == "insert":
            text = text[:k] + piece + text[k:]
        elif how == "replace":
            text = text[:k] + piece + text[k + len(piece):]
        else:
            text = text[:k] + text[k + len(piece):]
    run(tmp_path, text.encode())


def reader():
    return LineReader(lambda key: 0.0, lambda name: False)


def value_of(text: str) -> float:
    block = reader().read(f"G1 X{text}")
    return block.words["x"]


@SETTINGS
@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False), st.integers(0, 8))
def test_numbers_read_back(x, decimals):
    text = f"{x:.{decimals}f}"
    assert value_of(text) == float(text)
    assert value_of(text.replace(".", " . ", 1).replace("-", "- ")) == float(text)


OPS = {"+": operator.add, "-": operator.sub, "*": operator.mul}


@st.composite
def expressions(draw, depth=3):
    """(text, value): a random expression and its value computed independently."""
    if depth == 0 or draw(st.booleans()):
        v = draw(st.integers(-50, 50))
        return str(v), float(v)
    kind = draw(st.sampled_from(["op", "op", "func", "cmp"]))
    a_text, a = draw(expressions(depth=depth - 1))
    if kind == "func":
        name, fn = draw(st.sampled_from([("abs", abs), ("fix", math.floor), ("fup", math.ceil),
                                         ("round", lambda v: math.copysign(math.floor(abs(v) + 0.5), v))]))
        return f"{name}[{a_text}]", float(fn(a))
    b_text, b = draw(expressions(depth=depth - 1))
    if kind == "cmp":
        name, fn = draw(st.sampled_from([("gt", operator.gt), ("lt", operator.lt),
                                         ("ge", operator.ge), ("le", operator.le)]))
        return f"[{a_text} {name} {b_text}]", 1.0 if fn(a, b) else 0.0
    op = draw(st.sampled_from(sorted(OPS)))
    return f"[{a_text} {op} {b_text}]", float(OPS[op](a, b))


@SETTINGS
@given(expressions())
def test_expressions_evaluate_as_written(expr):
    text, expected = expr
    assert value_of(text if text.startswith("[") else f"[{text}]") == pytest.approx(expected)


@SETTINGS
@given(st.integers(-20, 20), st.integers(-20, 20), st.integers(-20, 20))
def test_precedence_matches_linuxcnc(a, b, c):
    # ** binds tighter than * and /, which bind tighter than + and -
    assert value_of(f"[{a} + {b} * {c}]") == a + b * c
    assert value_of(f"[{a} - {b} - {c}]") == a - b - c
    if b != 0:
        assert value_of(f"[{a} * {c} / {b}]") == pytest.approx(a * c / b)
    assert value_of(f"[{a} + 2 ** 2 * {c}]") == a + 4 * c
