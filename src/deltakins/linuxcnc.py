"""deltakins' kinematics as a LinuxCNC 2.9 kinematics module (``deltakins.so``).

:func:`build_module` compiles csrc/linuxcnc/dk_lcnc_kins.c (the LinuxCNC interface:
kinematicsForward, kinematicsInverse, kinematicsType, not switchable, its HAL pins) with
exactly the kinematics sources and compiler flags of the Python extension
(:mod:`deltakins._csources`), and links it as LinuxCNC's Makefile.modinc links a uspace
module: the symbols the module exports (EXPORT_SYMBOL's .rtapi_export section) global,
every other one local.  :func:`install` puts it where rtapi_app loads modules from.

Needs a C compiler, binutils (ld, objcopy) and LinuxCNC's headers (Debian's
``linuxcnc-uspace-dev``: /usr/include/linuxcnc).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sysconfig
import tempfile
from pathlib import Path
from typing import List, Optional

from . import _csources
from .hal.kins import CHAIN_PINS

MODULE_NAME = "deltakins"
#: where LinuxCNC 2.9's rtapi_app loads modules from (Debian's linuxcnc-uspace)
MODULE_DIR = Path("/usr/lib/linuxcnc/modules")
INCLUDE_DIR = Path("/usr/include/linuxcnc")
#: LinuxCNC's defines for a uspace realtime module (Makefile.modinc's RTFLAGS)
LINUXCNC_DEFINES = ["-DRTAPI", "-D_GNU_SOURCE", "-Drealtime", "-D__MODULE__", "-DUSPACE",
                    "-DSIM"]


class BuildError(RuntimeError):
    """The module cannot be built or installed here: what is missing, or the tool's
    message."""


def csrc_dir() -> Path:
    """The C sources: the checkout's csrc/, or the copy an installed package carries."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parents[1] / "csrc", here / "data" / "csrc"):
        if (candidate / _csources.LINUXCNC_MODULE_SOURCE).is_file():
            return candidate
    raise BuildError("the C sources are not there (csrc/, or deltakins/data/csrc in an "
                     "installed package)")


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise BuildError(f"{name} not found: building the LinuxCNC module needs a C "
                         "compiler and binutils (apt-get install gcc binutils)")
    return path


def _run(args: List[str], cwd: Path) -> None:
    proc = subprocess.run(args, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(args[:2])}...: {(proc.stderr or proc.stdout).strip()[-2000:]}")


def kinematics_flags() -> List[str]:
    """The flags the Python extension's kinematics are compiled with (Python's own
    CFLAGS first, as setuptools puts them, then ours), and -fPIC."""
    python = (sysconfig.get_config_var("CFLAGS") or "").split()
    return python + list(_csources.CFLAGS) + ["-fPIC"]


def build_module(dest: "str | os.PathLike[str]", include: Optional[Path] = None) -> Path:
    """Build ``deltakins.so`` into the folder ``dest``; returns its path."""
    include = Path(include) if include is not None else INCLUDE_DIR
    if not (include / "kinematics.h").is_file() or not (include / "rtapi.h").is_file():
        raise BuildError(f"LinuxCNC's headers are not in {include} (kinematics.h, rtapi.h): "
                         "install linuxcnc-uspace-dev")
    cc, ld, objcopy = _tool((sysconfig.get_config_var("CC") or "cc").split()[0]), _tool("ld"), \
        _tool("objcopy")
    src = csrc_dir()
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="deltakins-module-") as tmp:
        work = Path(tmp)
        objects = []
        for name in _csources.KINEMATICS_SOURCES:
            obj = work / (Path(name).stem + ".o")
            _run([cc, *kinematics_flags(), f"-I{src}", "-c", str(src / name), "-o", str(obj)], work)
            objects.append(obj)
        glue = work / "dk_lcnc_kins.o"
        _run([cc, "-std=gnu99", "-O2", "-fPIC", "-Wall", "-Wextra", *LINUXCNC_DEFINES,
              f"-I{src}", f"-I{include}", "-c", str(src / _csources.LINUXCNC_MODULE_SOURCE),
              "-o", str(glue)], work)
        objects.append(glue)
        combined = work / "combined.o"
        _run([ld, "-d", "-r", "-o", str(combined), *map(str, objects)], work)
        symbols = work / "exports.sym"
        _run([objcopy, "-j", ".rtapi_export", "-O", "binary", str(combined), str(symbols)], work)
        names = [n for n in symbols.read_bytes().split(b"\0") if n]
        script = work / "exports.ver"
        script.write_text("{ global : " + "".join(f"{n.decode()}; " for n in names)
                          + "local : * ; };\n")
        out = work / f"{MODULE_NAME}.so"
        _run([cc, "-shared", "-Bsymbolic", f"-Wl,--version-script,{script}", "-o", str(out),
              *map(str, objects), "-lm"], work)
        # whole or not at all: rtapi_app may be loading the previous one right now
        target, part = dest / out.name, dest / f".{out.name}.part"
        shutil.copyfile(out, part)
        os.chmod(part, 0o644)
        os.replace(part, target)
    return target


