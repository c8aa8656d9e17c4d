"""Compiled lines: a line that runs again and again (a loop's body, a subroutine) is read
once into Python code, and its later runs execute that code instead of reading its text.

What a line compiles to, by what it holds:

* parameter settings only (``#1 = [#2 + 1]``, ``#<i> = ...``; numbered 1-5160, named
  locals and globals that are not the interpreter's own): a function that reads and
  computes every value, then stores them all (the RS274/NGC rule: settings take effect
  after the line); a run of such lines (at most MAX_RUN) is one function, line by line;
* an O-word line of control flow (if/elseif/else/endif, while/endwhile, do/while,
  repeat/endrepeat, break/continue, call, return/endsub) with no comment: its condition
  or arguments as a function, and where it jumps (the lines its label's other keywords
  are on, found once in the file's index) kept with it;
* a plain move (G0 or G1, or the modal one, and axis words X Y Z A B C, nothing else):
  its values as a function, the move made here (while the modal state makes it a plain
  move: else as the next kind);
* any other line: a function that makes the :class:`~.reader.Block` the reader would,
  executed by the interpreter's own ``_block``.

A run of such lines executes in one loop (:func:`run_lines`, a generator in the
interpreter's loop, yielding the commands they emit) until a line without a compiled
form, one that cannot go on, the program's end or an M66 wait.  Nothing here raises a
program error or holds a message: a compiled function only computes (any exception it
raises, a division by zero, an unknown parameter, a calculation that is not finite, an
out-of-range argument, means "this line the old way"), its effects come after all of it
has been computed, and control flow that finds nothing to match (an endwhile with no
while...) changes nothing either: in all those cases the line is handed back to the
interpreter, which reads and runs it from its text and so raises the error, with its
message, at its line.  A block's execution is the interpreter's own, errors included.

A line is compiled on its COMPILE_AT-th run (a line that runs a few times is read as
before), and checked when compiled: its code and the reader, given the same made-up
parameter values, must give the same block (words, codes, settings, O-word, condition
and argument values); a line where they differ, or that the reader refuses, is not
compiled.  The grammar here is the reader's (reader.LineReader), building trees.
"""
from __future__ import annotations

import math
import zlib
from typing import Any, Dict, List, Optional, Tuple

from .. import limits
from .canon import Canon
from .errors import ProgramError
from .interp_source import COMPUTED
from .reader import (_LETTERS, _NUMBER_START, FUNCTIONS, MAX_LINE, TOLERANCE_EQUAL, Block,
                     LineReader, OWord, _atan2d, _cosd, _is_integer, _power, _sind, _tand,
                     parameter_number, split_comments, store_word, unary)

# line kinds
# (in the order the runner tests for them; from CALL on, a line changes more than its
# frame's place and the parameters)
ASSIGN, WHILE, ENDWHILE, ENDREPEAT, REPEAT, IF, ENDIF, ELSE, DO, BREAK, CONTINUE, \
    CALL, RETURN, MOVE, BLOCK = range(15)
_KIND_OF = {"if": IF, "elseif": ELSE, "else": ELSE, "endif": ENDIF, "do": DO,
            "while": WHILE, "endwhile": ENDWHILE, "repeat": REPEAT, "endrepeat": ENDREPEAT,
            "break": BREAK, "continue": CONTINUE, "call": CALL, "return": RETURN,
            "endsub": RETURN}

_IF, _DO, _WHILE, _REPEAT, _LOOPS = ("if",), ("do",), ("while",), ("repeat",), ("while", "do")
#: numbered parameters a compiled line reads and sets in the table directly: below the
#: interpreter's own (#5161 on: coordinate systems, positions), always plain numbers
_PLAIN_NUMBERED = range(1, 5161)


class _Reject(Exception):
    """The line is not compiled (the reader reads it, and says what is wrong with it)."""


class _Fallback(Exception):
    """A compiled line cannot go on: the interpreter runs it from its text."""


class _NotCompiled:
    """A line that has no compiled form (a line not yet compiled: how often it ran)."""


_NOT = _NotCompiled()


class _Line:
    __slots__ = ("kind", "index", "next", "here", "fn", "label", "end", "ends", "chain",
                 "axes", "motion", "n", "block_fn", "count", "offsets")

    def __init__(self, kind: int, index: int, offset: int, nxt: int, fn=None, label=""):
        self.kind, self.index, self.next, self.fn, self.label = kind, index, nxt, fn, label
        self.here = (index, offset)
        self.end: Optional[Tuple[int, int]] = None  # (line index, offset) to go on at
        self.ends: Dict[str, Optional[Tuple[int, int, int, int]]] = {}
        self.chain: List[Any] = []
        # a plain move (MOVE): the axes its values are for, its G code (None: the modal
        # one), its N, and the line as a block (when it is not a plain move after all)
        self.axes: Tuple[int, ...] = ()
        self.motion: Optional[int] = None
        self.n: Optional[int] = None
        self.block_fn = None
        # settings lines run as one (ASSIGN): how many, where each starts and the next
        self.count = 1
        self.offsets: Tuple[int, ...] = ()


