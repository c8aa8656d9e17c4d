"""The workspace scan: the C kernels of csrc/workspace/dk_workspace.c over points, grids and rays.

A point of the **workspace** is one the inverse kinematics solves with every actuated
joint inside ``[JOINT_n]MIN_LIMIT..MAX_LIMIT``; it is **usable** when, besides, the
passive joints are inside ``[KINS]SWING_LIMIT``, ``ELBOW_MIN``, ``ELBOW_MAX`` and the
conditioning 1/cond(J) is at least ``[KINS]MIN_CONDITIONING``: the same tests, with the
same definitions, as ``deltakins check`` makes along a program's path.

At every point the kernel also gives the conditioning 1/cond(J) (J maps joint rates in
rad/s to tool velocity in mm/s; every entry is in mm/rad, so cond(J) is dimensionless
and needs no characteristic length), the normalised det J_x and det J_theta, and the
tool speed and force available in *every* direction: the radius of the sphere
inscribed in the velocity polytope {J thetadot : |thetadot_i| <= MAX_VELOCITY_i}, mm/s,
and in the force polytope {F : |(J^T F)_i| <= MAX_TORQUE_i}, N.
"""
from __future__ import annotations

import math
import time
from dataclasses import field, replace
from typing import Callable, Dict, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from .. import limits as resource
from .._kins import ffi, lib
from .._parallel import run_split
from ..config import ConfigError, Ini, passive_limits
from ..kinematics import Delta
from ..records import record

__all__ = ["WorkspaceLimits", "Evaluation", "WorkspaceScan", "GridError", "evaluate", "scan", "plane",
           "REACHABLE", "JOINTS", "PASSIVE", "CONDITIONED", "USABLE", "WORKSPACE"]

REACHABLE = lib.DK_WS_REACHABLE        # the inverse kinematics solves the point
JOINTS = lib.DK_WS_JOINTS              # every actuated joint within its limits
PASSIVE = lib.DK_WS_PASSIVE            # every passive joint within its limits
CONDITIONED = lib.DK_WS_CONDITIONED    # 1/cond(J) >= MIN_CONDITIONING
WORKSPACE = lib.DK_WS_WORKSPACE        # REACHABLE | JOINTS
USABLE = lib.DK_WS_USABLE              # all four

#: names of the per-point values, in the order of :class:`Evaluation` after flags
VALUES = ("conditioning", "det_x", "det_theta", "speed", "force")

_ELBOW = {"out": lib.DK_ELBOW_OUT, "in": lib.DK_ELBOW_IN}
RAD_S = math.degrees(1.0)  # deg/s in one rad/s


