"""The virtual robot in rerun: the robot, its paths, the obstacles and the plots, logged
in bulk (``send_columns``, one call per entity for a whole stretch of samples).

Entity paths (timeline ``sim_time``, a duration in seconds):

* ``/robot/base`` (static: the circle and triangle through the actuated joints, the
  motors), ``/robot/platform`` (the platform centre, Points3D) and
  ``/robot/platform/outline``, ``/robot/arms/upper`` (per chain a strip b_i -> elbow),
  ``/robot/arms/forearm`` (per chain the parallelogram as one closed strip: a rod, the
  platform's cross link, the other rod, the elbow's cross link),
  ``/robot/tool`` (platform -> tool point, and the 4th axis' marker),
  ``/robot/tool/tip`` (green while the vacuum is on);
* ``/paths/programmed`` (the commanded tool points) and ``/paths/executed`` (the tool
  through FK of the joints' feedback), ``/world/obstacles/NAME``;
* ``/plots/joints`` (deg), ``/plots/joint_velocity`` (deg/s), ``/plots/joint_jerk``
  (deg/s^3, with [TRAJ]PLANNER_TYPE = 1),
  ``/plots/following_error`` (deg): a series per joint j0, j1, j2, a;
  ``/plots/passive/swing``, ``/plots/passive/elbow`` (a series per chain, deg) and
  ``/plots/passive/limits``; ``/plots/tool_speed`` (mm/s), ``/plots/outputs/vacuum``;
* ``/events``: the vacuum switching, every output an M-code switched (its pin and
  value, its line), the waits (M66: how long, #5399) and every violation (a passive
  joint past its limit, the run aborted), on the timeline.
"""
from __future__ import annotations

import os
import sys
from typing import Callable, List, Optional

import numpy as np

from ...config import Ini, passive_limits
from ...kinematics import Delta
from .geometry import BoxShape, obstacle_shapes, parallelogram_width, robot_geometry

TIMELINE = "sim_time"
JOINTS = ("j0", "j1", "j2", "a")
GREY, GREEN, ORANGE, RED = (150, 150, 150), (40, 200, 80), (230, 140, 30), (220, 50, 50)
PATH_EVERY = 1.0  # s of simulated time between updates of the growing paths


def require_rerun() -> None:
    """--rrd and --viewer need rerun-sdk (an extra): said before the run, not after it."""
    try:
        import rerun  # noqa: F401
    except ImportError:
        raise ImportError("--rrd/--viewer need rerun-sdk: pip install 'deltakins[viewer]'") from None


