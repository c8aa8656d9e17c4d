"""Reading one line of RS274/NGC into a Block, as LinuxCNC 2.9 reads it.

Spaces and tabs are dropped and letters folded to lower case outside comments;
``( )`` and ``;`` comments are kept apart (``(MSG,``, ``(DEBUG,``, ``(PRINT,`` become
messages).  Words are a letter and a value: a number, a ``[expression]``, a parameter
``#n`` / ``#<name>`` / ``#[expr]``, or a function ``SIN[...]``.  Parameter values are read
when the line is read; ``#n = value`` settings take effect after the whole line has been
read, in order (the RS274/NGC rule).  Trigonometry is in degrees.

Every value is finite: a literal always is (a line has at most 252 characters), and a
bracketed expression or a function whose result is not is refused as LinuxCNC refuses it
("Calculation resulted in 'infinity'" or "... 'not a number'"), so that no word,
parameter or condition ever holds inf or NaN.  As in LinuxCNC, the operations inside one
pair of brackets compute in IEEE arithmetic (``[10**400 GT 1]`` is 1): only the bracket's
value is checked.
"""
from __future__ import annotations

import math
import re
from typing import Callable, List, Optional, Tuple, Union

from .._gcode import lib
from .errors import ProgramError

_DIGITS = frozenset("0123456789")  # ASCII only: '²'.isdigit() is True
_LETTERS = frozenset("abcdefghijklmnopqrstuvwxyz")

# LinuxCNC does its trigonometry in long double with M_PIl (sin 180 is -5e-20, not
# +1.2e-16), which shows in the fourth decimal of a scaled result: so do we, in C
# (csrc/gcode/dk_gcode.c: sinl, atan2l..., rounded to double once).
_sind = lib.dk_sin_deg
_cosd = lib.dk_cos_deg
_tand = lib.dk_tan_deg
_asind = lib.dk_asin_deg
_acosd = lib.dk_acos_deg
_atan2d = lib.dk_atan2_deg

ParamKey = Union[int, str]
Getter = Callable[[ParamKey], float]
Exists = Callable[[str], bool]

#: letters that can start a word (u, v, w are not axes of this machine)
WORD_LETTERS = frozenset("abcdefghijklmpqrstxyz")
MAX_PARAMETER = 5601
TOLERANCE_EQUAL = 0.0001
#: the longest line, characters: rs274 -g refuses a line of 253 ("Command too long")
MAX_LINE = 252
# the first letters LinuxCNC names in "Unknown word starting with X" (of a function:
# ABS ACOS ASIN ATAN COS EXP EXISTS FIX FUP LN ROUND SIN SQRT TAN) and in "Unknown
# operation name starting with X" (of a binary operator: AND MOD OR XOR EQ NE GT GE LT LE)
_FUNCTION_INITIALS = frozenset("aceflrst")
_OPERATOR_INITIALS = frozenset("amoxengl")
FUNCTIONS = ("abs", "acos", "asin", "atan", "cos", "exists", "exp", "fix", "fup", "ln",
             "round", "sin", "sqrt", "tan")
# binary operators, longest spelling first, with LinuxCNC's precedences
OPERATORS = (("**", 6), ("*", 5), ("/", 5), ("mod", 5), ("+", 4), ("-", 4),
             ("eq", 3), ("ne", 3), ("gt", 3), ("ge", 3), ("lt", 3), ("le", 3),
             ("and", 2), ("or", 2), ("xor", 2))
O_KEYWORDS = ("sub", "endsub", "call", "return", "if", "elseif", "else", "endif", "do",
              "while", "endwhile", "repeat", "endrepeat", "break", "continue")
_O_KEYWORDS_LONGEST_FIRST = tuple(sorted(O_KEYWORDS, key=len, reverse=True))

