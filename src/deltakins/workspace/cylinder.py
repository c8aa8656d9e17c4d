"""The largest regular workspace: the biggest upright cylinder on the z axis inside the
usable workspace, the figure industrial deltas are specified by (e.g. Ø1130 x 250 mm).

1. On the grid, exactly: per z slice the largest centred disc is bounded by the node
   nearest the axis that is not usable (its distance, minus half a voxel, is the
   slice's disc radius); over all ranges of slices the cylinder of the largest volume
   (or, with ``height``, the largest radius of a cylinder at least that tall).
2. Refined on the continuous kinematics: a disc at height z is usable if and only if
   every ray from the axis leaves the usable set no nearer than its radius, so the
   disc radius r(z) is the least, over the directions, of the distance at which the
   ray leaves it.  That distance is found in C (csrc/workspace/dk_workspace.c,
   dk_ws_ray_exit): from 2 voxels inside the grid's disc (the grid is trusted there:
   no hole in the usable set is thinner than a voxel) outwards in half-voxel steps,
   then bisected to ``tol`` (1e-5 mm); 360 directions (36 first, whose least exit
   bounds how far the others are followed), the least one refined to 1/16 of their
   spacing.  r(z) is sampled every half slice, then every 0.25 mm near the ends and
   the narrowest point of the grid's best cylinder; the best cylinder on those
   samples then has its ends (and, for the largest volume, the trade between radius
   and height) settled by golden-section searches to 1e-3 mm.  The result is pulled
   in by ``tol`` on every face, so that its boundary is inside on every sampled ray.
   The volume is flat near its optimum (a millimetre of height traded for radius
   changes it by about 1e-5), so the largest-volume cylinder's diameter and height
   are settled to about 0.1 mm, its volume to 1e-5.
3. Verified: points on its side, its top and bottom discs and inside it are checked
   with the kinematics' own functions (Delta.inverse_status, passive_angles,
   condition_number: the code ``deltakins check`` uses); should any fail, the
   cylinder is shrunk until none does.
"""
from __future__ import annotations

import math
from dataclasses import asdict, field
from typing import Dict, Optional, Tuple

import numpy as np

from ..kinematics import Delta
from .grid import (WorkspaceLimits, WorkspaceScan,
                   ray_exit)
from ..records import record

__all__ = ["Cylinder", "largest_cylinder", "usable_by_kinematics", "why_not_usable"]


@record(frozen=True)
class Cylinder:
    """An upright cylinder on the z axis (mm)."""

    diameter_mm: float
    height_mm: float
    z_top_mm: float
    z_bottom_mm: float
    criterion: str = "largest volume"
    refined: bool = True
    grid: Dict[str, float] = field(default_factory=dict)   # the grid's cylinder
    limited_by: Dict[str, str] = field(default_factory=dict)  # side, top, bottom
    verified_points: int = 0
    verified: bool = False

    @property
    def radius_mm(self) -> float:
        return 0.5 * self.diameter_mm

    @property
    def volume_mm3(self) -> float:
        return math.pi * self.radius_mm ** 2 * self.height_mm

    @property
    def z_mid_mm(self) -> float:
        return 0.5 * (self.z_top_mm + self.z_bottom_mm)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["volume_mm3"] = self.volume_mm3
        return d

    def sample(self, n_side: int = 360, dz: float = 2.0, step: float = 5.0,
               n_inside: int = 20000, seed: int = 0) -> np.ndarray:
        """Points (n, 3) on the side (n_side directions every dz mm), on the top and
        bottom discs (a square grid of step mm and their rims) and random inside."""
        r, zb, zt = self.radius_mm, self.z_bottom_mm, self.z_top_mm
        phi = np.linspace(0.0, 2 * np.pi, n_side, endpoint=False)
        zs = np.linspace(zb, zt, max(2, int(math.ceil((zt - zb) / dz)) + 1))
        P, Z = np.meshgrid(phi, zs)
        side = np.stack([r * np.cos(P), r * np.sin(P), Z], axis=-1).reshape(-1, 3)
        g = np.arange(-r, r + step, step)
        X, Y = np.meshgrid(g, g)
        inside = X ** 2 + Y ** 2 <= r * r
        disc = np.stack([X[inside], Y[inside]], axis=-1)
        caps = [np.column_stack([disc, np.full(len(disc), z)]) for z in (zb, zt)]
        rng = np.random.default_rng(seed)
        rr = r * np.sqrt(rng.uniform(0, 1, n_inside))
        aa = rng.uniform(0, 2 * np.pi, n_inside)
        vol = np.column_stack([rr * np.cos(aa), rr * np.sin(aa), rng.uniform(zb, zt, n_inside)])
        return np.concatenate([side, *caps, vol])


