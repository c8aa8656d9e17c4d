"""Measurement files: commanded joint angles and the measured tool point, one pose a row.

    j0,j1,j2,x,y,z
    12.5,-3.25,40.0,101.234,-55.012,-1012.377
    ...

Columns by name, in any order (more columns may follow, e.g. a pose name, and are
ignored); joint angles in degrees as commanded (the controller's joint positions), the
tool point in mm in the robot's base frame (a laser tracker's or CMM's reading,
transformed into the base frame).  Blank lines and lines starting with ``#`` are
skipped.  Every error names the file and line: :class:`CalibrationError`.
"""
from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, field
from typing import List, Optional, Sequence

import numpy as np

COLUMNS = ("j0", "j1", "j2", "x", "y", "z")


class CalibrationError(ValueError):
    """Data that cannot give a model; the message names the file (and line) where it can."""

    def __init__(self, message: str, path: Optional[str] = None, line: Optional[int] = None):
        self.path, self.line, self.message = path, line, message
        where = f"{path}:{line}: " if path and line else f"{path}: " if path else ""
        super().__init__(where + message)


@dataclass
class Measurements:
    joints: np.ndarray            # (N, 3) deg, commanded
    points: np.ndarray            # (N, 3) mm, measured, base frame
    lines: np.ndarray             # (N,) the file's line of each pose (1-based)
    path: str = "<measurements>"
    extra: List[str] = field(default_factory=list)  # ignored columns

    def __len__(self) -> int:
        return len(self.joints)

    def subset(self, keep) -> "Measurements":
        keep = np.asarray(keep)
        return Measurements(self.joints[keep], self.points[keep], self.lines[keep], self.path,
                            self.extra)

    def where(self, k: int) -> str:
        return f"{self.path}:{int(self.lines[k])}"


def read(path: "str | os.PathLike[str]") -> Measurements:
    """Read a measurement CSV (see the module doc); raises :class:`CalibrationError`."""
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8-sig", newline="") as fh:  # -sig: a spreadsheet's BOM
            text = fh.read()
    except OSError as exc:
        raise CalibrationError(f"cannot read: {exc.strerror}", path) from None
    except UnicodeDecodeError:
        raise CalibrationError("not a text file (UTF-8)", path) from None
    return parse(text, path)


def parse(text: str, path: str = "<measurements>") -> Measurements:
    rows = []
    header = None
    header_line = 0
    for number, row in enumerate(csv.reader(io.StringIO(text)), start=1):
        cells = [c.strip() for c in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        if header is None:
            header, header_line = [c.lower() for c in cells], number
            _check_header(header, path, number)
            continue
        rows.append((number, cells))
    if header is None:
        raise CalibrationError(f"empty: no header ({','.join(COLUMNS)}) and no rows", path)
    cols = [header.index(c) for c in COLUMNS]
    values = np.empty((len(rows), 6))
    lines = np.empty(len(rows), dtype=np.int64)
    for k, (number, cells) in enumerate(rows):
        if len(cells) < len(header):
            raise CalibrationError(f"{len(cells)} values, the header (line {header_line}) has "
                                   f"{len(header)}", path, number)
        for m, c in enumerate(cols):
            try:
                v = float(cells[c])
            except ValueError:
                raise CalibrationError(f"{COLUMNS[m]} = {cells[c]!r} is not a number", path,
                                       number) from None
            if not math.isfinite(v):
                raise CalibrationError(f"{COLUMNS[m]} = {cells[c]!r} is not finite", path, number)
            values[k, m] = v
        lines[k] = number
    extra = [h for h in header if h not in COLUMNS]
    return Measurements(values[:, :3].copy(), values[:, 3:].copy(), lines, path, extra)


def _check_header(header: Sequence[str], path: str, line: int) -> None:
    try:
        [float(c) for c in header]
        numeric = True
    except ValueError:
        numeric = False
    if numeric:
        raise CalibrationError(f"no header: the first row must name the columns "
                               f"({','.join(COLUMNS)})", path, line)
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise CalibrationError(f"missing column{'s' if len(missing) > 1 else ''} "
                               f"{', '.join(missing)}: the header must name "
                               f"{','.join(COLUMNS)} (joint angles in deg, the measured tool "
                               f"point in mm), got {','.join(header)}", path, line)
    dup = sorted({c for c in COLUMNS if header.count(c) > 1})
    if dup:
        raise CalibrationError(f"column{'s' if len(dup) > 1 else ''} {', '.join(dup)} "
                               "named twice", path, line)


def write(path: "str | os.PathLike[str]", joints: np.ndarray, points: np.ndarray,
          comments: Sequence[str] = ()) -> None:
    """Write a measurement CSV (joint angles and points to 1e-6 deg / mm)."""
    with open(path, "w", encoding="utf-8", newline="") as fh:
        for c in comments:
            fh.write(f"# {c}\n")
        fh.write(",".join(COLUMNS) + "\n")
        for j, x in zip(np.asarray(joints, dtype=float), np.asarray(points, dtype=float)):
            fh.write(",".join(f"{v:.6f}" for v in (*j[:3], *x[:3])) + "\n")
