"""Compiled lines (deltakins.gcode.compiled) against the interpreter reading every line
from its text (``Interpreter(compiled=False)``): the same canonical calls (name,
arguments to the bit, file, line, N) and the same error at the same line, on generated
programs of parameters, expressions, loops and calls with deliberate errors, and on
hostile ones."""
import math
import time

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deltakins.gcode import GCodeError, Interpreter
from deltakins.gcode import compiled as compiled_lines

SETTINGS = settings(max_examples=250, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow,
                                           HealthCheck.function_scoped_fixture])


def run(path, compiled, **options):
    """(calls, error, lines executed, the interpreter)."""
    interp = Interpreter(path, machine_units="mm", compiled=compiled, **options)
    out, error = [], None
    try:
        for c in interp.run():
            out.append((c.name, tuple(_bits(a) for a in c.args), c.file, c.line, c.n))
    except GCodeError as exc:
        error = (str(exc), exc.file, exc.line)
    return out, error, interp.executed, interp


def _bits(value):
    # arguments compared to the bit (-0.0 is not 0.0)
    return ("f", value.hex()) if isinstance(value, float) else value


def same(path, **options):
    """Both ways give the same; the compiled interpreter's results."""
    plain = run(path, False, **options)
    fast = run(path, True, **options)
    assert fast[0] == plain[0]
    assert fast[1] == plain[1]
    assert fast[2] == plain[2]
    return fast


def compiled_count(interp) -> int:
    return sum(1 for cache in interp._compiled.values() if isinstance(cache, dict)
               for entry in cache.values() if isinstance(entry, compiled_lines._Line))


def compiled_texts(interp):
    """The lines compiled to code that computes (not blocks the interpreter reads on)."""
    return [source.line_at(offset)[0] for source, cache in interp._compiled.items()
            if isinstance(cache, dict)
            for offset, entry in cache.items() if isinstance(entry, compiled_lines._Line)
            and entry.kind != compiled_lines.BLOCK]


# -- generated programs ------------------------------------------------------------------

NAMES = ["#<a>", "#<b>", "#<_g>", "#1", "#2", "#31", "#<_value>", "#<n>"]
RARE = ["#<nope>", "#<_nope>", "#<_line>", "#<_x>", "#5420", "#[1 + 1]", "#[#<n> MOD 3 + 1]",
        "#5399", "EXISTS[#<a>]", "EXISTS[#<nope>]", "ATAN[1]/[2]", "ATAN[#<a>]/[0]"]
OPS = ["+", "-", "*", "+", "-", "*", "/", "**", "MOD", "EQ", "NE", "GT", "GE", "LT", "LE", "AND",
       "OR", "XOR"]
FUNCS = ["ABS", "COS", "FIX", "FUP", "ROUND", "SIN", "TAN", "ABS", "COS", "SIN", "ABS",
         "FIX", "ROUND", "ACOS", "ASIN", "EXP", "LN", "SQRT"]


@st.composite
def expression(draw, depth=2):
    """A bracketed expression (or a bare value where the grammar takes one); most are
    defined for the values the programs give their parameters, a few fail now and then
    (a division by zero, SQRT of a negative, an undefined parameter)."""
    if depth == 0 or draw(st.integers(0, 3)) == 0:
        kind = draw(st.integers(0, 19))
        if kind < 8:
            return draw(st.sampled_from(["1", "2", "-3", "0.5", "7.25", "360", "1000", ".1",
                                         "0", "-0"]))
        if kind < 18:
            return draw(st.sampled_from(NAMES))
        return draw(st.sampled_from(RARE))
    kind = draw(st.integers(0, 4))
    a = draw(expression(depth=depth - 1))
    if kind == 0:
        return f"{draw(st.sampled_from(FUNCS))}[{a}]"
    if kind == 1:
        return f"-{a}" if a.startswith(("[", "#")) else f"[-{a}]"
    b = draw(expression(depth=depth - 1))
    op = draw(st.sampled_from(OPS))
    if kind == 2:  # three operands: precedence
        c = draw(expression(depth=depth - 1))
        return f"[{a} {op} {b} {draw(st.sampled_from(OPS))} {c}]"
    return f"[{a} {op} {b}]"


