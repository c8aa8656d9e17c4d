"""A design's outputs as text: the JSON report (:func:`design_report`), the config with
the design's geometry (:func:`write_ini`) and the terminal's summary
(:func:`design_summary`)."""
from __future__ import annotations

import datetime as _dt
import math
import os
import re
from typing import Dict, List, Optional

from ... import limits as resource
from .assessment import _symmetric
from .problem import CRITERIA, GEOMETRY
from .search import DesignResult

def _num(v):
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def design_report(res: DesignResult, *, config: Optional[str] = None) -> dict:
    """The JSON-ready report of a design (units in the key names)."""
    from ... import __version__
    from ..analysis import json_ready

    best = res.best
    out = {
        "deltakins": __version__, "config": config,
        "requirement": {"diameter_mm": res.requirement.diameter_mm, "height_mm": res.requirement.height_mm,
                        "z_top_mm": res.requirement.z_top_mm, "min_gci": res.requirement.min_gci,
                        "min_speed": res.requirement.min_speed, "max_arms_mm": res.requirement.max_arms_mm},
        "criterion": {"name": res.criterion, "definition": CRITERIA[res.criterion],
                      "value": res.value, "unit": {"arms": "mm", "gci": "1/cond(J), dimensionless",
                                                   "speed": res.limits.speed_unit}[res.criterion]},
        "limits": res.limits.as_dict(), "bounds_mm": res.bounds.as_dict(), "lE_mm": res.lE,
        "feasible": res.feasible, "misses": res.misses,
        "design": {**{f"{k}_mm": best.geometry[k] for k in GEOMETRY}, "R_minus_r_mm":
                   round(best.geometry["R"] - best.geometry["r"], 9), "l1_plus_l2_mm": best.arms_mm},
        "cylinder": {"z_bottom_mm": best.z_bottom_mm, "z_top_mm": best.z_top_mm,
                     "gci": res.verification.gci if res.verification else best.gci,
                     "min_speed": res.verification.min_speed if res.verification else best.speed,
                     "min_conditioning": (res.verification.min_conditioning if res.verification
                                          else best.min_conditioning),
                     "largest_diameter_that_tall_mm": best.largest_diameter_mm},
        "assessment": best.as_dict(),
        "verification": None if res.verification is None else res.verification.as_dict(),
        "config_geometry": None if res.start is None else {
            "assessment": res.start.as_dict(),
            "verification": None if res.start_verification is None else res.start_verification.as_dict()},
        "search": {"method": res.method, "evaluations": res.evaluations, "starts": res.starts,
                   "samples": [{"phase": r.phase, **{k: r.geometry[k] for k in GEOMETRY},
                                "feasible": r.feasible, "value": _num(r.value),
                                "constraint_slack_percent": _num(r.constraint)} for r in res.records]},
        "notes": res.notes,
        "timing_s": dict(res.timing),
    }
    return json_ready(out)


BEGIN = "# --- deltakins design (begin) ---"
END = "# --- deltakins design (end) ---"
_SECTION = re.compile(r"^\s*\[([^\]]+)\]\s*$")


def _fmt_len(v: float) -> str:
    return f"{round(v, 6):g}" if abs(v) < 1e6 else repr(v)


