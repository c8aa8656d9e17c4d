"""The calibration report as text: identifiability, residuals, cross-validation, the
parameters with their standard errors, the warnings."""
from __future__ import annotations

from typing import List

import numpy as np

from . import params as P
from .fit import Calibration

WHY_MERGED = ("tool positions see a chain only through the vector from its base joint to "
              "its platform joint (and the axis through base_angle + axis_yaw), so the "
              "platform joint's position cannot be told from the base joint's; the tool "
              "length lE is a common PLATFORM_HEIGHT and stays as [KINS] gives it")


def _g(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}g}"


def merged_lines(cal: Calibration) -> List[str]:
    names = P.names()
    out = []
    for k in cal.merge.fixed:
        into = cal.merge.into.get(k, [])
        what = " and ".join(f"{c:+.4g} e on {P.ini_name(j)}" for j, c in into) or "nothing"
        out.append(f"    {P.ini_name(k):<26} ({names[k]}): an error e here acts as {what}")
    return out


def format_report(cal: Calibration, source: str = "", warnings: bool = True) -> str:
    """The report (see the module doc); ``warnings=False`` leaves out the warnings (the
    command line prints them on stderr)."""
    m = cal.measurements
    nu = int(cal.used.sum())
    nfree = int(cal.free.sum())
    lines = [f"deltakins calibrate: {m.path}: {len(m)} poses, {nu} used"
             + (f" ({len(cal.outliers)} outlier{'s' if len(cal.outliers) != 1 else ''} left out)"
                if cal.outliers else "")
             + (f"; start model {source}" if source else "")]
    st = cal.structural
    lines.append(f"identifiability: SVD of the identification Jacobian over well-spread poses, "
                 f"{P.N_PARAMS} parameters: rank {st.rank}, {P.N_PARAMS - st.rank} "
                 "combinations not observable from tool positions")
    if cal.merge.fixed:
        lines.append("  merged (fixed at the start values; their errors show in the parameters named):")
        lines.extend(merged_lines(cal))
        lines.append(f"  why: {WHY_MERGED}")
    d = cal.data
    sv = d.singular_values[:nfree]
    lines.append(f"data: {nfree} parameters from {3 * nu} residuals; scaled singular values "
                 f"(parameters in mm of joint displacement) {_g(sv[0])} .. {_g(sv[-1])}, "
                 f"condition number {d.cond:.4g}")
    lines.append("  singular values: " + " ".join(_g(v, 3) for v in sv))
    o = cal.observability
    lines.append(f"  observability: O1 {_g(o['O1'])} (Borm-Menq), O2 {_g(o['O2'])} (1/cond), "
                 f"O3 {_g(o['O3'])} (sigma_min), O4 {_g(o['O4'])} (noise amplification)")
    b, a = cal.before, cal.after
    lines.append(f"residuals |model - measured| (mm): before RMS {b[0]:.4g}, max {b[1]:.4g}; "
                 f"after RMS {a[0]:.4g}, max {a[1]:.4g}")
    lines.append(f"  noise estimate {cal.sigma:.3g} mm per coordinate; the calibrated model's "
                 f"tool point over the workspace uncertain to {cal.uncertainty:.3g} mm RMS (from "
                 f"the standard errors); {cal.nfev} model evaluations, {cal.seconds:.3f} s")
    if cal.cv:
        lines.append(f"cross-validation ({cal.cv['folds']}-fold, each pose predicted by the model "
                     f"fitted without it): RMS {cal.cv['rms']:.4g}, max {cal.cv['max']:.4g} mm")
    lines.append("parameters (mm, deg):")
    lines.append(f"  {'key':<26} {'start':>14} {'estimate':>14} {'change':>10} {'std error':>10}")
    names = P.names()
    for k in range(P.N_PARAMS):
        key = P.ini_name(k)
        if cal.free[k]:
            lines.append(f"  {key:<26} {cal.q_start[k]:>14.6f} {cal.q[k]:>14.6f} "
                         f"{cal.q[k] - cal.q_start[k]:>+10.5f} {cal.std[k]:>10.2g} {P.unit(k)}")
        else:
            lines.append(f"  {key:<26} {cal.q_start[k]:>14.6f} {'(merged)':>14}  {names[k]} fixed")
    if warnings:
        lines.extend(f"warning: {w}" for w in cal.warnings)
    return "\n".join(lines)


def summary_comments(cal: Calibration) -> List[str]:
    """The residual lines of the OUT.ini comment block."""
    b, a = cal.before, cal.after
    out = [f"residuals |model - measured| (mm): before RMS {b[0]:.4g} max {b[1]:.4g}; "
           f"after RMS {a[0]:.4g} max {a[1]:.4g}"]
    if cal.cv:
        out.append(f"cross-validation ({cal.cv['folds']}-fold, held-out poses): RMS "
                   f"{cal.cv['rms']:.4g} max {cal.cv['max']:.4g} mm")
    out.append(f"{int(cal.free.sum())} parameters identified, condition number {cal.data.cond:.4g}, "
               f"noise estimate {cal.sigma:.3g} mm")
    fixed = sorted({P.KEYS[k % P.PER_CHAIN] for k in cal.merge.fixed},
                   key=lambda key: P.KEYS.index(key))
    if fixed:
        out.append(f"merged, kept at the start values (not observable from tool positions): "
                   f"{', '.join(fixed)}")
    out.extend(f"warning: {w}" for w in cal.warnings)
    return out


def standard_errors(cal: Calibration) -> dict:
    """{name: (estimate, std error)} of the free parameters."""
    names = P.names()
    return {names[k]: (float(cal.q[k]), float(cal.std[k])) for k in np.flatnonzero(cal.free)}
