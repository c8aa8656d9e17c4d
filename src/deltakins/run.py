"""``deltakins run``: a program through the HAL to the target its config wires up.

Interpret -> plan (at the servo period) -> the HAL of the config's [HAL]HALFILE files,
with motion feeding the trajectory to the joints' pins, run in simulated time -> a trace
of what was commanded and what came back, and a summary.
"""
from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from typing import List, Optional

import numpy as np

from . import stepdir
from .check import check_program
from .config import ConfigError, Ini
from .gcode import interpret
from .hal import Hal, Halcmd
from .hal.motion import Motion
from .kinematics import Delta
from .planner import Planner, limits_from_ini, segments


@dataclass
class RunSummary:
    duration: float                 # s of motion
    samples: int
    peak_joint_speed: np.ndarray    # deg/s, per joint
    max_following_error: np.ndarray  # deg, per joint
    max_path_error: float           # mm: the fed-back tool point against the commanded
    lines: int                      # program lines that moved
    outputs: List[tuple] = field(default_factory=list)
    # wall-clock timing of a --realtime run (all 0 in simulated time, which cannot be late)
    overruns: int = 0
    servo_jitter_p99: float = 0.0   # us
    servo_jitter_max: float = 0.0   # us
    aborted: Optional[str] = None   # why the program stopped before its end
    hal: Optional[Hal] = field(default=None, repr=False)  # the machine, as the run left it
    steps: Optional[List[int]] = None  # each stepgen's count at the end, where there are any
    # a stepper machine's joints: steps, peak step rate, timing violations (stepdir.JointSteps)
    joint_steps: Optional[list] = None
    pose_error: float = float("nan")  # mm: the tool through FK of the motors' angles at the
    #                                   end, against the program's last commanded point
    vcd: Optional[str] = None        # the waveform file written, where asked


class Refused(Exception):
    """The program failed its off-line check: nothing was sent to the target."""

    def __init__(self, violations):
        self.violations = list(violations)
        n = len(self.violations)
        super().__init__(f"{n} violation{'s' if n > 1 else ''}")


def _halfile(ini: Ini, name: str) -> str:
    if os.path.isabs(name):
        return name
    here = os.path.dirname(os.path.abspath(ini.path))
    for folder in (here, os.path.join(here, "..", "hal")):
        candidate = os.path.normpath(os.path.join(folder, name))
        if os.path.exists(candidate):
            return candidate
    raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"), f"[HAL]HALFILE {name} not found")


def home_point(ini: Ini, robot: Delta) -> np.ndarray:
    """The tool point (x, y, z, a) at the joints' [JOINT_n]HOME: where a run starts."""
    home = [ini.number(f"JOINT_{j}", "HOME", 0.0) for j in range(3)]
    return np.append(robot.forward(home), ini.number("JOINT_3", "HOME", 0.0))


def ferror_limits(ini: Ini) -> Optional[List[tuple]]:
    """Per joint (FERROR, MIN_FERROR, MAX_VELOCITY) where the config gives them all."""
    if not all(ini.get(f"JOINT_{j}", "FERROR") is not None for j in range(4)):
        return None
    return [(ini.number(f"JOINT_{j}", "FERROR"), ini.number(f"JOINT_{j}", "MIN_FERROR", 0.0),
             ini.number(f"JOINT_{j}", "MAX_VELOCITY")) for j in range(4)]


def wire(ini: Ini, blocks, ferror=None, options: Optional[dict] = None):
    """(hal, motion): the machine of the config's [HAL]HALFILE files, its motion module
    fed ``blocks``; ``options``: what the run asks of its user components (the virtual
    robot's rrd, viewer), as ``hal.run_options`` before the files are run."""
    hal = Hal()
    hal.run_options.update(options or {})
    hal.run_options.setdefault("ini", ini.path)
    holder = {}

    def motmod(h):
        holder["motion"] = Motion(h, blocks, ferror=ferror)
    cmd = Halcmd(hal, ini=ini, out=lambda s: None, modules={"motmod": motmod})
    files = ini.getall("HAL", "HALFILE")
    if not files:
        raise ConfigError(ini.path, ini.line_of("HAL"), "no [HAL]HALFILE to wire the machine")
    for f in files:
        cmd.run_file(_halfile(ini, f))
    if "motion" not in holder:
        raise ConfigError(ini.path, ini.line_of("EMCMOT", "EMCMOT"), "the HAL files load no motion module")
    return hal, holder["motion"]