# -- reading a line into a tree ---------------------------------------------------------
#
# The reader's own grammar (reader.LineReader: its numbers, names, operators, O-word
# lines and conditions), building expressions instead of computing them.  Anything it
# refuses (its errors) or that is not taken here is _Reject: that line is read by the
# reader.  Nodes: ("num", v) ("p", key) ("pc", node) ("sign", s, node)
# ("bin", op, a, b) ("br", node) ("fn", name, node) ("atan", a, b) ("exists", name).

class _Parser(LineReader):
    def __init__(self, s: str, letters: frozenset):
        super().__init__(_no_value, _no_value, letters)
        self.s, self.i = s, 0

    def line(self) -> dict:
        out = {"delete": False, "n": None, "o": None, "items": []}
        if self.peek() == "/":
            out["delete"] = True
            self.i += 1
        if self.peek() == "n":
            self.i += 1
            out["n"] = self.line_number()
        if self.peek() == "o":
            o = self.o_word()  # (a call's arguments: trees, from expression below)
            out["o"] = (o.name, o.keyword, o.args, o.expr_text)
            return out
        seen = set()
        while self.i < len(self.s):
            c = self.s[self.i]
            if c == "#":
                self.i += 1
                key = self.parameter_key()
                if self.peek() != "=":
                    raise _Reject()
                self.i += 1
                out["items"].append(("s", key, self.real_value()))
            elif c in self.letters:
                self.i += 1
                if c not in "gm":
                    if c in seen:
                        raise _Reject()
                    seen.add(c)
                out["items"].append(("w", c, self.real_value()))
            else:
                raise _Reject()
        return out

    def real_value(self):
        c = self.peek()
        if c == "[":
            return self.expression()
        if c == "#":
            self.i += 1
            key = self.parameter_key()
            return ("pc", key[1]) if isinstance(key, tuple) else ("p", key)
        if c in _LETTERS:
            return self.function()
        s = self.s
        if c in "+-" and self.i + 1 < len(s) and not _NUMBER_START(s[self.i + 1]):
            sign = 1.0
            while c in "+-" and self.i + 1 < len(s) and not _NUMBER_START(s[self.i + 1]):
                sign = -sign if c == "-" else sign
                self.i += 1
                c = self.peek()
            return ("sign", sign, self.real_value())
        return ("num", self.number())

    def parameter_key(self):
        """A name, a number, or ("pc", node): a number computed when the line runs."""
        if self.peek() == "<":
            return self.bracketed_name()
        node = self.real_value()
        if node[0] == "num":
            return parameter_number(node[1])
        return ("pc", node)

    def function(self):
        s = self.s
        name = self.spelled(FUNCTIONS)
        if self.peek() != "[":
            raise _Reject()
        if name == "exists":
            self.i += 1
            if not s.startswith("#<", self.i):
                raise _Reject()
            self.i += 1
            key = self.bracketed_name()
            if self.peek() != "]":
                raise _Reject()
            self.i += 1
            return ("exists", key)
        arg = self.expression()
        if name == "atan":
            if self.peek() != "/":
                raise _Reject()
            self.i += 1
            if self.peek() != "[":
                raise _Reject()
            return ("atan", arg, self.expression())
        return ("fn", name, arg)

    def spelled(self, names) -> str:
        """The first of ``names`` the text goes on with, read past."""
        for name in names:
            if self.s.startswith(name, self.i):
                self.i += len(name)
                return name
        raise _Reject()

    # the reader's expression, building a tree
    def combine(self, op, a, b):
        return ("bin", op, a, b)

    def bracketed(self, value):
        return ("br", value)

    def condition(self, text: str):
        """An O-word's condition or value: one bracketed expression and nothing else
        (the reader's evaluate, reading a tree)."""
        return self.evaluate(text)


def _no_value(key):
    raise _Reject()


# -- code --------------------------------------------------------------------------------

def _mod(a: float, b: float) -> float:
    """reader.binary's MOD (LinuxCNC's: the result has the sign of b), without its
    dispatch; a division by zero raises."""
    if b == 0.0:
        raise _Fallback()
    r = math.fmod(a, b) if a - a == 0.0 else math.nan
    return r + abs(b) if r < 0.0 else r


