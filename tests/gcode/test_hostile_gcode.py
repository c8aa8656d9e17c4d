"""Hostile G-code: endless loops, runaway recursion, numbers out of range, files that are
not programs, subroutine names that are paths, control characters.  Each case asserts the
exact ``FILE:LINE: message``, and the bounds: time, memory, no traceback.

Where LinuxCNC's ``rs274 -g`` refuses, deltakins refuses with its message at its line
(checked against rs274 when it is installed).  Where rs274 prints inf or nan in a
canonical call (a position overflowing in G91 or G92 arithmetic, an R0 arc), deltakins
refuses at that line on purpose: in the fault model no canonical command carries a value
that is not finite.
"""
import math
import os
import re
import resource
import subprocess
import sys
import time
import tracemalloc

import pytest
from support import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support.rs274 import run_rs274

from deltakins import limits
from deltakins.config import ConfigError, Ini
from deltakins.gcode import GCodeError, Interpreter, interpret, options_from_ini, rs274_lines


INF = "Calculation resulted in 'infinity'"
NAN = "Calculation resulted in 'not a number'"
GIB = 1 << 30


def endless(limit):
    return (f"more than {limit} lines executed: an endless loop? (a longer program: raise "
            "the limit, [RS274NGC]MAX_EXECUTED_LINES in the INI or --max-lines)")


def write(folder, text, name="p.ngc"):
    path = folder / name
    path.write_bytes(text.encode("latin-1") if isinstance(text, str) else text)
    return path


def run(path, fast=True, **kw):
    """(commands, error) of a program: the commands made before the error, if any."""
    out = []
    try:
        for c in Interpreter(path, fast=fast, **kw).run():
            out.append(c)
    except GCodeError as exc:
        return out, exc
    return out, None


def error_of(path, fast=True, **kw):
    commands, error = run(path, fast=fast, **kw)
    assert error is not None, f"accepted: {[c.text() for c in commands][-5:]}"
    return str(error)


def under_limits(gib=2):
    """preexec_fn: the child's address space limited (a leak is a MemoryError, not a
    swapping machine)."""
    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (gib * GIB, gib * GIB))
    return limit


def python(code, timeout=60, gib=2):
    """Run ``code`` in a fresh Python under an address-space limit; a timeout fails."""
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=timeout, preexec_fn=under_limits(gib), cwd=ROOT,
                          stdin=subprocess.DEVNULL)


def canon(*args, timeout=60, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "deltakins", "canon", *args],
                          capture_output=True, text=True, timeout=timeout, cwd=cwd,
                          preexec_fn=under_limits(), stdin=subprocess.DEVNULL, errors="replace")


# -- 1. endless loops and runaway programs ---------------------------------------------
#
# Each program with the lines it executes: a prefix, then a cycle for ever, as
# (file, line).  The interpreter must stop at the (N+1)-th executed line with N the limit,
# having made exactly the motions of the first N.

M, S = "p.ngc", "s.ngc"
PLAIN_BODY = "".join(f"G1 X{k} Y{k % 7}\n" for k in range(1, 51))
LOOPS = {
    "while-empty": ({M: "G21\no1 while [1]\no1 endwhile\nM2\n"},
                    [(M, 1)], [(M, 2), (M, 3)], set()),
    "while-G1": ({M: "G21 F100\no1 while [1]\nG1 X1\nG1 X2\no1 endwhile\nM2\n"},
                 [(M, 1)], [(M, 2), (M, 3), (M, 4), (M, 5)], {(M, 3), (M, 4)}),
    "do-while-empty": ({M: "G21\no1 do\no1 while [1]\nM2\n"}, [(M, 1), (M, 2)], [(M, 3)], set()),
    "do-while-G1": ({M: "G21 F100\no1 do\nG1 X1\nG0 X2\no1 while [1]\nM2\n"},
                    [(M, 1), (M, 2)], [(M, 3), (M, 4), (M, 5)], {(M, 3), (M, 4)}),
    "repeat-1e9-empty": ({M: "G21\no1 repeat [1000000000]\no1 endrepeat\nM2\n"},
                         [(M, 1), (M, 2)], [(M, 3)], set()),
    "repeat-1e9-G1": ({M: "G21 F100\no1 repeat [1000000000]\nG1 X1\nG0 X2\no1 endrepeat\nM2\n"},
                      [(M, 1), (M, 2)], [(M, 3), (M, 4), (M, 5)], {(M, 3), (M, 4)}),
    # 50 plain lines a turn: the C fast path runs them, within the same budget
    "while-plain-lines": ({M: "G21 F100\no1 while [1]\n" + PLAIN_BODY + "o1 endwhile\nM2\n"},
                          [(M, 1)], [(M, k) for k in range(2, 54)],
                          {(M, k) for k in range(3, 53)}),
    "while-sub-same-file": ({M: "o<s> sub\nG1 X1\no<s> endsub\nG21 F100\no1 while [1]\n"
                                "o<s> call\no1 endwhile\nM2\n"},
                            [(M, 1), (M, 4)], [(M, 5), (M, 6), (M, 2), (M, 3), (M, 7)], {(M, 2)}),
    "while-sub-file": ({M: "G21 F100\no1 while [1]\no<s> call\no1 endwhile\nM2\n",
                        S: "o<s> sub\nG1 X1\nG1 X2\no<s> endsub\n"},
                       [(M, 1)], [(M, 2), (M, 3), (S, 2), (S, 3), (S, 4), (M, 4)],
                       {(S, 2), (S, 3)}),
    # break and continue leave blocks open inside the loop: they must not pile up
    "while-if-continue": ({M: "G21 F100\no1 while [1]\no2 if [1]\nG1 X1\no1 continue\n"
                              "o2 endif\no1 endwhile\nM2\n"},
                          [(M, 1)], [(M, 2), (M, 3), (M, 4), (M, 5)], {(M, 4)}),
}


def nth_executed(prefix, cycle, n):
    """The n-th (1-based) line executed."""
    if n <= len(prefix):
        return prefix[n - 1]
    return cycle[(n - len(prefix) - 1) % len(cycle)]


@pytest.mark.parametrize("name", sorted(LOOPS))
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_endless_loop_stops_at_the_limit(tmp_path, name, fast):
    files, prefix, cycle, motions = LOOPS[name]
    for fname, text in files.items():
        write(tmp_path, text, fname)
    main = tmp_path / M
    for limit in range(997, 1004):
        t0 = time.perf_counter()
        commands, error = run(main, fast=fast, max_lines=limit)
        assert time.perf_counter() - t0 < 5
        where = nth_executed(prefix, cycle, limit + 1)
        assert str(error) == f"{tmp_path / where[0]}:{where[1]}: {endless(limit)}"
        moves = [c for c in commands if c.name in ("STRAIGHT_FEED", "STRAIGHT_TRAVERSE")]
        expected = sum(nth_executed(prefix, cycle, k) in motions for k in range(1, limit + 1))
        assert len(moves) == expected


def test_the_limit_is_on_by_default(tmp_path, monkeypatch):
    """No max_lines (or None) is limits.MAX_EXECUTED_LINES, read when the interpreter
    is made: there is no unlimited."""
    path = write(tmp_path, "G21\no1 while [1]\no1 endwhile\nM2\n")
    monkeypatch.setattr(limits, "MAX_EXECUTED_LINES", 3001)
    for commands in (lambda: interpret(path), lambda: interpret(path, max_lines=None),
                     lambda: Interpreter(path).run()):
        with pytest.raises(GCodeError) as info:
            list(commands())
        assert str(info.value) == f"{path}:2: {endless(3001)}"  # line 3002 executed: line 2


@pytest.mark.parametrize("bad", [0, -1, 2.5, "100", True])
def test_max_lines_must_be_a_positive_integer(tmp_path, bad):
    path = write(tmp_path, "G21\nM2\n")
    with pytest.raises(ValueError, match="max_lines must be an integer >= 1"):
        Interpreter(path, max_lines=bad)


def test_the_default_stops_a_loop_in_bounded_time_and_memory():
    """The default limit (made 1,000,000 lines here, for time) in a fresh Python under a
    2 GiB address space: stopped with its message, no traceback.  A loop of plain lines,
    so most of it runs in C."""
    code = (
        "import tempfile, os, sys\n"
        "from deltakins.gcode import interpret, GCodeError\n"
        "from deltakins import limits\n"
        "limits.MAX_EXECUTED_LINES = 1_000_000\n"
        "d = tempfile.mkdtemp()\n"
        "p = os.path.join(d, 'p.ngc')\n"
        "open(p, 'w').write('G21 F100\\no1 while [1]\\n' + 'G1 X1\\nG1 X2\\n' * 200 + "
        "'o1 endwhile\\nM2\\n')\n"
        "n = 0\n"
        "try:\n"
        "    for c in interpret(p):\n"
        "        n += 1\n"
        "except GCodeError as e:\n"
        "    print(e, n, limits.MAX_EXECUTED_LINES)\n")
    t0 = time.perf_counter()
    proc = python(code, timeout=120)
    assert "Traceback" not in proc.stderr, proc.stderr
    message, made, limit = proc.stdout.rsplit(" ", 2)
    assert int(limit) == 1_000_000
    # 402 lines a turn: line 1, then 2..403; the 1,000,001st executed is line 2 + (999,999 % 402)
    line = 2 + (int(limit) - 1) % 402
    assert message == f"{proc.stdout.split(':')[0]}:{line}: {endless(int(limit))}"
    # every G1 run made a command: all lines but line 1 and the 2 O-word lines a turn
    turns, rest = divmod(int(limit) - 1, 402)
    assert int(made) == 8 + turns * 400 + max(0, rest - 1)  # 8: 6 of the preamble, G21 F100
    assert time.perf_counter() - t0 < 30


