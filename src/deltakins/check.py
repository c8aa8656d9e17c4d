"""Off-line verification of a program against the robot, along the whole path.

LinuxCNC checks joint limits at a move's end points only; on a delta a move between two
reachable points can leave the workspace, overspeed a joint, or bend a passive joint
too far in between.  This samples every move finely (the programmed geometry, then the
planned, timed trajectory) and reports each violation once per program line, at its
worst point, as ``FILE:LINE: message``:

* reachability (the workspace), active joint limits ([JOINT_n] MIN_LIMIT, MAX_LIMIT),
* passive joint limits ([KINS] SWING_LIMIT, ELBOW_MIN, ELBOW_MAX),
* distance to singularities ([KINS] MIN_CONDITIONING, the reciprocal condition number
  of the Jacobian),
* collisions of the tool, the platform and the arms (segments of radius
  [KINS] LINK_RADIUS) with the obstacles ([OBSTACLE_n]: TYPE = box with MIN/MAX
  corners, or TYPE = cylinder with CENTER x y, RADIUS, Z_MIN, Z_MAX),
* joint velocity and acceleration of the planned trajectory.
"""
from __future__ import annotations

import math
from typing import Dict, List, Optional, Tuple, Union

import numpy as np

from .config import (ConfigError, Ini, joint_count, machine_units, mm_per_unit, passive_limits,
                     point_width)
from ._kins import ffi, lib
from .kinematics import Delta
from .planner import Arc, Line
from .planner.path import path_key, remember
from .records import record

AXES = "XYZABCUVW"  # a point's coordinates, in order

STEP = 1.0  # mm between checked points along a move
CHUNK = 100_000  # points checked at once at most


@record(frozen=True)
class Violation:
    """One finding of the check: where (file, line), what kind, the message, the tool point."""
    file: str
    line: int
    kind: str       # workspace, joint_limit, passive, singularity, collision, velocity, ...
    message: str
    point: Tuple[float, ...]

    def __str__(self) -> str:
        return f"{self.file}:{self.line}: {self.message}"


@record(frozen=True)
class Obstacle:
    """A keep-out volume of [OBSTACLE_n]: a box or an upright cylinder."""
    name: str
    kind: str                  # "box" or "cylinder"
    lo: np.ndarray             # box: min corner; cylinder: (cx, cy, z_min)
    hi: np.ndarray             # box: max corner; cylinder: (radius, 0, z_max)

    def inside(self, p: np.ndarray, margin: float) -> np.ndarray:
        """Which points (..., 3) are within margin of the obstacle."""
        if self.kind == "box":
            return np.all((p >= self.lo - margin) & (p <= self.hi + margin), axis=-1)
        cx, cy, z0 = self.lo
        radius, _, z1 = self.hi
        r = np.hypot(p[..., 0] - cx, p[..., 1] - cy)
        return (r <= radius + margin) & (p[..., 2] >= z0 - margin) & (p[..., 2] <= z1 + margin)

    def hits(self, a: np.ndarray, b: np.ndarray, margin: float) -> np.ndarray:
        """Which segments a -> b (..., 3) come within margin of the obstacle, exactly
        (the whole segment, not samples along it: a thin table cannot slip between
        them).  The obstacle grown by margin is the box with its sides moved out by
        margin, the cylinder with radius and ends grown by it: a little more than the
        true clearance at a box's edges and corners, never less (in C:
        csrc/workspace/dk_obstacle.c)."""
        a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        shape = a.shape[:-1]
        a = np.ascontiguousarray(a.reshape(-1, 3))
        b = np.ascontiguousarray(b.reshape(-1, 3))
        hit = np.zeros(len(a), dtype=np.uint8)
        pa, pb, out = ffi.from_buffer("double[]", a), ffi.from_buffer("double[]", b), \
            ffi.from_buffer("uint8_t[]", hit)
        if self.kind == "box":
            lo, hi = (np.ascontiguousarray(v, dtype=float) for v in (self.lo, self.hi))
            rc = lib.dk_segments_hit_box(pa, pb, len(a), ffi.from_buffer("double[]", lo),
                                         ffi.from_buffer("double[]", hi), margin, out)
        else:
            (cx, cy, z0), (radius, _, z1) = (map(float, v) for v in (self.lo, self.hi))
            rc = lib.dk_segments_hit_cylinder(pa, pb, len(a), cx, cy, z0, z1, radius, margin, out)
        if rc < 0:
            raise ValueError(f"[{self.name}]: segments or obstacle not finite, or a bad "
                             f"margin ({margin!r})")
        return hit.reshape(shape).astype(bool)