@record(frozen=True)
class WorkspaceLimits:
    """What bounds the workspace: deg, deg/s, N m; an infinite bound is no bound.

    ``max_velocity`` None: speeds per unit joint rate (1 rad/s on every joint);
    ``max_torque`` None: forces per unit joint torque (1 N m on every joint)."""

    joint_min: Tuple[float, float, float] = (-math.inf,) * 3
    joint_max: Tuple[float, float, float] = (math.inf,) * 3
    swing_limit: float = math.inf
    elbow_min: float = -math.inf
    elbow_max: float = math.inf
    min_conditioning: float = 0.0
    max_velocity: Optional[Tuple[float, float, float]] = None
    max_torque: Optional[Tuple[float, float, float]] = None
    elbow: str = "out"

    @classmethod
    def from_ini(cls, ini: "str | Ini") -> "WorkspaceLimits":
        """``[JOINT_0..2]`` MIN_LIMIT, MAX_LIMIT, MAX_VELOCITY and (optional, N m)
        MAX_TORQUE; ``[KINS]`` SWING_LIMIT, ELBOW_MIN, ELBOW_MAX, MIN_CONDITIONING.  A
        missing limit is no limit; MAX_VELOCITY or MAX_TORQUE missing on any joint
        gives speeds per rad/s or forces per N m.  Raises ConfigError (FILE:LINE)."""
        ini = ini if isinstance(ini, Ini) else Ini.read(ini)
        jmin = tuple(ini.number(f"JOINT_{j}", "MIN_LIMIT", -math.inf) for j in range(3))
        jmax = tuple(ini.number(f"JOINT_{j}", "MAX_LIMIT", math.inf) for j in range(3))
        for j in range(3):
            if jmin[j] > jmax[j]:
                raise ConfigError(ini.path, ini.line_of(f"JOINT_{j}", "MIN_LIMIT"),
                                  f"[JOINT_{j}]MIN_LIMIT = {jmin[j]:g} is above MAX_LIMIT = {jmax[j]:g}")

        def per_joint(key: str):
            got = [ini.getfloat(f"JOINT_{j}", key) for j in range(3)]
            for j, v in enumerate(got):
                if v is not None and v <= 0:
                    raise ConfigError(ini.path, ini.line_of(f"JOINT_{j}", key),
                                      f"[JOINT_{j}]{key} = {v:g} must be positive")
            return None if any(v is None for v in got) else tuple(got)

        swing, elbow_min, elbow_max, conditioning = passive_limits(ini)
        return cls(jmin, jmax, swing_limit=swing, elbow_min=elbow_min, elbow_max=elbow_max,
                   min_conditioning=conditioning, max_velocity=per_joint("MAX_VELOCITY"),
                   max_torque=per_joint("MAX_TORQUE"))

    def with_joints_negated(self) -> "WorkspaceLimits":
        """The same limits for angles of the other sign (LinuxCNC's rotarydeltakins
        joint against the seed's): each joint's range mirrored."""
        return replace(self, joint_min=tuple(-v for v in self.joint_max),
                                   joint_max=tuple(-v for v in self.joint_min))

    @property
    def speed_unit(self) -> str:
        return "mm/s" if self.max_velocity is not None else "mm/s per rad/s of joint rate"

    @property
    def force_unit(self) -> str:
        return "N" if self.max_torque is not None else "N per N m of joint torque"

    def _c(self):
        c = ffi.new("dk_ws_limits *")
        c.joint_min = [float(v) for v in self.joint_min]
        c.joint_max = [float(v) for v in self.joint_max]
        c.swing_max = float(self.swing_limit)
        c.elbow_min = float(self.elbow_min)
        c.elbow_max = float(self.elbow_max)
        c.min_conditioning = float(self.min_conditioning)
        c.max_velocity = [float(v) for v in (self.max_velocity or (RAD_S,) * 3)]
        c.max_torque = [float(v) for v in (self.max_torque or (1.0,) * 3)]
        try:
            c.branch = _ELBOW[self.elbow]
        except KeyError:
            raise ValueError(f"elbow must be 'out' or 'in', not {self.elbow!r}") from None
        return c

    def as_dict(self) -> dict:
        def seq(v):
            return None if v is None else [_finite_or_none(x) for x in v]
        return {"joint_min_deg": seq(self.joint_min), "joint_max_deg": seq(self.joint_max),
                "swing_limit_deg": _finite_or_none(self.swing_limit),
                "elbow_min_deg": _finite_or_none(self.elbow_min),
                "elbow_max_deg": _finite_or_none(self.elbow_max),
                "min_conditioning": self.min_conditioning,
                "max_velocity_deg_s": seq(self.max_velocity),
                "max_torque_Nm": seq(self.max_torque), "elbow": self.elbow}


def _finite_or_none(v: float) -> Optional[float]:
    return float(v) if math.isfinite(v) else None


# (on NamedTuple's call form: its class form compiles each string annotation at start-up)
class Evaluation(NamedTuple("Evaluation", [(name, np.ndarray) for name in (
        "flags", "conditioning", "det_x", "det_theta", "speed", "force")])):
    """Per point (the input's leading shape): flags (uint8: REACHABLE | JOINTS |
    PASSIVE | CONDITIONED), conditioning 1/cond(J) in [0, 1], det_x and det_theta
    (normalised, [-1, 1]), speed (mm/s), force (N); NaN where unreachable."""

    __slots__ = ()

    @property
    def usable(self) -> np.ndarray:
        return self.flags == USABLE

    @property
    def workspace(self) -> np.ndarray:
        return (self.flags & WORKSPACE) == WORKSPACE


def _check(ret: int, what: str) -> int:
    if ret < 0:
        raise ValueError(f"{what}: bad arguments (limits NaN or inconsistent?)")
    return ret


