"""A program drawn as the paper's controller draws it when it is loaded: the planned
path in 3D and from above, coloured by the tool's speed, with the violations that
``deltakins check`` finds marked on it.  Needs matplotlib (``pip install
deltakins[viz]``)."""
from __future__ import annotations

import math

import numpy as np

from .config import mm_per_unit
from .files import Outputs
from .pipeline import HOME, Machine, Program, plan, verify

#: points drawn at most, of the programmed path and of the planned one each (a long
#: program is drawn from every k-th sample)
MAX_DRAWN = 200_000


def preview(program, config, out_png, *, start=HOME, max_lines=None) -> dict:
    """Draw the program into out_png; returns what was drawn (duration, violations)."""
    machine = Machine.from_config(config, max_lines=max_lines)
    with Outputs([program, machine.ini.path]) as outputs:
        tmp = outputs.claim(out_png, "--png")
        verified = verify(machine, program, start=start, keep_samples=MAX_DRAWN)
        outputs.refuse_inputs(verified.files)
        return _draw(machine, program, verified, start, tmp)


def _draw(machine: Machine, program, verified, start, out_png) -> dict:
    import matplotlib

    from .planner import Arc, Line

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import LineCollection

    violations = verified.violations
    u = machine.units  # the machine's length unit: the drawing's
    every = 2.0 / mm_per_unit(u)  # 2 mm
    # the programmed path, sampled: drawn even where it cannot be planned
    geometry = [it.at(np.linspace(0.0, it.length, max(2, min(int(it.length / every), MAX_DRAWN) + 1)))
                for it in Program(machine, program, start).items() if isinstance(it, (Line, Arc))]
    pts = np.empty((0, 4))
    t = np.empty(0)
    if verified.planned:
        # a long program is planned again and drawn from every k-th sample
        step = max(1, int(math.ceil(verified.duration / machine.period / MAX_DRAWN)))
        drawn = [(b.points[::step], b.t[::step]) for b in plan(machine, program, verified, start)]
        if drawn:
            pts = np.concatenate([p for p, _ in drawn])
            t = np.concatenate([tt for _, tt in drawn])
    fig = plt.figure(figsize=(13, 6))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    top = fig.add_subplot(1, 2, 2)
    allg = np.concatenate(geometry) if geometry else np.zeros((1, 4))
    extent = np.ptp(allg[:, :3], axis=0)
    # the flat view: from above, or from the front for a program in a vertical plane
    h = 1 if extent[1] >= 0.2 * max(extent[2], 1e-9) else 2
    for g in geometry:
        ax3.plot(g[:, 0], g[:, 1], g[:, 2], color="0.75", lw=0.8)
        top.plot(g[:, 0], g[:, h], color="0.75", lw=0.8)
    if len(t) > 1:
        dt = np.diff(t)
        keep = dt > 1e-9
        speed = np.zeros(len(t) - 1)
        speed[keep] = np.linalg.norm(np.diff(pts[:, :3], axis=0)[keep], axis=1) / dt[keep]
        segs = np.stack([pts[:-1, :3], pts[1:, :3]], axis=1)
        norm = plt.Normalize(0, max(float(speed.max()), 1e-9))
        from mpl_toolkits.mplot3d.art3d import Line3DCollection
        ax3.add_collection3d(Line3DCollection(segs, array=speed, cmap="viridis", norm=norm, lw=1.5))
        lc = LineCollection(list(segs[:, :, [0, h]]), array=speed, cmap="viridis", norm=norm, lw=1.5)
        top.add_collection(lc)
        fig.colorbar(lc, ax=top, label=f"tool speed, {u}/s")
    lo, hi = allg[:, :3].min(axis=0), allg[:, :3].max(axis=0)
    pad = 0.05 * max(float((hi - lo).max()), 1.0)
    ax3.set_xlim(lo[0] - pad, hi[0] + pad)
    ax3.set_ylim(lo[1] - pad, hi[1] + pad)
    ax3.set_zlim(lo[2] - pad, hi[2] + pad)
    top.set_xlim(lo[0] - pad, hi[0] + pad)
    top.set_ylim(lo[h] - pad, hi[h] + pad)
    if violations:
        vp = np.array([v.point for v in violations])
        ax3.scatter(vp[:, 0], vp[:, 1], vp[:, 2], c="red", marker="x", s=60)
        top.scatter(vp[:, 0], vp[:, h], c="red", marker="x", s=60, label="violation (line)")
        for v in violations[:12]:
            top.annotate(f"{v.line}", (v.point[0], v.point[h]), color="red", fontsize=8)
        top.legend(loc="upper right")
    ax3.set_xlabel(f"x, {u}")
    ax3.set_ylabel(f"y, {u}")
    ax3.set_zlabel(f"z, {u}")
    top.set_xlabel(f"x, {u}")
    top.set_ylabel(f"y, {u}" if h == 1 else f"z, {u}")
    top.set_aspect("equal")
    top.set_title("from above" if h == 1 else "from the front")
    duration = float(t[-1]) if len(t) else float("nan")
    timing = f"{duration:.2f} s" if len(t) else "cannot be planned (grey: as programmed)"
    ax3.set_title(f"{program}: {timing}, {len(violations)} violation(s)")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110, format="png")
    plt.close(fig)
    return {"duration": duration, "violations": violations}