def run_program(program, config, trace: Optional[str] = None, realtime: bool = False,
                vcd: Optional[str] = None, rrd: Optional[str] = None, viewer: bool = False,
                say=None) -> RunSummary:
    """``realtime``: pace the HAL threads to the wall clock (hal.realtime) instead of
    running simulated time as fast as it computes; the summary then has the timing.
    ``vcd``: write the parallel port's output pins as a waveform (and a GTKWave save
    file beside it, .gtkw).  ``rrd`` / ``viewer``: the virtual robot (the config's
    vrobot user component) records the run to a rerun file / shows it in a spawned
    viewer; ``say`` receives what it has to say (no display, say)."""
    ini = Ini.read(config)
    robot = Delta.from_ini(ini)
    limits = limits_from_ini(ini)
    servo_ns = int(ini.number("EMCMOT", "SERVO_PERIOD"))
    period = servo_ns * 1e-9
    start = home_point(ini, robot)
    # the whole path is verified before the first servo period: a program that would
    # leave the workspace, hit a passive-joint limit or an obstacle never starts
    violations = check_program(program, config, start=tuple(start), period=period, timing=False)
    if violations:
        raise Refused(violations)
    blocks = Planner(robot, limits, period).run(segments(interpret(program), start=start))
    if realtime:
        # the planner is lazy: planning a block inside a servo tick takes ms (overruns);
        # LinuxCNC plans outside the RT thread, here it is all done before the first tick
        blocks = iter(list(blocks))
    # following-error limits where the config gives them (a stepper machine's do)
    if rrd or viewer:
        from .virtual.recorder import require_rerun
        require_rerun()
    hal, motion = wire(ini, blocks, ferror_limits(ini),
                       {"rrd": rrd, "viewer": viewer, "say": say or print})
    if (rrd or viewer) and "vrobot" not in hal.components:
        raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"),
                          "--rrd/--viewer: the HAL files load no virtual robot (loadusr ... "
                          "deltakins.virtual.vrobot, as hal/sim.hal does)")
    stepdir.check_step_rates(ini, hal)  # before any step: a config the stepgens cannot follow
    if vcd:
        stepdir.require_pyvcd()
    if vcd and not getattr(hal, "parports", None):
        raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"),
                          "--vcd: the HAL files load no parallel port (hal_parport)")
    # the trace is a row per servo period, recorded by motion (motion.trace()) in
    # whichever thread runs it
    thread = next((t for t in hal.threads.values()
                   if any(f.name == "motion-controller" for f in t.functions)), None)
    if thread is None:
        raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"),
                          "the HAL files add motion-controller to no thread")
    hal.start()
    timing = None
    try:
        if realtime:
            from .hal.realtime import run_realtime
            timing = run_realtime(hal, None, until=lambda: motion.done)
        else:
            while not motion.done:
                hal.advance(100 * period)  # in short steps: the run ends soon after motion
    finally:
        hal.close()  # user components stop with the run (the virtual robot's last rows)
    t, cmd_j, fb_j, pts, rec_line = motion.trace()
    recorder = hal.run_options.get("recorder")
    if recorder is not None:
        recorder.close(aborted=motion.aborted, t_end=float(t[-1]) if len(t) else 0.0)
    rec_line = rec_line.tolist()
    fb_xyz = robot.forward(fb_j[:, :3]) if len(fb_j) else np.zeros((0, 3))
    if trace:
        with open(trace, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(["t", "x", "y", "z", "j0", "j1", "j2", "fb_j0", "fb_j1", "fb_j2",
                        "fb_x", "fb_y", "fb_z", "a", "line"])
            for k in range(len(t)):
                w.writerow([f"{t[k]:.6f}", *(f"{v:.6f}" for v in pts[k, :3]),
                            *(f"{v:.6f}" for v in cmd_j[k, :3]), *(f"{v:.6f}" for v in fb_j[k, :3]),
                            *(f"{v:.6f}" for v in fb_xyz[k]), f"{pts[k, 3]:.6f}", rec_line[k]])
    keep = np.diff(t) > 1e-12 if len(t) > 1 else np.zeros(0, bool)
    speed = (np.abs(np.diff(cmd_j, axis=0)[keep]) / np.diff(t)[keep][:, None]).max(axis=0) \
        if keep.any() else np.zeros(4)
    path_error = float(np.max(np.linalg.norm(fb_xyz - pts[:, :3], axis=1))) if len(t) else 0.0
    outputs = [(e.time, e.detail[0], e.detail[1]) for e in motion.events if e.kind == "output"]
    summary = RunSummary(float(t[-1]) if len(t) else 0.0, len(t), speed, motion.max_ferror,
                         path_error if math.isfinite(path_error) else float("nan"),
                         len(set(rec_line)), outputs, aborted=motion.aborted, hal=hal)
    counts = {int(name.split(".")[1]): int(pin.value) for name, pin in hal.pins.items()
              if name.startswith("stepgen.") and name.endswith(".counts")}
    if counts:
        summary.steps = [counts[k] for k in sorted(counts)]
    _stepper_report(summary, hal, robot, pts, vcd)
    if timing is not None:
        servo = timing.threads[thread.name]
        summary.overruns = timing.overruns
        summary.servo_jitter_p99, summary.servo_jitter_max = servo.p99_us, servo.max_us
    return summary


def _stepper_report(summary: RunSummary, hal: Hal, robot: Delta, pts: np.ndarray,
                    vcd: Optional[str]) -> None:
    """What the motors did: per joint the steps, peak rate and timing violations, the
    final pose through FK of the motors' angles, and the waveform where asked."""
    joints = stepdir.joint_steps(hal)
    if joints:
        summary.joint_steps = joints
        angles = {s.joint: s.position for s in joints}
        if all(j in angles for j in range(3)) and len(pts):
            tool = robot.forward([angles[0], angles[1], angles[2]])
            summary.pose_error = float(np.linalg.norm(np.asarray(tool) - pts[-1, :3]))
    if vcd:
        port = hal.parports[0]
        pins = stepdir.used_pins(hal)
        stepdir.write_vcd(vcd, port.regs.writes_array(), port.regs.base, pins, hal.time_ns)
        stepdir.write_gtkw(os.path.splitext(vcd)[0] + ".gtkw", vcd, stepdir.step_channels(hal), pins)
        summary.vcd = vcd
