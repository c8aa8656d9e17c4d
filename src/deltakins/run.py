"""``deltakins run``: a program through the HAL to the target its config wires up.

Interpret -> plan (at the servo period) -> the HAL of the config's [HAL]HALFILE files,
with motion feeding the trajectory to the joints' pins, run in simulated time -> a trace
of what was commanded and what came back, and a summary.
"""
from __future__ import annotations

import os
from dataclasses import field
from typing import List, Optional

import numpy as np

from . import limits as resource
from .targets.stepper import stepdir
from .config import ConfigError, Ini, joint_count, machine_units, mm_per_unit, point_width
from .files import Outputs
from .hal import Hal, HalError, Halcmd
from .hal.motion import Motion
from .kinematics import Delta
from .pipeline import Machine, Unverified, home_point, plan, verify
from .trace import TraceStream
from .records import record

__all__ = ["Refused", "RunSummary", "ferror_limits", "halfiles", "home_point", "run_program", "wire"]


@record
class RunSummary:
    """What a run did: its motion, peak speeds and errors, outputs, and the HAL it left."""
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
    units: str = "mm"                # the machine's length unit ([TRAJ]LINEAR_UNITS): the
    #                                  trace's, the errors' above; "mm" or "in"


class Refused(Exception):
    """The program failed its off-line check: nothing was sent to the target."""

    def __init__(self, violations):
        self.violations = list(violations)
        n = len(self.violations)
        super().__init__(f"{n} violation{'s' if n > 1 else ''}")


#: LinuxCNC's library of HAL files (Debian's linuxcnc-uspace): HALFILE = LIB:name.hal,
#: and where a HALFILE not beside the INI is looked for last
HALLIB = os.environ.get("DELTAKINS_HALLIB", "/usr/share/linuxcnc/hallib")


def halfiles(ini: Ini) -> List[str]:
    """The config's [HAL]HALFILE files, found as LinuxCNC finds them: beside the INI,
    then in ../hal (the project's layout), then in LinuxCNC's hallib; ``LIB:name``
    in the hallib only."""
    files = ini.getall("HAL", "HALFILE")
    if not files:
        raise ConfigError(ini.path, ini.line_of("HAL"), "no [HAL]HALFILE to wire the machine")
    return [_halfile(ini, f) for f in files]


def _halfile(ini: Ini, name: str) -> str:
    if name.startswith("LIB:"):
        candidate = os.path.join(HALLIB, name[4:])
        if os.path.isfile(candidate):
            return candidate
        raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"),
                          f"[HAL]HALFILE {name} not found in LinuxCNC's hallib ({HALLIB})")
    if os.path.isabs(name):
        return name
    here = os.path.dirname(os.path.abspath(ini.path))
    for folder in (here, os.path.join(here, "..", "hal"), HALLIB):
        candidate = os.path.normpath(os.path.join(folder, name))
        if os.path.isfile(candidate):
            return candidate
    raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"), f"[HAL]HALFILE {name} not found")


def ferror_limits(ini: Ini) -> Optional[List[tuple]]:
    """Per joint (FERROR, MIN_FERROR, MAX_VELOCITY) where the config gives them all
    (MIN_FERROR, where it is not given, is FERROR, as in LinuxCNC).  A machine without
    the 4th axis: motion's joint 3 only holds 0, its limit is its joint 0's."""
    joints = joint_count(ini)
    if not all(ini.get(f"JOINT_{j}", "FERROR") is not None for j in range(joints)):
        return None
    limits = [(ini.number(f"JOINT_{j}", "FERROR"),
               ini.number(f"JOINT_{j}", "MIN_FERROR", ini.number(f"JOINT_{j}", "FERROR")),
               ini.number(f"JOINT_{j}", "MAX_VELOCITY")) for j in range(joints)]
    return limits + [limits[0]] * (4 - joints)