#: lines that are errors where they run (each put under an if that runs it at one turn)
BAD_LINES = ["o900 endwhile", "o901 endif", "o902 break", "o903 endrepeat", "o<nosub> call",
             "o904 else", "o<sub1> return", "#5420 = 1", "G1 X[1/0]", "o905 while [1]",
             "o906 if", "o907 continue", "#<x> = #<undefined>", "#5220 = 2", "G1 X1 I1",
             "o<sub1> endsub", "#<y> = SQRT[-1]", "G1 X[10 ** 400]"]


@st.composite
def statement(draw, depth, labels):
    kind = draw(st.sampled_from([0, 0, 0, 1, 1, 2, 3, 4, 5, 6] + ([7, 8, 9, 10, 11, 12, 7, 10]
                                                                   if depth > 0 else [])))
    e = lambda: draw(expression())  # noqa: E731
    if kind <= 1:
        target = draw(st.sampled_from(["#<a>", "#<b>", "#<_g>", "#1", "#2", "#31",
                                       "#[#<n> MOD 2 + 1]", "#<c>", "#5161"]))
        more = f" {draw(st.sampled_from(NAMES[:6]))} = {e()}" if draw(st.booleans()) else ""
        return [f"{target} = {e()}{more}"]
    if kind == 2:
        return [f"G1 X{e()} Y{e()}" + (f" Z{e()}" if draw(st.booleans()) else "")]
    if kind == 3:
        return [draw(st.sampled_from(["G0", "G1", "G91 G1", "G90 G0", "N7 G1", "/G1", "G2", ""]))
                + f" X{e()}" + draw(st.sampled_from(["", "", " F100", " F[ABS[#<a>] + 1]",
                                                     " Y#<n>", " Z[#<n> * 2]"]))]
    if kind == 4:
        return [draw(st.sampled_from(["(comment)", "(DEBUG, a=#<a> line #<_line>)", "",
                                      "G90", "G91", "M66 P0 L0", "F[ABS[#<a>] + 1]",
                                      "G4 P0", "G10 L2 P1 X[#<a>]", "G54", "G55",
                                      "G93", "G94", "G20", "G21", "M0", "/#<a> = 3",
                                      "N20 #<b> = [#<b> + 1]", "#<a> = 1 (set)"]))]
    if kind == 5:
        label = f"o{980 + len(labels)}"
        labels.append(label)
        return [f"{label} if [#<n> EQ {draw(st.integers(0, 8))}]",
                draw(st.sampled_from(BAD_LINES + ["M2", "#<n> = 100"])), f"{label} endif"]
    if kind == 6:
        return [f"o<sub{draw(st.integers(1, 2))}> call [{e()}] [{e()}]",
                "#<_got> = #<_value>"]
    label = 100 + len(labels)
    labels.append(label)
    body = draw(st.lists(statement(depth - 1, labels), min_size=1, max_size=4))
    lines = [line for part in body for line in part]
    if kind == 7:  # while with its own counter
        turns = draw(st.integers(0, 6))
        counter = f"#<w{label}>"
        return ([f"{counter} = 0", f"o{label} while [{counter} LT {turns}]",
                 f"{counter} = [{counter} + 1]"]
                + lines + ([f"o{label} break"] if draw(st.integers(0, 5)) == 0 else [])
                + [f"o{label} endwhile"])
    if kind == 8:
        count = draw(st.sampled_from(["3", "0", "2.5", "[#<n> MOD 4]", "#<a>"]))
        return [f"o{label} repeat [{count}]"] + lines + [f"o{label} endrepeat"]
    if kind == 9:
        counter = f"#<d{label}>"
        return ([f"{counter} = 0", f"o{label} do", f"{counter} = [{counter} + 1]"] + lines
                + ([f"o{label} continue"] if draw(st.integers(0, 5)) == 0 else [])
                + [f"o{label} while [{counter} LT {draw(st.integers(1, 4))}]"])
    out = [f"o{label} if [{e()}]"] + lines
    for _ in range(draw(st.integers(0, 2))):
        out += [f"o{label} elseif [{e()}]"] + [
            line for part in draw(st.lists(statement(depth - 1, labels), max_size=2))
            for line in part]
    if draw(st.booleans()):
        out += [f"o{label} else"] + [line for part in draw(st.lists(statement(depth - 1, labels),
                                                                     max_size=2))
                                     for line in part]
    return out + [f"o{label} endif"]


