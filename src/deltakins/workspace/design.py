"""Design optimisation (``deltakins design``): the geometry R, r, l1, l2 that meets a
required regular workspace best.

    >>> from deltakins.workspace import Limits
    >>> from deltakins.workspace.design import Requirement, design
    >>> limits = Limits.from_ini("configs/sim.ini")
    >>> res = design(limits, Requirement(1130.0, 250.0), "arms")
    >>> res.feasible, res.geometry, res.best.value        # verified; R, r, l1, l2 (mm); l1 + l2

The problem
-----------
Required: an upright cylinder on the z axis, diameter d and height h (its place along z
free, or its top fixed at ``z_top``), inside the **usable** workspace of
:mod:`.scan` (every actuated joint within [MIN_LIMIT, MAX_LIMIT], the passive joints
within SWING_LIMIT, ELBOW_MIN..ELBOW_MAX, 1/cond(J) >= MIN_CONDITIONING: the tests
``deltakins check`` makes), and optionally a GCI over the cylinder of at least
``min_gci``, a guaranteed speed over it of at least ``min_speed``, arms no longer
than ``max_arms`` (l1 + l2).  Among the geometries within the bounds that meet all of
it, the best by one criterion (:data:`CRITERIA`):

* ``arms``: the smallest l1 + l2 (mm), the robot's size and, near enough, its moving
  mass (the forearms are the long, heavy links);
* ``gci``: the largest GCI over the required cylinder, the mean of 1/cond(J) over its
  volume (J in mm/rad throughout: no characteristic length), at the cylinder's best
  place along z;
* ``speed``: the largest guaranteed tool speed over the required cylinder, mm/s: the
  least, over its points, of the speed available in *every* direction with every
  joint at its MAX_VELOCITY (the radius of the sphere inscribed in the velocity
  polytope, :mod:`.scan`), at the cylinder's best place along z.

At the same joint rates the tool speed grows with the arms (it is l1 times the joint
rate times a transmission factor), and the torque and the inertia that would stop it
are not modelled: ``speed`` therefore drives the lengths to their upper bounds unless
the bounds or ``max_arms`` cap them.  ``gci`` favours a cylinder small beside the
workspace (the well-conditioned core), so it too grows the robot to its bounds unless
capped; ``arms`` (with ``min_gci`` / ``min_speed`` if wanted) is the design criterion
proper.

What is searched
----------------
R and r enter the kinematics only as R - r: the seed's chain equation,
k_i w_i = p + p_i - b_i = p - (R - r) u_i, the Jacobians and the passive angles all
depend on the tool point and R - r alone.  The search is therefore over (R - r, l1,
l2); r is the config's (clipped into its bounds: the platform's size is set by the
tool and the gripper, not by the workspace) unless that puts R outside its bounds,
and R = r + (R - r).  The tool length lE is the config's, kept.  Without bounds
given, R ranges from half to twice the config's (its lower bound stands for the room
the motors need: the smallest arms come with the smallest base the bounds allow), l1
and l2 from a quarter to twice the config's, r is the config's.

The assessment of a geometry (:func:`assess`)
---------------------------------------------
r(z), the radius of the largest usable centred disc at height z, is the least over
directions of where a ray from the axis leaves the usable set (the C kernel
``dk_ws_ray_exit``: marching, then bisection), as in :mod:`.cylinder`.  The limits'
three-fold and mirror symmetry (equal joint ranges on the three joints) reduces the
directions to the sector 0..60 deg.  r(z) is sampled at heights z_k = k h/n, so that
n + 1 consecutive samples span the cylinder's height exactly; a cylinder whose bottom
is z_k fits where the least r over those samples is >= d/2.  GCI and speed over it
come from discs of points at the same heights (:func:`.scan.evaluate`).  Two
fidelities (lengths relative to L = l1 + l2; in a search, the heights' spacing is
relative to the middle of the bounds' L, the same for every geometry): ``coarse`` (z
every ~L/90, directions every 5 deg, rays marched in L/90 steps and bisected to
0.5 mm; ~3 ms) and ``fine`` (~L/600, 2 deg, L/180, 0.01 mm; ~40 ms).  Every
constraint is expressed as a slack in percent (of the radius, of 0.01 GCI, of the
speed asked for, of max_arms); the assessment's ``constraint`` is the largest, over
the places of the cylinder, of the least slack: >= 0 is feasible, and it varies
continuously with the geometry, as a local optimiser needs.  Where the top or the
bottom of the usable workspace is a nearly flat face (ELBOW_MIN, a joint limit) it
varies steeply: the cylinder's places are the samples' heights, so a face crossing
a sample moves it by millimetres.

The search (:func:`design`)
---------------------------
1. Global: a scrambled Sobol sample (``samples``, 1024 by default) of the bounds' box
   in (R - r, l1, l2), plus the config's own geometry, assessed coarse.
2. Local: COBYLA (scipy.optimize, derivative-free) in the box scaled to [0, 1], on
   fine assessments, from the best ``starts`` (3) coarse samples (the feasible ones
   by the criterion, at least 0.15 apart; filled up with the nearest to feasible),
   each run at most ``max_local`` (80) assessments, then once more from the best in
   smaller steps.  Its inequality constraints: the slack at the cylinder's place,
   each further constraint's best slack over the places and max_arms' slack apart
   (the optimum is usually a vertex where several meet: their minimum, one kinked
   function, would hide it from COBYLA's linear models).  The fine phase asks for
   margins (0.5 mm on the radius, 0.002 on the GCI, 0.2 % on the speed) so that what
   it finds survives the verification; the lengths are then rounded to 0.1 mm (to
   the nearest, else up).
3. Verified independently: points on the required cylinder's side (720 directions
   every 1 mm of height), its top and bottom discs (a 2.5 mm grid, coarser beyond
   Ø1260 mm: at most 200k points a disc) and 50000 inside it, at the place found,
   checked with the kinematics' own functions (Delta.inverse_status, passive_angles, condition_number:
   :func:`.cylinder.usable_by_kinematics`), its GCI and speed computed on a regular
   grid; and the design's full workspace scanned (``resolution_mm``, 5 mm) with
   :func:`.cylinder.largest_cylinder` at the required height (refined), which must be
   at least d wide.  Should the verification fail (the rays can step over a pocket
   thinner than their step, e.g. a dimple of the ELBOW_MIN face near the axis), the
   geometry is scaled up by 0.1 %, 0.3 %, 1 % (a scaled robot's usable workspace is
   the scaled set: a cylinder that fits keeps fitting) and verified again.
4. The config's own geometry, if it is in the bounds and meets the requirement, is
   assessed and verified the same way; should it be better by the criterion, it is
   the result (the search never reports a design worse than the one it was given).
"""
from __future__ import annotations

import datetime as _dt
import math
import os
import re
import time
from dataclasses import field, replace
from typing import Callable, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from ..kinematics import DEFAULT_GEOMETRY, Delta
from .cylinder import Cylinder, largest_cylinder, usable_by_kinematics, why_not_usable
from .. import limits as resource
from .scan import COARSEST, Limits, WorkspaceScan, evaluate, ray_exit, scan
from ..records import record

__all__ = ["Requirement", "Bounds", "Assessment", "Verification", "DesignResult", "CRITERIA",
           "assess", "verify", "design", "design_report", "write_ini", "plot_design",
           "parse_bounds", "design_summary", "design_command", "DEFAULT_BOUNDS"]

GEOMETRY = ("R", "r", "l1", "l2")

CRITERIA: Dict[str, str] = {
    "arms": "the smallest l1 + l2 (mm): the arms' length, the robot's size and moving mass",
    "gci": "the largest GCI over the required cylinder: the mean of 1/cond(J) over its volume, "
           "at its best place along z",
    "speed": "the largest guaranteed tool speed over the required cylinder: the least, over its "
             "points, of the speed available in every direction with every joint at MAX_VELOCITY, "
             "at its best place along z",
}

#: the bounds when none are given, as factors of the config's lengths (r: the config's,
#: fixed).  R's lower bound stands for the room the motors and gearboxes need: the
#: smallest arms come with the smallest base R - r the bounds allow
DEFAULT_BOUNDS = {"R": (0.5, 2.0), "l1": (0.25, 2.0), "l2": (0.25, 2.0)}

#: per fidelity: z step and ray step as fractions of L = l1 + l2, direction step (deg),
#: bisection tolerance (mm), points across a disc's radius, points on its rim
FIDELITY = {
    "coarse": dict(dz=1 / 90, dphi=5.0, step=1 / 90, tol=0.5, across=5, rim=24),
    "fine": dict(dz=1 / 600, dphi=2.0, step=1 / 180, tol=0.01, across=9, rim=48),
}

#: what the fine phase asks beyond the requirement, so that the design survives the
#: verification: mm on the radius, GCI, relative speed
MARGIN_MM, MARGIN_GCI, MARGIN_SPEED = 0.5, 0.002, 0.002
ROUND_MM = 0.1


# -- the requirement and the bounds -------------------------------------------------------

