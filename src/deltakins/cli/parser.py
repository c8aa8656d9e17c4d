"""The ``deltakins`` command line's parser: :func:`build_parser`, and the one-subcommand
parser main parses a command line naming a subcommand with (:func:`_parse`), where
:mod:`.argv` does not read it without argparse (``deltakins run FILE.ngc ...``).

The subcommands' functions are in this package's modules (kins, gcode, run, latency,
calibrate, workspace, linuxcnc), each imported when its command runs: the parser of one
subcommand imports no command's module.  ``--config``, which most subcommands take, is
declared once, in a parent parser (argparse ``parents=``); a subcommand whose --config
means more than "the machine" says so in its own words (``config_help=``).
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
from typing import List, Optional

from .. import __version__, limits
from .argv import CHECK, COMMANDS, RUN, _command


class HelpFormatter(argparse.HelpFormatter):
    """argparse's help formatter, its width worked out without importing shutil (see
    help_width): the package's parsers' (the command's, the user components')."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None):
        super().__init__(prog, indent_increment, max_help_position,
                         help_width() if width is None else width)


class _Help(HelpFormatter):
    """argparse's help, with a subcommand's own words for the --config it shares."""

    config_help: Optional[str] = None

    def _get_help_string(self, action):
        if self.config_help is not None and action.dest == "config":
            return self.config_help
        return super()._get_help_string(action)


class _Parser(argparse.ArgumentParser):
    def __init__(self, *args, config_help: Optional[str] = None, **kwargs):
        # the help of the --config shared by parents=, where this subcommand words it its own way
        self.config_help = config_help
        kwargs.setdefault("formatter_class", _Help)
        super().__init__(*args, **kwargs)
        # "-1e20" is a number, not an option (argparse's own pattern has no exponent)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")

    def _get_formatter(self):
        formatter = super()._get_formatter()
        formatter.config_help = self.config_help
        return formatter

    def error(self, message: str):  # argparse exits 2 too; keep the message one line
        from . import EXIT_BAD_INPUT  # (the package's, which imports this module)

        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def help_width() -> int:
    """The width argparse wraps help to: ``shutil.get_terminal_size().columns - 2``,
    worked out as shutil does (COLUMNS, else the terminal of stdout, else 80) without
    importing it.  argparse makes a formatter for every add_argument, and shutil brings
    zlib, bz2 and lzma with it: 2-3 ms of the start-up of a command line argparse reads
    (and of the virtual robot's, a user component of both shipped configs, given
    arguments)."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns
        except (AttributeError, ValueError, OSError):
            columns = 0
        columns = columns or 80
    return columns - 2


def _number(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return value


def _positive(text: str) -> float:
    value = _number(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} is not positive")
    return value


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


class _Fallback(Exception):
    """A command line the one-subcommand parser does not take as it is: the full
    parser parses it again (and words any error, as always)."""


class _QuickParser(_Parser):
    def error(self, message: str):
        raise _Fallback(message)


class _Skipped:
    """What build_parser builds of a subcommand the command line does not name: it
    takes every call (add_argument, set_defaults, add_subparsers...) and keeps nothing."""

    def _takes(self, *args, **kwargs):
        return self

    # the calls build_parser makes, found without a __getattr__ call (quicker)
    add_argument = set_defaults = add_subparsers = add_parser = _takes

    def __getattr__(self, name):
        return self._takes


class _OnlyOne:
    """add_subparsers' action, adding the parser of one subcommand alone."""

    def __init__(self, action, name: str):
        self._action, self._name = action, name

    def add_parser(self, name, **kwargs):
        return self._action.add_parser(name, **kwargs) if name == self._name else _Skipped()


def _config_parent() -> argparse.ArgumentParser:
    """The parent parser of ``--config``, the machine's INI, that most subcommands take;
    its help is theirs, but where a subcommand gives its own (``config_help=``)."""
    shared = argparse.ArgumentParser(add_help=False, formatter_class=HelpFormatter)
    shared.add_argument("--config", metavar="INI", help="machine config (default: configs/sim.ini)")
    return shared