def install(dest: Optional["str | os.PathLike[str]"] = None) -> Path:
    """Build the module and put it in ``dest`` (default: LinuxCNC's module folder)."""
    folder = Path(dest) if dest is not None else MODULE_DIR
    if dest is None and not folder.is_dir():
        raise BuildError(f"{folder} does not exist: is LinuxCNC 2.9 (linuxcnc-uspace) "
                         "installed? (--dest DIR builds it anywhere)")
    return build_module(folder)


# -- a LinuxCNC configuration for a deltakins machine ------------------------------------

def kinematics_line(robot) -> str:
    """[KINS]KINEMATICS of the written config: the module in the machine's own frame
    and joint sign, so that its programs, limits and joint angles are those of
    deltakins run."""
    return "deltakins conventions=seed" if robot.frame == "seed" else "deltakins"


def _joint_limits(ini, j: int):
    """[JOINT_j]'s MIN_LIMIT, MAX_LIMIT and HOME (the module in the machine's frame)."""
    return (ini.number(f"JOINT_{j}", "MIN_LIMIT"), ini.number(f"JOINT_{j}", "MAX_LIMIT"),
            ini.number(f"JOINT_{j}", "HOME", 0.0))


def config_texts(ini_path: "str | os.PathLike[str]", name: str) -> dict:
    """The files of a LinuxCNC 2.9 configuration for the machine of ``ini_path`` (a
    deltakins INI, a calibrated one included): {file name: text}."""
    from .config import Ini, joint_count, machine_units
    from .pipeline import machine_robot

    ini = Ini.read(ini_path)
    robot = machine_robot(ini)
    joints = joint_count(ini)
    coordinates = ini.get("TRAJ", "COORDINATES") or "XYZA"[:max(3, joints)]
    letters = [c for c in coordinates.upper() if not c.isspace()]
    vmax, amax = ini.number("TRAJ", "MAX_LINEAR_VELOCITY"), ini.number("TRAJ", "MAX_LINEAR_ACCELERATION")
    reach = robot.R + robot.l1 + robot.l2 + abs(robot.lE)
    box = {"X": (-reach, reach), "Y": (-reach, reach), "Z": (-reach, robot.l1)}
    text = [f"# LinuxCNC 2.9 configuration written by deltakins from {os.path.abspath(ini_path)}",
            "[EMC]", "VERSION = 1.1", f"MACHINE = {name}",
            "[DISPLAY]", "DISPLAY = axis", "CYCLE_TIME = 0.100",
            "[TASK]", "TASK = milltask", "CYCLE_TIME = 0.001",
            "[RS274NGC]", f"PARAMETER_FILE = {name}.var",
            "[EMCMOT]", "EMCMOT = motmod", "COMM_TIMEOUT = 1.0",
            f"SERVO_PERIOD = {int(ini.number('EMCMOT', 'SERVO_PERIOD', 1_000_000))}",
            "[EMCIO]", "EMCIO = io", "CYCLE_TIME = 0.100", f"TOOL_TABLE = {name}.tbl",
            "[HAL]", f"HALFILE = {name}.hal",
            "[TRAJ]", f"COORDINATES = {' '.join(letters)}",
            f"LINEAR_UNITS = {'inch' if machine_units(ini) == 'in' else 'mm'}",
            "ANGULAR_UNITS = degree", f"DEFAULT_LINEAR_VELOCITY = {vmax!r}",
            f"MAX_LINEAR_VELOCITY = {vmax!r}", f"DEFAULT_LINEAR_ACCELERATION = {amax!r}",
            f"MAX_LINEAR_ACCELERATION = {amax!r}",
            "[KINS]", f"KINEMATICS = {kinematics_line(robot)}", f"JOINTS = {joints}"]
    for letter in letters:
        if letter in box:
            lo, hi = box[letter]
            v, a = vmax, amax
        else:  # an extra axis: its joint's (joint n = axis n)
            j = "XYZABCUVW".index(letter)
            lo, hi, _ = _joint_limits(ini, j)
            v, a = ini.number(f"JOINT_{j}", "MAX_VELOCITY"), ini.number(f"JOINT_{j}", "MAX_ACCELERATION")
        text += [f"[AXIS_{letter}]", f"MIN_LIMIT = {lo!r}", f"MAX_LIMIT = {hi!r}",
                 f"MAX_VELOCITY = {v!r}", f"MAX_ACCELERATION = {a!r}"]
    for j in range(joints):
        lo, hi, home = _joint_limits(ini, j)
        ferror = ini.number(f"JOINT_{j}", "FERROR", 1.0)
        text += [f"[JOINT_{j}]", f"TYPE = {'LINEAR' if j >= 6 else 'ANGULAR'}",
                 f"MIN_LIMIT = {lo!r}", f"MAX_LIMIT = {hi!r}",
                 f"MAX_VELOCITY = {ini.number(f'JOINT_{j}', 'MAX_VELOCITY')!r}",
                 f"MAX_ACCELERATION = {ini.number(f'JOINT_{j}', 'MAX_ACCELERATION')!r}",
                 f"FERROR = {ferror!r}",
                 f"MIN_FERROR = {ini.number(f'JOINT_{j}', 'MIN_FERROR', ferror)!r}",
                 # no home switches on the simulated motors: homed where they are,
                 # at HOME
                 f"HOME = {home!r}", f"HOME_OFFSET = {home!r}", "HOME_SEARCH_VEL = 0",
                 "HOME_LATCH_VEL = 0", "HOME_SEQUENCE = 0"]
    steppers = _is_stepper(ini, joints)
    if steppers:
        base = int(ini.number("EMCMOT", "BASE_PERIOD"))
        at = text.index("[EMCIO]")
        text[at:at] = [f"BASE_PERIOD = {base}"]
        for j in range(joints):  # stepconf's keys, for the HAL file's [JOINT_n] lines
            at = text.index(f"[JOINT_{j}]") + 1
            text[at:at] = [f"{key} = {_stepper_value(ini, j, key)}" for key in STEPPER_KEYS]
    return {f"{name}.ini": "\n".join(text) + "\n",
            f"{name}.hal": _hal_text(robot, joints, ini if steppers else None),
            f"{name}.tbl": "", }