@pytest.mark.parametrize("body", ["G1 X1\nG0 X2\n", "o2 if [1]\nG1 X1\no1 continue\no2 endif\n",
                                  "o2 do\nG1 X1\no2 while [0]\n", "o<s> call\n"])
def test_a_loop_runs_in_constant_memory(tmp_path, body):
    """The interpreter streams: after 3,000 or 15,000 lines of a loop, the memory it
    holds (Python allocations traced, commands consumed) is the same (a list kept a turn,
    100 bytes, would be 300 kB)."""
    path = write(tmp_path, "o<s> sub\nG1 X3\no<s> endsub\nG21 F100\no1 while [1]\n" + body
                 + "o1 endwhile\nM2\n")

    def held_after(lines):
        tracemalloc.start()
        try:
            commands = Interpreter(path, max_lines=lines).run()
            try:
                for _ in commands:
                    pass
            except GCodeError:
                pass
            return tracemalloc.get_traced_memory()[0]
        finally:
            tracemalloc.stop()

    small, large = held_after(3_000), held_after(15_000)
    assert large - small < 16_384, (small, large)


def test_endless_recursion_is_the_call_depth_limit(tmp_path):
    """A sub that calls itself for ever: LinuxCNC's limit (9 levels), not Python's
    recursion and not the line limit."""
    path = write(tmp_path, "o<r> sub\nG0 X#<_call_level>\no<r> call\no<r> endsub\n"
                 "G21\no<r> call\nM2\n")
    commands, error = run(path, max_lines=100_000)
    assert str(error) == f"{path}:3: Too many subroutine levels"
    assert [c.args[0] for c in commands if c.name == "STRAIGHT_TRAVERSE"] == list(range(1, 10))


def call_chain(folder, depth):
    """o<s1> calls o<s2> ... calls o<s{depth}>, which prints its level."""
    subs = "".join(f"o<s{k}> sub\no<s{k + 1}> call\no<s{k}> endsub\n" for k in range(1, depth))
    subs += f"o<s{depth}> sub\n(PRINT, level #<_call_level>)\no<s{depth}> endsub\n"
    return write(folder, subs + "o<s1> call\nM2\n", f"chain{depth}.ngc")


@pytest.mark.parametrize("depth", [9, 10])
def test_nine_nested_calls_run_and_the_tenth_is_refused(tmp_path, depth):
    path = call_chain(tmp_path, depth)
    commands, error = run(path)
    if depth == 9:
        assert error is None
        assert [c.args[0] for c in commands if c.name == "PRINT"] == [" level 9.000000"]
    else:  # line 9*3 - 1: o<s10> call inside o<s9>
        assert str(error) == f"{path}:26: Too many subroutine levels"


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("depth", [9, 10])
def test_call_depth_is_rs274s(tmp_path, depth):
    path = call_chain(tmp_path, depth)
    ref = run_rs274(path)
    _, error = run(path)
    if depth == 9:
        assert ref.error is None and error is None and " level 9.000000" in ref.stdout
    else:
        assert (ref.error, ref.error_line) == ("Too many subroutine levels", 26)
        assert (error.message, error.line) == (ref.error, ref.error_line)


def deep_nesting(folder):
    blocks = "".join(f"o{k} if [1]\n" for k in range(1, 2001)) + "G0 X7\n" \
        + "".join(f"o{k} endif\n" for k in range(2000, 0, -1))
    return write(folder, "G21\n" + blocks + "#1=" + "[" * 120 + "2" + "]" * 120
                 + "\n#2=[" + "-" * 241 + "3]\nG0 Y#1 Z#2\nM2\n")


@pytest.mark.linuxcnc("rs274")
def test_deep_nesting_is_rs274s(tmp_path):
    path = deep_nesting(tmp_path)
    ref = run_rs274(path)
    ours = [line.split(None, 2)[2] for line in rs274_lines(interpret(path))]
    assert ref.error is None
    assert [t for t in ours if "TRAVERSE" in t] == [t for t in ref.lines if "TRAVERSE" in t] == [
        "STRAIGHT_TRAVERSE(7.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000)",
        "STRAIGHT_TRAVERSE(7.0000, 2.0000, -3.0000, 0.0000, 0.0000, 0.0000)"]


def test_deep_nesting_is_not_python_recursion(tmp_path):
    """2,000 nested blocks, 120 nested brackets, 241 unary signs (as rs274 runs them),
    and no RecursionError with a caller deep in its stack."""
    path = deep_nesting(tmp_path)

    def nested(depth):
        return nested(depth - 1) if depth else run(path)

    commands, error = nested(sys.getrecursionlimit() - 400)  # a caller 600 frames deep
    assert error is None
    moves = [c.args[:3] for c in commands if c.name == "STRAIGHT_TRAVERSE"]
    assert moves == [(7.0, 0.0, 0.0), (7.0, 2.0, -3.0)]


# -- 3. numbers that are not finite ----------------------------------------------------

#: (program lines after "G21 F100", the 1-based line of the error, its message).  The
#: messages and lines are rs274's (test_rs274_refuses_them_the_same_way).
EXPRESSIONS = [
    ("#1=[EXP[709]*100]", 2, INF),
    ("G0 X[10**400]", 2, INF),  # not "Attempt to raise negative to non integer power"
    ("#1=EXP[710]", 2, INF),
    ("#1=SQRT[10**400]", 2, INF),
    ("#1=LN[10**400]", 2, INF),
    ("#1=[[10**400] GT 1]", 2, INF),
    ("#1=[1/[10**400]]", 2, INF),
    ("#1=[0**[-1]]", 2, INF),
    ("#1=[[-10]**401]", 2, INF),
    ("#1=-[10**400]", 2, INF),
    ("#1=[EXP[709]*100 - EXP[709]*100]", 2, NAN),  # inf - inf inside one bracket
    ("#1=[10**308/10**-10 - 1]", 2, INF),
    ("#1=[10**400 MOD 2]", 2, NAN),  # fmod(inf, 2)
    ("#1=[[10**400] MOD 2]", 2, INF),  # the inner bracket first
    ("#1=[0*[10**400]]", 2, INF),
    ("#1=[[-8]**0.5]", 2, "Attempt to raise negative to non integer power"),
    ("G1 X1 F[EXP[709]*100]", 2, INF),
    ("G4 P[EXP[709]*100]", 2, INF),
    ("S[10**400]", 2, INF),
    ("M66 P0 L3 Q[10**400]", 2, INF),
    ("G2 X1 Y0 I[EXP[709]*100] J0", 2, INF),
    ("G2 X1 Y0 R[10**400]", 2, INF),
    ("G1 X1 A[10**400]", 2, INF),
    ("G93\nG1 X40 F[10**400]", 3, INF),
    ("G10 L2 P1 X[10**400]", 2, INF),
    ("G92 Y[10**400]", 2, INF),
]

#: O-word expressions: rs274 does not check them at all (``o1 while [10**400]`` runs for
#: ever there, ``o<s> call [10**400]`` makes #1 inf, ``return [10**400]`` #<_value>);
#: deltakins refuses them as any other bracket.
OWORD_EXPRESSIONS = [
    ("o1 while [EXP[709]*100]\no1 endwhile", 2, INF),
    ("o1 do\no1 while [10**400]", 3, INF),
    ("o1 repeat [10**400]\no1 endrepeat", 2, INF),
    ("o1 if [10**400 - 10**400]\no1 endif", 2, NAN),
    ("o1 if [0]\no1 elseif [10**400]\no1 endif", 3, INF),
    ("o<s> sub\n(PRINT, #1)\no<s> endsub\no<s> call [10**400]", 5, INF),
    ("o<s> sub\no<s> return [10**400]\no<s> endsub\no<s> call\n(PRINT, #<_value>)", 3, INF),
]


def numbers_program(tmp_path, lines):
    return write(tmp_path, f"G21 F100\n{lines}\nM2\n")