def _vector(ini: Ini, section: str, key: str, n: int) -> np.ndarray:
    text = ini.get(section, key)
    line = ini.line_of(section, key)
    if text is None:
        raise ConfigError(ini.path, ini.line_of(section), f"[{section}] needs {key}")
    try:
        values = [float(v) for v in text.replace(",", " ").split()]
    except ValueError:
        raise ConfigError(ini.path, line, f"[{section}]{key} = {text!r}: numbers expected") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise ConfigError(ini.path, line, f"[{section}]{key} needs {n} finite numbers")
    return np.array(values)


def obstacles_from_ini(ini: Ini) -> List[Obstacle]:
    out = []
    for section in ini.sections:
        if not section.startswith("OBSTACLE"):
            continue
        kind = (ini.get(section, "TYPE") or "").strip().lower()
        if kind == "box":
            lo, hi = _vector(ini, section, "MIN", 3), _vector(ini, section, "MAX", 3)
            if (lo > hi).any():
                raise ConfigError(ini.path, ini.line_of(section, "MIN"), f"[{section}] MIN > MAX")
            out.append(Obstacle(section, "box", lo, hi))
        elif kind == "cylinder":
            c = _vector(ini, section, "CENTER", 2)
            radius = ini.number(section, "RADIUS")
            z0, z1 = ini.number(section, "Z_MIN"), ini.number(section, "Z_MAX")
            out.append(Obstacle(section, "cylinder", np.array([c[0], c[1], z0]),
                                np.array([radius, 0.0, z1])))
        else:
            raise ConfigError(ini.path, ini.line_of(section, "TYPE"),
                              f"[{section}]TYPE must be box or cylinder")
    return out


@record
class CheckConfig:
    """What the geometric and timing checks read of a config, read once."""
    robot: Delta
    joint_min: np.ndarray
    joint_max: np.ndarray
    swing_limit: float
    elbow_min: float
    elbow_max: float
    min_conditioning: float
    link_radius: float
    obstacles: List[Obstacle]
    ini: Ini
    joints: int = 4           # [KINS]JOINTS: 3, or 4-9 with the extra axes A B C U V W
    units: str = "mm"         # [TRAJ]LINEAR_UNITS: the lengths' unit, "mm" or "in"
    # per coordinate of a point (x y z a ...): [AXIS_L]MIN_LIMIT, MAX_LIMIT (no key: none)
    axis_min: Optional[np.ndarray] = None
    axis_max: Optional[np.ndarray] = None

    @property
    def step(self) -> float:
        """Machine units between checked points along a move (STEP mm)."""
        return STEP / mm_per_unit(self.units)

    @classmethod
    def from_ini(cls, path, robot: Optional[Delta] = None) -> "CheckConfig":
        """``robot``: the machine's kinematics where they are not [KINS]'s alone (the
        geometry on the kinematics module's HAL pins)."""
        ini = path if isinstance(path, Ini) else Ini.read(path)
        robot = robot if robot is not None else Delta.from_ini(ini)
        joints = joint_count(ini)
        width = point_width(ini)
        # without the 4th axis A stays at 0: any A motion is beyond its (absent) joint
        jmin = np.array([ini.number(f"JOINT_{j}", "MIN_LIMIT", -math.inf) if j < joints else 0.0
                         for j in range(width)])
        jmax = np.array([ini.number(f"JOINT_{j}", "MAX_LIMIT", math.inf) if j < joints else 0.0
                         for j in range(width)])
        return cls(robot, jmin, jmax, *passive_limits(ini),
                   ini.number("KINS", "LINK_RADIUS", 0.0),
                   obstacles_from_ini(ini), ini, joints, machine_units(ini),
                   np.array([ini.number(f"AXIS_{a}", "MIN_LIMIT", -math.inf) for a in AXES[:width]]),
                   np.array([ini.number(f"AXIS_{a}", "MAX_LIMIT", math.inf) for a in AXES[:width]]))


