"""The C fast path of the RS274/NGC interpreter (:mod:`deltakins.gcode.interp`): the
plain motion lines ahead run in csrc/gcode/dk_gcode.c (``dk_gcode_plain``), their
commands read back into canonical commands.  A mixin of
:class:`~deltakins.gcode.interp.Interpreter`, with no state of its own: the state
(``_fast_buf``, the position, feed and modes it reads and writes) lives in
``Interpreter.__init__``."""
from __future__ import annotations

import math
import struct
from typing import Tuple

from .._gcode import ffi, lib
from .canon import Canon
from .interp_motion import ARC_TOLERANCE
from .interp_source import _Frame

# dk_gcmd as struct reads it: kind, line, n, rotation, v[9] (checked against the C
# layout at import)
_GCMD = struct.Struct("=4i9d")
assert _GCMD.size == ffi.sizeof("dk_gcmd")


# the first bytes of lines that are never plain motion lines (O-words, comments,
# parameter settings, empty lines): not offered to the fast path, which would refuse them
_NOT_PLAIN = frozenset(b"oO(;#%/\n")


class _FastPath:
    """Plain motion lines run in C (a mixin of Interpreter)."""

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