def _pow(a: float, b: float) -> float:
    """reader.binary's ** without its dispatch."""
    if a < 0.0 and not _is_integer(b):
        raise _Fallback()
    return _power(a, b)


_NAMESPACE = {"_F": _Fallback, "_unary": unary, "_atan2d": _atan2d,
              "_mod": _mod, "_pow": _pow, "_sind": _sind, "_cosd": _cosd, "_tand": _tand,
              "_pnum": parameter_number, "_store": store_word, "_Block": Block,
              "_OWord": OWord}
# reader.binary's operations as Python expressions (a division by zero raises
# ZeroDivisionError; MOD and ** through functions that raise where binary refuses)
_BINARY = {"+": "{a} + {b}", "-": "{a} - {b}", "*": "{a} * {b}", "/": "{a} / {b}",
           "mod": "_mod({a}, {b})", "**": "_pow({a}, {b})",
           "eq": "1.0 if abs({a} - {b}) < %r else 0.0" % TOLERANCE_EQUAL,
           "ne": "1.0 if abs({a} - {b}) >= %r else 0.0" % TOLERANCE_EQUAL,
           "gt": "1.0 if {a} > {b} else 0.0", "ge": "1.0 if {a} >= {b} else 0.0",
           "lt": "1.0 if {a} < {b} else 0.0", "le": "1.0 if {a} <= {b} else 0.0",
           "and": "1.0 if ({a} != 0.0 and {b} != 0.0) else 0.0",
           "or": "1.0 if ({a} != 0.0 or {b} != 0.0) else 0.0",
           "xor": "1.0 if (({a} != 0.0) != ({b} != 0.0)) else 0.0"}
_TRIG = {"sin": "_sind", "cos": "_cosd", "tan": "_tand"}


class _Code:
    """Python statements computing expression trees, into temporaries."""

    def __init__(self, special, line: int):
        self.lines: List[str] = []
        self.count = 0
        self.special = special  # name -> whether it is one of the interpreter's own
        self.line = line  # the line's number, for #<_line>
        self.consts: Dict[str, Any] = {}

    def tmp(self) -> str:
        self.count += 1
        return f"t{self.count}"

    def const(self, value) -> str:
        name = f"c{len(self.consts)}"
        self.consts[name] = value
        return name

    def add(self, line: str) -> None:
        self.lines.append(line)

    def check(self, t: str) -> None:
        self.add(f"if {t} - {t} != 0.0: raise _F")

    def read(self, key) -> str:
        t = self.tmp()
        if isinstance(key, int):
            if key in _PLAIN_NUMBERED:
                self.add(f"{t} = P.get({key}, 0.0)")
                self.check(t)
            else:
                self.add(f"{t} = I.get_param({key})")
        elif self.special(key):  # (#<_line> among them: the interpreter's line is set)
            self.add(f"I.line = {self.line}")
            self.add(f"{t} = I.get_param({self.const(key)})")
        else:
            self.add(f"{t} = {'G' if key.startswith('_') else 'L'}[{self.const(key)}]")
            self.check(t)
        return t

    def value(self, node) -> str:
        kind = node[0]
        if kind == "num":
            return f"({node[1]!r})"
        if kind == "p":
            return self.read(node[1])
        if kind == "pc":
            v = self.value(node[1])
            t = self.tmp()
            self.add(f"{t} = I.get_param(_pnum({v}))")
            return t
        if kind == "sign":
            v = self.value(node[2])
            t = self.tmp()
            self.add(f"{t} = {node[1]!r} * {v}")
            return t
        if kind == "br":
            v = self.value(node[1])
            self.check(v)
            return v
        if kind == "bin":
            op = node[1]
            a = self.value(node[2])
            b = self.value(node[3])
            t = self.tmp()
            self.add(f"{t} = " + _BINARY[op].format(a=a, b=b))
            return t
        if kind == "fn":
            v = self.value(node[2])
            t = self.tmp()
            if node[1] in _TRIG:  # (unary's sin, cos, tan: the C function, then finite)
                self.add(f"{t} = {_TRIG[node[1]]}({v})")
                self.check(t)
            else:
                self.add(f"{t} = _unary({node[1]!r}, {v})")
            return t
        if kind == "atan":
            a = self.value(node[1])
            b = self.value(node[2])
            t = self.tmp()
            self.add(f"{t} = _atan2d({a}, {b})")
            self.check(t)
            return t
        if kind == "exists":
            t = self.tmp()
            self.add(f"{t} = 1.0 if I.named_exists({self.const(node[1])}) else 0.0")
            return t
        raise _Reject()  # pragma: no cover

    def function(self):
        source = "def _f(P, L, G, I):\n" + "".join(f"    {line}\n" for line in self.lines
                                                   or ["pass"])
        namespace = dict(_NAMESPACE)
        namespace.update(self.consts)
        exec(compile(source, "<compiled G-code line>", "exec"), namespace)
        return namespace["_f"]


