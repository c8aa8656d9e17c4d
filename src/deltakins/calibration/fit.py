"""From measurements to the exact model: checks of the data, identifiability, the fit,
outliers, uncertainty, cross-validation.

:func:`calibrate` is the whole procedure; :class:`Calibration` what it found (the
report and the output config are made from it).  Data that cannot give a trustworthy
model raise :class:`CalibrationError`; data that give one with reservations produce
``warnings`` (too few or badly spread poses, outliers left out, joints beyond the
config's limits, a fit that leaves much unexplained).
"""
from __future__ import annotations

import math
import time
from dataclasses import field
from typing import Dict, List, Optional, Tuple

import numpy as np

from ..config import Ini
from ..kinematics import Delta
from . import identify
from . import observability as obs
from . import params as P
from .measurements import require_seed_frame
from .measurements import CalibrationError, Measurements
from ..records import record

#: fewer poses than this cannot give the 24 identifiable parameters with any redundancy
MIN_POSES = 12
#: fewer than this get a warning (3 coordinates a pose: 30 poses are ~4 residuals a parameter)
FEW_POSES = 30
#: a condition number of the scaled identification Jacobian beyond this is badly spread data
COND_WARN = 2000.0
#: outliers: a pose whose error exceeds this many robust standard deviations (per coordinate)
OUTLIER_SIGMA = 5.0
#: no measuring system resolves less than this: the floor of the outlier threshold, mm
RESOLUTION = 1e-3
#: more outliers than this fraction of the poses: the data do not fit the model at all
MAX_OUTLIER_FRACTION = 0.2


@record
class Calibration:
    """A calibration's result: the exact model found, from where, and how well determined."""
    robot: Delta                  # the calibrated exact model
    start: Delta                  # the model it started from (the config's)
    q: np.ndarray                 # (33,) estimate
    q_start: np.ndarray           # (33,)
    std: np.ndarray               # (33,) standard errors (0 for the fixed), native units
    free: np.ndarray              # (33,) bool
    merge: obs.Merge              # the fixed parameters and what they are merged into
    structural: obs.Analysis      # SVD of all 33 parameters over well-spread poses
    data: obs.Analysis            # SVD of the free parameters over the data, at the estimate
    observability: Dict[str, float]
    measurements: Measurements    # as read (all rows)
    used: np.ndarray              # (N,) bool: the poses fitted
    residual: np.ndarray          # (N, 3) calibrated model - measured, all rows
    residual_start: np.ndarray    # (N, 3) start model - measured, all rows
    sigma: float                  # noise estimate per coordinate, mm
    uncertainty: float            # RMS standard error of the predicted tool point over
    #                               well-spread poses of the workspace, mm (from the std errors)
    outliers: List[Tuple[int, float]] = field(default_factory=list)  # (row, error mm) left out
    cv: Optional[Dict[str, float]] = None
    warnings: List[str] = field(default_factory=list)
    nfev: int = 0
    seconds: float = 0.0

    @property
    def before(self) -> Tuple[float, float]:
        """(RMS, max) of |start model - measured| over the poses fitted, mm."""
        return _rms_max(self.residual_start[self.used])

    @property
    def after(self) -> Tuple[float, float]:
        """(RMS, max) of |calibrated model - measured| over the poses fitted, mm."""
        return _rms_max(self.residual[self.used])


def _rms_max(r: np.ndarray) -> Tuple[float, float]:
    e = np.linalg.norm(r, axis=1)
    if len(e) == 0:
        return math.nan, math.nan
    return float(np.sqrt(np.mean(e ** 2))), float(e.max())


def design_poses(robot: Delta, n: int = 120, seed: int = 7) -> np.ndarray:
    """Well-spread regular joint vectors of a robot (for the structural analysis)."""
    rng = np.random.default_rng(seed)
    th = rng.uniform(-30.0, 70.0, (4 * n, 3))
    x, status = robot.forward_status(th)
    ok = status == 0
    th, x = th[ok], x[ok]
    cond = robot.condition_number(x)
    th = th[np.isfinite(cond) & (cond < 50.0)]
    return th[:n]