def _split(n: int, call: Callable[[int, int], int], min_per_thread: int) -> int:
    """call(lo, hi) over [0, n) on up to get_num_threads() threads (cffi releases the
    GIL), at least min_per_thread items each; the sum of the results."""
    return run_split(n, call, min_per_thread)


def evaluate(robot: Delta, limits: Optional[WorkspaceLimits], points) -> Evaluation:
    """Flags and values at tool points ``(..., 3)`` mm (see :class:`Evaluation`)."""
    limits = limits or WorkspaceLimits()
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64))
    if pts.ndim == 0 or pts.shape[-1] != 3:
        raise ValueError(f"points must have 3 coordinates in the last axis, got {pts.shape}")
    lead = pts.shape[:-1]
    rows = pts.reshape(-1, 3)
    n = rows.shape[0]
    flags = np.empty(n, np.uint8)
    vals = [np.empty(n) for _ in VALUES]
    lim = limits._c()

    def call(lo: int, hi: int) -> int:
        out = ffi.new("dk_ws_values *")
        keep = [ffi.from_buffer("uint8_t[]", flags[lo:hi])]
        out.flags = keep[0]
        for name, arr in zip(VALUES, vals):
            buf = ffi.from_buffer("double[]", arr[lo:hi])
            keep.append(buf)
            setattr(out, name, buf)
        return _check(lib.dk_ws_points(robot._model, lim, hi - lo,
                                       ffi.from_buffer("double[]", rows[lo:hi]), out), "dk_ws_points")

    if n:
        _split(n, call, 16384)
    return Evaluation(flags.reshape(lead), *(v.reshape(lead) for v in vals))


def ray_exit(robot: Delta, limits: Optional[WorkspaceLimits], origin, direction, r_lo, r_hi, *,
             step: float, tol: float, require: int = USABLE) -> np.ndarray:
    """Where rays ``origin + rho * direction`` (n x 3) leave the set of points whose
    flags include ``require``: marching from ``r_lo`` in steps of ``step`` to ``r_hi``,
    then bisecting to ``tol``.  The last rho found inside; +inf if none of the samples
    up to r_hi is out, NaN if the start already is."""
    limits = limits or WorkspaceLimits()
    o = np.ascontiguousarray(np.asarray(origin, np.float64).reshape(-1, 3))
    d = np.ascontiguousarray(np.asarray(direction, np.float64).reshape(-1, 3))
    n = o.shape[0]
    lo = np.ascontiguousarray(np.broadcast_to(np.asarray(r_lo, np.float64), (n,)))
    hi = np.ascontiguousarray(np.broadcast_to(np.asarray(r_hi, np.float64), (n,)))
    if d.shape != o.shape:
        raise ValueError("origin and direction must have the same shape")
    out = np.empty(n)
    lim = limits._c()

    def call(a: int, b: int) -> int:
        return _check(lib.dk_ws_ray_exit(
            robot._model, lim, b - a, ffi.from_buffer("double[]", o[a:b]),
            ffi.from_buffer("double[]", d[a:b]), ffi.from_buffer("double[]", lo[a:b]),
            ffi.from_buffer("double[]", hi[a:b]), float(step), float(tol), int(require),
            ffi.from_buffer("double[]", out[a:b])), "dk_ws_ray_exit")

    if n:
        _split(n, call, 512)
    return out