def wire(ini: Ini, blocks, ferror=None, options: Optional[dict] = None, sink=None,
         hal: Optional[Hal] = None):
    """(hal, motion): the machine of the config's [HAL]HALFILE files, its motion module
    fed ``blocks``; ``options``: what the run asks of its user components (the virtual
    robot's rrd, viewer), as ``hal.run_options`` before the files are run; ``sink``:
    where motion's trace goes as it is made (motion.Motion); ``hal``: the HAL to wire
    (a new one by default)."""
    hal = hal if hal is not None else Hal()
    hal.run_options.update(options or {})
    hal.run_options.setdefault("ini", ini.path)
    hal.user_timeout = ini.number("HAL", "USER_TIMEOUT", resource.USER_TIMEOUT)
    holder = {}

    def motmod(h):
        holder["motion"] = Motion(h, blocks, joints=point_width(ini), ferror=ferror, sink=sink,
                                  axes=point_width(ini))
    cmd = Halcmd(hal, ini=ini, out=lambda s: None, modules={"motmod": motmod})
    launcher(ini, cmd)
    for f in halfiles(ini):
        cmd.run_file(f)
    for key in ("POSTGUI_HALFILE", "SHUTDOWN"):
        for name in ini.getall("HAL", key):
            hal.notes.append(f"[HAL]{key} = {name}: not run (LinuxCNC runs it "
                             + ("once its GUI is up: its pins are the GUI's)" if key == "POSTGUI_HALFILE"
                                else "as it shuts down)"))
    if "motion" not in holder:
        raise ConfigError(ini.path, ini.line_of("EMCMOT", "EMCMOT"), "the HAL files load no motion module")
    joints = joint_count(ini)
    if holder["motion"].joints < joints:  # the joints past motion's would move nothing
        hal.close()
        raise ConfigError(ini.path, ini.line_of("KINS", "JOINTS"),
                          f"[KINS]JOINTS = {joints}, but the HAL files load motion with "
                          f"num_joints={holder['motion'].joints}: joints "
                          f"{holder['motion'].joints}-{joints - 1} would have no pins")
    return hal, holder["motion"]


def launcher(ini: Ini, cmd: Halcmd) -> None:
    """What LinuxCNC's launcher loads before the HAL files: io where [EMCIO]EMCIO = io
    (its iocontrol component); halui ([HAL]HALUI) is LinuxCNC's GUI side, skipped with
    a note."""
    emcio = ini.get("EMCIO", "EMCIO")
    if emcio is not None:
        words = emcio.split()
        if words[0] != "io":
            raise ConfigError(ini.path, ini.line_of("EMCIO", "EMCIO"),
                              f"[EMCIO]EMCIO = {emcio}: deltakins has LinuxCNC's io (EMCIO = io)")
        cmd.run_text(f"loadusr -Wn iocontrol io -ini {ini.path}\n", f"{ini.path}: [EMCIO]EMCIO")
    halui = ini.get("HAL", "HALUI")
    if halui is not None:
        cmd.hal.notes.append(f"[HAL]HALUI = {halui}: not loaded (LinuxCNC's GUI-side "
                             "controls: deltakins runs the program from its command line)")


def preflight(ini: Ini) -> None:
    """What a run refuses of the machine itself before it starts (ConfigError): the HAL
    files wired (no motion), the stepgens' step-rate ceilings.  ``deltakins check``
    calls it too, so that a config check passes is one run accepts."""
    hal, _ = wire(ini, iter(()), ferror_limits(ini))
    try:
        stepdir.check_step_rates(ini, hal)
    finally:
        hal.close()


#: servo samples of planned trajectory kept from the check for the run (more: the run
#: plans the program again rather than hold it all; --realtime keeps more, so that no
#: servo tick has to wait for the planner)
KEEP_SAMPLES = 200_000
KEEP_SAMPLES_REALTIME = 4_000_000


