"""The workspace report's figure (matplotlib, ``pip install deltakins[viz]``): sections of
the reachable and usable workspace with the largest cylinder, a 3D view, and maps of the
conditioning, det J_x, det J_theta (their zero lines: the singular surfaces), the tool
speed and the tool force over the workspace."""
from __future__ import annotations

import math
from typing import List, Optional

import numpy as np

from .cylinder import Cylinder
from .grid import REACHABLE, USABLE, WORKSPACE, WorkspaceScan, evaluate, plane

__all__ = ["plot_report", "sections", "meridians", "rings"]

CATEGORY_COLOURS = ["#ffffff", "#e4e4e4", "#a6cee3", "#1f78b4"]
CATEGORY_NAMES = ["not reachable", "reachable beyond the joint limits",
                  "workspace (joint limits), not usable", "usable"]
CYL = "#e31a1c"


def _category(flags: np.ndarray) -> np.ndarray:
    cat = np.zeros(flags.shape, np.int8)
    cat[(flags & REACHABLE) != 0] = 1
    cat[(flags & WORKSPACE) == WORKSPACE] = 2
    cat[flags == USABLE] = 3
    return cat


def _lines(x: np.ndarray, y: np.ndarray, field: np.ndarray, level: float) -> List[np.ndarray]:
    """Contour lines of field (len(y), len(x)) at level, as (n, 2) arrays of (x, y)."""
    import contourpy

    f = np.where(np.isfinite(field), field, np.nan)
    gen = contourpy.contour_generator(x, y, f, line_type=contourpy.LineType.Separate)
    return [ln for ln in gen.lines(level) if len(ln) > 1]


def sections(ws: WorkspaceScan, step: Optional[float] = None):
    """The xz section through the axis and the grid used, at ``step`` mm (default: the
    scan's resolution, at most 2.5 mm): (x, z, Evaluation on (len(z), len(x)))."""
    step = step or min(ws.resolution, 2.5)
    (x0, x1), _, (z0, z1) = ws.bounds
    x = np.arange(math.floor(x0 / step), math.ceil(x1 / step) + 1) * step
    z = np.arange(math.floor(z0 / step), math.ceil(z1 / step) + 1) * step
    return x, z, plane(ws.robot, ws.limits, x, z, axis="y", at=0.0)


def meridians(ws: WorkspaceScan, n: int = 12, step: Optional[float] = None,
              mask: int = USABLE) -> List[np.ndarray]:
    """Outlines (k, 3) of the set of points whose flags include ``mask`` in n
    half-planes through the z axis."""
    step = step or max(ws.resolution, 4.0)
    (x0, x1), (y0, y1), (z0, z1) = ws.bounds
    rmax = math.hypot(max(-x0, x1), max(-y0, y1))
    rho = np.arange(0.0, rmax + step, step)
    z = np.arange(z0, z1 + step, step)
    out = []
    R, Z = np.meshgrid(rho, z)
    for a in np.linspace(0.0, 2 * np.pi, n, endpoint=False):
        pts = np.stack([R * math.cos(a), R * math.sin(a), Z], axis=-1)
        fl = evaluate(ws.robot, ws.limits, pts).flags
        inside = ((fl & mask) == mask).astype(float)
        for ln in _lines(rho, z, inside, 0.5):
            out.append(np.column_stack([ln[:, 0] * math.cos(a), ln[:, 0] * math.sin(a), ln[:, 1]]))
    return out


def rings(ws: WorkspaceScan, zs, step: Optional[float] = None, mask: int = USABLE) -> List[np.ndarray]:
    """Outlines (k, 3) of the set of points whose flags include ``mask`` in the
    horizontal planes z in zs."""
    step = step or max(ws.resolution, 4.0)
    (x0, x1), (y0, y1), _ = ws.bounds
    x = np.arange(math.floor(x0 / step), math.ceil(x1 / step) + 1) * step
    y = np.arange(math.floor(y0 / step), math.ceil(y1 / step) + 1) * step
    out = []
    for zz in zs:
        fl = plane(ws.robot, ws.limits, x, y, axis="z", at=float(zz)).flags
        for ln in _lines(x, y, ((fl & mask) == mask).astype(float), 0.5):
            out.append(np.column_stack([ln, np.full(len(ln), float(zz))]))
    return out