SUBS = """\
o<sub1> sub
  #<a> = [#1 * 2]
  #<b> = [#2 - #<a>]
  G1 X[#<a>] Y[#2]
  o<sub1> if [#<a> GT 3]
    o<sub1> return [#<a> + #<b>]
  o<sub1> endif
o<sub1> endsub [#<b>]
o<sub2> sub
  #<depth> = [#1 + 1]
  o<sub2> if [#<depth> LT 4 AND #2 GT 0]
    o<sub2> call [#<depth>] [#2 - 1]
  o<sub2> endif
  #<_g> = [#<_g> + #1]
o<sub2> endsub
"""


@st.composite
def program(draw):
    labels = []
    body = [line for part in draw(st.lists(statement(2, labels), min_size=1, max_size=5))
            for line in part]
    turns = draw(st.integers(3, 9))
    indent = draw(st.sampled_from(["", "  "]))
    main = (["G21 G90 F500 G0 X0", "#<a> = 1", "#<b> = 2", "#<_g> = 0.5", "#<n> = 0",
             f"o1 while [#<n> LT {turns}]"] + [indent + line for line in body]
            + ["#<n> = [#<n> + 1]", "o1 endwhile"])
    end = draw(st.sampled_from(["M2\n", "M2\n", "M2\n", "", "%\n"]))
    return SUBS + "\n".join(main) + "\n" + end


@SETTINGS
@given(program(), st.sampled_from([None, 40, 137, 500]), st.booleans())
def test_generated_programs_compiled_as_read(tmp_path, text, max_lines, block_delete):
    path = tmp_path / "p.ngc"
    path.write_text(text)
    same(path, max_lines=max_lines or 20_000, block_delete=block_delete)


@SETTINGS
@given(st.lists(expression(depth=3), min_size=1, max_size=6))
def test_expressions_compiled_as_read(tmp_path, exprs):
    """Each expression in a setting, a word and a condition, in a loop that runs them
    compiled (and a line that fails is reported where the reader reports it)."""
    lines = ["#<a> = 1.5", "#<b> = -2", "#<_g> = 3", "#1 = 0.25", "#2 = 4", "#31 = 10",
             "#<n> = 0", "F100", "o1 repeat [6]", "#<n> = [#<n> + 1]"]
    for k, text in enumerate(exprs):
        lines += [f"#<r{k}> = {text}", f"G1 X{text} Y#<r{k}>",
                  f"o{10 + k} if [{text}]", f"#<_g> = [#<_g> + 1]", f"o{10 + k} endif"]
    path = tmp_path / "p.ngc"
    path.write_text("\n".join(lines + ["o1 endrepeat", "M2"]) + "\n")
    same(path)


# -- deliberate errors: the same message at the same line --------------------------------

# each fails at the seventh turn of a loop, after its lines were compiled
ERRORS = {
    "divide by zero": ("#<d> = [1 / [#<n> - 6]]", 4),
    "unknown parameter": ("o2 if [#<n> EQ 6]\n#<x> = #<undefined>\no2 endif", 5),
    "read-only": ("o2 if [#<n> EQ 6]\n#5420 = 1\no2 endif", 5),
    "sqrt": ("#<s> = SQRT[5.5 - #<n>]", 4),
    "infinity": ("#<big> = [10 ** [60 * #<n>]]", 4),
    "acos": ("#<c> = ACOS[#<n> / 5.5]", 4),
    "parameter number": ("#<p> = #[[#<n> GT 5] * 0.5 + 1]", 4),
    "bad loop label": ("o2 if [#<n> EQ 6]\no3 endwhile\no2 endif", 5),
    "break outside": ("o2 if [#<n> EQ 6]\no7 break\no2 endif", 5),
    "unknown sub": ("o2 if [#<n> EQ 6]\no<nosuch> call\no2 endif", 5),
    "elseif condition": ("o2 if [#<n> LT 6]\no2 elseif [1 / [#<n> - 6]]\no2 endif", 5),
    "zero feed": ("o2 if [#<n> EQ 6]\nF0\no2 endif\nG1 X#<n>", 7),
    "move overflows": ("G91 G1 X[10 ** 307 * [1 + #<n>]]", 4),
    "settings in a run": ("#<u> = 1\n#<v> = [1 / [6 - #<n>]]\n#<w> = 2", 5),
}