#: --config's help for ik and fk
_GEOMETRY = "machine config ([KINS] geometry); default: the embedded geometry"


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
    config = [_config_parent()]

    ik = sub.add_parser("ik", help="joint angles (deg) of a tool point (mm)",
                        description="Inverse kinematics: prints j0 j1 j2 in degrees.",
                        parents=config, config_help=_GEOMETRY)
    for name in ("x", "y", "z"):
        ik.add_argument(name, type=_number, help=f"{name.upper()}, mm")
    ik.add_argument("--elbow", choices=("out", "in"), default="out",
                    help="which root of each chain (default: out, the seed's first)")
    ik.set_defaults(func=_command("kins", "cmd_ik", needs=("kinematics",)))

    fk = sub.add_parser("fk", help="tool point (mm) of joint angles (deg)",
                        description="Forward kinematics: prints x y z in millimetres.",
                        parents=config, config_help=_GEOMETRY)
    for name in ("t1", "t2", "t3"):
        fk.add_argument(name, type=_number, help=f"joint {name[1:]} angle, deg")
    fk.add_argument("--platform", choices=("below", "above"), default="below",
                    help="which assembly (default: below the elbows)")
    fk.set_defaults(func=_command("kins", "cmd_fk", needs=("kinematics",)))

    canon = sub.add_parser("canon", help="print a G-code program's canonical calls",
                           description="Interpret FILE.ngc and print LinuxCNC's canonical "
                           "calls in the format of its standalone interpreter (rs274 -g).",
                           parents=config, config_help="interpret as this machine's interpreter: "
                           "its axes ([TRAJ]COORDINATES, U V W too), [RS274NGC] options, mm")
    canon.add_argument("program", metavar="FILE.ngc")
    canon.add_argument("--path", action="append", default=[], metavar="DIR",
                       help="folder to search for subroutine files (repeatable)")
    canon.add_argument("--block-delete", action="store_true",
                       help="skip lines starting with / (off by default, as in rs274)")
    canon.add_argument("--machine-units", choices=("in", "mm"), default=None,
                       help="units of the offset parameters #5161-#5390 (default: in, "
                            "as rs274; mm with --config)")
    _max_lines(canon)
    canon.set_defaults(func=_command("gcode", "cmd_canon", needs=("gcode",)))

    check = sub.add_parser("check", help="verify a program along its whole path",
                           description="Interpret and plan FILE.ngc without running it and "
                           "verify the whole path: workspace, joint and passive limits, "
                           "singularities, joint speed and acceleration, collisions. One "
                           "FILE:LINE: message per violation; exit 1 if any.", parents=config)
    check.add_argument("program", metavar="FILE.ngc")
    _max_lines(check)
    check.set_defaults(func=CHECK)

    prev = sub.add_parser("preview", help="draw a program's path coloured by speed",
                          description="Plan FILE.ngc and draw its path in 3D and from above, "
                          "coloured by the tool's speed, with the check's violations marked.",
                          parents=config)
    prev.add_argument("program", metavar="FILE.ngc")
    prev.add_argument("--png", required=True, metavar="OUT.png")
    _max_lines(prev)
    prev.set_defaults(func=_command("gcode", "cmd_preview", needs=("pipeline", "preview")))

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
    hal.set_defaults(func=_command("run", "cmd_hal"))

    run = sub.add_parser("run", help="run a program on the machine the config wires up",
                         description="Interpret, plan and run FILE.ngc through the HAL of the "
                         "config's [HAL]HALFILE files (the virtual robot by default), in "
                         "simulated time, and print a summary.", parents=config)
    run.add_argument("program", metavar="FILE.ngc")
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
    run.set_defaults(func=RUN)

    lat = sub.add_parser("latency-test", help="measure the thread timing jitter, as LinuxCNC's",
                         description="Run an empty base thread and servo thread paced to the "
                         "wall clock and print their jitter (actual start - deadline), a "
                         "histogram, and what it means for software step generation.",
                         parents=config)
    lat.add_argument("--seconds", type=_number, default=5.0, help="how long (default: 5)")
    lat.add_argument("--base-period", type=_whole(0), metavar="NS",
                     help="base thread period, ns, 0 for none (default: the config's "
                          "[EMCMOT]BASE_PERIOD)")
    lat.add_argument("--servo-period", type=_count, metavar="NS",
                     help="servo thread period, ns (default: the config's [EMCMOT]SERVO_PERIOD)")
    lat.set_defaults(func=_command("latency", "cmd_latency_test", needs=("hal.realtime",)))

    cal = sub.add_parser("calibrate", help="identify the exact model from measured tool points",
                         description="Identify the exact model ([CHAIN_n]) from MEAS.csv "
                         "(j0,j1,j2,x,y,z: commanded joint angles in deg, the measured tool "
                         "point in mm in the base frame) by nonlinear least squares; print a "
                         "report and write OUT.ini, the config with the calibrated chains "
                         "(deltakins run with it compensates). With --plan N, write instead a "
                         "G-code program that visits N poses chosen for identifiability.",
                         parents=config, config_help="machine config, the start model and its "
                         "limits (default: configs/sim.ini)")
    cal.add_argument("measurements", nargs="?", metavar="MEAS.csv")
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
    cal.set_defaults(func=_command("calibrate", "cmd_calibrate",
                                   needs=("calibration.commands",)))

    sim = sub.add_parser("simulate-measurements", help="measurements of a robot with random errors",
                         description="Give the config's robot random geometric errors (every "
                         "chain parameter), command it to poses with the config's IK, and write "
                         "the commanded joints and the measured (true + noise) tool points as "
                         "MEAS.csv for deltakins calibrate.", parents=config)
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
    sim.set_defaults(func=_command("calibrate", "cmd_simulate_measurements",
                                   needs=("calibration.commands",)))

    wsp = sub.add_parser("workspace", help="workspace, singularity and transmission analysis",
                         description="Scan the robot's workspace on a voxel grid (C kernels): the "
                         "reachable workspace under the joint limits and the usable one (passive "
                         "joints, MIN_CONDITIONING), their volumes, the largest upright cylinder in "
                         "the usable workspace, the conditioning (GCI), det J_x / det J_theta and the "
                         "singular surfaces, the tool speed and force available in every direction. "
                         "Prints a summary; exit 1 if there is no usable cylinder.", parents=config)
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
    wsp.set_defaults(func=_command("workspace", "cmd_workspace", needs=("workspace.command",)))

    des = sub.add_parser("design", help="the geometry (R, r, l1, l2) that meets a required workspace best",
                         description="Search R, r, l1, l2 within bounds for the robot whose usable "
                         "workspace (the config's joint ranges, passive limits and MIN_CONDITIONING, or "
                         "the flags') holds an upright cylinder of the given diameter and height and that "
                         "is best by the criterion: arms (the smallest l1 + l2), gci (the best GCI over "
                         "the cylinder) or speed (the largest tool speed guaranteed in every direction "
                         "over it, from the joints' MAX_VELOCITY). A Sobol sample with coarse ray "
                         "assessments, COBYLA from the best few, the result verified on the cylinder's "
                         "points and a workspace scan. Writes the config with the new [KINS] geometry; "
                         "exit 1 if no geometry within the bounds meets every constraint.",
                         parents=config, config_help="machine config: the limits, lE, the start "
                         "geometry and the file OUT.ini is made from (default: configs/sim.ini)")
    des.add_argument("--diameter", type=_positive, required=True, metavar="MM",
                     help="the required cylinder's diameter")
    des.add_argument("--height", type=_positive, required=True, metavar="MM",
                     help="the required cylinder's height")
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
    des.set_defaults(func=_command("workspace", "cmd_design", needs=("workspace.design",)))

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
    inst.set_defaults(func=_command("linuxcnc", "cmd_linuxcnc_install"))
    lcfg = lsub.add_parser("config", help="write a LinuxCNC configuration for this robot",
                           description="Write a LinuxCNC 2.9 configuration folder for the robot "
                           "of INI (a calibrated INI's exact model included): NAME.ini (its "
                           "joints, limits and [TRAJ]; [KINS]KINEMATICS = deltakins conventions=seed: "
                           "deltakins' frame and joint sign, so that the programs and joint "
                           "angles are those of deltakins run), NAME.hal (the module's geometry and chain pins, motmod, "
                           "the motors looped back, or for a stepper machine stepgen and "
                           "hal_parport), NAME.tbl; then: linuxcnc DIR/NAME.ini.",
                           parents=config, config_help="the machine (default: configs/sim.ini)")
    lcfg.add_argument("-o", "--output", metavar="DIR", required=True, help="the folder to write")
    lcfg.add_argument("--name", help="the files' name (default: the INI's)")
    lcfg.set_defaults(func=_command("linuxcnc", "cmd_linuxcnc_config"))
    return parser


def _parse(argv: List[str]) -> argparse.Namespace:
    """The command line parsed: by the named subcommand's parser alone where it takes
    it (help included: that parser is the full one's), else by the full parser."""
    if argv and argv[0] in COMMANDS:
        try:
            return build_parser(argv[0]).parse_args(argv)
        except _Fallback:
            pass
    return build_parser().parse_args(argv)
