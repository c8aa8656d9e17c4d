"""The workspace report in rerun (``pip install deltakins[viewer]``; imported only for
``--rrd``).  Everything is static, under ``/workspace``:

* ``/workspace/usable``: the usable workspace's boundary voxels (Points3D, decimated),
  coloured by the conditioning 1/cond(J);
* ``/workspace/reachable``: the workspace's (joint limits only) boundary voxels, grey;
* ``/workspace/cylinder``: the largest cylinder (Cylinders3D);
* ``/workspace/robot``: the robot at the cylinder's middle (LineStrips3D);
* ``/workspace/maps/<name>``: the section y = 0 of each map (conditioning, det_x,
  det_theta, speed, force) as a point cloud in its plane (the 3D view shows the
  conditioning; the others are a click away), and ``/workspace/images/<name>`` the
  same as an image;
* ``/workspace/report``: the summary (TextDocument, markdown).
"""
from __future__ import annotations

from typing import List, Optional

import numpy as np

from .cylinder import Cylinder
from .grid import VALUES, WORKSPACE, WorkspaceScan, evaluate

__all__ = ["record", "colormap", "boundary_voxels"]

# viridis and a blue-white-red ramp, a few stops each (no matplotlib needed)
VIRIDIS = np.array([[68, 1, 84], [72, 40, 120], [62, 74, 137], [49, 104, 142], [38, 130, 142],
                    [31, 158, 137], [53, 183, 121], [109, 205, 89], [180, 222, 44], [253, 231, 37]],
                   float)
DIVERGING = np.array([[5, 48, 97], [67, 147, 195], [247, 247, 247], [214, 96, 77], [103, 0, 31]], float)


def colormap(values: np.ndarray, lo: float, hi: float, stops: np.ndarray = VIRIDIS) -> np.ndarray:
    """uint8 RGB of values on [lo, hi] (NaN: transparent-looking white)."""
    v = np.asarray(values, float)
    t = np.clip((v - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    t = np.where(np.isfinite(t), t, 0.0)
    pos = t * (len(stops) - 1)
    i = np.minimum(pos.astype(int), len(stops) - 2)
    f = (pos - i)[..., None]
    rgb = stops[i] * (1 - f) + stops[i + 1] * f
    rgb[~np.isfinite(v)] = 255.0
    return rgb.astype(np.uint8)


def boundary_voxels(mask: np.ndarray) -> np.ndarray:
    """The voxels of mask (nz, ny, nx) with a face neighbour outside it."""
    inner = mask.copy()
    for axis in range(3):
        for shift in (1, -1):
            inner &= np.roll(mask, shift, axis=axis)
    edge = np.zeros_like(mask)
    edge[1:-1, 1:-1, 1:-1] = True
    return mask & ~(inner & edge)


def _coords(ws: WorkspaceScan, idx: np.ndarray) -> np.ndarray:
    k, j, i = idx
    return np.column_stack([ws.x[i], ws.y[j], ws.z[k]])


def _decimate(pts: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    if len(pts) <= n:
        return pts
    keep = np.random.default_rng(seed).choice(len(pts), n, replace=False)
    return pts[np.sort(keep)]


def record(ws: WorkspaceScan, cyl: Optional[Cylinder], rep: dict, path: str, *,
           max_points: int = 150_000, summary_lines: Optional[List[str]] = None) -> str:
    """Write the recording to path (.rrd); returns the path."""
    import rerun as rr
    import rerun.blueprint as rrb

    rec = rr.RecordingStream("deltakins-workspace")
    bp = rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="workspace", origin="/workspace",
                              contents=["+ /workspace/**", "- /workspace/images/**",
                                        *(f"- /workspace/maps/{n}" for n in VALUES[1:])]),
            rrb.Vertical(
                rrb.Tabs(*(rrb.Spatial2DView(name=f"{name}, y = 0", origin=f"/workspace/images/{name}")
                           for name in VALUES)),
                rrb.TextDocumentView(name="report", origin="/workspace/report"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )
    rec.set_sinks(rr.FileSink(path), default_blueprint=bp)
    rec.log("/workspace", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)

    usable = ws.usable
    pts = _decimate(_coords(ws, np.nonzero(boundary_voxels(usable))), max_points)
    if len(pts):
        ev = evaluate(ws.robot, ws.limits, pts)
        rec.log("/workspace/usable", rr.Points3D(pts, colors=colormap(ev.conditioning, 0.0, 0.5),
                                                  radii=0.45 * ws.resolution), static=True)
    wsm = ws.workspace & ~usable
    pts = _decimate(_coords(ws, np.nonzero(boundary_voxels(ws.workspace) & wsm)), max_points // 2)
    if len(pts):
        rec.log("/workspace/reachable", rr.Points3D(pts, colors=[(170, 170, 170)],
                                                     radii=0.35 * ws.resolution), static=True)
    if cyl is not None:
        rec.log("/workspace/cylinder", rr.Cylinders3D(
            lengths=[cyl.height_mm], radii=[cyl.radius_mm], centers=[[0.0, 0.0, cyl.z_mid_mm]],
            colors=[(227, 26, 28)], labels=[f"Ø{cyl.diameter_mm:.1f} x {cyl.height_mm:.1f} mm"]),
            static=True)
        try:
            links = ws.robot.links(np.array([0.0, 0.0, cyl.z_mid_mm]))
            strips = [[links.base[i], links.elbow[i], links.joint[i]] for i in range(3)]
            strips.append(list(links.joint) + [links.joint[0]])
            rec.log("/workspace/robot", rr.LineStrips3D(strips, colors=[(60, 60, 60)], radii=6.0),
                    static=True)
        except ValueError:
            pass
    # the maps in the section through the axis, as points in their plane and as images
    from .plots import sections
    step = max(ws.resolution, 4.0)
    x, z, sec = sections(ws, step)
    X, Z = np.meshgrid(x, z)
    inside = (sec.flags & WORKSPACE) == WORKSPACE
    ik = sec.flags != 0
    ranges = {"conditioning": (0.0, 0.5, VIRIDIS, inside), "speed": (0.0, None, VIRIDIS, inside),
              "force": (0.0, None, VIRIDIS, inside), "det_x": (-1.0, 1.0, DIVERGING, ik),
              "det_theta": (-1.0, 1.0, DIVERGING, ik)}
    for name in VALUES:
        values = getattr(sec, name)
        lo, hi, stops, mask = ranges[name]
        if hi is None:
            finite = values[mask & np.isfinite(values)]
            hi = float(np.percentile(finite, 99)) if len(finite) else 1.0
        img = colormap(np.where(mask, values, np.nan), lo, hi, stops)
        rec.log(f"/workspace/images/{name}", rr.Image(img[::-1]), static=True)
        sel = mask & np.isfinite(values)
        plane_pts = np.column_stack([X[sel], np.zeros(int(sel.sum())), Z[sel]])
        rec.log(f"/workspace/maps/{name}", rr.Points3D(plane_pts, colors=img[sel], radii=0.5 * step),
                static=True)
    text = "\n".join(summary_lines or [])
    rec.log("/workspace/report", rr.TextDocument(f"```\n{text}\n```", media_type=rr.MediaType.MARKDOWN),
            static=True)
    rec.flush()
    del rec
    return path