@record(frozen=True)
class Requirement:
    """The regular workspace asked for (mm) and the optional further constraints."""

    diameter_mm: float
    height_mm: float
    z_top_mm: Optional[float] = None     # None: the cylinder's place along z is free
    min_gci: Optional[float] = None      # over the cylinder
    min_speed: Optional[float] = None    # mm/s (or per rad/s without MAX_VELOCITY)
    max_arms_mm: Optional[float] = None  # l1 + l2

    def __post_init__(self):
        for name in ("diameter_mm", "height_mm"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"the cylinder's {name[:-3]} must be a positive number of mm, not {v!r}")
        if self.z_top_mm is not None and not math.isfinite(self.z_top_mm):
            raise ValueError("z_top must be finite")
        if self.min_gci is not None and not 0.0 <= self.min_gci <= 1.0:
            raise ValueError(f"min_gci must be in [0, 1] (a mean of 1/cond), not {self.min_gci!r}")
        for name in ("min_speed", "max_arms_mm"):
            v = getattr(self, name)
            if v is not None and not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, not {v!r}")

    @property
    def radius_mm(self) -> float:
        return 0.5 * self.diameter_mm

    def describe(self) -> str:
        where = "z free" if self.z_top_mm is None else f"top at z = {self.z_top_mm:g} mm"
        out = f"a Ø{self.diameter_mm:g} x {self.height_mm:g} mm cylinder ({where})"
        extra = []
        if self.min_gci is not None:
            extra.append(f"GCI >= {self.min_gci:g}")
        if self.min_speed is not None:
            extra.append(f"speed >= {self.min_speed:g}")
        if self.max_arms_mm is not None:
            extra.append(f"l1 + l2 <= {self.max_arms_mm:g} mm")
        return out + (", " + ", ".join(extra) if extra else "")


@record(frozen=True)
class Bounds:
    """Closed ranges (mm) of R, r, l1, l2; lo == hi fixes a length."""

    R: Tuple[float, float]
    r: Tuple[float, float]
    l1: Tuple[float, float]
    l2: Tuple[float, float]

    def __post_init__(self):
        for name in GEOMETRY:
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                raise ValueError(f"bounds {name}={lo:g}:{hi:g}: need finite lo <= hi")
            if lo < 0 or (name in ("l1", "l2") and lo <= 0):
                raise ValueError(f"bounds {name}={lo:g}:{hi:g}: lengths must be positive")
        if self.R[1] <= 0 or self.r[1] <= 0:
            raise ValueError("bounds: R and r need a positive upper bound")

    def as_dict(self) -> dict:
        return {k: list(getattr(self, k)) for k in GEOMETRY}

    @property
    def span(self) -> np.ndarray:
        """(3, 2): the ranges of the searched variables R - r, l1, l2."""
        return np.array([[self.R[0] - self.r[1], self.R[1] - self.r[0]], list(self.l1), list(self.l2)],
                        float)

    def contains(self, geo: Mapping[str, float], tol: float = 1e-9) -> bool:
        return all(getattr(self, k)[0] - tol <= geo[k] <= getattr(self, k)[1] + tol for k in GEOMETRY)

    def geometry(self, D: float, l1: float, l2: float, r0: float) -> Dict[str, float]:
        """R, r, l1, l2 for R - r = D: r the nearest to r0 that keeps R within bounds."""
        lo = max(self.r[0], self.R[0] - D)
        hi = min(self.r[1], self.R[1] - D)
        r = min(max(r0, lo), hi) if lo <= hi else min(max(r0, self.r[0]), self.r[1])
        r = max(r, 1e-6)
        return {"R": max(r + D, 1e-6), "r": r, "l1": float(l1), "l2": float(l2)}


def parse_bounds(text: Optional[str], r0: float, current: Optional[Mapping[str, float]] = None) -> Bounds:
    """``R=100:400,r=20:100,l1=200:900,l2=500:1800`` (mm; any subset; ``r=43.9`` fixes
    one).  The rest: :data:`DEFAULT_BOUNDS` times ``current`` (the config's geometry;
    default: the embedded default geometry), r fixed at r0.  ValueError on bad text."""
    spec: Dict[str, Tuple[float, float]] = {}
    for part in (text or "").split(","):
        part = part.strip()
        if not part:
            continue
        key, eq, value = part.partition("=")
        key = key.strip()
        if not eq or key not in GEOMETRY:
            raise ValueError(f"bounds: {part!r}: expected NAME=LO:HI with NAME one of R, r, l1, l2")
        if key in spec:
            raise ValueError(f"bounds: {key} given twice")
        lo_s, colon, hi_s = value.partition(":")
        try:
            lo = float(lo_s)
            hi = float(hi_s) if colon else lo
        except ValueError:
            raise ValueError(f"bounds: {part!r}: LO and HI must be numbers (mm)") from None
        spec[key] = (lo, hi)
    base = current if current is not None else DEFAULT_GEOMETRY
    out = {}
    for key in GEOMETRY:
        if key in spec:
            out[key] = spec[key]
        elif key == "r":
            out[key] = (r0, r0)
        else:
            lo, hi = DEFAULT_BOUNDS[key]
            out[key] = (round(lo * float(base[key]), 6), round(hi * float(base[key]), 6))
    return Bounds(**out)


# -- one geometry's assessment ------------------------------------------------------------

@record
class Assessment:
    """A geometry against the requirement (see the module doc for the definitions)."""

    geometry: Dict[str, float]
    criterion: str
    fidelity: str
    feasible: bool
    constraint: float            # the least slack, %, at the best place (>= 0: feasible)
    value: float                 # the criterion: l1 + l2 mm, the GCI, or the speed
    objective: float             # what the search minimises
    z_bottom_mm: float = math.nan
    z_top_mm: float = math.nan
    largest_diameter_mm: float = 0.0  # of a cylinder that tall here (at z_top if fixed)
    gci: float = math.nan
    speed: float = math.nan
    min_conditioning: float = math.nan
    slacks: Dict[str, float] = field(default_factory=dict)
    misses: List[str] = field(default_factory=list)
    seconds: float = 0.0
    placed: float = -1e3          # the least slack at the place, % (constraint without max_arms)
    parts: List[float] = field(default_factory=list)  # each slack's best over the places, %

    @property
    def arms_mm(self) -> float:
        return round(self.geometry["l1"] + self.geometry["l2"], 9)

    def as_dict(self) -> dict:
        return {"geometry_mm": dict(self.geometry), "fidelity": self.fidelity, "feasible": self.feasible,
                "constraint_slack_percent": self.constraint, "criterion_value": self.value,
                "z_bottom_mm": self.z_bottom_mm, "z_top_mm": self.z_top_mm,
                "largest_diameter_mm": self.largest_diameter_mm, "arms_mm": self.arms_mm,
                "gci": self.gci, "min_speed": self.speed, "min_conditioning": self.min_conditioning,
                "slacks_percent": dict(self.slacks), "misses": list(self.misses)}


def _robot(geo: Mapping[str, float], lE: float, frame: str = "seed") -> Delta:
    return Delta(geo["R"], geo["r"], geo["l1"], geo["l2"], lE, frame=frame)


def _symmetric(limits: Limits) -> bool:
    return len(set(limits.joint_min)) == 1 and len(set(limits.joint_max)) == 1


def _disc(radius: float, across: int, rim: int) -> Tuple[np.ndarray, int]:
    """(m, 2) points of a disc: a square grid (across steps per radius) inside it, then
    `rim` points on its edge; and how many of them are the grid's."""
    step = radius / across
    g = np.arange(-across, across + 1) * step
    X, Y = np.meshgrid(g, g)
    inside = X ** 2 + Y ** 2 <= radius * radius * (1 + 1e-12)
    a = np.linspace(0.0, 2 * np.pi, rim, endpoint=False)
    pts = np.concatenate([np.column_stack([X[inside], Y[inside]]),
                          radius * np.column_stack([np.cos(a), np.sin(a)])])
    return pts, int(inside.sum())


def _profile(robot: Delta, limits: Limits, zs: np.ndarray, dphi: float, step: float, tol: float,
             reach: float) -> np.ndarray:
    """r(z): the least exit distance of the rays from the axis at heights zs."""
    sector = 60.0 if _symmetric(limits) else 360.0
    n = max(2, int(math.ceil(sector / dphi)) + (1 if sector < 360 else 0))
    phi = np.radians(np.linspace(0.0, sector, n, endpoint=sector < 360))
    Z = np.repeat(zs, len(phi))
    P = np.tile(phi, len(zs))
    o = np.column_stack([np.zeros_like(Z), np.zeros_like(Z), Z])
    d = np.column_stack([np.cos(P), np.sin(P), np.zeros_like(P)])
    e = ray_exit(robot, limits, o, d, 0.0, reach, step=step, tol=tol)
    e = np.where(np.isnan(e), 0.0, np.where(np.isinf(e), reach, e))
    return e.reshape(len(zs), len(phi)).min(axis=1)


def _heights(robot: Delta, limits: Limits, req: Requirement, dz_target: float) -> Tuple[np.ndarray, int]:
    """The sample heights (multiples of dz = h/n, over the usable stretch of the axis,
    or the n + 1 heights of the fixed cylinder) and n."""
    h = req.height_mm
    n = max(1, int(math.ceil(h / dz_target)))
    dz = h / n
    if req.z_top_mm is not None:
        return req.z_top_mm - h + dz * np.arange(n + 1), n
    L = robot.l1 + robot.l2
    k = np.arange(math.floor((-L - robot.lE - 2 * dz) / dz), math.ceil((L - robot.lE) / dz) + 1)
    z = k * dz
    ok = evaluate(robot, limits, np.column_stack([np.zeros_like(z), np.zeros_like(z), z])).usable
    if not ok.any():
        return np.empty(0), n
    i0, i1 = int(np.argmax(ok)), len(ok) - 1 - int(np.argmax(ok[::-1]))
    return z[max(i0 - 1, 0):i1 + 2], n