def has_display() -> bool:
    """Whether a viewer window can open here (X11 or Wayland on Linux)."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def blueprint(jerk: bool = False):
    """The 3D view beside the plots, the event log under them; ``jerk``: the joints'
    jerk plotted too (a config of the jerk-limited planner)."""
    import rerun.blueprint as rrb
    plots = [rrb.TimeSeriesView(name="joints (deg)", origin="/plots/joints"),
             rrb.TimeSeriesView(name="joint velocity (deg/s)", origin="/plots/joint_velocity")]
    if jerk:
        plots.append(rrb.TimeSeriesView(name="joint jerk (deg/s^3)", origin="/plots/joint_jerk"))
    plots += [rrb.TimeSeriesView(name="passive joints (deg)", origin="/plots/passive"),
              rrb.TimeSeriesView(name="tool speed (mm/s)", origin="/plots/tool_speed"),
              rrb.TimeSeriesView(name="following error (deg)", origin="/plots/following_error"),
              rrb.TextLogView(name="events", origin="/events")]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(name="robot", origin="/", contents=["+ /robot/**", "+ /paths/**",
                                                                   "+ /world/**"]),
            rrb.Vertical(*plots),
            column_shares=[3, 2],
        ),
        collapse_panels=False,
    )


class Recorder:
    """One run's recording: to ``rrd`` (a file) and/or a spawned viewer."""

    def __init__(self, ini_path: str, rrd: Optional[str] = None, viewer: bool = False,
                 say: Callable[[str], None] = print, rrd_name: Optional[str] = None,
                 robot: Optional[Delta] = None):
        """``rrd``: the file the recording goes to; ``rrd_name``: its name to the user
        (the run records to a temporary file renamed to it when complete); ``robot``:
        the machine's kinematics as the run has them (the kinematics module's pins),
        else [KINS]'s."""
        import rerun as rr
        self.rr = rr
        ini = Ini.read(ini_path)
        self.robot = robot if robot is not None else Delta.from_ini(ini)
        self.width = parallelogram_width(ini)
        # the check's passive limits, read as it reads them: the viewer flags what it refuses
        self.swing_limit, lo, hi, _ = passive_limits(ini)
        self.elbow_range = (lo, hi)
        self.rec = rr.RecordingStream("deltakins")
        self.live = False  # a viewer watches: the paths grow as the run goes
        sinks: List = []
        if viewer:
            if has_display():
                self.rec.spawn(connect=False)
                sinks.append(rr.GrpcSink())
                self.live = True
            else:
                say("no display here: the viewer cannot open" +
                    (f"; recording to {rrd_name or rrd}" if rrd else "; nothing is shown (add --rrd OUT.rrd to record)"))
        if rrd:
            sinks.append(rr.FileSink(rrd))
        self.active = bool(sinks)
        if not self.active:
            return
        from ...planner.plan import planner_type

        # [TRAJ]PLANNER_TYPE = 1: the joints' jerk is plotted, by third differences of
        # the samples the recording gets (each an average of the servo samples' jerks
        # between them: never above the largest of those)
        self.jerk = planner_type(ini) == 1
        self._recent = None  # (times, joints): the last three samples, for the jerk
        self.rec.set_sinks(*sinks, default_blueprint=blueprint(self.jerk))
        self._last = None          # the last sample of the previous stretch: (t, joints)
        self._vacuum = None        # the vacuum's last state, for its switching events
        self._over = np.zeros(6, dtype=bool)   # passive joints past a limit (events once each)
        self._programmed: List[np.ndarray] = []
        self._executed: List[np.ndarray] = []
        self._path_t = -np.inf
        self._t_first = self._t_last = None
        self._static(ini)

    # -- what does not move ----------------------------------------------------------------

    def _static(self, ini: Ini) -> None:
        rr, rec = self.rr, self.rec
        g = robot_geometry(self.robot, np.zeros((1, 3)), 0.0, self.width)
        rec.log("/robot/base", rr.LineStrips3D([g.base_outline[0], g.base_triangle[0]], colors=[GREY]),
                static=True)
        rec.log("/robot/base/motors", rr.LineStrips3D(list(g.motors[0]), radii=[18.0], colors=[(70, 70, 90)]),
                static=True)
        for shape in obstacle_shapes(ini):
            path = f"/world/obstacles/{shape.name}"
            if isinstance(shape, BoxShape):
                rec.log(path, rr.Boxes3D(centers=[shape.center], half_sizes=[shape.half_size],
                                         colors=[(120, 120, 200)], labels=[shape.name]), static=True)
            else:
                rec.log(path, rr.Cylinders3D(lengths=[shape.length], radii=[shape.radius],
                                             centers=[shape.center], colors=[(120, 120, 200)],
                                             labels=[shape.name]), static=True)
        for path, names in (("/plots/joints", JOINTS), ("/plots/joint_velocity", JOINTS),
                            ("/plots/following_error", JOINTS),
                            ("/plots/passive/swing", [f"swing {i}" for i in range(3)]),
                            ("/plots/passive/elbow", [f"elbow {i}" for i in range(3)])):
            rec.log(path, rr.SeriesLines(names=list(names)), static=True)
        rec.log("/plots/passive/limits", rr.SeriesLines(colors=[RED] * 3, names=["swing limit", "elbow min",
                                                                                "elbow max"]), static=True)

    # -- a stretch of samples ------------------------------------------------------------

    def add(self, t: np.ndarray, joints: np.ndarray, commanded: np.ndarray, speed: np.ndarray,
            ferror: np.ndarray, vacuum: np.ndarray) -> None:
        """Samples at times t (s): the joints' feedback (T, 4) deg, the commanded tool
        point (T, 3) mm, the tool speed (T,) mm/s, the following errors (T, 4) deg and
        the vacuum output (T,)."""
        if not self.active or len(t) == 0:
            return
        rr, rec = self.rr, self.rec
        t = np.asarray(t, dtype=np.float64)
        if self._t_first is None:
            self._t_first = t[0]
        times = [rr.TimeColumn(TIMELINE, duration=t)]
        n = len(t)
        g = robot_geometry(self.robot, joints[:, :3], joints[:, 3], self.width)
        send = rec.send_columns
        send("/robot/platform", times, rr.Points3D.columns(positions=g.platform_center))
        send("/robot/platform/outline", times,
             rr.LineStrips3D.columns(strips=self._strips(g.platform_outline)).partition([1] * n))
        # each chain's upper arm, and its parallelogram as one closed strip: rod, cross
        # link at the platform, the other rod, cross link at the elbow
        send("/robot/arms/upper", times,
             rr.LineStrips3D.columns(strips=self._strips(g.upper_arms.reshape(-1, 2, 3))).partition([3] * n))
        loop = np.stack([g.rods[:, :, 0, 0], g.rods[:, :, 0, 1], g.rods[:, :, 1, 1], g.rods[:, :, 1, 0],
                         g.rods[:, :, 0, 0]], axis=2)  # (T, 3, 5, 3)
        send("/robot/arms/forearm", times,
             rr.LineStrips3D.columns(strips=self._strips(loop.reshape(-1, 5, 3))).partition([3] * n))
        send("/robot/tool", times, rr.LineStrips3D.columns(
            strips=self._strips(np.stack([g.tool, g.tool_marker], axis=1).reshape(-1, 2, 3))
        ).partition([2] * n))
        on = np.asarray(vacuum, dtype=bool)
        colors = np.where(on[:, None], np.array(GREEN), np.array(GREY)).astype(np.uint8)
        send("/robot/tool/tip", times, rr.Points3D.columns(positions=g.tool_point, colors=colors))
        self._plots(t, times, joints, speed, ferror, on, g)
        self._paths(t, commanded, g.tool_point)

    def _strips(self, points: np.ndarray):
        """Strips of K points each, (S, K, 3) mm, as the Arrow array LineStrips3D takes
        as it is: rerun's own conversion walks the strips one by one in Python (15 ms of
        a recording's 39), this is three array calls; the same array (tested)."""
        import pyarrow as pa

        kind = self.rr.components.LineStrip3DBatch._ARROW_DATATYPE
        s, k, _ = points.shape
        flat = pa.array(np.ascontiguousarray(points, dtype=np.float32).reshape(-1))
        inner = pa.FixedSizeListArray.from_arrays(flat, type=kind.value_type)
        return pa.ListArray.from_arrays(pa.array(np.arange(0, s * k + 1, k, dtype=np.int32)),
                                        inner, type=kind)

    def _series(self, path: str, times, values: np.ndarray) -> None:
        """Several series in one entity: a row of values per time."""
        values = np.asarray(values, dtype=np.float64)
        if values.ndim == 1:
            self.rec.send_columns(path, times, self.rr.Scalars.columns(scalars=values))
        else:
            n, k = values.shape
            self.rec.send_columns(path, times,
                                  self.rr.Scalars.columns(scalars=values.reshape(-1)).partition([k] * n))

    def _plots(self, t, times, joints, speed, ferror, on, g) -> None:
        prev_t, prev_q = self._last if self._last is not None else (t[0], joints[0])
        tt = np.concatenate([[prev_t], t])
        qq = np.concatenate([prev_q[None], joints])
        dt = np.diff(tt)
        velocity = np.divide(np.diff(qq, axis=0), dt[:, None], out=np.zeros_like(joints),
                             where=dt[:, None] > 0)
        self._last = (t[-1], joints[-1])
        self._t_last = t[-1]
        self._series("/plots/joints", times, joints)
        self._series("/plots/joint_velocity", times, velocity)
        if self.jerk:
            self._jerk(t, times, joints)
        self._series("/plots/following_error", times, ferror)
        self._series("/plots/tool_speed", times, speed)
        self._series("/plots/outputs/vacuum", times, on.astype(np.float64))
        swing, elbow = self.robot.passive_angles(g.tool_point)
        self._series("/plots/passive/swing", times, swing)
        self._series("/plots/passive/elbow", times, elbow)
        self._events(t, on, swing, elbow)

    def _jerk(self, t, times, joints) -> None:
        """/plots/joint_jerk: third differences over each four consecutive samples (the
        last three of the previous stretch leading these in), over the samples' spacing
        cubed; 0 until four samples are there."""
        held_t, held_q = self._recent if self._recent is not None else (t[:0], joints[:0])
        tt, qq = np.concatenate([held_t, t]), np.concatenate([held_q, joints])
        jerk = np.zeros_like(joints)
        if len(tt) >= 4:
            spacing = float(np.median(np.diff(tt)))
            d3 = np.diff(qq, n=3, axis=0) / spacing ** 3   # ending at samples 3.. of tt
            jerk[len(joints) - len(d3):] = d3[max(0, len(d3) - len(joints)):]
        self._recent = (tt[-3:], qq[-3:])
        self._series("/plots/joint_jerk", times, jerk)

    def _events(self, t, on, swing, elbow) -> None:
        rec, rr = self.rec, self.rr
        before = self._vacuum if self._vacuum is not None else False
        states = np.concatenate([[before], on])
        for k in np.flatnonzero(states[1:] != states[:-1]):
            rec.set_time(TIMELINE, duration=float(t[k]))
            rec.log("/events", rr.TextLog(f"vacuum {'on' if on[k] else 'off'}", level="INFO"))
        self._vacuum = bool(on[-1])
        lo, hi = self.elbow_range
        over = np.concatenate([np.abs(swing) > self.swing_limit, (elbow < lo) | (elbow > hi)], axis=1)
        for c in range(6):
            starts = np.flatnonzero(over[:, c] & ~np.concatenate([[self._over[c]], over[:-1, c]]))
            for k in starts:
                what = (f"chain {c} swing {swing[k, c]:.1f} deg beyond {self.swing_limit:g}" if c < 3 else
                        f"chain {c - 3} elbow {elbow[k, c - 3]:.1f} deg outside [{lo:g}, {hi:g}]")
                self.violation(float(t[k]), f"passive joint: {what}")
            self._over[c] = over[-1, c]

    def event(self, t: float, text: str) -> None:
        """An event of the program on the timeline (an output switched, a wait over)."""
        if not self.active:
            return
        self.rec.set_time(TIMELINE, duration=t)
        self.rec.log("/events", self.rr.TextLog(text, level="INFO"))

    def violation(self, t: float, text: str, level: str = "WARN") -> None:
        """A violation on the timeline (and in the event log)."""
        if not self.active:
            return
        self.rec.set_time(TIMELINE, duration=t)
        self.rec.log("/events", self.rr.TextLog(text, level=level, color=RED if level != "INFO" else None))

    def _paths(self, t, commanded, executed) -> None:
        self._programmed.append(np.asarray(commanded, dtype=np.float64))
        self._executed.append(np.asarray(executed, dtype=np.float64))
        if self.live and t[-1] - self._path_t >= PATH_EVERY:
            self._log_paths(float(t[-1]))

    def _log_paths(self, t_last: float, static: bool = False) -> None:
        rr, rec = self.rr, self.rec
        programmed = np.concatenate(self._programmed) if self._programmed else np.zeros((0, 3))
        executed = np.concatenate(self._executed) if self._executed else np.zeros((0, 3))
        self._programmed, self._executed = [programmed], [executed]
        self._path_t = t_last
        if not static:
            rec.set_time(TIMELINE, duration=t_last)
        rec.log("/paths/programmed", rr.LineStrips3D([programmed], colors=[ORANGE]), static=static)
        rec.log("/paths/executed", rr.LineStrips3D([executed[np.isfinite(executed).all(axis=1)]],
                                                  colors=[GREEN]), static=static)

    def close(self, aborted: Optional[str] = None, t_end: Optional[float] = None) -> None:
        if not self.active:
            return
        if self._t_first is not None:  # the passive limits: lines across the whole run
            lo, hi = self.elbow_range
            ends = [self.rr.TimeColumn(TIMELINE, duration=[self._t_first, self._t_last])]
            limits = np.array([[self.swing_limit, lo, hi]] * 2)
            limits[~np.isfinite(limits)] = np.nan  # no limit: no line (a gap in rerun's plot)
            self._series("/plots/passive/limits", ends, limits)
        if aborted and t_end is not None:
            self.violation(t_end, f"run aborted: {aborted}", level="ERROR")
        self._log_paths(self._path_t if t_end is None else t_end, static=True)
        self.rec.flush()
        self.rec.disconnect()
        self.active = False