# The modal group of every G code (in tenths) and M code LinuxCNC 2.9 knows, as its reader
# checks them while reading a line ("Unknown g code used", "Two g codes used from same
# modal group"), found by running rs274 on each code and each pair of codes.  Whether
# deltakins executes a code is the interpreter's question (interp.py); the codes it does
# not are refused there, after the line has been read as LinuxCNC reads it.
_G_BY_GROUP = {
    "0": (40, 100, 280, 281, 300, 301, 520, 53, 530, 920),
    "1": (0, 10, 20, 30, 50, 51, 52, 330, 331, 382, 383, 384, 385, 700, 710, 711, 712, 720,
          721, 722, 730, 740, 760, 800, 810, 820, 830, 840, 850, 860, 870, 880, 890),
    "2": (170, 171, 180, 181, 190, 191), "3": (900, 910), "4": (901, 911),
    "5": (930, 940, 950), "6": (200, 210), "7": (400, 410, 411, 420, 421),
    "8": (430, 431, 432, 490), "10": (980, 990),
    "12": (540, 550, 560, 570, 580, 590, 591, 592, 593), "13": (610, 611, 640),
    "14": (960, 970), "15": (70, 80),
    "92.x": (921, 922, 923),  # rs274 takes G92.1 beside G4 or G92: a group of their own
}
LINUXCNC_G_GROUP = {code: group for group, codes in _G_BY_GROUP.items() for code in codes}
_M_BY_GROUP = {
    4: (0, 1, 2, 30, 60, 99), 5: (62, 63, 64, 65, 66, 67, 68), 6: (6, 61),
    7: (3, 4, 5, 19, 70, 71, 72, 73), 8: (7, 8, 9), 9: (48, 49, 50, 51, 52, 53), 10: (98,),
}
LINUXCNC_M_GROUP = {code: group for group, codes in _M_BY_GROUP.items() for code in codes}


class OWord:
    __slots__ = ("name", "keyword", "args", "expr_text")

    def __init__(self, name: str, keyword: str, args: List[float], expr_text: str):
        self.name, self.keyword, self.args, self.expr_text = name, keyword, args, expr_text


class Block:
    """One line, read: words by letter, G and M codes (G as tenths: G91.1 = 911)."""

    __slots__ = ("text", "delete", "n", "words", "g", "m", "settings", "comments", "o")

    def __init__(self, text: str):
        self.text = text
        self.delete = False
        self.n: Optional[int] = None
        self.words: dict = {}
        self.g: List[int] = []
        self.m: List[int] = []
        self.settings: List[Tuple[ParamKey, float]] = []
        self.comments: List[str] = []
        self.o: Optional[OWord] = None


_BLANKS = str.maketrans("", "", " \t\r\n")
# a line of plain words (letter, number) and nothing else: read without the full parser
_PLAIN_NUMBER = r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)"
_PLAIN_LINE = re.compile(r"(?:[abcdefghijklmpqrstxyz]" + _PLAIN_NUMBER + ")*")
_PLAIN_WORD = re.compile(r"([a-z])(" + _PLAIN_NUMBER + ")")
_NUMBER = re.compile(r"[+-]?[0-9.]*")
_AXIS_OR_ARC = frozenset("xyzabcijkrpq")


def _NUMBER_START(c: str) -> bool:
    """A sign before a digit or point is the number's; before [ # or a name, a unary."""
    return (c in _DIGITS) or c == "."


def split_comments(raw: str) -> Tuple[str, List[str]]:
    """(code, comments): code lower-cased without blanks, with a ``(`` where each
    comment stood (LinuxCNC reads a comment as an item between words: ``X(c)1`` is an
    X without its number, a line that starts with one is no O-word line), comments as
    written."""
    if len(raw) > MAX_LINE:
        raise ProgramError("Command too long")
    if "(" not in raw and ";" not in raw:
        return raw.translate(_BLANKS).lower(), []
    code: List[str] = []
    comments: List[str] = []
    i, n = 0, len(raw)
    while i < n:
        c = raw[i]
        if c == "(":
            j = i + 1
            while j < n and raw[j] != ")":
                if raw[j] == "(":
                    raise ProgramError("Nested comment found")
                j += 1
            if j >= n:
                raise ProgramError("Unclosed comment found")
            comments.append(raw[i + 1:j])
            code.append("(")
            i = j + 1
            continue
        if c == ";":  # to the end of the line, and not passed on
            code.append("(")
            break
        if c not in " \t\r\n":
            code.append(c)
        i += 1
    return "".join(code).lower(), comments


