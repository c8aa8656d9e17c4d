"""The ``deltakins`` command.

Exit status: 0 success, 1 checked and refused (e.g. a point outside the workspace),
2 bad input (usage, a config or program error).  Later subcommands plug into
:func:`build_parser`.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
from typing import TYPE_CHECKING, List, Optional

from . import __version__, limits

if TYPE_CHECKING:  # pragma: no cover
    from .kinematics import Delta

EXIT_OK, EXIT_REFUSED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        # "-1e20" is a number, not an option (argparse's own pattern has no exponent)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")

    def error(self, message: str):  # argparse exits 2 too; keep the message one line
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


def _robot(args) -> Delta:
    from .kinematics import Delta
    from .pipeline import machine_robot

    return machine_robot(args.config) if args.config else Delta()


def _fmt(values) -> str:
    # round first so that -1e-13 prints as 0.0000000000, not -0.0000000000
    return " ".join(f"{round(float(v), 10) + 0.0:.10f}" for v in values)


def cmd_ik(args) -> int:
    theta = _robot(args).inverse([args.x, args.y, args.z], elbow=args.elbow)
    print(_fmt(theta))
    return EXIT_OK


def cmd_fk(args) -> int:
    xyz = _robot(args).forward([args.t1, args.t2, args.t3], platform=args.platform)
    print(_fmt(xyz))
    return EXIT_OK


def _canon_options(args) -> dict:
    """The interpreter's options of ``deltakins canon``: rs274's, or with --config the
    machine's (the flags over them)."""
    options = {"search_path": list(args.path), "block_delete": args.block_delete,
               "machine_units": args.machine_units or "in", "max_lines": args.max_lines}
    if args.config is not None:
        from .config import Ini
        from .gcode import options_from_ini

        machine = options_from_ini(Ini.read(args.config))
        options.update(search_path=[*args.path, *machine["search_path"]],
                       machine_units=args.machine_units or "mm", axes=machine["axes"],
                       max_lines=args.max_lines if args.max_lines is not None
                       else machine["max_lines"])
    return options


def cmd_canon(args) -> int:
    from .gcode import GCodeError, interpret, rs274_lines

    out = sys.stdout
    chunk: List[str] = []
    # a comment's or message's control characters (ESC, NUL...) are not sent to the
    # terminal raw, as rs274 sends them: shown as \xNN (a tab stays a tab)
    controls = {c: f"\\x{c:02x}" for c in (*range(0x20), 0x7F, *range(0x80, 0xA0)) if c != 0x09}
    # (found by one regex scan: translate() looks up every character of every line)
    has_control = re.compile("[\x00-\x08\x0a-\x1f\x7f-\x9f]").search
    try:
        # rs274's standalone interpreter keeps its parameters in inches: so do we here,
        # so that the two outputs can be compared line for line; with a machine's
        # config, as that machine's interpreter (its axes, SUBROUTINE_PATH, limits, mm)
        options = _canon_options(args)
        for text in rs274_lines(interpret(args.program, **options)):
            chunk.append(text.translate(controls) if has_control(text) else text)
            if len(chunk) >= 4096:
                out.write("\n".join(chunk) + "\n")
                chunk.clear()
    except GCodeError as exc:
        if chunk:
            out.write("\n".join(chunk) + "\n")
        out.flush()
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    if chunk:
        out.write("\n".join(chunk) + "\n")
    return EXIT_OK


def cmd_check(args) -> int:
    from .gcode import GCodeError
    from .hal import HalError, HalFileError
    from .pipeline import Machine, verify
    from .run import preflight

    config = args.config or str(_default_config())
    try:
        machine = Machine.from_config(config, max_lines=args.max_lines)
        for note in machine.notes:
            print(note, file=sys.stderr)
        violations = verify(machine, args.program).violations
        preflight(machine.ini)  # what run refuses of the machine itself, check refuses
    except (GCodeError, HalFileError, HalError) as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    for v in violations:
        print(v)
    if violations:
        print(f"{args.program}: {len(violations)} violation{'s' if len(violations) > 1 else ''}",
              file=sys.stderr)
        return EXIT_REFUSED
    print(f"{args.program}: ok")
    return EXIT_OK