#: Inside one bracket, LinuxCNC computes in IEEE arithmetic and checks only the
#: bracket's value: these are finite, and accepted.  (expression, value)
FINITE_IN_THE_END = [("[10**400 GT 1]", 1.0), ("[[-10]**401 GT 0]", 0.0),
                     ("[[-10]**401 LT 0]", 1.0), ("[0**[-1] GT 10**300]", 1.0),
                     ("[[-0]**[-1] LT 0]", 1.0), ("[1/[10**300]]", 1e-300),
                     ("[10**400 EQ 10**400]", 0.0), ("[10**400 - 10**400 NE 0]", 0.0),
                     ("[10**400 - 10**400 EQ 0]", 0.0), ("[10**400 - 10**400 GT 0]", 0.0),
                     ("[10**400 - 10**400 LE 0]", 0.0), ("[10**400 - 10**400 AND 1]", 1.0)]


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("lines", [o[0] for o in OWORD_EXPRESSIONS if "PRINT" in o[0]])
def test_rs274_takes_inf_from_an_o_word_where_deltakins_refuses(tmp_path, lines):
    ref = run_rs274(numbers_program(tmp_path, lines))
    assert ref.error is None and " inf" in ref.stdout.splitlines()


@pytest.mark.parametrize("expr, value", FINITE_IN_THE_END, ids=[e[0] for e in FINITE_IN_THE_END])
def test_a_bracket_whose_value_is_finite_is_accepted(tmp_path, expr, value):
    path = numbers_program(tmp_path, f"#1={expr}\nG0 X#1")
    commands, error = run(path)
    assert error is None
    assert [c.args[0] for c in commands if c.name == "STRAIGHT_TRAVERSE"] == [value]


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("expr, value", FINITE_IN_THE_END, ids=[e[0] for e in FINITE_IN_THE_END])
def test_rs274_accepts_those_brackets(tmp_path, expr, value):
    ref = run_rs274(numbers_program(tmp_path, f"#1={expr}\n(PRINT, #1)"))
    assert ref.error is None and f" {value:f}" in ref.stdout.splitlines()


@pytest.mark.parametrize("letter", list("XYZAIJKRFSPQLE"))
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_a_literal_of_400_digits_is_a_line_too_long(tmp_path, letter, fast):
    """A literal cannot be infinite: a line has at most 252 characters (1e251 at most),
    and one of 400 digits is refused as LinuxCNC refuses it."""
    path = write(tmp_path, f"G21 F100\nG1 {letter}1{'0' * 400}\nM2\n")
    assert error_of(path, fast=fast) == f"{path}:2: Command too long"


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_the_longest_line_and_literal(tmp_path, fast):
    """252 characters, as rs274 (253 is "Command too long" there too)."""
    digits = "9" * 248
    path = write(tmp_path, f"G21\nG0 X{digits}\nM2\n")
    commands, error = run(path, fast=fast)
    (move,) = [c for c in commands if c.name == "STRAIGHT_TRAVERSE"]
    assert error is None and move.args[0] == float(digits) and math.isfinite(move.args[0])
    path = write(tmp_path, f"G21\nG0 X{digits}9\nM2\n")
    assert error_of(path, fast=fast) == f"{path}:2: Command too long"


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("block", ["o1 while [0]\n{line}o1 endwhile\n",
                                   "o1 if [0]\n{line}o1 endif\n",
                                   "o<s> sub\n{line}o<s> endsub\n"])
def test_a_line_too_long_where_the_program_skips_is_rs274s_error(tmp_path, block):
    """LinuxCNC reads the lines it skips as far as their length and comments: a line
    too long in a loop that does not run is its error (rs274 shows it cut short, so the
    corpus of bad programs cannot hold it: its line is asserted here)."""
    line = "G0 X1" + " " * 250 + "Y1\n"
    path = write(tmp_path, "G21\n" + block.format(line=line) + "M2\n")
    ref = run_rs274(path)
    assert ref.error == "Command too long"
    assert error_of(path) == f"{path}:3: Command too long"


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("length", [252, 253])
def test_the_longest_line_is_rs274s(tmp_path, length):
    path = write(tmp_path, "G21\n(" + "a" * (length - 2) + ")\nM2\n")
    ref = run_rs274(path)
    _, error = run(path)
    if length == 252:
        assert ref.error is None and error is None
    else:
        assert (ref.error, ref.error_line) == ("Command too long", 2)
        assert str(error) == f"{path}:2: Command too long"


#: Values that overflow in the interpreter's own arithmetic, not in an expression.
#: rs274 prints inf or nan in a call (N words show at which line): at that line, or at
#: the next move for a position that overflowed without a move; deltakins refuses at the
#: line that overflowed.  (program, line, message, (rs274's line, its first such call))
BIG = "[10**307*9]"
OVERFLOWS = [
    (f"N10 G21\nN20 G91\nN30 G0 X{BIG}\nN40 G0 X{BIG}\nN50 M2\n", 4,
     "STRAIGHT_TRAVERSE(inf, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000) would carry a value "
     "that is not finite: the numbers of this line are out of range",
     (4, "STRAIGHT_TRAVERSE(inf, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000)")),
    (f"N10 G21\nN20 G0 X{BIG}\nN30 G92 X-{BIG}\nN40 M2\n", 3,
     "SET_G92_OFFSET(inf, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000) would carry a value that "
     "is not finite: the numbers of this line are out of range",
     None),  # rs274 prints SET_G92_OFFSET without an N word: its inf is read by #5211 below
    (f"N10 G20\nN20 G0 X{BIG}\nN30 G21\nN40 G0 Y1\nN50 M2\n", 3,
     "the X position is not finite (inf): the numbers of this line are out of range",
     (4, "STRAIGHT_TRAVERSE(inf, 1.0000, 0.0000, 0.0000, 0.0000, 0.0000)")),  # its next move
    (f"N10 G21\nN20 G0 X0\nN30 G93\nN40 G1 X{BIG} F{BIG}\nN50 M2\n", 4,
     "the inverse time feed rate is not finite (inf): the move's length or F is out of range",
     (4, "SET_FEED_RATE(inf)")),
    (f"N10 G21\nN20 G0 X-{BIG}\nN30 G93\nN40 G1 X{BIG} F1\nN50 M2\n", 4,
     "the inverse time feed rate is not finite (inf): the move's length or F is out of range",
     (4, "SET_FEED_RATE(inf)")),
    ("N10 G21\nN20 G0 X0 Y0\nN30 F100\nN40 G2 X0.002 Y0 R0\nN50 M2\n", 4,
     "Zero radius arc",  # the end within the tolerance of the start: LinuxCNC's centre is nan
     (4, "ARC_FEED(0.0020, 0.0000, -nan, -nan, -1, 0.0000, 0.0000, 0.0000, 0.0000)")),
    (f"N10 G20\nN20 G0 X[10**307*5]\nN30 G28.1\nN40 #1=#5161\nN50 G28\nN60 M2\n", 4,
     "Calculation resulted in 'infinity'", None),
]


@pytest.mark.parametrize("text, line, message, theirs", OVERFLOWS, ids=range(len(OVERFLOWS)))
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_an_overflow_of_the_state_is_refused_at_its_line(tmp_path, text, line, message,
                                                         theirs, fast):
    path = write(tmp_path, text)
    commands, error = run(path, fast=fast)
    assert str(error) == f"{path}:{line}: {message}"
    assert all(math.isfinite(a) for c in commands for a in c.args if isinstance(a, float))


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("text, line, message, theirs", [o for o in OVERFLOWS if o[3]],
                         ids=[str(k) for k, o in enumerate(OVERFLOWS) if o[3]])
def test_rs274_carries_inf_or_nan_where_deltakins_refuses(tmp_path, text, line, message, theirs):
    """The deliberate difference: rs274 accepts these and prints inf or nan at the
    line deltakins refuses."""
    ref = run_rs274(write(tmp_path, text))
    assert ref.error is None
    hits = [raw for raw in ref.stdout.splitlines() if re.search(r"\b-?(inf|nan)\b", raw)]
    assert hits, ref.stdout
    first = hits[0]
    assert re.match(rf"\s*\d+ N{theirs[0] * 10}\s+", first), first
    assert first.rstrip().endswith(theirs[1]), first