class LineReader:
    """Parses the code part of a line; ``get`` reads a parameter's current value."""

    def __init__(self, get: Getter, exists: Exists, letters: frozenset = WORD_LETTERS):
        """``letters``: the word letters read (WORD_LETTERS, and u v w on a machine
        with those axes); another is "Bad character", as LinuxCNC says it."""
        self.get = get
        self.exists = exists
        self.letters = letters
        self.s = ""
        self.i = 0
        self.label_only = False  # an O-word line read for its label alone (skipped past)

    # -- entry point ---------------------------------------------------------------

    def read(self, raw: str) -> Block:
        code, comments = split_comments(raw)
        block = Block(raw)
        block.comments = comments
        self.s, self.i = code, 0
        if self.peek() == "/":
            block.delete = True
            self.i += 1
        if self.peek() == "n":
            self.i += 1
            block.n = self.line_number()
        if self.peek() == "o":
            block.o = self.o_word()
            return block
        if self.peek() == "m" and self._fanuc_sub(block):
            return block
        if self.i == 0 and _PLAIN_LINE.fullmatch(code):
            for letter, text in _PLAIN_WORD.findall(code):
                store_word(block, letter, float(text))
            return block
        while self.i < len(self.s):
            c = self.s[self.i]
            if c == "(":  # where a comment stood
                self.i += 1
            elif c == "#":
                self.i += 1
                key = self.parameter_key()
                if key.__class__ is int and (5400 <= key <= 5413 or 5420 <= key <= 5428):
                    raise ProgramError("Parameter is readonly")  # (before its value)
                if self.peek() != "=":
                    raise ProgramError("Equal sign missing in parameter setting")
                self.i += 1
                block.settings.append((key, self.real_value()))
            elif c in self.letters:
                self.i += 1
                self.word(block, c)
            elif c in "@^":  # LinuxCNC's polar coordinates
                raise ProgramError(f"polar coordinates ('{c}' words) are not supported")
            else:  # n not at the start, u v w, punctuation: as LinuxCNC says it
                raise ProgramError(f"Bad character '{c}' used")
        return block

    def peek(self) -> str:
        return self.s[self.i] if self.i < len(self.s) else ""

    def _fanuc_sub(self, block: Block) -> bool:
        """A line that starts with M98 or M99 (after its N word), as LinuxCNC reads it:
        an O-word line (keyword "m98": the call, its P and L words and any others read
        as words; "m99": the return, the line's other words read as words, run as any
        line where it is not a return, in the main program).  Else False, nothing read."""
        start = self.i
        self.i += 1
        try:
            code = self.integer_value()
        except ProgramError:
            code = None
        if code not in (98, 99):
            self.i = start
            return False
        if code == 99:
            block.m.append(99)
        while self.i < len(self.s):
            c = self.s[self.i]
            if c == "(":
                self.i += 1
            elif c in self.letters:
                self.i += 1
                self.word(block, c)
            elif c == "#":
                self.i += 1
                key = self.parameter_key()
                if self.peek() != "=":
                    raise ProgramError("Equal sign missing in parameter setting")
                self.i += 1
                block.settings.append((key, self.real_value()))
            else:
                raise ProgramError(f"Bad character '{c}' used")
        if code == 99:
            block.o = OWord("", "m99", [], "")
            return True
        p = block.words.get("p")
        if p is None:
            raise ProgramError("Found 'm98' code with no P-word")
        n = math.floor(p)
        if p - n > 0.9999:
            n = math.ceil(p)
        elif p - n > 0.0001:
            raise ProgramError("Non integer value for integer")
        block.o = OWord(_c_int(n), "m98", [], "")
        return True

    def line_number(self) -> int:
        j = self.i
        while j < len(self.s) and ((self.s[j] in _DIGITS) or self.s[j] == "."):
            j += 1
        text = self.s[self.i:j]
        self.i = j
        if not text:
            raise ProgramError("Bad format unsigned integer")
        return int(float(text))

    # -- words ---------------------------------------------------------------------

    def word(self, block: Block, letter: str) -> None:
        if letter not in "gm" and _repeated(block, letter):
            raise ProgramError(f"Multiple {letter} words on one line")
        store_word(block, letter, self.real_value())

    def integer_value(self) -> int:
        value = self.real_value()
        near = math.floor(value + 0.5)
        if abs(value - near) > 0.0001:
            raise ProgramError("Non integer value for integer")
        return int(near)

    # -- values and expressions ----------------------------------------------------

    def real_value(self) -> float:
        c = self.peek()
        if c == "[":
            return self.expression()
        if c == "#":
            self.i += 1
            return self.get(self.parameter_key())
        if c in _LETTERS:
            return self.function()
        if c in "+-" and self.i + 1 < len(self.s) and not _NUMBER_START(self.s[self.i + 1]):
            # unary signs, read in a loop: a line of 200 signs is not 200 Python frames
            sign = 1.0
            while c in "+-" and self.i + 1 < len(self.s) and not _NUMBER_START(self.s[self.i + 1]):
                sign = -sign if c == "-" else sign
                self.i += 1
                c = self.peek()
            return sign * self.real_value()
        return self.number()

    def number(self) -> float:
        if self.i >= len(self.s):
            raise ProgramError("No characters found in reading real value")
        found = _NUMBER.match(self.s, self.i)
        text = found.group() if found else ""
        self.i += len(text)
        digits = text.lstrip("+-")
        if not digits or digits == "." or not any((ch in _DIGITS) for ch in digits):
            raise ProgramError(f"bad number format (conversion failed) parsing '{text}'")
        if digits.count(".") > 1:
            raise ProgramError(f"bad number format (trailing characters) parsing '{text}'")
        return float(text)

    def bracketed_name(self) -> str:
        """``<name>`` (at '<'), as named parameters and O-word labels are written."""
        end = self.s.find(">", self.i)
        if end < 0:
            raise ProgramError("Named parameter not terminated")
        if end == self.i + 1:  # LinuxCNC takes #<> as a name
            raise ProgramError("an empty name (#<>, o<>) is not supported")
        name = self.s[self.i + 1:end]
        self.i = end + 1
        return name

    def parameter_key(self) -> ParamKey:
        """After a '#': a named parameter's name, or a parameter number."""
        if self.peek() == "<":
            return self.bracketed_name()
        return parameter_number(self.real_value())

    def function(self) -> float:
        s = self.s
        for name in FUNCTIONS:
            if s.startswith(name, self.i):
                self.i += len(name)
                break
        else:
            raise ProgramError("Unknown word starting with " + s[self.i]
                               if s[self.i] in _FUNCTION_INITIALS
                               else "Unknown word where unary operation could be")
        if self.peek() != "[":
            raise ProgramError("Left bracket missing after unary operation name")
        if name == "exists":
            self.i += 1
            if self.peek() != "#":
                raise ProgramError("Expected # reading parameter")
            self.i += 1
            if self.peek() == "<":
                found = self.exists(self.bracketed_name())
            else:  # a numbered parameter exists from #1 to #5601, as LinuxCNC says
                number = _whole(self.real_value(), None)
                found = 1 <= number <= MAX_PARAMETER
            if self.peek() != "]":
                raise ProgramError("Expected ] reading bracketed parameter")
            self.i += 1
            return 1.0 if found else 0.0
        arg = self.expression()
        if name == "atan":
            if self.peek() != "/":
                raise ProgramError("Slash missing after first atan argument")
            self.i += 1
            if self.peek() != "[":
                raise ProgramError("Left bracket missing after slash with atan")
            other = self.expression()
            return finite(_atan2d(arg, other))
        return unary(name, arg)

    def expression(self) -> float:
        """A bracketed expression, from its '[' to its ']'."""
        self.i += 1  # '['
        values = [self.real_value()]
        ops: List[Tuple[str, int]] = []
        combine = self.combine
        while True:
            if self.peek() == "]":
                self.i += 1
                while ops:
                    values[-2:] = [combine(ops.pop()[0], values[-2], values[-1])]
                return self.bracketed(values[0])
            op = self.operator()
            while ops and ops[-1][1] >= op[1]:
                values[-2:] = [combine(ops.pop()[0], values[-2], values[-1])]
            ops.append(op)
            values.append(self.real_value())

    # what an operation and a closed bracket make: here their value (the compiled
    # lines' parser, gcode/compiled.py, makes a tree of the same precedence instead)
    def combine(self, op: str, a: float, b: float) -> float:
        return binary(op, a, b)

    def bracketed(self, value: float) -> float:
        return finite(value)

    def operator(self) -> Tuple[str, int]:
        if self.i >= len(self.s):
            raise ProgramError("Unclosed expression")
        for spelling, precedence in OPERATORS:
            if self.s.startswith(spelling, self.i):
                self.i += len(spelling)
                return spelling, precedence
        c = self.s[self.i]
        raise ProgramError(f"Unknown operation name starting with {c}" if c in _OPERATOR_INITIALS
                           else "Unknown operation")

    # -- O-words -------------------------------------------------------------------

    def o_word(self) -> OWord:
        self.i += 1
        s = self.s
        if self.peek() == "<":
            name = self.bracketed_name()
        else:
            j = self.i
            while j < len(s) and (s[j] in _DIGITS):
                j += 1
            if j == self.i:
                name = self._computed_label()
                j = self.i
            else:
                name = str(int(s[self.i:j]))
            if s.startswith(".", j):  # LinuxCNC reads the number as a whole number
                k = j + 1
                while k < len(s) and (s[k] in _DIGITS):
                    k += 1
                if s[j + 1:k].strip("0"):
                    raise ProgramError("Non integer value for integer")
                raise ProgramError("O-word numbers with a decimal point are not supported")
            self.i = j
        for keyword in _O_KEYWORDS_LONGEST_FIRST:
            if s.startswith(keyword, self.i):
                self.i += len(keyword)
                break
        else:
            if s[self.i:].strip("(") == "":  # a bare O-word: a Fanuc-style program
                return OWord(name, "", [], "")
            raise ProgramError("Unknown control command in o word")
        if self.label_only:  # a line skipped past: LinuxCNC reads no further
            return OWord(name, keyword, [], "")
        args: List[float] = []
        if keyword == "call":
            while True:
                while self.peek() == "(":  # a comment between the arguments
                    self.i += 1
                if self.peek() != "[":
                    break
                if len(args) == 30:  # #1-#30
                    raise ProgramError("Too many subroutine parameters")
                args.append(self.expression())
            if self.i < len(s):
                raise ProgramError("Unexpected character after O-word")
            return OWord(name, keyword, args, "")
        # a condition or value is evaluated when the interpreter gets to it; what the
        # line has after the keyword is checked now, as LinuxCNC reads it
        rest = s[self.i:].rstrip("(")  # (a comment after it)
        if keyword in ("if", "elseif", "while", "repeat"):
            if not rest.startswith("["):
                raise ProgramError(f"Left bracket missing after '{keyword}'")
        elif rest and not (keyword in ("endsub", "return") and rest.startswith("[")):
            raise ProgramError("Unexpected character after O-word")
        return OWord(name, keyword, args, rest)

    def _computed_label(self) -> str:
        """``o#1 ...``, ``o[expression] ...``: the label is the value's whole number,
        as LinuxCNC reads it (when the line is read, skipped or not)."""
        if self.peek() not in ("#", "["):
            raise ProgramError("O-word labels must be a number or a <name>")
        value = self.real_value()
        near = math.floor(value + 0.5)
        if abs(value - near) > 0.0001:
            raise ProgramError("Non integer value for integer")
        return _c_int(near)

    def evaluate(self, text: str) -> float:
        """The value of an O-word's condition or argument, read now."""
        self.s, self.i = text, 0
        if self.peek() != "[":  # (conditions are checked for it before: see interp)
            raise ProgramError("Unexpected character after O-word")
        value = self.expression()
        if self.i != len(self.s):
            raise ProgramError("Unexpected character after O-word")
        return value