# -- the check against the reader -------------------------------------------------------

def _made_up(key) -> float:
    """A parameter's made-up value for the check: in (0.1, 0.9), different by key."""
    return 0.1 + 0.8 * (zlib.crc32(repr(key).encode()) % 9973) / 9973


class _MadeUpTable(dict):
    def get(self, key, default=None):
        return dict.get(self, key) if key in self else _made_up(key)


class _MadeUpScope(dict):
    def __missing__(self, key):
        return _made_up(key)


class _MadeUpInterp:
    def get_param(self, key):
        return _made_up(key)

    def named_exists(self, key):
        return True


def _same_block(a: Block, b: Block) -> bool:
    if (a.text, a.delete, a.n, list(a.words.items()), a.g, a.m, a.settings, a.comments) != \
            (b.text, b.delete, b.n, list(b.words.items()), b.g, b.m, b.settings, b.comments):
        return False
    if (a.o is None) != (b.o is None):
        return False
    return a.o is None or (a.o.name, a.o.keyword, a.o.args, a.o.expr_text) == \
        (b.o.name, b.o.keyword, b.o.args, b.o.expr_text)


# -- compiling a line -------------------------------------------------------------------

def _reader(interp) -> LineReader:
    return LineReader(_made_up, lambda name: True, interp.reader.letters)


def _special(interp):
    return lambda name: name.startswith("_") and interp._named_special(name) is not None


def _condition_fn(interp, text: str, line: int):
    """The compiled value of an O-word's condition, checked against the reader's; None
    where the reader would refuse it or it is not compiled."""
    try:
        node = _Parser("", interp.reader.letters).condition(text)
        code = _Code(_special(interp), line)
        code.add(f"return {code.value(node)}")
        fn = code.function()
        if fn(_MadeUpTable(), _MadeUpScope(), _MadeUpScope(), _MadeUpInterp()) != \
                _reader(interp).evaluate(text):
            return None
        return fn
    except Exception:
        return None


def _read(interp, raw: str):
    """(parsed line, comments) of a line, or _Reject."""
    if len(raw) > MAX_LINE or "%" in raw:
        raise _Reject()
    try:
        code, comments = split_comments(raw)
    except ProgramError:
        raise _Reject() from None
    return _Parser(code, interp.reader.letters).line(), comments


def _target(source, label: str, keywords, begin: int):
    """Where a jump to the next ``o<label> KEYWORD`` (from line index ``begin``) lands:
    (index, offset, after index, after offset, keyword), or None (no such line)."""
    found = source.find(label, keywords, begin)
    if found is None:
        return None
    index, offset, kw = found
    return index, offset, index + 1, source.after(offset), kw


def compile_line(interp, source, index: int, offset: int):
    """The compiled form of the line ``index`` (starting at ``offset``), or _NOT."""
    raw, nxt = source.line_at(offset)
    try:
        parsed, comments = _read(interp, raw)
        o = parsed["o"]
        if o is not None and not comments and not parsed["delete"] and o[1] != "sub":
            line = _control(interp, source, index, offset, nxt, o, raw)
            if line is not None:
                return line
        if _is_assign(interp, parsed, comments):
            return _assign(interp, source, index, offset, nxt, parsed, raw)
        line = _block(interp, index, offset, nxt, parsed, comments, raw)
        if o is None and not comments and not parsed["delete"]:
            return _move(interp, line, parsed, raw)
        return line
    except Exception:  # _Reject, or the check failed: the reader reads it
        return _NOT


def _is_assign(interp, parsed, comments) -> bool:
    """Settings only, of parameters a compiled line sets itself."""
    return (parsed["o"] is None and not comments and not parsed["delete"]
            and bool(parsed["items"]) and all(item[0] == "s" and _plain_key(interp, item[1])
                                              for item in parsed["items"]))


def _plain_key(interp, key) -> bool:
    if isinstance(key, int):
        return key in _PLAIN_NUMBERED
    return isinstance(key, str) and not _special(interp)(key)


def _store(key, code: _Code) -> str:
    if isinstance(key, int):
        return f"P[{key}]"
    return f"{'G' if key.startswith('_') else 'L'}[{code.const(key)}]"


#: the most settings lines run as one function
MAX_RUN = 16