def usable_by_kinematics(robot: Delta, limits: WorkspaceLimits, points) -> np.ndarray:
    """Which points are usable, by the kinematics' own functions (not the workspace
    kernel): inverse_status, the joint limits, passive_angles, condition_number."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    theta, status = robot.inverse_status(pts, elbow=limits.elbow)
    ok = status == 0
    th = np.where(ok[:, None], theta, 0.0)
    ok &= np.all((th >= np.array(limits.joint_min)) & (th <= np.array(limits.joint_max)), axis=1)
    good = np.nonzero(ok)[0]
    if len(good):
        swing, elbow = robot.passive_angles(pts[good], elbow=limits.elbow)
        fine = ((np.abs(swing).max(axis=1) <= limits.swing_limit) &
                (elbow.min(axis=1) >= limits.elbow_min) & (elbow.max(axis=1) <= limits.elbow_max))
        if limits.min_conditioning > 0:
            with np.errstate(divide="ignore"):
                fine &= 1.0 / robot.condition_number(pts[good], elbow=limits.elbow) >= limits.min_conditioning
        ok[good] = fine
    return ok


def why_not_usable(robot: Delta, limits: WorkspaceLimits, point) -> str:
    """What a point beyond the usable workspace breaks, in the config's words."""
    p = np.asarray(point, np.float64).reshape(3)
    theta, status = robot.inverse_status(p[None], elbow=limits.elbow)
    if status[0] != 0:
        return "reach (no inverse kinematics)"
    why = []
    for j in range(3):
        if theta[0, j] > limits.joint_max[j]:
            why.append(f"[JOINT_{j}]MAX_LIMIT")
        if theta[0, j] < limits.joint_min[j]:
            why.append(f"[JOINT_{j}]MIN_LIMIT")
    swing, elbow = robot.passive_angles(p[None], elbow=limits.elbow)
    if np.abs(swing).max() > limits.swing_limit:
        why.append(f"[KINS]SWING_LIMIT (chain {int(np.argmax(np.abs(swing)))})")
    if elbow.min() < limits.elbow_min:
        why.append(f"[KINS]ELBOW_MIN (chain {int(np.argmin(elbow))})")
    if elbow.max() > limits.elbow_max:
        why.append(f"[KINS]ELBOW_MAX (chain {int(np.argmax(elbow))})")
    if limits.min_conditioning > 0 and \
            1.0 / robot.condition_number(p[None], elbow=limits.elbow)[0] < limits.min_conditioning:
        why.append("[KINS]MIN_CONDITIONING")
    return ", ".join(why) or "nothing (on the boundary)"


# -- the grid ---------------------------------------------------------------------------

def _grid_radius(ws: WorkspaceScan) -> np.ndarray:
    """Per slice the disc radius on the grid: the nearest unusable node's distance
    minus half a voxel (0 when the axis node itself is not usable)."""
    R = ws.disc_radius_grid()
    box = min(-ws.x[0], ws.x[-1], -ws.y[0], ws.y[-1]) + 0.5 * ws.resolution
    R = np.minimum(R, box)
    return np.maximum(R - 0.5 * ws.resolution, 0.0)


def _best_window(z: np.ndarray, r: np.ndarray, height: Optional[float],
                 slab: float = 0.0) -> Optional[Tuple[int, int, float]]:
    """(a, b, radius) over windows a <= b of samples: the largest volume
    pi radius^2 (z_b - z_a + slab) with radius = min r[a..b] (or, with height, the
    largest radius of a window at least that tall, then the largest volume)."""
    n = len(z)
    best = None
    best_key = (-1.0, -1.0)
    for a in range(n):
        if r[a] <= 0:
            continue
        m = np.minimum.accumulate(r[a:])
        h = z[a:] - z[a] + slab
        vol = np.pi * m ** 2 * h
        if height is None:
            keys = np.where(m > 0, vol, -1.0)
            b = int(np.argmax(keys))
            key = (float(keys[b]), float(m[b]))
        else:
            tall = (h >= height - 1e-9) & (m > 0)
            if not tall.any():
                continue
            b = int(np.argmax(tall))          # the shortest window that is tall enough
            key = (float(m[b]), float(vol[b]))
        if key > best_key:
            best_key, best = key, (a, a + b, float(m[b]))
    return best