class Report:
    """Collects violations, keeping the worst point per (line, kind)."""

    def __init__(self):
        self.worst: Dict[Tuple[str, int, str], Tuple[float, Violation]] = {}

    def add(self, file: str, line: int, kind: str, badness: float, message: str, point) -> None:
        key = (file, line, kind)
        if key not in self.worst or badness > self.worst[key][0]:
            v = Violation(file, line, kind, message, tuple(float(c) for c in point[:3]))
            self.worst[key] = (badness, v)

    def has(self, file: str, line: int, kind: str) -> bool:
        return (file, line, kind) in self.worst

    def has_kind(self, kind: str) -> bool:
        return any(k == kind for _, _, k in self.worst)

    def violations(self) -> List[Violation]:
        return sorted((v for _, v in self.worst.values()), key=lambda v: (v.file, v.line, v.kind))


def unit(joint: int, units: str = "mm") -> str:
    """A joint's unit: the arms and A B C turn (deg), U V W (joints 6-8) slide (the
    machine's length unit)."""
    return units if joint >= 6 else "deg"


def _fmt(p) -> str:
    return f"({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f})"


def check_points(cfg: CheckConfig, pts: np.ndarray, file: str, line: int, report: Report) -> None:
    """The geometric checks at the tool points pts (N, W) of one move."""
    at = _figures(cfg, pts)
    out = at.status != 0
    if out.any():
        k = int(np.argmax(out))
        status = at.status
        chains = [i for i in range(3) if status[k] >> (8 + i) & 1]
        why = (f"chain{'s' if len(chains) > 1 else ''} {', '.join(map(str, chains))} cannot reach"
               if chains else "not a finite point" if (status[k] & 0xff) == lib.DK_NONFINITE
               else "too far out to compute" if (status[k] & 0xff) == lib.DK_OUT_OF_RANGE
               else "no pose there")
        report.add(file, line, "workspace", float(out.sum()),
                   f"outside the workspace at {_fmt(pts[k])} {cfg.units} ({why})", pts[k])
    _axis_limits(cfg, pts, file, line, report)
    if out.all():
        return
    at = at.reached(out)
    p = pts if len(at.status) == len(pts) else pts[~out]
    th4 = np.concatenate((at.theta, p[:, 3:]), axis=1)
    # every joint's limits at once: the words of each joint only where one is passed
    width = th4.shape[1]
    if ((th4 - cfg.joint_max[:width]) > 1e-9).any() or ((cfg.joint_min[:width] - th4) > 1e-9).any():
        _joint_limits(cfg, th4, p, file, line, report)
    _passive_limits(cfg, at, p, file, line, report)
    if cfg.obstacles:
        _collisions(cfg, p, at.starts, at.ends, file, line, report)


def _joint_limits(cfg: CheckConfig, th4: np.ndarray, p: np.ndarray, file: str, line: int,
                  report: Report) -> None:
    """[JOINT_n]MIN_LIMIT and MAX_LIMIT at the reached points p, their joints th4."""
    for j in range(th4.shape[1]):
        over = th4[:, j] - cfg.joint_max[j]
        under = cfg.joint_min[j] - th4[:, j]
        for excess, bound, name in ((over, cfg.joint_max[j], "MAX_LIMIT"),
                                    (under, cfg.joint_min[j], "MIN_LIMIT")):
            if (excess > 1e-9).any():
                k = int(np.argmax(excess))
                where = (f"[JOINT_{j}]{name} = {bound:g}" if j < cfg.joints else
                         "the machine's range: it has no 4th axis ([KINS]JOINTS = 3), A stays 0")
                report.add(file, line, f"joint_limit_{j}", float(excess[k]),
                           f"joint {j} at {th4[k, j]:.3f} {unit(j, cfg.units)} is beyond {where} at {_fmt(p[k])} {cfg.units}",
                           p[k])


