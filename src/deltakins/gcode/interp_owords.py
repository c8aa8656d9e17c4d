"""The O-words of the RS274/NGC interpreter (:mod:`deltakins.gcode.interp`): sub
definitions, calls and returns (subroutine files looked up on the search path), if /
elseif / else, while, do / while, repeat, break and continue, with LinuxCNC's skipping
of lines and its errors.  A mixin of :class:`~deltakins.gcode.interp.Interpreter`,
with no state of its own: the state (frames, subroutines, the files' indices) lives in
``Interpreter.__init__``."""
from __future__ import annotations

import os
import re
from bisect import bisect_left
from typing import List, Optional, Tuple

from .. import files, limits
from .errors import ProgramError
from .interp_params import _CALL_PARAMS, _CALL_SAVE, _CALL_ZEROS, _ZEROS
from .interp_source import (_OWORD_KEYWORDS, COMPUTED, _Frame, _Source, _unreadable_lines,
                            percent_line)
from .reader import Block


class _OWords:
    """O-word control flow and subroutine calls (a mixin of Interpreter)."""

    # -- O-words -------------------------------------------------------------------
    #
    # Bounded whatever the program: an O-word line costs the same each time it runs
    # (its targets are found by bisection in the file's index), and the open blocks
    # (frame.controls) do not grow with the lines executed: a block opened again (in a
    # loop) replaces the one of its label, and leaving a loop closes what it opened.

    def _o_word(self, block: Block, frame: _Frame) -> None:
        o = block.o
        assert o is not None
        kw, label = o.keyword, o.name
        here = (frame.index - 1, frame.start)  # this line: index, offset
        source = frame.source
        if kw == "m98":
            self._m98(block, frame)
            return
        if kw == "":  # a bare O line: a Fanuc-style program or subprogram, run through
            if len(self.frames) > 1 and not frame.m98:
                raise ProgramError("Fanuc 'O....' subroutine must be called with 'M98'")
            return
        if kw == "m99":  # (first on its line, in a subprogram: see Interpreter._block)
            if not frame.m98:
                raise ProgramError("'O.... endsub' or 'O.... return' must follow 'O.... sub' "
                                   "subroutine definition")
            self.globals["_value"] = 0.0
            self.globals["_value_returned"] = 0.0
            self._return(frame)
            return
        # (LinuxCNC reads no comment of an O-word line: no COMMENT, MSG, DEBUG...)
        if kw == "sub" and len(self.frames) > 1:
            # in a call, LinuxCNC defines nothing: the line is passed (and the sub's
            # lines after it run, its endsub returning from the call)
            if frame.m98:
                raise ProgramError("'O.... sub' subroutine must be called with 'O.... call'")
            return
        if kw == "sub":
            known = self.subs.get(label)
            if known is not None and known[0] is source and known[1] == here[0]:
                raise ProgramError(f"File:{frame.path} line:{frame.index} sub: o|{label}| "
                                   "found in illegal location")
            if known is not None and (known[0] is not source or known[1] != frame.index):
                raise ProgramError(f"File:{frame.path} line:{frame.index} redefining sub: "
                                   f"o|{label}| already defined in file:{known[0].path}")
            self.subs[label] = (source, frame.index, frame.offset)
            inner = self._next_sub(source, frame.index)
            end = self._computed(source, label, ("endsub",), frame.index,
                                 source.find(label, ("endsub",), frame.index),
                                 nested=-1 if inner is None else inner)
            self._skipping(source, frame.index, inner if end is None else
                           end[0] if inner is None else min(inner, end[0]))
            if inner is not None and (end is None or inner < end[0]):
                self.line = inner + 1
                raise ProgramError("Nested subroutine definition")
            if end is None:  # LinuxCNC skips to the end of the file looking for it
                self._no_end(source, frame.index, label, sub=True)
            frame.goto_after(end[0], end[1])
            return
        if kw == "call":
            self._call(label, o.args, frame)
            return
        if kw in ("endsub", "return"):
            if len(self.frames) == 1:
                raise ProgramError(f"{frame.index}: not in a subroutine definition: "
                                   f"'{_line_text(block.text)}'")
            if frame.m98:
                raise ProgramError("Fanuc 'O....' subroutine definition must end with 'M99'")
            # (whatever its label: LinuxCNC returns from the sub it is in)
            if o.expr_text:
                self.globals["_value"] = self.reader.evaluate(o.expr_text)
                self.globals["_value_returned"] = 1.0
            else:
                self.globals["_value"] = 0.0
                self.globals["_value_returned"] = 0.0
            self._return(frame)
            return
        if kw == "if":
            self._not_open(frame, kw, label, here)
            if self._condition(o):
                self._open(frame, "if", label, here, True)
            else:
                self._skip_if(frame, label, here)
            return
        if kw in ("elseif", "else"):
            top = self._control(frame, "if", label, block)
            # reached by falling out of a taken branch: skip to endif
            end = self._skip_to(frame, label, ("endif",), ("elseif", "else"), top)
            self._close(frame, top)
            frame.goto_after(end[0], end[1])
            return
        if kw == "endif":
            self._close(frame, self._control(frame, "if", label, block))
            return
        if kw == "do":
            self._open(frame, "do", label, here, None)
            return
        if kw == "while":
            top = self._find_control(frame, ("do",), label)
            if top is not None:  # the end of a do ... while
                if self._condition(o):
                    self._back_to(frame, top)
                    frame.goto_after(top[2], top[3])
                else:
                    self._close(frame, top)
                return
            top = self._find_control(frame, ("while",), label)
            self._not_open(frame, kw, label, here)
            if self._condition(o):
                if top is None:
                    self._open(frame, "while", label, here, None)
            else:
                if top is not None:
                    self._close(frame, top)
                end = self._skip_to(frame, label, ("endwhile",), ("break", "continue"),
                                    ("while", label, here[0]))
                frame.goto_after(end[0], end[1])
            return
        if kw == "endwhile":
            top = self._control(frame, "while", label, block)
            self._back_to(frame, top)
            frame.goto(top[2], top[3])  # back to the while, to test again
            return
        if kw == "repeat":
            self._not_open(frame, kw, label, here)
            count = self._condition(o, value=True)
            if count >= 1:
                self._open(frame, "repeat", label, here, int(count))
            else:
                end = self._skip_to(frame, label, ("endrepeat",), (), ("repeat", label, here[0]))
                frame.goto_after(end[0], end[1])
            return
        if kw == "endrepeat":
            top = self._control(frame, "repeat", label, block)
            top[4] -= 1
            if top[4] > 0:
                self._back_to(frame, top)
                frame.goto_after(top[2], top[3])
            else:
                self._close(frame, top)
            return
        if kw in ("break", "continue"):  # LinuxCNC: for while and do loops only
            top = self._find_control(frame, ("while", "do"), label)
            if top is None:
                found = self._find_control(frame, ("if", "repeat"), label)
                if found is None:
                    raise ProgramError(f"{frame.index}: undefined O-word label: "
                                       f"'{_line_text(block.text)}'")
                raise ProgramError(_wrong_label(kw, label, frame.index, block.text, found))
            ends = {"while": ("endwhile",), "do": ("while",)}[top[0]]
            end = self._skip_to(frame, label, ends, ("break", "continue"), top)
            if kw == "break":
                self._close(frame, top)
                frame.goto_after(end[0], end[1])
            else:
                self._back_to(frame, top)
                if top[0] == "while":
                    frame.goto(top[2], top[3])
                else:
                    frame.goto(end[0], end[1])
            return
        raise ProgramError(f"Unknown o-word {kw}")  # pragma: no cover

    def _open(self, frame: _Frame, kind: str, label: str, here: Tuple[int, int], extra) -> None:
        """A block opens: one of the same label still open is this very line run again,
        closed with all inside it; another line's is LinuxCNC's duplicate label."""
        controls = frame.controls
        self._not_open(frame, kind, label, here)
        for k, entry in enumerate(controls):
            if entry[1] == label:
                del controls[k:]
                break
        controls.append([kind, label, here[0], here[1], extra])

    def _not_open(self, frame: _Frame, kind: str, label: str, here: Tuple[int, int]) -> None:
        """LinuxCNC's duplicate label: a block opening (``kind`` at ``here``) while
        another line's block of its label is open."""
        for entry in frame.controls:
            if entry[1] == label and entry[2] != here[0]:
                raise ProgramError(_wrong_label(kind, label, frame.index,
                                                frame.source.line_at(here[1])[0], entry))

    def _close(self, frame: _Frame, entry) -> None:
        """A block ends: it and any block left open inside it."""
        controls = frame.controls
        del controls[_position(controls, entry):]

    def _back_to(self, frame: _Frame, entry) -> None:
        """A loop goes round again: the blocks opened inside it are left."""
        controls = frame.controls
        del controls[_position(controls, entry) + 1:]

    def _condition(self, o, value: bool = False) -> float:
        if not o.expr_text.startswith("["):
            raise ProgramError(f"Left bracket missing after '{o.keyword}'")
        result = self.reader.evaluate(o.expr_text)
        if result - result != 0.0:  # never: the reader refuses such calculations
            raise ProgramError(f"the value of {o.keyword} o<{o.name}> is not finite ({result})")
        return result if value else (1.0 if result != 0.0 else 0.0)

    def _find_control(self, frame: _Frame, kinds, label: str):
        for entry in reversed(frame.controls):
            if entry[1] == label and entry[0] in kinds:
                return entry
        return None

    def _control(self, frame: _Frame, kind: str, label: str, block: Block):
        """The open block an O-word line closes or continues, or LinuxCNC's error."""
        entry = self._find_control(frame, (kind,), label)
        if entry is not None:
            return entry
        kw = block.o.keyword if block.o is not None else kind
        found = self._find_control(frame, ("if", "do", "while", "repeat"), label)
        if found is not None:  # the label opens another kind of block
            raise ProgramError(_wrong_label(kw, label, frame.index, block.text, found))
        opener = {"if": ("if",), "while": ("while",), "repeat": ("repeat",)}[kind]
        earlier = frame.source.find(label, opener, 0)
        if earlier is not None and earlier[0] < frame.index - 1:
            # a block of this label that has ended: LinuxCNC goes on, deltakins refuses
            raise ProgramError(f"{kw} o<{label}> without {kind}")
        raise ProgramError(f"{frame.index}: undefined O-word label: '{_line_text(block.text)}'")

    def _next_sub(self, source: _Source, begin: int) -> Optional[int]:
        """The index of the first ``sub`` line at or after line index ``begin``."""
        lines = self._sub_lines.get(source.path)
        if lines is None:
            # (a bare O line too: a Fanuc-style program is a definition as well)
            lines = sorted(i for table in source.owords.values() for kw in ("sub", "")
                           if kw in table for i in table[kw][0])
            self._sub_lines[source.path] = lines
        k = bisect_left(lines, begin)
        return lines[k] if k < len(lines) else None

    def _skipping(self, source: _Source, begin: int, end: Optional[int]) -> None:
        """LinuxCNC reads the lines it skips (line indices ``begin`` to ``end``, not
        included; None: to the end of the file) as far as their comments, length, N word
        and O-word label and keyword: an error there is its error, at that line."""
        bad = self._unreadable.get(source.path)
        if bad is None:
            bad = self._unreadable[source.path] = _unreadable_lines(source.data)
        k = bisect_left(bad, (begin, ""))
        if k < len(bad) and (end is None or bad[k][0] < end):
            self.line = bad[k][0] + 1
            raise ProgramError(bad[k][1])

    def _no_end(self, source: _Source, begin: int, label: str, sub: bool = False):
        """A block skipped from line index ``begin`` to its end, which the file does not
        have: LinuxCNC reads on to the end of the file, or to the program's closing
        ``%``, where it says which block it looked for (``O<label>`` for a sub's
        definition, ``O#<label>`` for another block)."""
        end = (_closing_percent(source, begin)
               if self.percent and source is self.frames[0].source else None)
        if end is not None:
            self.line = end + 1
            raise ProgramError(f"Failed to find sub 'O{'' if sub else '#'}{label}' before EOF")
        self.line = source.last_line
        raise ProgramError("File ended with no percent sign or program end")

    def _skip_if(self, frame: _Frame, label: str, here: Tuple[int, int]) -> None:
        """From a false if/elseif: to the next elseif (tested), else or endif.  The block
        opened is the if's (``here``, its line), whichever branch runs."""
        source = frame.source
        while True:
            index, offset, kw = self._skip_to(frame, label, ("elseif", "else", "endif"), (),
                                              ("if", label, here[0]))
            frame.goto_after(index, offset)
            self.line = frame.index
            if kw == "endif":
                return
            if kw == "else":
                self._open(frame, "if", label, here, True)
                return
            block = self.reader.read(source.line_at(offset)[0])
            assert block.o is not None
            if self._condition(block.o):
                self._open(frame, "if", label, here, True)
                return

    def _skip_to(self, frame: _Frame, label: str, targets, passing, entry) -> Tuple[int, int, str]:
        """The next line ``o<label> TARGET`` after this one, as LinuxCNC skips to it for
        the block ``entry`` (kind, label, line index): a line of the label on the way
        that is not one of ``passing`` (nor a sub's) is an error at that line; if there
        is none, the file ends."""
        source = frame.source
        begin = frame.index
        while True:
            nxt = source.find(label, _OWORD_KEYWORDS, begin)
            nxt = self._computed(source, label, _OWORD_KEYWORDS, begin, nxt)
            self._skipping(source, begin, None if nxt is None else nxt[0])
            if nxt is None:
                self._no_end(source, begin, label)
            index, offset, kw = nxt
            if kw in targets:
                return nxt
            if kw not in passing and kw not in ("sub", "endsub", "return", "call"):
                self.line = index + 1
                raise ProgramError(_wrong_label(kw, label, index + 1,
                                                source.line_at(offset)[0], entry))
            begin = index + 1

    def _computed(self, source: _Source, label: str, keywords, begin: int, found,
                  nested: Optional[int] = None):
        """``found`` (the next line ``o<label> KEYWORD`` from line index ``begin``, or
        None), or a line before it whose label is computed (o#1, o[...]) and is this
        one, read as LinuxCNC reads the lines it passes (its errors at that line).
        ``nested``: in a sub's definition, the index of the first sub line of a label
        not computed (-1: none): a computed one before it is a nested definition."""
        while True:
            computed = source.find(COMPUTED, ("computed",), begin)
            if computed is None or (found is not None and computed[0] > found[0]):
                return found
            self._skipping(source, begin, computed[0])
            line, self.line = self.line, computed[0] + 1
            self.reader.label_only = True  # its label and keyword, not what follows
            try:  # (an error is this line's)
                o = self.reader.read(source.line_at(computed[1])[0]).o
            finally:
                self.reader.label_only = False
            self.line = line
            if o is not None and o.name == label and o.keyword in keywords:
                return computed[0], computed[1], o.keyword
            if (nested is not None and o is not None and o.keyword in ("sub", "")
                    and (nested < 0 or computed[0] < nested)):
                self.line = computed[0] + 1
                raise ProgramError("Nested subroutine definition")
            begin = computed[0] + 1

    def _call(self, label: str, args: List[float], frame: _Frame) -> None:
        # LinuxCNC 2.9 runs 9 nested calls and refuses the 10th (rs274 -g, a recursive
        # sub printing #<_call_level>): the same here, a list of frames, not recursion
        if len(self.frames) > limits.MAX_CALL_DEPTH:
            raise ProgramError("Too many subroutine levels")
        if label in self.subs:
            source, index, offset = self.subs[label]
        else:
            if label in self.fanuc_subs:
                self._wrong_kind(self.fanuc_subs[label], False)
            # (LinuxCNC looks after the call: a bare O<label> there is its error)
            here = frame.source.find(label, ("sub", ""), frame.index)
            if here is None:
                here = frame.source.find(label, ("sub",), 0)
            if here is not None:
                source = frame.source
                index, offset = here[0] + 1, source.after(here[1])
                if here[2] == "":
                    self._wrong_kind((source, index, offset), False)
                self.subs[label] = (source, index, offset)
            else:
                source, index, offset = self._external(label)
        new = _Frame(source, index, offset)
        new.sub_name = label
        new.call_line = frame.index
        params = self.params
        try:
            new.saved = _CALL_SAVE(params)
        except KeyError:  # (until each of #1-#30 has been set)
            new.saved = tuple(map(params.get, _CALL_PARAMS, _ZEROS))
        # #1-#30: the arguments, 0 past them
        params.update(_CALL_ZEROS)
        params.update(zip(_CALL_PARAMS, args))
        self.globals.pop("_value_returned", None)
        self.globals["_value_returned"] = 0.0
        self.frames.append(new)

    def _external(self, label: str, fanuc: bool = False) -> Tuple[_Source, int, int]:
        """o<label> from the file label.ngc, looked up in the program's folder and the
        search path only: a name that is a path is refused.  ``fanuc``: for an M98
        (the file's O<label> line; None if there is no such file)."""
        bad = next((c for c in ("/", "\\", "\x00") if c in label), None)
        if bad is not None:
            raise ProgramError(f"o<{label}> call: a subroutine name cannot contain "
                               f"{bad!r}: its file is looked up by name in the program's "
                               "folder and the subroutine path, never elsewhere")
        for folder in self.search_path:
            candidate = os.path.join(folder, f"{label}.ngc")
            if not os.path.exists(candidate):
                continue
            try:
                source = _Source(candidate, files.read_text(
                    candidate, limits.MAX_PROGRAM_FILE_BYTES, encoding="latin-1"))
            except files.InputFileError as exc:
                raise ProgramError(f"o<{label}> call: {exc}") from None
            self.files_read.append(candidate)
            start = source.find(label, ("sub", ""), 0)
            if start is None:  # LinuxCNC reads the file to its end for it
                self.file, self.line = candidate, source.last_line
                raise ProgramError(f"EOF in file:{candidate} seeking o-word: o<{label}> "
                                   "from line: 0")
            found = (source, start[0] + 1, source.after(start[1]))
            if start[2] == "" or fanuc:
                if (start[2] == "") != fanuc:
                    self._wrong_kind(found, fanuc)
                self.fanuc_subs[label] = found
                return found
            self.subs[label] = found
            return found
        if fanuc:
            return None
        # LinuxCNC reads on to the end of the file for it
        frame = self.frames[-1]
        raise ProgramError(f"EOF in file:{frame.path} seeking o-word: o<{label}> from line: "
                           f"{frame.index}")

    def _wrong_kind(self, found: Tuple[_Source, int, int], fanuc: bool):
        """LinuxCNC's error at the definition line of a sub called the other way: an
        ``o<n> sub`` by an M98 (``fanuc``), a bare O<n> by an ``o<n> call``."""
        source, index = found[0], found[1]
        self.file, self.line = source.path, index
        raise ProgramError("'O.... sub' subroutine must be called with 'O.... call'" if fanuc
                           else "Fanuc 'O....' subroutine must be called with 'M98'")

    # -- Fanuc-style subprograms: M98 P<n> [L<count>], O<n> ... M99 ---------------

    def _m98(self, block: Block, frame: _Frame) -> None:
        """M98 P<n> L<count> (first on its line): the subprogram O<n>, count times (L0:
        none; no L: once), #1-#30 shared with the caller, as LinuxCNC runs it: the
        line's other words are read, not run.  Found where LinuxCNC finds it: known
        already, in the file <n>.ngc on the search path, or after this line in this
        file."""
        label = block.o.name
        if len(self.frames) > limits.MAX_CALL_DEPTH:
            raise ProgramError("Too many subroutine levels")
        if any(letter in block.words for letter in "xyzabcuvw") and \
                (self.motion is None or self.motion == 800):
            raise ProgramError("Cannot use axis values without a g code that uses them")
        count = block.words.get("l")
        again = False
        if count is not None:
            if frame.m98_loop == -1:  # the first of its runs
                frame.m98_loop = int(count)
            frame.m98_loop -= 1
            again = frame.m98_loop > 0
            if not again:
                frame.m98_loop = -1
            if count == 0:
                # LinuxCNC enters the call's level and then calls nothing: the lines
                # after this one run at that level (#<_call_level> one more; an M99
                # returns to the line after this one, running them again)
                new = _Frame(frame.source, frame.index, frame.offset)
                new.sub_name = label
                new.m98 = True
                new.call_line = frame.index
                self.frames.append(new)
                return
        if label in self.fanuc_subs:
            found = self.fanuc_subs[label]
        elif label in self.subs:
            found = self.subs[label]
            self._wrong_kind(found, True)
        else:
            found = self._external(label, fanuc=True) if label.isdigit() else None
            if found is None:
                source = frame.source
                here = self._computed(source, label, ("", "sub"), frame.index,
                                      source.find(label, ("", "sub"), frame.index))
                self._skipping(source, frame.index, None if here is None else here[0])
                if here is None:  # LinuxCNC reads on to the end of the file for it
                    raise ProgramError(f"EOF in file:{frame.path} seeking o-word: "
                                       f"o<{label}> from line: {frame.index}")
                found = (source, here[0] + 1, source.after(here[1]))
                if here[2] == "sub":
                    self._wrong_kind(found, True)
                self.fanuc_subs[label] = found
        if again:  # back to this line when the subprogram returns
            frame.goto(frame.index - 1, frame.start)
        source, index, offset = found
        new = _Frame(source, index, offset)
        new.sub_name = label
        new.m98 = True
        new.call_line = frame.index
        self.frames.append(new)

    def _return(self, frame: _Frame) -> None:
        if not frame.m98:  # (an M98's subprogram shares #1-#30 with its caller)
            self.params.update(zip(_CALL_PARAMS, frame.saved))
        self.frames.pop()


