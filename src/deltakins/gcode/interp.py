"""The RS274/NGC interpreter: modal state, LinuxCNC's order of execution within a block,
O-word control flow, and canonical commands out.

``Interpreter(path).run()`` yields :class:`~deltakins.gcode.canon.Canon` commands in
program order, streaming (a program of any length runs in constant memory).  Every
error is a :class:`~deltakins.gcode.errors.GCodeError` naming the file and line.

Machine units: LinuxCNC keeps the coordinate-system, G92, G28 and G30 parameters
(#5161-#5389) in machine units; deltakins' machines are metric (``machine_units="mm"``),
LinuxCNC's standalone ``rs274`` runs with inches, which ``deltakins canon`` copies so
that its output can be compared with rs274's to the digit.
"""
from __future__ import annotations

import math
import operator
import os
import re
import struct
from array import array
from bisect import bisect_left
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from .. import files, limits
from .._gcode import ffi, lib
from .canon import Canon
from .compiled import run_lines
from .errors import GCodeError, ProgramError
from .reader import _DIGITS, MAX_LINE, WORD_LETTERS, Block, LineReader, ParamKey, split_comments

AXES = "xyzabcuvw"  # every axis LinuxCNC has, in its order (positions, #5161.., #5420..)
RS274_AXES = "xyzabc"  # the standalone rs274's machine: a U V W word is "Bad character"
LINEAR = (0, 1, 2, 6, 7, 8)  # lengths (program units); the others are angles (deg)
MM_PER_INCH = 25.4

# G codes (in tenths) by modal group, as LinuxCNC groups them
G_GROUPS = {
    0: (40, 53, 100, 280, 281, 300, 301, 530, 920),
    1: (0, 10, 20, 30, 800),
    2: (170, 180, 190),
    3: (900, 910),
    4: (901, 911),
    5: (930, 940),
    6: (200, 210),
    7: (400,),
    8: (490,),
    10: (980, 990),
    12: (540, 550, 560, 570, 580, 590, 591, 592, 593),
    13: (610, 611, 640),
    # LinuxCNC 2.9 takes G92.1/G92.2/G92.3 beside another code of group 0 (G4, G92...),
    # after it and before the motion
    11: (921, 922, 923),
}
GROUP_OF_G = {code: group for group, codes in G_GROUPS.items() for code in codes}
M_GROUPS = {
    4: (0, 1, 2, 30, 60, 99),
    5: (62, 63, 64, 65, 66, 67, 68),
    7: (3, 4, 5),
    8: (7, 8, 9),
}
GROUP_OF_M = {code: group for group, codes in M_GROUPS.items() for code in codes}
UNSUPPORTED_G = {
    330: "G33 (spindle synchronized motion)", 331: "G33.1 (rigid tapping)",
    382: "G38.2 (probing)", 383: "G38.3 (probing)", 384: "G38.4 (probing)",
    385: "G38.5 (probing)", 410: "G41 (cutter compensation)", 411: "G41.1",
    420: "G42 (cutter compensation)", 421: "G42.1", 430: "G43 (tool length offset)",
    431: "G43.1", 432: "G43.2", 50: "G5 (spline)", 51: "G5.1", 52: "G5.2", 70: "G7",
    80: "G8", 730: "G73 (canned cycle)", 760: "G76", 810: "G81 (canned cycle)",
    820: "G82", 830: "G83", 840: "G84", 850: "G85", 860: "G86", 870: "G87", 880: "G88",
    890: "G89", 950: "G95 (feed per revolution)", 960: "G96", 970: "G97",
    171: "G17.1", 181: "G18.1", 191: "G19.1", 520: "G52 (local offsets)",
    700: "G70 (lathe cycle)", 710: "G71 (lathe cycle)", 711: "G71.1", 712: "G71.2",
    720: "G72 (lathe cycle)", 721: "G72.1", 722: "G72.2", 740: "G74 (canned cycle)",
}
# M codes LinuxCNC has that deltakins refuses, by name (it has no overrides to switch)
UNSUPPORTED_M = {6: "M6 (tool change)", 61: "M61 (tool change)",
                 48: "M48 (feed and spindle overrides on)", 49: "M49 (overrides off)",
                 50: "M50 (feed override control)", 51: "M51 (spindle override control)",
                 52: "M52 (adaptive feed control)", 53: "M53 (feed stop control)",
                 19: "M19 (spindle orientation)", 70: "M70 (save modal state)",
                 71: "M71 (invalidate modal state)", 72: "M72 (restore modal state)",
                 73: "M73 (save and autorestore modal state)",
                 98: "M98 (Fanuc-style subroutine call)"}
ARC_TOLERANCE = {"mm": 0.005, "in": 0.0005}  # LinuxCNC's radius mismatch tolerance
# dk_gcmd as struct reads it: kind, line, n, rotation, v[9] (checked against the C
# layout at import)
_GCMD = struct.Struct("=4i9d")
assert _GCMD.size == ffi.sizeof("dk_gcmd")


# the first bytes of lines that are never plain motion lines (O-words, comments,
# parameter settings, empty lines): not offered to the fast path, which would refuse them
_NOT_PLAIN = frozenset(b"oO(;#%/\n")


def _g(code: int) -> str:
    return f"G{code // 10}" if code % 10 == 0 else f"G{code // 10}.{code % 10}"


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
                 "controls", "sub_name")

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

    @property
    def path(self) -> str:
        return self.source.path

    def goto(self, index: int, offset: int) -> None:
        """Continue at the line ``index`` (starting at ``offset``)."""
        self.index, self.offset = index, offset

    def goto_after(self, index: int, offset: int) -> None:
        """Continue after the line ``index`` (starting at ``offset``)."""
        self.index, self.offset = index + 1, self.source.after(offset)


