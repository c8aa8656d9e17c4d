"""The workspace report: the JSON of ``deltakins workspace`` and its printed summary."""
from __future__ import annotations

import math
import time
from typing import Dict, List, Optional, Tuple

import numpy as np

from .. import __version__
from ..config import Ini
from ..kinematics import Delta
from .cylinder import Cylinder, largest_cylinder
from .grid import S, WorkspaceLimits, WorkspaceScan, evaluate, scan

__all__ = ["report", "analyse", "summary", "cylinder_values", "json_ready", "CONDITIONING_NOTE"]

CONDITIONING_NOTE = (
    "1/cond(J), cond the 2-norm condition number of the Jacobian J (xdot [mm/s] = J "
    "thetadot [rad/s]). Every entry of J is in mm/rad (three rotary joints, three "
    "translations; the 4th axis is decoupled and left out), so cond(J) is dimensionless "
    "and the same in any length unit: no characteristic length is needed or used.")


def _num(v) -> Optional[float]:
    v = float(v)
    return v if math.isfinite(v) else None


def cylinder_values(ws: WorkspaceScan, cyl: Cylinder, max_points: int = 1_000_000) -> Dict[str, float]:
    """GCI, least conditioning, speed and force over the cylinder's volume (a regular
    grid of nodes inside it, at the scan's resolution or coarser to keep max_points)."""
    r, zb, zt = cyl.radius_mm, cyl.z_bottom_mm, cyl.z_top_mm
    step = max(ws.resolution, (math.pi * r * r * (zt - zb) / max_points) ** (1.0 / 3.0))
    g = np.arange(-math.floor(r / step), math.floor(r / step) + 1) * step
    zs = np.linspace(zb, zt, max(2, int(math.ceil((zt - zb) / step)) + 1))
    X, Y = np.meshgrid(g, g)
    keep = X ** 2 + Y ** 2 <= r * r
    xy = np.column_stack([X[keep], Y[keep]])
    pts = np.concatenate([np.column_stack([xy, np.full(len(xy), z)]) for z in zs])
    ev = evaluate(ws.robot, ws.limits, pts)
    return {"gci": float(np.mean(ev.conditioning)), "min_conditioning": float(np.min(ev.conditioning)),
            "min_speed": float(np.min(ev.speed)), "max_speed": float(np.max(ev.speed)),
            "min_force": float(np.min(ev.force)), "points": int(len(pts)),
            "all_usable": bool(ev.usable.all())}


def _robot_dict(robot: Delta) -> dict:
    return {"R_mm": robot.R, "r_mm": robot.r, "l1_mm": robot.l1, "l2_mm": robot.l2,
            "lE_mm": robot.lE, "exact_model": robot.is_exact}