def test_the_last_guard_catches_what_the_fast_path_would_let_through(tmp_path, monkeypatch):
    """The C fast path hands over any line whose commands are not finite; were it not
    to, the interpreter still makes no command of it."""
    from deltakins.gcode import interp_fast

    class Corrupting:  # the C library, with a fast path that writes a NaN
        def __getattr__(self, name):
            return getattr(real, name)

        def dk_gcode_plain(self, st, text, length, offset, budget, cmds, size, ncmds):
            done = real.dk_gcode_plain(st, text, length, offset, budget, cmds, size, ncmds)
            if ncmds[0] == 3:  # the moves of lines 2, 3, 4: line 4's made NaN
                cmds[2].v[1] = math.nan
            return done

    real = interp_fast.lib
    monkeypatch.setattr(interp_fast, "lib", Corrupting())
    path = write(tmp_path, "G21 F100\nG1 X1\nG1 X2\nG1 X3\nM2\n")
    commands, error = run(path)
    assert str(error) == f"{path}:4: internal: the fast path computed a value that is not finite"
    assert not any(c.name == "STRAIGHT_FEED" for c in commands)


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_a_nul_byte_is_not_the_end_of_a_plain_line(tmp_path, fast):
    """The C fast path read 'G0 X1<NUL>Y5' as 'G0 X1' (a C string ends at NUL)."""
    path = write(tmp_path, b"G21\nG0 X1\x00Y5\nM2\n")
    assert error_of(path, fast=fast) == f"{path}:2: Bad character '\\x00' used"


# -- 6. G93 F0, G4, M66 and arcs, against rs274 ----------------------------------------

def test_g93_f0_is_accepted_at_0_1_units_per_minute(tmp_path):
    """rs274 accepts G93 F0: its inverse-time rate is at least 0.1 (units/min), for lines
    and arcs.  The planner gets SET_FEED_RATE(0.1) at the move's own line."""
    path = write(tmp_path, "G21\nG0 X0 Y0 Z0\nG93\nG1 X40 F0\nG2 X42 Y0 I1 J0 F0\n"
                 "G1 X42.001 F1\nG1 X142 F0.5\nM2\n")
    commands, error = run(path)
    assert error is None
    rates = [(c.line, c.args) for c in commands if c.name == "SET_FEED_RATE"]
    assert rates == [(4, (0.1,)), (5, (0.1,)), (6, (0.1,)), (7, ((142 - 42.001) * 0.5,)),
                     (8, (0.0,))]
    moves = [(c.name, c.line) for c in commands if c.name in ("STRAIGHT_FEED", "ARC_FEED")]
    assert moves == [("STRAIGHT_FEED", 4), ("ARC_FEED", 5), ("STRAIGHT_FEED", 6),
                     ("STRAIGHT_FEED", 7)]


@pytest.mark.linuxcnc("rs274")
def test_g93_rates_are_rs274s(tmp_path):
    path = write(tmp_path, "G21\nG0 X0 Y0 Z0\nG93\nG1 X40 F0\nG2 X42 Y0 I1 J0 F0\n"
                 "G3 X44 Y0 R1 F0.02\nG1 X42.001 F1\nG1 X142 F0.5\nG1 X142 F100\nM2\n")
    ref = run_rs274(path)
    ours = [line.split(None, 2)[2] for line in rs274_lines(interpret(path))]
    wanted = ("SET_FEED_RATE", "STRAIGHT_FEED", "ARC_FEED")
    assert ref.error is None
    assert [t for t in ours if t.startswith(wanted)] == [t for t in ref.lines if t.startswith(wanted)]


#: (program lines after "G21 F100", line, message or None if accepted)
CHECKED_WORDS = [
    ("G4 P-1", 2, "Dwell time missing with g4"),
    ("G4 P0", None, None),
    ("M66 P0 L3 Q-1", 2, "Zero timeout with wait type != immediate return"),
    ("M66 P0 L3 Q0", 2, "Zero timeout with wait type != immediate return"),
    ("M66 P0 L0 Q-1", None, None),  # rs274 accepts it: an immediate wait has no timeout
    ("G1 X1 F-1", 2, "Negative f word used"),
    ("S-1", 2, "Negative spindle speed used"),
]


@pytest.mark.parametrize("lines, line, message", CHECKED_WORDS, ids=[c[0] for c in CHECKED_WORDS])
def test_dwell_wait_feed_and_speed_words(tmp_path, lines, line, message):
    path = numbers_program(tmp_path, lines)
    commands, error = run(path)
    if message is None:
        assert error is None
    else:
        assert str(error) == f"{path}:{line}: {message}"


def test_an_immediate_wait_keeps_its_negative_timeout(tmp_path):
    """What the runtime gets for M66 L0 Q-1 (accepted as by rs274): the timeout as given."""
    path = numbers_program(tmp_path, "M66 P3 L0 Q-1")
    (wait,) = [c for c in interpret(path) if c.name == "WAIT"]
    assert (wait.args, wait.line) == ((3, 0, 0, -1.0), 2)


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("lines, line, message", CHECKED_WORDS, ids=[c[0] for c in CHECKED_WORDS])
def test_rs274_checks_those_words_the_same_way(tmp_path, lines, line, message):
    ref = run_rs274(numbers_program(tmp_path, lines))
    assert (ref.error, ref.error_line) == (message, line)


# -- 4. program files that are not programs ---------------------------------------------

def not_regular(path):
    return f"{path}: is not a regular file (a device, a FIFO or a socket)"


def special_files(tmp_path):
    """name -> (path, the message reading it gives)."""
    fifo = tmp_path / "fifo.ngc"
    os.mkfifo(fifo)
    folder = tmp_path / "folder.ngc"
    folder.mkdir()
    return {"dev-zero": ("/dev/zero", not_regular("/dev/zero")),
            "fifo": (str(fifo), not_regular(fifo)),
            "folder": (str(folder), f"{folder}: is a folder, not a file")}


@pytest.mark.parametrize("kind", ["dev-zero", "fifo", "folder"])
def test_a_program_that_is_not_a_file(tmp_path, kind):
    path, message = special_files(tmp_path)[kind]
    t0 = time.perf_counter()
    with pytest.raises(GCodeError) as info:
        list(interpret(path))
    assert str(info.value) == message and info.value.line == 0
    assert time.perf_counter() - t0 < 2
    proc = canon(path, timeout=30)
    assert (proc.returncode, proc.stdout, proc.stderr) == (2, "", message + "\n")


def test_a_program_over_the_size_limit(tmp_path, monkeypatch):
    path = write(tmp_path, "G21\nG0 X1\nM2\n" + "(pad)\n" * 20)
    size = path.stat().st_size
    monkeypatch.setattr(limits, "MAX_PROGRAM_FILE_BYTES", size - 1)
    with pytest.raises(GCodeError) as info:
        list(interpret(path))
    assert str(info.value) == (f"{path}: is {size} bytes, more than the {size - 1} that "
                               "deltakins reads")
    monkeypatch.setattr(limits, "MAX_PROGRAM_FILE_BYTES", size)
    assert any(c.name == "STRAIGHT_TRAVERSE" for c in interpret(path))


def test_a_sparse_program_over_the_default_limit_is_refused_unread(tmp_path):
    path = tmp_path / "huge.ngc"
    with open(path, "wb") as fh:
        fh.truncate(limits.MAX_PROGRAM_FILE_BYTES + 1)
    proc = canon(str(path), timeout=30)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr == (f"{path}: is {limits.MAX_PROGRAM_FILE_BYTES + 1} bytes, more than "
                           f"the {limits.MAX_PROGRAM_FILE_BYTES} that deltakins reads\n")


@pytest.mark.parametrize("kind", ["dev-zero", "fifo", "folder"])
def test_a_subroutine_file_that_is_not_a_file(tmp_path, kind):
    target, _ = special_files(tmp_path)[kind]
    sub = tmp_path / "x.ngc"
    sub.symlink_to(target)
    path = write(tmp_path, "G21\no<x> call\nM2\n")
    reason = (f"{sub}: is a folder, not a file" if kind == "folder" else not_regular(sub))
    message = f"{path}:2: o<x> call: {reason}"
    with pytest.raises(GCodeError) as info:
        list(interpret(path))
    assert str(info.value) == message
    proc = canon(str(path), timeout=30)
    assert proc.returncode == 2 and proc.stderr == message + "\n"


def test_a_subroutine_file_over_the_size_limit(tmp_path, monkeypatch):
    sub = write(tmp_path, "o<x> sub\nG0 X1\no<x> endsub\n", "x.ngc")
    path = write(tmp_path, "G21\n\no<x> call\nM2\n")
    monkeypatch.setattr(limits, "MAX_PROGRAM_FILE_BYTES", path.stat().st_size)
    size = sub.stat().st_size
    assert size > path.stat().st_size
    with pytest.raises(GCodeError) as info:
        list(interpret(path))
    assert str(info.value) == (f"{path}:3: o<x> call: {sub}: is {size} bytes, more than "
                               f"the {path.stat().st_size} that deltakins reads")


# -- 5. subroutine files: the program's folder and the search path only ------------------

def traversal_tree(tmp_path):
    """tmp/x.ngc and tmp/a/b/ (the program's folder, with a sub of its own)."""
    outside = write(tmp_path, "o<x> sub\nG0 X99\no<x> endsub\n", "x.ngc")
    here = tmp_path / "a" / "b"
    here.mkdir(parents=True)
    return outside, here


@pytest.mark.parametrize("name, bad", [("../../x", "/"), ("{abs}", "/"), ("..\\..\\x", "\\"),
                                       ("x\x00", "\x00")])
