"""The program's files as the RS274/NGC interpreter (:mod:`deltakins.gcode.interp`)
reads them: a file read once (:class:`_Source`, with the index of its O-word lines and
the lines LinuxCNC cannot read even where it skips them) and a level of the call stack
(:class:`_Frame`).  The interpreter's state (its frames, its subroutines) lives in
``Interpreter.__init__``."""
from __future__ import annotations

import re
from array import array
from bisect import bisect_left
from typing import Dict, List, Optional, Sequence, Tuple

from .errors import ProgramError
from .reader import _DIGITS, MAX_LINE, split_comments


class _Source:
    """One program or subroutine file, read once: its bytes (line ends made ``\n``) and
    where its O-word lines are.  Lines are read from the bytes where the interpreter is,
    not kept one object a line, so that a long program costs its size in memory."""

    __slots__ = ("path", "data", "last_line", "owords")

    def __init__(self, path: str, text: str):
        self.path = path
        if "\r" in text:
            text = text.replace("\r\n", "\n").replace("\r", "\n")
        # every byte sequence reads: latin-1 maps bytes to characters one to one
        self.data = text.encode("latin-1")
        data = self.data
        count = data.count(b"\n")
        self.last_line = max(count + (1 if data and not data.endswith(b"\n") else 0), 1)
        self.owords = _index_owords(data)

    def line_at(self, offset: int) -> Tuple[str, int]:
        """The line starting at ``offset`` and where the next one starts."""
        data = self.data
        end = data.find(b"\n", offset)
        if end < 0:
            end = len(data)
        # a line longer than LinuxCNC reads is an error: decode no more than shows that
        raw = data[offset:min(end, offset + MAX_LINE + 1)].decode("latin-1")
        return raw, end + 1

    def after(self, offset: int) -> int:
        """Where the line after the one starting at ``offset`` starts."""
        end = self.data.find(b"\n", offset)
        return len(self.data) if end < 0 else end + 1

    def find(self, label: str, keywords, begin: int) -> Optional[Tuple[int, int, str]]:
        """The first O-word line ``o<label> KEYWORD`` at or after line index ``begin``,
        for KEYWORD in ``keywords``: (line index, byte offset, keyword), or None."""
        table = self.owords.get(label)
        if table is None:
            return None
        best: Optional[Tuple[int, int, str]] = None
        for kw in keywords:
            found = table.get(kw)
            if found is None:
                continue
            indices, offsets = found
            k = bisect_left(indices, begin)
            if k < len(indices) and (best is None or indices[k] < best[0]):
                best = (indices[k], offsets[k], kw)
        return best


class _Frame:
    """One level of the call stack: a file, where we are in it, its locals."""

    __slots__ = ("source", "index", "offset", "start", "call_line", "saved", "locals",
                 "controls", "sub_name", "m98", "m98_loop")

    def __init__(self, source: _Source, index: int, offset: int):
        self.source = source
        self.index, self.offset = index, offset  # the next line: 0-based number, byte offset
        self.start = offset  # where the line being executed starts
        self.call_line = 0
        self.saved: Sequence[float] = ()
        self.locals: Dict[str, float] = {}
        # open O-word blocks, innermost last: [kind, label, line index, offset, extra]
        self.controls: List[list] = []
        self.sub_name: Optional[str] = None
        self.m98 = False  # a Fanuc-style subprogram's frame (called by M98, ends at M99)
        self.m98_loop = -1  # the M98 L count still to run from this frame (-1: none)

    @property
    def path(self) -> str:
        return self.source.path

    def goto(self, index: int, offset: int) -> None:
        """Continue at the line ``index`` (starting at ``offset``)."""
        self.index, self.offset = index, offset

    def goto_after(self, index: int, offset: int) -> None:
        """Continue after the line ``index`` (starting at ``offset``)."""
        self.index, self.offset = index + 1, self.source.after(offset)


#: the index's label of the O-word lines whose label is computed (o#1, o[...]), under
#: the keyword "computed": read where the interpreter skips past them (no label is this)
COMPUTED = "\x00computed"
_OWORD_KEYWORDS = ("endsub", "endif", "endwhile", "endrepeat", "elseif", "else", "sub",
                   "call", "return", "if", "do", "while", "repeat", "break", "continue")
_LETTER_O = re.compile(rb"[oO]")


