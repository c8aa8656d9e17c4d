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
import os
from typing import Any, Callable, Dict, Iterator, List, Optional, Sequence, Tuple

from .. import files, limits
from . import interp_words
from .canon import Canon
from .compiled import run_lines
from .errors import GCodeError, ProgramError
from .interp_fast import _NOT_PLAIN, _FastPath
from .interp_motion import _Motion
from .interp_offsets import _Offsets
from .interp_owords import _OWords
from .interp_params import _Parameters
from .interp_source import _Frame, _Source, percent_line
from .interp_words import AXES, RS274_AXES, UNSUPPORTED_G, UNSUPPORTED_M
from .reader import WORD_LETTERS, Block, LineReader, split_comments

# (the module's names from before its split, still importable from it)
from .._gcode import ffi, lib  # noqa: F401
from .interp_motion import ARC_TOLERANCE  # noqa: F401
from .interp_words import G_GROUPS, LINEAR, M_GROUPS, MM_PER_INCH  # noqa: F401
from .interp_words import LENGTH_UNITS

# bound here, not imported by name: CPython compiles a method call on an imported name
# (GROUP_OF_G.get(code) in _check) as a module function's, without the LOAD_METHOD
# that spares a bound method a call
GROUP_OF_G, GROUP_OF_M = interp_words.GROUP_OF_G, interp_words.GROUP_OF_M

# The class is one, its methods grouped by concern as LinuxCNC's Interp is over its
# interp_*.cc files: the parameters (interp_params.py), units and offsets
# (interp_offsets.py), motion (interp_motion.py), O-words (interp_owords.py), the C
# fast path (interp_fast.py); here the modal state, a line's checks and order of
# execution, comments, I/O, stops and program end.  The program's files and call frames
# are in interp_source.py, the codes and constants in interp_words.py.