#: a stepper machine's [JOINT_n] keys (stepconf's), copied to the LinuxCNC config
STEPPER_KEYS = ("SCALE", "STEPGEN_MAXACCEL", "STEPLEN", "STEPSPACE", "DIRSETUP", "DIRHOLD")


def _stepper_value(ini, j: int, key: str) -> str:
    value = ini.number(f"JOINT_{j}", key, 0)
    # the pulse timings are u32 HAL parameters in ns: halcmd reads them as integers
    return str(int(value)) if key in _TIMINGS else repr(float(value))


_TIMINGS = ("STEPLEN", "STEPSPACE", "DIRSETUP", "DIRHOLD")


def _is_stepper(ini, joints: int) -> bool:
    """A machine on step/dir drives (configs/parport.ini): every joint has stepconf's
    pulse timing, STEPLEN, and there is a base thread."""
    return (all(ini.get(f"JOINT_{j}", "STEPLEN") is not None for j in range(joints))
            and bool(ini.number("EMCMOT", "BASE_PERIOD", 0)))


def _motors_looped_back(joints: int) -> List[str]:
    return ([f"net j{j}-pos joint.{j}.motor-pos-cmd => joint.{j}.motor-pos-fb"
             for j in range(joints)])


def _steppers(ini, joints: int) -> List[str]:
    """stepgen and hal_parport on LinuxCNC's standard pinout (joint n step 3 + 2n, dir
    2 + 2n, enable pin 1, the vacuum pin 14), open loop as stepconf wires them,
    position-scale SCALE (the joints are deltakins' angles: the motors turn as in
    deltakins)."""
    if joints > 4:
        raise ValueError(f"[KINS]JOINTS = {joints}: the parallel port's standard pinout "
                         "has step/dir pins for 4 joints")
    lines = ['loadrt hal_parport cfg="0x378 out"',
             f"loadrt stepgen step_type={','.join(['0'] * joints)}",
             "setp parport.0.reset-time [JOINT_0]STEPLEN",
             "addf parport.0.read base-thread", "addf stepgen.make-pulses base-thread",
             "addf parport.0.write base-thread", "addf parport.0.reset base-thread",
             "addf stepgen.capture-position servo-thread"]
    for j in range(joints):
        scale = ini.number(f"JOINT_{j}", "SCALE")
        lines += [f"net j{j}-step stepgen.{j}.step => parport.0.pin-{3 + 2 * j:02d}-out",
                  f"net j{j}-dir stepgen.{j}.dir => parport.0.pin-{2 + 2 * j:02d}-out",
                  f"setp parport.0.pin-{3 + 2 * j:02d}-out-reset 1",
                  f"net j{j}-pos-cmd joint.{j}.motor-pos-cmd => stepgen.{j}.position-cmd",
                  f"net j{j}-pos-fb stepgen.{j}.position-fb => joint.{j}.motor-pos-fb",
                  f"net j{j}-enable joint.{j}.amp-enable-out => stepgen.{j}.enable"
                  + (" parport.0.pin-01-out" if j == 0 else ""),
                  f"setp stepgen.{j}.position-scale {scale!r}"]
        lines += [f"setp stepgen.{j}.{param} [JOINT_{j}]{key}" for param, key in (
            ("maxaccel", "STEPGEN_MAXACCEL"), ("steplen", "STEPLEN"),
            ("stepspace", "STEPSPACE"), ("dirsetup", "DIRSETUP"), ("dirhold", "DIRHOLD"))]
    return lines


