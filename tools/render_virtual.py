"""Render docs/virtual_robot.png and docs/virtual_plots.png: the virtual robot
(deltakins.targets.virtual.geometry) running gcode/pick_and_place.ngc on configs/sim.ini.

`deltakins.run.run_program` executes the program through sim.ini's HAL with a trace;
virtual_robot.png draws the robot at three poses of it (at the first pick, on a
traverse with the 4th axis turning, at a place) with the programmed path and the
config's obstacles; virtual_plots.png the signals the rerun viewer plots under /plots:
the joint angles, the joint velocities, the passive joint angles with their [KINS]
limits, and the tool speed.  Run from anywhere: python tools/render_virtual.py
"""
import csv
import sys
import tempfile
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402

from deltakins.check import CheckConfig  # noqa: E402
from deltakins.gcode import interpret  # noqa: E402
from deltakins.planner import Arc, Line, segments  # noqa: E402
from deltakins.run import home_point, run_program  # noqa: E402
from deltakins.targets.virtual.geometry import (  # noqa: E402
    BoxShape,
    obstacle_shapes,
    parallelogram_width,
    robot_geometry,
)

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = ROOT / "gcode" / "pick_and_place.ngc"
CONFIG = ROOT / "configs" / "sim.ini"
CHAIN_COLOURS = ("tab:blue", "tab:orange", "tab:green")
POSE_COLOURS = ("tab:purple", "tab:brown", "tab:cyan")