def _line_text(raw: str) -> str:
    """A line's text as LinuxCNC quotes it in its O-word errors: as written, without
    the blanks at its end."""
    return raw.rstrip(" \t\r\n\v\f")


def _wrong_label(kw: str, label: str, line: int, raw: str, entry) -> str:
    """LinuxCNC's error for the O-word line ``kw`` (at ``line``, its text ``raw``) of a
    label that opens another block, ``entry`` (kind, label, line index)."""
    text, kind, where = _line_text(raw), entry[0], entry[2] + 1
    found = f"(found '{kind}' in line {where})"
    if kw in ("else", "elseif"):
        return f"{line}: no matching 'if' label: '{text}' {found}"
    if kw == "endif":
        return f"{line}: no matching label: '#{label}' {found}: '{text}'"
    if kw in ("break", "continue"):
        return f"{line}: no matching while/do label: '{text}' {found}"
    if kw == "if":
        return f"{line}: duplicate O-word label - already defined in line {where}: '{text}'"
    if kw in ("while", "repeat", "do"):
        return f"{line}: duplicate O-word label: '{text}' - defined in line {where}"
    return f"{line}: no matching label: '{text}' {found}"


def _position(controls: List[list], entry) -> int:
    for k in range(len(controls) - 1, -1, -1):
        if controls[k] is entry:
            return k
    raise ProgramError("internal: lost O-word block")  # pragma: no cover


_PERCENT = re.compile(rb"(?m)^[ \t\r\f\v]*%")


def _closing_percent(source: _Source, begin: int) -> Optional[int]:
    """The line index of the first ``%`` line (the program's closing one) at or after
    line index ``begin``, or None."""
    data, index, at = source.data, 0, 0
    for m in _PERCENT.finditer(data):
        index += data.count(b"\n", at, m.start())
        at = m.start()
        raw = source.line_at(m.start())[0]
        if index >= begin and percent_line(raw):
            return index
    return None