def _assign(interp, source, index, offset, nxt, parsed, raw):
    """Settings lines, this one and those right after it (at most MAX_RUN): one function
    that runs them in order and returns how many it ran (fewer: the next one cannot)."""
    lines = [(index, offset, nxt, parsed, raw)]
    while len(lines) < MAX_RUN:
        at = lines[-1][2]
        if at >= len(source.data):
            break
        more, after = source.line_at(at)
        try:
            more_parsed, more_comments = _read(interp, more)
        except _Reject:
            break
        if not _is_assign(interp, more_parsed, more_comments):
            break
        lines.append((lines[-1][0] + 1, at, after, more_parsed, more))
    while lines:
        try:
            return _assign_run(interp, lines)
        except Exception:  # a line of the run is not compiled: the run ends before it
            if len(lines) == 1:
                raise
            lines = lines[:-1]
    raise _Reject()  # pragma: no cover


def _assign_run(interp, lines):
    special = _special(interp)
    code = _Code(special, lines[0][0] + 1)
    expected: Dict[Any, float] = {}
    for k, (index, offset, nxt, parsed, raw) in enumerate(lines):
        one = _Code(special, index + 1)
        one.consts = code.consts
        one.count = code.count
        values = [(key, one.value(node)) for _, key, node in parsed["items"]]
        for key, v in values:
            one.add(f"{_store(key, one)} = {v}")
        code.count = one.count
        code.add("try:")
        code.lines.extend("    " + line for line in one.lines)
        code.add("except Exception:")
        code.add(f"    return {k}")
        # the check: the reader, on the same made-up values as the code below
        block = LineReader(lambda key: expected[key] if key in expected else _made_up(key),
                           lambda name: True, interp.reader.letters).read(raw)
        if block.words or block.g or block.m or block.o is not None:
            raise _Reject()
        for key, value in block.settings:
            expected[key] = value
    code.add(f"return {len(lines)}")
    fn = code.function()
    table, local, glob = _MadeUpTable(), _MadeUpScope(), _MadeUpScope()
    if fn(table, local, glob, _MadeUpInterp()) != len(lines):
        raise _Reject()
    got = {**table, **local, **glob}
    if got != expected or len(table) + len(local) + len(glob) != len(got):
        raise _Reject()
    first = lines[0]
    line = _Line(ASSIGN, first[0], first[1], lines[-1][2], fn)
    line.count = len(lines)
    line.offsets = tuple(item[1] for item in lines) + (lines[-1][2],)
    return line


def _block(interp, index, offset, nxt, parsed, comments, raw):
    code = _Code(_special(interp), index + 1)
    code.add(f"b = _Block({code.const(raw)})")
    if parsed["delete"]:
        code.add("b.delete = True")
    if parsed["n"] is not None:
        code.add(f"b.n = {parsed['n']!r}")
    if comments:
        code.add(f"b.comments = list({code.const(tuple(comments))})")
    for what, key, node in parsed["items"]:
        if what == "w":
            code.add(f"_store(b, {key!r}, {code.value(node)})")
        else:
            if isinstance(key, tuple):
                k = code.tmp()
                code.add(f"{k} = _pnum({code.value(key[1])})")
            else:
                k = code.const(key)
            code.add(f"b.settings.append(({k}, {code.value(node)}))")
    o = parsed["o"]
    if o is not None:
        name, keyword, args, expr_text = o
        values = [code.value(node) for node in args]
        code.add(f"b.o = _OWord({code.const(name)}, {keyword!r}, [{', '.join(values)}], "
                 f"{code.const(expr_text)})")
    code.add("return b")
    fn = code.function()
    made = fn(_MadeUpTable(), _MadeUpScope(), _MadeUpScope(), _MadeUpInterp())
    if not _same_block(made, _reader(interp).read(raw)):
        raise _Reject()
    return _Line(BLOCK, index, offset, nxt, fn)


_AXES = "xyzabcuvw"  # LinuxCNC's axes in its order (the interpreter's AXES)
_MOVE_AXES = frozenset("xyzabc")