def write_ini(out_path: "str | os.PathLike[str]", res: DesignResult, *, config: Optional[str] = None,
              now: Optional[_dt.datetime] = None) -> str:
    """The config (or a [KINS]-only one) with [KINS] R, r, l1, l2 the design's.

    Every other line is kept; any [CHAIN_n] sections and calibration block (the exact
    model of the old robot) are dropped, a relative [HAL]HALFILE made absolute when
    the file moves, as ``deltakins calibrate`` does; a comment block before [KINS]
    records the design (an earlier design's block is replaced).  Returns the text."""
    from ...calibration.inifile import rewrite

    from ...files import read_text

    out_path = os.fspath(out_path)
    geo = res.best.geometry
    if config is not None:
        text = read_text(config, resource.MAX_TEXT_FILE_BYTES)
    else:
        text = "[KINS]\nKINEMATICS = rotarydeltakins\n" + "".join(
            f"{k} = {_fmt_len(geo[k])}\n" for k in GEOMETRY) + f"lE = {_fmt_len(res.lE)}\n"
    dropped_chains = bool(re.search(r"^\s*\[CHAIN_[0-2]\]\s*$", text, re.M))
    lines = [ln.replace("# deltakins calibrate: HALFILE", "# deltakins design: HALFILE")
             for ln in rewrite(text, config, out_path)]
    # an earlier design's block out
    kept, inside = [], False
    for raw in lines:
        s = raw.strip()
        if s == BEGIN:
            inside = True
            continue
        if inside:
            inside = s != END
            continue
        kept.append(raw)
    when = (now or _dt.datetime.now(_dt.timezone.utc)).strftime("%Y-%m-%d %H:%M:%S %Z").strip()
    req, v = res.requirement, res.verification
    old = res.start.geometry if res.start is not None else None
    block = [BEGIN, f"# date: {when}" + (f"; from {os.path.abspath(config)}" if config else ""),
             f"# required: {req.describe()}",
             f"# criterion {res.criterion}: {CRITERIA[res.criterion]}",
             f"# design: R={geo['R']:g} r={geo['r']:g} l1={geo['l1']:g} l2={geo['l2']:g} mm "
             f"(l1 + l2 = {res.best.arms_mm:g} mm)"
             + (f"; was R={old['R']:g} r={old['r']:g} l1={old['l1']:g} l2={old['l2']:g}" if old else ""),
             f"# cylinder at z {res.best.z_bottom_mm:.1f} .. {res.best.z_top_mm:.1f} mm"
             + (f": GCI {v.gci:.4f}, speed >= {v.min_speed:.0f} {res.limits.speed_unit}, "
                f"1/cond >= {v.min_conditioning:.3f}" if v else "")]
    if v is not None:
        block.append(f"# verified: {v.points:,} points on and in it usable"
                     + (f"; the largest {req.height_mm:g} mm tall (scan {v.resolution_mm:g} mm): "
                        f"Ø{v.largest.diameter_mm:.1f} mm" if v.largest is not None else ""))
    if dropped_chains:
        block.append("# the [CHAIN_n] sections (the old robot's calibrated exact model) were dropped")
    block.append(END)
    out: List[str] = []
    section = None
    seen: Dict[str, bool] = {}
    placed = False
    for raw in kept:
        m = _SECTION.match(raw)
        if m:
            if section == "KINS":
                out.extend(_missing(geo, seen))
            section = m.group(1).strip()
            if section == "KINS" and not placed:
                out.extend(block)
                placed = True
            out.append(raw)
            continue
        s = raw.strip()
        if section == "KINS" and s and s[0] not in "#;":
            key = s.partition("=")[0].strip()
            if key in GEOMETRY and key not in seen:
                seen[key] = True
                out.append(f"{key} = {_fmt_len(geo[key])}")
                continue
        out.append(raw)
    if section == "KINS":
        out.extend(_missing(geo, seen))
    if not placed:
        out += [""] + block + ["[KINS]"] + [f"{k} = {_fmt_len(geo[k])}" for k in GEOMETRY]
    result = "\n".join(out) + "\n"
    with open(out_path, "w", encoding="utf-8") as fh:
        fh.write(result)
    return result


def _missing(geo, seen) -> List[str]:
    out = [f"{k} = {_fmt_len(geo[k])}" for k in GEOMETRY if k not in seen]
    for k in GEOMETRY:
        seen[k] = True
    return out