# -- motion's events in the recording (the vrobot component's, a vismach model's) --------

class Seen:
    """How many of motion's switches and waits the recording has."""
    switches = 0
    waits = 0


def forward_events(recorder, motion, seen: Seen) -> None:
    """Motion's new switches (M3/M5, M7-M9, M62-M68) and the waits over (M66), as
    events of the recording, at the times they took effect."""
    if motion is None:
        return
    for s in motion.switches[seen.switches:]:
        recorder.event(s.time, switch_text(s))
    seen.switches = len(motion.switches)
    done = [w for w in motion.wait_log if w.duration is not None]
    for w in done[seen.waits:]:
        recorder.event(w.start + w.duration, wait_text(w))
    seen.waits = len(done)


def _where(event) -> str:
    source = getattr(event, "source", None)
    return f" ({source.file}:{source.line})" if source is not None else ""


def switch_text(s) -> str:
    """An output switched, for the event log: ``spindle.0.on TRUE (prog.ngc:12)``."""
    value = ("TRUE" if s.value else "FALSE") if isinstance(s.value, bool) else f"{s.value:g}"
    return f"{s.pin} {value}{_where(s.event)}"


def wait_text(w) -> str:
    """A wait over: ``M66 P0 L3 waited 1.250 s: #5399 = 1 (prog.ngc:20)``."""
    index, analog, mode = tuple(w.event.detail)[:3]
    how = "timed out" if w.timed_out else "ended"
    return (f"M66 {'E' if analog else 'P'}{index} L{mode} {how} after {w.duration:.3f} s: "
            f"#5399 = {w.result:g}{_where(w.event)}")
