"""Measurement files: commanded joint angles and the measured tool point, one pose a row.

    j0,j1,j2,x,y,z
    12.5,-3.25,40.0,101.234,-55.012,-1012.377
    ...

Columns by name, in any order (more columns may follow, e.g. a pose name, and are
ignored); joint angles in degrees as commanded (the controller's joint positions), the
tool point in mm in the robot's base frame (a laser tracker's or CMM's reading,
transformed into the base frame).  Blank lines and lines starting with ``#`` are
skipped.  Every error names the file and line: :class:`CalibrationError`.

Refused: a file that is not a regular file or is larger than limits.MAX_TEXT_FILE_BYTES,
more than limits.MAX_MEASUREMENTS rows, a row with more or fewer values than the header
has columns (empty cells beyond the header are not values), a value that is not a
finite number, a joint angle beyond 1e15 deg or a coordinate beyond 1e75 mm (what the
kinematics computes with).
"""
from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import field
from typing import List, Optional, Sequence

import numpy as np

from .. import limits
from ..files import InputFileError, read_text
from ..records import record

COLUMNS = ("j0", "j1", "j2", "x", "y", "z")

#: the largest joint angle (deg) and coordinate (mm) the kinematics computes with
#: (csrc: DK_OUT_OF_RANGE beyond)
MAX_ANGLE, MAX_COORDINATE = 1e15, 1e75


class CalibrationError(ValueError):
    """Data that cannot give a model; the message names the file (and line) where it can."""

    def __init__(self, message: str, path: Optional[str] = None, line: Optional[int] = None):
        self.path, self.line, self.message = path, line, message
        where = f"{path}:{line}: " if path and line else f"{path}: " if path else ""
        super().__init__(where + message)


def require_seed_frame(robot, path=None) -> None:
    """Calibration identifies the chains in deltakins' own frame and joint sign: a
    machine in LinuxCNC's rotarydeltakins frame is refused (CalibrationError), never
    fitted with its angles' signs and axes mixed up."""
    if robot.frame != "seed":
        raise CalibrationError("[KINS]KINEMATICS: the machine works in LinuxCNC's "
                               "rotarydeltakins frame; calibration works in deltakins' own: "
                               "KINEMATICS = deltakins conventions=seed", path)


@record
class Measurements:
    """Measured poses: commanded joints, measured tool points, their file lines."""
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
    try:  # -sig: a spreadsheet's byte order mark is not part of the header
        text = read_text(path, limits.MAX_TEXT_FILE_BYTES, encoding="utf-8-sig")
    except InputFileError as exc:
        raise CalibrationError(exc.message, path) from None
    return parse(text, path)


def parse(text: str, path: str = "<measurements>") -> Measurements:
    header, header_line, rows = _rows(text, path)
    cols = [header.index(c) for c in COLUMNS]
    values = np.empty((len(rows), 6))
    lines = np.empty(len(rows), dtype=np.int64)
    for k, (number, cells) in enumerate(rows):
        _check_width(cells, header, header_line, path, number)
        for m, c in enumerate(cols):
            values[k, m] = _value(COLUMNS[m], cells[c], path, number)
        lines[k] = number
    extra = [h for h in header if h not in COLUMNS]
    return Measurements(values[:, :3].copy(), values[:, 3:].copy(), lines, path, extra)


def _rows(text: str, path: str):
    """(the header's names, its line, [(line, cells)]) of the CSV text."""
    rows = []
    header = None
    header_line = 0
    reader = csv.reader(io.StringIO(text))
    while True:
        try:
            row = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:  # (a field beyond csv's size limit, a stray quote)
            raise CalibrationError(f"not a CSV row: {exc}", path, reader.line_num) from None
        number = reader.line_num
        cells = [c.strip() for c in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        if header is None:
            header, header_line = [c.lower() for c in cells], number
            while header and not header[-1]:  # a spreadsheet's empty columns at the end
                header.pop()
            _check_header(header, path, number)
            continue
        if len(rows) >= limits.MAX_MEASUREMENTS:
            raise CalibrationError(f"more than {limits.MAX_MEASUREMENTS:,} measurement rows",
                                   path, number)
        rows.append((number, cells))
    if header is None:
        raise CalibrationError(f"empty: no header ({','.join(COLUMNS)}) and no rows", path)
    if not rows:
        raise CalibrationError("no measurements: a header and no rows", path, header_line)
    return header, header_line, rows


def _check_width(cells, header, header_line: int, path: str, number: int) -> None:
    """A row has exactly a value per header column (empty cells beyond are not values)."""
    width = len(cells)
    while width > len(header) and not cells[width - 1]:
        width -= 1
    if width != len(header):
        raise CalibrationError(f"{width} values, the header (line {header_line}) has "
                               f"{len(header)}", path, number)


def _value(name: str, cell: str, path: str, number: int) -> float:
    try:
        v = float(cell)
    except ValueError:
        raise CalibrationError(f"{name} = {cell!r:.40} is not a number", path, number) from None
    if not math.isfinite(v):
        raise CalibrationError(f"{name} = {cell!r:.40} is not finite", path, number)
    bound = MAX_ANGLE if name.startswith("j") else MAX_COORDINATE
    if abs(v) > bound:
        raise CalibrationError(f"{name} = {cell!r:.40} is beyond the {bound:g} "
                               f"{'deg' if name.startswith('j') else 'mm'} the kinematics "
                               "computes with", path, number)
    return v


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