class Interpreter(_Parameters, _Offsets, _Motion, _OWords, _FastPath):
    """Interprets one program file; iterate :meth:`run` for its canonical commands."""

    def __init__(self, path: "str | os.PathLike[str]", *, search_path: Sequence[str] = (),
                 block_delete: bool = False, machine_units: str = "mm",
                 preamble: bool = True, max_lines: Optional[int] = None,
                 fast: bool = True, wait_result: Optional[Callable[[tuple], float]] = None,
                 axes: str = RS274_AXES, units: str = "mm", compiled: bool = True,
                 length_units: Optional[float] = None):
        """``wait_result``: what an M66 wait ended with, for #5399, asked of it (with
        the wait's (index, analog, mode, timeout)) when the line after the M66 is read,
        that is once the wait is over where the interpreter runs ahead of motion no
        further than the planner asks (deltakins run: the motion module's result).
        None: #5399 is left as it is, as LinuxCNC's standalone rs274 leaves it.
        ``units``: the program's length units until a G20 or G21 ("mm" as rs274's; a
        LinuxCNC machine starts in its [TRAJ]LINEAR_UNITS, see options_from_ini).
        ``compiled``: lines that run again run compiled (.compiled; False: every line
        read from its text, as the tests compare).  ``length_units``: the machine's
        length unit per mm, which the offsets' parameters are stored in (None: as
        ``machine_units``, 1 or 1/25.4; LinuxCNC's standalone rs274 has
        interp_words.RS274_LENGTH_UNITS, a rounded 1/25.4)."""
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
        self.length_units = (LENGTH_UNITS[machine_units] if length_units is None
                             else float(length_units))
        if not (self.length_units > 0.0 and math.isfinite(self.length_units)):
            raise ValueError("length_units must be a positive finite number")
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
        # Fanuc-style subprograms (a bare O line, found by an M98): label -> the same
        self.fanuc_subs: Dict[str, Tuple[_Source, int, int]] = {}
        self.files_read: List[str] = []  # the subroutine files read, in order
        self._sub_lines: Dict[str, List[int]] = {}  # file -> its sub lines (indices)
        self._unreadable: Dict[str, List[Tuple[int, str]]] = {}  # file -> see _skipping
        self.params[5220] = 1.0
        self.params[5599] = 1.0  # (DEBUG,) comments shown, as LinuxCNC starts
        self.globals.update({"_value": 0.0, "_value_returned": 0.0})
        self.spindle_on = False
        self.retract_old_z = False  # G98 (else G99, as LinuxCNC starts)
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
        if percent_line(raw):
            if frame is self.frames[0] and not self.percent and self._is_first_code_line(frame):
                self.percent = True
                return
            if self.percent:  # the end of the program, without M2: rs274 says FINISH
                self.emit("FINISH")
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
        if block.o is not None and (block.o.keyword != "m99" or len(self.frames) > 1):
            self._o_word(block, frame)  # (an M99 in the main program: its end, below)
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
        uses_axes_0 = g0 in (100, 280, 300, 520, 920)
        # LinuxCNC's checks of a line read, in its order: the axis words ...
        if 1 in groups:
            if groups[1] == 800:
                if axes and not uses_axes_0:
                    raise ProgramError("Cannot use axis values with g80")
                if not axes and g0 in (520, 920):
                    raise ProgramError("All axes missing with g52 or g92")
            elif uses_axes_0:
                raise ProgramError("Cannot use two g codes that both use axis values")
        elif uses_axes_0:
            if not axes and g0 in (520, 920):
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
            self.retract_old_z = groups[10] == 980  # (#<_retract_old_z>)
            self.emit("COMMENT", "interpreter: retract mode set to "
                      + ("old_z" if groups[10] == 980 else "r_plane"))
        if g0 in (100, 280, 281, 300, 301, 520, 920, 921, 922, 923):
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
        """A line's last comment, as LinuxCNC's convert_comment reads it: after its
        leading blanks, ``MSG,`` (the text as it is), ``DEBUG,`` and ``PRINT,`` (the
        text with its parameters: :meth:`_expand`), ``ABORT,`` (the program stops with
        that text); ``LOG...`` and ``PY...`` are refused by name; any other comment is
        a COMMENT call."""
        if not text:
            return  # "()": LinuxCNC has no comment; "( )" is an empty COMMENT
        i = 0
        while i < len(text) and text[i] in _C_SPACE:
            i += 1
        head = text[i:]
        low = head.lower()
        if low.startswith("msg,"):
            self.emit("MESSAGE", head[4:])
        elif low.startswith("debug,"):
            text = self._expand(head[6:])
            if self._param(5599) > 0.0:  # (always: deltakins keeps #5599 at 1)
                self.emit("MESSAGE", text)
        elif low.startswith("print,"):
            self.emit("PRINT", self._expand(head[6:]))
        elif low.startswith(("log,", "logopen,", "logappend,")) or low == "logclose":
            word = low.split(",")[0].upper() + ("," if "," in low else "")
            raise ProgramError(f"({word}) (logging to a file) is not supported")
        elif low.startswith(("py,", "pyrun,", "pyreload")):
            word = "PYRELOAD" if low.startswith("pyreload") else low.split(",")[0].upper() + ","
            raise ProgramError(f"({word}) (embedded Python) is not supported")
        elif low.startswith("abort,"):
            message = self._expand(head[6:]).strip(_C_SPACE)
            # (rs274 says this of an empty message)
            raise ProgramError(message or "Unknown error, bad error code")
        else:
            self.emit("COMMENT", head)

    def _expand(self, text: str) -> str:
        """The text of a ``(DEBUG,``, ``(PRINT,`` or ``(ABORT,`` comment as LinuxCNC
        2.9 expands it: ``#n`` (0 to 5601) and ``#<name>`` (blanks in the name
        dropped, letters folded) by their values, ``######`` for a parameter that does
        not exist or a value over 29 characters; values within 0.0001 of zero print as
        0.  The number format is ``%lf`` until a ``%d`` (no decimals), ``%f`` (four) or
        ``%.Nf`` (N from 0 to 9) in the text sets it for the parameters after it; any
        other ``%`` is kept, ``%.`` not followed by a format is kept as ``.``.  A ``#``
        or ``#<`` with no end ends the text there (LinuxCNC stops expanding at it)."""
        out: List[str] = []
        fmt = "%f"
        i, n = 0, len(text)
        while i < n:
            c = text[i]
            if c == "%":
                i += 1
                nxt = text[i:i + 1]
                if nxt == "d":
                    fmt, i = "%.0f", i + 1
                elif nxt == "f":
                    fmt, i = "%.4f", i + 1
                elif nxt == ".":
                    i += 1
                    if text[i:i + 1] in _ONE_DIGIT and text[i + 1:i + 2] == "f":
                        fmt, i = f"%.{text[i]}f", i + 2
                    else:
                        out.append(".")
                else:
                    out.append("%")
                continue
            if c != "#":
                out.append(c)
                i += 1
                continue
            i += 1
            if i >= n:
                break  # a "#" at the end: the text ends before it
            value: Optional[float] = None
            if text[i] in _ONE_DIGIT:
                j = i
                while j < n and j - i < _LINELEN and text[j] in _ONE_DIGIT:
                    j += 1
                number = _c_atoi(text[i:j])
                i = j
                if 0 <= number < 5602:
                    value = self._param(number)
            elif text[i] == "<":
                i += 1
                name: List[str] = []
                while i < n and len(name) < _LINELEN and text[i] != ">":
                    if text[i] not in _C_SPACE:
                        name.append(text[i])
                    i += 1
                if i >= n or text[i] != ">":
                    break  # a name with no ">": the text ends before it
                i += 1
                key = "".join(name).translate(_ASCII_LOWER)
                if self.named_exists(key):
                    value = self._param(key)
            else:
                out.append("#")
                continue
            out.append(_param_text(fmt, value))
        return "".join(out)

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
            if code == 99 and len(self.frames) > 1:  # (not first on its line: LinuxCNC's)
                raise ProgramError("Bug:  Reached convert_stop() from M99 as subprogram return")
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


# -- comment text (LinuxCNC's convert_comment, convert_param_comment) -------------------

_C_SPACE = " \t\n\v\f\r"  # C's isspace
_ONE_DIGIT = frozenset("0123456789")  # C's isdigit (not Python's: no other digits)
_LINELEN = 255  # LinuxCNC's longest line: a parameter's number or name is read that far
_ASCII_LOWER = str.maketrans("ABCDEFGHIJKLMNOPQRSTUVWXYZ", "abcdefghijklmnopqrstuvwxyz")


def _c_atoi(digits: str) -> int:
    """The parameter number LinuxCNC reads from the digits: C's atoi on 64-bit Linux
    (strtol, saturated at LONG_MAX, cut to an int)."""
    value = min(int(digits), 2**63 - 1)  # (at most _LINELEN digits)
    value &= 0xFFFFFFFF
    return value - 2**32 if value >= 2**31 else value


def _param_text(fmt: str, value: Optional[float]) -> str:
    """A parameter's value as LinuxCNC prints it in a comment (see _expand)."""
    if value is None:
        return "######"
    if abs(value) < 0.0001:
        value = 0.0
    if value != value:
        text = "-nan" if math.copysign(1.0, value) < 0 else "nan"
    else:
        text = fmt % value
    return "######" if len(text) >= 30 else text
