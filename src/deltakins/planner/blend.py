"""Corner blends: where two moves meet at an angle under G64, the corner is cut by a
curve tangent to both, as LinuxCNC's planner cuts it (its blend arcs) wherever it blends.

* line into line: a circular arc tangent to both lines (LinuxCNC's blend arc), as large
  as the tolerance P allows: it passes the corner at P at most;
* any corner with an arc in it (line-arc, arc-line, arc-arc, helices, every plane): a
  cubic curve tangent to both pieces, shaped like a circular arc (its inner control
  points at ``c / (3 cos^2(phi/4))`` from the ends, c the chord, phi the turn), shrunk
  until it passes the corner, and keeps to the programmed path, within P;

each taking at most half of either piece (and at most 45 degrees of an arc), so that the
pieces keep their own course between the corners.  G64 without P (or P0) blends as
large as that allows.  The extra axes (A, and B C U V W where the machine has them) run
through a blend as cubics in arc length that meet both pieces' rates (deg/mm, mm/mm) at
its ends, so their joints' speeds have no jump, and keep within P of their programmed
course there (LinuxCNC's tolerance holds every axis it blends).  The blends' own limits are the planner's: it plans them as
pieces of the chain, under the joints' velocity and acceleration limits.
A junction the tool passes straight on (turning less than TANGENT) needs no blend unless
an extra axis changes its rate there; one that turns back by more than REVERSAL
(LinuxCNC: within 2 degrees of straight back) cannot be blended and stops, as does one
with a move of the extra axes alone.  (A rapid meeting a feed move is blended here, the blend at the feed
move's speed; LinuxCNC stops there: "can't blend between rapid and feed motions".)
"""
from __future__ import annotations

import math
from typing import Optional, Tuple, Union

import numpy as np

from .path import Arc, Line, Source, norm, path_key, remember, with_source

TANGENT = 1e-3                    # rad: junctions turning less than this need no blend
REVERSAL = math.radians(178.0)    # rad: a sharper turn cannot be blended (LinuxCNC's 2 deg)
ARC_SHARE = math.pi / 4           # rad: the most of an arc a blend takes
A_RATE_MATCH = 1e-9               # deg/mm: extra-axis rates this close need no blend at a tangent
SAFETY = 0.97                     # the blends' search aims this far inside the tolerance
CURVATURE_MATCH = 1e-9            # 1/mm: curvatures this close need no smooth blend
# the quintic blend's speed at its ends, in chords: its curvature then rises and falls
# the least sharply for the corner it may cut (measured, the jerk-limited Adept cycle
# at G64 P1: least time near 1.6; 1.0 takes 13 % longer, 0.7 55 %, 2.5 6 %)
QUINTIC_SPEED = 1.6

Move = Union[Line, Arc]

_GAUSS: list = []


def _gauss_legendre() -> tuple:
    """The 16-point Gauss-Legendre nodes and weights on [0, 1], made at the first cubic
    (np.polynomial, 4 ms of imports, is not needed by a program of lines alone)."""
    if not _GAUSS:
        x, w = np.polynomial.legendre.leggauss(16)
        _GAUSS.append((0.5 * (x + 1.0), 0.5 * w))
    return _GAUSS[0]


class Circle:
    """x y z of a circular arc by arc length: from ``centre + radius * u``, turning
    towards ``v`` (the unit tangent at its start) through ``angle`` rad."""

    def __init__(self, centre: np.ndarray, u: np.ndarray, v: np.ndarray, radius: float,
                 angle: float):
        self.centre, self.u, self.v, self.radius, self.angle = centre, u, v, radius, angle
        self.length = radius * angle

    def xyz(self, s: np.ndarray) -> np.ndarray:
        phi = np.asarray(s, dtype=float)[..., None] / self.radius
        return self.centre + self.radius * (np.cos(phi) * self.u + np.sin(phi) * self.v)