def test_a_subroutine_name_that_is_a_path_is_refused(tmp_path, name, bad):
    outside, here = traversal_tree(tmp_path)
    name = name.format(abs=str(outside)[:-4])
    path = write(here, f"G21\no<{name}> call\nM2\n")
    label = name.lower()
    shown = label.replace("\x00", "\\x00")
    message = (f"{path}:2: o<{shown}> call: a subroutine name cannot contain {bad!r}: its "
               "file is looked up by name in the program's folder and the subroutine path, "
               "never elsewhere").replace("\x00", "\\x00")
    commands, error = run(path)
    assert str(error) == message
    assert not any(c.name == "STRAIGHT_TRAVERSE" for c in commands)


def test_the_subroutine_files_read_are_listed(tmp_path):
    """Interpreter.files_read: what a run must not write over (its outputs are checked
    against them)."""
    (tmp_path / "lib").mkdir()
    a = write(tmp_path, "o<a> sub\no<b> call\no<a> endsub\n", "a.ngc")
    b = write(tmp_path / "lib", "o<b> sub\nG0 X1\no<b> endsub\n", "b.ngc")
    path = write(tmp_path, "G21\no<a> call\no<a> call\no<b> call\nM2\n")
    it = Interpreter(path, search_path=[str(tmp_path / "lib")])
    assert sum(c.name == "STRAIGHT_TRAVERSE" for c in it.run()) == 3
    assert it.files_read == [str(a), str(b)]


def test_the_current_folder_is_not_searched(tmp_path, monkeypatch):
    """rs274 finds name.ngc in its current folder; deltakins only in the program's folder
    and the search path (a command's meaning does not depend on where it is typed)."""
    outside, here = traversal_tree(tmp_path)
    path = write(here, "G21\no<x> call\nM2\n")
    monkeypatch.chdir(tmp_path)
    commands, error = run(path)
    assert str(error) == f"{path}:2: EOF in file:{path} seeking o-word: o<x> from line: 2"
    commands, error = run(path, search_path=[str(tmp_path)])
    assert error is None and [c.args[0] for c in commands if c.name == "STRAIGHT_TRAVERSE"] == [99.0]


def ini(tmp_path, text, name="m.ini"):
    path = tmp_path / name
    path.write_text(text)
    return Ini.parse(text, str(path))


def test_options_from_ini(tmp_path, monkeypatch):
    """SUBROUTINE_PATH relative to the INI's folder (not the current one), empty entries
    skipped, the program's folder first; MAX_EXECUTED_LINES used by the interpreter."""
    config = tmp_path / "config"
    (config / "subs").mkdir(parents=True)
    (tmp_path / "lib").mkdir()
    write(config / "subs", "o<x> sub\nG0 X5\no<x> endsub\n", "x.ngc")
    write(tmp_path / "lib", "o<y> sub\nG0 Y6\no<y> endsub\n", "y.ngc")
    machine = ini(config, f"[RS274NGC]\nSUBROUTINE_PATH = subs::{tmp_path / 'lib'}\n"
                          "MAX_EXECUTED_LINES = 2500\n")
    monkeypatch.chdir(tmp_path / "lib")
    options = options_from_ini(machine)
    assert options == {"search_path": [str(config / "subs"), str(tmp_path / "lib")],
                       "max_lines": 2500, "axes": "xyz",  # (no [JOINT_3]: no A axis)
                       "machine_units": "mm", "units": "mm"}  # ([TRAJ]LINEAR_UNITS)
    prog = write(tmp_path, "G21\no<x> call\no<y> call\no1 while [1]\no1 endwhile\nM2\n")
    commands, error = run(prog, **options)
    assert str(error) == f"{prog}:5: {endless(2500)}"  # lines 1-3, then 4 5 4 5 ...: the 2501st
    assert [c.args[:2] for c in commands if c.name == "STRAIGHT_TRAVERSE"] == [(5.0, 0.0), (5.0, 6.0)]
    assert options_from_ini(ini(tmp_path, "[EMC]\nX = 1\n")) == {
        "search_path": [], "max_lines": limits.MAX_EXECUTED_LINES, "axes": "xyz",
        "machine_units": "mm", "units": "mm"}


@pytest.mark.parametrize("value", ["0", "-5", "1e6", "1.5", "abc", "", "10 000", "0x10"])
def test_max_executed_lines_must_be_a_positive_integer(tmp_path, value):
    machine = ini(tmp_path, f"[EMC]\n\n[RS274NGC]\nMAX_EXECUTED_LINES = {value}\n")
    with pytest.raises(ConfigError) as info:
        options_from_ini(machine)
    assert str(info.value) == (f"{machine.path}:4: [RS274NGC]MAX_EXECUTED_LINES = {value!r} "
                               "is not an integer >= 1 (lines executed before a program is "
                               "stopped as an endless loop)")


def test_subroutine_path_errors_name_the_line(tmp_path):
    machine = ini(tmp_path, "[RS274NGC]\nMAX_EXECUTED_LINES = 5\nSUBROUTINE_PATH = nosuch\n")
    with pytest.raises(ConfigError) as info:
        options_from_ini(machine)
    assert str(info.value) == (f"{machine.path}:3: [RS274NGC]SUBROUTINE_PATH: 'nosuch' is not "
                               f"a folder ({tmp_path / 'nosuch'})")
    for k in range(11):
        (tmp_path / f"d{k}").mkdir()
    machine = ini(tmp_path, "[RS274NGC]\nSUBROUTINE_PATH = " + ":".join(f"d{k}" for k in range(11)))
    with pytest.raises(ConfigError) as info:
        options_from_ini(machine)
    assert str(info.value) == (f"{machine.path}:2: [RS274NGC]SUBROUTINE_PATH has 11 folders, "
                               "more than the 10 LinuxCNC reads")
    machine = ini(tmp_path, "[RS274NGC]\nSUBROUTINE_PATH = " + ":".join(f"d{k}" for k in range(10)))
    assert len(options_from_ini(machine)["search_path"]) == 10


@pytest.mark.linuxcnc("rs274")
def test_subroutine_path_is_resolved_as_linuxcnc_does(tmp_path):
    """LinuxCNC runs in its INI's folder: rs274 given the INI and run there finds the
    same subroutine as deltakins with options_from_ini, from anywhere."""
    config = tmp_path / "config"
    (config / "subs").mkdir(parents=True)
    write(config / "subs", "o<x> sub\nG0 X5\no<x> endsub\n", "x.ngc")
    text = "[RS274NGC]\nSUBROUTINE_PATH = subs\n"
    machine = ini(config, text)
    prog = write(tmp_path, "G21\no<x> call\nM2\n")
    proc = subprocess.run(["rs274", "-i", machine.path, "-g", str(prog)], cwd=config,
                          capture_output=True, text=True, timeout=60, stdin=subprocess.DEVNULL)
    theirs = [raw.split(None, 2)[2] for raw in proc.stdout.splitlines() if "TRAVERSE" in raw]
    ours = [raw.split(None, 2)[2] for raw in rs274_lines(interpret(prog, **options_from_ini(machine)))
            if "TRAVERSE" in raw]
    assert theirs == ours == ["STRAIGHT_TRAVERSE(5.0000, 0.0000, 0.0000, 0.0000, 0.0000, 0.0000)"]


# -- 7. control characters in messages ---------------------------------------------------

CONTROLS = [
    (b"G1 X1 \x1b[31m", "Bad character '\\x1b' used"),
    (b"G1 X1 \x9b31m", "Bad character '\\x9b' used"),
    (b"G1 X1 \x7f", "Bad character '\\x7f' used"),
    (b"G1 X#<a\x07b>", "Named parameter #<a\\x07b> not defined"),
    (b"o<e\x1b]2pwned\x07> call", "EOF in file:{folder}/p.ngc seeking o-word: "
                                  "o<e\\x1b]2pwned\\x07> from line: 2"),
    (b"o<q\x01> endwhile", "2: undefined O-word label: 'o<q\\x01> endwhile'"),
]


@pytest.mark.parametrize("line, message", CONTROLS, ids=range(len(CONTROLS)))
def test_control_characters_in_messages_are_escaped(tmp_path, line, message):
    path = write(tmp_path, b"G21 F100\n" + line + b"\nM2\n")
    expected = f"{path}:2: {message.format(folder=tmp_path)}"
    assert error_of(path) == expected
    proc = canon(str(path))
    assert proc.returncode == 2 and proc.stderr == expected + "\n"
    assert not re.search(r"[\x00-\x09\x0b-\x1f\x7f-\x9f]", proc.stderr)


def test_control_characters_in_a_file_name_are_escaped(tmp_path):
    path = write(tmp_path, "G21\nG0 Q1\nM2\n", "a\x1b[2Jb.ngc")
    commands, error = run(path)
    assert error.file == str(path)  # the path itself, for programs
    assert str(error) == (f"{tmp_path}/a\\x1b[2Jb.ngc:2: Q word with no G5, G10, G64, G73, G76, "
                          "G83, M19, M66, M67, M68 or user M code that uses it")