# -- the continuous refinement ----------------------------------------------------------

class _Discs:
    """r(z), the radius of the largest usable centred disc at height z, by rays."""

    def __init__(self, ws: WorkspaceScan, angles: int, tol: float):
        self.ws, self.robot, self.limits = ws, ws.robot, ws.limits
        self.tol = tol
        self.step = ws.resolution / 2.0
        self.phi = np.linspace(0.0, 2 * np.pi, angles, endpoint=False)
        self.R = ws.disc_radius_grid()
        self.R = np.where(np.isfinite(self.R), self.R,
                          min(-ws.x[0], ws.x[-1], -ws.y[0], ws.y[-1]))
        self.rays = 0

    def _bracket(self, z: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
        """Per z: the radius the grid vouches for, and one surely beyond r(z)."""
        ws = self.ws
        if len(ws.z) > 1:
            k = np.clip(np.searchsorted(ws.z, z) - 1, 0, len(ws.z) - 2)
        else:
            k = np.zeros(len(z), int)
        lo_k, hi_k = k, np.minimum(k + 1, len(ws.z) - 1)
        inside = (z >= ws.z[0]) & (z <= ws.z[-1])
        Rlo = np.minimum(self.R[lo_k], self.R[hi_k])
        Rhi = np.maximum(self.R[lo_k], self.R[hi_k])
        trust = np.where(inside, np.maximum(Rlo - 2.0 * ws.resolution, 0.0), 0.0)
        cap = np.where(inside, Rhi + 2.0 * ws.resolution, 0.0)
        return trust, cap

    def _exit(self, z: np.ndarray, phi: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Exit distance along rays (z_i, phi_i) from lo_i up to hi_i (inf: beyond hi;
        a ray whose start is out is retried from the axis; 0 if the axis is out)."""
        o = np.column_stack([np.zeros_like(z), np.zeros_like(z), z])
        d = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
        self.rays += len(z)
        e = ray_exit(self.robot, self.limits, o, d, lo, hi, step=self.step, tol=self.tol)
        redo = np.isnan(e) & (lo > 0)
        if redo.any():
            self.rays += int(redo.sum())
            e[redo] = ray_exit(self.robot, self.limits, o[redo], d[redo], 0.0, hi[redo],
                               step=self.step, tol=self.tol)
        return np.where(np.isnan(e), 0.0, e)

    def radius(self, z) -> Tuple[np.ndarray, np.ndarray]:
        """(r(z), the direction of the nearest exit, rad) at heights z."""
        z = np.atleast_1d(np.asarray(z, np.float64))
        nz, na = len(z), len(self.phi)
        trust, cap = self._bracket(z)
        # a tenth of the directions first: their least exit bounds r(z) from above, and
        # the other rays need not be followed beyond it
        few = self.phi[::10]
        e0 = self._exit(np.repeat(z, len(few)), np.tile(few, nz), np.repeat(trust, len(few)),
                        np.repeat(cap, len(few))).reshape(nz, len(few))
        cap = np.minimum(cap, np.where(np.isinf(e0), np.inf, e0).min(axis=1) + self.step)
        Z = np.repeat(z, na)
        P = np.tile(self.phi, nz)
        e = self._exit(Z, P, np.repeat(trust, na), np.repeat(cap, na)).reshape(nz, na)
        e = np.where(np.isinf(e), np.repeat(cap[:, None], na, axis=1), e)
        j = np.argmin(e, axis=1)
        # the least direction refined to 1/16 of the spacing, either side
        dphi = self.phi[1] - self.phi[0] if na > 1 else 2 * np.pi
        sub = np.linspace(-dphi, dphi, 33)
        P2 = (self.phi[j][:, None] + sub[None, :]).reshape(-1)
        Z2 = np.repeat(z, len(sub))
        hi2 = np.repeat(e[np.arange(nz), j] + self.ws.resolution, len(sub))
        e2 = self._exit(Z2, P2, np.repeat(trust, len(sub)), hi2).reshape(nz, len(sub))
        e2 = np.where(np.isinf(e2), np.inf, e2)
        j2 = np.argmin(e2, axis=1)
        r2 = e2[np.arange(nz), j2]
        r1 = e[np.arange(nz), j]
        r = np.minimum(r1, r2)
        best_phi = np.where(r2 < r1, P2.reshape(nz, -1)[np.arange(nz), j2], self.phi[j])
        return r, best_phi

    def holds(self, z: float, radius: float) -> bool:
        """Is the disc of this radius at height z usable (on every ray sampled)?"""
        r, _ = self.radius(np.array([z]))
        return bool(r[0] >= radius)


def _golden(f, lo: float, hi: float, tol: float) -> float:
    """The argmax of a unimodal f on [lo, hi], to tol (golden-section search)."""
    g = (math.sqrt(5.0) - 1.0) / 2.0
    a, b = lo, hi
    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    while b - a > tol:
        if fc >= fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    best = max((f(v), v) for v in (a, b, 0.5 * (a + b)))
    return best[1]


FINE = 0.25  # mm between the samples of r(z) near the cylinder's ends and narrowest point
ZTOL = 1e-3  # mm: the golden-section searches over z stop there


def _refine(ws: WorkspaceScan, height: Optional[float], angles: int, tol: float):
    """(z_bottom, z_top, radius) on the continuous kinematics, and the disc sampler."""
    discs = _Discs(ws, angles, tol)
    dz = ws.resolution
    r_grid = _grid_radius(ws)
    samples: Dict[float, float] = {}

    def sample(zs) -> None:
        new = sorted({round(float(v), 9) for v in np.atleast_1d(zs)} - samples.keys())
        if new:
            r, _ = discs.radius(np.array(new))
            samples.update(zip(new, r.tolist()))

    def r_at(z: float) -> float:
        sample([z])
        return samples[round(z, 9)]

    def best():
        z = np.array(sorted(samples))
        return z, _best_window(z, np.array([samples[v] for v in z]), height)

    # r(z) every half slice where the grid's disc is within reach of its best
    near = np.nonzero(r_grid >= 0.6 * r_grid.max())[0]
    if len(near) == 0:
        return None, discs
    sample(np.arange(ws.z[near[0]] - 2 * dz, ws.z[near[-1]] + 2 * dz + 1e-9, dz / 2.0))
    z, win = best()
    if win is None:
        return None, discs
    a, b, _ = win
    rr = np.array([samples[v] for v in z])
    narrow = a + int(np.argmin(rr[a:b + 1]))
    sample(np.concatenate([np.arange(c - dz, c + dz + 1e-9, FINE) for c in {z[a], z[b], z[narrow]}]))
    z, win = best()
    a, b, _ = win
    z_bot, z_top = float(z[a]), float(z[b])
    rr = np.array([samples[v] for v in z])
    narrow = a + int(np.argmin(rr[a:b + 1]))
    if a < narrow < b:  # the narrowest point inside: its minimum between the samples
        zn = float(z[narrow])
        r_at(_golden(lambda v: -r_at(v), zn - FINE, zn + FINE, ZTOL))

    def least(zb: float, zt: float) -> float:
        inner = [r for v, r in samples.items() if zb < v < zt]
        return min([r_at(zb), r_at(zt)] + inner)

    if height is None:
        def volume(zb: float, zt: float) -> float:
            return math.pi * least(zb, zt) ** 2 * (zt - zb)
        for _ in range(2):
            z_bot = _golden(lambda v, zt=z_top: volume(v, zt), z_bot - FINE, z_bot + FINE, ZTOL)
            z_top = _golden(lambda v, zb=z_bot: volume(zb, v), z_top - FINE, z_top + FINE, ZTOL)
    else:
        # the window found is at least as tall as asked: the best position of that height
        lo, hi = z_bot - FINE, max(z_top - height, z_bot) + FINE
        z0 = _golden(lambda v: least(v, v + height), lo, hi, ZTOL)
        # where the side is a vertical wall (the swing limit is one) the best radius
        # holds over a range of positions: take the middle of that range
        floor = least(z0, z0 + height) - 10.0 * tol
        z_lo, z_hi = min(samples), max(samples) - height

        def holds(v: float) -> bool:
            return z_lo <= v <= z_hi and least(v, v + height) >= floor

        def edge(direction: float) -> float:
            inner = z0
            while holds(inner + direction * dz / 2.0):
                inner += direction * dz / 2.0
            outer = inner + direction * dz / 2.0
            while abs(outer - inner) > ZTOL:
                mid = 0.5 * (inner + outer)
                inner, outer = (mid, outer) if holds(mid) else (inner, mid)
            return inner

        z_bot = 0.5 * (edge(-1.0) + edge(1.0))
        z_top = z_bot + height
    return (z_bot, z_top, least(z_bot, z_top)), discs


def largest_cylinder(ws: WorkspaceScan, *, height: Optional[float] = None, refine: bool = True,
                     verify: bool = True, angles: int = 360, tol: float = 1e-5) -> Optional[Cylinder]:
    """The largest upright cylinder on the z axis inside the usable workspace of a scan.

    ``height`` None: the largest volume; a number (mm): the largest diameter of a
    cylinder that tall.  ``refine=False`` gives the grid's cylinder alone (fast, to
    about a voxel).  None when no usable disc exists (or none that tall)."""
    if height is not None and not (height > 0 and math.isfinite(height)):
        raise ValueError(f"height must be a positive number of mm, not {height!r}")
    r_grid = _grid_radius(ws)
    res = ws.resolution
    win = _best_window(ws.z, r_grid, height, slab=res)
    if win is None:
        return None
    a, b, rad = win
    grid = {"diameter_mm": 2 * rad, "height_mm": float(ws.z[b] - ws.z[a] + res),
            "z_top_mm": float(ws.z[b] + res / 2), "z_bottom_mm": float(ws.z[a] - res / 2)}
    criterion = "largest volume" if height is None else f"largest diameter for a height of {height:g} mm"
    if height is not None:
        extra = grid["height_mm"] - height
        grid["z_bottom_mm"] += extra / 2
        grid["z_top_mm"] = grid["z_bottom_mm"] + height
        grid["height_mm"] = height
    if not refine:
        return Cylinder(grid["diameter_mm"], grid["height_mm"], grid["z_top_mm"], grid["z_bottom_mm"],
                        criterion, False, grid)
    found, discs = _refine(ws, height, angles, tol)
    if found is None:
        return None
    z_bot, z_top, rad = found
    # pull every face in by tol: the boundary is then inside on every sampled ray
    rad -= tol
    if height is None:
        z_bot, z_top = z_bot + tol, z_top - tol
    limited = _limits_of(ws, discs, z_bot, z_top, rad, tol, height)
    cyl = Cylinder(2 * rad, z_top - z_bot, z_top, z_bot, criterion, True, grid, limited)
    if verify:
        cyl = _verified(ws, cyl)
    return cyl


def _limits_of(ws: WorkspaceScan, discs: _Discs, z_bot: float, z_top: float, rad: float,
               tol: float, height: Optional[float]) -> Dict[str, str]:
    """What stops the cylinder growing: at the side's nearest exit, and just beyond
    the top and the bottom, the point that breaks a limit, in the config's words."""
    robot, limits = ws.robot, ws.limits
    out = {}
    zs = np.linspace(z_bot, z_top, 9)
    r, phi = discs.radius(zs)
    k = int(np.argmin(r))
    d = r[k] + 4 * tol
    out["side"] = why_not_usable(robot, limits, [d * math.cos(phi[k]), d * math.sin(phi[k]), zs[k]])
    for face, z in (("top", z_top + 2 * ZTOL), ("bottom", z_bot - 2 * ZTOL)):
        rz, pz = discs.radius(np.array([z]))
        if rz[0] >= rad + tol:
            out[face] = "the height asked for" if height is not None else "the volume's optimum"
            continue
        d = rz[0] + 4 * tol if rz[0] > 0 else 0.0
        out[face] = why_not_usable(robot, limits, [d * math.cos(pz[0]), d * math.sin(pz[0]), z])
    return out


def _verified(ws: WorkspaceScan, cyl: Cylinder, tries: int = 6) -> Cylinder:
    robot, limits = ws.robot, ws.limits
    for _ in range(tries):
        pts = cyl.sample()
        ok = usable_by_kinematics(robot, limits, pts)
        if ok.all():
            return Cylinder(cyl.diameter_mm, cyl.height_mm, cyl.z_top_mm, cyl.z_bottom_mm,
                            cyl.criterion, cyl.refined, cyl.grid, cyl.limited_by, len(pts), True)
        # shrink: 0.01 % of the radius and 0.01 mm off each end
        shrink_r = 1e-4 * cyl.radius_mm
        zt, zb = cyl.z_top_mm - 0.01, cyl.z_bottom_mm + 0.01
        if "height" in cyl.criterion:
            zt, zb = cyl.z_top_mm, cyl.z_bottom_mm
        cyl = Cylinder(cyl.diameter_mm - 2 * shrink_r, zt - zb, zt, zb, cyl.criterion, cyl.refined,
                       cyl.grid, cyl.limited_by)
    return Cylinder(cyl.diameter_mm, cyl.height_mm, cyl.z_top_mm, cyl.z_bottom_mm, cyl.criterion,
                    cyl.refined, cyl.grid, cyl.limited_by, 0, False)