def cmd_preview(args) -> int:
    from .gcode import GCodeError

    try:
        from .preview import preview
        result = preview(args.program, args.config or str(_default_config()), args.png,
                         max_lines=args.max_lines)
    except GCodeError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ImportError:
        print("deltakins preview needs matplotlib: pip install 'deltakins[viz]'", file=sys.stderr)
        return EXIT_BAD_INPUT
    n = len(result["violations"])
    motion = (f"{result['duration']:.3f} s of motion" if result["duration"] == result["duration"]
              else "cannot be planned")
    print(f"{args.png}: {motion}, {n} violation{'s' * (n != 1)} marked")
    return EXIT_OK


def cmd_hal(args) -> int:
    from .config import Ini
    from .hal import Hal, HalError, Halcmd, HalFileError

    from .config import point_width
    from .hal.motion import Motion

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
            from .run import launcher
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
    from .config import ConfigError
    from .files import InputFileError, OutputError
    from .gcode import GCodeError
    from .hal import HalError, HalFileError
    from .kinematics import WorkspaceError
    from .run import Refused, run_program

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


def _metric_only(args, command: str) -> Optional[int]:
    """The analyses whose reports are in mm (workspace, design, calibration) refuse a
    machine in inches (exit 2) rather than label inches as mm."""
    if not getattr(args, "config", None):
        return None
    from .config import Ini, machine_units

    if machine_units(Ini.read(args.config)) != "mm":
        print(f"{args.config}: deltakins {command}: [TRAJ]LINEAR_UNITS is inch; its figures "
              "are in mm: give it the machine in mm (its lengths times 25.4)", file=sys.stderr)
        return EXIT_BAD_INPUT
    return None


def cmd_calibrate(args) -> int:
    from .calibration.commands import calibrate_command

    return _metric_only(args, "calibrate") or calibrate_command(args, _default_config)


def cmd_simulate_measurements(args) -> int:
    from .calibration.commands import simulate_command

    return (_metric_only(args, "simulate-measurements")
            or simulate_command(args, _default_config))


def _positive(text: str) -> float:
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


def cmd_workspace(args) -> int:
    from .workspace.command import workspace_command

    return _metric_only(args, "workspace") or workspace_command(args, _default_config)


def cmd_design(args) -> int:
    from .workspace.design import design_command

    return _metric_only(args, "design") or design_command(args, _default_config)


# LinuxCNC's Integrator Manual (latency-test): max jitter under ~20 us is very good,
# 20-50 us still usable for software step generation, more is poor (use servo-only
# control or hardware step generation)
JITTER_GOOD_US, JITTER_USABLE_US = 20.0, 50.0


def _jitter_histogram(jitter_us, width: int = 40) -> List[str]:
    import numpy as np

    edges = [0, 1, 2, 5, 10, 20, 50, 100, 200, 500, 1000, math.inf]
    counts = np.histogram(np.clip(jitter_us, 0, None), bins=edges[:-1] + [1e300])[0]
    top = max(int(counts.max()), 1)
    lines = []
    for lo, hi, n in zip(edges, edges[1:], counts):
        label = f"{lo:>5g}-{hi:<5g} µs" if hi != math.inf else f"{lo:>5g}+      µs"
        bar = "#" * (math.ceil(width * n / top) if n else 0)
        lines.append(f"    {label} {int(n):>7} {bar}".rstrip())
    return lines


def cmd_linuxcnc_install(args) -> int:
    from .linuxcnc import BuildError, install

    try:
        path = install(args.dest)
    except BuildError as exc:
        print(f"deltakins linuxcnc install: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{path}: LinuxCNC's kinematics module deltakins ([KINS]KINEMATICS = deltakins)")
    return EXIT_OK


