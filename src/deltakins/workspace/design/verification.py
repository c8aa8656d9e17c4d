"""The independent check of a design (:func:`verify`): the required cylinder's points
by the kinematics' own functions, its GCI and speed on a regular grid, and the largest
cylinder that tall on a workspace scan."""
from __future__ import annotations

import math
import time
from dataclasses import field
from typing import List, Mapping, Optional, Tuple

import numpy as np

from ..cylinder import Cylinder, largest_cylinder, usable_by_kinematics, why_not_usable
from ..grid import COARSEST, WorkspaceLimits, WorkspaceScan, evaluate, scan
from ...records import record
from .assessment import _quiet, _robot
from .problem import Requirement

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


def verify(geometry: Mapping[str, float], limits: WorkspaceLimits, req: Requirement, z_bottom_mm: float, *,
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