def run_program(program, config, trace: Optional[str] = None, realtime: bool = False,
                vcd: Optional[str] = None, rrd: Optional[str] = None, viewer: bool = False,
                say=None, max_lines: Optional[int] = None) -> RunSummary:
    """``realtime``: pace the HAL threads to the wall clock (hal.realtime) instead of
    running simulated time as fast as it computes; the summary then has the timing.
    ``vcd``: write the parallel port's output pins as a waveform (and a GTKWave save
    file beside it, .gtkw).  ``rrd`` / ``viewer``: the virtual robot (the config's
    vrobot user component) records the run to a rerun file / shows it in a spawned
    viewer; ``say`` receives what it has to say (no display, say).  ``max_lines``: the
    interpreter's executed-line limit, over the config's.

    Every output is written to a temporary file beside it and renamed when the run is
    complete (an interrupted or refused run leaves what was there before), and none
    may name an input of the run (OutputError)."""
    # the HAL its kinematics are read from is the run's own (the machine wired once):
    # what the run asks of its user components is set in it before its threads start,
    # which is when the virtual robot reads it
    machine = Machine.from_config(config, max_lines=max_lines,
                                  hal_options=_run_options(None, None, False, say, None))
    try:
        ini = machine.ini
        with Outputs([program, ini.path, *halfiles(ini)]) as outputs:
            paths = _claim(outputs, trace=trace, vcd=vcd, rrd=rrd)
            summary = _run(machine, program, paths, realtime, viewer, say, outputs)
    finally:
        machine.close_wired()  # (where the run did not take it: refused before it ran)
    return summary


def _run_options(rrd, rrd_name, viewer: bool, say, robot) -> dict:
    """What a run asks of its user components (wire's options): the virtual robot's
    recording and viewer, where it says what it has to say, the robot it draws."""
    return {"rrd": rrd, "rrd_name": rrd_name, "viewer": viewer, "say": say or print,
            "robot": robot}


def _claim(outputs: Outputs, **named) -> dict:
    """Each asked-for output's temporary path (and the .gtkw beside a VCD)."""
    paths = {}
    if named.get("vcd"):
        outputs.check(named["vcd"], "--vcd")
        gtkw = os.path.splitext(named["vcd"])[0] + ".gtkw"
        paths["gtkw"] = (gtkw, outputs.claim(gtkw, "GTKWave save file beside the --vcd"))
    for what in ("trace", "vcd", "rrd"):
        if named.get(what):
            paths[what] = (named[what], outputs.claim(named[what], f"--{what}"))
    return paths


def _run(machine: Machine, program, paths: dict, realtime: bool, viewer: bool, say,
         outputs: Outputs) -> RunSummary:
    ini, robot = machine.ini, machine.robot
    # the whole path is verified before the first servo period, exactly as deltakins
    # check verifies it: a program that would leave the workspace, hit a passive-joint
    # limit or an obstacle, or outlast [TRAJ]MAX_PROGRAM_TIME never starts
    verified = verify(machine, program, keep_samples=KEEP_SAMPLES_REALTIME if realtime else KEEP_SAMPLES)
    if verified.violations:
        raise Refused(verified.violations)
    outputs.refuse_inputs(verified.files)  # a subroutine file named as an output: refused now
    # #5399 after each M66: what the motion module's wait ended with (the interpreter
    # reads it when the planner asks for the line after the wait, once it is over)
    live: dict = {}
    blocks = plan(machine, program, verified, wait_result=lambda wait: _wait_result(live, wait))
    rrd = paths["rrd"][1] if "rrd" in paths else None
    if rrd or viewer:
        from .targets.virtual.recorder import require_rerun
        require_rerun()
    if "vcd" in paths:
        stepdir.require_pyvcd()
    trace_file = open(paths["trace"][1], "w", newline="") if "trace" in paths else None
    try:
        stream = TraceStream(robot, trace_file, width=point_width(ini),
                             mm_per_unit=mm_per_unit(machine.units))
        options = _run_options(rrd, paths["rrd"][0] if rrd else None, viewer, say, robot)
        wired = machine.take_wired()
        if wired is not None:
            hal, motion = wired
            hal.run_options.update(options)
            motion.feed(blocks, sink=stream)
        else:
            hal, motion = wire(ini, blocks, ferror_limits(ini), options, sink=stream)
        live["motion"] = motion
        for note in machine.notes + hal.notes:
            (say or print)(note)
        try:
            summary = _execute(machine, hal, motion, stream, verified, realtime, paths,
                               bool(rrd or viewer))
        finally:
            hal.close()  # user components stop with the run (the virtual robot's last rows)
        recorder = hal.run_options.get("recorder")
        if recorder is not None:
            recorder.close(aborted=summary.aborted, t_end=stream.t_end)
    finally:
        if trace_file is not None:
            trace_file.close()
    return summary


