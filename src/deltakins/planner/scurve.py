"""Jerk-limited motion ([TRAJ]PLANNER_TYPE = 1): the time-optimal profile of a chain
under the velocity and acceleration limits (topp.py), made jerk-limited by a moving
average of its path position over T = k servo periods.

Why a moving average: it changes the path position s(t) only, never the path, so
blends stay within their tolerance and a chain still ends exactly where the program
says (the average of k samples held at the end is the end).  Its speed and
acceleration are averages of the profile's, so they keep its limits; its jerk is
(a(t) - a(t - T)) / T, so it is at most J wherever the profile's acceleration changes
by at most J T within any T.  A trapezoid whose accelerations are at most A = J T and
whose acceleration and deceleration are apart by a cruise of at least T meets that,
and its average is then the time-optimal jerk-limited motion of a straight move
(ruckig's, to the grid: the 7-phase S-curve is such a trapezoid averaged over A/J).
So the profile is planned with a cruise of at least T at every peak of its speed
(the cap found here: the highest whose plateau lasts T) and at every dip, and then
averaged; the joints' and the tool's jerk are then verified sample by sample, and
where one is over its limit the speed there is capped lower and the chain planned
again (a bounded number of times, else the move is refused).
"""
from __future__ import annotations

import math
from typing import Iterator, List, Optional, Sequence, Tuple

import numpy as np

from .topp import MotionLimits

#: samples a chain ends with at rest once its average has settled: with the last, three
#: samples at the end point, so that the jerk into whatever follows is its own alone
SETTLE = 2
#: rounds of capping where a sample is over a jerk limit, before the move is refused
MAX_ROUNDS = 12
#: how much longer than its first plan a chain's lowerings may make it, before the move
#: is refused
MAX_SLOWING = 4.0
#: how much a round lowers the speed (squared) where a limit is passed
CAP_FACTOR = 0.8


def window(limits: MotionLimits, period: float) -> int:
    """k, the moving average's length in servo periods: T = k period >= A / J for
    every coordinate whose jerk and acceleration are both limited (an acceleration
    step of A is then at most J once averaged)."""
    ratios = []
    if math.isfinite(limits.linear_jerk) and math.isfinite(limits.linear_acceleration):
        ratios.append(limits.linear_acceleration / limits.linear_jerk)
    for jerks, accels in ((limits.joint_jerk, limits.joint_acceleration),
                          (limits.axis_jerk, limits.axis_acceleration)):
        if jerks is None or accels is None:
            continue
        for j, a in zip(jerks, accels):
            if math.isfinite(j) and math.isfinite(a):
                ratios.append(a / j)
    if not ratios:
        return 1
    return max(1, int(math.ceil(max(ratios) / period - 1e-9)))


def _crossing(s: np.ndarray, x: np.ndarray, i: int, j: int, level: float) -> float:
    """Where x, linear between grid points i and j (adjacent), reaches level."""
    if x[j] == x[i]:
        return float(s[i])
    f = (level - x[i]) / (x[j] - x[i])
    return float(s[i] + min(max(f, 0.0), 1.0) * (s[j] - s[i]))


def _region(s: np.ndarray, x: np.ndarray, p: int, level: float) -> Tuple[float, float]:
    """The stretch around grid point p where x >= level (x is linear between points)."""
    lo = p
    while lo > 0 and x[lo - 1] >= level:
        lo -= 1
    hi = p
    while hi + 1 < len(x) and x[hi + 1] >= level:
        hi += 1
    left = _crossing(s, x, lo - 1, lo, level) if lo > 0 else float(s[0])
    right = _crossing(s, x, hi, hi + 1, level) if hi + 1 < len(x) else float(s[-1])
    return left, right


def _extrema(x: np.ndarray, peaks: bool):
    """(first, last) grid points of each peak (``peaks``) or dip of x above 0 (a stop
    is no dip): a point or a flat top or bottom over several, whose neighbours on both
    sides are lower (a peak) or higher (a dip)."""
    n, i = len(x), 1
    while i < n - 1:
        j = i
        while j + 1 < n and x[j + 1] == x[i]:
            j += 1
        if j + 1 >= n:
            return
        before, after = x[i - 1] - x[i], x[j + 1] - x[j]
        if x[i] > 0 and ((before < 0 and after < 0) if peaks else (before > 0 and after > 0)):
            yield i, j
        i = j + 1