def _index_owords(data: bytes) -> Dict[str, Dict[str, Tuple[array, array]]]:
    """Where every O-word line is: label -> keyword -> (line indices, byte offsets), in
    file order.  Only lines with an 'o' are looked at (found by the regex engine)."""
    out: Dict[str, Dict[str, Tuple[array, array]]] = {}
    index, counted, at = 0, 0, 0
    while True:
        hit = _LETTER_O.search(data, at)
        if hit is None:
            return out
        start = data.rfind(b"\n", 0, hit.start()) + 1
        end = data.find(b"\n", hit.start())
        if end < 0:
            end = len(data)
        at = end + 1
        index += data.count(b"\n", counted, start)
        counted = start
        if end - start > MAX_LINE:  # "Command too long" when it runs
            continue
        found = _oword_of(data[start:end].decode("latin-1"))
        if found is not None:
            label, kw = found
            indices, offsets = out.setdefault(label, {}).setdefault(
                kw, (array("q"), array("q")))
            indices.append(index)
            offsets.append(start)


def _oword_of(raw: str) -> Optional[Tuple[str, str]]:
    """(label, keyword) of an O-word line, None for any other line."""
    try:
        code, _ = split_comments(raw)
    except ProgramError:
        return None
    if code.startswith("/"):
        code = code[1:]
    if code.startswith("n"):
        j = 1
        while j < len(code) and ((code[j] in _DIGITS) or code[j] == "."):
            j += 1
        code = code[j:]
    if not code.startswith("o"):
        return None
    if code[1:2] == "<":
        end = code.find(">")
        if end < 0:
            return None
        label, rest = code[2:end], code[end + 1:]
    else:
        j = 1
        while j < len(code) and (code[j] in _DIGITS):
            j += 1
        if j == 1:  # o#1, o[...]: a label known when the line is read
            return (COMPUTED, "computed") if code[1:2] in ("#", "[") else None
        label, rest = str(int(code[1:j])), code[j:]
    for kw in _OWORD_KEYWORDS:
        if rest.startswith(kw):
            return label, kw
    if not rest.strip("("):  # a bare O-word: a Fanuc-style program (keyword "")
        return label, ""
    return None


_LONG_LINE = re.compile(rb"[^\n]{%d}" % (MAX_LINE + 1))
_N_OR_O_LINE = re.compile(rb"(?m)^[ \t]*[/nNoO]")


def _unreadable_lines(data: bytes) -> List[Tuple[int, str]]:
    """(line index, error) of the lines of a file that LinuxCNC cannot read even where it
    skips them, in order: among the lines with a "(", those longer than it reads and
    those that start with an N word or an O-word, found by search (a file of plain lines
    costs a pass of the regex engine or two)."""
    starts = {m.start() for m in _N_OR_O_LINE.finditer(data)}
    at = 0
    while True:  # the lines with a comment
        hit = data.find(b"(", at)
        if hit < 0:
            break
        start = data.rfind(b"\n", 0, hit) + 1
        starts.add(start)
        end = data.find(b"\n", hit)
        at = len(data) if end < 0 else end + 1
    at = 0
    while True:  # the long ones
        hit = _LONG_LINE.search(data, at)
        if hit is None:
            break
        starts.add(data.rfind(b"\n", 0, hit.start()) + 1)
        end = data.find(b"\n", hit.start())
        at = len(data) if end < 0 else end + 1
    out: List[Tuple[int, str]] = []
    index, counted = 0, 0
    for start in sorted(starts):
        index += data.count(b"\n", counted, start)
        counted = start
        end = data.find(b"\n", start)
        raw = data[start:min(len(data) if end < 0 else end, start + MAX_LINE + 1)]
        try:
            message = _skipped_line_error(split_comments(raw.decode("latin-1"))[0])
        except ProgramError as exc:
            message = exc.message
        if message is not None:
            out.append((index, message))
    return out


def _skipped_line_error(code: str) -> Optional[str]:
    """LinuxCNC's error for the N word or the O-word label or keyword of a line it
    skips (``code``: as split_comments gives it), or None."""
    i = 1 if code.startswith("/") else 0
    if code.startswith("n", i):
        j = i + 1
        while j < len(code) and ((code[j] in _DIGITS) or code[j] == "."):
            j += 1
        if j == i + 1:
            return "Bad format unsigned integer"
        i = j
    if not code.startswith("o", i):
        return None
    i += 1
    if code.startswith("<", i):
        end = code.find(">", i)
        if end < 0:
            return None  # (refused as the line is run, if it is)
        i = end + 1
    else:
        j = i
        while j < len(code) and (code[j] in _DIGITS):
            j += 1
        if j == i:
            return None  # o#1, o[...]: not read here
        if code.startswith(".", j):
            k = j + 1
            while k < len(code) and (code[k] in _DIGITS):
                k += 1
            if code[j + 1:k].strip("0"):
                return "Non integer value for integer"
            j = k
        i = j
    if not code.startswith(_OWORD_KEYWORDS, i) and code[i:].strip("("):
        return "Unknown control command in o word"
    return None


def percent_line(raw: str) -> bool:
    """Whether a line is a ``%`` delimiter (the program's opening or closing one)."""
    return raw.strip().startswith("%") and split_comments(raw)[0] == "%"
