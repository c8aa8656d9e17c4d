"""Measurement poses a config allows: reachable, regular, within its limits.

:func:`candidates` draws joint vectors uniformly within the config's joint limits, puts
them through the forward kinematics and keeps the tool points that pass every point
check of ``deltakins check`` (:func:`deltakins.check.check_points`: the workspace, the
active joint limits, the passive limits, the distance to singularities, collisions), so
a program that visits them passes ``deltakins check`` point by point; the moves between
them are checked by :func:`deltakins.calibration.planning.plan` with the whole program.
"""
from __future__ import annotations

import math
import os
from dataclasses import replace
from typing import List, Optional, Tuple

import numpy as np

from ..check import CheckConfig, Report, check_points
from ..config import Ini

#: joint range sampled where a config gives no limit (deg)
DEFAULT_RANGE = (-40.0, 80.0)


def check_config(config) -> CheckConfig:
    if isinstance(config, CheckConfig):
        return config
    return CheckConfig.from_ini(config if isinstance(config, Ini) else Ini.read(config))


def joint_range(cfg: CheckConfig) -> Tuple[np.ndarray, np.ndarray]:
    lo = np.where(np.isfinite(cfg.joint_min[:3]), cfg.joint_min[:3], DEFAULT_RANGE[0])
    hi = np.where(np.isfinite(cfg.joint_max[:3]), cfg.joint_max[:3], DEFAULT_RANGE[1])
    return lo, hi


def violations_at(cfg: CheckConfig, points: np.ndarray) -> List[set]:
    """The kinds of check violation at each tool point (N, 3): empty sets pass."""
    pts = np.column_stack([np.asarray(points, dtype=float)[:, :3], np.zeros(len(points))])
    report = Report()
    for k in range(len(pts)):
        check_points(cfg, pts[k:k + 1], "pose", k + 1, report)
    out: List[set] = [set() for _ in range(len(pts))]
    for v in report.violations():
        out[v.line - 1].add(v.kind)
    return out


def stricter(cfg: CheckConfig, joint: float = 2.0, passive: float = 2.0,
             conditioning: float = 1.25, clearance: float = 5.0) -> CheckConfig:
    """The config's checks with margins: joints ``joint`` deg inside their limits, the
    passive joints ``passive`` deg inside theirs, ``conditioning`` times the minimum
    conditioning, ``clearance`` mm more link radius: for poses a robot a few mm off the
    nominal (the real one, before calibration) can still take."""
    return replace(cfg, joint_min=cfg.joint_min + joint, joint_max=cfg.joint_max - joint,
                   swing_limit=cfg.swing_limit - passive, elbow_min=cfg.elbow_min + passive,
                   elbow_max=cfg.elbow_max - passive,
                   min_conditioning=min(cfg.min_conditioning * conditioning, 0.5),
                   link_radius=cfg.link_radius + clearance)


def segment_ok(cfg: CheckConfig, a: np.ndarray, b: np.ndarray, step: float = 10.0) -> np.ndarray:
    """Which straight moves a -> b[k] (b: (N, 3)) pass the point checks, sampled every
    ``step`` mm (the program check samples every 1 mm)."""
    out = np.ones(len(b), bool)
    report = Report()
    for k in range(len(b)):
        m = max(2, int(np.ceil(np.linalg.norm(b[k] - a) / step)) + 1)
        f = np.linspace(0.0, 1.0, m)[:, None]
        pts = np.column_stack([a + f * (b[k] - a), np.zeros(m)])
        check_points(cfg, pts, "move", k + 1, report)
    for v in report.violations():
        out[v.line - 1] = False
    return out


def candidates(config, n: int, rng: Optional[np.random.Generator] = None,
               hub: Optional[np.ndarray] = None, max_tries: int = 20,
               strict: bool = True) -> Tuple[np.ndarray, np.ndarray]:
    """Up to n (joints (n, 3) deg, tool points (n, 3) mm) of the config's robot that pass
    the point checks (with the margins of :func:`stricter` if ``strict``), and, given a
    ``hub`` point, whose straight move from the hub passes them too."""
    cfg = check_config(config)
    if strict:
        cfg = stricter(cfg)
    rng = rng or np.random.default_rng(0)
    lo, hi = joint_range(cfg)
    lo, hi = np.maximum(lo, cfg.joint_min[:3]), np.minimum(hi, cfg.joint_max[:3])
    if (hi <= lo).any():
        raise ValueError("the joint limits leave no room for measurement poses")
    joints, points = [], []
    have = 0
    for _ in range(max_tries):
        th = rng.uniform(lo, hi, (max(2 * (n - have), 64), 3))
        x, status = cfg.robot.forward_status(th)
        ok = status == 0
        th, x = th[ok], x[ok]
        # the IK must give back the same joints: the elbow-out branch the controller uses
        back = cfg.robot.inverse(x)
        ok = np.all(np.abs(back - th) < 1e-6, axis=1)
        th, x = th[ok], x[ok]
        good = np.array([not kinds for kinds in violations_at(cfg, x)], bool)
        th, x = th[good], x[good]
        if hub is not None and len(x):
            good = segment_ok(cfg, np.asarray(hub, dtype=float)[:3], x)
            th, x = th[good], x[good]
        joints.append(th)
        points.append(x)
        have += len(th)
        if have >= n:
            break
    th, x = np.concatenate(joints)[:n], np.concatenate(points)[:n]
    return th, x


def program_poses(program: "str | os.PathLike[str]", start=None, *,
                  files_read: Optional[List[str]] = None, max_poses: Optional[int] = None,
                  **options) -> Tuple[np.ndarray, List[int]]:
    """The tool points (N, 3) where a program dwells (G4), and the lines of the dwells:
    the poses of a measurement program such as ``deltakins calibrate --plan``'s.

    ``options``: the interpreter's (``max_lines``, ``search_path``: see
    :func:`deltakins.gcode.options_from_ini`; its default executed-line limit bounds an
    endless loop).  ``files_read``: a list the files the interpreter read (the program,
    its subroutine files) are appended to.  More than ``max_poses`` (default
    limits.MAX_MEASUREMENTS) poses is a CalibrationError at the dwell's line."""
    from .. import limits
    from ..gcode import Interpreter
    from ..planner import Arc, Line, segments
    from ..planner.path import Dwell
    from .measurements import CalibrationError

    most = limits.MAX_MEASUREMENTS if max_poses is None else max_poses
    interpreter = Interpreter(os.fspath(program), **options)
    here = None if start is None else np.asarray(start, dtype=float)
    pts, lines = [], []
    try:
        for item in segments(interpreter.run(), start=start,
                             machine_units=interpreter.machine_units):
            if isinstance(item, (Line, Arc)):
                here = np.asarray(item.end, dtype=float)
            elif isinstance(item, Dwell) and here is not None:
                if not pts or not np.allclose(pts[-1], here[:3]):
                    if len(pts) >= most:
                        raise CalibrationError(f"more than {most:,} measurement poses (dwells at "
                                               "new points)", item.source.file, item.source.line)
                    pts.append(here[:3].copy())
                    lines.append(item.source.line)
    finally:
        if files_read is not None:
            files_read.extend([os.fspath(program), *getattr(interpreter, "files_read", ())])
    return (np.array(pts) if pts else np.zeros((0, 3))), lines


def spread(points: np.ndarray) -> float:
    """RMS distance of points from their centroid (mm): how widely poses are spread."""
    p = np.asarray(points, dtype=float)
    if len(p) == 0:
        return 0.0
    return float(math.sqrt(np.mean(np.sum((p - p.mean(axis=0)) ** 2, axis=1))))