# the vacuum, as deltakins' own HAL files wire it: M3/M4, M7, M8 or M62/M64 P0
_VACUUM = ["loadrt or2 count=3", "addf or2.0 servo-thread", "addf or2.1 servo-thread",
           "addf or2.2 servo-thread", "net spindle-on spindle.0.on => or2.0.in0",
           "net mist iocontrol.0.coolant-mist => or2.0.in1",
           "net flood iocontrol.0.coolant-flood => or2.1.in0",
           "net dout-00 motion.digital-out-00 => or2.1.in1",
           "net spindle-or-mist or2.0.out => or2.2.in0",
           "net flood-or-dout or2.1.out => or2.2.in1"]


def _hal_text(robot, joints: int, steppers=None) -> str:
    """The HAL file: the module and its pins, motmod, and the motors: looped back, or,
    with ``steppers`` (the stepper machine's Ini), stepgen and the parallel port."""
    threads = ("base_period_nsec=[EMCMOT]BASE_PERIOD " if steppers is not None else "")
    lines = ["# deltakins' kinematics and motion; the motors "
             + ("on step/dir drives on the parallel port" if steppers is not None
                else "looped back (a simulated machine)"),
             "loadrt [KINS]KINEMATICS",
             f"loadrt [EMCMOT]EMCMOT {threads}servo_period_nsec=[EMCMOT]SERVO_PERIOD "
             "num_joints=[KINS]JOINTS"]
    if steppers is not None:
        lines += _steppers(steppers, joints)
    lines += ["addf motion-command-handler servo-thread",
             "addf motion-controller servo-thread"]
    if steppers is not None:
        lines.append("addf stepgen.update-freq servo-thread")
    lines += [f"setp deltakins.platformradius {robot.R!r}",
             f"setp deltakins.thighlength {robot.l1!r}",
             f"setp deltakins.shinlength {robot.l2!r}",
             f"setp deltakins.footradius {robot.r!r}",
             f"setp deltakins.toollength {robot.lE!r}"]
    if robot.is_exact:
        lines.append("# the exact (calibrated) model: its chains, deltakins' frame and units")
        lines.append("setp deltakins.exact 1")
        for i, chain in enumerate(robot.chains):
            lines += [f"setp deltakins.chain.{i}.{key} {getattr(chain, key.replace('-', '_'))!r}"
                      for key in CHAIN_PINS]
    if steppers is None:
        lines += _motors_looped_back(joints)
    lines += _VACUUM + ["net vacuum or2.2.out" + (" => parport.0.pin-14-out"
                                                  if steppers is not None else "")]
    lines += ["net estop-loop iocontrol.0.user-enable-out => iocontrol.0.emc-enable-in",
              "net tool-prep-loop iocontrol.0.tool-prepare => iocontrol.0.tool-prepared",
              "net tool-change-loop iocontrol.0.tool-change => iocontrol.0.tool-changed"]
    return "\n".join(lines) + "\n"


def write_config(ini_path: "str | os.PathLike[str]", out_dir: "str | os.PathLike[str]",
                 name: Optional[str] = None) -> Path:
    """Write the LinuxCNC configuration of :func:`config_texts` into ``out_dir``, each
    file whole or not at all (files.Outputs: a file that is the machine's INI or one of
    its HAL files is refused, OutputError); returns its INI's path (``linuxcnc PATH``
    runs the robot)."""
    from .config import ConfigError, Ini
    from .files import Outputs
    from .run import halfiles

    name = name or Path(ini_path).stem
    texts = config_texts(ini_path, name)
    try:
        inputs = [os.fspath(ini_path), *halfiles(Ini.read(ini_path))]
    except ConfigError:  # (no HAL files to keep: only the INI is an input)
        inputs = [os.fspath(ini_path)]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with Outputs(inputs) as outputs:
        for file, text in texts.items():
            with open(outputs.claim(out / file, "-o"), "w") as f:
                f.write(text)
    return out / f"{name}.ini"