def _passive_limits(cfg: CheckConfig, at: "_Figures", p: np.ndarray, file: str, line: int,
                    report: Report) -> None:
    """The passive joints' limits and the conditioning at the reached points p."""
    sw = at.swing
    if (sw > cfg.swing_limit).any():
        k = int(np.argmax(sw))
        report.add(file, line, "swing", float(sw[k]), f"passive swing {sw[k]:.2f} deg is beyond "
                   f"[KINS]SWING_LIMIT = {cfg.swing_limit:g} at {_fmt(p[k])} {cfg.units}", p[k])
    lo, hi = at.elbow_lo, at.elbow_hi
    if (lo < cfg.elbow_min).any():
        k = int(np.argmin(lo))
        report.add(file, line, "elbow_min", float(-lo[k]), f"elbow angle {lo[k]:.2f} deg is below "
                   f"[KINS]ELBOW_MIN = {cfg.elbow_min:g} at {_fmt(p[k])} {cfg.units}", p[k])
    if (hi > cfg.elbow_max).any():
        k = int(np.argmax(hi))
        report.add(file, line, "elbow_max", float(hi[k]), f"elbow angle {hi[k]:.2f} deg is above "
                   f"[KINS]ELBOW_MAX = {cfg.elbow_max:g} at {_fmt(p[k])} {cfg.units}", p[k])
    if cfg.min_conditioning > 0:
        inv = 1.0 / at.cond
        if (inv < cfg.min_conditioning).any():
            k = int(np.argmin(inv))
            report.add(file, line, "singularity", float(-inv[k]), f"too close to a singularity: "
                       f"conditioning 1/cond(J) = {inv[k]:.4f} < [KINS]MIN_CONDITIONING = "
                       f"{cfg.min_conditioning:g} at {_fmt(p[k])} {cfg.units}", p[k])


class _Figures:
    """What csrc/workspace/dk_check.c gives at a move's points (dk_check.h)."""

    __slots__ = ("theta", "status", "swing", "elbow_lo", "elbow_hi", "cond", "starts", "ends")

    def __init__(self, n: int, conditioning: bool):
        self.theta = np.empty((n, 3))
        self.status = np.empty(n, np.int32)
        self.swing, self.elbow_lo, self.elbow_hi = np.empty(n), np.empty(n), np.empty(n)
        self.cond = np.empty(n) if conditioning else None
        self.starts = np.empty((n, BODIES, 3))
        self.ends = np.empty((n, BODIES, 3))

    def reached(self, out: np.ndarray) -> "_Figures":
        """The figures of the points reached (out False): these, where all are."""
        if not out.any():
            return self
        keep = ~out
        kept = _Figures.__new__(_Figures)
        for name in self.__slots__:
            value = getattr(self, name)
            setattr(kept, name, None if value is None else value[keep])
        return kept


#: the bodies of dk_check_points' segments, in its order
BODY_NAMES = ["tool"] + [f"{part} {i}" for i in range(3) for part in ("upper arm", "forearm")]
BODIES = len(BODY_NAMES)


def _figures(cfg: CheckConfig, pts: np.ndarray) -> _Figures:
    xyz = np.ascontiguousarray(pts[:, :3], dtype=np.float64)
    n = len(xyz)
    at = _Figures(n, cfg.min_conditioning > 0)

    def out(a, kind="double[]"):
        return ffi.NULL if a is None else ffi.from_buffer(kind, a)

    bad = lib.dk_check_points(cfg.robot._model, n, out(xyz), lib.DK_ELBOW_OUT, out(at.theta),
                              out(at.status, "int32_t[]"), out(at.swing), out(at.elbow_lo),
                              out(at.elbow_hi), out(at.cond), out(at.starts), out(at.ends))
    if bad < 0:
        raise ValueError(f"dk_check_points refused {n} points")
    return at