@pytest.mark.parametrize("name", sorted(ERRORS))
def test_errors_at_their_line(tmp_path, name):
    body, line = ERRORS[name]
    text = f"F100\n#<n> = 0\no1 while [#<n> LT 9]\n{body}\n#<n> = [#<n> + 1]\no1 endwhile\nM2\n"
    path = tmp_path / "p.ngc"
    path.write_text(text)
    calls, error, executed, interp = same(path)
    assert error is not None and error[2] == line, error
    assert compiled_count(interp) > 0  # the loop ran compiled before it failed


# -- hostile ------------------------------------------------------------------------------

def test_endless_loop_stops_at_max_lines_in_bounded_time(tmp_path):
    path = tmp_path / "loop.ngc"
    path.write_text("#1 = 0\no1 while [#1 LT 1000000]\n#1 = [#1 + 1]\n#<x> = [#1 * 2]\n"
                    "o1 endwhile\nM2\n")
    limit = 300_001
    start = time.perf_counter()
    calls, error, executed, interp = run(path, True, max_lines=limit)
    elapsed = time.perf_counter() - start
    assert error is not None and "more than 300001 lines executed" in error[0]
    assert executed == limit + 1  # the line refused is counted, as the interpreter does
    assert elapsed < 20.0
    assert compiled_count(interp) > 0
    assert run(path, False, max_lines=limit)[1:3] == (error, executed)


@pytest.mark.parametrize("limit", [1, 2, 5, 6, 7, 11, 12, 13, 50])
def test_max_lines_inside_a_run_of_settings(tmp_path, limit):
    path = tmp_path / "p.ngc"
    path.write_text("#<n> = 0\no1 while [1]\n#1 = 1\n#2 = 2\n#3 = [#1 + #2]\n#<n> = [#<n> + 1]\n"
                    "o1 endwhile\n")
    same(path, max_lines=limit)
    same(path, max_lines=limit * 7)


def test_nan_and_inf_never_reach_a_call(tmp_path):
    """Values that grow to overflow in loops, through settings, words and incremental
    moves: refused at the line that overflows, never in a call."""
    path = tmp_path / "p.ngc"
    path.write_text("F100\n#1 = 1\n#2 = 1\no1 while [1]\n#1 = [#1 * 1e10]\n#2 = [#2 * #2 + 1]\n"
                    "G1 X[#1 / 1e300] Y[#2 / 1e300]\nG91 G1 X[#1]\nG90\no1 endwhile\n")
    calls, error, executed, interp = same(path)
    assert error is not None
    for call in calls:
        for arg in call[1]:
            if isinstance(arg, tuple):
                assert math.isfinite(float.fromhex(arg[1]))


# -- what the compiled lines must keep ---------------------------------------------------