def cut_peaks(s: np.ndarray, x: np.ndarray, T: float,
              carried: bool = False) -> Tuple[np.ndarray, np.ndarray]:
    """(s, x) with every peak of the speed that has no cruise of T cut flat at the
    highest level whose stretch above it lasts T at that speed: the profile's own
    acceleration up to it and deceleration after it, a plateau between (the cut's ends
    new grid points, exactly where the profile reaches the level).  ``carried``: the
    speed at s[0] is the previous window's and stays (a cut reaching back to it is
    not made: the speed would jump there)."""
    done = 0.0  # the peaks before this position are cut already
    for _ in range(len(s)):
        found = next(((i, j) for i, j in _extrema(x, peaks=True)
                      if s[i] >= done and s[j] - s[i] < math.sqrt(x[i]) * T), None)
        if found is None:
            break
        i, j = found
        lo_c, hi_c = 0.0, float(x[i])
        for _ in range(60):  # the highest level whose plateau lasts T
            c = 0.5 * (lo_c + hi_c)
            a, b = _region(s, x, i, c)
            if b - a >= math.sqrt(c) * T:
                lo_c = c
            else:
                hi_c = c
        if not lo_c > 0.0:  # (no plateau fits: left to the verification, which lowers it)
            done = float(s[j]) + 1e-300
            continue
        a, b = _region(s, x, i, lo_c)
        done = b
        if carried and a <= s[0]:
            continue
        left, right = s < a, s > b
        s, x = (np.concatenate([s[left], [a, b], s[right]]),
                np.concatenate([x[left], [lo_c, lo_c], x[right]]))
    return s, x


def dip_caps(s: np.ndarray, x: np.ndarray, T: float) -> List[tuple]:
    """(from s, to s, cap on x) holding every dip of the speed for T about it (two
    grid steps more: a cap binds at grid points)."""
    caps = []
    n = len(s)
    for i, j in _extrema(x, peaks=False):
        margin = float(s[min(j + 1, n - 1)] - s[max(i - 1, 0)])
        half = 0.5 * (math.sqrt(x[i]) * T + margin)
        if s[j] - s[i] < math.sqrt(x[i]) * T:
            caps.append((float(s[i]) - half, float(s[j]) + half, float(x[i])))
    return caps


#: the share of a jerk limit the path's own rate of curvature may take at speed (the
#: rest is the profile's: its acceleration changing, and acceleration at speed in a curve)
GEOMETRIC_SHARE = 0.5


def geometric_caps(s: np.ndarray, ddtheta: np.ndarray, ddpoint: np.ndarray,
                   limits: MotionLimits) -> np.ndarray:
    """The largest x = (ds/dt)^2 at each grid point at which the jerk the path makes
    at constant speed, |d3 q/ds3| (ds/dt)^3 (a curve whose curvature changes, a joint
    whose rate does), keeps within GEOMETRIC_SHARE of every jerk limit: d3/ds3 from
    the second derivatives' differences between grid points (the larger of the two
    intervals' at each point; none across a junction, where the path is G2)."""
    n = len(s)
    caps = np.full(n, np.inf)
    if n < 2:
        return caps
    ds = np.diff(s)
    ok = ds > 0

    def third(dd: np.ndarray) -> np.ndarray:
        d3 = np.zeros((n - 1,) + dd.shape[1:])
        d3[ok] = (dd[1:][ok] - dd[:-1][ok]) / ds[ok].reshape((-1,) + (1,) * (dd.ndim - 1))
        per = np.zeros((n,) + dd.shape[1:])
        per[:-1] = np.abs(d3)
        per[1:] = np.maximum(per[1:], np.abs(d3))
        return per

    pairs = []
    if math.isfinite(limits.linear_jerk):
        pairs.append((np.linalg.norm(third(ddpoint[:, :3]), axis=1), limits.linear_jerk))
    w = ddtheta.shape[1]
    if limits.joint_jerk is not None:
        d3 = third(ddtheta)
        for j, lim in enumerate(list(limits.joint_jerk)[:w]):
            if math.isfinite(lim):
                pairs.append((d3[:, j], lim))
    for d3, lim in pairs:
        with np.errstate(divide="ignore"):
            caps = np.minimum(caps, np.where(d3 > 0, (GEOMETRIC_SHARE * lim / d3) ** (2.0 / 3.0),
                                             np.inf))
    return caps