def design_summary(res: DesignResult, config: Optional[str] = None) -> List[str]:
    """The design in a few lines, for the terminal."""
    req, best, v, lim = res.requirement, res.best, res.verification, res.limits
    g = best.geometry
    jr = (f"joints {lim.joint_min[0]:g}..{lim.joint_max[0]:g} deg" if _symmetric(lim)
          else "joints " + ", ".join(f"{a:g}..{b:g}" for a, b in zip(lim.joint_min, lim.joint_max)) + " deg")
    passive = [jr]
    if math.isfinite(lim.swing_limit):
        passive.append(f"swing <= {lim.swing_limit:g}")
    if math.isfinite(lim.elbow_min) or math.isfinite(lim.elbow_max):
        passive.append(f"elbow {lim.elbow_min:g}..{lim.elbow_max:g} deg")
    if lim.min_conditioning:
        passive.append(f"1/cond >= {lim.min_conditioning:g}")
    b = res.bounds
    fixed_r = b.r[0] == b.r[1]
    ev, tm = res.evaluations, res.timing
    out = [f"deltakins design: {req.describe()}",
           f"  criterion {res.criterion}: {CRITERIA[res.criterion]}",
           f"  limits{' (' + config + ')' if config else ''}: {', '.join(passive)}",
           f"  bounds: R {b.R[0]:g}..{b.R[1]:g}, r "
           + (f"{b.r[0]:g} (fixed)" if fixed_r else f"{b.r[0]:g}..{b.r[1]:g}")
           + f", l1 {b.l1[0]:g}..{b.l1[1]:g}, l2 {b.l2[0]:g}..{b.l2[1]:g} mm (searched: R - r, l1, l2)",
           f"  search: {ev.get('global', 0)} coarse + {ev.get('local', 0)} fine + {ev.get('final', 0)} final "
           f"assessments; global {tm.get('global', 0):.1f} s, local {tm.get('local', 0):.1f} s, "
           f"verification {tm.get('verify', 0):.1f} s"]
    unit = {"arms": " mm", "gci": "", "speed": " " + lim.speed_unit}[res.criterion]
    head = "design" if res.feasible else "NO DESIGN MEETS IT; the nearest"
    out.append(f"  {head}: R={g['R']:g} r={g['r']:g} l1={g['l1']:g} l2={g['l2']:g} mm "
               f"(l1 + l2 = {best.arms_mm:g}); {res.criterion} = {res.value:.4g}{unit}")
    if res.start is not None:
        s = res.start
        sv = res.start_verification
        sval = s.value
        if sv is not None and res.criterion != "arms":
            sval = sv.gci if res.criterion == "gci" else sv.min_speed
        out.append(f"  the config's: R={s.geometry['R']:g} r={s.geometry['r']:g} l1={s.geometry['l1']:g} "
                   f"l2={s.geometry['l2']:g} mm: {'meets it' if s.feasible else 'does not meet it'}, "
                   f"{res.criterion} = {sval:.4g}{unit}, the largest "
                   + (f"{req.height_mm:g} mm tall" if req.z_top_mm is None else
                      f"disc all along the cylinder (top at z = {req.z_top_mm:g})")
                   + f" Ø{s.largest_diameter_mm:.1f}")
    if math.isfinite(best.z_bottom_mm):
        out.append(f"  cylinder at z {best.z_bottom_mm:.1f} .. {best.z_top_mm:.1f} mm"
                   + (f": GCI {v.gci:.4f}, speed >= {v.min_speed:.0f} {lim.speed_unit}, 1/cond >= "
                      f"{v.min_conditioning:.3f}" if v else ""))
    if v is not None:
        out.append(f"  verified: {v.points - v.failed:,} of {v.points:,} points on and in it usable "
                   "(inverse_status, passive_angles, condition_number)")
        if v.largest is not None:
            lb = v.largest.limited_by
            out.append(f"    workspace scan ({v.resolution_mm:g} mm): the largest {req.height_mm:g} mm "
                       f"tall is Ø{v.largest.diameter_mm:.1f} mm at z {v.largest.z_bottom_mm:.1f} .. "
                       f"{v.largest.z_top_mm:.1f}" + (f", bounded by {lb.get('side')}" if lb else "")
                       + ("" if v.largest.verified else " (its own boundary NOT verified)"))
    for n in res.notes:
        out.append(f"  note: {n}")
    for m in res.misses if not res.feasible else ():
        out.append(f"  misses: {m}")
    return out