def _c_int(value: float) -> str:
    """A whole number as LinuxCNC's C int holds it, written: one beyond an int is the
    int's lowest (LinuxCNC's conversion of such a number), -2147483648."""
    return str(int(value)) if -2147483648 <= value <= 2147483647 else "-2147483648"


def parameter_number(value: float) -> int:
    """The parameter a value names (``#[value]``), with LinuxCNC's checks on it."""
    near = math.floor(value + 0.5)
    if abs(value - near) > 0.0001:
        raise ProgramError("Non integer value for integer")
    if near < 1 or near > MAX_PARAMETER:
        raise ProgramError("Parameter number out of range")
    return int(near)


def store_word(block: Block, letter: str, value: float) -> None:
    """Put a word's value into the block, with LinuxCNC's checks on it."""
    if value - value != 0.0:  # inf or NaN (cannot come from a literal or an expression)
        raise ProgramError(f"the value of {letter.upper()} is not finite ({value})")
    if letter in _AXIS_OR_ARC:
        if _repeated(block, letter):
            raise ProgramError(f"Multiple {letter} words on one line")
        block.words[letter] = value
    elif letter == "g":
        tenths = math.floor(value * 10.0 + 0.5)
        if abs(value * 10.0 - tenths) > 0.001:
            raise ProgramError("G-code out of range")
        if tenths < 0:
            raise ProgramError("Negative g code used")
        if tenths > 999:
            raise ProgramError("G-code out of range")
        group = LINUXCNC_G_GROUP.get(tenths)
        if group is None:
            raise ProgramError("Unknown g code used")
        for other in block.g:
            if LINUXCNC_G_GROUP[other] == group:
                if tenths == 800:  # G80 beside a motion code (or G80): the motion code
                    return
                if other != 800:
                    raise ProgramError("Two g codes used from same modal group")
        block.g.append(tenths)
    elif letter == "m":
        code = _whole(value, "Negative m code used")
        if code > 199:
            raise ProgramError(f"M-code greater than 199: M{code}")
        mgroup = LINUXCNC_M_GROUP.get(code)
        if mgroup is None:
            raise ProgramError(f"Unknown m code used: M{code}")
        if any(LINUXCNC_M_GROUP[other] == mgroup for other in block.m):
            raise ProgramError("Two m codes used from same modal group")
        block.m.append(code)
    else:
        if letter in block.words:
            raise ProgramError(f"Multiple {letter} words on one line")
        if letter == "f" and value < 0:
            raise ProgramError("Negative f word used")
        if letter == "s" and value < 0:
            raise ProgramError("Negative spindle speed used")
        if letter in _WHOLE_WORDS:  # LinuxCNC reads L, H and T as whole numbers
            value = float(_whole(value, _WHOLE_WORDS[letter]))
            if letter == "l" and value > 2147483647:  # beyond its int: negative there
                raise ProgramError("Negative l word used")
        block.words[letter] = value