def apply_caps(s: np.ndarray, x_max: np.ndarray, caps) -> np.ndarray:
    """x_max with each (from, to, cap) applied on the grid points from..to."""
    out = x_max.copy()
    for a, b, c in caps:
        sel = (s >= a) & (s <= b)
        out[sel] = np.minimum(out[sel], c)
    return out


class Smoother:
    """The moving average of the path position over k samples, across the blocks of a
    chain and across the look-ahead windows that hand a chain on mid-motion: the last
    k - 1 positions and the pieces they lie on are carried from one window to the next."""

    def __init__(self, k: int):
        self.k = k
        self.reset()

    def reset(self) -> None:
        """At rest: the positions held are the start of whatever comes next."""
        self.pieces: list = []     # the pieces before the current window's, still reached
        self.offset = 0.0          # their length: the current window's s = 0 is there
        self.held: Optional[np.ndarray] = None  # the last k - 1 unfiltered positions
        self.marks: list = []      # [position, event]: events due where the tool gets there
        self.tail: Optional[tuple] = None  # (points, joints): the last 3 samples made

    def copy(self) -> "Smoother":
        """The same state, to try a plan on without changing this one."""
        other = Smoother(self.k)
        other.pieces, other.offset = list(self.pieces), self.offset
        other.held = None if self.held is None else self.held.copy()
        other.marks = [list(m) for m in self.marks]
        other.tail = self.tail
        return other

    def filter(self, pos: np.ndarray) -> np.ndarray:
        """The averaged positions (in the window's coordinates plus offset) of the next
        unfiltered positions ``pos`` (window coordinates)."""
        k = self.k
        full = pos + self.offset
        if k == 1:
            return full
        # from rest the machine held the window's start (s = 0) before it
        held = self.held if self.held is not None else np.full(k - 1, self.offset)
        both = np.concatenate([held, full])
        self.held = both[len(both) - (k - 1):]
        # (a sum of k terms a sample, not a running sum: no rounding grows with length)
        return np.convolve(both, np.full(k, 1.0 / k), mode="valid")

    def hand_on(self, committed: list, length: float) -> None:
        """The window ends mid-motion at ``length`` along its pieces ``committed``: the
        next window's s = 0 is there."""
        self.pieces = self.pieces + committed
        self.offset = self.offset + length
        # keep only the pieces the held positions can still reach
        low = float(self.held.min()) if self.held is not None and len(self.held) else self.offset
        ends = np.cumsum([p.length for p in self.pieces])
        keep = int(np.searchsorted(ends, low, side="right"))
        drop = float(ends[keep - 1]) if keep > 0 else 0.0
        self.pieces = self.pieces[keep:]
        self.offset -= drop
        if self.held is not None:
            self.held = self.held - drop
        for mark in self.marks:
            mark[0] -= drop


def jerk_ratios(dt: float, points: np.ndarray, joints: np.ndarray, limits: MotionLimits,
                margin_v: float = 1.0, margin_a: float = 1.0) -> np.ndarray:
    """Per sample (from the fourth), the worst of jerk / limit over the joints, the
    tool (|d3 p/dt3| of x y z) and the axes, and of speed and acceleration / limit
    over the joints (by the finite differences the check uses): > 1 where a limit is
    passed."""
    n = len(points)
    out = np.zeros(n)
    if n < 2:
        return out
    th = np.concatenate((joints[:, :3], points[:, 3:]), axis=1)
    w = th.shape[1]
    vmax = np.asarray(limits.joint_velocity, float)[:w]
    amax = np.asarray(limits.joint_acceleration, float)[:w]
    v = np.diff(th, axis=0) / dt
    out[1:] = np.max(np.abs(v) / (vmax * margin_v), axis=1)
    if n >= 3:
        a = np.diff(v, axis=0) / dt
        out[2:] = np.maximum(out[2:], np.max(np.abs(a) / (amax * margin_a), axis=1))
    if n >= 4:
        j = np.diff(a, axis=0) / dt
        if limits.joint_jerk is not None:
            jj = np.asarray(limits.joint_jerk, float)[:w]
            out[3:] = np.maximum(out[3:], np.max(np.abs(j) / jj, axis=1))
        if math.isfinite(limits.linear_jerk):
            jp = np.diff(points[:, :3], n=3, axis=0) / dt ** 3
            out[3:] = np.maximum(out[3:], np.linalg.norm(jp, axis=1) / limits.linear_jerk)
        if limits.axis_jerk is not None:
            ja = np.asarray(limits.axis_jerk, float)[:points.shape[1]]
            jx = np.abs(np.diff(points[:, :len(ja)], n=3, axis=0)) / dt ** 3
            out[3:] = np.maximum(out[3:], np.max(jx / ja, axis=1))
    return out


