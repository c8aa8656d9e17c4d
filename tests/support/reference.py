"""An independent numpy implementation of the seed's kinematic model, for the tests.

It shares no code and no algebra with csrc/: the chain frame is built from rotation
matrices, eq. 14 is solved by the tangent half-angle substitution (a quadratic in
tan(theta/2), not atan2/acos), the elbow-out root is picked by its geometric meaning,
and forward kinematics is Newton's method on the three constraint equations.
"""
import numpy as np


def rot_z(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(deg):
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


class RefChain:
    """One chain: base joint b, frame columns (arm at zero, axis, rising), p, l1, l2."""

    def __init__(self, base_radius, base_angle, l1, l2, platform_radius, platform_angle,
                 base_height=0.0, axis_yaw=0.0, axis_tilt=0.0, theta_offset=0.0,
                 platform_height=0.0):
        g = np.radians(base_angle)
        self.b = np.array([base_radius * np.cos(g), base_radius * np.sin(g), base_height])
        frame = rot_z(base_angle + axis_yaw) @ rot_x(axis_tilt)
        self.e1, self.axis, self.e2 = frame[:, 0], frame[:, 1], frame[:, 2]
        h = np.radians(platform_angle)
        self.p = np.array([platform_radius * np.cos(h), platform_radius * np.sin(h),
                           platform_height])
        self.l1, self.l2, self.offset = l1, l2, theta_offset

    def arm(self, theta_deg):
        t = np.radians(np.asarray(theta_deg) + self.offset)[..., None]
        return np.cos(t) * self.e1 + np.sin(t) * self.e2

    def inverse(self, P, elbow_out=True):
        """Commanded joint angle (deg) for platform points P (n, 3); NaN if unreachable."""
        d = P + self.p - self.b
        A = 2 * self.l1 * d @ self.e1
        B = 2 * self.l1 * d @ self.e2
        C = self.l1**2 + np.einsum("ij,ij->i", d, d) - self.l2**2
        # A (1 - t^2) + 2 B t = C (1 + t^2)  ->  (C + A) t^2 - 2 B t + (C - A) = 0
        qa, qb, qc = C + A, -2 * B, C - A
        disc = qb**2 - 4 * qa * qc
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(disc)
            roots = [2 * np.arctan((-qb + sq) / (2 * qa)), 2 * np.arctan((-qb - sq) / (2 * qa))]
        # Elbow out: the arm turned from the joint-to-platform direction towards +theta,
        # i.e. A sin(t) - B cos(t) >= 0 (the elbow outside that line).
        first_is_out = A * np.sin(roots[0]) - B * np.cos(roots[0]) >= 0
        pick = np.where(first_is_out == elbow_out, roots[0], roots[1])
        theta = np.degrees(pick) - self.offset
        theta = (theta + 180.0) % 360.0 - 180.0
        theta[disc < 0] = np.nan
        return theta


class RefDelta:
    def __init__(self, chains, lE=0.0):
        self.chains, self.lE = chains, lE

    @classmethod
    def nominal(cls, R, r, l1, l2, lE=0.0):
        return cls([RefChain(R, 120.0 * i, l1, l2, r, 120.0 * i) for i in range(3)], lE)

    @classmethod
    def from_chains(cls, chains, lE=0.0):
        """From deltakins.Chain objects (or anything with the same attributes)."""
        keys = ("base_radius", "base_angle", "l1", "l2", "platform_radius", "platform_angle",
                "base_height", "axis_yaw", "axis_tilt", "theta_offset", "platform_height")
        return cls([RefChain(**{k: getattr(c, k) for k in keys}) for c in chains], lE)

    def inverse(self, xyz, elbow_out=True):
        P = np.atleast_2d(np.asarray(xyz, float)) + [0.0, 0.0, self.lE]
        theta = np.stack([c.inverse(P, elbow_out) for c in self.chains], axis=1)
        theta[np.isnan(theta).any(axis=1)] = np.nan
        return theta

    def residual(self, P, theta):
        """|P + p_i - elbow_i|^2 - l2_i^2 for each chain (n, 3)."""
        out = []
        for i, c in enumerate(self.chains):
            f = P + c.p - (c.b + c.l1 * c.arm(theta[:, i]))
            out.append(np.einsum("ij,ij->i", f, f) - c.l2**2)
        return np.stack(out, axis=1)

    def forward(self, theta, below=True, iterations=60):
        """Newton's method on the three sphere constraints, from a start far below (or
        above) the elbows so that it converges to the chosen assembly."""
        theta = np.atleast_2d(np.asarray(theta, float))
        elbows = np.stack([c.b + c.l1 * c.arm(theta[:, i]) - c.p
                           for i, c in enumerate(self.chains)], axis=1)
        centre = elbows.mean(axis=1)
        reach = np.mean([c.l2 for c in self.chains])
        P = centre + [0.0, 0.0, -reach if below else reach]
        for _ in range(iterations):
            F = self.residual(P, theta)
            Jm = np.stack([2 * (P - elbows[:, i]) for i in range(3)], axis=1)
            P = P - np.linalg.solve(Jm, F[..., None])[..., 0]
        return P - [0.0, 0.0, self.lE]

    def jacobian_fd(self, theta, h=1e-6):
        """dP/dtheta (mm/rad) by central differences of forward()."""
        theta = np.atleast_2d(np.asarray(theta, float))
        hd = np.degrees(h)
        cols = []
        for j in range(3):
            step = np.zeros(3)
            step[j] = hd
            cols.append((self.forward(theta + step) - self.forward(theta - step)) / (2 * h))
        return np.stack(cols, axis=-1)


def elbow_side(ref, xyz, theta):
    """sin of the angle between each chain's joint-to-platform line and its upper arm,
    positive where the elbow is out (n, 3): the side of the assembly a pose is on."""
    P = np.atleast_2d(xyz) + [0.0, 0.0, ref.lE]
    out = []
    for i, c in enumerate(ref.chains):
        d = P + c.p - c.b
        A, B = d @ c.e1, d @ c.e2
        t = np.radians(theta[:, i] + c.offset)
        out.append((A * np.sin(t) - B * np.cos(t)) / np.hypot(A, B))
    return np.stack(out, axis=1)


# -- obstacles: the check's former numpy form of dk_obstacle.c -------------------------

def _slab(a, d, lo, hi):
    with np.errstate(divide="ignore", invalid="ignore"):
        u, v = (lo - a) / d, (hi - a) / d
    parallel = d == 0
    inside = (a >= lo) & (a <= hi)
    t0 = np.where(parallel, np.where(inside, -np.inf, np.inf), np.minimum(u, v))
    t1 = np.where(parallel, np.where(inside, np.inf, -np.inf), np.maximum(u, v))
    return t0, t1


def segments_hit(kind, lo, hi, a, b, margin):
    """Which segments a -> b (..., 3) come within margin of a box [lo, hi], or of a
    cylinder lo = (cx, cy, z_min), hi = (radius, 0, z_max), in whole-array numpy."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    d = b - a
    if kind == "box":
        t0, t1 = _slab(a, d, np.asarray(lo) - margin, np.asarray(hi) + margin)
        enter, leave = t0.max(axis=-1), t1.min(axis=-1)
        return (enter <= leave) & (leave >= 0.0) & (enter <= 1.0)
    cx, cy, z0 = lo
    radius, _, z1 = hi
    t0, t1 = _slab(a[..., 2:], d[..., 2:], np.array([z0 - margin]), np.array([z1 + margin]))
    enter, leave = np.maximum(t0[..., 0], 0.0), np.minimum(t1[..., 0], 1.0)
    inside_z = enter <= leave
    c = np.array([cx, cy])
    enter, leave = np.where(inside_z, enter, 0.0), np.where(inside_z, leave, 0.0)
    pa = a[..., :2] + enter[..., None] * d[..., :2] - c
    pb = a[..., :2] + leave[..., None] * d[..., :2] - c
    e = pb - pa
    ee = np.einsum("...i,...i->...", e, e)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(ee > 0, np.clip(-np.einsum("...i,...i->...", pa, e) / ee, 0.0, 1.0), 0.0)
    nearest = pa + s[..., None] * e
    return inside_z & (np.hypot(nearest[..., 0], nearest[..., 1]) <= radius + margin)


def worst_rates(t, th, vmax, amax, skip_first, skip_last, v_margin=1.02, a_margin=1.05):
    """The worst joint speed and acceleration of samples th (N, W) at times t, in
    whole-array numpy (the check's former form): for each, (excess, |rate|, sample,
    column), excess |rate| / limit - margin (-inf where there is none)."""
    dt = t[1:] - t[:-1]
    keep = dt > 1e-12
    vel = (th[1:] - th[:-1])[keep] / dt[keep][:, None]
    rows = np.nonzero(keep)[0] + 1  # the sample each speed ends at
    none = (-np.inf, 0.0, -1, -1)

    def worst(rate, limit, margin, samples):
        if rate.size == 0:
            return none
        excess = np.abs(rate) / limit - margin
        k, j = np.unravel_index(np.argmax(excess), excess.shape)
        return float(excess[k, j]), float(abs(rate[k, j])), int(samples[k]), int(j)

    speed = worst(vel, vmax, v_margin, rows)
    if len(vel) <= 2:
        return speed, none
    acc = (vel[1:] - vel[:-1]) / dt[keep][1:, None]
    last = len(acc) - skip_last
    return speed, worst(acc[skip_first:last], amax, a_margin, rows[skip_first:last])