def _grid(robot: Delta, limits: WorkspaceLimits, x: np.ndarray, y: np.ndarray, z: np.ndarray,
          maps: Sequence[str] = (), flags: bool = True, all_values: bool = False):
    """dk_ws_grid over the whole grid, split by z slices over the threads: (flags
    (nz, ny, nx) uint8 or None, {name: float32 map}, stats (nz, NSTATS)).  Without
    all_values, the values and the PASSIVE and CONDITIONED flags are only worked out
    at the workspace nodes."""
    x, y, z = (np.ascontiguousarray(v, dtype=np.float64) for v in (x, y, z))
    nx, ny, nz = len(x), len(y), len(z)
    fl = np.empty((nz, ny, nx), np.uint8) if flags else None
    out = {name: np.empty((nz, ny, nx), np.float32) for name in maps}
    stats = np.empty((nz, lib.DK_WS_NSTATS))
    lim = limits._c()
    c_maps = ffi.new("dk_ws_maps *")
    keep = []
    if fl is not None:
        keep.append(ffi.from_buffer("uint8_t[]", fl))
        c_maps.flags = keep[-1]
    for name, arr in out.items():
        keep.append(ffi.from_buffer("float[]", arr))
        setattr(c_maps, name, keep[-1])
    px, py, pz = (ffi.from_buffer("double[]", v) for v in (x, y, z))
    ps = ffi.from_buffer("double[]", stats)

    def call(k0: int, k1: int) -> int:
        return _check(lib.dk_ws_grid(robot._model, lim, nx, px, ny, py, nz, pz, k0, k1,
                                     int(all_values), c_maps, ps), "dk_ws_grid")

    per_slice = nx * ny
    _split(nz, call, max(1, 32768 // max(per_slice, 1)))
    return fl, out, stats


def plane(robot: Delta, limits: Optional[WorkspaceLimits], u: np.ndarray, v: np.ndarray, *,
          axis: str = "y", at: float = 0.0) -> Evaluation:
    """The values on an axis-aligned plane: ``axis="y"`` is the xz plane y = at, with
    u the x and v the z coordinates; ``"x"``: the yz plane; ``"z"``: the xy plane.
    Arrays of shape (len(v), len(u))."""
    limits = limits or WorkspaceLimits()
    u = np.asarray(u, np.float64)
    v = np.asarray(v, np.float64)
    c = np.array([float(at)])
    if axis == "y":
        fl, m, _ = _grid(robot, limits, u, c, v, VALUES, all_values=True)
        shape = lambda a: a[:, 0, :]  # noqa: E731
    elif axis == "x":
        fl, m, _ = _grid(robot, limits, c, u, v, VALUES, all_values=True)
        shape = lambda a: a[:, :, 0]  # noqa: E731
    elif axis == "z":
        fl, m, _ = _grid(robot, limits, u, v, c, VALUES, all_values=True)
        shape = lambda a: a[0]  # noqa: E731
    else:
        raise ValueError("axis must be 'x', 'y' or 'z'")
    return Evaluation(shape(fl), *(shape(m[name]) for name in VALUES))


S = lib  # the stats column constants: S.DK_WS_STAT_...


@record
class WorkspaceScan:
    """A voxel grid over the workspace: nodes at multiples of ``resolution`` (mm), the
    voxel of a node the cube of side ``resolution`` centred on it.

    ``flags`` (nz, ny, nx) uint8 per node; ``stats`` (nz, DK_WS_NSTATS) per z slice
    (see csrc/workspace/dk_workspace.h); ``maps`` the float32 value maps when asked for."""

    robot: Delta
    limits: WorkspaceLimits
    resolution: float
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    flags: np.ndarray
    stats: np.ndarray
    maps: Dict[str, np.ndarray] = field(default_factory=dict)
    seconds: float = 0.0
    points_scanned: int = 0

    # -- volumes and indices ---------------------------------------------------------

    @property
    def voxel_mm3(self) -> float:
        return self.resolution ** 3

    @property
    def points(self) -> int:
        return int(self.flags.size)

    def _sum(self, col: int) -> float:
        return float(self.stats[:, col].sum())

    @property
    def volume_mm3(self) -> float:
        """The reachable workspace under the active joint limits."""
        return self._sum(S.DK_WS_STAT_WORKSPACE) * self.voxel_mm3

    @property
    def usable_volume_mm3(self) -> float:
        return self._sum(S.DK_WS_STAT_USABLE) * self.voxel_mm3

    @property
    def ik_volume_mm3(self) -> float:
        """Where the inverse kinematics alone has a solution (no joint limits)."""
        return self._sum(S.DK_WS_STAT_REACHABLE) * self.voxel_mm3

    @property
    def gci(self) -> float:
        """Global conditioning index: the mean of 1/cond(J) over the workspace."""
        n = self._sum(S.DK_WS_STAT_WORKSPACE)
        return self._sum(S.DK_WS_STAT_SUM_COND_WS) / n if n else math.nan

    @property
    def gci_usable(self) -> float:
        n = self._sum(S.DK_WS_STAT_USABLE)
        return self._sum(S.DK_WS_STAT_SUM_COND_US) / n if n else math.nan

    def stat_min(self, col: int) -> float:
        return float(self.stats[:, col].min()) if len(self.stats) else math.nan

    def stat_max(self, col: int) -> float:
        return float(self.stats[:, col].max()) if len(self.stats) else math.nan

    @property
    def workspace(self) -> np.ndarray:
        return (self.flags & WORKSPACE) == WORKSPACE

    @property
    def usable(self) -> np.ndarray:
        return self.flags == USABLE

    def disc_radius_grid(self) -> np.ndarray:
        """Per z slice, the distance from the z axis of the nearest node that is not
        usable (mm): every node of the slice closer to the axis is usable."""
        return np.sqrt(self.stats[:, S.DK_WS_STAT_MIN_R2_NOT_US])

    def z_extent(self, usable: bool = False) -> Tuple[float, float]:
        col = S.DK_WS_STAT_USABLE if usable else S.DK_WS_STAT_WORKSPACE
        k = np.nonzero(self.stats[:, col] > 0)[0]
        if len(k) == 0:
            return (math.nan, math.nan)
        return float(self.z[k[0]]), float(self.z[k[-1]])

    def extent(self, usable: bool = False) -> Tuple[Tuple[float, float], ...]:
        """(x, y, z) ranges of the workspace (or usable) nodes, mm."""
        mask = self.usable if usable else self.workspace
        out = []
        for axis, coords in ((2, self.x), (1, self.y), (0, self.z)):
            other = tuple(a for a in range(3) if a != axis)
            hit = np.nonzero(mask.any(axis=other))[0]
            out.append((float(coords[hit[0]]), float(coords[hit[-1]])) if len(hit) else (math.nan,) * 2)
        return tuple(out)

    @property
    def bounds(self) -> Tuple[Tuple[float, float], ...]:
        return ((float(self.x[0]), float(self.x[-1])), (float(self.y[0]), float(self.y[-1])),
                (float(self.z[0]), float(self.z[-1])))


class GridError(ValueError):
    """A scan that cannot be made: its grid would be too large (more nodes than
    limits.MAX_WORKSPACE_POINTS), or too coarse to resolve the robot."""


#: the coarsest resolution a scan takes, as a fraction of the robot's arms l1 + l2:
#: coarser, the workspace is a handful of nodes and its volume and cylinder meaningless
COARSEST = 0.1


def _count_nodes(lo: float, hi: float, step: float) -> int:
    return int(math.ceil(hi / step) - math.floor(lo / step)) + 1


def _check_grid(box: np.ndarray, step: float, what: str) -> None:
    """Refuse, before anything is allocated, a grid of more than MAX_WORKSPACE_POINTS
    nodes over box (3, 2) at step mm."""
    counts = [_count_nodes(box[a, 0], box[a, 1], step) for a in range(3)]
    n = counts[0] * counts[1] * counts[2]
    if n > resource.MAX_WORKSPACE_POINTS:
        size = " x ".join(f"{box[a, 1] - box[a, 0]:.0f}" for a in range(3))
        raise GridError(f"{what} at {step:g} mm over a {size} mm box would have {n:,} points "
                        f"({' x '.join(map(str, counts))}), more than the "
                        f"{resource.MAX_WORKSPACE_POINTS:,} a scan may have: use a coarser "
                        "resolution")


def _nodes(lo: float, hi: float, step: float) -> np.ndarray:
    """Multiples of step covering [lo, hi]."""
    a, b = math.floor(lo / step), math.ceil(hi / step)
    return np.arange(a, b + 1, dtype=np.float64) * step


def _ball_box(robot: Delta) -> np.ndarray:
    """A box that holds every point the inverse kinematics can solve: each chain's
    platform joint is within l1 + l2 of its base joint (tool point = platform - lE)."""
    lo, hi = np.full(3, -np.inf), np.full(3, np.inf)
    m = robot._model
    for i in range(3):
        c = m.chain[i]
        centre = np.array(list(c.base)) - np.array(list(c.joint)) - np.array([0.0, 0.0, m.lE])
        reach = c.l1 + c.l2
        lo = np.maximum(lo, centre - reach)
        hi = np.minimum(hi, centre + reach)
    return np.stack([lo, hi], axis=1)


def auto_bounds(robot: Delta, limits: WorkspaceLimits, step: float) -> np.ndarray:
    """(3, 2) box around the workspace: a coarse scan (``step`` mm) of the box every
    solvable point lies in, the workspace nodes' extent, 1.5 coarse steps wider."""
    box = _ball_box(robot)
    if not np.all(box[:, 0] < box[:, 1]):
        raise ValueError("the robot cannot reach any point (its chains' reach do not meet)")
    _check_grid(box, step, "the coarse scan that finds the workspace's box")
    x, y, z = (_nodes(box[a, 0], box[a, 1], step) for a in range(3))
    fl, _, _ = _grid(robot, limits, x, y, z)
    ws = (fl & WORKSPACE) == WORKSPACE
    if not ws.any():
        return np.empty((3, 0))
    out = np.empty((3, 2))
    for axis, coords in ((0, x), (1, y), (2, z)):
        other = tuple(a for a in range(3) if a != 2 - axis)
        hit = np.nonzero(ws.any(axis=other))[0]
        out[axis] = coords[hit[0]] - 1.5 * step, coords[hit[-1]] + 1.5 * step
    return out


def scan(robot: Delta, limits: Optional[WorkspaceLimits] = None, resolution_mm: float = 5.0,
         bounds=None, *, maps: Sequence[str] | bool = False) -> WorkspaceScan:
    """Scan the workspace on a voxel grid of side ``resolution_mm``.

    ``bounds`` ((x0, x1), (y0, y1), (z0, z1)) mm, or None for a box found by a coarse
    scan (and widened until no workspace node is on its faces).  ``maps``: True or
    names from VALUES to keep those per-node values as float32 arrays (4 bytes a node
    each); the flags and the per-slice statistics (volumes, GCI, minimum speed...)
    are always there."""
    t0 = time.perf_counter()
    limits = limits or WorkspaceLimits()
    try:
        res = float(resolution_mm)
    except (TypeError, ValueError):
        res = math.nan
    if not (res > 0 and math.isfinite(res)):
        raise GridError(f"resolution must be a positive number of mm, not {resolution_mm!r}")
    coarsest = COARSEST * (robot.l1 + robot.l2)
    if res > coarsest:
        raise GridError(f"a resolution of {res:g} mm is coarser than a tenth of the robot's arms "
                        f"(l1 + l2 = {robot.l1 + robot.l2:g} mm): at most {coarsest:g} mm")
    names = list(VALUES) if maps is True else list(maps or ())
    for name in names:
        if name not in VALUES:
            raise ValueError(f"unknown map {name!r} (known: {', '.join(VALUES)})")
    fixed = bounds is not None
    if fixed:
        box = np.asarray(bounds, dtype=np.float64).reshape(3, 2)
        if not np.all(np.isfinite(box)) or not np.all(box[:, 0] <= box[:, 1]):
            raise ValueError(f"bounds must be finite (lo, hi) pairs, got {bounds!r}")
    else:
        coarse = max(4.0 * res, 20.0)
        box = auto_bounds(robot, limits, coarse)
        if box.shape[1] == 0:
            box = np.zeros((3, 2))
    scanned = 0
    for _ in range(6):
        _check_grid(box, res, "the scan")
        x, y, z = (_nodes(box[a, 0], box[a, 1], res) for a in range(3))
        n = len(x) * len(y) * len(z)
        fl, m, stats = _grid(robot, limits, x, y, z, names, all_values=bool(names))
        scanned += n
        if fixed:
            break
        def on(face) -> bool:
            return bool(((face & WORKSPACE) == WORKSPACE).any())
        grow = np.array([[on(fl[:, :, 0]), on(fl[:, :, -1])], [on(fl[:, 0, :]), on(fl[:, -1, :])],
                         [on(fl[0]), on(fl[-1])]])
        if not grow.any():
            break
        box = box + np.where(grow, 2.0 * coarse, 0.0) * np.array([-1.0, 1.0])
    return WorkspaceScan(robot, limits, res, x, y, z, fl, stats, m,
                         time.perf_counter() - t0, scanned)