def over(ratios: np.ndarray, tolerance: float = 1e-9) -> np.ndarray:
    """The samples over a limit."""
    return np.flatnonzero(ratios > 1.0 + tolerance)


def lowered(s: np.ndarray, x: np.ndarray, x_max: np.ndarray, where: Sequence[tuple],
            reach: float) -> np.ndarray:
    """x_max lowered within ``reach`` of each path position where a limit is passed
    (``where``: (position, ratio to the limit)): to CAP_FACTOR of the profile x there,
    or lower by ratio^(2/3) (a jerk that grows with the cube of the speed)."""
    out = x_max.copy()
    for w, ratio in where:
        sel = (s >= w - reach) & (s <= w + reach)
        factor = min(CAP_FACTOR, ratio ** (-2.0 / 3.0))
        out[sel] = np.minimum(out[sel], factor * x[sel])
    return out


# -- a chain, planned jerk-limited ---------------------------------------------------------

def plan_chain(pl, pieces: list, commit: Optional[int], marks) -> Iterator:
    """Planner._plan_chain under jerk limits (``pl`` the Planner, see the module doc):
    the chain's profile with a plateau at every peak and dip, averaged, verified sample
    by sample, capped lower where a limit is passed and planned again; then its blocks,
    the events at the samples where the averaged tool reaches them."""
    from .trajectory import Block, Chain, PlanError

    chain = Chain(pieces)
    s, cons, lengths, (ddtheta, ddpoint) = pl._constraints(chain, pieces)
    cons.x_max = np.minimum(cons.x_max, geometric_caps(s, ddtheta, ddpoint, pl.limits))
    sm: Smoother = pl.smoother
    period = pl.period
    rests = commit is None or commit >= len(pieces)
    s_end = float(s[-1]) if rests else float(chain.starts[commit])
    start_time = pl.time
    fresh = pl.carry == 0.0 and sm.held is None  # from rest: its own window length
    x_max = cons.x_max
    if fresh and rests and len(pieces) == 1:
        # a single move from rest to rest: its best trade of acceleration for jerk
        sigma, k = _best_scale(pl, chain, pieces, s, cons, x_max, s_end)
    else:
        sigma, k = 1.0, window(pl.limits, period) if fresh else sm.k
    if fresh:
        sm.k = k
    first_time = None
    for attempt in range(MAX_ROUNDS + 1):
        sp, xp, x_max = _shaped(pl, chain, pieces, s, cons, x_max, sigma, k * period)
        sp, xp = _with_point(sp, xp, s_end)  # (a cut may have taken the hand-over's point)
        end = int(np.searchsorted(sp, s_end, side="right"))
        se, xe = sp[:end], xp[:end]
        t = _times(pieces, se, xe)
        first_time = float(t[-1]) if first_time is None else first_time
        bad = _passed(pl, chain, pieces, se, xe, t, rests, start_time, sm.copy())
        if not bad:
            break
        # (lowerings are local: one that slows the whole chain several times over has
        # found no way to keep the limits, and each round's samples grow with it)
        if attempt == MAX_ROUNDS or float(t[-1]) > MAX_SLOWING * first_time + 1.0:
            where = pieces[int(chain.locate(np.array([min(max(bad[0][0], 0.0), se[-1])]))[0])]
            raise PlanError(where.source, "the move cannot keep to the jerk limits "
                                          "([JOINT_n]MAX_JERK, [TRAJ]MAX_LINEAR_JERK, "
                                          f"[AXIS_L]MAX_JERK) within {MAX_ROUNDS} local lowerings "
                                          f"of its speed, nor {MAX_SLOWING:g} times its time",
                             "plan")
        reach = 2.0 * math.sqrt(float(np.max(xe))) * k * period + 2.0 * pl.spacing
        x_max = lowered(s, np.interp(s, sp, xp), x_max, bad, reach)
        x_max[0] = max(x_max[0], pl.carry)  # (the speed carried in is the window's start)
    k = sm.k
    t_end = t.copy()
    if rests and k > 1:  # the average settles k - 1 samples after the profile, then holds
        t_end[-1] += (k - 1 + SETTLE) * period
    pl._within_time(chain, pieces, se, t_end)
    for mark_k, event in marks:
        where = chain.starts[mark_k] if mark_k < len(pieces) else se[-1]
        sm.marks.append([sm.offset + float(where), event])
    first_sample = (math.floor(start_time / period + 1e-9) + 1) * period
    last_time = None
    for times, S, pts, th, lines, files, first, last in _samples(pl, chain, pieces, se, xe, t,
                                                                 rests, start_time, sm):
        _time_marks(pl, sm, times, S, first_sample)
        _led(pl, chain, se, sm, pts, th)
        last_time = float(times[-1])
        yield Block(times, pts, th, lines, files, pl._due(last_time), continued=not first,
                    continues=not last)
    pl.carry = float(xe[-1])
    pl.position = chain.at(se[-1:])[0]
    if rests:
        pl.time = last_time if last_time is not None else start_time + float(t[-1])
        sm.reset()
    else:
        pl.time = start_time + float(t[-1])
        sm.hand_on(pieces[:commit], s_end)