def report(ws: WorkspaceScan, cyl: Optional[Cylinder], *, config: Optional[str] = None,
           timing: Optional[Dict[str, float]] = None) -> dict:
    """The report as a JSON-ready dict (units in the key names: mm, mm3, mm_s, N)."""
    t0 = time.perf_counter()
    lim = ws.limits
    ext = ws.extent()
    uext = ws.extent(usable=True)
    st = ws.stat_min, ws.stat_max
    det_x = (st[0](S.DK_WS_STAT_MIN_DET_X_WS), st[1](S.DK_WS_STAT_MAX_DET_X_WS))
    det_t = (st[0](S.DK_WS_STAT_MIN_DET_T_WS), st[1](S.DK_WS_STAT_MAX_DET_T_WS))
    cyl_d = None
    cyl_v: Dict[str, float] = {}
    if cyl is not None:
        cyl_v = cylinder_values(ws, cyl)
        cyl_d = cyl.as_dict()
        cyl_d.update(gci=cyl_v["gci"], min_conditioning=cyl_v["min_conditioning"],
                     min_speed_mm_s=cyl_v["min_speed"], min_force_N=cyl_v["min_force"])
    centre_z = cyl.z_mid_mm if cyl is not None else float(np.mean(ws.z_extent()))
    centre = evaluate(ws.robot, lim, [0.0, 0.0, centre_z]) if math.isfinite(centre_z) else None
    out = {
        "deltakins": __version__,
        "config": config,
        "robot": _robot_dict(ws.robot),
        "limits": lim.as_dict(),
        "units": {"length": "mm", "angle": "deg", "volume": "mm^3", "speed": lim.speed_unit,
                  "force": lim.force_unit, "conditioning": "1/cond(J), dimensionless, 0..1"},
        "grid": {"resolution_mm": ws.resolution, "bounds_mm": [list(b) for b in ws.bounds],
                 "shape_xyz": [len(ws.x), len(ws.y), len(ws.z)], "points": ws.points},
        "volume_mm3": ws.volume_mm3,
        "usable_volume_mm3": ws.usable_volume_mm3,
        "ik_volume_mm3": ws.ik_volume_mm3,
        "extent_mm": {k: [_num(a), _num(b)] for k, (a, b) in zip("xyz", ext)},
        "usable_extent_mm": {k: [_num(a), _num(b)] for k, (a, b) in zip("xyz", uext)},
        "cylinder": cyl_d,
        "gci": _num(ws.gci),
        "conditioning": {
            "measure": CONDITIONING_NOTE,
            "characteristic_length_mm": None,
            "gci_workspace": _num(ws.gci), "gci_usable": _num(ws.gci_usable),
            "gci_cylinder": cyl_v.get("gci"),
            "min_workspace": _num(ws.stat_min(S.DK_WS_STAT_MIN_COND_WS)),
            "max_usable": _num(ws.stat_max(S.DK_WS_STAT_MAX_COND_US)),
            "threshold": lim.min_conditioning,
            "gci_definition": "the mean of 1/cond(J) over the volume (Gosselin and Angeles' "
                              "global conditioning index), by voxels",
        },
        "singularities": {
            "det_x_range_workspace": [_num(det_x[0]), _num(det_x[1])],
            "det_theta_range_workspace": [_num(det_t[0]), _num(det_t[1])],
            "direct_singular_surface_in_workspace": bool(det_x[0] < 0 < det_x[1]),
            "inverse_singular_surface_in_workspace": bool(det_t[0] < 0 < det_t[1]),
            "note": "det_x: det J_x with unit rows (0: direct singular, the forearms parallel to "
                    "one plane); det_theta: prod f_i^.a'_i (0: inverse singular, a forearm in "
                    "line with its upper arm); a sign change inside the workspace means a "
                    "singular surface crosses it. The inverse singular surface bounds what the "
                    "inverse kinematics reaches.",
        },
        "transmission": {
            "speed_definition": "the largest tool speed available in every direction with "
                                "|thetadot_i| <= MAX_VELOCITY_i: the radius of the sphere inscribed "
                                "in the velocity polytope, min_i vmax_i l1_i |f_i^.a'_i|",
            "force_definition": "the largest tool force available in every direction with "
                                "|tau_i| <= MAX_TORQUE_i: the inscribed radius of the force "
                                "polytope {F : |(J^T F)_i| <= tau_i}, min_i tau_i / |J e_i|"
                                + ("" if lim.max_torque is not None else
                                   "; the INI gives no [JOINT_n]MAX_TORQUE: per 1 N m on every joint"),
            "speed_unit": lim.speed_unit, "force_unit": lim.force_unit,
            "min_speed_usable_mm_s": _num(ws.stat_min(S.DK_WS_STAT_MIN_SPEED_US)),
            "max_speed_usable_mm_s": _num(ws.stat_max(S.DK_WS_STAT_MAX_SPEED_US)),
            "min_speed_cylinder_mm_s": cyl_v.get("min_speed"),
            "min_speed_workspace_mm_s": _num(ws.stat_min(S.DK_WS_STAT_MIN_SPEED_WS)),
            "min_force_usable_N": _num(ws.stat_min(S.DK_WS_STAT_MIN_FORCE_US)),
            "min_force_cylinder_N": cyl_v.get("min_force"),
            "min_force_workspace_N": _num(ws.stat_min(S.DK_WS_STAT_MIN_FORCE_WS)),
            "centre": None if centre is None else {
                "point_mm": [0.0, 0.0, centre_z], "conditioning": _num(centre.conditioning),
                "speed_mm_s": _num(centre.speed), "force_N": _num(centre.force)},
        },
    }
    t = dict(timing or {})
    t["report"] = time.perf_counter() - t0
    t.setdefault("scan", ws.seconds)
    out["timing_s"] = t
    out["scan_points_per_second"] = ws.points_scanned / ws.seconds if ws.seconds > 0 else None
    return out


def analyse(robot_or_config, limits: Optional[WorkspaceLimits] = None, resolution_mm: float = 5.0, *,
            height: Optional[float] = None, refine: bool = True, bounds=None,
            config_name: Optional[str] = None) -> Tuple[WorkspaceScan, Optional[Cylinder], dict]:
    """Scan, largest cylinder and report in one call: from a Delta (with limits) or an
    INI path / Ini (robot and limits from it)."""
    t0 = time.perf_counter()
    if isinstance(robot_or_config, Delta):
        robot = robot_or_config
    else:
        ini = robot_or_config if isinstance(robot_or_config, Ini) else Ini.read(robot_or_config)
        from ..pipeline import machine_robot

        robot = machine_robot(ini)
        limits = limits or WorkspaceLimits.from_ini(ini)
        config_name = config_name or ini.path
    ws = scan(robot, limits, resolution_mm, bounds)
    t1 = time.perf_counter()
    cyl = largest_cylinder(ws, height=height, refine=refine)
    t2 = time.perf_counter()
    rep = report(ws, cyl, config=config_name, timing={"scan": t1 - t0, "cylinder": t2 - t1})
    rep["timing_s"]["total"] = time.perf_counter() - t0
    return ws, cyl, rep