def structure(robot: Delta) -> Tuple[obs.Analysis, obs.Merge, np.ndarray]:
    """The structural identifiability of a robot's exact model from tool positions: the
    SVD over well-spread poses, the parameters to fix (merged), the free mask."""
    q = P.vector(robot.chains)
    th = design_poses(robot)
    x = robot.forward(th)
    J = identify.jacobian(q, th, x, robot.lE)
    scale = P.scales(q)
    an = obs.analyse(J, scale)
    mg = obs.merge(an.null, scale)
    free = np.ones(P.N_PARAMS, bool)
    free[mg.fixed] = False
    return an, mg, free


def _main_parameters(v: np.ndarray, names: List[str], k: int = 4) -> str:
    order = np.argsort(-np.abs(v))
    keep = [names[j] for j in order[:k] if abs(v[j]) > 0.15 * abs(v[order[0]])]
    return ", ".join(keep)


def _robust_sigma(r: np.ndarray) -> float:
    return float(1.4826 * np.median(np.abs(r))) if r.size else 0.0


def calibrate(meas: Measurements, config=None, *, robot: Optional[Delta] = None,
              folds: int = 5, reject_outliers: bool = True,
              outlier_sigma: float = OUTLIER_SIGMA, jac: str = "analytic",
              seed: int = 0) -> Calibration:
    """Identify the exact model from measurements (see the module doc).

    The start model is ``robot``, or the config's (``Delta.from_ini``), or the embedded
    default; its joint limits (``[JOINT_n]``) are checked against the data where a
    config is given.  ``folds``: k-fold cross-validation on held-out poses (0: none).
    ``reject_outliers``: leave out poses whose error is beyond ``outlier_sigma`` robust
    standard deviations, one at a time, refitting (else they are only reported); poses
    whose point is grossly off the start model (beyond max(25 mm, 2 % of l1 + l2)) are
    always left out, with a warning, and most of them being so is an error."""
    t0 = time.perf_counter()
    ini = None
    if config is not None:
        ini = config if isinstance(config, Ini) else Ini.read(config)
    if robot is None:
        from ..pipeline import machine_robot

        robot = machine_robot(ini) if ini is not None else Delta()
    require_seed_frame(robot, getattr(ini, "path", None))
    names = P.names()
    warnings: List[str] = []
    n = len(meas)
    if n < MIN_POSES:
        raise CalibrationError(f"too few poses: {n}, at least {MIN_POSES} needed for the "
                               f"{P.N_PARAMS - 9} identifiable parameters ({FEW_POSES} or more "
                               "spread over the workspace recommended: deltakins calibrate "
                               "--plan N)", meas.path)
    if ini is not None:
        _check_limits(meas, ini, warnings)
    q0 = P.vector(robot.chains)
    x0, status = robot.forward_status(meas.joints)
    bad = np.flatnonzero(status != 0)
    if len(bad):
        rows = ", ".join(str(int(meas.lines[k])) for k in bad[:5])
        more = f" and {len(bad) - 5} more" if len(bad) > 5 else ""
        s = "s" if len(bad) > 1 else ""
        raise CalibrationError(f"{len(bad)} row{s} (line{s} {rows}{more}) have joint angles the "
                               f"robot cannot be assembled at (first: {_fmt(meas.joints[bad[0]])} "
                               "deg): unreachable poses, or columns in the wrong order or unit",
                               meas.path, int(meas.lines[bad[0]]))
    r0 = x0 - meas.points
    e0 = np.linalg.norm(r0, axis=1)
    gross = max(25.0, 0.02 * (robot.l1 + robot.l2))
    far = e0 > gross
    if far.sum() > MAX_OUTLIER_FRACTION * n:
        raise CalibrationError(f"{int(far.sum())} of {n} measured points are more than {gross:.0f} mm "
                               f"from where the model puts their joint angles (median "
                               f"{np.median(e0):.1f} mm): columns in the wrong order, units other "
                               "than deg and mm, or points not in the robot's base frame",
                               meas.path)
    used = ~far
    outliers: List[Tuple[int, float]] = [(int(k), float(e0[k])) for k in np.flatnonzero(far)]

    # structural identifiability (the model's), then the data's
    structural, mg, free = structure(robot)
    scale = P.scales(q0)
    Jd = identify.jacobian(q0, meas.joints[used], x0[used], robot.lE)[:, :, free]
    data0 = obs.analyse(Jd, scale[free])
    free_names = [names[j] for j in np.flatnonzero(free)]
    if data0.rank < free.sum():
        weak = "; ".join(_main_parameters(data0.Vt[k], free_names)
                         for k in range(data0.rank, free.sum()))
        raise CalibrationError(
            f"the poses cannot pin the model down: {int(used.sum())} poses leave "
            f"{int(free.sum()) - data0.rank} combination(s) of the parameters undetermined "
            f"(mostly {weak}): measure more poses, spread over the workspace "
            "(deltakins calibrate --plan N chooses them)", meas.path)

    # the fit, leaving out outliers one at a time
    q = q0
    nfev = 0
    while True:
        sub = meas.subset(used)
        f = identify.fit(sub.joints, sub.points, q, free, robot, jac=jac)
        nfev += f.nfev
        q = f.q
        res = identify.predict(q, meas.joints, robot) - meas.points
        res = np.where(np.isnan(res), np.inf, res)
        e = np.linalg.norm(res, axis=1)
        sigma = _robust_sigma(res[used])
        limit = max(outlier_sigma * sigma, RESOLUTION)
        over = used & (e > limit)
        if not over.any():
            break
        if not reject_outliers:
            for k in np.flatnonzero(over):
                warnings.append(f"{meas.where(k)}: suspicious: the calibrated model is "
                                f"{e[k]:.3g} mm from the measured point ({e[k] / max(sigma, 1e-300):.0f} "
                                f"sigma, sigma {sigma:.3g} mm); kept (--keep-outliers)")
            break
        k = int(np.argmax(np.where(over, e, -np.inf)))
        used[k] = False
        outliers.append((k, float(e[k])))
        if len(outliers) > MAX_OUTLIER_FRACTION * n:
            raise CalibrationError(
                f"{len(outliers)} of {n} poses are outliers (errors beyond {outlier_sigma:g} "
                f"sigma of the rest): the data do not fit the exact model (a moving base, "
                "loose joints, bad joint readings, or the measuring system's frame?)", meas.path)
        if used.sum() < MIN_POSES:
            raise CalibrationError(f"too few poses left after removing outliers: "
                                   f"{int(used.sum())}", meas.path)
    for k, err in outliers:
        warnings.append(f"{meas.where(k)}: outlier left out: {err:.3g} mm from the "
                        + ("start model" if far[k] else "calibrated model")
                        + f" (noise sigma {sigma:.3g} mm)")

    # uncertainty: sigma^2 (J^T J)^-1 in scaled coordinates, back to native units
    nu = int(used.sum())
    m = int(free.sum())
    data = obs.analyse(f.J, scale[free])
    dof = 3 * nu - m
    ssr = float(np.sum(f.residual ** 2))
    s2 = ssr / dof if dof > 0 else math.nan
    s, Vt = data.singular_values[:m], data.Vt
    with np.errstate(divide="ignore"):
        cov_s = (Vt.T / s ** 2) @ Vt * s2
    std = np.zeros(P.N_PARAMS)
    std[free] = np.sqrt(np.diag(cov_s)) * scale[free]
    noise = math.sqrt(s2) if dof > 0 else math.nan
    th_w = design_poses(robot)
    Jw = identify.jacobian(q, th_w, identify.predict(q, th_w, robot), robot.lE)[:, :, free]
    Jw = np.nan_to_num(Jw) * scale[free]
    spread = float(np.sqrt(np.mean(np.einsum("nap,pq,naq->n", Jw, cov_s, Jw))))

    if nu < FEW_POSES:
        warnings.append(f"{meas.path}: only {nu} poses: the estimates rest on few measurements "
                        f"({FEW_POSES} or more, spread over the workspace, recommended)")
    if data.cond > COND_WARN:
        weak = _main_parameters(data.Vt[m - 1], free_names)
        warnings.append(f"{meas.path}: badly spread poses: the identification Jacobian's condition "
                        f"number is {data.cond:.3g} (above {COND_WARN:g}): the data barely "
                        f"determine {weak} (deltakins calibrate --plan N chooses better poses)")
    if spread > 5.0 * noise * math.sqrt(3.0):
        warnings.append(f"{meas.path}: the poses do not cover the workspace: the model's "
                        f"predictions away from them are uncertain to {spread:.3g} mm RMS (the "
                        f"noise is {noise:.3g} mm): measure poses spread over the workspace")
    rms0, _ = _rms_max(r0[used])
    rms1, _ = _rms_max(res[used])
    if rms1 > 0.05 and rms1 > 0.25 * rms0:
        warnings.append(f"{meas.path}: the calibrated model still leaves {rms1:.3g} mm RMS (from "
                        f"{rms0:.3g}): errors the exact model does not have (deflection, "
                        "backlash, a measuring frame other than the base frame, bad joint readings)")

    cal = Calibration(
        robot=P.robot(q, robot), start=robot, q=q, q_start=q0, std=std, free=free, merge=mg,
        structural=structural, data=data,
        observability=obs.indices(data.singular_values[:m], nu), measurements=meas, used=used,
        residual=res, residual_start=r0, sigma=noise, uncertainty=spread, outliers=outliers,
        warnings=warnings, nfev=nfev)
    if folds:
        cal.cv = cross_validate(meas.subset(used), q0, free, robot, folds, seed, jac=jac)
        if cal.cv is None:
            warnings.append(f"{meas.path}: too few poses for {folds}-fold cross-validation")
        elif cal.cv["rms"] > 2.0 * max(rms1, RESOLUTION):
            warnings.append(f"{meas.path}: held-out poses are predicted to {cal.cv['rms']:.3g} mm "
                            f"RMS, much worse than the fit's {rms1:.3g} mm: the data do not pin "
                            "the model down (more poses, better spread)")
    cal.seconds = time.perf_counter() - t0
    return cal