def cmd_linuxcnc_config(args) -> int:
    from .linuxcnc import write_config

    config = args.config or str(_default_config())
    name = args.name or os.path.splitext(os.path.basename(config))[0]
    if not name or any(c in name for c in "/\\\0") or name.startswith("."):
        print(f"deltakins linuxcnc config: --name {name!r}: a file name, without a folder",
              file=sys.stderr)
        return EXIT_BAD_INPUT
    from .config import ConfigError
    from .files import OutputError

    try:
        path = write_config(config, args.output, name)
    except (OutputError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise  # FILE:LINE: message, as every command says it
        print(f"deltakins linuxcnc config: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"{path}: run it with linuxcnc {path} (deltakins.so installed: "
          "deltakins linuxcnc install)")
    return EXIT_OK


def cmd_latency_test(args) -> int:
    from .config import Ini
    from .hal import Hal
    from .hal.realtime import run_realtime

    ini = Ini.read(args.config or str(_default_config()))
    base = int(args.base_period if args.base_period is not None
               else ini.number("EMCMOT", "BASE_PERIOD", 25000))
    servo = int(args.servo_period if args.servo_period is not None
                else ini.number("EMCMOT", "SERVO_PERIOD", 1000000))
    problem = _latency_problem(base, servo, args.seconds)
    if problem:
        print(f"deltakins latency-test: {problem}", file=sys.stderr)
        return EXIT_BAD_INPUT
    hal = Hal(max_time=None)  # as LinuxCNC's latency-test: two threads with nothing in them
    if base:  # BASE_PERIOD = 0: a machine without a base thread, as motmod reads it
        hal.newthread("base-thread", base)
    hal.newthread("servo-thread", servo)
    hal.start()
    st = run_realtime(hal, args.seconds)
    print(f"latency-test: {args.seconds:g} s, SCHED_FIFO {'yes' if st.fifo else 'no'}, "
          f"pinned to one CPU {'yes' if st.affinity else 'no'}")
    for name in [n for n in ("base-thread", "servo-thread") if n in st.threads]:
        t = st.threads[name]
        print(f"  {name:<12} period {t.period:>8} ns: {t.ticks} ticks, {t.overruns} overruns, "
              f"jitter p50 {t.p50_us:.1f} µs, p99 {t.p99_us:.1f} µs, max {t.max_us:.1f} µs")
    jmax = max(t.max_us for t in st.threads.values())
    print(f"  max jitter: {jmax:.1f} µs")
    print("  servo-thread jitter histogram:")
    for line in _jitter_histogram(st.threads["servo-thread"].jitter / 1e3):
        print(line)
    verdict = ("very good" if jmax < JITTER_GOOD_US else
               "usable for software step generation" if jmax < JITTER_USABLE_US else
               "poor: use servo-thread-only control or hardware step generation")
    # software stepgen makes at most one step edge per base period and a step needs a
    # high and a low, each of which may come late by the jitter J: so at best one step
    # per 2 * (base_period + J), i.e. max step rate = 1 / (2 * (base_period + J))
    rate = 1.0 / (2.0 * (base * 1e-9 + jmax * 1e-6))
    print(f"  {verdict} (LinuxCNC: under {JITTER_GOOD_US:g} µs very good, "
          f"{JITTER_GOOD_US:g}-{JITTER_USABLE_US:g} µs usable for software stepping)")
    print(f"  software stepgen max step rate ~ 1/(2*(base_period + max jitter)) = {rate:,.0f} steps/s")
    return EXIT_OK


LATENCY_TEST_MAX_SECONDS = 86400.0


def _latency_problem(base: int, servo: int, seconds: float) -> Optional[str]:
    from . import limits

    lo, hi = limits.MIN_THREAD_PERIOD_NS, limits.MAX_THREAD_PERIOD_NS
    for name, period in (("base", base), ("servo", servo)):
        if not lo <= period <= hi and not (name == "base" and period == 0):
            return f"the {name} period {period} ns is not within {lo}..{hi} ns" + (
                " (or 0: no base thread)" if name == "base" else "")
    if base >= servo:
        return f"the base period ({base} ns) must be shorter than the servo period ({servo} ns)"
    if not 0 < seconds <= LATENCY_TEST_MAX_SECONDS:
        return f"--seconds {seconds:g} is not within (0, {LATENCY_TEST_MAX_SECONDS:g}]"
    return None


def _default_config():
    from pathlib import Path

    from .config import ConfigError

    here = Path(__file__).resolve().parent
    for candidate in (here / "data" / "sim.ini", here.parents[1] / "configs" / "sim.ini"):
        if candidate.exists():
            return candidate
    raise ConfigError("sim.ini", None, "no --config given and no embedded configs/sim.ini")


def _whole(least: int):
    """An argparse type: a whole number (decimal digits) of at least ``least``."""
    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if value < least:
            raise argparse.ArgumentTypeError(f"{text!r} is not {least} or more")
        return value
    return parse


_count = _whole(1)


def _max_lines(p: argparse.ArgumentParser) -> None:
    p.add_argument("--max-lines", type=_count, metavar="N",
                   help="stop after N executed program lines, an endless loop (default: the "
                        f"config's [RS274NGC]MAX_EXECUTED_LINES, else {limits.MAX_EXECUTED_LINES:,})")


#: the subcommands, as build_parser adds them (tests/test_cli.py checks the two agree)
COMMANDS = ("ik", "fk", "canon", "check", "preview", "hal", "run", "latency-test", "calibrate",
            "simulate-measurements", "workspace", "design", "linuxcnc")


class _Fallback(Exception):
    """A command line the one-subcommand parser does not take as it is: the full
    parser parses it again (and words any error, as always)."""


class _QuickParser(_Parser):
    def error(self, message: str):
        raise _Fallback(message)


class _Skipped:
    """What build_parser builds of a subcommand the command line does not name: it
    takes every call (add_argument, set_defaults, add_subparsers...) and keeps nothing."""

    def __getattr__(self, name):
        return lambda *args, **kwargs: self


class _OnlyOne:
    """add_subparsers' action, adding the parser of one subcommand alone."""

    def __init__(self, action, name: str):
        self._action, self._name = action, name

    def add_parser(self, name, **kwargs):
        return self._action.add_parser(name, **kwargs) if name == self._name else _Skipped()


def build_parser(only: Optional[str] = None) -> argparse.ArgumentParser:
    """The command's parser; ``only``: with that subcommand's parser alone (what main
    parses a command line naming it with: argparse spends milliseconds on each
    subcommand, in gettext mostly).  Its usage, help and results are the full parser's;
    any error it meets, main leaves to the full parser."""
    cls = _Parser if only is None else _QuickParser
    parser = cls(prog="deltakins", description="Rotary DELTA robot kinematics and control.")
    parser.add_argument("--version", action="version", version=f"deltakins {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=cls)
    sub.required = True
    if only is not None:
        sub = _OnlyOne(sub, only)

    ik = sub.add_parser("ik", help="joint angles (deg) of a tool point (mm)",
                        description="Inverse kinematics: prints j0 j1 j2 in degrees.")
    for name in ("x", "y", "z"):
        ik.add_argument(name, type=_number, help=f"{name.upper()}, mm")
    ik.add_argument("--elbow", choices=("out", "in"), default="out",
                    help="which root of each chain (default: out, the seed's first)")
    ik.set_defaults(func=cmd_ik)

    fk = sub.add_parser("fk", help="tool point (mm) of joint angles (deg)",
                        description="Forward kinematics: prints x y z in millimetres.")
    for name in ("t1", "t2", "t3"):
        fk.add_argument(name, type=_number, help=f"joint {name[1:]} angle, deg")
    fk.add_argument("--platform", choices=("below", "above"), default="below",
                    help="which assembly (default: below the elbows)")
    fk.set_defaults(func=cmd_fk)

    canon = sub.add_parser("canon", help="print a G-code program's canonical calls",
                           description="Interpret FILE.ngc and print LinuxCNC's canonical "
                           "calls in the format of its standalone interpreter (rs274 -g).")
    canon.add_argument("program", metavar="FILE.ngc")
    canon.add_argument("--path", action="append", default=[], metavar="DIR",
                       help="folder to search for subroutine files (repeatable)")
    canon.add_argument("--block-delete", action="store_true",
                       help="skip lines starting with / (off by default, as in rs274)")
    canon.add_argument("--machine-units", choices=("in", "mm"), default=None,
                       help="units of the offset parameters #5161-#5390 (default: in, "
                            "as rs274; mm with --config)")
    canon.add_argument("--config", metavar="INI", default=None,
                       help="interpret as this machine's interpreter: its axes "
                            "([TRAJ]COORDINATES, U V W too), [RS274NGC] options, mm")
    _max_lines(canon)
    canon.set_defaults(func=cmd_canon)

    check = sub.add_parser("check", help="verify a program along its whole path",
                           description="Interpret and plan FILE.ngc without running it and "
                           "verify the whole path: workspace, joint and passive limits, "
                           "singularities, joint speed and acceleration, collisions. One "
                           "FILE:LINE: message per violation; exit 1 if any.")
    check.add_argument("program", metavar="FILE.ngc")
    check.add_argument("--config", metavar="INI", help="machine config (default: configs/sim.ini)")
    _max_lines(check)
    check.set_defaults(func=cmd_check)

    prev = sub.add_parser("preview", help="draw a program's path coloured by speed",
                          description="Plan FILE.ngc and draw its path in 3D and from above, "
                          "coloured by the tool's speed, with the check's violations marked.")
    prev.add_argument("program", metavar="FILE.ngc")
    prev.add_argument("--png", required=True, metavar="OUT.png")
    prev.add_argument("--config", metavar="INI", help="machine config (default: configs/sim.ini)")
    _max_lines(prev)
    prev.set_defaults(func=cmd_preview)

    hal = sub.add_parser("hal", help="run a halcmd file, like halrun -f",
                         description="Run FILE.hal in a simulated HAL (halcmd syntax; "
                         "loadusr -w sleep N advances N seconds of simulated time).")
    hal.add_argument("file", metavar="FILE.hal")
    hal.add_argument("--ini", metavar="INI", help="the machine's INI: [SECTION]KEY substitution, and what LinuxCNC's launcher loads first (io, where [EMCIO]EMCIO = io)")
    hal.add_argument("--max-time", type=_positive, default=limits.MAX_HAL_TIME, metavar="S",
                     help="stop with an error past this much simulated time (default "
                          f"{limits.MAX_HAL_TIME:g} s)")
    hal.add_argument("--user-timeout", type=_positive, default=limits.USER_TIMEOUT, metavar="S",
                     help="stop a user component that keeps control this long (wall clock) "
                          f"without sleeping (default {limits.USER_TIMEOUT:g} s)")
    hal.set_defaults(func=cmd_hal)

    run = sub.add_parser("run", help="run a program on the machine the config wires up",
                         description="Interpret, plan and run FILE.ngc through the HAL of the "
                         "config's [HAL]HALFILE files (the virtual robot by default), in "
                         "simulated time, and print a summary.")
    run.add_argument("program", metavar="FILE.ngc")
    run.add_argument("--config", metavar="INI", help="machine config (default: configs/sim.ini)")
    run.add_argument("--trace", metavar="OUT.csv", help="write the servo-period trace")
    run.add_argument("--vcd", metavar="OUT.vcd",
                     help="write the parallel port's output pins as a waveform (and OUT.gtkw)")
    run.add_argument("--rrd", metavar="OUT.rrd",
                     help="record the virtual robot, its paths and plots for the rerun viewer")
    run.add_argument("--viewer", action="store_true",
                     help="show the virtual robot live in a spawned rerun viewer (with "
                     "--realtime, at real speed)")
    run.add_argument("--realtime", action="store_true",
                     help="pace the HAL threads to the wall clock and report their timing")
    _max_lines(run)
    run.set_defaults(func=cmd_run)

    lat = sub.add_parser("latency-test", help="measure the thread timing jitter, as LinuxCNC's",
                         description="Run an empty base thread and servo thread paced to the "
                         "wall clock and print their jitter (actual start - deadline), a "
                         "histogram, and what it means for software step generation.")
    lat.add_argument("--seconds", type=_number, default=5.0, help="how long (default: 5)")
    lat.add_argument("--base-period", type=_whole(0), metavar="NS",
                     help="base thread period, ns, 0 for none (default: the config's "
                          "[EMCMOT]BASE_PERIOD)")
    lat.add_argument("--servo-period", type=_count, metavar="NS",
                     help="servo thread period, ns (default: the config's [EMCMOT]SERVO_PERIOD)")
    lat.add_argument("--config", metavar="INI", help="machine config (default: configs/sim.ini)")
    lat.set_defaults(func=cmd_latency_test)

    cal = sub.add_parser("calibrate", help="identify the exact model from measured tool points",
                         description="Identify the exact model ([CHAIN_n]) from MEAS.csv "
                         "(j0,j1,j2,x,y,z: commanded joint angles in deg, the measured tool "
                         "point in mm in the base frame) by nonlinear least squares; print a "
                         "report and write OUT.ini, the config with the calibrated chains "
                         "(deltakins run with it compensates). With --plan N, write instead a "
                         "G-code program that visits N poses chosen for identifiability.")
    cal.add_argument("measurements", nargs="?", metavar="MEAS.csv")
    cal.add_argument("--config", metavar="INI", help="machine config, the start model and its "
                     "limits (default: configs/sim.ini)")
    cal.add_argument("-o", "--output", metavar="OUT",
                     help="the calibrated config OUT.ini (with --plan: the program, else stdout)")
    cal.add_argument("--plan", type=int, metavar="N",
                     help="make a measurement program of N poses instead of calibrating")
    cal.add_argument("--dwell", type=_number, default=2.0, metavar="S",
                     help="--plan: seconds to dwell at each pose for the measurement (default 2)")
    cal.add_argument("--seed", type=int, default=0, help="--plan: random seed of the candidates")
    cal.add_argument("--folds", type=int, default=5, metavar="K",
                     help="K-fold cross-validation on held-out poses (default 5; 0: none)")
    cal.add_argument("--keep-outliers", action="store_true",
                     help="fit every row (outliers are then only reported), instead of leaving "
                     "out poses beyond 5 robust sigma")
    cal.set_defaults(func=cmd_calibrate)

    sim = sub.add_parser("simulate-measurements", help="measurements of a robot with random errors",
                         description="Give the config's robot random geometric errors (every "
                         "chain parameter), command it to poses with the config's IK, and write "
                         "the commanded joints and the measured (true + noise) tool points as "
                         "MEAS.csv for deltakins calibrate.")
    sim.add_argument("--config", metavar="INI", help="machine config (default: configs/sim.ini)")
    sim.add_argument("-o", "--output", required=True, metavar="MEAS.csv")
    sim.add_argument("--poses", type=int, default=60, metavar="N",
                     help="N random valid poses (default 60)")
    sim.add_argument("--program", metavar="PLAN.ngc",
                     help="measure where this program dwells instead (e.g. calibrate --plan's)")
    sim.add_argument("--error-mm", type=_number, default=0.5, metavar="MM",
                     help="standard deviation of the length errors (default 0.5 mm)")
    sim.add_argument("--error-deg", type=_number, default=0.3, metavar="DEG",
                     help="standard deviation of the angle errors (default 0.3 deg)")
    sim.add_argument("--noise", type=_number, default=0.01, metavar="MM",
                     help="measurement noise, standard deviation per coordinate (default 0.01 mm)")
    sim.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    sim.add_argument("--truth", metavar="TRUE.ini",
                     help="also write the simulated robot's true model as a config")
    _max_lines(sim)
    sim.set_defaults(func=cmd_simulate_measurements)

    wsp = sub.add_parser("workspace", help="workspace, singularity and transmission analysis",
                         description="Scan the robot's workspace on a voxel grid (C kernels): the "
                         "reachable workspace under the joint limits and the usable one (passive "
                         "joints, MIN_CONDITIONING), their volumes, the largest upright cylinder in "
                         "the usable workspace, the conditioning (GCI), det J_x / det J_theta and the "
                         "singular surfaces, the tool speed and force available in every direction. "
                         "Prints a summary; exit 1 if there is no usable cylinder.")
    wsp.add_argument("--config", metavar="INI", help="machine config (default: configs/sim.ini)")
    wsp.add_argument("--json", metavar="OUT.json", help="write the report as JSON")
    wsp.add_argument("--png", metavar="OUT.png", help="draw sections, maps and the cylinder (matplotlib)")
    wsp.add_argument("--rrd", metavar="OUT.rrd", help="record the workspace for the rerun viewer")
    wsp.add_argument("--resolution", type=_positive, default=5.0, metavar="MM",
                     help="voxel size (default: 5 mm)")
    wsp.add_argument("--height", type=_positive, metavar="MM",
                     help="the cylinder: the largest diameter for this height (default: the "
                          "largest volume)")
    wsp.add_argument("--coarse", action="store_true",
                     help="the cylinder on the grid only, not refined on the kinematics (fast)")
    wsp.set_defaults(func=cmd_workspace)

    des = sub.add_parser("design", help="the geometry (R, r, l1, l2) that meets a required workspace best",
                         description="Search R, r, l1, l2 within bounds for the robot whose usable "
                         "workspace (the config's joint ranges, passive limits and MIN_CONDITIONING, or "
                         "the flags') holds an upright cylinder of the given diameter and height and that "
                         "is best by the criterion: arms (the smallest l1 + l2), gci (the best GCI over "
                         "the cylinder) or speed (the largest tool speed guaranteed in every direction "
                         "over it, from the joints' MAX_VELOCITY). A Sobol sample with coarse ray "
                         "assessments, COBYLA from the best few, the result verified on the cylinder's "
                         "points and a workspace scan. Writes the config with the new [KINS] geometry; "
                         "exit 1 if no geometry within the bounds meets every constraint.")
    des.add_argument("--diameter", type=_positive, required=True, metavar="MM",
                     help="the required cylinder's diameter")
    des.add_argument("--height", type=_positive, required=True, metavar="MM",
                     help="the required cylinder's height")
    des.add_argument("--config", metavar="INI", help="machine config: the limits, lE, the start geometry "
                     "and the file OUT.ini is made from (default: configs/sim.ini)")
    des.add_argument("--criterion", choices=("arms", "gci", "speed"), default="arms",
                     help="what is best (default: arms, the smallest l1 + l2)")
    des.add_argument("--bounds", metavar="SPEC", help="NAME=LO:HI,... for R, r, l1, l2 in mm, e.g. "
                     "R=100:400,r=20:100,l1=200:900,l2=500:1800; NAME=V fixes one (default: R from half "
                     "to twice the config's, r the config's, l1 and l2 from a quarter to twice the "
                     "config's)")
    des.add_argument("--z-top", type=_number, metavar="MM",
                     help="fix the cylinder's top at this z (default: its place along z is free)")
    des.add_argument("--min-gci", type=_number, metavar="G", help="also: GCI over the cylinder >= G")
    des.add_argument("--min-speed", type=_positive, metavar="MM_S",
                     help="also: tool speed in every direction over the cylinder >= MM_S")
    des.add_argument("--max-arms", type=_positive, metavar="MM", help="also: l1 + l2 <= MM")
    des.add_argument("--joint-range", metavar="MIN:MAX", help="the actuated joints' range, deg, e.g. "
                     "--joint-range=-60:85 (default: the config's [JOINT_n]MIN_LIMIT, MAX_LIMIT)")
    des.add_argument("--swing-limit", type=_number, metavar="DEG", help="default: [KINS]SWING_LIMIT")
    des.add_argument("--elbow-range", metavar="MIN:MAX", help="deg; default: [KINS]ELBOW_MIN, ELBOW_MAX")
    des.add_argument("--min-conditioning", type=_number, metavar="C",
                     help="1/cond(J) at least C everywhere in the cylinder; default: [KINS]MIN_CONDITIONING")
    des.add_argument("-o", "--output", metavar="OUT.ini", help="write the config with the design's geometry")
    des.add_argument("--png", metavar="OUT.png", help="draw the design and the search (matplotlib)")
    des.add_argument("--json", metavar="OUT.json", help="write the report and every sample as JSON")
    des.add_argument("--samples", type=int, default=1024, metavar="N",
                     help="the global Sobol sample's size (a power of 2; default 1024)")
    des.add_argument("--starts", type=int, default=3, metavar="K",
                     help="local searches from the best K samples (default 3)")
    des.add_argument("--local-evals", type=int, default=80, metavar="N",
                     help="at most N fine assessments per local search (default 80)")
    des.add_argument("--seed", type=int, default=0, help="the Sobol sample's scrambling seed (default 0)")
    des.add_argument("--resolution", type=_positive, default=5.0, metavar="MM",
                     help="the verifying workspace scan's voxel (default 5 mm)")
    des.set_defaults(func=cmd_design)

    lcnc = sub.add_parser("linuxcnc", help="deltakins' kinematics inside LinuxCNC 2.9",
                          description="Build deltakins' kinematics as LinuxCNC's kinematics "
                          "module deltakins.so ([KINS]KINEMATICS = deltakins), from the same C "
                          "sources and flags as this package's.")
    lsub = lcnc.add_subparsers(dest="linuxcnc_command", metavar="COMMAND")
    lsub.required = True
    inst = lsub.add_parser("install", help="build deltakins.so and put it where LinuxCNC loads it",
                           description="Build deltakins.so (needs gcc, binutils and "
                           "linuxcnc-uspace-dev's headers) into DIR, by default LinuxCNC's "
                           "module folder (/usr/lib/linuxcnc/modules).")
    inst.add_argument("--dest", metavar="DIR", help="the folder to put deltakins.so in")
    inst.set_defaults(func=cmd_linuxcnc_install)
    lcfg = lsub.add_parser("config", help="write a LinuxCNC configuration for this robot",
                           description="Write a LinuxCNC 2.9 configuration folder for the robot "
                           "of INI (a calibrated INI's exact model included): NAME.ini (its "
                           "joints, limits and [TRAJ]; [KINS]KINEMATICS = deltakins conventions=seed: "
                           "deltakins' frame and joint sign, so that the programs and joint "
                           "angles are those of deltakins run), NAME.hal (the module's geometry and chain pins, motmod, "
                           "the motors looped back, or for a stepper machine stepgen and "
                           "hal_parport), NAME.tbl; then: linuxcnc DIR/NAME.ini.")
    lcfg.add_argument("--config", metavar="INI", help="the machine (default: configs/sim.ini)")
    lcfg.add_argument("-o", "--output", metavar="DIR", required=True, help="the folder to write")
    lcfg.add_argument("--name", help="the files' name (default: the INI's)")
    lcfg.set_defaults(func=cmd_linuxcnc_config)

    for p in (ik, fk):
        p.add_argument("--config", metavar="INI", help="machine config ([KINS] geometry); "
                       "default: the embedded geometry")
    return parser


class Interrupted(BaseException):
    """SIGTERM, raised in the main thread as SIGINT raises KeyboardInterrupt."""

    status = 143


def _on_sigterm(signum, frame):
    raise Interrupted()


#: the options whose value is a file the command writes
OUTPUT_OPTIONS = ("trace", "vcd", "rrd", "json", "png", "output", "truth")


def _kept(args) -> str:
    """What an interrupted command left: each output as it was before (outputs are
    renamed into place only when complete)."""
    parts = []
    for name in OUTPUT_OPTIONS:
        path = getattr(args, name, None)
        if isinstance(path, str) and path:
            parts.append(f"{path} {'kept as it was' if os.path.exists(path) else 'not written'}")
    return "; ".join(parts) if parts else "nothing was written"


def _one_blas_thread() -> None:
    """numpy's BLAS on one thread, unless the environment says otherwise or numpy is
    in already (a script calling main): deltakins' matrices are small (3x3 Jacobians,
    calibration's few hundred rows), far below where a second BLAS thread pays, and
    OpenBLAS's idle threads spin after each call, taking the core a run's HAL and
    viewer threads share (measured: 7 % of a run's wall time on 2 cores)."""
    if "numpy" not in sys.modules:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv: Optional[List[str]] = None) -> int:
    # Leading negative numbers ("deltakins ik 0 0 -900") are values, not options.
    args = _parse(sys.argv[1:] if argv is None else list(argv))
    _one_blas_thread()
    import signal
    import threading

    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return args.func(args)
    except _loaded("config", "ConfigError") as exc:  # FILE:LINE: message, as a program's errors
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except _loaded("kinematics", "WorkspaceError", "SingularPoseError") as exc:
        print(f"deltakins {args.command}: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except OSError as exc:  # an output file that cannot be written (a missing folder, say)
        if isinstance(exc, BrokenPipeError):  # the reader went away (deltakins canon | head)
            return _broken_pipe()
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"deltakins {args.command}: {where}cannot write: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"\ndeltakins {args.command}: interrupted (SIGINT): {_kept(args)}", file=sys.stderr)
        return 130
    except Interrupted:
        print(f"deltakins {args.command}: terminated (SIGTERM): {_kept(args)}", file=sys.stderr)
        return Interrupted.status


def _parse(argv: List[str]) -> argparse.Namespace:
    """The command line parsed: by the named subcommand's parser alone where it takes
    it (help included: that parser is the full one's), else by the full parser."""
    if argv and argv[0] in COMMANDS:
        try:
            return build_parser(argv[0]).parse_args(argv)
        except _Fallback:
            pass
    return build_parser().parse_args(argv)


def _loaded(module: str, *names: str) -> tuple:
    """The exception classes ``names`` of ``deltakins.<module>`` if it was imported, else
    none: an exception of a module never imported cannot have been raised (and a command
    that does not need the module, ``deltakins canon``, does not import it, nor numpy)."""
    found = sys.modules.get(f"{__package__}.{module}")
    return tuple(getattr(found, n) for n in names) if found is not None else ()


def _broken_pipe() -> int:
    try:  # nothing more can reach the reader: quiet the interpreter's own flush at exit
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except OSError:
        pass
    return 141


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