class TraceRecorder:
    """The virtual robot of a LinuxCNC vismach model (loadusr rotarydelta): a rerun
    recording (deltakins.targets.virtual.recorder) fed from motion's trace, every
    [DISPLAY]SAMPLE_PERIOD (20 ms where none), as the sampler feeds vrobot."""

    def __init__(self, machine: Machine, hal: Hal):
        from .targets.virtual.recorder import Recorder, Seen

        options = hal.run_options
        self.recorder = Recorder(machine.ini.path, rrd=options.get("rrd"),
                                 viewer=bool(options.get("viewer")), say=options.get("say", print),
                                 rrd_name=options.get("rrd_name"), robot=machine.robot)
        options["recorder"] = self.recorder  # closed by the run, with what only it knows
        sample = machine.ini.number("DISPLAY", "SAMPLE_PERIOD", 20_000_000) * 1e-9
        self.every = max(1, int(round(sample / machine.period)))
        self.count = 0
        self.last = None  # (t, point) of the last row seen: the tool speed across chunks
        self.hal = hal
        self.seen = Seen()

    def __call__(self, t, cmd, fb, pts, line) -> None:
        from .targets.virtual.recorder import forward_events

        k = np.arange(self.count, self.count + len(t))
        self.count += len(t)
        pick = (k % self.every) == self.every - 1
        prev_t = np.concatenate([[self.last[0] if self.last else t[0] - 1.0], t[:-1]])
        prev_p = np.concatenate([[self.last[1] if self.last else pts[0, :3]], pts[:-1, :3]])
        self.last = (float(t[-1]), np.array(pts[-1, :3]))
        speed = np.linalg.norm(pts[:, :3] - prev_p, axis=1) / np.maximum(t - prev_t, 1e-12)
        vacuum = self.hal.signals.get("vacuum")
        on = np.full(len(t), bool(vacuum.value) if vacuum is not None else False)
        if pick.any():
            joints = np.column_stack([fb[:, :3], pts[:, 3] if pts.shape[1] > 3 else np.zeros(len(t))])
            ferr = cmd[:, :4] - fb[:, :4] if cmd.shape[1] >= 4 else np.zeros((len(t), 4))
            self.recorder.add(t[pick], joints=joints[pick], commanded=pts[pick, :3],
                              speed=speed[pick], ferror=ferr[pick], vacuum=on[pick])
        forward_events(self.recorder, self.hal.motion, self.seen)