def test_control_characters_in_canon_output_are_escaped(tmp_path):
    # a comment's, a message's and a PRINT's control characters reach stdout as \xNN (a
    # tab as a tab), each kind on lines of its own, on every line of a long output
    kinds = [b"\x1b[31m", b"\x85", b"\x7f", b"\x0b", b"\x00", b"\tend"]
    body = b"".join(b"G1 X%d (MSG, m%d %s)\n" % (k, k, kinds[k % len(kinds)])
                    for k in range(6000))
    path = write(tmp_path, b"G21 F100\n" + body + b"(PRINT, p\x1fq)\nM2\n")
    proc = canon(str(path))
    assert proc.returncode == 0, proc.stderr
    assert not re.search(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]", proc.stdout)
    for shown in ("\\x1b[31m", "\\x85", "\\x7f", "\\x0b", "\\x00", "\tend"):
        assert proc.stdout.count(shown + '")') == 1000, shown
    assert "p\\x1fq\n" in proc.stdout and proc.stdout.count("STRAIGHT_FEED(") == 6000

# -- 8. random hostile programs ------------------------------------------------------------

CORPUS = sorted((ROOT / "tests" / "gcode" / "good").glob("*.ngc"))
HOSTILE = st.sampled_from([
    "o1 while [1]\n", "o1 endwhile\n", "o2 do\n", "o2 while [1]\n", "o3 repeat [1000000000]\n",
    "o3 endrepeat\n", "o4 if [1]\n", "o4 endif\n", "o1 continue\n", "o2 break\n",
    "o<r> sub\no<r> call\no<r> endsub\no<r> call\n", "G91\n", "G90\n", "G20\n", "G21\n", "G93\n",
    "G94\n", "G1 X[10**307*9] F100\n", "G0 X[-10**307*9]\n", "G92 X[10**307*9]\n", "G28.1\n",
    "G28\n", "G2 X0.002 Y0 R0 F10\n", "G2 X1 Y0 I[10**300] J0 F1\n", "#1=[EXP[709]*100]\n",
    "#2=[10**400]\n", "#3=[0/0]\n", "#4=SQRT[-1]\n", "#5=LN[0]\n", "#6=[[-2]**0.5]\n",
    "#7=EXP[709]\n", "G1 X#7 F#7\n", "G4 P#7\n", "S#7\n", "M66 P0 L0 Q#7\n",
    "G10 L2 P1 X#7 R#7\n", "G0 X#5161 Y#5211\n", "G1 X1" + "0" * 250 + "\n",
    "G0 X1" + "0" * 300 + "\n", "G93 G1 X40 F0\n", "G93 G1 X[10**307*9] F[10**307*9]\n",
    "o<x\x1b> call\n", "o</etc/x> call\n", "G0 X1\x00\n", "#<_x>=[10**307*9 + 10**307*9]\n",
])


@st.composite
def hostile_programs(draw):
    text = draw(st.sampled_from(CORPUS)).read_text()
    lines = text.split("\n")
    for _ in range(draw(st.integers(1, 8))):
        k = draw(st.integers(0, len(lines)))
        piece = draw(st.one_of(HOSTILE, st.text(st.sampled_from(list(
            "GXYZIJKRFPQ0123456789.-+#[]* \n")), max_size=20)))
        lines.insert(k, piece.rstrip("\n"))
    return "\n".join(lines)


