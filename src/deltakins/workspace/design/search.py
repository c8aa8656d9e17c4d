"""The search (:func:`design`): a coarse Sobol sample of the bounds, COBYLA on fine
assessments from the best few, the design rounded and verified (grown a little where
the verification fails), and the config's own geometry as the one to beat."""
from __future__ import annotations

import math
import time
from dataclasses import field
from typing import Callable, Dict, List, Mapping, Optional, Tuple

import numpy as np

from ...kinematics import DEFAULT_GEOMETRY, Delta
from ..grid import WorkspaceLimits
from ...records import record
from .assessment import MARGIN_GCI, MARGIN_MM, MARGIN_SPEED, Assessment, _objective, _robot, assess
from .problem import (CRITERIA, GEOMETRY, Bounds, Requirement, parse_bounds, requirement_problem,
                      search_problem)
from .verification import Verification, verify

#: the step (mm) the design's lengths are rounded to before its verification
ROUND_MM = 0.1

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
    limits: WorkspaceLimits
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


def design(limits: WorkspaceLimits, req: Requirement, criterion: str = "arms", bounds: Optional[Bounds] = None, *,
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