class Interpreter:
    """Interprets one program file; iterate :meth:`run` for its canonical commands."""

    def __init__(self, path: "str | os.PathLike[str]", *, search_path: Sequence[str] = (),
                 block_delete: bool = False, machine_units: str = "mm",
                 preamble: bool = True, max_lines: Optional[int] = None,
                 fast: bool = True, wait_result: Optional[Callable[[tuple], float]] = None,
                 axes: str = RS274_AXES, units: str = "mm", compiled: bool = True):
        """``wait_result``: what an M66 wait ended with, for #5399, asked of it (with
        the wait's (index, analog, mode, timeout)) when the line after the M66 is read,
        that is once the wait is over where the interpreter runs ahead of motion no
        further than the planner asks (deltakins run: the motion module's result).
        None: #5399 is left as it is, as LinuxCNC's standalone rs274 leaves it.
        ``units``: the program's length units until a G20 or G21 ("mm" as rs274's; a
        LinuxCNC machine starts in its [TRAJ]LINEAR_UNITS, see options_from_ini).
        ``compiled``: lines that run again run compiled (.compiled; False: every line
        read from its text, as the tests compare)."""
        self.path = os.fspath(path)
        self.wait_result = wait_result
        # the machine's axes ([TRAJ]COORDINATES): another axis' word is "Bad character",
        # as LinuxCNC's interpreter says of an axis its machine does not have
        self.axes_off = frozenset(AXES) - frozenset(axes.lower())
        # the canonical commands carry x y z a b c, as rs274's; u v w too on a machine
        # with any of them (LinuxCNC's canon has nine positions)
        self.width = 9 if frozenset("uvw") - self.axes_off else 6
        self._axes_off_mask = sum(1 << (ord(c) - ord("a")) for c in self.axes_off)
        self._wait_pending: Optional[tuple] = None
        # subroutine files: the program's folder, then the given ones (LinuxCNC's
        # SUBROUTINE_PATH, see options_from_ini).  Not the current folder: LinuxCNC's is
        # its configuration's folder, a deltakins command's is wherever it was typed, and
        # a program must not mean something else there.
        folders = [os.path.dirname(os.path.abspath(self.path)), *search_path]
        self.search_path = list(dict.fromkeys(os.path.abspath(f) for f in folders))
        self.block_delete = block_delete
        if machine_units not in ("mm", "in"):
            raise ValueError("machine_units must be 'mm' or 'in'")
        self.machine_units = machine_units
        self.preamble = preamble
        # lines executed before an endless loop is assumed (None: the default limit)
        self.max_lines = _max_lines(max_lines)
        self.fast = fast  # plain motion lines through csrc/gcode/dk_gcode.c
        self._fast_buf: Any = None  # cffi buffers, made when first needed
        # lines that run again, compiled (.compiled): file -> line offset -> its code
        self._compiled: Optional[Dict[Any, Dict[int, Any]]] = {} if compiled else None
        self.executed = 0
        self.out: List[Canon] = []
        self.reader = LineReader(self.get_param, self.named_exists,
                                 WORD_LETTERS | (frozenset("uvw") - self.axes_off))
        self.params: Dict[int, float] = {}
        self.globals: Dict[str, float] = {}
        if units not in ("mm", "in"):
            raise ValueError("units must be 'mm' or 'in'")
        self.units = units
        self.pos = [0.0] * 9
        self.g5x_index = 1
        self.g5x = [0.0] * 9
        self.rotation = 0.0  # deg, the current coordinate system's XY rotation
        self.g92 = [0.0] * 9
        self.motion: Optional[int] = None  # G80 at start
        self.plane = 170
        self.absolute = True
        self.ijk_absolute = False
        self.inverse_time = False
        self.feed = 0.0
        self.speed = 0.0
        self.frames: List[_Frame] = []
        self.line = 0
        self.file = self.path
        self.n: Optional[int] = None
        self.ended = False
        self.percent = False
        self.subs: Dict[str, Tuple[_Source, int, int]] = {}  # label -> source, line, offset
        self.files_read: List[str] = []  # the subroutine files read, in order
        self._sub_lines: Dict[str, List[int]] = {}  # file -> its sub lines (indices)
        self._unreadable: Dict[str, List[Tuple[int, str]]] = {}  # file -> see _skipping
        self.params[5220] = 1.0
        self.globals.update({"_value": 0.0, "_value_returned": 0.0})
        self.spindle_on = False
        self.mist = self.flood = False  # M7, M8 until M9 or the end (#<_mist>, #<_flood>)

    # -- output --------------------------------------------------------------------

    def emit(self, name: str, *args) -> None:
        # the last guard of the fault model: no canonical command carries inf or NaN,
        # whatever computed it (rs274 prints them: STRAIGHT_TRAVERSE(inf, ...))
        for value in args:
            if value.__class__ is float and value - value != 0.0:
                self._not_finite_command(name, args)
        self.out.append(Canon(name, args, self.file, self.line, self.n))

    def _not_finite_command(self, name: str, args) -> None:
        shown = ", ".join(f"{v:.4f}" if v.__class__ is float else str(v) for v in args)
        raise ProgramError(f"{name}({shown}) would carry a value that is not finite: "
                           "the numbers of this line are out of range")

    # -- running -------------------------------------------------------------------

    def run(self) -> Iterator[Canon]:
        source = self._read_source(self.path)
        self.frames.append(_Frame(source, 0, 0))
        if self.preamble:
            self.emit("USE_LENGTH_UNITS", self.units)
            self.emit("SET_G5X_OFFSET", 1, *self.g5x[:self.width])
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])
            self.emit("SET_XY_ROTATION", 0.0)
            self.emit("SET_FEED_REFERENCE", "CANON_XYZ")
            self.emit("ON_RESET")
            yield from self._flush()
        while not self.ended:
            if self._wait_pending is not None:  # the wait before this line is over
                self._set_wait_result()
            frame = self.frames[-1]
            source = frame.source
            if frame.offset >= len(source.data):
                self.file, self.line = source.path, source.last_line
                if len(self.frames) > 1:  # (a sub's file: LinuxCNC's words for its end)
                    self._fail("File ended with no percent sign or program end")
                if self.percent:
                    self._fail("File ended with no percent sign")
                self._fail("File ended with no percent sign or program end")
            if (self.fast and not self.inverse_time and source.data[frame.offset] not in _NOT_PLAIN
                    and (self._compiled is None
                         or frame.offset not in self._compiled.get(source, ()))  # (.compiled)
                    and self._fast_lines(frame)):
                yield from self._flush()
                continue
            frame.start = frame.offset
            raw, frame.offset = source.line_at(frame.offset)
            frame.index += 1
            self.file, self.line = source.path, frame.index
            self.n = None
            self.executed += 1
            if self.executed > self.max_lines:
                self._fail(_too_many_lines(self.max_lines))
            try:
                # this line and the compiled ones after it (.compiled), or this line read
                if self._compiled is None or not (yield from run_lines(self, frame)):
                    self._line(raw, frame)
            except ProgramError as exc:
                raise GCodeError(self.file, self.line, exc.message) from None
            except GCodeError:
                raise
            except (ArithmeticError, ValueError) as exc:
                raise GCodeError(self.file, self.line, f"cannot evaluate: {exc}") from None
            yield from self._flush()
        self.n = None
        if self.preamble:
            self.emit("ON_RESET")
            self.emit("ON_RESET")
        yield from self._flush()

    def _check_state(self) -> None:
        """The modal state stays finite (a position overflows in G20/G21 or G92
        arithmetic before any command carries it): refused at the line that did it."""
        total = sum(self.pos) + sum(self.g5x) + sum(self.g92) + self.feed + self.rotation
        if total - total == 0.0:
            return
        for what, values in (("position", self.pos), ("coordinate system offset", self.g5x),
                             ("G92 offset", self.g92)):
            for axis, value in zip(AXES, values):
                if value - value != 0.0:
                    raise ProgramError(f"the {axis.upper()} {what} is not finite ({value}): "
                                       "the numbers of this line are out of range")
        for what, value in (("feed rate", self.feed), ("XY rotation", self.rotation)):
            if value - value != 0.0:
                raise ProgramError(f"the {what} is not finite ({value})")

    _FAST_KINDS = {lib.DK_GCMD_FEED_RATE: "SET_FEED_RATE", lib.DK_GCMD_TRAVERSE: "STRAIGHT_TRAVERSE",
                   lib.DK_GCMD_FEED: "STRAIGHT_FEED", lib.DK_GCMD_ARC: "ARC_FEED"}

    def _fast_lines(self, frame: _Frame) -> int:
        """Run the plain motion lines ahead in C; 0 if the next line is not one."""
        if self._fast_buf is None:
            self._fast_buf = (ffi.new("dk_gstate *"), ffi.new("dk_gcmd[]", 4096),
                              ffi.new("ptrdiff_t *"), ffi.new("ptrdiff_t *"))
        st, cmds, offset, ncmds = self._fast_buf
        st.pos = self.pos[:6]  # (a line naming u v w is not plain: they stay)
        st.feed = self.feed
        st.motion = -1 if self.motion is None else self.motion
        st.plane = self.plane
        st.absolute = self.absolute
        st.ijk_absolute = self.ijk_absolute
        st.arc_tolerance = ARC_TOLERANCE[self.units]
        st.axes_off = self._axes_off_mask  # a line naming one goes to Python, which says so
        offset[0] = frame.offset
        # the executed-lines guard counts these lines too: at the limit, the line goes
        # to the Python interpreter, which stops there
        budget = min(2048, self.max_lines - self.executed)
        data = frame.source.data
        done = lib.dk_gcode_plain(st, data, len(data), offset, budget, cmds, 4096, ncmds)
        if done <= 0:
            return 0
        first = frame.index
        count = ncmds[0]
        # read the records with struct: one conversion instead of a cffi access a field
        records = _GCMD.iter_unpack(ffi.buffer(cmds, count * _GCMD.size))
        out, names, path = self.out, self._FAST_KINDS, frame.path
        uvw = tuple(self.pos[6:self.width])
        args: Tuple[float, ...]
        for kind, line, n, rot, v0, v1, v2, v3, v4, v5, v6, v7, v8 in records:
            total = v0 + v1 + v2 + v3 + v4 + v5 + v6 + v7 + v8
            if total - total != 0.0 and not all(map(math.isfinite, (v0, v1, v2, v3, v4, v5,
                                                                     v6, v7, v8))):
                # the C code hands such lines over: never here
                self.file, self.line = path, first + line + 1
                self._fail("internal: the fast path computed a value that is not finite")
            if kind == 4:
                args = (v0, v1, v2, v3, rot, v4, v5, v6, v7) + uvw
            elif kind == 1:
                args = (v0,)
            else:
                args = (v0, v1, v2, v3, v4, v5) + uvw
            out.append(Canon(names[kind], args, path, first + line + 1, None if n < 0 else n))
        self.pos[:6] = list(st.pos)
        self.feed = st.feed
        self.motion = None if st.motion < 0 else st.motion
        frame.index += done
        frame.offset = offset[0]
        self.executed += done
        self.file, self.line = path, frame.index
        return done

    def _flush(self) -> Iterator[Canon]:
        if self.out:
            out, self.out = self.out, []
            yield from out

    def _fail(self, message: str):
        raise GCodeError(self.file, self.line, message)

    def _read_source(self, path: str) -> _Source:
        """The program file, read with the fault model's bounds (a regular file of at
        most limits.MAX_PROGRAM_FILE_BYTES): else ``FILE: message``."""
        try:
            return _Source(path, files.read_text(path, limits.MAX_PROGRAM_FILE_BYTES,
                                                 encoding="latin-1"))
        except files.InputFileError as exc:
            raise GCodeError(path, 0, exc.message) from None

    # -- one line ------------------------------------------------------------------

    def _line(self, raw: str, frame: _Frame) -> None:
        stripped = raw.strip()
        if stripped.startswith("%") and split_comments(raw)[0] == "%":
            if frame is self.frames[0] and not self.percent and self._is_first_code_line(frame):
                self.percent = True
                return
            if self.percent:
                self.ended = True
                return
            raise ProgramError("Bad character '%' used")
        self._block(self.reader.read(raw), frame)

    def _block(self, block: Block, frame: _Frame) -> None:
        """A line, read (by the reader, or by its compiled code: .compiled)."""
        if block.delete and self.block_delete:
            return
        if self.axes_off:
            for letter in block.words:
                if letter in self.axes_off:
                    raise ProgramError(f"Bad character '{letter}' used")
        if block.o is not None:
            self._o_word(block, frame)
            return
        for key, value in block.settings:
            self.set_param(key, value)
        self.n = block.n
        self._execute(block)
        self._check_state()  # (O-word lines change no position, offset or feed)

    def _is_first_code_line(self, frame: _Frame) -> bool:
        """Whether the lines before this one have no code (a '%' line is the first code
        line only once: this runs at most once or twice a program)."""
        offset = 0
        for _ in range(frame.index - 1):
            raw, offset = frame.source.line_at(offset)
            try:
                if split_comments(raw)[0]:
                    return False
            except ProgramError:
                return False
        return True

    # -- parameters ----------------------------------------------------------------

    def _to_machine(self, v: float) -> float:
        if self.units == self.machine_units:
            return v
        return v * MM_PER_INCH if self.units == "in" else v / MM_PER_INCH

    def _from_machine(self, v: float) -> float:
        if self.units == self.machine_units:
            return v
        return v / MM_PER_INCH if self.units == "in" else v * MM_PER_INCH

    def get_param(self, key: ParamKey) -> float:
        value = self._param(key)
        if value - value != 0.0:  # a stored offset that overflowed: never read as a number
            name = f"#{key}" if isinstance(key, int) else f"#<{key}>"
            raise ProgramError(f"parameter {name} is not finite ({value})")
        return value

    def _param(self, key: ParamKey) -> float:
        if isinstance(key, int):
            if 5420 <= key <= 5428:  # x y z a b c u v w
                return self.pos[key - 5420]
            return self.params.get(key, 0.0)
        special = self._named_special(key)
        if special is not None:
            return special
        scope = self.globals if key.startswith("_") else self.frames[-1].locals
        if key not in scope:
            raise ProgramError(f"Named parameter #<{key}> not defined")
        return scope[key]

    def _named_special(self, key: str) -> Optional[float]:
        if not key.startswith("_"):
            return None
        k = key[1:]
        if len(k) == 1 and k in AXES:
            return self.pos[AXES.index(k)]
        table = {
            "line": float(self.line),
            "motion_mode": float(self.motion if self.motion is not None else 800),
            "plane": float(self.plane),
            "metric": 1.0 if self.units == "mm" else 0.0,
            "imperial": 1.0 if self.units == "in" else 0.0,
            "absolute": 1.0 if self.absolute else 0.0,
            "incremental": 0.0 if self.absolute else 1.0,
            "inverse_time": 1.0 if self.inverse_time else 0.0,
            "units_per_minute": 0.0 if self.inverse_time else 1.0,
            "feed": self.feed,
            "rpm": self.speed,
            "coord_system": float(500 + 10 * (self.g5x_index + 3) if self.g5x_index <= 6
                                  else {7: 591, 8: 592, 9: 593}[self.g5x_index]),
            "ijk_absolute_mode": 1.0 if self.ijk_absolute else 0.0,
            "call_level": float(len(self.frames) - 1),
            "ccomp": 400.0,
            "vmajor": 2.9, "vminor": 0.0,
            "spindle_on": 1.0 if self.spindle_on else 0.0, "spindle_cw": 0.0,
            "mist": 1.0 if self.mist else 0.0, "flood": 1.0 if self.flood else 0.0,
            "speed_override": 1.0, "feed_override": 1.0, "adaptive_feed": 0.0,
            "feed_hold": 0.0, "current_tool": 0.0, "current_pocket": 0.0,
            "selected_tool": -1.0, "selected_pocket": -1.0, "task": 0.0, "remap_level": 0.0,
            "tool_offset": 0.0, "lathe_diameter_mode": 0.0, "lathe_radius_mode": 1.0,
            "units_per_rev": 0.0, "spindle_rpm_mode": 1.0, "spindle_css_mode": 0.0,
            "u": 0.0, "v": 0.0, "w": 0.0,
        }
        return table.get(k)

    def named_exists(self, key: str) -> bool:
        if self._named_special(key) is not None:
            return True
        scope = self.globals if key.startswith("_") else self.frames[-1].locals
        return key in scope

    def set_param(self, key: ParamKey, value: float) -> None:
        if isinstance(key, int):
            if 5400 <= key <= 5413 or 5420 <= key <= 5428:
                raise ProgramError("Parameter is readonly")  # as LinuxCNC says it
            if 5161 <= key <= 5390 or 5400 <= key <= 5601:
                # the interpreter's own, which LinuxCNC lets a program write: deltakins
                # keeps the coordinate system number and #5391-#5601 read-only
                if key == 5220 or not (5161 <= key <= 5390):
                    raise ProgramError(f"Cannot set read-only parameter #{key}")
            self.params[key] = value
            return
        if self._named_special(key) is not None or key in ("_value", "_value_returned"):
            raise ProgramError(f"Cannot assign to read-only parameter #<{key}>")
        scope = self.globals if key.startswith("_") else self.frames[-1].locals
        scope[key] = value

    # -- checks --------------------------------------------------------------------

    def _check(self, block: Block) -> Dict[int, int]:
        groups: Dict[int, int] = {}
        codes = block.g
        if 800 in codes and sum(GROUP_OF_G.get(c) == 1 for c in codes) > 1:
            codes = [c for c in codes if c != 800]  # G80 beside a motion code: the motion
        for code in codes:
            group = GROUP_OF_G.get(code)
            if group is None:
                if code in UNSUPPORTED_G:
                    raise ProgramError(f"{UNSUPPORTED_G[code]} is not supported")
                raise ProgramError("Unknown g code used")
            if group in groups:  # (the reader has refused the others)
                raise ProgramError("Two g codes used from same modal group")
            groups[group] = code
        if len(block.m) > 4:  # (LinuxCNC checks it later, before any code runs)
            raise ProgramError("Too many m codes on line")
        mgroups: Dict[int, int] = {}
        for code in block.m:
            group = GROUP_OF_M.get(code)
            if group is None:
                if code in UNSUPPORTED_M:
                    raise ProgramError(f"{UNSUPPORTED_M[code]} is not supported")
                raise ProgramError(f"Unknown m code used: M{code}")
            if group in mgroups:
                raise ProgramError("Two m codes used from same modal group")
            mgroups[group] = code
        return groups

    # -- execution -----------------------------------------------------------------

    def _execute(self, block: Block) -> None:
        groups = self._check(block)
        words = block.words
        axes = [a for a in AXES if a in words]
        g0 = groups.get(0)
        uses_axes_0 = g0 in (100, 280, 300, 920)
        # LinuxCNC's checks of a line read, in its order: the axis words ...
        if 1 in groups:
            if groups[1] == 800:
                if axes and not uses_axes_0:
                    raise ProgramError("Cannot use axis values with g80")
                if not axes and g0 == 920:
                    raise ProgramError("All axes missing with g52 or g92")
            elif uses_axes_0:
                raise ProgramError("Cannot use two g codes that both use axis values")
        elif uses_axes_0:
            if not axes and g0 == 920:
                raise ProgramError("All axes missing with g52 or g92")
        elif axes and (self.motion is None or self.motion == 800):
            raise ProgramError("Cannot use axis values without a g code that uses them")
        # ... the motion of the line: its own, the current one for axis words, or the
        # current arc for I J K words alone ("I1" after a G2), as LinuxCNC's
        if 1 in groups:
            to_be = groups[1]
        elif axes and not uses_axes_0:
            to_be = self.motion
        elif self.motion in (20, 30) and any(k in words for k in "ijk") and not uses_axes_0:
            to_be = self.motion
        else:
            to_be = None
        # ... the G codes ...
        if g0 == 40:
            p = words.get("p")
            if p is None or p == -1.0:  # LinuxCNC's P-1 is its "no P"
                raise ProgramError("Dwell time missing with g4")
            if to_be in (20, 30):
                raise ProgramError("G4 not allowed with G2 or G3 because they both use P")
            if p < 0:
                raise ProgramError(f"G4 P{p:g}: a negative dwell time is not supported")
        elif g0 == 100:
            self._g10_check(words)
        elif g0 == 53:
            if 1 in groups:
                raise ProgramError("Between G5.2 and G5.3 codes, only additional G5.2 codes "
                                   "are allowed.")
        elif g0 == 530:
            if to_be not in (0, 10):
                raise ProgramError("Must use g0 or g1 with g53")
            if groups.get(3) == 910 or (3 not in groups and not self.absolute):
                raise ProgramError("Cannot use g53 incremental")
        # ... the other words
        self._check_words(block, groups, to_be)
        if g0 == 53:  # (G5.2 is refused as not supported)
            raise ProgramError("Cannot use G5.3 without G5.2 first")

        if block.comments:  # LinuxCNC passes on the last comment of a line only
            self._comment(block.comments[-1])
        if 5 in groups:
            self._feed_mode(groups[5])
        if "f" in words and not self.inverse_time:
            self.feed = words["f"]
            self.emit("SET_FEED_RATE", self.feed)
        if "s" in words:
            self.speed = words["s"]
            self.emit("SET_SPINDLE_SPEED", 0, self.speed)
        if "t" in words:
            raise ProgramError("T words (tool selection) are not supported")
        for code in block.m:
            if GROUP_OF_M[code] == 5:
                self._io(code, words)
        for code in block.m:
            if code in (3, 4, 5):
                self.spindle_on = code != 5
                self.emit({3: "START_SPINDLE_CLOCKWISE", 4: "START_SPINDLE_COUNTERCLOCKWISE",
                           5: "STOP_SPINDLE_TURNING"}[code], 0)
            elif code == 7:
                self.mist = True
                self.emit("MIST_ON")
            elif code == 8:
                self.flood = True
                self.emit("FLOOD_ON")
            elif code == 9:
                self.mist = self.flood = False
                self.emit("MIST_OFF")
                self.emit("FLOOD_OFF")
        if g0 == 40:
            self.emit("DWELL", words["p"])
        if 2 in groups:
            self.plane = groups[2]
            self.emit("SELECT_PLANE", {170: "XY", 180: "XZ", 190: "YZ"}[self.plane])
        if 6 in groups:
            self._units("in" if groups[6] == 200 else "mm")
        if 7 in groups:  # G40: there is no cutter compensation to turn off
            self.emit("COMMENT", "interpreter: cutter radius compensation off")
        if 8 in groups:  # G49: no tool length offset
            self.emit("USE_TOOL_LENGTH_OFFSET")
        if 12 in groups:
            self._coordinate_system(groups[12])
        if 13 in groups:
            self._path_control(groups[13], words)
        if 3 in groups:
            absolute = groups[3] == 900
            if absolute != self.absolute:
                self.emit("COMMENT", "interpreter: distance mode changed to "
                          + ("absolute" if absolute else "incremental"))
            self.absolute = absolute
        if 4 in groups:
            ijk_absolute = groups[4] == 901
            if ijk_absolute != self.ijk_absolute:
                self.emit("COMMENT", "interpreter: IJK distance mode changed to "
                          + ("absolute" if ijk_absolute else "incremental"))
            self.ijk_absolute = ijk_absolute
        if 10 in groups:
            self.emit("COMMENT", "interpreter: retract mode set to "
                      + ("old_z" if groups[10] == 980 else "r_plane"))
        if g0 in (100, 280, 281, 300, 301, 920, 921, 922, 923):
            self._group0(g0, words, axes)
        if 11 in groups:
            self._group0(groups[11], words, axes)
        if groups.get(1) == 800:
            self.emit("COMMENT", "interpreter: motion mode set to none")
        if 1 in groups:
            self.motion = groups[1]
        # a motion code moves even with no axis word (to where it is: a zero-length move)
        if to_be is not None:
            self._motion(to_be, words, axes, g0 == 530)
        for code in block.m:
            if GROUP_OF_M[code] == 4:
                self._stop(code)

    def _check_words(self, block: Block, groups, motion) -> None:
        """The words no code of the line uses, in LinuxCNC's order and words (the codes
        it names that deltakins does not support are refused before this)."""
        words = block.words
        arc = motion in (20, 30)
        g10 = groups.get(0) == 100
        m = set(block.m)
        if "d" in words:
            raise ProgramError("D word with no G41, G41.1, G42, G42.1, G71, G71.1, G71.2 or G96 "
                               "to use it")
        if "e" in words and not m & {66, 67, 68}:
            raise ProgramError("E word with no G70, G76, M66, M67 or M68 to use it")
        if "h" in words:
            raise ProgramError("H word with no G43 or G76 to use it")
        if "i" in words and not (arc or g10):
            raise ProgramError("I word with no G2, G3, G5, G5.1, G10, G33.1, G76, or G87 to use it")
        if "j" in words and not (arc or g10):
            raise ProgramError("J word with no G2, G3, G5, G5.1, G10, G76 or G87 to use it")
        if "k" in words and not arc:
            raise ProgramError("K word with no G2, G3, G33, G33.1, G76, or G87 to use it")
        if "l" in words and not g10 and 66 not in m:
            raise ProgramError("L word with no G10, cutter compensation, canned cycle, "
                               "digital/analog input, M98 or NURBS code")
        if "p" in words:
            if not (groups.get(0) in (40, 100) or groups.get(13) == 640 or arc
                    or m & {62, 63, 64, 65, 66}):
                raise ProgramError("P word with no G2 G3 G4 G10 G64 G5 G5.2 G76 G82 G86 G88 G89 "
                                   "or M50 M51 M52 M53 M62 M63 M64 M65 M66 M98 or user M code "
                                   "to use it")
            if arc:
                turns = math.floor(words["p"] + 0.5)
                if abs(turns - words["p"]) > 0.001:
                    raise ProgramError("P value not an integer with M19 G2 or G3")
                if turns < 1:
                    raise ProgramError("P value should be 1 or greater with G2 or G3")
        # (a Q of -1 is LinuxCNC's "no Q")
        if words.get("q", -1.0) != -1.0 and not (g10 or groups.get(13) == 640 or m & {66, 67, 68}):
            raise ProgramError("Q word with no G5, G10, G64, G73, G76, G83, M19, M66, M67, M68 "
                               "or user M code that uses it")
        if "r" in words and not (arc or g10):
            raise ProgramError("R word with no g code that uses it")

    def _comment(self, text: str) -> None:
        head = text.lstrip(" \t")
        if not head:
            return
        low = head[:6].lower()
        if low.startswith("msg,"):
            self.emit("MESSAGE", head[4:])
        elif low.startswith("debug,"):
            self.emit("MESSAGE", self._substitute(head[6:]))
        elif low.startswith("print,"):
            self.emit("PRINT", self._substitute(head[6:]))
        else:
            self.emit("COMMENT", head)

    def _substitute(self, text: str) -> str:
        """LinuxCNC's (DEBUG,) expansion: #n and #<name> by their values, %f."""
        out, i = [], 0
        while i < len(text):
            c = text[i]
            if c == "#" and i + 1 < len(text):
                if text[i + 1] == "<":
                    end = text.find(">", i)
                    if end > 0:
                        name = text[i + 2:end].lower().replace(" ", "")
                        try:
                            out.append(f"{self.get_param(name):f}")
                        except ProgramError:
                            out.append("######")
                        i = end + 1
                        continue
                j = i + 1
                while j < len(text) and (text[j] in _DIGITS):
                    j += 1
                if j > i + 1:
                    number = int(text[i + 1:j])
                    out.append(f"{self.get_param(number):f}" if 1 <= number <= 5601 else "######")
                    i = j
                    continue
            out.append(c)
            i += 1
        return "".join(out)

    def _feed_mode(self, code: int) -> None:
        inverse = code == 930
        self.emit("COMMENT", "interpreter: feed mode set to "
                  + ("inverse time" if inverse else "units per minute"))
        self.emit("SET_FEED_MODE", 0, 0)
        if not inverse:
            self.feed = 0.0
            self.emit("SET_FEED_RATE", 0.0)
        self.inverse_time = inverse

    def _io(self, code: int, words) -> None:
        if code in (62, 63, 64, 65):
            p = words.get("p")
            if p is None:
                raise ProgramError(f"No valid P word with M{code}")
            index = int(round(p))
            if index < 0 or abs(p - index) > 1e-4:
                raise ProgramError(f"M{code} P{p:g}: the output number must be a whole number "
                                   "from 0")
            self.emit({62: "SET_MOTION_OUTPUT_BIT", 63: "CLEAR_MOTION_OUTPUT_BIT",
                       64: "SET_AUX_OUTPUT_BIT", 65: "CLEAR_AUX_OUTPUT_BIT"}[code], index)
            return
        if code in (67, 68):
            self._analog_output(code, words)
            return
        # M66: wait on input P (digital) or E (analog), mode L, timeout Q seconds
        p, e = words.get("p"), words.get("e")
        if p is not None and e is not None:
            raise ProgramError("Invalid to select both a digital and an analog input with M66")
        if (p is None or p < 0) and (e is None or e < 0):
            raise ProgramError("Need to have either a valid P or a valid E word with M66")
        mode = int(round(words.get("l", 0.0)))
        if mode < 0 or mode > 4:
            raise ProgramError(f"M66 L{mode}: the wait type must be 0 to 4")
        timeout = words.get("q", 0.0)
        if mode != 0 and timeout <= 0.0:
            raise ProgramError("Zero timeout with wait type != immediate return")
        kind = 0 if p is not None else 1
        index = int(round(p if p is not None else e))
        if kind == 1 and mode != 0:
            raise ProgramError("Can't select analog input with wait type != immediate return")
        self.emit("WAIT", index, kind, mode, timeout)
        if self.wait_result is not None:
            self._wait_pending = (index, kind, mode, timeout)

    def _set_wait_result(self) -> None:
        wait, self._wait_pending = self._wait_pending, None
        value = float(self.wait_result(wait))
        if not math.isfinite(value):
            self._fail(f"M66: the input's value is not finite ({value!r})")
        self.params[5399] = value

    def _analog_output(self, code: int, words) -> None:
        """M67 (with the next move) / M68 (at once) E<output> Q<value>.  As LinuxCNC: the
        E word rounded to the nearest whole number, halves to even (E0.5 is output 0,
        E1.5 output 2); no E (LinuxCNC's -1), a negative one or one beyond a C int is
        refused; no Q sets the value -1 (the Q word's value when it is absent)."""
        e = words.get("e", -1.0)
        index = round(e)  # Python rounds halves to even, as LinuxCNC's rint does
        if index < 0 or index > 2147483647:
            raise ProgramError(f"Invalid analog index with M{code}")
        self.emit("SET_MOTION_OUTPUT_VALUE" if code == 67 else "SET_AUX_OUTPUT_VALUE",
                  int(index), float(words.get("q", -1.0)))

    def _units(self, units: str) -> None:
        self.emit("USE_LENGTH_UNITS", units)
        if units == self.units:
            return
        k = MM_PER_INCH if units == "mm" else 1.0 / MM_PER_INCH
        for v in (self.pos, self.g5x, self.g92):
            for i in LINEAR:
                v[i] *= k
        self.units = units

    def _system_params(self, index: int) -> List[float]:
        base = 5221 + 20 * (index - 1)
        return [self._from_machine(self.params.get(base + i, 0.0)) if i in LINEAR
                else self.params.get(base + i, 0.0) for i in range(9)]

    def _coordinate_system(self, code: int) -> None:
        index = {540: 1, 550: 2, 560: 3, 570: 4, 580: 5, 590: 6, 591: 7, 592: 8, 593: 9}[code]
        if index == self.g5x_index:
            self.emit("COMMENT", "interpreter: continuing to use same coordinate system")
            return
        self._select_system(index)
        self.emit("SET_G5X_OFFSET", index, *self.g5x[:self.width])
        self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        self.emit("SET_XY_ROTATION", self.rotation)

    def _select_system(self, index: int) -> None:
        machine = self._machine_pos()
        self.g5x = self._system_params(index)
        self.rotation = self.params.get(5230 + 20 * (index - 1), 0.0)
        self.g5x_index = index
        self.params[5220] = float(index)
        self.pos = self._to_program_point(machine)

    def _path_control(self, code: int, words) -> None:
        if code == 610:
            self.emit("SET_MOTION_CONTROL_MODE", "EXACT_PATH", 0.0)
        elif code == 611:
            self.emit("SET_MOTION_CONTROL_MODE", "EXACT_STOP", 0.0)
        else:
            # as LinuxCNC: a P below 0 (or none) is 0, a Q below 0 (or none) is P
            # (an absent word reads -1 there; -0 stays -0, as it prints)
            p = words.get("p", -1.0)
            p = 0.0 if p < 0 else p
            q = words.get("q", -1.0)
            self.emit("SET_MOTION_CONTROL_MODE", "CONTINUOUS", p)
            self.emit("SET_NAIVECAM_TOLERANCE", p if q < 0 else q)

    # -- G10, G28, G30, G92 --------------------------------------------------------

    def _to_machine_point(self, p: Sequence[float], g5x=None, rotation=None) -> List[float]:
        """Program point to machine point: m = R (p + g92) + g5x (LinuxCNC's order)."""
        g5x = self.g5x if g5x is None else g5x
        rotation = self.rotation if rotation is None else rotation
        q = [p[i] + self.g92[i] for i in range(9)]
        if rotation:
            c, s_ = math.cos(math.radians(rotation)), math.sin(math.radians(rotation))
            q[0], q[1] = q[0] * c - q[1] * s_, q[0] * s_ + q[1] * c
        return [q[i] + g5x[i] for i in range(9)]

    def _to_program_point(self, m: Sequence[float], g5x=None, rotation=None) -> List[float]:
        g5x = self.g5x if g5x is None else g5x
        rotation = self.rotation if rotation is None else rotation
        q = [m[i] - g5x[i] for i in range(9)]
        if rotation:
            c, s_ = math.cos(math.radians(rotation)), math.sin(math.radians(rotation))
            q[0], q[1] = q[0] * c + q[1] * s_, -q[0] * s_ + q[1] * c
        return [q[i] - self.g92[i] for i in range(9)]

    def _machine_pos(self) -> List[float]:
        return self._to_machine_point(self.pos)

    def _group0(self, code: int, words, axes) -> None:
        if code == 100:
            self._g10(words, axes)
        elif code in (280, 300):
            self._home(code, words, axes)
        elif code in (281, 301):
            base = 5161 if code == 281 else 5181
            machine = self._machine_pos()
            for i in range(9):
                self.params[base + i] = self._to_machine(machine[i]) if i in LINEAR else machine[i]
        elif code == 920:
            if not axes:
                raise ProgramError("All axes missing with g52 or g92")
            for i, a in enumerate(AXES):
                if a in words:
                    self.g92[i] = self.pos[i] + self.g92[i] - words[a]
                    self.pos[i] = words[a]
            self._store_g92(True)
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        elif code in (921, 922):
            for i in range(9):
                self.pos[i] += self.g92[i]
                self.g92[i] = 0.0
            if code == 921:
                self._store_g92(False)
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])
        elif code == 923:
            for i in range(9):
                stored = self.params.get(5211 + i, 0.0)
                value = self._from_machine(stored) if i in LINEAR else stored
                self.pos[i] += self.g92[i] - value
                self.g92[i] = value
            self.emit("SET_G92_OFFSET", *self.g92[:self.width])

    def _store_g92(self, on: bool) -> None:
        self.params[5210] = 1.0 if on else 0.0
        for i in range(9):
            self.params[5211 + i] = self._to_machine(self.g92[i]) if i in LINEAR else self.g92[i]

    @staticmethod
    def _g10_p(words) -> int:
        """G10's P as LinuxCNC rounds it (no P reads -1)."""
        p = words.get("p", -1.0)
        return int(p + 0.5) if p >= 0 else int(p - 0.5)

    def _g10_check(self, words) -> None:
        """LinuxCNC's checks of a G10 line's L and P, before the line runs."""
        l_word = int(words.get("l", -1))  # (the reader keeps L a whole number)
        if l_word not in (0, 1, 2, 10, 11, 20):
            raise ProgramError("Line with G10 does not have L0, L1, L10, L11, L2, or L20")
        p_int = self._g10_p(words)
        if (words.get("p", -1.0) + 0.0001) - p_int > 0.0002:
            raise ProgramError("P value not an integer with G10")
        if l_word in (2, 20) and not 0 <= p_int <= 9:
            raise ProgramError(f"P value out of range (0-9) with G10 L{l_word}")
        if l_word in (1, 10, 11) and p_int < 1:
            raise ProgramError(f"P value out of range with G10 L{l_word}")

    def _g10(self, words, axes) -> None:
        l_word = int(words["l"])
        if l_word not in (2, 20):
            raise ProgramError(f"G10 L{l_word} (tool table) is not supported")
        if l_word == 2 and ("i" in words or "j" in words):
            raise ProgramError("I J words not allowed with G10 L2")
        if l_word == 20 and "r" in words:
            raise ProgramError("R not allowed in G10 L20")
        index = int(words["p"] + 0.0001)  # as rs274 picks the system: P1.5 is G54
        if index == 0:
            index = self.g5x_index
        base = 5221 + 20 * (index - 1)
        current = self._system_params(index)
        rotation = self.params.get(base + 9, 0.0)
        if "r" in words:
            rotation = words["r"]
        if int(round(l_word)) == 2:
            for i, a in enumerate(AXES):
                if a in words:
                    current[i] = words[a]
        else:  # L20: the offsets that make the current point read the given values
            machine = self._machine_pos()
            wanted = list(self._to_program_point(machine, current, rotation))
            for i, a in enumerate(AXES):
                if a in words:
                    wanted[i] = words[a]
            placed = self._to_machine_point(wanted, [0.0] * 9, rotation)
            for i, a in enumerate(AXES):
                if a in words:
                    current[i] = machine[i] - placed[i]
        for i in range(9):
            self.params[base + i] = self._to_machine(current[i]) if i in LINEAR else current[i]
        self.params[base + 9] = rotation
        if index == self.g5x_index:
            machine = self._machine_pos()
            self.g5x, self.rotation = current, rotation
            self.pos = self._to_program_point(machine)
            self.emit("SET_G5X_OFFSET", index, *self.g5x[:self.width])
            self.emit("SET_XY_ROTATION", self.rotation)
        else:
            self.emit("COMMENT", "interpreter: setting coordinate system origin")

    def _home(self, code: int, words, axes) -> None:
        """G28/G30: through the given point to the stored position (given axes only)."""
        target = list(self.pos)
        for i, a in enumerate(AXES):
            if a in words:
                target[i] = words[a] if self.absolute else self.pos[i] + words[a]
        self.emit("STRAIGHT_TRAVERSE", *target[:self.width])
        self.pos = target
        base = 5161 if code == 280 else 5181
        machine = self._machine_pos()
        for i, a in enumerate(AXES):
            if axes and a not in words:
                continue
            stored = self.params.get(base + i, 0.0)
            machine[i] = self._from_machine(stored) if i in LINEAR else stored
        home = self._to_program_point(machine)
        self.emit("STRAIGHT_TRAVERSE", *home[:self.width])
        self.pos = home

    # -- motion ----------------------------------------------------------------------

    def _end_point(self, words, machine: bool) -> List[float]:
        end = list(self.pos)
        if machine:  # (G53 in G91 is refused before the line runs)
            target = self._machine_pos()
            for i, a in enumerate(AXES):
                if a in words:
                    target[i] = words[a]
            return self._to_program_point(target)
        for i, a in enumerate(AXES):
            if a not in words:
                continue
            if self.absolute:
                end[i] = words[a]
            else:
                end[i] = self.pos[i] + words[a]
        return end

    def _motion(self, code: int, words, axes, machine: bool) -> None:
        if code == 800:
            return
        end = self._end_point(words, machine)
        if code == 0:
            self.emit("STRAIGHT_TRAVERSE", *end[:self.width])
        elif code == 10:
            self._feed_check("g1", words)
            if self.inverse_time:
                self.emit("SET_FEED_RATE", self._inverse_rate(self._straight_length(end), words))
            self.emit("STRAIGHT_FEED", *end[:self.width])
        else:
            self._arc(code, words, end)
        self.pos = end

    def _feed_check(self, name: str, words) -> None:
        if self.inverse_time:
            if "f" not in words:
                raise ProgramError(f"F word missing with inverse time {name} move")
        elif self.feed == 0.0:
            raise ProgramError(f"Cannot do {name} with zero feed rate")

    def _inverse_rate(self, length: float, words) -> float:
        """G93's feed rate, units per minute: the length times F (1 / minutes), at least
        0.1 as LinuxCNC makes it (so F0 moves at 0.1 units/min, it is not refused)."""
        rate = length * words["f"]
        if rate - rate != 0.0:  # before max(): max(0.1, nan) would hide it
            raise ProgramError(f"the inverse time feed rate is not finite ({rate}): the "
                               "move's length or F is out of range")
        return max(0.1, rate)

    def _straight_length(self, end) -> float:
        d = [end[i] - self.pos[i] for i in range(9)]
        try:
            linear = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            return linear if linear > 0 else math.sqrt(d[3] ** 2 + d[4] ** 2 + d[5] ** 2)
        except OverflowError:  # float ** raises where * would give inf: the length, then
            linear = math.hypot(d[0], d[1], d[2])  # (finite or not) as the rate decides
            return linear if linear > 0 else math.hypot(d[3], d[4], d[5])

    def _arc(self, code: int, words, end) -> None:
        name = "g2" if code == 20 else "g3"
        p1, p2, p3 = {170: (0, 1, 2), 180: (2, 0, 1), 190: (1, 2, 0)}[self.plane]
        off1, off2 = {170: ("i", "j"), 180: ("k", "i"), 190: ("j", "k")}[self.plane]
        other = ({"i", "j", "k"} - {off1, off2}).pop()
        ijk = "i" in words or "j" in words or "k" in words
        if "r" not in words and not ijk:
            raise ProgramError("R i j k words all missing for arc")
        if "r" in words and ijk:
            raise ProgramError("Mixed radius ijk format for arc")
        if self.inverse_time and "f" not in words:
            raise ProgramError("F word missing with inverse time arc move")
        if not self.inverse_time and self.feed == 0.0:
            raise ProgramError("Cannot make arc with zero feed rate")
        a1, a2 = AXES[p1], AXES[p2]
        # LinuxCNC names the planes xy, xz and yz, their axes in that order
        plane = {170: "xy", 180: "xz", 190: "yz"}[self.plane]
        if ijk:
            if other in words:
                raise ProgramError(f"{other.upper()} word given for arc in {plane} plane")
            if self.ijk_absolute:
                for letter in sorted((off1, off2)):
                    if letter not in words:
                        raise ProgramError(f"{letter.upper()} word missing in absolute center arc")
        elif a1 not in words and a2 not in words:
            raise ProgramError(f"{plane[0].upper()} and {plane[1]} words missing for arc in "
                               f"{plane} plane")
        turns = int(math.floor(words["p"] + 0.5)) if "p" in words else 1  # (checked before)
        tol = ARC_TOLERANCE[self.units]
        s1, s2, e1, e2 = self.pos[p1], self.pos[p2], end[p1], end[p2]
        if "r" in words:
            c1, c2 = _arc_center_r(code, s1, s2, e1, e2, words["r"], tol)
        else:
            i1, i2 = words.get(off1, 0.0), words.get(off2, 0.0)
            c1, c2 = (i1, i2) if self.ijk_absolute else (s1 + i1, s2 + i2)
            r1 = lib.dk_hypot(c1 - s1, c2 - s2)  # libm's, as LinuxCNC and the fast path
            r2 = lib.dk_hypot(c1 - e1, c2 - e2)
            A, B = a1.upper(), a2.upper()
            points = (f"start=({A}{s1:.4f},{B}{s2:.4f}) center=({A}{c1:.4f},{B}{c2:.4f}) "
                      f"end=({A}{e1:.4f},{B}{e2:.4f}) r1={r1:.4f} r2={r2:.4f}")
            if r1 < 0.1 * tol or r2 < 0.1 * tol:
                raise ProgramError(f"Zero-radius arc: {points}")
            if abs(r1 - r2) > tol:
                error = abs(r1 - r2)
                raise ProgramError("Radius to end of arc differs from radius to start: "
                                   f"{points} abs_err={error:.4g} "
                                   f"rel_err={100.0 * error / max(r1, r2):.4f}%")
        rotation = -turns if code == 20 else turns
        if self.inverse_time:
            self.emit("SET_FEED_RATE", self._inverse_rate(
                _arc_length(s1, s2, c1, c2, rotation, e1, e2, end[p3] - self.pos[p3]), words))
        self.emit("ARC_FEED", e1, e2, c1, c2, rotation, end[p3], *end[3:self.width])

    # -- program stop and end --------------------------------------------------------

    def _stop(self, code: int) -> None:
        if code == 0:
            self.emit("PROGRAM_STOP")
        elif code == 1:
            self.emit("OPTIONAL_PROGRAM_STOP")
        elif code == 60:
            self.emit("PALLET_SHUTTLE")
            self.emit("PROGRAM_STOP")
        else:
            if code == 99 and len(self.frames) > 1:
                raise ProgramError("M99 in a subroutine is not supported")
            self._program_end(code == 30)

    def _program_end(self, pallet: bool) -> None:
        self._select_system(1)
        self.emit("SET_G5X_OFFSET", 1, *self.g5x[:self.width])
        self.emit("SET_XY_ROTATION", self.rotation)
        if self.plane != 170:
            self.plane = 170
            self.emit("SELECT_PLANE", "XY")
        self.absolute = True
        self.inverse_time = False
        self.emit("SET_FEED_MODE", 0, 0)
        self.feed = 0.0
        self.emit("SET_FEED_RATE", 0.0)
        self.emit("STOP_SPINDLE_TURNING", 0)
        self.spindle_on = False
        self.emit("SET_SPINDLE_MODE", 0, 0.0)
        # the coolant that is on goes off, as LinuxCNC's interpreter ends a program
        if self.mist:
            self.mist = False
            self.emit("MIST_OFF")
        if self.flood:
            self.flood = False
            self.emit("FLOOD_OFF")
        if pallet:
            self.emit("PALLET_SHUTTLE")
        self.motion = 10
        self.emit("PROGRAM_END")
        self.ended = True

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
        if block.comments:
            self._comment(block.comments[-1])
        if kw == "sub":
            known = self.subs.get(label)
            if known is not None and known[0] is source and known[1] == here[0]:
                raise ProgramError(f"File:{frame.path} line:{frame.index} sub: o|{label}| "
                                   "found in illegal location")
            if known is not None and (known[0] is not source or known[1] != frame.index):
                raise ProgramError(f"File:{frame.path} line:{frame.index} redefining sub: "
                                   f"o|{label}| already defined in file:{known[0].path}")
            self.subs[label] = (source, frame.index, frame.offset)
            end = source.find(label, ("endsub",), frame.index)
            inner = self._next_sub(source, frame.index)
            self._skipping(source, frame.index, inner if end is None else
                           end[0] if inner is None else min(inner, end[0]))
            if inner is not None and (end is None or inner < end[0]):
                self.line = inner + 1
                raise ProgramError("Nested subroutine definition")
            if end is None:  # LinuxCNC skips to the end of the file looking for it
                self._no_end(source)
            frame.goto_after(end[0], end[1])
            return
        if kw == "call":
            self._call(label, o.args, frame)
            return
        if kw in ("endsub", "return"):
            if len(self.frames) == 1:
                raise ProgramError(f"{frame.index}: not in a subroutine definition: "
                                   f"'{_line_text(block.text)}'")
            if frame.sub_name != label:
                raise ProgramError(f"{kw} o<{label}> outside its sub")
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
            lines = sorted(i for table in source.owords.values() if "sub" in table
                           for i in table["sub"][0])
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

    def _no_end(self, source: _Source):
        """A block skipped to its end, which the file does not have: LinuxCNC reads on
        to the end of the file."""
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
            self._skipping(source, begin, None if nxt is None else nxt[0])
            if nxt is None:
                self._no_end(source)
            index, offset, kw = nxt
            if kw in targets:
                return nxt
            if kw not in passing and kw not in ("sub", "endsub", "return", "call"):
                self.line = index + 1
                raise ProgramError(_wrong_label(kw, label, index + 1,
                                                source.line_at(offset)[0], entry))
            begin = index + 1

    def _call(self, label: str, args: List[float], frame: _Frame) -> None:
        # LinuxCNC 2.9 runs 9 nested calls and refuses the 10th (rs274 -g, a recursive
        # sub printing #<_call_level>): the same here, a list of frames, not recursion
        if len(self.frames) > limits.MAX_CALL_DEPTH:
            raise ProgramError("Too many subroutine levels")
        if label in self.subs:
            source, index, offset = self.subs[label]
        else:
            here = frame.source.find(label, ("sub",), 0)
            if here is not None:
                source = frame.source
                index, offset = here[0] + 1, source.after(here[1])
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

    def _external(self, label: str) -> Tuple[_Source, int, int]:
        """o<label> from the file label.ngc, looked up in the program's folder and the
        search path only: a name that is a path is refused."""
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
            start = source.find(label, ("sub",), 0)
            if start is None:  # LinuxCNC reads the file to its end for it
                self.file, self.line = candidate, source.last_line
                raise ProgramError(f"EOF in file:{candidate} seeking o-word: o<{label}> "
                                   "from line: 0")
            self.subs[label] = (source, start[0] + 1, source.after(start[1]))
            return self.subs[label]
        # LinuxCNC reads on to the end of the file for it
        frame = self.frames[-1]
        raise ProgramError(f"EOF in file:{frame.path} seeking o-word: o<{label}> from line: "
                           f"{frame.index}")

    def _return(self, frame: _Frame) -> None:
        self.params.update(zip(_CALL_PARAMS, frame.saved))
        self.frames.pop()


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
    if not code.startswith(_OWORD_KEYWORDS, i):
        return "Unknown control command in o word"
    return None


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