def _repeated(block: Block, letter: str) -> bool:
    """Whether the line has the word already: a P or Q of -1 or less is one LinuxCNC
    takes again (its -1 is "no P", "no Q"), the second replacing it."""
    value = block.words.get(letter)
    return value is not None and (letter not in "pq" or value > -1.0)


# the words LinuxCNC reads as whole numbers, and its error for one below 0 (H: none)
_WHOLE_WORDS = {"l": "Negative l word used", "h": None, "t": "Negative tool id (tool not found)"}


def _whole(value: float, negative: Optional[str]) -> int:
    """A whole number, as LinuxCNC reads an M code or an L, H or T word; ``negative``:
    its error for a number below 0 (None: allowed)."""
    near = math.floor(value + 0.5)
    if abs(value - near) > 0.0001:
        raise ProgramError("Non integer value for integer")
    if near < 0 and negative is not None:
        raise ProgramError(negative)
    return int(near)


INFINITY = "Calculation resulted in 'infinity'"
NOT_A_NUMBER = "Calculation resulted in 'not a number'"


def finite(value: float) -> float:
    """``value``, or LinuxCNC's error for a calculation that is not finite."""
    if value - value != 0.0:
        raise ProgramError(NOT_A_NUMBER if value != value else INFINITY)
    return value


