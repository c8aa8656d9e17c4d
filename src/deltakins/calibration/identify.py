"""The identification problem: the model's tool position, its analytic Jacobian with
respect to the parameters, and the nonlinear least-squares fit.

The tool point x of joint angles theta solves the three chain constraints (seed eq. 14)

    g_i(x, q) = |x + lE z + p_i - E_i(theta_i)|^2 - l2_i^2 = 0,
    E_i = b_i + l1_i (cos(theta_i + delta_i) e1_i + sin(theta_i + delta_i) e2_i),

so by the implicit function theorem dx/dq = -(dg/dx)^-1 dg/dq, with dg/dx = 2 J_x (row
i the forearm vector f_i = x + lE z + p_i - E_i) and dg_i/dq = 2 f_i . d(p_i - E_i)/dq
- 2 l2_i dl2_i/dq: analytic, without differentiating the closed-form FK.  x itself is
the C forward kinematics (:meth:`Delta.forward`).  Everything is vectorised over the
poses with numpy.
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..kinematics import Delta
from . import params as P
from ..records import record

_DEG = math.pi / 180.0


@record
class Geometry:
    """The chain vectors of q, (3, 3) each (row i: chain i), and per-chain scalars (3,)."""

    b: np.ndarray       # actuated joint
    e1: np.ndarray      # arm direction at zero
    e2: np.ndarray      # direction the elbow rises
    de1_dpsi: np.ndarray
    de2_dpsi: np.ndarray
    de2_dtau: np.ndarray
    rb_dir: np.ndarray  # d b / d base_radius
    rb_tan: np.ndarray  # d b / d base_angle (per rad)
    p: np.ndarray       # platform joint in {P}
    rp_dir: np.ndarray
    rp_tan: np.ndarray
    l1: np.ndarray
    l2: np.ndarray
    offset: np.ndarray  # deg


def geometry(q) -> Geometry:
    """The vectors of the model (as csrc/kins/dk_model.c builds them) and their derivatives."""
    c = np.asarray(q, dtype=float).reshape(3, P.PER_CHAIN)
    f = {name: c[:, k] for k, name in enumerate(P.FIELDS)}
    gb = np.radians(f["base_angle"])
    psi = np.radians(f["base_angle"] + f["axis_yaw"])
    tau = np.radians(f["axis_tilt"])
    gp = np.radians(f["platform_angle"])
    cg, sg, cp, sp, ct, st = np.cos(gb), np.sin(gb), np.cos(psi), np.sin(psi), np.cos(tau), np.sin(tau)
    z = np.zeros(3)
    rb, rp = f["base_radius"], f["platform_radius"]
    return Geometry(
        b=np.column_stack([rb * cg, rb * sg, f["base_height"]]),
        e1=np.column_stack([cp, sp, z]),
        e2=np.column_stack([sp * st, -cp * st, ct]),
        de1_dpsi=np.column_stack([-sp, cp, z]),
        de2_dpsi=np.column_stack([cp * st, sp * st, z]),
        de2_dtau=np.column_stack([sp * ct, -cp * ct, -st]),
        rb_dir=np.column_stack([cg, sg, z]),
        rb_tan=np.column_stack([-rb * sg, rb * cg, z]),
        p=np.column_stack([rp * np.cos(gp), rp * np.sin(gp), f["platform_height"]]),
        rp_dir=np.column_stack([np.cos(gp), np.sin(gp), z]),
        rp_tan=np.column_stack([-rp * np.sin(gp), rp * np.cos(gp), z]),
        l1=f["l1"], l2=f["l2"], offset=f["theta_offset"])


def predict(q, theta: np.ndarray, like: Delta) -> np.ndarray:
    """Tool points (N, 3) of joint angles theta (N, 3, deg) through the exact model q
    (the C forward kinematics); NaN rows where the model cannot be assembled."""
    return P.robot(q, like).forward(np.ascontiguousarray(theta, dtype=float))


def jacobian(q, theta: np.ndarray, x: np.ndarray, lE: float) -> np.ndarray:
    """dx/dq (N, 3, 33) at joint angles theta (N, 3, deg) and the model's tool points
    x (N, 3) (those of :func:`predict`), mm per parameter unit (mm or deg)."""
    g = geometry(q)
    theta = np.asarray(theta, dtype=float)
    x = np.asarray(x, dtype=float)
    n = theta.shape[0]
    phi = np.radians(theta + g.offset)                      # (N, 3)
    cph, sph = np.cos(phi)[..., None], np.sin(phi)[..., None]
    u = cph * g.e1 + sph * g.e2                             # (N, 3 chains, 3)
    du_dphi = -sph * g.e1 + cph * g.e2
    du_dpsi = cph * g.de1_dpsi + sph * g.de2_dpsi
    du_dtau = sph * g.de2_dtau
    l1 = g.l1[:, None]
    elbow = g.b + l1 * u
    platform = x + np.array([0.0, 0.0, lE])
    f = platform[:, None, :] + g.p - elbow                  # (N, 3 chains, 3): rows of J_x
    # d v_i / d q for v_i = p_i - E_i, per chain field, (N, 3 chains, 3 coords)
    dv = np.empty((P.PER_CHAIN, n, 3, 3))
    ix = P.INDEX
    dv[ix["base_radius"]] = -g.rb_dir
    dv[ix["base_angle"]] = -_DEG * (g.rb_tan + l1 * du_dpsi)
    dv[ix["base_height"]] = -np.array([0.0, 0.0, 1.0])
    dv[ix["axis_yaw"]] = -_DEG * l1 * du_dpsi
    dv[ix["axis_tilt"]] = -_DEG * l1 * du_dtau
    dv[ix["theta_offset"]] = -_DEG * l1 * du_dphi
    dv[ix["l1"]] = -u
    dv[ix["l2"]] = 0.0
    dv[ix["platform_radius"]] = g.rp_dir
    dv[ix["platform_angle"]] = _DEG * g.rp_tan
    dv[ix["platform_height"]] = np.array([0.0, 0.0, 1.0])
    # D[n, i, (i, field)] = f_i . dv_i/dq - l2_i dl2_i/dq (half of dg_i/dq)
    dg = np.einsum("nic,knic->nik", f, dv)                  # (N, 3 chains, 11)
    dg[:, :, ix["l2"]] = -g.l2
    # dx/dq = -J_x^-1 D, D block-diagonal by chain: chain i's columns are column i of
    # J_x^-1 times chain i's row of dg
    inv = np.linalg.inv(f)                                  # (N, 3, 3)
    out = -inv[:, :, :, None] * dg[:, None, :, :]           # (N, 3 coords, 3 chains, 11)
    return out.reshape(n, 3, P.N_PARAMS)


def jacobian_fd(q, theta: np.ndarray, like: Delta, step: float = 1e-6) -> np.ndarray:
    """dx/dq by central differences of :func:`predict` (for tests and the benchmark)."""
    q = np.asarray(q, dtype=float)
    cols = []
    for k in range(P.N_PARAMS):
        h = step * max(1.0, abs(q[k]))
        dq = np.zeros_like(q)
        dq[k] = h
        cols.append((predict(q + dq, theta, like) - predict(q - dq, theta, like)) / (2 * h))
    return np.stack(cols, axis=-1)


@record
class Fit:
    """The least-squares fit of the parameters to the measured poses."""
    q: np.ndarray             # (33,) the estimate (fixed entries at their start values)
    free: np.ndarray          # (33,) bool
    x: np.ndarray             # (N, 3) the model's tool points at the estimate
    residual: np.ndarray      # (N, 3) model - measured, mm
    J: np.ndarray             # (3N, n_free) d residual / d q_free, native units
    nfev: int                 # model evaluations (forward kinematics of all poses),
    #                           finite-difference ones included
    njev: int                 # analytic Jacobian evaluations
    status: int
    message: str


#: what the model reports for a pose it cannot assemble, mm: the fit steps back from it
_UNASSEMBLED = 1e3


def fit(theta: np.ndarray, measured: np.ndarray, start: np.ndarray, free: np.ndarray,
        like: Delta, *, jac: str = "analytic", tol: float = 1e-12,
        max_nfev: Optional[int] = None) -> Fit:
    """Least-squares estimate of the free parameters: minimise
    sum |x_model(theta_k; q) - measured_k|^2 from ``start`` (scipy's Levenberg-Marquardt,
    MINPACK), in the scaled parameters of :func:`params.scales`.  ``jac``: "analytic"
    (the implicit-function Jacobian) or "2-point" (finite differences, for reference)."""
    from scipy.optimize import least_squares

    theta = np.ascontiguousarray(theta, dtype=float)
    measured = np.asarray(measured, dtype=float)
    start = np.asarray(start, dtype=float)
    free = np.asarray(free, dtype=bool)
    scale = P.scales(start)[free]
    lE = like.lE
    cache = {}
    count = [0]

    def q_of(z):
        q = start.copy()
        q[free] = start[free] + z * scale
        return q

    def model(z):
        key = z.tobytes()
        if key not in cache:
            cache.clear()
            count[0] += 1
            try:
                x = predict(q_of(z), theta, like)
            except ValueError:  # a parameter beyond what the model accepts
                x = np.full_like(measured, np.nan)
            cache[key] = x
        return cache[key]

    def residual(z):
        r = model(z) - measured
        return np.where(np.isnan(r), _UNASSEMBLED, r).ravel()

    def jacobian_scaled(z):
        x = model(z)
        J = jacobian(q_of(z), theta, np.nan_to_num(x), lE)[:, :, free] * scale
        J[np.isnan(x).any(axis=1)] = 0.0
        return J.reshape(-1, free.sum())

    z0 = np.zeros(int(free.sum()))
    kw = dict(method="lm", xtol=tol, ftol=tol, gtol=tol, x_scale=1.0)
    if max_nfev is not None:
        kw["max_nfev"] = max_nfev
    sol = least_squares(residual, z0, jac=jacobian_scaled if jac == "analytic" else jac, **kw)
    q = q_of(sol.x)
    x = predict(q, theta, like)
    J = jacobian(q, theta, np.nan_to_num(x), lE)[:, :, free].reshape(-1, free.sum())
    return Fit(q, free, x, x - measured, J, count[0] + 1, int(sol.njev or 0),
               int(sol.status), str(sol.message))