_CALL_PARAMS = range(1, 31)  # a call's arguments, saved and restored around it
_CALL_SAVE = operator.itemgetter(*_CALL_PARAMS)
_CALL_ZEROS = dict.fromkeys(_CALL_PARAMS, 0.0)
_ZEROS = (0.0,) * 30


def _position(controls: List[list], entry) -> int:
    for k in range(len(controls) - 1, -1, -1):
        if controls[k] is entry:
            return k
    raise ProgramError("internal: lost O-word block")  # pragma: no cover


def _max_lines(value: Optional[int]) -> int:
    """The executed-lines limit: None is the default, limits.MAX_EXECUTED_LINES (read
    when the interpreter is made); there is no unlimited."""
    if value is None:
        return limits.MAX_EXECUTED_LINES
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"max_lines must be an integer >= 1, not {value!r}")
    return value


def _too_many_lines(limit: int) -> str:
    return (f"more than {limit} lines executed: an endless loop? (a longer program: raise "
            "the limit, [RS274NGC]MAX_EXECUTED_LINES in the INI or --max-lines)")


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
        if j == 1:
            return None
        label, rest = str(int(code[1:j])), code[j:]
    for kw in _OWORD_KEYWORDS:
        if rest.startswith(kw):
            return label, kw
    return None