def _axis_limits(cfg: CheckConfig, pts: np.ndarray, file: str, line: int,
                 report: Report) -> None:
    """[AXIS_L]MIN_LIMIT and MAX_LIMIT, LinuxCNC's soft limits on the program's axes."""
    if cfg.axis_min is None:
        return
    width = min(pts.shape[1], len(cfg.axis_min))
    with np.errstate(invalid="ignore"):  # (every axis at once first; NaN passes no limit)
        if not (((pts[:, :width] - cfg.axis_max[:width]) > 1e-9).any()
                or ((cfg.axis_min[:width] - pts[:, :width]) > 1e-9).any()):
            return
    for c in range(width):
        with np.errstate(invalid="ignore"):
            over, under = pts[:, c] - cfg.axis_max[c], cfg.axis_min[c] - pts[:, c]
        for excess, bound, name in ((over, cfg.axis_max[c], "MAX_LIMIT"),
                                    (under, cfg.axis_min[c], "MIN_LIMIT")):
            if (excess > 1e-9).any():
                k = int(np.nanargmax(excess))
                what = "deg" if 3 <= c < 6 else cfg.units
                report.add(file, line, f"axis_limit_{AXES[c]}", float(excess[k]),
                           f"{AXES[c]} at {pts[k, c]:.4f} {what} is beyond [AXIS_{AXES[c]}]{name} "
                           f"= {bound:g} at {_fmt(pts[k])} {cfg.units}", pts[k])


def _collisions(cfg: CheckConfig, p: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                file: str, line: int, report: Report) -> None:
    """The bodies (segments starts -> ends, (N, BODIES, 3)) against every obstacle."""
    names = BODY_NAMES
    for ob in cfg.obstacles:  # one message per obstacle, naming every body that hits it
        hit_any = ob.hits(starts, ends, cfg.link_radius)  # (N, 7)
        if not hit_any.any():
            continue
        hits = [(names[b], hit_any[:, b]) for b in np.flatnonzero(hit_any.any(axis=0))]
        if hits:
            first = min(int(np.argmax(hit)) for _, hit in hits)
            who_names = [name for name, _ in hits]
            who = who_names[0] if len(who_names) == 1 else ", ".join(who_names[:-1]) + " and " + who_names[-1]
            report.add(file, line, f"collision {ob.name}", float(sum(h.sum() for _, h in hits)),
                       f"the {who} collide{'s' if len(who_names) == 1 else ''} with [{ob.name}] "
                       f"({ob.kind}) at tool point {_fmt(p[first])} {cfg.units}", p[first])


def check_move(cfg: CheckConfig, item: Union[Line, Arc], report: Report) -> None:
    """The geometric checks of one move, every STEP mm (cfg.step) along it, in chunks of at most
    CHUNK points (memory does not grow with the move); a move that has left the
    workspace is not followed further (what lies beyond says nothing more)."""
    file, line = item.source.file, item.source.line
    with np.errstate(over="ignore"):
        length = item.length
    if not math.isfinite(length):  # ends beyond what a double can span: they say enough
        check_points(cfg, np.array([item.start, item.end]), file, line, report)
        return
    n = max(2, int(math.ceil(length / cfg.step)) + 1)
    for lo in range(0, n, CHUNK):
        k = np.arange(lo, min(lo + CHUNK, n), dtype=float)
        pts = item.at(length * k / (n - 1))
        check_points(cfg, pts, file, line, report)
        if report.has(file, line, "workspace"):
            break


class MoveChecks:
    """check_move of the moves seen last, by their geometry: a move the program
    repeats (a cycle in a loop) is checked once and its findings given again at its
    own line.  At most MAX_MOVES kept, the oldest going first."""

    MAX_MOVES = 4096

    def __init__(self, cfg: CheckConfig):
        self.cfg = cfg
        self._found: Dict[tuple, list] = {}

    def check(self, item: Union[Line, Arc], report: Report) -> None:
        key = path_key(item)
        found = self._found.get(key)
        if found is None:
            own = Report()
            check_move(self.cfg, item, own)
            found = [(kind, badness, v.message, v.point) for (_, _, kind), (badness, v)
                     in own.worst.items()]
            remember(self._found, key, found, self.MAX_MOVES)
        for kind, badness, message, point in found:
            report.add(item.source.file, item.source.line, kind, badness, message, point)