CASES = {
    "line number in a loop": "#<n> = 0\no1 while [#<n> LT 5]\n#<l> = #<_line>\n"
                             "(DEBUG, #<l> #<_line>)\no2 if [#<n> GT 10]\n"
                             "o2 elseif [#<_line> EQ 6]\nG0 X#<_line>\no2 endif\n"
                             "#<n> = [#<n> + 1]\no1 endwhile\nM2\n",
    "locals per call": "o<s> sub\n#<v> = [#1 + 1]\n#<_seen> = EXISTS[#<w>]\n#<w> = 1\n"
                       "G0 X#<v> Y#<_seen>\no<s> endsub\n#<n> = 0\no1 while [#<n> LT 6]\n"
                       "o<s> call [#<n>]\n#<n> = [#<n> + 1]\no1 endwhile\n"
                       "G0 X[EXISTS[#<v>]]\nM2\n",
    "settings after the line": "#1 = 1\n#2 = 2\no1 repeat [5]\n#1 = #2 #2 = #1\nG0 X#1 Y#2\n"
                               "o1 endrepeat\nM2\n",
    "return values": "o<f> sub\no<f> if [#1 GT 2]\no<f> return [#1 * 10]\no<f> endif\n"
                     "o<f> endsub\n#<n> = 0\no1 do\no<f> call [#<n>]\n"
                     "G0 X#<_value> Y#<_value_returned>\n#<n> = [#<n> + 1]\n"
                     "o1 while [#<n> LT 6]\nM2\n",
    "recursion too deep": "o<r> sub\no<r> call [#1 + 1]\no<r> endsub\no1 repeat [5]\n"
                          "o<r> call [0]\no1 endrepeat\nM2\n",
    "break and continue": "#<n> = 0\no1 while [#<n> LT 20]\n#<n> = [#<n> + 1]\n"
                          "o2 if [#<n> MOD 2 EQ 0]\no1 continue\no2 endif\n"
                          "o3 if [#<n> GT 9]\no1 break\no3 endif\nG0 X#<n>\no1 endwhile\n"
                          "#<k> = 0\no4 do\n#<k> = [#<k> + 1]\no5 if [#<k> EQ 2]\no4 continue\n"
                          "o5 endif\nG0 Y#<k>\no4 while [#<k> LT 6]\nM2\n",
    "modal motion and G53": "F100\n#<n> = 0\no1 while [#<n> LT 6]\nG1 X#<n>\nY[#<n> * 2]\n"
                            "G0 Z#<n>\nG53 G0 X1\nG91\nX1\nG90\nG2 X4 Y[#<n> * 2] I1\n"
                            "#<n> = [#<n> + 1]\no1 endwhile\nM2\n",
    "coordinate systems in a loop": "#<n> = 0\no1 while [#<n> LT 5]\nG10 L2 P1 X[#<n>]\n"
                                    "G0 X1 Y#5221\nG92 X[#<n>]\n#5211 = 3\nG92.3\n"
                                    "#<n> = [#<n> + 1]\no1 endwhile\nM2\n",
    "computed parameter numbers": "#<n> = 0\no1 while [#<n> LT 6]\n#[#<n> + 1] = [#<n> * 3]\n"
                                  "G0 X#[#<n> + 1] Y##<one>\n#<n> = [#<n> + 1]\no1 endwhile\nM2\n",
    "comments and messages": "#<n> = 0\no1 while [#<n> LT 5]\n(MSG, turn)\n(PRINT, #<n>)\n"
                             "o2 if [1] (a comment)\nG0 X#<n> (move)\no2 endif\n"
                             "#<n> = [#<n> + 1] ; more\no1 endwhile\nM2\n",
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_cases(tmp_path, name):
    path = tmp_path / "p.ngc"
    path.write_text(CASES[name].replace("##<one>", "#[1]"))
    calls, error, executed, interp = same(path)
    assert compiled_count(interp) > 0
    if name == "recursion too deep":
        assert error is not None and "Too many subroutine levels" in error[0]
    else:
        assert error is None, error


def test_block_delete_and_n_words(tmp_path):
    path = tmp_path / "p.ngc"
    path.write_text("F100\n#<n> = 0\no1 while [#<n> LT 6]\n/G0 X#<n>\nN20 G1 Y#<n>\n"
                    "/#<n> = [#<n> + 0.5]\n#<n> = [#<n> + 1]\no1 endwhile\nM2\n")
    for delete in (False, True):
        calls, error, executed, interp = same(path, block_delete=delete)
        assert error is None and any(c[4] == 20 for c in calls)


def test_subroutine_files_and_axes(tmp_path):
    (tmp_path / "sq.ngc").write_text("o<sq> sub\n#<s> = [#1 * #1]\nG1 X#<s> U[#1]\n"
                                     "o<sq> return [#<s>]\no<sq> endsub\n")
    path = tmp_path / "p.ngc"
    path.write_text("F100\n#<n> = 0\no1 while [#<n> LT 6]\no<sq> call [#<n>]\n"
                    "G0 Y#<_value>\n#<n> = [#<n> + 1]\no1 endwhile\nM2\n")
    calls, error, executed, interp = same(path, axes="xyzu")
    assert error is None and compiled_count(interp) > 0
    calls, error, executed, interp = same(path)  # no U axis: "Bad character" at its line
    assert error is not None and error[2] == 3


def test_waits_in_a_loop(tmp_path):
    """M66 in a loop: #5399 is what the wait ended with when the next line is read."""
    path = tmp_path / "p.ngc"
    path.write_text("#<n> = 0\no1 while [#<n> LT 6]\nM66 P0 L0\n#<v> = #5399\nG0 X#<v>\n"
                    "#<n> = [#<n> + 1]\no1 endwhile\nM2\n")
    for compiled in (False, True):
        waits = iter(range(100))
        calls, error, executed, interp = run(path, compiled,
                                             wait_result=lambda wait: float(next(waits)))
        xs = [float.fromhex(c[1][0][1]) for c in calls if c[0] == "STRAIGHT_TRAVERSE"]
        assert error is None and xs == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]