def _move(interp, line: _Line, parsed, raw) -> _Line:
    """A plain move: G0 or G1 (or neither: the modal motion) and axis words, nothing
    else: its axis values as a function, the line as a block kept for when it is not
    (G93, another motion mode, no feed, a result out of range)."""
    items = parsed["items"]
    g = [node for what, letter, node in items if letter == "g"]
    axes = [(letter, node) for what, letter, node in items if letter != "g"]
    if (len(g) > 1 or not axes or any(letter not in _MOVE_AXES or letter in interp.axes_off
                                      for letter, _ in axes)
            or (g and not (g[0][0] == "num" and g[0][1] in (0.0, 1.0)))):
        return line
    code = _Code(_special(interp), line.index + 1)
    code.add(f"return ({''.join(code.value(node) + ', ' for _, node in axes)})")
    fn = code.function()
    words = _reader(interp).read(raw).words
    if fn(_MadeUpTable(), _MadeUpScope(), _MadeUpScope(), _MadeUpInterp()) != \
            tuple(words[letter] for letter, _ in axes):
        return line
    move = _Line(MOVE, line.index, line.here[1], line.next, fn)
    move.axes = tuple(_AXES.index(letter) for letter, _ in axes)
    move.motion = None if not g else int(g[0][1]) * 10
    move.n = parsed["n"]
    move.block_fn = line.fn
    return move


def _control(interp, source, index, offset, nxt, o, raw) -> Optional[_Line]:
    """An O-word line of control flow, or None (made a block instead)."""
    name, keyword, args, expr_text = o
    if COMPUTED in source.owords:  # (its jumps may land on them: the interpreter's)
        return None
    block = _reader(interp).read(raw)
    if block.o is None or (block.o.name, block.o.keyword, block.o.expr_text) != \
            (name, keyword, expr_text):
        raise _Reject()
    kind = _KIND_OF[keyword]
    begin = index + 1  # where the interpreter searches from: the line after this one
    fn = None
    if kind == CALL:
        code = _Code(_special(interp), index + 1)
        code.add(f"return [{', '.join(code.value(node) for node in args)}]")
        fn = code.function()
        if fn(_MadeUpTable(), _MadeUpScope(), _MadeUpScope(), _MadeUpInterp()) != block.o.args:
            raise _Reject()
    elif kind in (IF, WHILE, REPEAT) or (kind == RETURN and expr_text):
        fn = _condition_fn(interp, expr_text, index + 1)
        if fn is None:
            return None
    line = _Line(kind, index, offset, nxt, fn, name)
    if kind == IF:
        line.chain = _if_chain(interp, source, name, begin)
    elif kind == ELSE:
        line.end = _after(_target(source, name, ("endif",), begin))
    elif kind == WHILE:
        line.end = _after(_target(source, name, ("endwhile",), begin))
    elif kind == REPEAT:
        line.end = _after(_target(source, name, ("endrepeat",), begin))
    elif kind in (BREAK, CONTINUE):
        line.ends = {"while": _target(source, name, ("endwhile",), begin),
                     "do": _target(source, name, ("while",), begin)}
    return line


def _after(target) -> Optional[Tuple[int, int]]:
    return None if target is None else (target[2], target[3])


def _if_chain(interp, source, label: str, begin: int) -> list:
    """What a false ``if`` goes through, in order: (keyword, index, offset, after index,
    after offset, the elseif's condition or None); None last where the search ends
    without an endif (the interpreter's error)."""
    chain: List[Any] = []
    while True:
        found = _target(source, label, ("elseif", "else", "endif"), begin)
        if found is None:
            chain.append(None)
            return chain
        index, offset, after, after_offset, kw = found
        cond = None
        if kw == "elseif":  # its condition as the interpreter reads it (else None)
            try:
                raw = source.line_at(offset)[0]
                parsed, _ = _read(interp, raw)
                block = _reader(interp).read(raw)
                if (parsed["o"] is not None and parsed["o"][3] and block.o is not None
                        and block.o.expr_text == parsed["o"][3]):
                    cond = _condition_fn(interp, parsed["o"][3], index + 1)
            except Exception:
                cond = None
        chain.append((kw, index, offset, after, after_offset, cond))
        if kw != "elseif":
            return chain
        begin = after


# -- running ----------------------------------------------------------------------------

#: a line is compiled when it runs for the COMPILE_AT-th time (compiling one costs about
#: as much as reading it four times)
COMPILE_AT = 4
#: lines of one file remembered as run (a long program run once is read as before
#: past them, in constant memory), and lines one interpreter compiles
MAX_LINES_KEPT = 200_000
MAX_COMPILED = 20_000
_COUNT = "compiled lines"  # (the cache's count of them, beside its files)