def _with_point(s: np.ndarray, x: np.ndarray, at: float) -> Tuple[np.ndarray, np.ndarray]:
    """(s, x) with a grid point at ``at`` (x is linear between grid points: exact)."""
    k = int(np.searchsorted(s, at))
    if k < len(s) and s[k] == at:
        return s, x
    return np.insert(s, k, at), np.insert(x, k, np.interp(at, s, x))


def _shaped(pl, chain, pieces, s, cons, x_max, sigma: float, T: float):
    """(s, x, the caps planned under): the profile with its accelerations scaled by
    sigma, every dip held for T (planned again: the profile must slow before it) and
    every peak cut flat for T (cut_peaks)."""
    from .topp import Constraints

    carried = pl.carry > 0.0
    scaled = cons.c * sigma
    for _ in range(MAX_ROUNDS):
        x = pl._timed(chain, pieces, s, Constraints(cons.a, cons.b, scaled, x_max))
        caps = [c for c in dip_caps(s, x, T)
                if not (carried and c[0] <= s[0])]  # (the carried speed is kept as it is)
        if not caps:
            break
        x_max = apply_caps(s, x_max, caps)
    sp, xp = cut_peaks(s, x, T, carried)
    return sp, xp, x_max


def _best_scale(pl, chain, pieces, s, cons, x_max, s_end) -> Tuple[float, int]:
    """(sigma, k) of a chain from rest to rest: the scale of its accelerations and
    its window (T = sigma A / J) that make it shortest.  A short move is fastest at
    less than its acceleration limit: jerk-limited, it never has time to reach it
    (the 7-phase profile's own trade, which ruckig makes)."""
    period = pl.period
    k_full = window(pl.limits, period)

    def total(log_sigma: float) -> float:
        sigma = math.exp(log_sigma)
        k = max(1, int(math.ceil(k_full * sigma - 1e-9)))
        sp, xp, _ = _shaped(pl, chain, pieces, s, cons, x_max, sigma, k * period)
        end = int(np.searchsorted(sp, s_end, side="right"))
        try:
            return float(_times(pieces, sp[:end], xp[:end])[-1]) + (k - 1) * period
        except Exception:  # noqa: BLE001 - an untimeable scale is simply not the best
            return math.inf

    if k_full <= 1:
        return 1.0, 1
    lo, hi = math.log(1.0 / k_full), 0.0
    best = (total(hi), hi)
    g = (math.sqrt(5) - 1) / 2
    a, b = hi - g * (hi - lo), lo + g * (hi - lo)
    fa, fb = total(a), total(b)
    for _ in range(14):
        if fa < fb:
            hi, b, fb = b, a, fa
            a = hi - g * (hi - lo)
            fa = total(a)
        else:
            lo, a, fa = a, b, fb
            b = lo + g * (hi - lo)
            fb = total(b)
    for f, at in ((fa, a), (fb, b)):
        if f < best[0]:
            best = (f, at)
    sigma = math.exp(best[1])
    return sigma, max(1, int(math.ceil(k_full * sigma - 1e-9)))