def _robot_xz(ax, ws: WorkspaceScan, z: float) -> None:
    """The robot at (0, 0, z), seen along y: base, upper arms, forearms, platform."""
    try:
        links = ws.robot.links(np.array([0.0, 0.0, z]))
    except ValueError:
        return
    base, elbow, joint = links.base, links.elbow, links.joint
    for i in range(3):
        ax.plot([base[i, 0], elbow[i, 0]], [base[i, 2], elbow[i, 2]], color="0.25", lw=2.2,
                solid_capstyle="round", zorder=5)
        ax.plot([elbow[i, 0], joint[i, 0]], [elbow[i, 2], joint[i, 2]], color="0.45", lw=1.2, zorder=5)
    ax.plot([-ws.robot.R, ws.robot.R], [0, 0], color="0.1", lw=3, zorder=5)
    ax.plot([joint[:, 0].min(), joint[:, 0].max()], [z + ws.robot.lE] * 2, color="0.1", lw=2.5, zorder=5)


def _cylinder_xz(ax, cyl: Optional[Cylinder], label: bool = True) -> None:
    if cyl is None:
        return
    r, zb, zt = cyl.radius_mm, cyl.z_bottom_mm, cyl.z_top_mm
    ax.plot([-r, r, r, -r, -r], [zb, zb, zt, zt, zb], color=CYL, lw=1.6, zorder=6,
            label=f"largest cylinder Ø{cyl.diameter_mm:.0f} x {cyl.height_mm:.0f} mm" if label else None)


def _outline(ax, x, y, field, level, **kw) -> None:
    for k, ln in enumerate(_lines(x, y, field, level)):
        ax.plot(ln[:, 0], ln[:, 1], **(kw if k == 0 else {**kw, "label": None}))


def _mapped(ax, fig, x, z, values, mask, cmap, label, vmin=None, vmax=None, norm=None):
    data = np.ma.masked_where(~mask | ~np.isfinite(values), values)
    extent = (x[0], x[-1], z[0], z[-1])
    im = ax.imshow(data, origin="lower", extent=extent, cmap=cmap, vmin=vmin, vmax=vmax, norm=norm,
                   interpolation="nearest", aspect="equal")
    fig.colorbar(im, ax=ax, label=label, shrink=0.75)
    return im