def _execute(machine: Machine, hal: Hal, motion: Motion, stream: TraceStream, verified,
             realtime: bool, paths: dict, recording: bool) -> RunSummary:
    ini, robot, period = machine.ini, machine.robot, machine.period
    if recording and "vrobot" not in hal.components:
        if "rotarydelta" not in hal.components:
            raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"),
                              "--rrd/--viewer: the HAL files load no virtual robot (loadusr ... "
                              "deltakins.targets.virtual.vrobot, as hal/sim.hal does, or LinuxCNC's "
                              "vismach model, loadusr rotarydelta)")
        # LinuxCNC's vismach model of a rotary delta: deltakins' virtual robot draws it,
        # from motion's trace as it streams
        stream.taps.append(TraceRecorder(machine, hal))
    stepdir.check_step_rates(ini, hal)  # before any step: a config the stepgens cannot follow
    if "vcd" in paths and not getattr(hal, "parports", None):
        raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"),
                          "--vcd: the HAL files load no parallel port (hal_parport)")
    thread = next((t for t in hal.threads.values()
                   if any(f.name == "motion-controller" for f in t.functions)), None)
    if thread is None:
        raise ConfigError(ini.path, ini.line_of("HAL", "HALFILE"),
                          "the HAL files add motion-controller to no thread")
    # the HAL runs a little past the planned motion at most: a run that does not end
    # then (motion starved by a component, say) is stopped, not left to run forever
    hal.max_time = verified.duration + verified.wait_time + 1.0 + 100 * period
    waveform = stepdir.VcdStream(paths["vcd"][1], hal) if "vcd" in paths else None
    hal.start()
    timing, fault = None, None
    try:
        try:
            if realtime:
                from .hal.realtime import run_realtime
                timing = run_realtime(hal, None,
                                      until=lambda: motion.done or _fault(hal, stream) is not None)
            else:
                while not motion.done:
                    # in short steps (the run ends soon after motion), never past the
                    # HAL's limit: a wait that reaches it ends as motion's own abort
                    hal.advance(max(min(100 * period, hal.max_time - hal.time_ns * 1e-9), 0.0))
                    if waveform is not None:
                        waveform.feed()
                    if _fault(hal, stream) is not None:
                        break
        except (Unverified, HalError) as exc:
            # stopped mid-run (a way after a wait that fails the check, a component's
            # error, the HAL past its time): an abort, its outputs kept as far as they went
            fault = str(exc)
        motion.flush()
        fault = fault or _fault(hal, stream)
    finally:
        if waveform is not None:
            waveform.close(hal.time_ns)
    aborted = motion.aborted or fault
    # every output switched: digital and analog outputs, the spindle, the coolant
    outputs = [(sw.time, sw.pin, sw.value) for sw in motion.switches]
    summary = RunSummary(stream.t_end, stream.samples, stream.peak_joint_speed, motion.max_ferror,
                         stream.max_path_error, len(stream.lines), outputs, aborted=aborted, hal=hal,
                         units=machine_units(machine.ini))
    counts = {int(name.split(".")[1]): int(pin.value) for name, pin in hal.pins.items()
              if name.startswith("stepgen.") and name.endswith(".counts")}
    if counts:
        summary.steps = [counts[k] for k in sorted(counts)]
    _stepper_report(summary, hal, robot, stream.last_point, paths)
    if timing is not None:
        servo = timing.threads[thread.name]
        summary.overruns = timing.overruns
        summary.servo_jitter_p99, summary.servo_jitter_max = servo.p99_us, servo.max_us
    return summary


def _wait_result(live: dict, wait: tuple) -> float:
    motion = live.get("motion")
    result = motion.wait_result if motion is not None else None
    if result is None:  # (the interpreter asks only after motion has ended a wait)
        raise HalError("M66: the program went on before its wait was over")
    return result


def _fault(hal: Hal, stream: TraceStream) -> Optional[str]:
    """The first fault of the run: a component's (a non-finite command or value) or
    a trace row with a non-finite value."""
    faults = hal.faults()
    if faults:
        return faults[0]
    return stream.fault


def _stepper_report(summary: RunSummary, hal: Hal, robot: Delta, last_point,
                    paths: dict) -> None:
    """What the motors did: per joint the steps, peak rate and timing violations, the
    final pose through FK of the motors' angles, and the waveform where asked."""
    joints = stepdir.joint_steps(hal)
    if joints:
        summary.joint_steps = joints
        angles = {s.joint: s.position for s in joints}
        if all(j in angles for j in range(3)) and last_point is not None:
            tool = robot.forward([angles[0], angles[1], angles[2]])
            summary.pose_error = float(np.linalg.norm(np.asarray(tool) - last_point[:3]))
    if "vcd" in paths:
        vcd, _ = paths["vcd"]
        gtkw, tmp = paths["gtkw"]
        stepdir.write_gtkw(tmp, vcd, stepdir.step_channels(hal), stepdir.used_pins(hal))
        summary.vcd = vcd