def cross_validate(meas: Measurements, q0: np.ndarray, free: np.ndarray, robot: Delta,
                   folds: int = 5, seed: int = 0, jac: str = "analytic") -> Optional[Dict[str, float]]:
    """k-fold cross-validation: each fold's poses predicted by the model fitted to the
    others.  RMS and max of |predicted - measured| over all held-out poses (mm);
    None when a fold's training set would be below MIN_POSES."""
    n = len(meas)
    folds = min(folds, n)
    if folds < 2 or n - math.ceil(n / folds) < MIN_POSES:
        return None
    order = np.random.default_rng(seed).permutation(n)
    err = np.empty(n)
    for k in range(folds):
        test = order[k::folds]
        train = np.setdiff1d(order, test)
        f = identify.fit(meas.joints[train], meas.points[train], q0, free, robot, jac=jac)
        pred = identify.predict(f.q, meas.joints[test], robot)
        err[test] = np.linalg.norm(pred - meas.points[test], axis=1)
    err = np.where(np.isnan(err), np.inf, err)
    return {"folds": folds, "rms": float(np.sqrt(np.mean(err ** 2))), "max": float(err.max()),
            "poses": n}


def _check_limits(meas: Measurements, ini: Ini, warnings: List[str]) -> None:
    lo = np.array([ini.number(f"JOINT_{j}", "MIN_LIMIT", -math.inf) for j in range(3)])
    hi = np.array([ini.number(f"JOINT_{j}", "MAX_LIMIT", math.inf) for j in range(3)])
    out = np.flatnonzero(((meas.joints < lo) | (meas.joints > hi)).any(axis=1))
    for k in out[:5]:
        warnings.append(f"{meas.where(k)}: joint angles {_fmt(meas.joints[k])} deg are beyond the "
                        f"config's [JOINT_n] limits (used all the same)")
    if len(out) > 5:
        warnings.append(f"{meas.path}: {len(out) - 5} more rows beyond the joint limits")


def _fmt(v) -> str:
    return ", ".join(f"{float(a):.4g}" for a in v)