def _slide(values: np.ndarray, n: int, how: str) -> np.ndarray:
    from numpy.lib.stride_tricks import sliding_window_view
    w = sliding_window_view(values, n + 1)
    return w.min(axis=1) if how == "min" else w.mean(axis=1)


def assess(geometry: Mapping[str, float], limits: Limits, req: Requirement, criterion: str = "arms", *,
           lE: float = 0.0, fidelity: str = "fine", margins: bool = True,
           need_values: bool = True, length_mm: Optional[float] = None) -> Assessment:
    """Assess one geometry (R, r, l1, l2 mm) against the requirement (module doc).

    ``margins``: ask the fine phase's margins beyond the requirement (the search does;
    a plain check does not).  ``need_values``: compute the GCI and speed over the
    cylinder even when neither the criterion nor a constraint needs them.
    ``length_mm``: the L the heights' spacing is a fraction of (default l1 + l2; a
    search fixes it, so that the heights do not move from one geometry to the next)."""
    t0 = time.perf_counter()
    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, not {criterion!r}")
    f = FIDELITY[fidelity]
    geo = {k: float(geometry[k]) for k in GEOMETRY}
    robot = _robot(geo, lE)
    L = geo["l1"] + geo["l2"]
    rq, h = req.radius_mm, req.height_mm
    m_r, m_g, m_s = (MARGIN_MM, MARGIN_GCI, MARGIN_SPEED) if margins else (0.0,) * 3
    zs, n = _heights(robot, limits, req, f["dz"] * (length_mm or L))
    arms_slack = (math.inf if req.max_arms_mm is None else
                  (req.max_arms_mm - L) / (0.01 * req.max_arms_mm))
    want_values = need_values or criterion != "arms" or req.min_gci is not None or req.min_speed is not None

    def result(**kw) -> Assessment:
        a = Assessment(geo, criterion, fidelity, **kw)
        a.seconds = time.perf_counter() - t0
        return a

    if len(zs) < n + 1:
        short = (h - max(0.0, (len(zs) - 3) * h / n)) / h
        c = min(-100.0 - 100.0 * short, arms_slack)
        return result(feasible=False, constraint=c, value=_value(criterion, L, 0.0, 0.0),
                      objective=_objective(criterion, L, 0.0, 0.0, None),
                      slacks={"cylinder": -100.0 - 100.0 * short, "arms": arms_slack},
                      misses=[f"the usable stretch of the z axis is shorter than {h:g} mm"],
                      placed=-100.0 - 100.0 * short)
    reach = abs(geo["R"] - geo["r"]) + L + 1.0
    step = f["step"] * L
    disc, grid_n = _disc(rq, f["across"], f["rim"])

    def values_at(z: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per height, over the disc of the required radius: the mean 1/cond (its grid
        points), the least speed and the least 1/cond (with its rim); 0 where none."""
        P = np.concatenate([np.column_stack([disc, np.full(len(disc), v)]) for v in z])
        ev = evaluate(robot, limits, P)
        cond = ev.conditioning.reshape(len(z), -1)
        speed = ev.speed.reshape(len(z), -1)
        with np.errstate(all="ignore"), _quiet():
            return (np.nan_to_num(np.nanmean(cond[:, :grid_n], axis=1), nan=0.0),
                    np.nan_to_num(np.nanmin(speed, axis=1), nan=0.0),
                    np.nan_to_num(np.nanmin(cond, axis=1), nan=0.0))

    r = _profile(robot, limits, zs, f["dphi"], step, f["tol"], reach)
    rmin = _slide(r, n, "min")
    s_geo = (rmin - rq - m_r) / (0.01 * rq)
    nan = np.full(len(rmin), np.nan)
    gci, spd, cmin = nan, nan, nan
    s_gci = s_spd = np.full(len(rmin), np.inf)
    if want_values:
        sg, sv, sc = values_at(zs)
        gci, spd, cmin = _slide(sg, n, "mean"), _slide(sv, n, "min"), _slide(sc, n, "min")
        if req.min_gci is not None:
            s_gci = (gci - req.min_gci - m_g) / 0.01
        if req.min_speed is not None:
            s_spd = (spd - req.min_speed * (1 + m_s)) / (0.01 * req.min_speed)
    s = np.minimum(np.minimum(s_geo, s_gci), s_spd)
    ok = s >= 0
    if criterion != "arms" and ok.any():
        key = np.where(ok, gci if criterion == "gci" else spd, -np.inf)
        best = np.flatnonzero(key == key.max())
        k = int(best[np.argmax(s[best])])
    else:
        best = np.flatnonzero(s == s.max())
        k = int(best[len(best) // 2])  # the middle of a stretch of equally good places
    c = float(min(s[k], arms_slack))
    feasible = c >= 0
    g, v = float(gci[k]), float(spd[k])
    slacks = {"cylinder": float(s_geo[k])}
    if req.min_gci is not None:
        slacks["gci"] = float(s_gci[k])
    if req.min_speed is not None:
        slacks["speed"] = float(s_spd[k])
    if req.max_arms_mm is not None:
        slacks["arms"] = arms_slack
    largest = 2.0 * float(rmin.max())
    misses = []
    if slacks["cylinder"] < 0:
        if req.z_top_mm is None:
            misses.append(f"the cylinder: the largest {h:g} mm tall is Ø{largest:.1f} mm "
                          f"(Ø{req.diameter_mm:g} asked for)")
        else:
            misses.append(f"the cylinder: with its top at z = {req.z_top_mm:g}, the largest usable disc "
                          f"all along it is Ø{largest:.1f} mm (Ø{req.diameter_mm:g} asked for)")
    if slacks.get("gci", 0.0) < 0:
        misses.append(f"the GCI over the cylinder is {g:.4f} (>= {req.min_gci:g} asked for)")
    if slacks.get("speed", 0.0) < 0:
        misses.append(f"the speed over the cylinder is {v:.1f} (>= {req.min_speed:g} asked for)")
    if arms_slack < 0:
        misses.append(f"l1 + l2 = {L:.1f} mm (<= {req.max_arms_mm:g} asked for)")
    return result(feasible=feasible, constraint=c, value=_value(criterion, L, g, v),
                  objective=_objective(criterion, L, g, v, None), z_bottom_mm=float(zs[k]),
                  z_top_mm=float(zs[k + n]), largest_diameter_mm=largest, gci=g, speed=v,
                  min_conditioning=float(cmin[k]), slacks=slacks, misses=misses, placed=float(s[k]),
                  parts=[float(np.max(p)) for p in (s_gci, s_spd) if np.isfinite(p).all()]
                  + ([float(s_geo.max())] if req.min_gci is not None or req.min_speed is not None else []))


class _quiet:
    def __enter__(self):
        import warnings
        self._w = warnings.catch_warnings()
        self._w.__enter__()
        warnings.simplefilter("ignore", RuntimeWarning)

    def __exit__(self, *exc):
        return self._w.__exit__(*exc)


def _value(criterion: str, L: float, gci: float, speed: float) -> float:
    return {"arms": L, "gci": gci, "speed": speed}[criterion]


def _objective(criterion: str, L: float, gci: float, speed: float, scale: Optional[float]) -> float:
    """What the search minimises (the lower the better), comparable within one search."""
    if criterion == "arms":
        return L / (scale or 1.0)
    if criterion == "gci":
        return -gci
    return -speed / (scale or 1.0)


# -- verification -------------------------------------------------------------------------

@record
class Verification:
    """The required cylinder at its place, checked with the kinematics' own functions;
    and (``full``) the design's largest cylinder that tall on a workspace scan."""

    points: int
    failed: int
    examples: List[Tuple[List[float], str]]
    gci: float
    min_conditioning: float
    min_speed: float
    largest: Optional[Cylinder] = None
    resolution_mm: Optional[float] = None
    misses: List[str] = field(default_factory=list)
    seconds: float = 0.0
    ws: Optional[WorkspaceScan] = None

    @property
    def ok(self) -> bool:
        return not self.misses

    def as_dict(self) -> dict:
        lg = self.largest
        return {"ok": self.ok, "points_checked": self.points, "points_failed": self.failed,
                "failures": [{"point_mm": p, "breaks": w} for p, w in self.examples],
                "gci": self.gci, "min_conditioning": self.min_conditioning, "min_speed": self.min_speed,
                "scan_resolution_mm": self.resolution_mm,
                "largest_cylinder_that_tall": None if lg is None else lg.as_dict(),
                "misses": list(self.misses), "seconds": self.seconds}


def _volume_grid(radius: float, zb: float, zt: float, max_points: int) -> np.ndarray:
    # a cubic grid of about max_points nodes; not finer across than a grid of two
    # layers allows (a cylinder far wider than tall would otherwise have millions a layer)
    step = max((math.pi * radius * radius * (zt - zb) / max_points) ** (1.0 / 3.0),
               radius * math.sqrt(2.0 * math.pi / max_points))
    k = max(1, int(math.floor(radius / step)))
    g = (np.arange(-k, k + 1) + 0.5 * 0) * (radius / k)
    X, Y = np.meshgrid(g, g)
    keep = X ** 2 + Y ** 2 <= radius * radius
    zs = np.linspace(zb, zt, max(2, int(math.ceil((zt - zb) / step)) + 1))
    xy = np.column_stack([X[keep], Y[keep]])
    return np.concatenate([np.column_stack([xy, np.full(len(xy), z)]) for z in zs])


def verify(geometry: Mapping[str, float], limits: Limits, req: Requirement, z_bottom_mm: float, *,
           lE: float = 0.0, full: bool = True, resolution_mm: float = 5.0,
           max_points: int = 300_000) -> Verification:
    """Check the required cylinder (bottom at z_bottom_mm) in the design's usable
    workspace by the kinematics' own functions, its GCI and speed against the
    requirement, and (``full``) the largest cylinder that tall on a scan."""
    t0 = time.perf_counter()
    robot = _robot(geometry, lE)
    zb, zt = float(z_bottom_mm), float(z_bottom_mm) + req.height_mm
    cyl = Cylinder(req.diameter_mm, req.height_mm, zt, zb, "required")
    step = max(2.5, cyl.radius_mm * math.sqrt(math.pi / 200_000))  # at most ~200k points a disc
    dz = max(1.0, req.height_mm / 2000.0)  # at most ~2000 rings on the side
    pts = cyl.sample(n_side=720, dz=dz, step=step, n_inside=50000)
    ok = usable_by_kinematics(robot, limits, pts)
    bad = np.flatnonzero(~ok)
    examples = [([round(float(v), 3) for v in pts[i]], why_not_usable(robot, limits, pts[i]))
                for i in bad[np.linspace(0, len(bad) - 1, min(5, len(bad))).astype(int)]] if len(bad) else []
    ev = evaluate(robot, limits, _volume_grid(cyl.radius_mm, zb, zt, max_points))
    ev_s = evaluate(robot, limits, pts)
    with _quiet():
        gci = float(np.nanmean(ev.conditioning)) if np.isfinite(ev.conditioning).any() else 0.0
        cmin = float(np.nanmin(np.concatenate([ev.conditioning, ev_s.conditioning])))
        vmin = float(np.nanmin(np.concatenate([ev.speed, ev_s.speed])))
    misses = []
    if len(bad):
        misses.append(f"{len(bad):,} of {len(pts):,} points on and in the cylinder are not usable "
                      f"(e.g. {examples[0][0]}: {examples[0][1]})")
    if req.min_gci is not None and gci < req.min_gci:
        misses.append(f"the GCI over the cylinder is {gci:.4f} (>= {req.min_gci:g} asked for)")
    if req.min_speed is not None and vmin < req.min_speed:
        misses.append(f"the speed over the cylinder is {vmin:.1f} (>= {req.min_speed:g} asked for)")
    L = geometry["l1"] + geometry["l2"]
    if req.max_arms_mm is not None and L > req.max_arms_mm + 1e-9:
        misses.append(f"l1 + l2 = {L:.1f} mm (<= {req.max_arms_mm:g} asked for)")
    largest = ws = None
    if full:
        # (a robot much smaller than the search's others: never coarser than scan takes)
        ws = scan(robot, limits, min(resolution_mm, COARSEST * (robot.l1 + robot.l2)))
        largest = largest_cylinder(ws, height=req.height_mm)
        # (the largest cylinder's own verification is of its boundary, not of ours: a
        # largest cylinder at least as wide as asked is enough, verified or not)
        if req.z_top_mm is None and (largest is None or largest.diameter_mm < req.diameter_mm):
            misses.append(f"the workspace scan's largest cylinder {req.height_mm:g} mm tall is "
                          + ("none" if largest is None else f"Ø{largest.diameter_mm:.2f} mm")
                          + f" (Ø{req.diameter_mm:g} asked for)")
    return Verification(int(len(pts)), int(len(bad)), examples, gci, cmin, vmin, largest,
                        resolution_mm if full else None, misses, time.perf_counter() - t0, ws)


# -- the search ---------------------------------------------------------------------------

@record
class Record:
    """One design evaluated by the search."""
    phase: str            # "global" (coarse), "local" (fine), "final"
    geometry: Dict[str, float]
    feasible: bool
    value: float
    constraint: float


@record
class DesignResult:
    """What deltakins design found: the design, its assessment and its verification."""
    requirement: Requirement
    criterion: str
    limits: Limits
    bounds: Bounds
    lE: float
    best: Assessment                     # the design (fine, the requirement without margins)
    verification: Optional[Verification]
    start: Optional[Assessment] = None   # the config's own geometry, if given
    start_verification: Optional[Verification] = None
    records: List[Record] = field(default_factory=list)
    evaluations: Dict[str, int] = field(default_factory=dict)
    timing: Dict[str, float] = field(default_factory=dict)
    starts: List[Dict[str, float]] = field(default_factory=list)
    notes: List[str] = field(default_factory=list)
    method: str = ""

    @property
    def geometry(self) -> Dict[str, float]:
        return dict(self.best.geometry)

    @property
    def feasible(self) -> bool:
        return self.best.feasible and (self.verification is None or self.verification.ok)

    @property
    def misses(self) -> List[str]:
        out = list(self.best.misses)
        if self.verification is not None:
            said = any(m.startswith("the cylinder") for m in out)
            out += [m for m in self.verification.misses if m not in out
                    and not (said and m.startswith("the workspace scan"))]
        return out

    @property
    def value(self) -> float:
        """The criterion's value, from the verification where it computes it."""
        v = self.verification
        if v is not None and self.criterion == "gci":
            return v.gci
        if v is not None and self.criterion == "speed":
            return v.min_speed
        return self.best.value

    def robot(self) -> Delta:
        return _robot(self.best.geometry, self.lE)


def _better(a: Assessment, b: Optional[Assessment]) -> bool:
    """a better than b: feasible first, then the objective, then the slack."""
    if b is None:
        return True
    if a.feasible != b.feasible:
        return a.feasible
    if not a.feasible:
        return a.constraint > b.constraint
    return (a.objective, -a.constraint) < (b.objective, -b.constraint)


def _rounded(geo: Mapping[str, float], bounds: Bounds, step: float = ROUND_MM,
             how: Callable[[float], float] = round) -> Dict[str, float]:
    out = {}
    for k in GEOMETRY:
        lo, hi = getattr(bounds, k)
        v = how(geo[k] / step - (1e-9 if how is math.ceil else 0.0)) * step
        if v < lo - 1e-9:
            v = math.ceil(lo / step - 1e-9) * step
        if v > hi + 1e-9:
            v = math.floor(hi / step + 1e-9) * step
        out[k] = round(min(max(v, lo), hi), 6)
    return out


def search_problem(samples, starts, max_local, seed, names=("samples", "starts", "max_local",
                                                             "seed")) -> str:
    """Why the search's sizes cannot be used ('' if they can): whole numbers, at least
    1 (the seed at least 0), at most the limits of deltakins.limits."""
    rules = ((samples, 1, resource.MAX_DESIGN_SAMPLES), (starts, 1, resource.MAX_DESIGN_STARTS),
             (max_local, 1, resource.MAX_DESIGN_LOCAL_EVALS), (seed, 0, None))
    for name, (value, lo, hi) in zip(names, rules):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            return f"{name} must be a whole number, not {value!r}"
        if hi is None and value < lo:
            return f"{name} {value}: must be {lo} or more"
        if hi is not None and not lo <= value <= hi:
            return f"{name} {value} is not within {lo}..{hi}"
    return ""


def requirement_problem(req: Requirement, bounds: Bounds) -> Tuple[str, str]:
    """(why no geometry within the bounds can hold the cylinder, why the requirement is
    too fine to search): '' where not.  Every usable point is within l1 + l2 of each
    chain's base joint, so a usable disc's radius is at most l1 + l2 (less |R - r|) and
    the usable workspace at most 2 (l1 + l2) tall: a cylinder larger than the bounds'
    largest arms allow cannot fit, whatever the search finds.  The heights an
    assessment samples are spaced at most the cylinder's height: one under a thousandth
    of the arms would make it sample millions of them."""
    arms = bounds.l1[1] + bounds.l2[1]
    nothing = ""
    if req.radius_mm > arms:
        nothing = (f"a usable disc's radius is at most l1 + l2, and the bounds allow l1 + l2 "
                   f"<= {arms:g} mm: Ø{2 * arms:g} mm at most, Ø{req.diameter_mm:g} asked for")
    elif req.height_mm > 2 * arms:
        nothing = (f"the usable workspace is at most 2 (l1 + l2) tall, and the bounds allow "
                   f"l1 + l2 <= {arms:g} mm: {2 * arms:g} mm at most, {req.height_mm:g} asked for")
    too_fine = ""
    if req.height_mm < max(1e-3, arms / 1000.0) or req.diameter_mm < 1e-3:
        too_fine = (f"a cylinder Ø{req.diameter_mm:g} x {req.height_mm:g} mm is too small to search "
                    f"for: the height at least {max(1e-3, arms / 1000.0):g} mm (a thousandth of the "
                    f"bounds' largest l1 + l2, {arms:g} mm; or narrower bounds), the diameter at "
                    "least 0.001 mm")
    return nothing, too_fine


def design(limits: Limits, req: Requirement, criterion: str = "arms", bounds: Optional[Bounds] = None, *,
           lE: float = 0.0, start: Optional[Mapping[str, float]] = None, samples: int = 1024,
           starts: int = 3, max_local: int = 80, seed: int = 0, verify_full: bool = True,
           resolution_mm: float = 5.0, progress: Optional[Callable[[str], None]] = None) -> DesignResult:
    """Search the bounds for the geometry that meets ``req`` best by ``criterion``
    (see the module doc for the method).  ``start``: the config's geometry (R, r, l1,
    l2): a sample of the search, the design to beat, what the default bounds
    (:func:`parse_bounds`) are relative to, and the r kept (within r's bounds) as R - r
    is searched.  ``verify_full``: also scan the design's workspace at
    ``resolution_mm``.  The result's ``feasible`` says whether the verified design
    meets every constraint; if not, ``best`` is the nearest to feasible found."""
    from scipy.optimize import minimize
    from scipy.stats import qmc

    if criterion not in CRITERIA:
        raise ValueError(f"criterion must be one of {', '.join(CRITERIA)}, not {criterion!r}")
    problem = search_problem(samples, starts, max_local, seed)
    if problem:
        raise ValueError(problem)
    say = progress or (lambda text: None)
    t0 = time.perf_counter()
    r0 = float(start["r"]) if start is not None else float(DEFAULT_GEOMETRY["r"])
    bounds = bounds or parse_bounds(None, r0, start)
    too_fine = requirement_problem(req, bounds)[1]
    if too_fine:
        raise ValueError(too_fine)
    r0 = min(max(r0, bounds.r[0]), bounds.r[1])
    span = bounds.span
    free = np.flatnonzero(span[:, 1] > span[:, 0])
    records: List[Record] = []
    counts = {"global": 0, "local": 0, "final": 0}
    timing: Dict[str, float] = {}
    # the heights' spacing: a fraction of the middle of the bounds' l1 + l2, the same for
    # every geometry of the search (the constraint then varies continuously)
    L_ref = 0.5 * (bounds.l1[0] + bounds.l1[1] + bounds.l2[0] + bounds.l2[1])

    def geo_of(u: np.ndarray) -> Dict[str, float]:
        x = span[:, 0].copy()
        x[free] = span[free, 0] + np.clip(u, 0.0, 1.0) * (span[free, 1] - span[free, 0])
        return bounds.geometry(x[0], x[1], x[2], r0)

    def u_of(geo: Mapping[str, float]) -> np.ndarray:
        x = np.array([geo["R"] - geo["r"], geo["l1"], geo["l2"]])
        return (x[free] - span[free, 0]) / (span[free, 1] - span[free, 0])

    def run(geo, fidelity, phase, margins=True) -> Assessment:
        try:
            a = assess(geo, limits, req, criterion, lE=lE, fidelity=fidelity, margins=margins,
                       need_values=phase == "final", length_mm=L_ref)
        except ValueError:  # a geometry the model refuses (cannot happen within sane bounds)
            a = Assessment(dict(geo), criterion, fidelity, False, -1e3, math.nan, math.inf)
        counts[phase] += 1
        records.append(Record(phase, dict(a.geometry), a.feasible, a.value, a.constraint))
        return a

    # 1: global
    m = max(1, int(round(math.log2(max(samples, 1)))))
    U = (qmc.Sobol(len(free), scramble=True, seed=seed).random_base2(m) if len(free)
         else np.zeros((1, 0)))
    cands = [geo_of(u) for u in U]
    if start is not None and bounds.contains(start):
        cands.append({k: float(start[k]) for k in GEOMETRY})
    t = time.perf_counter()
    coarse = [run(g, "coarse", "global") for g in cands]
    timing["global"] = time.perf_counter() - t
    n_feas = sum(a.feasible for a in coarse)
    say(f"global: {len(coarse)} geometries (a scrambled Sobol sample of the bounds"
        f"{' and the config' if len(cands) > len(U) else ''}), coarse assessment: {n_feas} feasible, "
        f"{timing['global']:.1f} s")

    # 2: local, from the best few
    order = sorted(coarse, key=lambda a: (not a.feasible, a.objective if a.feasible else -a.constraint))
    chosen: List[Assessment] = []
    for a in order:
        if len(chosen) >= starts:
            break
        u = u_of(a.geometry)
        if all(np.max(np.abs(u - u_of(c.geometry)), initial=0.0) >= 0.15 for c in chosen):
            chosen.append(a)
    t = time.perf_counter()
    best: Optional[Assessment] = None
    scale = None
    cache: Dict[Tuple[float, ...], Assessment] = {}

    def fine(u: np.ndarray) -> Assessment:
        key = tuple(np.round(np.clip(u, 0, 1), 12))
        if key not in cache:
            cache[key] = run(geo_of(np.array(key)), "fine", "local")
        return cache[key]

    def fun(u):
        a = fine(u)
        return _objective(criterion, a.arms_mm, a.gci, a.speed, scale) if math.isfinite(a.objective) else 1e3

    def con(u):
        # the place's slack and l1 + l2's apart: COBYLA's linear models fit each, not their min
        # (and, with further constraints, each one's best over the places: they share the
        # place's kinks no more)
        a = fine(u)
        out = [a.placed] + list(a.parts)
        if req.max_arms_mm is not None:
            out.append(a.slacks.get("arms", a.constraint))
        return np.array(out)

    if len(free) == 0:
        best = run(geo_of(np.zeros(0)), "fine", "local")
    for a0 in chosen:
        if len(free) == 0:
            break
        u0 = np.clip(u_of(a0.geometry), 0.0, 1.0)
        first = fine(u0)
        if scale is None and criterion != "gci":
            scale = abs(first.value) if first.value and math.isfinite(first.value) else 1.0
        _cobyla(minimize, fun, con, u0, len(free), 0.05, max_local)
    for a in cache.values():
        if _better(a, best):
            best = a
    if chosen and len(free) and best is not None and best.feasible:
        # polish: once more from the best, in smaller steps (the optimum is often at a
        # kink of the constraint, where two limits meet, and the first runs stop short)
        u0 = np.clip(u_of(best.geometry), 0.0, 1.0)
        _cobyla(minimize, fun, con, u0, len(free), 0.01, max(20, max_local // 2))
        for a in cache.values():
            if _better(a, best):
                best = a
    timing["local"] = time.perf_counter() - t
    say(f"local: COBYLA from {len(chosen)} start{'s' * (len(chosen) != 1)}, {counts['local']} fine "
        f"assessments, {timing['local']:.1f} s")
    assert best is not None

    # 3: round, assess plainly, verify (and grow a little if the verification fails)
    t = time.perf_counter()
    geo = _rounded(best.geometry, bounds)
    final: Optional[Assessment] = None
    ver: Optional[Verification] = None
    fallback = None
    if best.feasible:
        up = _rounded(best.geometry, bounds, how=math.ceil)
        tries = [("rounded", geo), ("rounded up", up)] + [
            (f"grown by {100 * grow:g} %", _rounded(bounds.geometry(
                (up["R"] - up["r"]) * (1 + grow), up["l1"] * (1 + grow), up["l2"] * (1 + grow), up["r"]),
                bounds, how=math.ceil)) for grow in (0.001, 0.003, 0.01)]
        for what, g2 in tries:
            if not bounds.contains(g2):
                break
            a2 = run(g2, "fine", "final", margins=False)
            if not a2.feasible:
                say(f"{what}: {a2.misses[0]}; growing the design a little")
                continue
            v2 = verify(a2.geometry, limits, req, a2.z_bottom_mm, lE=lE, full=verify_full,
                        resolution_mm=resolution_mm)
            fallback = fallback or (a2, v2)
            if v2.ok:
                final, ver = a2, v2
                break
            say(f"verification ({what}): {v2.misses[0]}; growing the design a little")
    if final is None and fallback is not None:
        final, ver = fallback
    if final is None:
        final = run(geo, "fine", "final", margins=False)
        zb = final.z_bottom_mm if math.isfinite(final.z_bottom_mm) else -0.5 * (geo["l1"] + geo["l2"])
        ver = verify(final.geometry, limits, req, zb, lE=lE, full=verify_full, resolution_mm=resolution_mm)
    timing["verify"] = time.perf_counter() - t

    # 4: the config's own geometry, the one to beat
    st = st_ver = None
    notes: List[str] = []
    if start is not None:
        sgeo = {k: float(start[k]) for k in GEOMETRY}
        st = assess(sgeo, limits, req, criterion, lE=lE, fidelity="fine", margins=False)
        if st.feasible:
            st_ver = verify(sgeo, limits, req, st.z_bottom_mm, lE=lE, full=False)
        mine_ok = final.feasible and ver is not None and ver.ok
        theirs_ok = st.feasible and st_ver is not None and st_ver.ok and bounds.contains(sgeo)
        if theirs_ok and (not mine_ok or _verified_better(criterion, st, st_ver, final, ver)):
            notes.append("the config's own geometry is at least as good as any the search found: it "
                         "is the result")
            final = st
            ver = verify(sgeo, limits, req, st.z_bottom_mm, lE=lE, full=verify_full,
                         resolution_mm=resolution_mm)
    timing["total"] = time.perf_counter() - t0
    method = (f"scrambled Sobol sample of {len(U)} over (R - r, l1, l2) with coarse ray assessments, "
              f"then COBYLA (scipy.optimize) from the best {len(chosen)} on fine ones "
              f"(margins {MARGIN_MM} mm, {MARGIN_GCI} GCI, {100 * MARGIN_SPEED:g} % speed), lengths "
              f"rounded to {ROUND_MM} mm, verified by the kinematics' functions on the cylinder"
              + (f" and a {resolution_mm:g} mm workspace scan" if verify_full else ""))
    return DesignResult(req, criterion, limits, bounds, lE, final, ver, st, st_ver, records, counts, timing,
                        [dict(a.geometry) for a in chosen], notes, method)


def _cobyla(minimize, fun, con, u0, n: int, rhobeg: float, maxiter: int) -> None:
    try:
        minimize(fun, u0, method="COBYLA", bounds=[(0.0, 1.0)] * n,
                 constraints=[{"type": "ineq", "fun": con}],
                 options={"rhobeg": rhobeg, "maxiter": maxiter, "tol": 2e-5 if rhobeg < 0.05 else 2e-4})
    except (ValueError, np.linalg.LinAlgError):  # pragma: no cover - scipy's own trouble
        pass


def _verified_better(criterion: str, a: Assessment, av: Verification, b: Assessment,
                     bv: Verification) -> bool:
    """Is a (verified av) strictly better by the criterion than b (verified bv)?"""
    if criterion == "arms":
        return a.arms_mm < b.arms_mm - 1e-9
    if criterion == "gci":
        return av.gci > bv.gci + 1e-12
    return av.min_speed > bv.min_speed + 1e-9


# -- outputs ------------------------------------------------------------------------------

def _num(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def design_report(res: DesignResult, *, config: Optional[str] = None) -> dict:
    """The JSON-ready report of a design (units in the key names)."""
    from .. import __version__
    from .report import json_ready

    best = res.best
    out = {
        "deltakins": __version__, "config": config,
        "requirement": {"diameter_mm": res.requirement.diameter_mm, "height_mm": res.requirement.height_mm,
                        "z_top_mm": res.requirement.z_top_mm, "min_gci": res.requirement.min_gci,
                        "min_speed": res.requirement.min_speed, "max_arms_mm": res.requirement.max_arms_mm},
        "criterion": {"name": res.criterion, "definition": CRITERIA[res.criterion],
                      "value": res.value, "unit": {"arms": "mm", "gci": "1/cond(J), dimensionless",
                                                   "speed": res.limits.speed_unit}[res.criterion]},
        "limits": res.limits.as_dict(), "bounds_mm": res.bounds.as_dict(), "lE_mm": res.lE,
        "feasible": res.feasible, "misses": res.misses,
        "design": {**{f"{k}_mm": best.geometry[k] for k in GEOMETRY}, "R_minus_r_mm":
                   round(best.geometry["R"] - best.geometry["r"], 9), "l1_plus_l2_mm": best.arms_mm},
        "cylinder": {"z_bottom_mm": best.z_bottom_mm, "z_top_mm": best.z_top_mm,
                     "gci": res.verification.gci if res.verification else best.gci,
                     "min_speed": res.verification.min_speed if res.verification else best.speed,
                     "min_conditioning": (res.verification.min_conditioning if res.verification
                                          else best.min_conditioning),
                     "largest_diameter_that_tall_mm": best.largest_diameter_mm},
        "assessment": best.as_dict(),
        "verification": None if res.verification is None else res.verification.as_dict(),
        "config_geometry": None if res.start is None else {
            "assessment": res.start.as_dict(),
            "verification": None if res.start_verification is None else res.start_verification.as_dict()},
        "search": {"method": res.method, "evaluations": res.evaluations, "starts": res.starts,
                   "samples": [{"phase": r.phase, **{k: r.geometry[k] for k in GEOMETRY},
                                "feasible": r.feasible, "value": _num(r.value),
                                "constraint_slack_percent": _num(r.constraint)} for r in res.records]},
        "notes": res.notes,
        "timing_s": dict(res.timing),
    }
    return json_ready(out)


BEGIN = "# --- deltakins design (begin) ---"
END = "# --- deltakins design (end) ---"
_SECTION = re.compile(r"^\s*\[([^\]]+)\]\s*$")


def _fmt_len(v: float) -> str:
    return f"{round(v, 6):g}" if abs(v) < 1e6 else repr(v)


def write_ini(out_path: "str | os.PathLike[str]", res: DesignResult, *, config: Optional[str] = None,
              now: Optional[_dt.datetime] = None) -> str:
    """The config (or a [KINS]-only one) with [KINS] R, r, l1, l2 the design's.

    Every other line is kept; any [CHAIN_n] sections and calibration block (the exact
    model of the old robot) are dropped, a relative [HAL]HALFILE made absolute when
    the file moves, as ``deltakins calibrate`` does; a comment block before [KINS]
    records the design (an earlier design's block is replaced).  Returns the text."""
    from ..calibration.inifile import rewrite

    from ..files import read_text

    out_path = os.fspath(out_path)
    geo = res.best.geometry
    if config is not None:
        text = read_text(config, resource.MAX_TEXT_FILE_BYTES)
    else:
        text = "[KINS]\nKINEMATICS = rotarydeltakins\n" + "".join(
            f"{k} = {_fmt_len(geo[k])}\n" for k in GEOMETRY) + f"lE = {_fmt_len(res.lE)}\n"
    dropped_chains = bool(re.search(r"^\s*\[CHAIN_[0-2]\]\s*$", text, re.M))
    lines = [ln.replace("# deltakins calibrate: HALFILE", "# deltakins design: HALFILE")
             for ln in rewrite(text, config, out_path)]
    # an earlier design's block out
    kept, inside = [], False
    for raw in lines:
        s = raw.strip()
        if s == BEGIN:
            inside = True
            continue
        if inside:
            inside = s != END
            continue
        kept.append(raw)
    when = (now or _dt.datetime.now(_dt.timezone.utc)).strftime("%Y-%m-%d %H:%M:%S %Z").strip()
    req, v = res.requirement, res.verification
    old = res.start.geometry if res.start is not None else None
    block = [BEGIN, f"# date: {when}" + (f"; from {os.path.abspath(config)}" if config else ""),
             f"# required: {req.describe()}",
             f"# criterion {res.criterion}: {CRITERIA[res.criterion]}",
             f"# design: R={geo['R']:g} r={geo['r']:g} l1={geo['l1']:g} l2={geo['l2']:g} mm "
             f"(l1 + l2 = {res.best.arms_mm:g} mm)"
             + (f"; was R={old['R']:g} r={old['r']:g} l1={old['l1']:g} l2={old['l2']:g}" if old else ""),
             f"# cylinder at z {res.best.z_bottom_mm:.1f} .. {res.best.z_top_mm:.1f} mm"
             + (f": GCI {v.gci:.4f}, speed >= {v.min_speed:.0f} {res.limits.speed_unit}, "
                f"1/cond >= {v.min_conditioning:.3f}" if v else "")]
    if v is not None:
        block.append(f"# verified: {v.points:,} points on and in it usable"
                     + (f"; the largest {req.height_mm:g} mm tall (scan {v.resolution_mm:g} mm): "
                        f"Ø{v.largest.diameter_mm:.1f} mm" if v.largest is not None else ""))
    if dropped_chains:
        block.append("# the [CHAIN_n] sections (the old robot's calibrated exact model) were dropped")
    block.append(END)
    out: List[str] = []
    section = None
    seen: Dict[str, bool] = {}
    placed = False
    for raw in kept:
        m = _SECTION.match(raw)
        if m:
            if section == "KINS":
                out.extend(_missing(geo, seen))
            section = m.group(1).strip()
            if section == "KINS" and not placed:
                out.extend(block)
                placed = True
            out.append(raw)
            continue
        s = raw.strip()
        if section == "KINS" and s and s[0] not in "#;":
            key = s.partition("=")[0].strip()
            if key in GEOMETRY and key not in seen:
                seen[key] = True
                out.append(f"{key} = {_fmt_len(geo[key])}")
                continue
        out.append(raw)
    if section == "KINS":
        out.extend(_missing(geo, seen))
    if not placed:
        out += [""] + block + ["[KINS]"] + [f"{k} = {_fmt_len(geo[k])}" for k in GEOMETRY]
    result = "\n".join(out) + "\n"
    with open(out_path, "w", encoding="utf-8") as fh:
        fh.write(result)
    return result


def _missing(geo, seen) -> List[str]:
    out = [f"{k} = {_fmt_len(geo[k])}" for k in GEOMETRY if k not in seen]
    for k in GEOMETRY:
        seen[k] = True
    return out


def plot_design(res: DesignResult, path: str, *, config_robot: Optional[Delta] = None, dpi: int = 120) -> str:
    """The designer's figure: the design's section through the axis with the required
    cylinder (and the config's usable outline), the section across the cylinder, the
    criterion over the evaluations, the feasible and infeasible samples over the
    parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from .plots import CATEGORY_COLOURS, CATEGORY_NAMES, CYL, _category, _lines, _robot_xz
    from .scan import USABLE, plane

    robot = res.robot()
    lim = res.limits
    best, req, v = res.best, res.requirement, res.verification
    ws = v.ws if v is not None else None
    L = robot.l1 + robot.l2
    reach = abs(robot.R - robot.r) + L
    step = max(2.5, L / 500)
    x = np.arange(-math.ceil(reach / step), math.ceil(reach / step) + 1) * step
    z = np.arange(math.floor((-L - robot.lE - 50) / step), math.ceil((0.3 * L) / step) + 1) * step
    sec = plane(robot, lim, x, z, axis="y", at=0.0)
    cmap = ListedColormap(CATEGORY_COLOURS)
    fig = plt.figure(figsize=(17, 11), layout="constrained")
    grid = fig.add_gridspec(2, 3)
    g = best.geometry
    fig.suptitle(f"deltakins design, criterion {res.criterion}: R={g['R']:g} r={g['r']:g} l1={g['l1']:g} "
                 f"l2={g['l2']:g} mm (l1 + l2 = {best.arms_mm:g}) for {req.describe()}"
                 + ("" if res.feasible else "  —  NOT FEASIBLE"), fontsize=13)
    zb, zt, rq = best.z_bottom_mm, best.z_top_mm, req.radius_mm
    have_cyl = math.isfinite(zb)

    ax = fig.add_subplot(grid[0, 0])
    ax.imshow(_category(sec.flags), origin="lower", extent=(x[0], x[-1], z[0], z[-1]), cmap=cmap,
              vmin=-0.5, vmax=3.5, interpolation="nearest")
    handles = [Patch(facecolor=c, edgecolor="0.6", label=n) for c, n in zip(CATEGORY_COLOURS[1:],
                                                                             CATEGORY_NAMES[1:])]
    if have_cyl:
        ax.plot([-rq, rq, rq, -rq, -rq], [zb, zb, zt, zt, zb], color=CYL, lw=1.8)
        handles.append(plt.Line2D([], [], color=CYL, lw=1.8, label=f"required Ø{req.diameter_mm:g} x "
                                  f"{req.height_mm:g} mm"))
        if ws is not None:
            _robot_xz(ax, ws, 0.5 * (zb + zt))
    if config_robot is not None:
        cs = plane(config_robot, lim, x, z, axis="y", at=0.0)
        for ln in _lines(x, z, (cs.flags == USABLE).astype(float), 0.5):
            ax.plot(ln[:, 0], ln[:, 1], color="#33a02c", lw=1.0, ls="--")
        handles.append(plt.Line2D([], [], color="#33a02c", lw=1.0, ls="--", label="the config's usable"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(z[0], z[-1])
    ax.set_aspect("equal")
    ax.set_title("the design: section y = 0 through the axis\n(the robot at the cylinder's middle)")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("z, mm")

    ax = fig.add_subplot(grid[0, 1])
    if have_cyl:
        s2 = max(1.0, reach / 300)
        xy = np.arange(-math.ceil(reach / s2), math.ceil(reach / s2) + 1) * s2
        colours = {"bottom": "#6a3d9a", "middle": "#ff7f00", "top": "#1f78b4"}
        span = 1.2 * rq
        for name, zz in (("bottom", zb), ("middle", 0.5 * (zb + zt)), ("top", zt)):
            pl = plane(robot, lim, xy, xy, axis="z", at=zz)
            for k, ln in enumerate(_lines(xy, xy, (pl.flags == USABLE).astype(float), 0.5)):
                span = max(span, 1.05 * float(np.abs(ln).max()))
                ax.plot(ln[:, 0], ln[:, 1], color=colours[name], lw=1.1,
                        label=f"usable at the cylinder's {name}, z = {zz:.0f}" if k == 0 else None)
        t = np.linspace(0, 2 * np.pi, 361)
        ax.plot(rq * np.cos(t), rq * np.sin(t), color=CYL, lw=1.8, label=f"required Ø{req.diameter_mm:g}")
        ax.set_xlim(-span, span)
        ax.set_ylim(-span, span)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7)
    ax.set_aspect("equal")
    ax.set_title("across the cylinder: the usable workspace's edge\nat its bottom, middle and top")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("y, mm")

    # the search
    recs = res.records
    unit = {"arms": "l1 + l2, mm", "gci": "GCI over the cylinder", "speed": f"speed, {lim.speed_unit}"}[
        res.criterion]
    ax = fig.add_subplot(grid[0, 2])
    idx = np.arange(len(recs))
    vals = np.array([r.value if r.value is not None and math.isfinite(r.value) else np.nan for r in recs])
    feas = np.array([r.feasible for r in recs])
    phase = np.array([r.phase for r in recs])
    for ph, colour in (("global", "#1f78b4"), ("local", "#e6550d"), ("final", "#31a354")):
        sel = phase == ph
        ax.scatter(idx[sel & feas], vals[sel & feas], s=9, color=colour, label=f"{ph}: feasible")
        ax.scatter(idx[sel & ~feas], vals[sel & ~feas], s=9, marker="x", color=colour, alpha=0.25,
                   lw=0.7, label=f"{ph}: infeasible")
    sign = 1.0 if res.criterion == "arms" else -1.0
    run_best = np.full(len(recs), np.nan)
    cur = math.inf
    for i, r in enumerate(recs):
        if r.feasible and math.isfinite(r.value):
            cur = min(cur, sign * r.value)
        run_best[i] = sign * cur if math.isfinite(cur) else np.nan
    ax.plot(idx, run_best, color="k", lw=1.2, label="best feasible so far")
    if res.start is not None:
        ax.axhline(res.start.value, color="#33a02c", ls="--", lw=1.0, label="the config's geometry")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(unit)
    ax.set_title(f"the search: {res.evaluations.get('global', 0)} coarse, "
                 f"{res.evaluations.get('local', 0)} fine assessments")
    ax.legend(fontsize=7, ncol=2, loc="best")

    G = np.array([[r.geometry[k] for k in GEOMETRY] for r in recs])
    for col, (xi, yi, xl, yl) in enumerate(((2, 3, "l1, mm", "l2, mm"), (None, 2, "R - r, mm", "l1, mm"))):
        ax = fig.add_subplot(grid[1, col])
        X = G[:, 0] - G[:, 1] if xi is None else G[:, xi]
        Y = G[:, yi]
        if xi == 2:
            X, Y = G[:, 2], G[:, 3]
        gl = phase == "global"
        sc = ax.scatter(X[gl & feas], Y[gl & feas], c=vals[gl & feas], s=12, cmap="viridis_r" if
                        res.criterion == "arms" else "viridis", label="feasible (coarse)")
        ax.scatter(X[gl & ~feas], Y[gl & ~feas], s=8, marker="x", color="0.6", lw=0.6,
                   label="infeasible (coarse)")
        loc = phase == "local"
        ax.plot(X[loc], Y[loc], ".", color="#e6550d", ms=3, label="local search (fine)")
        gx = g["l1"] if xi == 2 else g["R"] - g["r"]
        gy = g["l2"] if xi == 2 else g["l1"]
        ax.plot([gx], [gy], marker="*", ms=16, color=CYL, mec="k", ls="", label="the design")
        if res.start is not None:
            sg = res.start.geometry
            ax.plot([sg["l1"] if xi == 2 else sg["R"] - sg["r"]], [sg["l2"] if xi == 2 else sg["l1"]],
                    marker="D", ms=8, color="#33a02c", mec="k", ls="", label="the config's geometry")
        if res.criterion == "arms" and xi == 2:
            lo, hi = ax.get_xlim()
            ax.plot([lo, hi], [best.arms_mm - lo, best.arms_mm - hi], color=CYL, lw=0.8, ls=":",
                    label="l1 + l2 of the design")
            ax.set_xlim(lo, hi)
        if feas.any():
            fig.colorbar(sc, ax=ax, label=unit, shrink=0.8)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title("samples over the parameters" + (" (R, r enter as R - r)" if xi is None else ""))
        ax.legend(fontsize=7, loc="best")

    ax = fig.add_subplot(grid[1, 2])
    ax.axis("off")
    lines = design_summary(res)
    ax.text(0.0, 1.0, "\n".join(_wrap(lines, 74)), va="top", ha="left", family="monospace", fontsize=8)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", format="png")  # (path may be a temporary name)
    plt.close(fig)
    return path


def _wrap(lines: Sequence[str], width: int) -> List[str]:
    import textwrap
    out: List[str] = []
    for ln in lines:
        indent = len(ln) - len(ln.lstrip())
        out.extend(textwrap.wrap(ln, width, subsequent_indent=" " * (indent + 2)) or [""])
    return out


def design_summary(res: DesignResult, config: Optional[str] = None) -> List[str]:
    """The design in a few lines, for the terminal."""
    req, best, v, lim = res.requirement, res.best, res.verification, res.limits
    g = best.geometry
    jr = (f"joints {lim.joint_min[0]:g}..{lim.joint_max[0]:g} deg" if _symmetric(lim)
          else "joints " + ", ".join(f"{a:g}..{b:g}" for a, b in zip(lim.joint_min, lim.joint_max)) + " deg")
    passive = [jr]
    if math.isfinite(lim.swing_limit):
        passive.append(f"swing <= {lim.swing_limit:g}")
    if math.isfinite(lim.elbow_min) or math.isfinite(lim.elbow_max):
        passive.append(f"elbow {lim.elbow_min:g}..{lim.elbow_max:g} deg")
    if lim.min_conditioning:
        passive.append(f"1/cond >= {lim.min_conditioning:g}")
    b = res.bounds
    fixed_r = b.r[0] == b.r[1]
    ev, tm = res.evaluations, res.timing
    out = [f"deltakins design: {req.describe()}",
           f"  criterion {res.criterion}: {CRITERIA[res.criterion]}",
           f"  limits{' (' + config + ')' if config else ''}: {', '.join(passive)}",
           f"  bounds: R {b.R[0]:g}..{b.R[1]:g}, r "
           + (f"{b.r[0]:g} (fixed)" if fixed_r else f"{b.r[0]:g}..{b.r[1]:g}")
           + f", l1 {b.l1[0]:g}..{b.l1[1]:g}, l2 {b.l2[0]:g}..{b.l2[1]:g} mm (searched: R - r, l1, l2)",
           f"  search: {ev.get('global', 0)} coarse + {ev.get('local', 0)} fine + {ev.get('final', 0)} final "
           f"assessments; global {tm.get('global', 0):.1f} s, local {tm.get('local', 0):.1f} s, "
           f"verification {tm.get('verify', 0):.1f} s"]
    unit = {"arms": " mm", "gci": "", "speed": " " + lim.speed_unit}[res.criterion]
    head = "design" if res.feasible else "NO DESIGN MEETS IT; the nearest"
    out.append(f"  {head}: R={g['R']:g} r={g['r']:g} l1={g['l1']:g} l2={g['l2']:g} mm "
               f"(l1 + l2 = {best.arms_mm:g}); {res.criterion} = {res.value:.4g}{unit}")
    if res.start is not None:
        s = res.start
        sv = res.start_verification
        sval = s.value
        if sv is not None and res.criterion != "arms":
            sval = sv.gci if res.criterion == "gci" else sv.min_speed
        out.append(f"  the config's: R={s.geometry['R']:g} r={s.geometry['r']:g} l1={s.geometry['l1']:g} "
                   f"l2={s.geometry['l2']:g} mm: {'meets it' if s.feasible else 'does not meet it'}, "
                   f"{res.criterion} = {sval:.4g}{unit}, the largest "
                   + (f"{req.height_mm:g} mm tall" if req.z_top_mm is None else
                      f"disc all along the cylinder (top at z = {req.z_top_mm:g})")
                   + f" Ø{s.largest_diameter_mm:.1f}")
    if math.isfinite(best.z_bottom_mm):
        out.append(f"  cylinder at z {best.z_bottom_mm:.1f} .. {best.z_top_mm:.1f} mm"
                   + (f": GCI {v.gci:.4f}, speed >= {v.min_speed:.0f} {lim.speed_unit}, 1/cond >= "
                      f"{v.min_conditioning:.3f}" if v else ""))
    if v is not None:
        out.append(f"  verified: {v.points - v.failed:,} of {v.points:,} points on and in it usable "
                   "(inverse_status, passive_angles, condition_number)")
        if v.largest is not None:
            lb = v.largest.limited_by
            out.append(f"    workspace scan ({v.resolution_mm:g} mm): the largest {req.height_mm:g} mm "
                       f"tall is Ø{v.largest.diameter_mm:.1f} mm at z {v.largest.z_bottom_mm:.1f} .. "
                       f"{v.largest.z_top_mm:.1f}" + (f", bounded by {lb.get('side')}" if lb else "")
                       + ("" if v.largest.verified else " (its own boundary NOT verified)"))
    for n in res.notes:
        out.append(f"  note: {n}")
    for m in res.misses if not res.feasible else ():
        out.append(f"  misses: {m}")
    return out


# -- the command --------------------------------------------------------------------------

def design_command(args, default_config) -> int:
    """``deltakins design`` (its parser is in deltakins.cli).  Exit status: 0 a design
    meets the requirement, 1 none within the bounds does, 2 bad input.  The outputs
    (-o, --png, --json) are written to temporary files beside them and renamed when all
    are complete; one naming the config or another output is refused."""
    import json
    import sys

    from ..config import Ini
    from ..files import InputFileError, OutputError, Outputs
    from .scan import GridError

    def err(text: str) -> None:
        print(f"deltakins design: {text}", file=sys.stderr)

    if args.png:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            err("--png needs matplotlib: pip install 'deltakins[viz]'")
            return 2
    try:
        import scipy.optimize  # noqa: F401
    except ImportError:
        err("needs scipy: pip install scipy")
        return 2
    problem = search_problem(args.samples, args.starts, args.local_evals, args.seed,
                             ("--samples", "--starts", "--local-evals", "--seed"))
    if not problem and not (math.isfinite(args.resolution) and args.resolution > 0):
        problem = f"--resolution {args.resolution!r} must be a positive number of mm"
    if problem:
        err(problem)
        return 2
    t0 = time.perf_counter()
    config = args.config or str(default_config())
    name = args.config or "configs/sim.ini (embedded)"
    from ..pipeline import machine_robot

    ini = Ini.read(config)
    robot0 = machine_robot(ini)
    limits = Limits.from_ini(ini)
    try:
        limits = _override(limits, args)
        if robot0.frame != "seed":  # the search builds the seed's robots: its joint sign
            limits, robot0 = limits.with_joints_negated(), robot0.with_frame("seed")
        req = Requirement(args.diameter, args.height, args.z_top, args.min_gci, args.min_speed, args.max_arms)
        start = {"R": robot0.R, "r": robot0.r, "l1": robot0.l1, "l2": robot0.l2}
        bounds = parse_bounds(args.bounds, robot0.r, start)
    except ValueError as exc:
        err(str(exc))
        return 2
    nothing, too_fine = requirement_problem(req, bounds)
    if too_fine:
        err(too_fine)
        return 2
    try:
        with Outputs(inputs=[config]) as outputs:
            # refused before the search if one names the config or another output; -o is
            # claimed only if there is a design to write
            files = {flag: outputs.claim(path, flag) for flag, path in
                     (("--png", args.png), ("--json", args.json)) if path}
            if args.output:
                outputs.check(args.output, "-o")
            if nothing:
                outputs.discard()
                for path in (args.output, args.png, args.json):
                    if path:
                        print(f"  {path}: not written (nothing fits)")
                err(f"no geometry within the bounds meets the requirement, {req.describe()}: "
                    f"{nothing}")
                return 1
            if robot0.is_exact:
                print(f"  note: {name} has an exact model ([CHAIN_n]); the design is of the "
                      "nominal robot")
            res = design(limits, req, args.criterion, bounds, lE=robot0.lE, start=start,
                         samples=args.samples, starts=args.starts, max_local=args.local_evals,
                         seed=args.seed, resolution_mm=args.resolution,
                         progress=lambda text: print(f"  {text}"))
            lines = design_summary(res, name)
            written = []
            if args.output:
                if res.feasible:
                    write_ini(outputs.claim(args.output, "-o"), res, config=config)
                    written.append(f"ini {args.output}")
                else:
                    print(f"  {args.output}: not written (no design meets the requirement)")
            if args.png:
                t = time.perf_counter()
                plot_design(res, files["--png"], config_robot=robot0)
                res.timing["png"] = time.perf_counter() - t
                written.append(f"png {args.png}")
            res.timing["command"] = time.perf_counter() - t0
            if args.json:
                with open(files["--json"], "w", encoding="utf-8") as fh:
                    json.dump(design_report(res, config=name), fh, indent=2, allow_nan=False)
                    fh.write("\n")
                written.append(f"json {args.json}")
    except (OutputError, InputFileError) as exc:
        err(str(exc))
        return 2
    except GridError as exc:
        err(f"the verifying scan: --resolution {args.resolution:g}: {exc}")
        return 2
    for line in lines:
        print(line)
    if written:
        print(f"  wrote {', '.join(written)}")
    print(f"  {res.timing['command']:.1f} s in all")
    if not res.feasible:
        g = res.best.geometry
        err(f"no geometry within the bounds meets the requirement, {req.describe()}: the nearest, "
            f"R={g['R']:g} r={g['r']:g} l1={g['l1']:g} l2={g['l2']:g} mm, misses "
            f"{'; '.join(res.misses) or 'it'}")
        return 1
    return 0


def _override(limits: Limits, args) -> Limits:
    kw = {}
    if getattr(args, "joint_range", None):
        lo, hi = _range(args.joint_range, "--joint-range")
        kw.update(joint_min=(lo,) * 3, joint_max=(hi,) * 3)
    if getattr(args, "elbow_range", None):
        lo, hi = _range(args.elbow_range, "--elbow-range")
        kw.update(elbow_min=lo, elbow_max=hi)
    if getattr(args, "swing_limit", None) is not None:
        if args.swing_limit <= 0:
            raise ValueError("--swing-limit must be positive")
        kw["swing_limit"] = args.swing_limit
    if getattr(args, "min_conditioning", None) is not None:
        if not 0.0 <= args.min_conditioning <= 1.0:
            raise ValueError("--min-conditioning must be in [0, 1] (it is 1/cond(J))")
        kw["min_conditioning"] = args.min_conditioning
    return replace(limits, **kw) if kw else limits


def _range(text: str, what: str) -> Tuple[float, float]:
    lo_s, colon, hi_s = text.partition(":")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise ValueError(f"{what} {text!r}: expected MIN:MAX in degrees") from None
    if not colon or not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"{what} {text!r}: expected MIN:MAX in degrees with MIN <= MAX")
    return lo, hi