def unary(name: str, x: float) -> float:
    return finite(_unary(name, x))


def _unary(name: str, x: float) -> float:
    if name == "abs":
        return abs(x)
    if name == "acos":
        if x < -1.0 or x > 1.0:
            raise ProgramError("Argument to acos out of range")
        return _acosd(x)
    if name == "asin":
        if x < -1.0 or x > 1.0:
            raise ProgramError("Argument to asin out of range")
        return _asind(x)
    if name == "cos":
        return _cosd(x)
    if name == "exp":
        try:
            return math.exp(x)
        except OverflowError:
            raise ProgramError(INFINITY) from None
    if name == "fix":
        return float(math.floor(x))
    if name == "fup":
        return float(math.ceil(x))
    if name == "ln":
        if x <= 0.0:
            raise ProgramError("Zero or negative argument to ln")
        return math.log(x)
    if name == "round":
        return float(math.floor(abs(x) + 0.5)) * (1.0 if x >= 0 else -1.0)
    if name == "sin":
        return _sind(x)
    if name == "sqrt":
        if x < 0.0:
            raise ProgramError("Negative argument to sqrt")
        return math.sqrt(x)
    if name == "tan":
        return _tand(x)
    raise ProgramError("Unknown operation")  # pragma: no cover


def _is_integer(b: float) -> bool:
    """As C's ``b == floor(b)``: true for the infinities, false for NaN."""
    return b == b and (b - b != 0.0 or b == math.floor(b))