def check_block_timing(cfg: CheckConfig, limits, b, previous, report: Report) -> None:
    """Joint speed and acceleration of one block of the planned trajectory, by finite
    differences of the servo samples (the planner keeps to the limits: this verifies
    it; a test plans with other limits to see it catch a trajectory that does not).
    A block split from one plan is checked across the split (``previous``'s last
    samples lead it in); a plan's first and last acceleration are not (the start
    from and the stop to rest between two servo samples)."""
    if b.still:
        return
    vmax = np.asarray(limits.joint_velocity, float)
    amax = np.asarray(limits.joint_acceleration, float)
    lead = 2 if b.continued and previous is not None and len(previous.t) >= 2 else 0
    t, joints, points, lines, files = _led_in(b, previous, lead)
    if len(t) < 3:
        return
    th = np.concatenate((joints[:, :3], points[:, 3:]), axis=1)
    speed, accel = _worst_rates(t, th, vmax, amax, skip_first=0 if lead else 1,
                                skip_last=0 if b.continues else 1)
    if speed.excess > 0:
        r, j = speed.sample, speed.column
        report.add(files[r], int(lines[r]), f"velocity_{j}", float(speed.excess),
                   f"joint {j} speed {speed.value:.1f} {unit(j)}/s exceeds [JOINT_{j}]MAX_VELOCITY "
                   f"= {vmax[j]:g}", points[r])
    if accel.excess > 0:
        r, j = accel.sample, accel.column
        report.add(files[r], int(lines[r]), f"acceleration_{j}", float(accel.excess),
                   f"joint {j} acceleration {accel.value:.0f} {unit(j)}/s^2 exceeds "
                   f"[JOINT_{j}]MAX_ACCELERATION = {amax[j]:g}", points[min(r + 1, len(points) - 1)])


def _led_in(b, previous, lead: int):
    """(t, joints, points, lines, files) of block b, led in by the last ``lead``
    samples of ``previous`` (none: b's own)."""
    if not lead:
        return b.t, b.joints, b.points, b.lines, b.files
    return (np.concatenate([previous.t[-lead:], b.t]),
            np.concatenate([previous.joints[-lead:], b.joints]),
            np.concatenate([previous.points[-lead:], b.points]),
            np.concatenate([previous.lines[-lead:], b.lines]),
            list(previous.files[-lead:]) + list(b.files))


def check_block_jerk(cfg: CheckConfig, limits, b, previous, report: Report) -> None:
    """Jerk of one block of the planned trajectory ([TRAJ]PLANNER_TYPE = 1), by third
    differences of the servo samples, across the block before it (``previous``: the
    last block with samples, whose last three lead it in): every joint's against its
    [JOINT_n]MAX_JERK, the tool's (x y z) against [TRAJ]MAX_LINEAR_JERK, each axis'
    against its [AXIS_L]MAX_JERK.  Without a block before, its first three are not
    checked (the rest before the first sample is not in the samples)."""
    if b.still or not limits.jerk_limited or len(b.t) == 0:
        return
    lead = 3 if previous is not None and len(previous.t) >= 3 else 0
    t, joints, points, lines, files = _led_in(b, previous, lead)
    if len(t) < 4:
        return
    dt = np.diff(t)
    if not (dt > 0).all():  # (samples are on the servo clock: never two at one time)
        return
    step = float(np.median(dt))
    th = np.concatenate((joints[:, :3], points[:, 3:]), axis=1)
    checks = []  # (kind, values (n-3, k), limits (k,), names)
    if limits.joint_jerk is not None:
        jj = np.asarray(limits.joint_jerk, float)[:th.shape[1]]
        checks.append(("joint", np.diff(th, n=3, axis=0) / step ** 3, jj))
    if math.isfinite(limits.linear_jerk):
        tool = np.linalg.norm(np.diff(points[:, :3], n=3, axis=0), axis=1)[:, None] / step ** 3
        checks.append(("tool", tool, np.array([limits.linear_jerk])))
    if limits.axis_jerk is not None:
        ja = np.asarray(limits.axis_jerk, float)[:points.shape[1]]
        checks.append(("axis", np.diff(points[:, :len(ja)], n=3, axis=0) / step ** 3, ja))
    first = 0 if lead else 3
    for kind, values, lims in checks:
        ratio = np.abs(values[first:]) / lims - JERK_MARGIN
        if not ratio.size or not (ratio > 0).any():
            continue
        k, j = np.unravel_index(np.argmax(ratio), ratio.shape)
        r = int(k) + first + 3  # the sample the jerk ends at
        value = float(abs(values[k + first, j]))
        if kind == "joint":
            what = (f"joint {j} jerk {value:.0f} {unit(j, cfg.units)}/s^3 exceeds "
                    f"[JOINT_{j}]MAX_JERK = {lims[j]:g}")
        elif kind == "tool":
            what = f"tool jerk {value:.0f} {cfg.units}/s^3 exceeds [TRAJ]MAX_LINEAR_JERK = {lims[0]:g}"
        else:
            what = (f"{AXES[j]} jerk {value:.0f} {'deg' if 3 <= j < 6 else cfg.units}/s^3 exceeds "
                    f"[AXIS_{AXES[j].upper()}]MAX_JERK = {lims[j]:g}")
        report.add(files[r], int(lines[r]), f"jerk_{kind}_{j}", float(ratio[k, j]), what, points[r])