def _entry(interp, frame, index: int, offset: int):
    """The compiled line at ``offset`` of the frame's file, compiling it on its second
    run: (line or None, the file's cache)."""
    caches = interp._compiled
    cache = caches.get(frame.source)
    if cache is None:
        cache = caches[frame.source] = {}
    entry = cache.get(offset)
    if entry.__class__ is _Line:
        return entry, cache
    if offset >= len(frame.source.data):  # the end of the file: the interpreter's
        return None, cache
    if entry is None:
        if len(cache) < MAX_LINES_KEPT:
            cache[offset] = 1
        return None, cache
    if entry.__class__ is int:
        if entry < COMPILE_AT - 1:
            cache[offset] = entry + 1
            return None, cache
        count = caches.get(_COUNT, 0)
        if count >= MAX_COMPILED:
            return None, cache
        caches[_COUNT] = count + 1
        entry = cache[offset] = compile_line(interp, frame.source, index, offset)
    return (entry if entry.__class__ is _Line else None), cache


def run_lines(interp, frame):
    """Run the line the interpreter is at (``frame.start``, counted) compiled, and the
    lines after it while they are compiled, yielding the commands they emit; returns
    False if this line has no compiled form or cannot go on, and nothing was done (the
    interpreter reads it).  A generator, run inside the interpreter's loop: an error of
    a line is raised with the interpreter's file and line, which are kept up to date."""
    entry, cache = _entry(interp, frame, frame.index - 1, frame.start)
    if entry is None or interp.executed + entry.count - 1 > interp.max_lines:
        return False
    I = interp
    P, G, L = I.params, I.globals, frame.locals
    source = frame.source
    first = True
    block = None
    while True:
        kind = entry.kind
        try:
            if kind == ASSIGN:
                done = entry.fn(P, L, G, I)
                if done != entry.count:  # line `done` of the run cannot: the others ran
                    if done == 0:
                        raise _Fallback()
                    frame.index = entry.index + done
                    frame.offset = entry.offsets[done]
                    I.executed += done - 1
                    I.line = entry.index + done
                    return True
                if done > 1:
                    frame.index = entry.index + done
                    frame.offset = entry.offsets[done]
                    I.executed += done - 1
            elif kind == WHILE:
                value = entry.fn(P, L, G, I)
                label = entry.label
                controls = frame.controls
                top = controls[-1] if controls else None
                if top is None or top[1] != label or top[0] != "do":
                    top = I._find_control(frame, _DO, label)
                if top is not None:  # the end of a do ... while
                    if value != 0.0:
                        I._back_to(frame, top)
                        frame.goto_after(top[2], top[3])
                    else:
                        I._close(frame, top)
                else:
                    top = controls[-1] if controls else None
                    if top is None or top[1] != label or top[0] != "while":
                        top = I._find_control(frame, _WHILE, label)
                    if value != 0.0:
                        if top is None:
                            I._open(frame, "while", label, entry.here, None)
                    else:
                        if entry.end is None:
                            raise _Fallback()
                        if top is not None:
                            I._close(frame, top)
                        frame.index, frame.offset = entry.end
            elif kind == ENDWHILE:
                controls = frame.controls
                top = controls[-1] if controls else None
                if top is None or top[1] != entry.label or top[0] != "while":
                    top = I._find_control(frame, _WHILE, entry.label)
                    if top is None:
                        raise _Fallback()
                    I._back_to(frame, top)
                frame.index, frame.offset = top[2], top[3]
            elif kind == ENDREPEAT:
                controls = frame.controls
                top = controls[-1] if controls else None
                inner = top is None or top[1] != entry.label or top[0] != "repeat"
                if inner:  # (blocks left open inside the loop)
                    top = I._find_control(frame, _REPEAT, entry.label)
                    if top is None:
                        raise _Fallback()
                top[4] -= 1
                if top[4] > 0:
                    if inner:
                        I._back_to(frame, top)
                    frame.goto_after(top[2], top[3])
                else:
                    I._close(frame, top)
            elif kind == REPEAT:
                count = entry.fn(P, L, G, I)
                if count >= 1:
                    I._open(frame, "repeat", entry.label, entry.here, int(count))
                else:
                    if entry.end is None:
                        raise _Fallback()
                    frame.index, frame.offset = entry.end
            elif kind == IF:
                if entry.fn(P, L, G, I) != 0.0:
                    I._open(frame, "if", entry.label, entry.here, True)
                else:
                    _skip_if(I, frame, entry, P, L, G)
            elif kind == ENDIF:
                top = I._find_control(frame, _IF, entry.label)
                if top is None:
                    raise _Fallback()
                I._close(frame, top)
            elif kind == ELSE:
                top = I._find_control(frame, _IF, entry.label)
                if top is None or entry.end is None:
                    raise _Fallback()
                I._close(frame, top)
                frame.index, frame.offset = entry.end
            elif kind == DO:
                I._open(frame, "do", entry.label, entry.here, None)
            elif kind == BREAK or kind == CONTINUE:
                top = I._find_control(frame, _LOOPS, entry.label)
                end = None if top is None else entry.ends[top[0]]
                if end is None:
                    raise _Fallback()
                if kind == BREAK:
                    I._close(frame, top)
                    frame.index, frame.offset = end[2], end[3]
                else:
                    I._back_to(frame, top)
                    if top[0] == "while":
                        frame.goto(top[2], top[3])
                    else:
                        frame.index, frame.offset = end[0], end[1]
            elif kind == CALL:
                label = entry.label
                if label not in I.subs or len(I.frames) > limits.MAX_CALL_DEPTH:
                    raise _Fallback()
                args = entry.fn(P, L, G, I)
                I._call(label, args, frame)
            elif kind == RETURN:
                if len(I.frames) == 1 or frame.sub_name != entry.label or frame.m98:
                    raise _Fallback()
                if entry.fn is not None:
                    value = entry.fn(P, L, G, I)
                    G["_value"] = value
                    G["_value_returned"] = 1.0
                else:
                    G["_value"] = 0.0
                    G["_value_returned"] = 0.0
                I._return(frame)
            elif kind == MOVE:
                I.line = entry.index + 1
                values = entry.fn(P, L, G, I)
                motion = I.motion if entry.motion is None else entry.motion
                if (I.inverse_time or (motion != 10 and motion != 0)
                        or (motion == 10 and I.feed == 0.0)):
                    block = entry.block_fn(P, L, G, I)  # not a plain move now: a line
                    kind = BLOCK
            else:  # BLOCK
                I.line = entry.index + 1
                block = entry.fn(P, L, G, I)
        except Exception:
            # a compiled line computes before it changes anything: nothing was changed,
            # and the interpreter runs this line from its text (and so says what is wrong)
            I.line = entry.index + 1
            if first:
                return False
            frame.index, frame.offset = entry.index, entry.here[1]
            I.executed -= 1
            return True
        if kind < CALL:
            pass
        elif kind == MOVE:
            end = I.pos[:]
            if I.absolute:
                for axis, value in zip(entry.axes, values):
                    end[axis] = value
            else:
                for axis, value in zip(entry.axes, values):
                    end[axis] += value
            total = sum(end)
            if total - total == 0.0:  # (else as any line: the interpreter refuses it)
                I.n = entry.n
                I.motion = motion
                I.pos = end
                # (the values are finite: what the interpreter's emit checks)
                yield Canon("STRAIGHT_FEED" if motion == 10 else "STRAIGHT_TRAVERSE",
                            tuple(end[:I.width]), I.file, I.line, entry.n)
            else:
                I.n = None
                frame.start = entry.here[1]
                I._block(entry.block_fn(P, L, G, I), frame)
                out = I.out
                I.out = []
                yield from out
        elif kind == BLOCK:
            I.n = None
            frame.start = entry.here[1]
            I._block(block, frame)  # its errors are the line's, as the interpreter's own
            if I.out:
                out = I.out
                I.out = []
                yield from out
            if I.ended or I._wait_pending is not None:
                return True
            if I.frames[-1] is not frame:  # an O-word line read as a block: a call...
                frame = I.frames[-1]
                L = frame.locals
                I.file = frame.source.path
        else:  # CALL, RETURN
            frame = I.frames[-1]
            L = frame.locals
            I.file = frame.source.path
        first = False
        # the next line, counted as the interpreter counts it
        offset = frame.offset
        if frame.source is not source:
            source = frame.source
            entry = None
        else:
            entry = cache.get(offset)
        if entry.__class__ is not _Line:
            entry, cache = _entry(I, frame, frame.index, offset)
            if entry is None:
                return True
        if I.executed + entry.count > I.max_lines:
            return True  # the interpreter stops there
        # (frame.start and the interpreter's line: set where a line needs them)
        frame.index = entry.index + 1
        frame.offset = entry.next
        I.executed += 1


def _skip_if(I, frame, entry, P, L, G) -> None:
    """From a false if: through the elseif conditions to the branch taken, or past the
    endif (as the interpreter's _skip_if, with the lines found when compiled)."""
    label = entry.label
    for step in entry.chain:
        if step is None:
            raise _Fallback()
        kw, index, offset, after, after_offset, cond = step
        if kw == "elseif":
            if cond is None:
                raise _Fallback()
            I.line = index + 1  # (#<_line> in the condition: the elseif's line)
            if cond(P, L, G, I) == 0.0:
                continue
        frame.index, frame.offset = after, after_offset
        if kw != "endif":
            I._open(frame, "if", label, (index, offset), True)
        return
    raise _Fallback()  # pragma: no cover (a chain ends with endif, else or None)
