"""One geometry against the requirement (:func:`assess`): the usable disc's radius
along the axis from rays, the GCI and speed over discs of points, each constraint's
slack, at the cylinder's best place along z (see the package doc)."""
from __future__ import annotations

import math
import time
from dataclasses import field
from typing import Dict, List, Mapping, Optional, Tuple

import numpy as np

from ...kinematics import Delta
from ..grid import WorkspaceLimits, evaluate, ray_exit
from ...records import record
from .problem import CRITERIA, GEOMETRY, Requirement

#: per fidelity: z step and ray step as fractions of L = l1 + l2, direction step (deg),
#: bisection tolerance (mm), points across a disc's radius, points on its rim
FIDELITY = {
    "coarse": dict(dz=1 / 90, dphi=5.0, step=1 / 90, tol=0.5, across=5, rim=24),
    "fine": dict(dz=1 / 600, dphi=2.0, step=1 / 180, tol=0.01, across=9, rim=48),
}

#: what the fine phase asks beyond the requirement, so that the design survives the
#: verification: mm on the radius, GCI, relative speed
MARGIN_MM, MARGIN_GCI, MARGIN_SPEED = 0.5, 0.002, 0.002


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


def _symmetric(limits: WorkspaceLimits) -> bool:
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


def _profile(robot: Delta, limits: WorkspaceLimits, zs: np.ndarray, dphi: float, step: float, tol: float,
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


def _heights(robot: Delta, limits: WorkspaceLimits, req: Requirement, dz_target: float) -> Tuple[np.ndarray, int]:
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


def assess(geometry: Mapping[str, float], limits: WorkspaceLimits, req: Requirement, criterion: str = "arms", *,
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
