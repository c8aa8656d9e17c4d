"""The designer's figure (:func:`plot_design`); matplotlib is imported only when it is
drawn, so that the package imports without it."""
from __future__ import annotations

import math
from typing import List, Optional, Sequence

import numpy as np

from ...kinematics import Delta
from .problem import GEOMETRY
from .report import design_summary
from .search import DesignResult

def plot_design(res: DesignResult, path: str, *, config_robot: Optional[Delta] = None, dpi: int = 120) -> str:
    """The designer's figure: the design's section through the axis with the required
    cylinder (and the config's usable outline), the section across the cylinder, the
    criterion over the evaluations, the feasible and infeasible samples over the
    parameters."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    from ..plots import CATEGORY_COLOURS, CATEGORY_NAMES, CYL, _category, _lines, _robot_xz
    from ..grid import USABLE, plane

    robot = res.robot()
    lim = res.limits
    best, req, v = res.best, res.requirement, res.verification
    ws = v.ws if v is not None else None
    L = robot.l1 + robot.l2
    reach = abs(robot.R - robot.r) + L
    step = max(2.5, L / 500)
    x = np.arange(-math.ceil(reach / step), math.ceil(reach / step) + 1) * step
    z = np.arange(math.floor((-L - robot.lE - 50) / step), math.ceil((0.3 * L) / step) + 1) * step
    sec = plane(robot, lim, x, z, axis="y", at=0.0)
    cmap = ListedColormap(CATEGORY_COLOURS)
    fig = plt.figure(figsize=(17, 11), layout="constrained")
    grid = fig.add_gridspec(2, 3)
    g = best.geometry
    fig.suptitle(f"deltakins design, criterion {res.criterion}: R={g['R']:g} r={g['r']:g} l1={g['l1']:g} "
                 f"l2={g['l2']:g} mm (l1 + l2 = {best.arms_mm:g}) for {req.describe()}"
                 + ("" if res.feasible else "  —  NOT FEASIBLE"), fontsize=13)
    zb, zt, rq = best.z_bottom_mm, best.z_top_mm, req.radius_mm
    have_cyl = math.isfinite(zb)

    ax = fig.add_subplot(grid[0, 0])
    ax.imshow(_category(sec.flags), origin="lower", extent=(x[0], x[-1], z[0], z[-1]), cmap=cmap,
              vmin=-0.5, vmax=3.5, interpolation="nearest")
    handles = [Patch(facecolor=c, edgecolor="0.6", label=n) for c, n in zip(CATEGORY_COLOURS[1:],
                                                                             CATEGORY_NAMES[1:])]
    if have_cyl:
        ax.plot([-rq, rq, rq, -rq, -rq], [zb, zb, zt, zt, zb], color=CYL, lw=1.8)
        handles.append(plt.Line2D([], [], color=CYL, lw=1.8, label=f"required Ø{req.diameter_mm:g} x "
                                  f"{req.height_mm:g} mm"))
        if ws is not None:
            _robot_xz(ax, ws, 0.5 * (zb + zt))
    if config_robot is not None:
        cs = plane(config_robot, lim, x, z, axis="y", at=0.0)
        for ln in _lines(x, z, (cs.flags == USABLE).astype(float), 0.5):
            ax.plot(ln[:, 0], ln[:, 1], color="#33a02c", lw=1.0, ls="--")
        handles.append(plt.Line2D([], [], color="#33a02c", lw=1.0, ls="--", label="the config's usable"))
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(z[0], z[-1])
    ax.set_aspect("equal")
    ax.set_title("the design: section y = 0 through the axis\n(the robot at the cylinder's middle)")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("z, mm")

    ax = fig.add_subplot(grid[0, 1])
    if have_cyl:
        s2 = max(1.0, reach / 300)
        xy = np.arange(-math.ceil(reach / s2), math.ceil(reach / s2) + 1) * s2
        colours = {"bottom": "#6a3d9a", "middle": "#ff7f00", "top": "#1f78b4"}
        span = 1.2 * rq
        for name, zz in (("bottom", zb), ("middle", 0.5 * (zb + zt)), ("top", zt)):
            pl = plane(robot, lim, xy, xy, axis="z", at=zz)
            for k, ln in enumerate(_lines(xy, xy, (pl.flags == USABLE).astype(float), 0.5)):
                span = max(span, 1.05 * float(np.abs(ln).max()))
                ax.plot(ln[:, 0], ln[:, 1], color=colours[name], lw=1.1,
                        label=f"usable at the cylinder's {name}, z = {zz:.0f}" if k == 0 else None)
        t = np.linspace(0, 2 * np.pi, 361)
        ax.plot(rq * np.cos(t), rq * np.sin(t), color=CYL, lw=1.8, label=f"required Ø{req.diameter_mm:g}")
        ax.set_xlim(-span, span)
        ax.set_ylim(-span, span)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=7)
    ax.set_aspect("equal")
    ax.set_title("across the cylinder: the usable workspace's edge\nat its bottom, middle and top")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("y, mm")

    # the search
    recs = res.records
    unit = {"arms": "l1 + l2, mm", "gci": "GCI over the cylinder", "speed": f"speed, {lim.speed_unit}"}[
        res.criterion]
    ax = fig.add_subplot(grid[0, 2])
    idx = np.arange(len(recs))
    vals = np.array([r.value if r.value is not None and math.isfinite(r.value) else np.nan for r in recs])
    feas = np.array([r.feasible for r in recs])
    phase = np.array([r.phase for r in recs])
    for ph, colour in (("global", "#1f78b4"), ("local", "#e6550d"), ("final", "#31a354")):
        sel = phase == ph
        ax.scatter(idx[sel & feas], vals[sel & feas], s=9, color=colour, label=f"{ph}: feasible")
        ax.scatter(idx[sel & ~feas], vals[sel & ~feas], s=9, marker="x", color=colour, alpha=0.25,
                   lw=0.7, label=f"{ph}: infeasible")
    sign = 1.0 if res.criterion == "arms" else -1.0
    run_best = np.full(len(recs), np.nan)
    cur = math.inf
    for i, r in enumerate(recs):
        if r.feasible and math.isfinite(r.value):
            cur = min(cur, sign * r.value)
        run_best[i] = sign * cur if math.isfinite(cur) else np.nan
    ax.plot(idx, run_best, color="k", lw=1.2, label="best feasible so far")
    if res.start is not None:
        ax.axhline(res.start.value, color="#33a02c", ls="--", lw=1.0, label="the config's geometry")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(unit)
    ax.set_title(f"the search: {res.evaluations.get('global', 0)} coarse, "
                 f"{res.evaluations.get('local', 0)} fine assessments")
    ax.legend(fontsize=7, ncol=2, loc="best")

    G = np.array([[r.geometry[k] for k in GEOMETRY] for r in recs])
    for col, (xi, yi, xl, yl) in enumerate(((2, 3, "l1, mm", "l2, mm"), (None, 2, "R - r, mm", "l1, mm"))):
        ax = fig.add_subplot(grid[1, col])
        X = G[:, 0] - G[:, 1] if xi is None else G[:, xi]
        Y = G[:, yi]
        if xi == 2:
            X, Y = G[:, 2], G[:, 3]
        gl = phase == "global"
        sc = ax.scatter(X[gl & feas], Y[gl & feas], c=vals[gl & feas], s=12, cmap="viridis_r" if
                        res.criterion == "arms" else "viridis", label="feasible (coarse)")
        ax.scatter(X[gl & ~feas], Y[gl & ~feas], s=8, marker="x", color="0.6", lw=0.6,
                   label="infeasible (coarse)")
        loc = phase == "local"
        ax.plot(X[loc], Y[loc], ".", color="#e6550d", ms=3, label="local search (fine)")
        gx = g["l1"] if xi == 2 else g["R"] - g["r"]
        gy = g["l2"] if xi == 2 else g["l1"]
        ax.plot([gx], [gy], marker="*", ms=16, color=CYL, mec="k", ls="", label="the design")
        if res.start is not None:
            sg = res.start.geometry
            ax.plot([sg["l1"] if xi == 2 else sg["R"] - sg["r"]], [sg["l2"] if xi == 2 else sg["l1"]],
                    marker="D", ms=8, color="#33a02c", mec="k", ls="", label="the config's geometry")
        if res.criterion == "arms" and xi == 2:
            lo, hi = ax.get_xlim()
            ax.plot([lo, hi], [best.arms_mm - lo, best.arms_mm - hi], color=CYL, lw=0.8, ls=":",
                    label="l1 + l2 of the design")
            ax.set_xlim(lo, hi)
        if feas.any():
            fig.colorbar(sc, ax=ax, label=unit, shrink=0.8)
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.set_title("samples over the parameters" + (" (R, r enter as R - r)" if xi is None else ""))
        ax.legend(fontsize=7, loc="best")

    ax = fig.add_subplot(grid[1, 2])
    ax.axis("off")
    lines = design_summary(res)
    ax.text(0.0, 1.0, "\n".join(_wrap(lines, 74)), va="top", ha="left", family="monospace", fontsize=8)
    fig.savefig(path, dpi=dpi, bbox_inches="tight", format="png")  # (path may be a temporary name)
    plt.close(fig)
    return path


def _wrap(lines: Sequence[str], width: int) -> List[str]:
    import textwrap
    out: List[str] = []
    for ln in lines:
        indent = len(ln) - len(ln.lstrip())
        out.extend(textwrap.wrap(ln, width, subsequent_indent=" " * (indent + 2)) or [""])
    return out