@settings(max_examples=250, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(hostile_programs(), st.booleans())
def test_hostile_programs_give_finite_commands_or_a_gcode_error(tmp_path, text, fast):
    path = write(tmp_path, text)
    t0 = time.perf_counter()
    try:
        for c in Interpreter(path, max_lines=3000, fast=fast).run():
            for a in c.args:
                if isinstance(a, float):
                    assert math.isfinite(a), c
            assert c.file and c.line >= 0
    except GCodeError as exc:
        assert str(exc).startswith(f"{exc.file}:") and exc.message
        assert not re.search(r"[\x00-\x1f\x7f-\x9f]", str(exc))
    assert time.perf_counter() - t0 < 5


# -- comments (c20-comments): DEBUG/PRINT/MSG text and #<_abs_*>, which comments give a
# -- COMMENT (none on an O-word line), FINISH at a closing %, (ABORT,), refused by name --
#
# The text of a comment is expanded as LinuxCNC expands it whatever the parameter's
# number (digits beyond an int wrap as C's atoi wraps them), value (too long for
# LinuxCNC's 30-character buffer: ######) or name; a line is at most 252 characters,
# so a comment's text is bounded; an ABORT stops a loop at once, PRINT in a runaway recursion
# ends at the recursion limit.

COMMENT_TEXTS = [
    "(DEBUG, #4294967297 #4294967298 #18446744073709551617 #9223372036854775807)",
    "(DEBUG, #" + "9" * 120 + " #" + "0" * 100 + "1)",
    "(DEBUG, #-1 #+1 #.5 #1.5 #[1] ## #<> #< > #<_> #<" + "a" * 180 + ">)",
    "(DEBUG, big #<big> %d#<big> %.9f#<big> neg %d#<neg> %d#<fits> tiny %.9f#<tiny>)",
    "(DEBUG, %.0f#1 %.9f#1 %.10f#1 %.f#1 %..4f#1 %%d#1 %d%f#1 %)",
]


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("comment", COMMENT_TEXTS, ids=range(len(COMMENT_TEXTS)))
def test_comment_text_of_out_of_range_parameters_is_rs274s(tmp_path, comment):
    path = write(tmp_path, "#1=2.5\n#2=-7\n#<big>=[10**300]\n#<neg>=[-10**28]\n"
                           f"#<fits>=[-10**27]\n#<tiny>=[10**-300]\n{comment}\nM2\n")
    ref = run_rs274(path)
    assert ref.error is None, ref.error
    ours, error = run(path)
    assert error is None, error
    assert ([c.args[0] for c in ours if c.name == "MESSAGE"]
            == [a[0][1:-1] for n, a in ref.calls if n == "MESSAGE"])


def test_a_line_full_of_parameters_expands_within_bounds(tmp_path):
    # 125 parameters of 29 characters each: some 3.6 kB of text, at once
    comment = "(PRINT," + "#1" * 122 + ")"
    path = write(tmp_path, f"#1=[10**21]\n{comment}\n(ABORT,{'%d#1' * 58})\nM2\n")
    t0 = time.perf_counter()
    commands, error = run(path)
    assert time.perf_counter() - t0 < 1
    assert commands[-1].args[0] == "1000000000000000000000.000000" * 122
    assert error.line == 3 and error.message == "1000000000000000000000" * 58


def test_abort_stops_an_endless_loop_and_a_runaway_recursion(tmp_path):
    loop = write(tmp_path, "#1=0\no1 while [1]\n#1=[#1+1]\no2 if [#1 GT 3]\n"
                           "(ABORT, pass #1 %d#1)\no2 endif\no1 endwhile\nM2\n", "loop.ngc")
    assert error_of(loop) == f"{loop}:5: pass 4.000000 4"
    deep = write(tmp_path, "o<r> sub\n(PRINT, level #<_call_level>)\no<r> call\no<r> endsub\n"
                           "o<r> call\nM2\n", "deep.ngc")
    commands, error = run(deep)
    assert error is not None and "(ABORT" not in str(error)
    assert len([c for c in commands if c.name == "PRINT"]) <= 20


def test_abort_text_control_characters_are_escaped(tmp_path):
    path = write(tmp_path, "G0 X1\n(ABORT, a\tb\x1b[31m red\x7f #<_x>)\nM2\n")
    assert error_of(path) == f"{path}:2: a\\x09b\\x1b[31m red\\x7f 1.000000"


@pytest.mark.parametrize("comment", ["(MSG, x)", "(ABORT, not read)", "(LOGOPEN, /x)",
                                     "(PY, import os)", "(DEBUG, #<open)"])
def test_a_comment_on_an_oword_line_is_not_read(tmp_path, comment):
    path = write(tmp_path, f"o1 sub {comment}\nG0 X1\no1 endsub {comment}\n"
                           f"o1 call {comment}\no2 if [1] {comment}\no2 endif\nM2\n")
    commands, error = run(path)
    assert error is None and [c.name for c in commands if c.name in (
        "MESSAGE", "COMMENT", "PRINT")] == []


def test_abs_position_that_overflows(tmp_path):
    # a position and an offset near the double's limit: #<_abs_x> is inf; DEBUG text
    # prints it as rs274 does, reading it into a parameter is refused at that line
    # (rs274 too: "Calculation resulted in 'infinity'")
    path = write(tmp_path, "G10 L2 P1 X[10**308*1.5]\nG0 X[10**308*1.5]\n"
                           "(DEBUG, %d#<_abs_x> #<_abs_y>)\n#1=#<_abs_x>\nG0 X#1\nM2\n")
    commands, error = run(path)
    assert [c.args[0] for c in commands if c.name == "MESSAGE"] == [" inf 0"]
    assert (error.line, error.message) == (4, "Calculation resulted in 'infinity'")


def test_a_percent_program_ends_with_finish_once_and_an_endless_one_is_bounded(tmp_path):
    ended = write(tmp_path, "%\nG0 X1\n%\n%\nG0 X2\n", "ended.ngc")
    commands, error = run(ended)
    names = [c.name for c in commands if c.name != "ON_RESET"]
    assert error is None and names[-2:] == ["STRAIGHT_TRAVERSE", "FINISH"]
    assert names.count("FINISH") == 1
    assert [c.args[0] for c in commands if c.name == "STRAIGHT_TRAVERSE"] == [1.0]
    looping = write(tmp_path, "%\no1 while [1]\nG0 X1 (PRINT, #5420)\no1 endwhile\n%\n",
                    "endless.ngc")
    commands, error = run(looping, max_lines=500)
    assert "FINISH" not in [c.name for c in commands] and error.message == endless(500)


# -- 9. Fanuc-style subprograms (M98/M99), computed call numbers, EXISTS of numbered ----
# --    parameters, returned values, a sub line in a call ---------------------------------
#
# Each refused as LinuxCNC 2.9's rs274 refuses it (checked against it when installed):
# (lines after "G21 F100", the error's line, its message).  Numbers beyond a C int are
# its lowest, -2147483648, as LinuxCNC converts them (a P or an o[...] of 10**20 names
# o<-2147483648>, an L of 2**31 is "Negative l word used").

FANUC_REFUSED = [
    ("M98", 2, "Found 'm98' code with no P-word"),
    ("M98 P[10**400]", 2, INF),
    ("M98 P[0/0]", 2, "Attempt to divide by zero"),
    ("M98 P7.5", 2, "Non integer value for integer"),
    ("M98 P7 L[10**400]\nM2\nO7\nM99", 2, INF),
    ("M98 P7 L-1\nM2\nO7\nM99", 2, "Negative l word used"),
    ("M98 P7 L0.5\nM2\nO7\nM99", 2, "Non integer value for integer"),
    ("M98 P7 L[2**31]\nM2\nO7\nM99", 2, "Negative l word used"),
    ("M98 P[10**20]", 2, "EOF in file:{path} seeking o-word: o<-2147483648> from line: 2"),
    ("M98 P[-10**20]", 2, "EOF in file:{path} seeking o-word: o<-2147483648> from line: 2"),
    ("M98 P7", 2, "EOF in file:{path} seeking o-word: o<7> from line: 2"),
    # the subprogram before the call is not found: LinuxCNC looks after it
    ("o1 if [0]\nO7\nM99\no1 endif\nM98 P7", 6,
     "EOF in file:{path} seeking o-word: o<7> from line: 6"),
    ("M98 P7 X1\nM2\nO7\nM99", 2, "Cannot use axis values without a g code that uses them"),
    ("G0 X1 M98 P7\nM2\nO7\nM99", 2, "Unknown m code used: M98"),
    ("M98 P7\nM2\nO7\nM98 P7 (for ever)\nM99", 5, "Too many subroutine levels"),
    ("M98 P7\nM2\no7 sub\no7 endsub", 4,
     "'O.... sub' subroutine must be called with 'O.... call'"),
    ("o7 call\nM2\nO7\nM99", 4, "Fanuc 'O....' subroutine must be called with 'M98'"),
    ("M98 P7\nM2\nO7\no7 endsub", 5, "Fanuc 'O....' subroutine definition must end with 'M99'"),
    ("o7 call\nM2\no7 sub\nM99\no7 endsub", 5,
     "'O.... endsub' or 'O.... return' must follow 'O.... sub' subroutine definition"),
    ("M98 P7\nM2\nO7\nG0 X1 M99", 5, "Bug:  Reached convert_stop() from M99 as subprogram return"),
    ("o1 sub\nO2\no1 endsub", 3, "Nested subroutine definition"),
    ("O7 G0 X1", 2, "Unknown control command in o word"),
    # an M98 L0 enters the call's level, calls nothing and never leaves it (LinuxCNC's)
    ("M98 P7 L0\n" * 9 + "M98 P7 L0 (the tenth)", 11, "Too many subroutine levels"),
    # computed call numbers
    ("o[10**400] call", 2, INF),
    ("o[1/0] call", 2, "Attempt to divide by zero"),
    ("o[0.5] call", 2, "Non integer value for integer"),
    ("o#5602 call", 2, "Parameter number out of range"),
    ("o[10**20] call", 2, "EOF in file:{path} seeking o-word: o<-2147483648> from line: 2"),
    # a computed label is read where the line is skipped past, as LinuxCNC reads it
    ("o[1/0] if [1]\no1 endif", 2, "Attempt to divide by zero"),
    ("o1 if [0]\no[1/0] endif\no1 endif", 3, "Attempt to divide by zero"),
    ("o1 while [0]\no[10**400] endwhile\no1 endwhile", 3, INF),
    ("o1 sub\no[1/0] endsub\no1 endsub", 3, "Attempt to divide by zero"),
    # EXISTS of a numbered parameter: its number is read as any
    ("#1 = [EXISTS[#[10**400]]]", 2, INF),
    ("#1 = [EXISTS[#1.5]]", 2, "Non integer value for integer"),
    ("#1 = [EXISTS[#[1/0]]]", 2, "Attempt to divide by zero"),
]


#: the refused lines above, each with its line and LinuxCNC's message (``{path}``: the
#: program's); OWORD_EXPRESSIONS, deltakins' own words, are not compared with rs274
REFUSED = EXPRESSIONS + OWORD_EXPRESSIONS + FANUC_REFUSED
AS_RS274 = EXPRESSIONS + FANUC_REFUSED


@pytest.mark.parametrize("lines, line, message", REFUSED, ids=[c[0] for c in REFUSED])
@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_a_calculation_that_is_not_finite_or_a_call_deltakins_has_not_is_refused(
        tmp_path, lines, line, message, fast):
    path = numbers_program(tmp_path, lines)
    assert error_of(path, fast=fast) == f"{path}:{line}: {message.format(path=path)}"


@pytest.mark.linuxcnc("rs274")
@pytest.mark.parametrize("lines, line, message", AS_RS274, ids=[c[0] for c in AS_RS274])
def test_rs274_refuses_them_the_same_way(tmp_path, lines, line, message):
    path = numbers_program(tmp_path, lines)
    ref = run_rs274(path, cwd=tmp_path)
    assert (ref.error, ref.error_line) == (message.format(path=path.resolve()), line)


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_an_endless_m98_loop_stops_at_the_executed_lines_limit(tmp_path, fast):
    """M98 L2147483647: the subprogram runs until the executed-lines limit, at the line
    the (limit+1)-th is, quickly and in constant memory."""
    path = numbers_program(tmp_path, "M98 P7 L2147483647\nM2\nO7\nG1 X1\nG1 X2\nM99")
    t0 = time.perf_counter()
    commands, error = run(path, fast=fast, max_lines=3001)
    assert time.perf_counter() - t0 < 10
    assert error is not None and error.message == endless(3001)
    # line 1, then (M98, O7 G1 G1 M99... ) a turn of 4 lines: M98 2, G1 5, G1 6, M99 7
    assert error.line in (2, 5, 6, 7)
    moves = [c for c in commands if c.name == "STRAIGHT_FEED"]
    assert 1400 <= len(moves) <= 1500


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_m99_first_on_its_line_in_the_main_program_ends_it(tmp_path, fast):
    """M99 in the main program is its end (rs274's, as M2): never a loop."""
    path = numbers_program(tmp_path, "G1 X1\nM99\nG1 X2")
    commands, error = run(path, fast=fast)
    assert error is None
    assert [c.args[0] for c in commands if c.name == "STRAIGHT_FEED"] == [1.0]
    assert commands[-3].name == "PROGRAM_END"


def fanuc_tree(tmp_path):
    """A program calling an O-word sub whose file defines a sub inside it, then that inner
    sub; an M98 of a subprogram in its own file 123.ngc."""
    write(tmp_path, "o<outer> sub\nG1 X#1\no<inner> sub\nG1 Y#1\no<inner> endsub\n"
                    "G1 X-100\no<outer> endsub\n", "outer.ngc")
    write(tmp_path, "O123\nG1 Z-1\nM98 P124\nM99\nO124\nG1 Z-2\nM99\n", "123.ngc")
    return (write(tmp_path, "G21 F100\no<outer> call [5]\nM98 P123 L2\no<inner> call\nM2\n"),
            write(tmp_path, "G21 F100\nM98 P123 L2\nM2\n", "q.ngc"))


def test_a_sub_inside_a_sub_file_is_no_definition(tmp_path):
    """In a call, LinuxCNC passes a sub line (the inner sub's lines run, its endsub
    returns from the call) and defines nothing: the inner sub called later is looked
    for to the end of the program, and not found."""
    main, _ = fanuc_tree(tmp_path)
    commands, error = run(main)
    assert str(error) == (f"{main}:4: EOF in file:{main} seeking o-word: o<inner> from line: 4")
    moves = [c.args[:3] for c in commands if c.name == "STRAIGHT_FEED"]
    assert moves[:2] == [(5.0, 0.0, 0.0), (5.0, 5.0, 0.0)]  # never X-100
    assert [m[2] for m in moves[2:]] == [-1.0, -2.0, -1.0, -2.0]  # 123.ngc twice, and 124


def test_an_m98_subprogram_file_is_read_from_the_program_folder(tmp_path):
    _, program = fanuc_tree(tmp_path)
    commands, error = run(program)
    assert error is None
    assert [c.args[2] for c in commands if c.name == "STRAIGHT_FEED"] == [-1.0, -2.0, -1.0, -2.0]


@pytest.mark.linuxcnc("rs274")
def test_rs274_reads_the_sub_files_the_same_way(tmp_path):
    main, program = fanuc_tree(tmp_path)
    ref = run_rs274(main, cwd=tmp_path)
    assert (ref.error, ref.error_line) == (
        f"EOF in file:{main.resolve()} seeking o-word: o<inner> from line: 4", 4)
    ours = list(rs274_lines(interpret(program, machine_units="in", search_path=[str(tmp_path)])))
    theirs = run_rs274(program, cwd=tmp_path).stdout.splitlines()
    assert ours == theirs


FANUC_PIECES = st.sampled_from([
    "M98 P7\n", "M98 P7 L2147483647\n", "M98 P7 L0\n", "M98 P8 L3\n", "M99\n", "O7\n", "O8\n",
    "G1 X1 F100 M99\n", "M98 P[10**20]\n", "M98 P#7 L#7\n", "o#7 call\n", "o[7] call\n",
    "o[10**400] call\n", "#1=[EXISTS[#7]]\n", "o7 sub\n", "o7 endsub [10**400]\n",
    "o7 return [#1]\n", "o7 endsub\n", "o#7 if [1]\n", "o[7] endif\n", "o[#7] while [1]\n",
    "o7 endwhile\n", "o[1/0] endif\n",
])


@settings(max_examples=150, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(st.lists(FANUC_PIECES, min_size=1, max_size=14), st.booleans())
def test_random_fanuc_subprograms_end_or_give_a_gcode_error(tmp_path, pieces, fast):
    """Any mix of M98, M99, bare O lines and computed calls: finite commands and an end,
    or a GCodeError at one of the program's lines, within the limits: no traceback."""
    text = "G21 F100\n" + "".join(pieces) + "M2\n"
    path = write(tmp_path, text)
    t0 = time.perf_counter()
    try:
        for c in Interpreter(path, max_lines=3000, fast=fast).run():
            for a in c.args:
                if isinstance(a, float):
                    assert math.isfinite(a), c
    except GCodeError as exc:
        assert exc.file == str(path) and 1 <= exc.line <= text.count("\n"), str(exc)
    assert time.perf_counter() - t0 < 5


# -- c20-geometry: G10 L20 under rotation and G92, the arc tolerances, G52 --------------

ARC_EDGES = [  # (program, accepted): each just inside or just outside LinuxCNC 2.9's limits
    ("G21\nG2 X200.1001 I100", True), ("G21\nG2 X200.1002 I100", False),
    ("G21\nG2 X2.0282 I1", True), ("G21\nG2 X2.0283 I1", False),
    ("G20\nG2 X2.0028 I1", True), ("G20\nG2 X2.0029 I1", False),
    ("G20\nG2 X20.01 I10", True), ("G20\nG2 X20.0101 I10", False),
    ("G21\nG2 X0.0026 I0.0013", True), ("G21\nG2 X0.0024 I0.0012", False),
    ("G20\nG2 X0.0001 I0.00005", True), ("G20\nG2 X0.00008 I0.00004", False),
    ("G21\nG2 X2.0025 R1", True), ("G21\nG2 X2.0026 R1", False),
    ("G21\nG2 X10002.8284 I5000", True), ("G21\nG2 X10002.8285 I5000", False),
    ("G20\nG2 X1000.2828 I500", True), ("G20\nG2 X1000.2829 I500", False),
]


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
@pytest.mark.parametrize("body,accepted", ARC_EDGES)
def test_arc_tolerances_are_linuxcncs_on_both_paths(tmp_path, body, accepted, fast):
    # the C fast path hands an arc past its own (smaller) limit to the interpreter: the
    # two decide alike, at LinuxCNC's edges
    path = write(tmp_path, f"G90 F100\nG0 X0 Y0\n{body}\nM2\n")
    commands, error = run(path, fast=fast)
    assert (error is None) == accepted, error
    if accepted:
        assert [c.name for c in commands].count("ARC_FEED") == 1


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
@pytest.mark.parametrize("words", ["I#1 J#1", "I[0-#1] J#1", "I#1 J[0-#1] X[0-#1]"])
def test_arc_radii_that_overflow_give_finite_commands_or_an_error(tmp_path, words, fast):
    # radii past the largest double (inf - inf: no mismatch to compare) as rs274 takes them
    path = write(tmp_path, f"G21 G90 F100\n#1=[1.7*10**308]\nG2 X0.001 {words}\nM2\n")
    commands, error = run(path, fast=fast)
    assert error is None or str(error).startswith(f"{path}:3:")
    for c in commands:
        assert all(math.isfinite(a) for a in c.args if isinstance(a, float)), c.text()


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
@pytest.mark.parametrize("lines", [
    "G52 X#1\nG52 X[0-#1]\nG0 X0",            # the shift of the point overflows
    "G52 X#1 Y#1\nG92 X[0-#1]\nG0 X0",        # G92 on G52's offsets overflows
    "G52 Z#1\nG53 G0 Z[0-#1]",                # G53 less the offsets
    "G10 L2 P1 R45 X#1\nG10 L20 P1 X[0-#1] Y#1",
    "G10 L2 P1 R[#1]\nG10 L20 P1 X#1",        # a huge rotation: cos and sin of it
    "G52 X#1\nG10 L2 P0 R30 X[0-#1]\nG0 X0",
    "G20\nG52 X#1\nG21\nG0 X0",               # in mm the offset is past the largest double
])
def test_g52_and_g10_out_of_range_give_finite_commands_or_an_error(tmp_path, lines, fast):
    path = write(tmp_path, f"G21 G90 F100\n#1=[1.7*10**308]\n{lines}\nM2\n")
    commands, error = run(path, fast=fast)
    if error is not None:
        assert str(error).startswith(f"{path}:") and error.line >= 3, str(error)
    for c in commands:
        assert all(math.isfinite(a) for a in c.args if isinstance(a, float)), c.text()


def test_g52_in_a_loop_stays_bounded(tmp_path):
    # G52 on every turn of an endless loop: the executed-line limit stops it
    path = write(tmp_path, "G21\no1 while [1]\nG52 X[#5211 + 1]\no1 endwhile\nM2\n")
    commands, error = run(path, max_lines=5000)
    assert error is not None and endless(5000) in str(error)


@pytest.mark.parametrize("fast", [True, False], ids=["fast", "python"])
def test_g10_l20_under_rotation_sets_both_offsets_from_one_axis(tmp_path, fast):
    # the reported case: G10 L20 X alone, its system rotated, moves the Y offset too
    path = write(tmp_path, "G21 G90\nG0 X1 Y0\nG10 L2 P1 R45\nG10 L20 P1 X0 Y0\n"
                           "G0 X0 Y0\nG10 L20 P1 X2\nM2\n")
    commands, error = run(path, fast=fast)
    assert error is None
    g5x = [c.args for c in commands if c.name == "SET_G5X_OFFSET"]
    assert [round(v, 4) for v in g5x[-1][1:3]] == [-0.4142, -1.4142]


# -- a block skipped to the program's closing % -----------------------------------------

@pytest.mark.parametrize("opening", ["o1 sub", "o<lift> if [0]", "o7 while [0]"])
def test_a_block_skipped_past_many_percent_signs_stops_at_the_closing_one(tmp_path, opening):
    """A block without its end in a long program: the error is at the closing %
    (not at a % inside a comment, not at the end of the file), in bounded time."""
    body = "G0 X1 (100 %)\n" * 200_000
    path = tmp_path / "p.ngc"
    path.write_text(f"%\nG21\n{opening}\n{body}%\n" + "G0 X2\n%\n" * 1000)
    t0 = time.perf_counter()
    err = error_of(path)
    assert time.perf_counter() - t0 < 20
    assert err.startswith(f"{path}:200004: Failed to find sub 'O"), err