def _times(pieces, s, x):
    from .topp import duration
    from .trajectory import PlanError

    try:
        return duration(s, x)
    except ValueError as exc:
        raise PlanError(pieces[0].source, f"the move cannot be timed: {exc}") from None


def _samples(pl, chain, pieces, s, x, t, rests, start_time, sm: Smoother):
    """(times, averaged position, points, joints, lines, files, first, last) of each
    block: the profile's samples averaged, with k - 1 more at rest where the average
    settles on the end (exactly the end point)."""
    from .trajectory import Chain

    k = sm.k
    reach = Chain(sm.pieces + pieces)
    lines_of = np.array([p.source.line for p in reach.pieces], dtype=np.int64)
    files_of = np.array([p.source.file for p in reach.pieces], dtype=object)
    for times, pos, first, last in pl._grid(s, x, t, rests, start_time):
        if last and rests and k > 1:
            extra = np.arange(1, SETTLE + k, dtype=np.int64)
            times = np.concatenate([times, times[-1] + extra * pl.period])
            pos = np.concatenate([pos, np.full(len(extra), s[-1])])
        S = sm.filter(pos)
        owners = reach.locate(S)
        pts = reach.at(S, owners)
        if last and rests:
            held = min(SETTLE + 1, len(S))
            S[-held:] = sm.offset + float(s[-1])
            pts[-held:] = chain.at(s[-1:])[0]  # the program's end point, exactly
        th = pl.robot.inverse(pts)
        yield times, S, pts, th, lines_of[owners], files_of[owners].tolist(), first, last


def _passed(pl, chain, pieces, s, x, t, rests, start_time, sm: Smoother) -> List[tuple]:
    """(where, by how much): the path positions (window coordinates) at which the
    averaged samples pass a limit, and their ratio to it; empty where none does."""
    bad: List[tuple] = []
    for times, S, pts, th, _, _, first, last in _samples(pl, chain, pieces, s, x, t, rests,
                                                         start_time, sm):
        P, J = _led(pl, chain, s, sm, pts, th)
        ratios = jerk_ratios(pl.period, P, J, pl.limits, margin_v=1.02, margin_a=1.05)[3:]
        for n in over(ratios):
            bad.append((float(S[n]) - sm.offset, float(ratios[n])))
    return bad


def _led(pl, chain, s, sm: Smoother, pts, th):
    """(points, joints): a block's samples led in by the three before them (from rest:
    the chain's start, held), the smoother keeping the last three for the next."""
    if sm.tail is None:
        p0 = chain.at(s[:1])
        sm.tail = (np.repeat(p0, 3, axis=0), np.repeat(pl.robot.inverse(p0), 3, axis=0))
    P, J = np.concatenate([sm.tail[0], pts]), np.concatenate([sm.tail[1], th])
    sm.tail = (P[-3:], J[-3:])
    return P, J


def _time_marks(pl, sm: Smoother, times, S, first_sample: float) -> None:
    """The events whose position the averaged tool reaches in this block: timed at the
    sample that gets there."""
    keep = []
    for mark in sm.marks:
        where, event = mark
        idx = int(np.searchsorted(S, where - 1e-9 * max(1.0, abs(where))))
        if idx < len(S):
            event.time = max(float(times[idx]), first_sample)
            pl._timed_events.append(event)
        else:
            keep.append(mark)
    sm.marks = keep
    pl._timed_events.sort(key=lambda e: e.time)
