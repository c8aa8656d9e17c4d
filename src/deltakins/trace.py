"""The run's trace as it streams out of motion: the CSV (a row per servo period, the
README's columns) and the summary's figures, a chunk of rows at a time, so that a run
of any length keeps only the chunk in hand."""
from __future__ import annotations

import math
from typing import Optional, Set, TextIO

import numpy as np

from ._hal import ffi, lib
from .kinematics import Delta

COLUMNS = ["t", "x", "y", "z", "j0", "j1", "j2", "fb_j0", "fb_j1", "fb_j2",
           "fb_x", "fb_y", "fb_z", "a", "line"]
EXTRA_AXES = ["b", "c", "u", "v", "w"]  # after "line", on a machine with them


def columns(width: int = 4) -> list:
    """The trace's columns on a machine of points ``width`` wide (x y z a, then b c ...)."""
    return COLUMNS + EXTRA_AXES[:width - 4]


class TraceStream:
    """Receives motion's trace chunks (t, cmd, fb, point, line); writes them to ``out``
    (an open text file, or None) and keeps the figures of the summary."""

    def __init__(self, robot: Delta, out: Optional[TextIO] = None, width: int = 4,
                 mm_per_unit: float = 1.0):
        """``mm_per_unit``: the machine's length unit in mm (25.4 on an inch machine):
        the trace's lengths are mm whatever the machine's (the summary's figures stay
        in the machine's unit)."""
        self.robot, self.out = robot, out
        self.mm_per_unit = float(mm_per_unit)
        # more receivers of the chunks as they come (t, cmd, fb, pts, line): the virtual
        # robot of a vismach model (run.TraceRecorder)
        self.taps: list = []
        self.width = width
        self.columns = columns(width)
        self.samples = 0
        self.t_end = 0.0
        self.peak_joint_speed = np.zeros(width)  # (kept by dk_trace_chunk, in place)
        self.lines: Set[int] = set()
        self.last_point: Optional[np.ndarray] = None
        # dk_trace_chunk's own: the last row (speeds across chunks), the path error
        self._has_last, self._last_t = ffi.new("int32_t *"), ffi.new("double *")
        self._last_cmd: Optional[np.ndarray] = None
        self._max_err = ffi.new("double *", 0.0)
        self.fault: Optional[str] = None  # a row with a non-finite value: what, when
        if out is not None:
            out.write(",".join(self.columns) + "\n")

    @property
    def max_path_error(self) -> float:
        """The largest distance yet between the fed-back tool point and the commanded."""
        return float(self._max_err[0])

    def __call__(self, t, cmd, fb, pts, line) -> None:
        if not len(t) or self.fault is not None:
            return
        for tap in self.taps:
            tap(t, cmd, fb, pts, line)
        fb_xyz = self.robot.forward(fb[:, :3])
        t, cmd, fb, pts, fb_xyz = (np.ascontiguousarray(a, dtype=float)
                                   for a in (t, cmd, fb, pts, fb_xyz))
        k = self._figures(t, cmd, fb, pts, fb_xyz)
        if k < len(t):  # a fault: the rows before it are the trace, none after
            names = [f"{n}" for n, v in zip(COLUMNS[1:14] + EXTRA_AXES, np.concatenate(
                [pts[k, :3], cmd[k, :3], fb[k, :3], fb_xyz[k], pts[k, 3:self.width]]))
                if not math.isfinite(v)]
            self.fault = f"{', '.join(names)} not finite at t = {t[k]:.3f} s"
            t, cmd, fb, fb_xyz, pts, line = t[:k], cmd[:k], fb[:k], fb_xyz[:k], pts[:k], line[:k]
            if not len(t):
                return
        if self.out is not None:
            self._write(t, cmd, fb, fb_xyz, pts, line)
        # the lines moved: each run of equal lines once (a set: np.unique imports numpy.ma)
        line = np.asarray(line)
        self.lines.update(line[np.r_[True, line[1:] != line[:-1]]].tolist())
        self.samples += len(t)
        self.t_end = float(t[-1])
        self.last_point = np.array(pts[-1])

    def _figures(self, t, cmd, fb, pts, fb_xyz) -> int:
        """dk_trace_chunk: the rows before the first not finite; the path error and the
        joints' peak speeds over them (csrc/hal/dk_trace.c)."""
        joints = cmd.shape[1]
        if self._last_cmd is None:
            self._last_cmd = np.zeros(joints)
        if joints != len(self._last_cmd) or joints < self.width or fb.shape != cmd.shape:
            raise ValueError(f"a trace chunk of {joints} joints (fed back {fb.shape[1]}) on a "
                             f"trace {self.width} wide, after chunks of {len(self._last_cmd)}")
        k = lib.dk_trace_chunk(len(t), cmd.shape[1], pts.shape[1], self.width,
                               ffi.from_buffer("double[]", t), ffi.from_buffer("double[]", cmd),
                               ffi.from_buffer("double[]", fb), ffi.from_buffer("double[]", pts),
                               ffi.from_buffer("double[]", fb_xyz), self._has_last,
                               self._last_t, ffi.from_buffer("double[]", self._last_cmd),
                               self._max_err, ffi.from_buffer("double[]", self.peak_joint_speed))
        if k < 0:
            raise ValueError(f"dk_trace_chunk refused a chunk of {len(t)} rows ({k})")
        return int(k)

    def _write(self, t, cmd, fb, fb_xyz, pts, line) -> None:
        k = self.mm_per_unit
        if k != 1.0:  # lengths in mm: x y z, fb_x fb_y fb_z, and U V W among the extra axes
            pts = pts * np.array([k, k, k, 1, 1, 1, k, k, k][:pts.shape[1]])
            fb_xyz = fb_xyz * k
        table = np.column_stack([t, pts[:, :3], cmd[:, :3], fb[:, :3], fb_xyz, pts[:, 3]])
        lines = np.asarray(line).tolist()
        # 9 decimals: a point to the nanometre, an angle to 1e-9 deg (the kinematics'
        # agreement with LinuxCNC's is checked to that on the trace itself)
        text = [",".join(f"{v:.9f}" for v in row) + f",{n}" for row, n in zip(table.tolist(), lines)]
        if self.width > 4:  # b c ... after the line
            extra = pts[:, 4:self.width].tolist()
            text = [row + "," + ",".join(f"{v:.9f}" for v in more) for row, more in zip(text, extra)]
        self.out.write("\n".join(text) + "\n")