def test_the_switch_is_honoured(tmp_path):
    """compiled=False compiles nothing (the comparisons above compare two ways)."""
    path = tmp_path / "p.ngc"
    path.write_text("#<n> = 0\no1 while [#<n> LT 50]\n#<n> = [#<n> + 1]\no1 endwhile\nM2\n")
    assert run(path, False)[3]._compiled is None
    assert compiled_count(run(path, True)[3]) >= 3


def test_a_compiled_form_unlike_the_reader_is_not_used(tmp_path, monkeypatch):
    """The check when a line is compiled: code that computes another value than the
    reader (here + compiled as -) is refused, the lines are read from their text, and
    the results stay the reader's.  (The check is one set of made-up values: a condition
    that comes out the same for them, true or false, is not told apart by it.)"""
    path = tmp_path / "p.ngc"
    path.write_text("#<n> = 0\no1 while [#<n> LT 8]\n#<a> = [#<n> + 2]\nG0 X[#<a> + 1]\n"
                    "o<s> call [#<n> + 1]\n#<n> = [#<n> + 1]\no1 endwhile\nM2\n"
                    "o<s> sub\nG0 Y#1\no<s> return [#1 + 1]\no<s> endsub\n")
    good = same(path)
    monkeypatch.setitem(compiled_lines._BINARY, "+", "{a} - {b}")
    bad = same(path)
    assert bad[0] == good[0] and 0 < compiled_count(bad[3]) < compiled_count(good[3])
    assert not any("+" in text for text in compiled_texts(bad[3]))
    assert sum("+" in text for text in compiled_texts(good[3])) == 5


def test_what_is_kept_is_bounded(tmp_path, monkeypatch):
    """Lines remembered as run and lines compiled are bounded per interpreter: past the
    bounds lines are read from their text, with the same results."""
    monkeypatch.setattr(compiled_lines, "MAX_LINES_KEPT", 5)
    monkeypatch.setattr(compiled_lines, "MAX_COMPILED", 3)
    path = tmp_path / "p.ngc"
    body = "".join(f"#<v{k}> = [#<n> * {k}]\nG0 X#<v{k}>\n" for k in range(10))
    path.write_text(f"#<n> = 0\no1 while [#<n> LT 9]\n{body}#<n> = [#<n> + 1]\no1 endwhile\nM2\n")
    calls, error, executed, interp = same(path)
    assert error is None
    assert compiled_count(interp) == 3
    assert all(len(cache) <= 5 for cache in interp._compiled.values() if isinstance(cache, dict))