class Cubic:
    """x y z of a cubic Bezier curve by arc length: s -> u by Newton's method on its
    Gauss-Legendre length, so that the planner sees |dp/ds| = 1 (and past its ends the
    cubic goes on, as the derivatives' finite differences need)."""

    def __init__(self, controls: np.ndarray):
        self.c = np.asarray(controls, dtype=float)  # (4, 3): P0, C1, C2, P3
        self.length = float(self._length(np.array([1.0]))[0])

    def _point(self, u):
        u = np.asarray(u)[..., None]
        w = 1.0 - u
        c = self.c
        return w ** 3 * c[0] + 3 * w * w * u * c[1] + 3 * w * u * u * c[2] + u ** 3 * c[3]

    def _speed(self, u):
        u = np.asarray(u)[..., None]
        w = 1.0 - u
        c = self.c
        d = 3 * w * w * (c[1] - c[0]) + 6 * w * u * (c[2] - c[1]) + 3 * u * u * (c[3] - c[2])
        return np.linalg.norm(d, axis=-1)

    def _length(self, u):
        u = np.asarray(u, dtype=float)
        nodes, weights = _gauss_legendre()
        return u * (self._speed(u[..., None] * nodes) @ weights)

    def xyz(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        u = s / self.length
        for _ in range(8):
            u = u - (self._length(u) - s) / np.maximum(self._speed(u), 1e-12)
        return self._point(u)


class Quintic(Cubic):
    """x y z of a quintic Bezier curve by arc length (as Cubic): the blend of the jerk-
    limited planner, whose curvature at each end is the piece's it joins there (a
    circular blend's or a cubic's curvature jumps at its ends, and so would the tool's
    acceleration: a jerk no speed but a crawl keeps within a limit)."""

    # Bernstein to power basis: p(u) = sum_i (TO_POWER @ controls)[i] u^i
    _TO_POWER = np.array([[1, 0, 0, 0, 0, 0], [-5, 5, 0, 0, 0, 0], [10, -20, 10, 0, 0, 0],
                          [-10, 30, -30, 10, 0, 0], [5, -20, 30, -20, 5, 0],
                          [-1, 5, -10, 10, -5, 1]], dtype=float)

    def __init__(self, controls: np.ndarray):
        self.c = np.asarray(controls, dtype=float)  # (6, 3)
        # (its power-basis coefficients, and its derivative's: Horner's rule evaluates
        # them where the arc length's Newton steps need them, many times a blend)
        self._p = self._TO_POWER @ self.c
        self._d = self._p[1:] * np.arange(1.0, 6.0)[:, None]
        self.length = float(self._length(np.array([1.0]))[0])
        # the arc length at a table of u: a first guess for xyz's Newton steps close
        # enough that three of them give what Cubic's eight from s / length do
        self._u = np.linspace(0.0, 1.0, 65)
        self._s = self._length(self._u)

    def xyz(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        inside = np.interp(s, self._s, self._u)
        u = np.where((s >= 0.0) & (s <= self.length), inside, s / self.length)
        for _ in range(3):
            u = u - (self._length(u) - s) / np.maximum(self._speed(u), 1e-12)
        return self._point(u)

    @staticmethod
    def _horner(coefficients: np.ndarray, u) -> np.ndarray:
        u = np.asarray(u, dtype=float)[..., None]
        out = np.broadcast_to(coefficients[-1], u.shape[:-1] + (3,)).copy()
        for c in coefficients[-2::-1]:
            out *= u
            out += c
        return out

    def _point(self, u):
        return self._horner(self._p, u)

    def _speed(self, u):
        d = self._horner(self._d, u)
        return np.sqrt(np.einsum("...i,...i->...", d, d))


class Blend:
    """A corner blend as a piece of a chain: ``curve`` (a Circle, a Cubic or a Quintic)
    for x y z, each extra axis a cubic in arc length from ``a0`` at rate ``rate0`` (per
    mm) to ``a1`` at ``rate1`` (arrays, one entry an extra axis), a quintic with no
    second derivative at its ends where the curve is a Quintic (the jerk-limited
    planner's: no step in the axes' acceleration either).  ``turn``: how far its
    tangent turns (rad), for the planner's grid."""

    def __init__(self, curve, a0, a1, rate0, rate1, turn: float,
                 feed: float, rapid: bool, source: Source):
        self.curve, self.turn, self.feed, self.rapid, self.source = curve, turn, feed, rapid, source
        self.smooth = isinstance(curve, Quintic)
        self.length = curve.length
        a0, a1, rate0, rate1 = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (a0, a1, rate0, rate1))
        self._a = (a0, a1, rate0 * self.length, rate1 * self.length)
        self.start, self.end = self.at(0.0), self.at(self.length)
        # its joints' rates change along it faster than a line's or an arc's do: a cubic's
        # curvature varies, and an extra axis runs a cubic unless it moves at one rate
        linear = bool(np.all(np.abs(rate0 - rate1) <= A_RATE_MATCH) and np.all(np.abs(
            (a1 - a0) - rate0 * self.length) <= A_RATE_MATCH * max(self.length, 1.0)))
        self.varying = isinstance(curve, Cubic) or not linear  # (a Quintic is a Cubic)

    def at(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=float)
        t = (s / self.length)[..., None]
        a0, a1, m0, m1 = self._a
        t2, t3 = t * t, t * t * t
        if self.smooth:  # the quintic Hermite basis, no second derivative at the ends
            t4, t5 = t3 * t, t3 * t2
            rise = 10 * t3 - 15 * t4 + 6 * t5
            a = ((1 - rise) * a0 + (t - 6 * t3 + 8 * t4 - 3 * t5) * m0 + rise * a1
                 + (-4 * t3 + 7 * t4 - 3 * t5) * m1)
        else:
            a = ((2 * t3 - 3 * t2 + 1) * a0 + (t3 - 2 * t2 + t) * m0 + (3 * t2 - 2 * t3) * a1
                 + (t3 - t2) * m1)
        return np.concatenate([self.curve.xyz(s), a], axis=-1)


# -- the pieces' own geometry ------------------------------------------------------

def xyz_length(move: Move) -> float:
    if isinstance(move, Line):
        with np.errstate(over="ignore"):  # ends 1e300 mm apart: inf, refused by the planner
            return norm((move.end - move.start)[:3])
    return move.length


def velocity(move: Move, s: float) -> np.ndarray:
    """d point / ds (x y z unit, and the extra axes' rates per mm) of a line or an arc
    at s."""
    if isinstance(move, Line):
        return (move.end - move.start) / move.length
    frac = s / move.length
    u, v = move._frame()
    angle = frac * move.sweep
    radius = move.r0 + frac * (move.r1 - move.r0)
    radial = math.cos(angle) * u + math.sin(angle) * v
    tangential = -math.sin(angle) * u + math.cos(angle) * v
    d = ((move.r1 - move.r0) * radial + radius * move.sweep * tangential
         + move.axial * move.normal) / move.length
    return np.concatenate([d, (move.end[3:] - move.start[3:]) / move.length])


def curvature(move: Move, s: float) -> np.ndarray:
    """d2 (x y z) / ds2 of a line or an arc at s: its curvature vector (0 on a line)."""
    if isinstance(move, Line):
        return np.zeros(3)
    h = 1e-5 * max(move.length, 1e-9)
    return (velocity(move, s + h)[:3] - velocity(move, s - h)[:3]) / (2 * h)


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return math.acos(max(-1.0, min(1.0, float(np.dot(_unit(a), _unit(b))))))


def trim(move: Move, keep_start: bool, cut: float) -> Move:
    """The move without its last (keep_start) or first ``cut`` millimetres."""
    if isinstance(move, Line):
        point = move.at(move.length - cut if keep_start else cut)
        if keep_start:
            return Line(move.start, point, move.rapid, move.feed, move.source)
        return Line(point, move.end, move.rapid, move.feed, move.source)
    f = cut / move.length
    if keep_start:
        k = 1.0 - f
        return Arc(move.start, move.at(move.length - cut), move.center, move.normal,
                   k * move.sweep, move.r0, move.r0 + k * (move.r1 - move.r0),
                   k * move.axial, move.feed, move.source)
    return Arc(move.at(cut), move.end, move.center + f * move.axial * move.normal,
               move.normal, (1 - f) * move.sweep, move.r0 + f * (move.r1 - move.r0),
               move.r1, (1 - f) * move.axial, move.feed, move.source)


# -- corners -----------------------------------------------------------------------

Corner = Tuple[Move, Optional[Blend], Move]


def corner(prev: Move, item: Move, tolerance: float,
           cuts: Optional[dict] = None, smooth: bool = False) -> Optional[Corner]:
    """How ``prev`` (its end as it stands) joins ``item``: (prev trimmed, the blend,
    item trimmed); (prev, None, item) where no blend is needed; None where the machine
    must stop between them.  ``tolerance``: G64 P (mm, 0 for none).  ``cuts``: the
    blends' sizes found so far, by the corner's paths (a corner the program repeats
    is searched once; see _shrunk), and the corners joined (by both moves' paths,
    rapids and feeds, and the tolerance: a corner the program repeats is joined once,
    its pieces given again at the moves' own lines).  ``smooth``: the jerk-limited
    planner's blends, curvature-continuous (_quintic_of), at every corner and at a
    tangent junction whose curvature jumps."""
    if cuts is None:
        return _corner(prev, item, tolerance, cuts, smooth)
    key = ("corner", path_key(prev), prev.rapid, prev.feed, path_key(item), item.rapid,
           item.feed, tolerance, smooth)
    found = cuts.get(key, cuts)
    if found is cuts:
        found = _corner(prev, item, tolerance, cuts, smooth)
        remember(cuts, key, found, MAX_CUTS)
        return found
    if found is None:
        return None
    first, blend, second = found
    if blend is None:
        return prev, None, item
    return (with_source(first, prev.source), with_source(blend, item.source),
            with_source(second, item.source))


def _corner(prev: Move, item: Move, tolerance: float,
            cuts: Optional[dict] = None, smooth: bool = False) -> Optional[Corner]:
    if xyz_length(prev) == 0.0 or xyz_length(item) == 0.0:
        return None
    v1, v2 = velocity(prev, prev.length), velocity(item, 0.0)
    turn = _angle(v1[:3], v2[:3])
    if turn > REVERSAL:
        return None
    if turn < TANGENT and np.all(np.abs(v1[3:] - v2[3:]) <= A_RATE_MATCH) and not (
            smooth and np.linalg.norm(curvature(prev, prev.length) - curvature(item, 0.0))
            > CURVATURE_MATCH):
        return prev, None, item
    if smooth:
        return _shrunk(prev, item, min(_reach(prev), _reach(item)), tolerance,
                       lambda d: _quintic_of(prev, item, d), cuts=cuts)
    if isinstance(prev, Line) and isinstance(item, Line) and turn >= TANGENT:
        return _circular(prev, item, turn, tolerance, cuts)
    return _cubic(prev, item, tolerance, cuts)


def _feed(prev: Move, item: Move) -> float:
    # no faster than either move: a rapid counts as unbounded here, the planner caps it
    # at the traverse speed
    return min(math.inf if prev.rapid else prev.feed, math.inf if item.rapid else item.feed)


def _circular(l1: Line, l2: Line, turn: float, tolerance: float,
              cuts: Optional[dict] = None) -> Optional[Corner]:
    """LinuxCNC's blend arc between two lines: its distance from the corner,
    radius (1/cos(turn/2) - 1), at most P."""
    half = math.tan(turn / 2)
    cut = 0.5 * min(xyz_length(l1), xyz_length(l2))
    if tolerance > 0:
        cut = min(cut, half * tolerance / (1.0 / math.cos(turn / 2) - 1.0))
    # (the arc's distance from the corner is exact: only the extra axes are measured)
    return _shrunk(l1, l2, cut, tolerance, lambda d: _circle_of(l1, l2, turn, d), xyz=False,
                   cuts=cuts)


def _circle_of(l1: Line, l2: Line, turn: float, cut: float) -> Blend:
    radius = cut / math.tan(turn / 2)
    d1, d2 = _unit((l1.end - l1.start)[:3]), _unit((l2.end - l2.start)[:3])
    p1, p2 = l1.at(l1.length - cut), l2.at(cut)
    centre = l1.end[:3] + _unit(d2 - d1) * radius / math.cos(turn / 2)
    circle = Circle(centre, _unit(p1[:3] - centre), d1, radius, turn)
    return Blend(circle, p1[3:], p2[3:], velocity(l1, 0.0)[3:], velocity(l2, 0.0)[3:], turn,
                 _feed(l1, l2), l1.rapid and l2.rapid, l2.source)


def _reach(move: Move) -> float:
    """The most of ``move`` one blend may take (mm along it)."""
    if isinstance(move, Arc) and move.sweep > 0:
        return move.length * min(0.5, ARC_SHARE / move.sweep)
    return 0.5 * move.length


def _cubic(prev: Move, item: Move, tolerance: float,
           cuts: Optional[dict] = None) -> Optional[Corner]:
    return _shrunk(prev, item, min(_reach(prev), _reach(item)), tolerance,
                   lambda d: _cubic_of(prev, item, d), cuts=cuts)


#: corners whose blend size is kept (``cuts``) at most
MAX_CUTS = 4096


def _shrunk(prev: Move, item: Move, d: float, tolerance: float, shape,
            xyz: bool = True, cuts: Optional[dict] = None) -> Optional[Corner]:
    """The blend ``shape(d)`` taking d mm of each piece, shrunk from the given d until
    it keeps within the tolerance (its gap roughly scales with d: a few steps).
    ``cuts``: the d found for each corner searched before (by both paths exactly, the
    tolerance, the d to start from): the search is the same, so is its answer."""
    key = None
    if cuts is not None:
        key = (path_key(prev), path_key(item), d, tolerance, xyz)
        if key in cuts:
            found = cuts[key]
            return None if found is None else (trim(prev, True, found), shape(found),
                                               trim(item, False, found))
    joined = _search(prev, item, d, tolerance, shape, xyz)
    if key is not None:
        remember(cuts, key, None if joined is None else joined[3], MAX_CUTS)
    return None if joined is None else joined[:3]


def _search(prev: Move, item: Move, d: float, tolerance: float, shape, xyz: bool):
    """(prev trimmed, blend, item trimmed, d) of _shrunk's search, or None."""
    for _ in range(60):
        blend = shape(d) if d > 0 else None
        if blend is not None:
            gap = _gap(prev, item, blend, d, xyz) if tolerance > 0 else 0.0
            if gap <= SAFETY * tolerance or tolerance <= 0:
                return trim(prev, True, d), blend, trim(item, False, d), d
            d *= min(0.9, max(0.1, SAFETY * tolerance / gap))
        else:
            d *= 0.5
        if not d > 1e-9:
            break
    return None


def _cubic_of(prev: Move, item: Move, d: float) -> Optional[Blend]:
    s1 = prev.length - d
    p1, p2 = prev.at(s1), item.at(d)
    v1, v2 = velocity(prev, s1), velocity(item, d)
    t1, t2 = _unit(v1[:3]), _unit(v2[:3])
    chord = float(np.linalg.norm((p2 - p1)[:3]))
    phi = _angle(t1, t2)
    if not chord > 0 or phi > REVERSAL:
        return None
    alpha = chord / (3.0 * math.cos(phi / 4) ** 2)
    controls = np.array([p1[:3], p1[:3] + alpha * t1, p2[:3] - alpha * t2, p2[:3]])
    cubic = Cubic(controls)
    if not cubic.length > 0:
        return None
    return Blend(cubic, p1[3:], p2[3:], v1[3:], v2[3:], phi, _feed(prev, item),
                 prev.rapid and item.rapid, item.source)


def _quintic_of(prev: Move, item: Move, d: float) -> Optional[Blend]:
    """The curvature-continuous blend taking d mm of each piece: a quintic whose
    tangent and curvature at each end are the piece's there (its controls: the ends,
    then L/5 along the tangents, then the curvature's L^2/20, L QUINTIC_SPEED chords)."""
    s1 = prev.length - d
    p1, p2 = prev.at(s1), item.at(d)
    v1, v2 = velocity(prev, s1), velocity(item, d)
    t1, t2 = _unit(v1[:3]), _unit(v2[:3])
    k1, k2 = curvature(prev, s1), curvature(item, d)
    chord = float(np.linalg.norm((p2 - p1)[:3]))
    phi = _angle(t1, t2)
    if not chord > 0 or phi > REVERSAL:
        return None
    L = QUINTIC_SPEED * chord
    c0, c5 = p1[:3], p2[:3]
    c1, c4 = c0 + L / 5 * t1, c5 - L / 5 * t2
    c2, c3 = 2 * c1 - c0 + L * L / 20 * k1, 2 * c4 - c5 + L * L / 20 * k2
    quintic = Quintic(np.array([c0, c1, c2, c3, c4, c5]))
    if not quintic.length > 0:
        return None
    return Blend(quintic, p1[3:], p2[3:], v1[3:], v2[3:], max(phi, TANGENT), _feed(prev, item),
                 prev.rapid and item.rapid, item.source)


def _gap(prev: Move, item: Move, blend: Blend, d: float, xyz: bool = True) -> float:
    """How far the blend strays: the largest of its distance from the corner it cuts,
    the farthest of its points from the programmed path there (mm), and how far an
    extra axis strays from its programmed course (deg, mm: P holds them too, as
    LinuxCNC's tolerance holds every axis it blends)."""
    f = np.linspace(0.0, 1.0, 65)
    ours = blend.at(f * blend.length)
    # the extra axes as programmed at the same share of the way through the corner
    along = (f * 2 * d)[:, None]
    rate1, rate2 = velocity(prev, prev.length)[3:], velocity(item, 0.0)[3:]
    programmed = np.where(along <= d, prev.end[3:] - rate1 * (d - along),
                          prev.end[3:] + rate2 * (along - d))
    gap = float(np.abs(ours[:, 3:] - programmed).max())
    if xyz:
        reach1, reach2 = min(prev.length, 1.5 * d), min(item.length, 1.5 * d)
        path = np.concatenate([prev.at(np.linspace(prev.length - reach1, prev.length, 96)),
                               item.at(np.linspace(0.0, reach2, 96))])[:, :3]
        from_corner = float(distance_to_polyline(prev.end[None, :3], ours[:, :3])[0])
        gap = max(gap, from_corner, float(distance_to_polyline(ours[:, :3], path).max()))
    return gap


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """The distance (M,) of each point (M, 3) to a polyline (K, 3)."""
    a, b = polyline[:-1], polyline[1:]
    ab = b - a
    length2 = np.einsum("ij,ij->i", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(length2 > 0, np.einsum("mkj,kj->mk", ap, ab) / length2, 0.0)
    t = np.clip(t, 0.0, 1.0)
    nearest = a[None, :, :] + t[..., None] * ab[None, :, :]
    return np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1)
