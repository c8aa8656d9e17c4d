"""``deltakins hal`` and ``deltakins run``: a halcmd file, a program on the machine."""
from __future__ import annotations

import math
import os
import sys

from ..config import ConfigError
from ..files import InputFileError, OutputError
from ..gcode import GCodeError
from ..hal import HalError, HalFileError
from ..kinematics import WorkspaceError
from ..run import Refused, run_program
from . import EXIT_BAD_INPUT, EXIT_OK, EXIT_REFUSED
from .common import _default_config


def cmd_hal(args) -> int:
    from ..config import Ini
    from ..hal import Hal, HalError, Halcmd, HalFileError

    from ..config import point_width
    from ..hal.motion import Motion

    ini = Ini.read(args.ini) if args.ini else None
    hal = Hal()
    hal.max_time = args.max_time
    hal.user_timeout = args.user_timeout
    width = point_width(ini) if ini is not None else 4

    def motmod(h):  # LinuxCNC's motion module, with no program to run (halrun's)
        Motion(h, iter(()), joints=width, axes=width)
    cmd = Halcmd(hal, ini=ini, modules={"motmod": motmod})
    try:
        if ini is not None:  # what LinuxCNC's launcher loads first: io ([EMCIO]EMCIO)
            from ..run import launcher
            launcher(ini, cmd)
        cmd.run_file(args.file)
        for note in hal.notes:
            print(f"{args.file}: {note}", file=sys.stderr)
    except (HalFileError, HalError) as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    finally:
        hal.close()  # as halrun's exit: the user components are stopped
    faults = hal.faults()  # a component that could not act on a value (a NaN command...)
    for fault in faults:
        print(f"{args.file}: fault: {fault}", file=sys.stderr)
    return EXIT_REFUSED if faults else EXIT_OK


def cmd_run(args) -> int:
    config = args.config or str(_default_config())
    try:
        s = run_program(args.program, config, trace=args.trace, realtime=args.realtime,
                        vcd=args.vcd, rrd=args.rrd, viewer=args.viewer, max_lines=args.max_lines,
                        say=lambda text: print(f"{args.program}: {text}", file=sys.stderr))
    except (GCodeError, HalFileError, ConfigError, ImportError, InputFileError) as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except OutputError as exc:
        print(f"deltakins run: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except Refused as exc:
        for v in exc.violations:
            print(v, file=sys.stderr)
        print(f"{args.program}: refused, nothing was sent: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except HalError as exc:  # a component failed while the program ran
        print(f"{args.program}: aborted: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except WorkspaceError as exc:
        print(f"{args.program}: refused: {exc} (deltakins check lists every problem)",
              file=sys.stderr)
        return EXIT_REFUSED
    speeds = ", ".join(f"{v:.1f}" for v in s.peak_joint_speed)
    ferr = ", ".join(_short(v, ".2g") for v in s.max_following_error)
    print(f"{args.program}: {s.duration:.3f} s of motion, {s.samples} servo periods, "
          f"{s.lines} lines")
    print(f"  peak joint speeds: {speeds} deg/s")
    print(f"  max following error: {ferr} deg; max path error {s.max_path_error:.2e} {s.units}")
    if s.units != "mm":
        print(f"  the machine's lengths in {s.units} ([TRAJ]LINEAR_UNITS), the trace's in mm")
    print(f"  outputs switched: {len(s.outputs)}")
    if s.joint_steps:
        for j in s.joint_steps:
            print(f"  joint {j.joint}: {j.steps} steps, peak {j.peak_rate:.0f} steps/s, "
                  f"{j.violations} timing violation{'' if j.violations == 1 else 's'}, "
                  f"largest following error {_short(s.max_following_error[j.joint], '.3g')} deg")
        if math.isfinite(s.pose_error):
            print(f"  final pose error (FK of the motors' angles): {s.pose_error:.3g} {s.units}")
        bad = sum(j.violations for j in s.joint_steps)
        if bad:
            print(f"{args.program}: warning: {bad} step/dir edges broke the drivers' timing "
                  "limits: the motors may have missed steps (see stepdriver.N.short-high, "
                  "short-low, setup-violations, hold-violations)", file=sys.stderr)
    elif s.steps is not None:
        print("  steps (stepgen counts at the end): " + ", ".join(str(v) for v in s.steps))
    if s.vcd:
        print(f"  waveform: {s.vcd} (GTKWave: {os.path.splitext(s.vcd)[0]}.gtkw)")
    if args.rrd:
        print(f"  recording: {args.rrd} (rerun {args.rrd})")
    if args.realtime:
        print(f"  timing: {s.overruns} overruns, servo jitter p99 {s.servo_jitter_p99:.1f} µs, "
              f"max {s.servo_jitter_max:.1f} µs")
    if args.trace:
        print(f"  trace: {args.trace}")
    if s.aborted:
        print(f"{args.program}: aborted: {s.aborted}", file=sys.stderr)
        return EXIT_REFUSED
    return EXIT_OK


def _short(value: float, fmt: str) -> str:
    """A figure of the summary: a number in ``fmt``, or what it is when it is not one."""
    value = float(value)
    return format(value, fmt) if math.isfinite(value) else ("not finite" if value == value else "nan")