def plot_report(ws: WorkspaceScan, cyl: Optional[Cylinder], rep: dict, path: str, *,
                dpi: int = 130) -> str:
    """Draw the report's figure into path (PNG); returns the path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap, TwoSlopeNorm
    from matplotlib.patches import Patch

    lim = ws.limits
    x, z, sec = sections(ws)
    cat = _category(sec.flags)
    ik = (sec.flags & REACHABLE) != 0
    wsp = (sec.flags & WORKSPACE) == WORKSPACE
    usable = (sec.flags == USABLE).astype(float)
    zc = cyl.z_mid_mm if cyl is not None else float(np.nanmean(ws.z_extent()))
    (x0, x1), (y0, y1), (z0, z1) = ws.bounds
    step = min(ws.resolution, 2.5)
    gx = np.arange(math.floor(x0 / step), math.ceil(x1 / step) + 1) * step
    gy = np.arange(math.floor(y0 / step), math.ceil(y1 / step) + 1) * step
    mid = plane(ws.robot, lim, gx, gy, axis="z", at=zc)

    fig = plt.figure(figsize=(18, 15.5), layout="constrained")
    grid = fig.add_gridspec(3, 3)
    cmap_cat = ListedColormap(CATEGORY_COLOURS)
    r = rb = rep["robot"]
    title = (f"deltakins workspace: R={rb['R_mm']:g}, r={rb['r_mm']:g}, l1={rb['l1_mm']:g}, "
             f"l2={rb['l2_mm']:g}, lE={r['lE_mm']:g} mm"
             + (f"  —  {rep['config']}" if rep.get("config") else ""))
    vol = f"workspace {rep['volume_mm3'] / 1e9:.3f} m³, usable {rep['usable_volume_mm3'] / 1e9:.3f} m³"
    if cyl is not None:
        vol += (f", largest cylinder Ø{cyl.diameter_mm:.1f} x {cyl.height_mm:.1f} mm "
                f"(z {cyl.z_bottom_mm:.1f} .. {cyl.z_top_mm:.1f})")
    vol += f", GCI {rep['gci']:.3f}"
    fig.suptitle(title + "\n" + vol, fontsize=15)

    # 1: the section through the axis
    ax = fig.add_subplot(grid[0, 0])
    ax.imshow(cat, origin="lower", extent=(x[0], x[-1], z[0], z[-1]), cmap=cmap_cat, vmin=-0.5,
              vmax=3.5, interpolation="nearest")
    _cylinder_xz(ax, cyl)
    _robot_xz(ax, ws, zc)
    ax.set_xlim(x[0], x[-1])
    top = z[-1]
    try:
        top = max(top, float(ws.robot.links(np.array([0.0, 0.0, zc])).elbow[:, 2].max()) + 60.0, 60.0)
    except ValueError:
        pass
    ax.set_ylim(z[0], top)
    ax.set_title("section y = 0 through the axis\n(the robot at the cylinder's middle)")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("z, mm")
    handles = [Patch(facecolor=c, edgecolor="0.6", label=n) for c, n in
               zip(CATEGORY_COLOURS[1:], CATEGORY_NAMES[1:])]
    if cyl is not None:
        handles.append(plt.Line2D([], [], color=CYL, lw=1.6, label="largest cylinder"))
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)

    # 2: horizontal sections
    ax = fig.add_subplot(grid[0, 1])
    ax.imshow(_category(mid.flags), origin="lower", extent=(gx[0], gx[-1], gy[0], gy[-1]),
              cmap=cmap_cat, vmin=-0.5, vmax=3.5, interpolation="nearest")
    if cyl is not None:
        levels = [(cyl.z_top_mm, "#ff7f00", "top"), (cyl.z_bottom_mm, "#6a3d9a", "bottom")]
        for zz, colour, name in levels:
            pl = plane(ws.robot, lim, gx, gy, axis="z", at=zz)
            _outline(ax, gx, gy, (pl.flags == USABLE).astype(float), 0.5, color=colour, lw=1.2,
                     label=f"usable at the cylinder's {name}, z = {zz:.0f}")
        t = np.linspace(0, 2 * np.pi, 361)
        ax.plot(cyl.radius_mm * np.cos(t), cyl.radius_mm * np.sin(t), color=CYL, lw=1.6,
                label=f"cylinder Ø{cyl.diameter_mm:.1f}")
        ax.legend(loc="lower center", fontsize=8, framealpha=0.9)
    ax.set_title(f"section z = {zc:.0f} mm (the cylinder's middle)")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("y, mm")

    # 3: 3D
    ax = fig.add_subplot(grid[0, 2], projection="3d")
    zlo, zhi = ws.z_extent(usable=True)
    if math.isfinite(zlo):
        levels = np.linspace(zlo + 2 * ws.resolution, zhi - ws.resolution, 8)
        for ln, colour in ((ln, plt.cm.viridis((ln[0, 2] - zlo) / max(zhi - zlo, 1e-9)))
                           for ln in rings(ws, levels) if len(ln) >= 12):
            ax.plot(ln[:, 0], ln[:, 1], ln[:, 2], color=colour, lw=1.0)
        for ln in meridians(ws, 6):
            if len(ln) >= 12:
                ax.plot(ln[:, 0], ln[:, 1], ln[:, 2], color="0.45", lw=0.5)
    if cyl is not None:
        t = np.linspace(0, 2 * np.pi, 121)
        for zz in (cyl.z_bottom_mm, cyl.z_top_mm):
            ax.plot(cyl.radius_mm * np.cos(t), cyl.radius_mm * np.sin(t), np.full_like(t, zz),
                    color=CYL, lw=1.6)
        for a in np.linspace(0, 2 * np.pi, 12, endpoint=False):
            ax.plot([cyl.radius_mm * math.cos(a)] * 2, [cyl.radius_mm * math.sin(a)] * 2,
                    [cyl.z_bottom_mm, cyl.z_top_mm], color=CYL, lw=0.8)
    ax.set_title("usable workspace: sections at 8 heights, 6 meridians;\nthe cylinder (red)")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("y, mm")
    ax.set_zlabel("z, mm")
    uext = np.array(ws.extent(usable=True)) if math.isfinite(zlo) else np.array(ws.bounds)
    span = (uext[:, 1] - uext[:, 0]).max() / 2
    centre = uext.mean(axis=1)
    ax.set_xlim(centre[0] - span, centre[0] + span)
    ax.set_ylim(centre[1] - span, centre[1] + span)
    ax.set_zlim(centre[2] - span, centre[2] + span)
    ax.set_box_aspect((1, 1, 1))
    ax.view_init(elev=20, azim=-55)
    from matplotlib.ticker import MaxNLocator
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))

    def decorate(ax, title, outline_ws=True):
        if outline_ws:
            _outline(ax, x, z, wsp.astype(float), 0.5, color="0.3", lw=0.8)
        _outline(ax, x, z, usable, 0.5, color="#1f78b4", lw=1.0)
        _cylinder_xz(ax, cyl, label=False)
        ax.set_title(title)
        ax.set_xlabel("x, mm")
        ax.set_ylabel("z, mm")
        ax.set_xlim(x[0], x[-1])
        ax.set_ylim(z[0], z[-1])

    # 4: conditioning
    ax = fig.add_subplot(grid[1, 0])
    _mapped(ax, fig, x, z, sec.conditioning, wsp, "viridis", "1/cond(J)", 0.0,
            float(np.nanmax(np.where(wsp, sec.conditioning, np.nan))))
    if lim.min_conditioning > 0:
        _outline(ax, x, z, np.where(ik, sec.conditioning, np.nan), lim.min_conditioning,
                 color="w", lw=1.0, ls="--")
    decorate(ax, "conditioning 1/cond(J), y = 0\n(white dashed: MIN_CONDITIONING)")

    # 5, 6: determinants and the singular surfaces
    for col, values, name, what in ((1, sec.det_x, "det J_x (unit rows)", "direct"),
                                    (2, sec.det_theta, "det J_θ (normalised)", "inverse")):
        ax = fig.add_subplot(grid[1, col])
        finite = np.where(ik, values, np.nan)
        m = float(np.nanmax(np.abs(finite))) if np.isfinite(finite).any() else 1.0
        _mapped(ax, fig, x, z, values, ik, "RdBu_r", name, norm=TwoSlopeNorm(0.0, -m, m))
        _outline(ax, x, z, finite, 0.0, color="k", lw=1.3)
        _outline(ax, x, z, ik.astype(float), 0.5, color="k", lw=0.8, ls=":")
        decorate(ax, f"{name}, y = 0\n(black: the {what} singular surface, det = 0)")

    # 7, 8: speed
    vunit = lim.speed_unit
    ax = fig.add_subplot(grid[2, 0])
    vmax = float(np.nanmax(np.where(wsp, sec.speed, np.nan)))
    _mapped(ax, fig, x, z, sec.speed, wsp, "plasma", f"tool speed in every direction, {vunit}", 0.0, vmax)
    decorate(ax, "tool speed available in every direction, y = 0\n(joints at MAX_VELOCITY)")
    ax = fig.add_subplot(grid[2, 1])
    wmid = (mid.flags & WORKSPACE) == WORKSPACE
    _mapped(ax, fig, gx, gy, mid.speed, wmid, "plasma", f"tool speed, {vunit}", 0.0, vmax)
    _outline(ax, gx, gy, (mid.flags == USABLE).astype(float), 0.5, color="#1f78b4", lw=1.0)
    if cyl is not None:
        t = np.linspace(0, 2 * np.pi, 361)
        ax.plot(cyl.radius_mm * np.cos(t), cyl.radius_mm * np.sin(t), color=CYL, lw=1.6)
    ax.set_title(f"tool speed available in every direction\nz = {zc:.0f} mm")
    ax.set_xlabel("x, mm")
    ax.set_ylabel("y, mm")

    # 9: force
    ax = fig.add_subplot(grid[2, 2])
    fmax = float(np.nanpercentile(np.where(wsp, sec.force, np.nan), 99))
    _mapped(ax, fig, x, z, sec.force, wsp, "cividis", f"tool force in every direction, {lim.force_unit}",
            0.0, fmax)
    decorate(ax, "tool force available in every direction, y = 0\n"
             f"({'joints at MAX_TORQUE' if lim.max_torque else 'per N m on every joint'})")

    tr = rep["transmission"]
    note = [f"Workspace: the inverse kinematics solves the point with every joint in [MIN_LIMIT, MAX_LIMIT]; "
            f"usable: also the passive joints within their limits and 1/cond(J) >= {lim.min_conditioning:g}.",
            "cond(J): the 2-norm condition number of J (xdot = J thetadot); J is in mm/rad throughout, so it "
            "needs no characteristic length.  GCI: mean 1/cond over the volume.",
            f"Speed: least over directions of the tool speed with |thetadot_i| <= MAX_VELOCITY; >= "
            f"{_f(tr['min_speed_cylinder_mm_s'])} in the cylinder.  Force: likewise with |tau_i| <= "
            f"{'MAX_TORQUE' if lim.max_torque else '1 N m'}; >= {_f(tr['min_force_cylinder_N'], 3)} "
            "in the cylinder."]
    fig.supxlabel("\n".join(note), fontsize=10, color="0.25")
    fig.savefig(path, dpi=dpi, bbox_inches="tight", format="png")  # (path may be a temporary name)
    plt.close(fig)
    return path


def _f(v, digits: int = 0) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