def _power(a: float, b: float) -> float:
    """C's pow(): an overflow or a pole is an infinity (with the sign C gives it), not
    a Python exception."""
    try:
        return float(a ** b)
    except (OverflowError, ZeroDivisionError):
        odd = _is_integer(b) and math.fmod(b, 2.0) != 0.0
        return -math.inf if odd and math.copysign(1.0, a) < 0 else math.inf


def binary(op: str, a: float, b: float) -> float:
    """``a op b`` in IEEE arithmetic, with LinuxCNC's refusals (division by zero, a
    negative to a non-integer power); the enclosing bracket checks the result."""
    if op == "+":
        return a + b
    if op == "-":
        return a - b
    if op == "*":
        return a * b
    if op == "/":
        if b == 0.0:
            raise ProgramError("Attempt to divide by zero")
        return a / b
    if op == "**":
        if a < 0.0 and not _is_integer(b):
            raise ProgramError("Attempt to raise negative to non integer power")
        return _power(a, b)
    if op == "mod":  # C: fmod(a, 0) and fmod(inf, b) are NaN, which the bracket refuses
        r = math.fmod(a, b) if a - a == 0.0 and b != 0.0 else math.nan
        return r + abs(b) if r < 0.0 else r
    if op == "eq":  # LinuxCNC compares for equality within 1e-4
        return 1.0 if abs(a - b) < TOLERANCE_EQUAL else 0.0
    if op == "ne":  # as LinuxCNC's: NaN NE 0 is 0 (NaN is not >= the tolerance)
        return 1.0 if abs(a - b) >= TOLERANCE_EQUAL else 0.0
    if op == "gt":
        return 1.0 if a > b else 0.0
    if op == "ge":
        return 1.0 if a >= b else 0.0
    if op == "lt":
        return 1.0 if a < b else 0.0
    if op == "le":
        return 1.0 if a <= b else 0.0
    if op == "and":
        return 1.0 if (a != 0.0 and b != 0.0) else 0.0
    if op == "or":
        return 1.0 if (a != 0.0 or b != 0.0) else 0.0
    if op == "xor":
        return 1.0 if ((a != 0.0) != (b != 0.0)) else 0.0
    raise ProgramError("Unknown operation")  # pragma: no cover