def read_trace(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    head, body = rows[0], np.array(rows[1:], dtype=float)
    return {name: body[:, k] for k, name in enumerate(head)}


def pick_poses(tr):
    """Three sample indices: at the bottom of the first pick, halfway along the traverse
    to the second place (X300 Y150, A turning 0 -> 90), at the third place (X200 Y-150,
    A180)."""
    x, y, z, line = tr["x"], tr["y"], tr["z"], tr["line"]
    pick = int(np.argmax((line == 21) & (z < -1149.9)))
    # the G0 X#1 Y#2 A#3 moves (line 24), one run of samples each: the second is to (300, 150)
    on24 = np.flatnonzero(line == 24)
    runs = np.split(on24, np.flatnonzero(np.diff(on24) > 1) + 1)
    traverse = int(runs[1][len(runs[1]) // 2])
    third = int(np.argmax((np.abs(x - 200) < 0.01) & (np.abs(y + 150) < 0.01) & (z < -1139.9)))
    return [(pick, "at the pick"), (traverse, "traversing, A turning"), (third, "at a place")]


def programmed_path(cfg):
    start = home_point(cfg.ini, cfg.robot)
    parts = [it.at(np.linspace(0.0, it.length, max(2, int(it.length / 5) + 1)))
             for it in segments(interpret(str(PROGRAM)), start=tuple(start))
             if isinstance(it, (Line, Arc))]
    return np.concatenate(parts)


def draw_box(ax, box: BoxShape):
    lo, hi = box.min, box.max
    c = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    bottom = [(*p, lo[2]) for p in c]
    top = [(*p, hi[2]) for p in c]
    faces = [bottom, top] + [[bottom[k], bottom[(k + 1) % 4], top[(k + 1) % 4], top[k]] for k in range(4)]
    ax.add_collection3d(Poly3DCollection(faces, facecolor=(0.55, 0.55, 0.6, 0.18),
                                         edgecolor=(0.3, 0.3, 0.35, 0.6), lw=0.6))


def draw_cylinder(ax, cyl):
    t = np.linspace(0.0, 2 * np.pi, 40)
    zz = np.array([cyl.z_min, cyl.z_max])
    X = cyl.center[0] + cyl.radius * np.cos(t)[None, :] + 0 * zz[:, None]
    Y = cyl.center[1] + cyl.radius * np.sin(t)[None, :] + 0 * zz[:, None]
    Z = zz[:, None] + 0 * t[None, :]
    ax.plot_surface(X, Y, Z, color=(0.8, 0.35, 0.3), alpha=0.35, lw=0)
    for z in zz:
        ax.plot(X[0], Y[0], np.full_like(t, z), color=(0.6, 0.2, 0.2), lw=0.6)


def clip_segments(seg, lo, hi):
    """The parts of segments (N, 2, 3) inside the box lo..hi (Liang-Barsky; mplot3d
    does not clip to the axes)."""
    p, d = seg[:, 0], seg[:, 1] - seg[:, 0]
    t0, t1 = np.zeros(len(seg)), np.ones(len(seg))
    for pk, qk in ((-d, p - lo), (d, hi - p)):   # inside where pk * t <= qk, per axis
        with np.errstate(divide="ignore", invalid="ignore"):
            r = qk / pk
        t0 = np.maximum(t0, np.where(pk < 0, r, -np.inf).max(axis=1))
        t1 = np.minimum(t1, np.where(pk > 0, r, np.inf).min(axis=1))
        t1 = np.where(((pk == 0) & (qk < 0)).any(axis=1), -1.0, t1)
    keep = t0 < t1
    return np.stack([p + t0[:, None] * d, p + t1[:, None] * d], axis=1)[keep]


def draw_robot(ax, g, k, box=None):
    """Sample k of the geometry g; with box = (lo, hi), only what is inside it."""
    def segs(arr, **kw):
        arr = arr.reshape(-1, 2, 3)
        if box is not None:
            arr = clip_segments(arr, *box)
        if len(arr):
            ax.add_collection3d(Line3DCollection(arr, **kw))

    if box is None:
        ax.add_collection3d(Poly3DCollection([g.base_triangle[k, :3]], facecolor=(0.5, 0.5, 0.5, 0.25),
                                             edgecolor="none"))
        ax.plot(*g.base_outline[k].T, color="0.35", lw=1.2)
        segs(g.motors[k], colors="0.15", lw=7, capstyle="butt")
        ax.scatter(*g.elbows[k].T, color="k", s=8, depthshade=False)
    for i, col in enumerate(CHAIN_COLOURS):
        segs(g.upper_arms[k, i], colors=col, lw=4.5)
        segs(g.rods[k, i], colors=col, lw=1.6)
        segs(g.elbow_links[k, i], colors=col, lw=2.2)
        segs(g.platform_links[k, i], colors=col, lw=2.2)
    ax.add_collection3d(Poly3DCollection([g.platform_outline[k, :6]], facecolor=(0.25, 0.25, 0.25, 0.45),
                                         edgecolor="0.1", lw=0.8))
    segs(g.tool[k], colors="k", lw=2.5)
    segs(g.tool_marker[k], colors="red", lw=3.0)
    ax.scatter(*g.tool_point[k], color="red", s=14, depthshade=False)


def _style(ax, lo, hi, ticks=None, zoom=1.0, elev=14, azim=-62):
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(hi - lo, zoom=zoom)
    ax.view_init(elev=elev, azim=azim)
    if ticks is not None:
        ax.set_xticks(ticks[0])
        ax.set_yticks(ticks[1])
        ax.set_zticks(ticks[2])
    ax.set_xlabel("x, mm", labelpad=-2, fontsize=8)
    ax.set_ylabel("y, mm", labelpad=-2, fontsize=8)
    ax.set_zlabel("z, mm", labelpad=2, fontsize=8)
    ax.tick_params(labelsize=7, pad=0)


def _mm(p):
    return ", ".join(f"{round(v) + 0:d}" for v in p)


def render_robot(cfg, tr, g, poses, path, out):
    shapes = obstacle_shapes(cfg.ini)
    fig = plt.figure(figsize=(17, 5.6))
    grid = fig.add_gridspec(1, 3, left=0.0, right=0.77, bottom=0.06, top=0.9, wspace=0.0)
    lo = np.array([-720.0, -720.0, -1310.0])
    hi = np.array([720.0, 720.0, 420.0])
    ticks = ([-600, -300, 0, 300, 600], [-600, -300, 0, 300, 600], [-1200, -800, -400, 0, 400])
    for n, (k, what) in enumerate(poses):
        ax = fig.add_subplot(grid[0, n], projection="3d", computed_zorder=False)
        for s in shapes:
            (draw_box if isinstance(s, BoxShape) else draw_cylinder)(ax, s)
        ax.plot(*path[:, :3].T, color="0.2", lw=0.8)
        draw_robot(ax, g, k)
        _style(ax, lo, hi, ticks, zoom=1.12)
        ax.set_title(f"{'ABC'[n]}: t = {tr['t'][k]:.2f} s, {what} (line {int(tr['line'][k])})\n"
                     f"tool ({_mm(g.tool_point[k])}) mm, A = {g.a[k] + 0.0:.0f}°, "
                     f"θ = ({', '.join(f'{v:.1f}' for v in g.theta[k])})°", fontsize=9,
                     color=POSE_COLOURS[n], y=0.98)
    # pose B's platform from above: the plate, the rods' ends and cross links, the marker
    k = poses[1][0]
    c = g.platform_center[k]
    ax = fig.add_axes([0.785, 0.13, 0.18, 0.7])
    ax.plot(*path[:, :2].T, color="0.7", lw=0.8, zorder=1)
    for i, col in enumerate(CHAIN_COLOURS):
        for rod in g.rods[k, i]:
            ax.plot(*rod[:, :2].T, color=col, lw=1.6, zorder=2)
        ax.plot(*g.platform_links[k, i][:, :2].T, color=col, lw=3.0, zorder=3,
                solid_capstyle="round")
        label = c[:2] + 2.15 * (g.joints[k, i, :2] - c[:2])
        ax.text(*label, f"chain {i}", color=col, fontsize=8, ha="center", va="center",
                bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))
    ax.fill(*g.platform_outline[k, :6, :2].T, facecolor=(0.25, 0.25, 0.25, 0.35), edgecolor="0.1",
            lw=0.8, zorder=2)
    ax.plot(*g.platform_triangle[k, :, :2].T, color="0.1", lw=0.6, ls=":", zorder=3)
    ax.plot(*g.tool_marker[k][:, :2].T, color="red", lw=3.0, zorder=4, solid_capstyle="round")
    ax.plot(*g.tool_point[k, :2], "o", color="red", ms=4, zorder=5)
    reach = np.linalg.norm(g.tool_marker[k, 1] - g.tool_marker[k, 0])
    ax.plot([c[0], c[0] + 1.25 * reach], [c[1], c[1]], color="red", lw=0.7, ls="--", zorder=4)
    arc = np.radians(np.linspace(0.0, g.a[k], 30))
    ax.plot(c[0] + 0.7 * reach * np.cos(arc), c[1] + 0.7 * reach * np.sin(arc), color="red", lw=0.8)
    mid = np.radians(g.a[k] / 2)
    ax.text(c[0] + 0.95 * reach * np.cos(mid / 2), c[1] + 0.95 * reach * np.sin(mid / 2),
            f" A = {g.a[k]:.0f}°", color="red", fontsize=8, ha="left", va="bottom")
    span = 125.0
    ax.set_xlim(c[0] - span, c[0] + span)
    ax.set_ylim(c[1] - span, c[1] + span)
    ax.set_aspect("equal")
    ax.set_xlabel("x, mm", fontsize=8)
    ax.set_ylabel("y, mm", fontsize=8)
    ax.yaxis.set_label_position("right")
    ax.yaxis.tick_right()
    ax.tick_params(labelsize=7)
    ax.grid(alpha=0.25)
    ax.set_title("B from above: the plate through the rods' ends,\n"
                 "the platform joints (dotted), the 4th-axis marker", fontsize=9, color=POSE_COLOURS[1])
    handles = [plt.Line2D([], [], color=c, lw=4, label=f"chain {i}") for i, c in enumerate(CHAIN_COLOURS)]
    handles += [plt.Line2D([], [], color="0.15", lw=6, label="motor (joint axis)"),
                plt.Line2D([], [], color="red", lw=3, label="tool point, 4th-axis marker"),
                plt.Line2D([], [], color="0.2", lw=1, label="programmed path"),
                plt.Rectangle((0, 0), 1, 1, color=(0.55, 0.55, 0.6, 0.4), label="[OBSTACLE_0] table"),
                plt.Rectangle((0, 0), 1, 1, color=(0.8, 0.35, 0.3, 0.5), label="[OBSTACLE_1] post")]
    fig.legend(handles=handles, loc="lower center", ncol=8, fontsize=8, frameon=False)
    fig.suptitle(f"The virtual robot: gcode/pick_and_place.ngc on configs/sim.ini (R {cfg.robot.R:g}, "
                 f"r {cfg.robot.r:g}, l1 {cfg.robot.l1:g}, l2 {cfg.robot.l2:g} mm, parallelogram "
                 f"width {g.width:g} mm)", fontsize=10)
    fig.savefig(out, dpi=110)
    plt.close(fig)


def render_plots(cfg, tr, poses, out):
    ini, robot = cfg.ini, cfg.robot
    t = tr["t"]
    theta = np.column_stack([tr["j0"], tr["j1"], tr["j2"]])
    xyz = np.column_stack([tr["x"], tr["y"], tr["z"]])
    vel = np.gradient(theta, t, axis=0)
    avel = np.gradient(tr["a"], t)
    speed = np.linalg.norm(np.gradient(xyz, t, axis=0), axis=1)
    swing, elbow = robot.passive_angles(xyz)
    vmax = [ini.number(f"JOINT_{j}", "MAX_VELOCITY") for j in range(4)]

    fig, axes = plt.subplots(3, 2, figsize=(13, 8.2), sharex=True)
    (ax_th, ax_sw), (ax_v, ax_el), (ax_a, ax_s) = axes

    def limits(ax, values, label):
        for v in values:
            ax.axhline(v, color="crimson", lw=0.9, ls="--")
        ax.text(1.0, values[-1], f" {label}", transform=ax.get_yaxis_transform(), color="crimson",
                fontsize=7, va="center", ha="left")

    for j, col in enumerate(CHAIN_COLOURS):
        ax_th.plot(t, theta[:, j], color=col, lw=1, label=f"joint {j}")
        ax_v.plot(t, vel[:, j], color=col, lw=1, label=f"joint {j}")
        ax_sw.plot(t, swing[:, j], color=col, lw=1, label=f"chain {j}")
        ax_el.plot(t, elbow[:, j], color=col, lw=1, label=f"chain {j}")
    limits(ax_th, [cfg.joint_min[0], cfg.joint_max[0]], "MIN/MAX_LIMIT")
    limits(ax_v, [-vmax[0], vmax[0]], "MAX_VELOCITY")
    limits(ax_sw, [-cfg.swing_limit, cfg.swing_limit], "SWING_LIMIT")
    limits(ax_el, [cfg.elbow_min, cfg.elbow_max], "ELBOW_MIN/MAX")
    ax_a.plot(t, tr["a"], color="tab:red", lw=1, label="A, deg")
    ax_a2 = ax_a.twinx()
    ax_a2.plot(t, avel, color="tab:red", lw=0.6, alpha=0.45)
    ax_a2.set_ylabel("A velocity, deg/s (light)", fontsize=8, color="tab:red")
    ax_a.set_ylim(-200, 200)  # both zeros on one line
    ax_a2.set_ylim(-2 * 200, 2 * 200)
    ax_a2.tick_params(labelsize=7)
    ax_s.plot(t, speed, color="k", lw=1)
    limits(ax_s, [ini.number("TRAJ", "MAX_LINEAR_VELOCITY")], "MAX_LINEAR_VELOCITY")

    ax_th.set_ylabel("joint angle θ, deg")
    ax_v.set_ylabel("joint velocity, deg/s")
    ax_a.set_ylabel("4th axis A, deg")
    ax_sw.set_ylabel("passive swing, deg")
    ax_el.set_ylabel("passive elbow angle, deg")
    ax_s.set_ylabel("tool speed, mm/s")
    ax_th.set_title("the actuated joints", fontsize=9, loc="right")
    ax_sw.set_title("the passive joints of the parallelograms (Delta.passive_angles)", fontsize=9,
                    loc="right")
    for ax in (ax_th, ax_sw):
        ax.legend(fontsize=7, loc="upper right", ncol=3)
    for ax in axes.ravel():
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.25)
        for n, (k, _) in enumerate(poses):
            ax.axvline(t[k], color=POSE_COLOURS[n], lw=0.8, alpha=0.8)
    for n, (k, _) in enumerate(poses):
        for ax in (ax_th, ax_sw):
            ax.text(t[k], 0.97, "ABC"[n], transform=ax.get_xaxis_transform(), ha="center",
                    va="top", color=POSE_COLOURS[n], fontsize=8, fontweight="bold",
                    bbox=dict(facecolor="white", edgecolor="none", pad=0.5))
    ax_el.set_ylim(0, 180)
    ax_sw.set_ylim(-1.3 * cfg.swing_limit, 1.3 * cfg.swing_limit)
    for ax in axes[-1]:
        ax.set_xlabel("sim_time, s")
    ax_th.set_xlim(t[0], t[-1])
    fig.suptitle("The virtual robot's plots: gcode/pick_and_place.ngc on configs/sim.ini, a sample per "
                 "servo period (1 ms); dashed: the config's limits; A, B, C: the poses of "
                 "virtual_robot.png", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.97, 1))
    fig.savefig(out, dpi=110)
    plt.close(fig)


def main() -> None:
    cfg = CheckConfig.from_ini(CONFIG)
    with tempfile.TemporaryDirectory() as tmp:
        trace = Path(tmp) / "trace.csv"
        run_program(PROGRAM, CONFIG, trace=str(trace))
        tr = read_trace(trace)
    theta = np.column_stack([tr["j0"], tr["j1"], tr["j2"]])
    g = robot_geometry(cfg.robot, theta, tr["a"], parallelogram_width(cfg.ini))
    poses = pick_poses(tr)
    render_robot(cfg, tr, g, poses, programmed_path(cfg), ROOT / "docs" / "virtual_robot.png")
    render_plots(cfg, tr, poses, ROOT / "docs" / "virtual_plots.png")
    print("wrote docs/virtual_robot.png, docs/virtual_plots.png", file=sys.stderr)


if __name__ == "__main__":
    main()
