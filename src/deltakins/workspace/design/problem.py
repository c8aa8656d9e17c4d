"""What ``deltakins design`` is asked: the required cylinder and its further constraints
(:class:`Requirement`), the bounds of the geometry searched (:class:`Bounds`,
:func:`parse_bounds`), the criteria, and the checks that refuse a requirement or a
search's sizes before any search."""
from __future__ import annotations

import math
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from ...kinematics import DEFAULT_GEOMETRY
from ... import limits as resource
from ...records import record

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