def json_ready(value):
    """The report with every non-finite number as None (JSON has no NaN or inf) and
    numpy scalars as Python numbers."""
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_ready(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    return value


def _m3(v: float) -> str:
    return f"{v / 1e9:.4f} m³ ({v:.4g} mm³)"


def summary(rep: dict) -> List[str]:
    """The report in a few lines, for the terminal."""
    g, lim, tr, co = rep["grid"], rep["limits"], rep["transmission"], rep["conditioning"]
    rb = rep["robot"]
    lines = [f"{rep['config'] or 'robot'}: R={rb['R_mm']:g} r={rb['r_mm']:g} l1={rb['l1_mm']:g} "
             f"l2={rb['l2_mm']:g} lE={rb['lE_mm']:g} mm{' (exact model)' if rb['exact_model'] else ''}; "
             f"grid {g['resolution_mm']:g} mm, {g['points'] / 1e6:.1f}M points"]
    z = rep["extent_mm"]["z"]
    lines.append(f"  workspace (joint limits):   {_m3(rep['volume_mm3'])}, z {z[0]:g} .. {z[1]:g} mm"
                 if z[0] is not None else "  workspace (joint limits):   empty")
    passive = []
    if lim["swing_limit_deg"] is not None:
        passive.append(f"swing <= {lim['swing_limit_deg']:g}")
    if lim["elbow_min_deg"] is not None or lim["elbow_max_deg"] is not None:
        passive.append(f"elbow {lim['elbow_min_deg']}..{lim['elbow_max_deg']} deg")
    if lim["min_conditioning"]:
        passive.append(f"1/cond >= {lim['min_conditioning']:g}")
    lines.append(f"  usable ({', '.join(passive) or 'no further limits'}): {_m3(rep['usable_volume_mm3'])}")
    c = rep["cylinder"]
    if c is None:
        lines.append("  largest cylinder: none (no usable disc on the z axis)")
    else:
        lines.append(f"  largest cylinder ({c['criterion']}): Ø{c['diameter_mm']:.1f} x "
                     f"{c['height_mm']:.1f} mm, z {c['z_bottom_mm']:.1f} .. {c['z_top_mm']:.1f} mm, "
                     f"{_m3(c['volume_mm3'])}")
        lb = c["limited_by"]
        if lb:
            lines.append(f"    bounded by: side {lb.get('side')}; top {lb.get('top')}; "
                         f"bottom {lb.get('bottom')}")
        lines.append(f"    {'verified' if c['verified'] else 'NOT verified'}: {c['verified_points']:,} "
                     "points on and in it usable (by inverse_status, passive_angles, condition_number)")
    lines.append(f"  conditioning 1/cond(J) (dimensionless, J in mm/rad): GCI {_fmt(co['gci_workspace'])} "
                 f"(workspace), {_fmt(co['gci_usable'])} (usable), {_fmt(co['gci_cylinder'])} (cylinder)")
    s = rep["singularities"]
    lines.append(f"  det J_x over the workspace {_fmt(s['det_x_range_workspace'][0])} .. "
                 f"{_fmt(s['det_x_range_workspace'][1])}: direct singular surface "
                 f"{'crosses it' if s['direct_singular_surface_in_workspace'] else 'outside it'}")
    vunit = "mm/s" if lim["max_velocity_deg_s"] else "mm/s per rad/s"
    funit = "N" if lim["max_torque_Nm"] else "N per N m of joint torque"
    lines.append(f"  speed in every direction (joints at MAX_VELOCITY): >= "
                 f"{_fmt(tr['min_speed_cylinder_mm_s'], 0)} {vunit} in the cylinder, >= "
                 f"{_fmt(tr['min_speed_usable_mm_s'], 0)} in the usable workspace")
    lines.append(f"  force in every direction: >= {_fmt(tr['min_force_cylinder_N'], 3)} {funit} in the "
                 f"cylinder, >= {_fmt(tr['min_force_usable_N'], 3)} in the usable workspace")
    t = rep["timing_s"]
    rate = rep.get("scan_points_per_second")
    lines.append(f"  time: scan {t.get('scan', 0):.2f} s ({rate / 1e6:.0f}M points/s), cylinder "
                 f"{t.get('cylinder', 0):.2f} s, report {t.get('report', 0):.2f} s"
                 + (f", total {t['total']:.2f} s" if "total" in t else ""))
    return lines


def _fmt(v, digits: int = 3) -> str:
    if v is None:
        return "-"
    return f"{v:.{digits}f}"