#: what a jerk measured by third differences may be over its limit before the check
#: reports it: the planner keeps to it by the same differences, so rounding alone
JERK_MARGIN = 1.0 + 1e-6

#: what the rates measured by finite differences of servo samples may be over the
#: limits before the check reports them (the differences' own error): 2 %, 5 %
SPEED_MARGIN, ACCEL_MARGIN = 1.02, 1.05


def _worst_rates(t: np.ndarray, th: np.ndarray, vmax: np.ndarray, amax: np.ndarray, *,
                 skip_first: int, skip_last: int):
    """The worst joint speed and acceleration of samples th (N, W) at times t,
    against vmax and amax (csrc/planner/dk_rates.c: one pass, no temporaries)."""
    from ._planner import ffi, lib

    t = np.ascontiguousarray(t, dtype=np.float64)
    th = np.ascontiguousarray(th, dtype=np.float64)
    w = th.shape[1]
    vmax = np.ascontiguousarray(vmax[:w], dtype=np.float64)
    amax = np.ascontiguousarray(amax[:w], dtype=np.float64)
    speed, accel = ffi.new("dk_rate_worst *"), ffi.new("dk_rate_worst *")
    status = lib.dk_rates_worst(len(t), ffi.from_buffer("double[]", t),
                                ffi.from_buffer("double[]", th), w,
                                ffi.from_buffer("double[]", vmax),
                                ffi.from_buffer("double[]", amax), SPEED_MARGIN, ACCEL_MARGIN,
                                skip_first, skip_last, speed, accel)
    if status != 0:
        raise ValueError(f"the rates of {th.shape} samples against limits {vmax}, {amax}: "
                         "bad arguments (columns, or a limit not > 0)")
    return speed, accel


def check_program(program, config, *, start="home", period: Optional[float] = None,
                  timing: bool = True, planner_limits=None,
                  max_lines: Optional[int] = None) -> List[Violation]:
    """All violations of a program (see the module doc), as ``deltakins check`` and
    ``deltakins run`` find them: the program starts at the machine's home pose unless
    ``start`` gives another point (x, y, z, a), or None (the first move starts where
    it ends).  ``period``: the servo period (s) to plan at, over the config's.
    Raises GCodeError and ConfigError for bad input."""
    from .pipeline import Machine, verify

    machine = Machine.from_config(config.ini if isinstance(config, CheckConfig) else config,
                                  max_lines=max_lines)
    if isinstance(config, CheckConfig):
        machine.check = config
    if period is not None:
        machine.period = period
    return verify(machine, program, start=start, timing=timing,
                  planner_limits=planner_limits).violations