def _arc_center_r(code: int, s1: float, s2: float, e1: float, e2: float, radius: float,
                  tol: float) -> Tuple[float, float]:
    """The centre of an R-format arc (LinuxCNC's construction: on the perpendicular
    bisector of the chord; negative R for the arc over a half circle), in C so that the
    fast path and this interpreter agree to the bit."""
    c = ffi.new("double[2]")
    status = lib.dk_arc_center_r(code, s1, s2, e1, e2, radius, tol, c, c + 1)
    if status == lib.DK_ARC_SAME_POINT:
        raise ProgramError("Current point same as end point of arc")
    if status == lib.DK_ARC_RADIUS_TOO_SMALL:
        raise ProgramError("Arc radius too small to reach end point")
    if c[0] - c[0] != 0.0 or c[1] - c[1] != 0.0:  # R0 with the end within the tolerance
        raise ProgramError("Zero radius arc" if radius == 0.0 else
                           f"the arc's centre is not finite ({c[0]}, {c[1]})")
    return c[0], c[1]


def _arc_length(s1, s2, c1, c2, rotation, e1, e2, dz) -> float:
    r = math.hypot(s1 - c1, s2 - c2)
    a0 = math.atan2(s2 - c2, s1 - c1)
    a1 = math.atan2(e2 - c2, e1 - c1)
    if rotation > 0:
        sweep = a1 - a0
        if sweep <= 0:
            sweep += 2 * math.pi
        sweep += 2 * math.pi * (rotation - 1)
    else:
        sweep = a0 - a1
        if sweep <= 0:
            sweep += 2 * math.pi
        sweep += 2 * math.pi * (-rotation - 1)
    return math.hypot(r * sweep, dz)
