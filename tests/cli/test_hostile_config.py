"""Hostile machine configs: every rule of deltakins.config_schema broken at its line,
files that are no config at all (/dev/zero, a folder, a FIFO, a huge or binary file),
LinuxCNC's INI syntax (continuations, #INCLUDE, duplicates), the shipped configs and
LinuxCNC-style extra keys accepted, every command refusing a bad config with exit 2
and its FILE:LINE message, and random mutations of the shipped configs that either
load or raise ConfigError with a line (hypothesis)."""
import dataclasses
import math
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from support import ROOT
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import deltakins as dk
from deltakins import config_schema as schema
from deltakins import limits
from deltakins.check import CheckConfig
from deltakins.config import ConfigError, Ini
from deltakins.planner import limits_from_ini
from deltakins.targets.virtual.geometry import obstacle_shapes, parallelogram_width
from deltakins.workspace import WorkspaceLimits

SIM = ROOT / "configs" / "sim.ini"
PARPORT = ROOT / "configs" / "parport.ini"
LINUXCNC_CONFIGS = Path("/usr/share/doc/linuxcnc/examples/sample-configs")
MEMORY = 3 * 2**30  # address space a deltakins subprocess may take

PERIOD_WHY = "(deltakins runs threads of 1 us to 1 s: limits.MIN_THREAD_PERIOD_NS, MAX_THREAD_PERIOD_NS)"
U32_NS = ("must be between 0 and 1000000000 ns (a u32 HAL parameter in ns; beyond a thread period "
          "it is no pulse timing)")
HOME_WHY = "a run starts at HOME, which must be inside the joint's range"
JOINTS_WHY = ("(deltakins drives a rotary delta: 3 arms and up to 6 extra axes, as "
              "LinuxCNC's 9)")


# -- helpers ---------------------------------------------------------------------------------

def _key_line(lines, section, key):
    """The 1-based line of [section]key in ``lines`` (a plain scan, not deltakins' parser),
    or None; and the line of the section's header."""
    current, header = None, None
    for n, raw in enumerate(lines, 1):
        s = raw.strip()
        if s.startswith("[") and s.endswith("]"):
            current = s[1:-1]
            if current == section:
                header = n
            continue
        if current == section and re.match(rf"{re.escape(key)}\s*=", s):
            return n, header
    return None, header


def with_key(text, section, key, value):
    """``text`` with [section]key = value: the key replaced where the section has it, else
    put right after the section's header (the section appended where there is none).
    Returns (text, the key's line)."""
    lines = text.splitlines()
    line, header = _key_line(lines, section, key)
    if line is not None:
        lines[line - 1] = f"{key} = {value}"
    elif header is not None:
        lines.insert(header, f"{key} = {value}")
        line = header + 1
    else:
        lines += ["", f"[{section}]", f"{key} = {value}"]
        line = len(lines)
    return "\n".join(lines) + "\n", line


def write(folder, text, name="m.ini"):
    path = Path(folder) / name
    path.write_bytes(text.encode("utf-8") if isinstance(text, str) else text)
    return path


def refused(path):
    """The ConfigError that reading ``path`` raises (it must raise one)."""
    with pytest.raises(ConfigError) as info:
        Ini.read(path)
    return info.value


def _address_space():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def deltakins(*args, timeout=60, cwd=ROOT):
    """``deltakins ARGS`` in a subprocess, with a wall-clock and a memory limit; a
    traceback in its output fails the test."""
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "deltakins", *map(str, args)], capture_output=True,
                       text=True, timeout=timeout, preexec_fn=_address_space, cwd=cwd)
    p.elapsed = time.monotonic() - t0
    assert "Traceback" not in p.stdout + p.stderr, p.stderr[-3000:]
    return p


# -- every rule, at its line -------------------------------------------------------------------

S, P = SIM, PARPORT
#: (base config, section, key, value, what the message says after "[SECTION]KEY = VALUE ").
#: ``{KEY}`` in the text is the line of another key of the section.
CASES = [
    (S, "KINS", "KINEMATICS", "trivkins", "must be 'rotarydeltakins' or 'deltakins'"),
    (S, "KINS", "KINEMATICS", "rotarydeltakins extra=1", "has the module argument 'extra=1', "
     "which deltakins does not know (rotarydeltakins takes none)"),
    (S, "KINS", "KINEMATICS", "deltakins conventions=bogus", "has conventions=bogus: the "
     "conventions are rotarydelta (LinuxCNC's frame and joint sign, the default) or seed "
     "(deltakins' own)"),
    (S, "KINS", "KINEMATICS", "deltakins conventions=seed x", "has the module argument 'x', "
     "which deltakins does not know (deltakins takes conventions=rotarydelta or "
     "conventions=seed)"),
    (S, "KINS", "JOINTS", "2", "must be between 3 and 9 " + JOINTS_WHY),
    (S, "KINS", "JOINTS", "99", "must be between 3 and 9 " + JOINTS_WHY),
    (S, "KINS", "JOINTS", "10", "must be between 3 and 9 " + JOINTS_WHY),
    (S, "KINS", "JOINTS", "4.0", "must be an integer"),
    (S, "KINS", "R", "-1", "must be >= 0 and <= 1e+09 mm"),
    (S, "KINS", "r", "-0.5", "must be >= 0 and <= 1e+09 mm"),
    (S, "KINS", "l1", "0", "must be > 0 and <= 1e+09 mm (an arm of no length is none)"),
    (S, "KINS", "l2", "1e10", "must be > 0 and <= 1e+09 mm"),
    (S, "KINS", "lE", "-2e9", "must be >= -1e+09 and <= 1e+09 mm"),
    (S, "KINS", "SWING_LIMIT", "0", "must be > 0 and <= 90 deg (a swing out of a plane is at most 90 "
                                    "deg; 0 would refuse every pose)"),
    (S, "KINS", "SWING_LIMIT", "91", "must be > 0 and <= 90 deg (a swing out of a plane is at most 90 "
                                     "deg; 0 would refuse every pose)"),
    (S, "KINS", "ELBOW_MIN", "-181", "must be >= -180 and <= 180 deg"),
    (S, "KINS", "ELBOW_MAX", "180.5", "must be >= -180 and <= 180 deg"),
    (S, "KINS", "ELBOW_MIN", "175", "must be below ELBOW_MAX = 170 (line {ELBOW_MAX})"),
    (S, "KINS", "ELBOW_MIN", "170", "must be below ELBOW_MAX = 170 (line {ELBOW_MAX})"),
    (S, "KINS", "MIN_CONDITIONING", "1.5", "must be >= 0 and <= 1 (1/cond(J) is in [0, 1])"),
    (S, "KINS", "MIN_CONDITIONING", "-0.1", "must be >= 0 and <= 1 (1/cond(J) is in [0, 1])"),
    (S, "KINS", "LINK_RADIUS", "-15", "must be >= 0 and <= 1e+09 mm"),
    (S, "KINS", "PARALLELOGRAM_WIDTH", "0", "must be > 0 and <= 1e+09 mm"),
    (S, "CHAIN_0", "AXIS_TILT", "90", "must be > -90 and < 90 deg (at 90 deg the axis is vertical: "
                                      "the arm swings in a horizontal plane, no delta)"),
    (S, "CHAIN_1", "AXIS_YAW", "-90", "must be > -90 and < 90 deg (at 90 deg the axis lies along the "
                                      "arm: the arm cannot swing)"),
    (S, "CHAIN_2", "THETA_OFFSET", "181", "must be >= -180 and <= 180 deg"),
    (S, "CHAIN_0", "BASE_ANGLE", "721", "must be >= -720 and <= 720 deg (beyond two turns it is a "
                                        "typing error)"),
    (S, "CHAIN_0", "PLATFORM_ANGLE", "-721", "must be >= -720 and <= 720 deg"),
    (S, "CHAIN_0", "L1", "0", "must be > 0 and <= 1e+09 mm"),
    (S, "CHAIN_1", "L2", "-1244", "must be > 0 and <= 1e+09 mm"),
    (S, "CHAIN_2", "BASE_RADIUS", "-1", "must be >= 0 and <= 1e+09 mm"),
    (S, "CHAIN_0", "PLATFORM_RADIUS", "-1", "must be >= 0 and <= 1e+09 mm"),
    (S, "CHAIN_0", "BASE_HEIGHT", "1e10", "must be >= -1e+09 and <= 1e+09 mm"),
    (S, "CHAIN_0", "PLATFORM_HEIGHT", "-1e10", "must be >= -1e+09 and <= 1e+09 mm"),
    (S, "EMCMOT", "EMCMOT", "tpmod", "must be 'motmod' (deltakins has LinuxCNC's motmod only)"),
    (S, "EMCMOT", "SERVO_PERIOD", "1000000.5", "must be an integer number of ns"),
    (S, "EMCMOT", "SERVO_PERIOD", "1", "must be between 1000 and 1000000000 ns " + PERIOD_WHY),
    (S, "EMCMOT", "SERVO_PERIOD", "0", "must be between 1000 and 1000000000 ns " + PERIOD_WHY),
    (S, "EMCMOT", "SERVO_PERIOD", "2000000000", "must be between 1000 and 1000000000 ns " + PERIOD_WHY),
    (P, "EMCMOT", "BASE_PERIOD", "1", "must be 0 (no base thread) or between 1000 and 1000000000 ns "
                                      + PERIOD_WHY),
    (P, "EMCMOT", "BASE_PERIOD", "2000000", "must be at most SERVO_PERIOD = 1000000 (line "
                                            "{SERVO_PERIOD}): the base thread is the fast one "
                                            "(LinuxCNC's motmod: \"bad servo period\")"),
    (S, "TRAJ", "MAX_LINEAR_VELOCITY", "-10", "must be > 0 and <= 1e+12 mm/s"),
    (S, "TRAJ", "MAX_LINEAR_VELOCITY", "0", "must be > 0 and <= 1e+12 mm/s"),
    (S, "TRAJ", "MAX_LINEAR_ACCELERATION", "nan", "is not finite"),
    (S, "TRAJ", "COORDINATES", "XYZABE", "names 'E', no axis (LinuxCNC's are X Y Z A B C U V W)"),
    (S, "TRAJ", "COORDINATES", "X Y Z Z", "names an axis twice (a delta drives each axis by its "
                                          "kinematics once)"),
    (S, "TRAJ", "COORDINATES", "XY", "must name X, Y and Z (the tool point)"),
    (S, "TRAJ", "COORDINATES", "XYZQ", "names 'Q', no axis (LinuxCNC's are X Y Z A B C U V W)"),
    (S, "TRAJ", "MAX_PROGRAM_TIME", "0", "must be > 0 and <= 1e+09 s (times in ns fit an int64)"),
    (S, "TRAJ", "MAX_PROGRAM_TIME", "1e10", "must be > 0 and <= 1e+09 s (times in ns fit an int64)"),
    (S, "TRAJ", "LINEAR_UNITS", "cm", "must be mm, metric, in, inch or imperial (or LinuxCNC's "
     "units per mm: 1 or 1/25.4): deltakins' machines are metric or inch"),
    (S, "TRAJ", "LINEAR_UNITS", "0.1", "must be mm, metric, in, inch or imperial (or LinuxCNC's "
     "units per mm: 1 or 1/25.4): deltakins' machines are metric or inch"),
    (S, "TRAJ", "LINEAR_UNITS", "nan", "must be mm, metric, in, inch or imperial (or LinuxCNC's "
     "units per mm: 1 or 1/25.4): deltakins' machines are metric or inch"),
    (S, "TRAJ", "ANGULAR_UNITS", "rad", "must be deg or degree (or the number 1): deltakins works in "
                                        "degrees"),
    (S, "JOINT_0", "TYPE", "LINEAR", "must be 'ANGULAR' (the arms and A B C turn (ANGULAR); "
                                     "U V W slide (LINEAR))"),
    (S, "JOINT_1", "HOME", "100", "is above MAX_LIMIT = 85 (line {MAX_LIMIT}): " + HOME_WHY),
    (S, "JOINT_1", "HOME", "-70", "is below MIN_LIMIT = -60 (line {MIN_LIMIT}): " + HOME_WHY),
    (S, "JOINT_2", "MIN_LIMIT", "90", "must be below MAX_LIMIT = 85 (line {MAX_LIMIT})"),
    (S, "JOINT_2", "MIN_LIMIT", "85", "must be below MAX_LIMIT = 85 (line {MAX_LIMIT})"),
    (S, "JOINT_2", "MAX_LIMIT", "abc", "is not a number"),
    (S, "JOINT_0", "MAX_VELOCITY", "-10", "must be > 0 and <= 1e+12 deg/s"),
    (S, "JOINT_3", "MAX_ACCELERATION", "0", "must be > 0 and <= 1e+12 deg/s^2"),
    (S, "JOINT_0", "SCALE", "0", "must be nonzero and within +-1e+09 steps/deg (0 steps per degree "
                                 "drives nothing)"),
    (S, "JOINT_1", "SCALE", "-1e10", "must be nonzero and within +-1e+09 steps/deg (0 steps per "
                                     "degree drives nothing)"),
    (S, "JOINT_0", "STEPGEN_MAXACCEL", "-1", "must be >= 0 and <= 1e+12 deg/s^2 (0: none, as "
                                             "stepgen's maxaccel)"),
    (S, "JOINT_0", "FERROR", "-1", "must be > 0 and <= 1e+15 deg"),
    (S, "JOINT_0", "MIN_FERROR", "0", "must be > 0 and <= 1e+15 deg (LinuxCNC: never 0, a joint at "
                                      "rest would abort on any error)"),
    (S, "JOINT_0", "MIN_FERROR", "2", "must be at most FERROR = 1 (line {FERROR}): the limit ramps "
                                      "from MIN_FERROR at rest up to FERROR"),
    (P, "JOINT_0", "STEPLEN", "2000.5", "must be an integer number of ns"),
    (P, "JOINT_1", "STEPSPACE", "-1", U32_NS),
    (P, "JOINT_2", "DIRSETUP", "2e9", "must be an integer number of ns"),
    (P, "JOINT_3", "DIRHOLD", "2000000000", U32_NS),
    (S, "JOINT_0", "MAX_TORQUE", "0", "must be > 0 and <= 1e+12 N m"),
    (S, "DISPLAY", "SAMPLE_PERIOD", "0", "must be between 1000 and 1000000000 ns " + PERIOD_WHY),
    (S, "HAL", "USER_TIMEOUT", "0", "must be > 0 and <= 3600 s (no longer than a HAL session may run)"),
    (S, "HAL", "USER_TIMEOUT", "inf", "is not finite"),
    (S, "RS274NGC", "SUBROUTINE_PATH", "subs: more", "has spaces around a folder name (LinuxCNC: no "
                                                     "whitespace in the list)"),
    (S, "RS274NGC", "SUBROUTINE_PATH", ":".join("abcdefghijk"), "names 11 folders: LinuxCNC searches "
                                                                "at most 10"),
    (S, "RS274NGC", "MAX_EXECUTED_LINES", "0", "must be between 1 and 9223372036854775807 (a count "
                                               "that fits an int64)"),
    (S, "RS274NGC", "MAX_EXECUTED_LINES", "1e6", "must be an integer"),
    (P, "STEPDRIVER", "MIN_HIGH", "-1", U32_NS),
    (P, "STEPDRIVER", "MIN_LOW", "1.9e3", "must be an integer number of ns"),
    (P, "STEPDRIVER", "DIR_SETUP", "x", "is not a number"),
    (P, "STEPDRIVER", "DIR_HOLD", "10000000000", U32_NS),
    (S, "OBSTACLE_0", "TYPE", "sphere", "must be 'box' or 'cylinder'"),
    (S, "OBSTACLE_1", "RADIUS", "-40", "must be > 0 and <= 1e+09 mm"),
    (S, "OBSTACLE_1", "RADIUS", "0", "must be > 0 and <= 1e+09 mm"),
    (S, "OBSTACLE_0", "MIN", "-700 -700", "must be 3 numbers (mm), not 2"),
    (S, "OBSTACLE_0", "MAX", "700 inf -1230", "has 'inf', which is not finite"),
    (S, "OBSTACLE_0", "MIN", "800 -700 -1300", "is above MAX = 700 700 -1230 (line {MAX}) in x"),
    (S, "OBSTACLE_1", "CENTER", "520,-520,0", "must be 2 numbers (mm), not 3"),
    (S, "OBSTACLE_1", "Z_MIN", "-600", "must be below Z_MAX = -700 (line {Z_MAX})"),
    (S, "OBSTACLE_1", "Z_MIN", "-700", "must be below Z_MAX = -700 (line {Z_MAX})"),
    (S, "OBSTACLE_1", "Z_MAX", "2e9", "must be >= -1e+09 and <= 1e+09 mm"),
    (S, "OBSTACLE_0", "RADIUS", "40", "is a cylinder's key, and [OBSTACLE_0] is a box"),
    (S, "OBSTACLE_1", "MIN", "0 0 0", "is a box's key, and [OBSTACLE_1] is a cylinder"),
    (S, "AXIS_X", "MAX_VELOCITY", "0", "must be > 0 and <= 1e+12 mm/s"),
    (S, "TRAJ", "PLANNER_TYPE", "2", "must be 0 or 1 (LinuxCNC's 2 is its experimental 9D "
                                     "planner, which deltakins does not have)"),
    (S, "TRAJ", "PLANNER_TYPE", "1.5", "must be an integer"),
    (S, "TRAJ", "MAX_LINEAR_JERK", "-1", "must be >= 0 and <= 1e+12 mm/s^3 (below 1: "
                                         "PLANNER_TYPE = 1 falls back to the trapezoidal "
                                         "planner, as LinuxCNC's does)"),
    (S, "JOINT_0", "MAX_JERK", "nan", "is not finite"),
    (S, "AXIS_X", "MAX_JERK", "-5", "must be >= 0 and <= 1e+12 mm/s^3 (0: none, as LinuxCNC's "
                                    "default)"),
    (S, "AXIS_A", "MAX_ACCELERATION", "-5", "must be > 0 and <= 1e+12 deg/s^2"),
    (S, "AXIS_Z", "MIN_LIMIT", "nan", "is not finite"),
    (S, "AXIS_W", "MAX_LIMIT", "x", "is not a number"),
    (S, "EMCIO", "EMCIO", "iov2", "must be 'io' (deltakins has LinuxCNC's io)"),
    (S, "HAL", "HALUI", "", "has no value (LinuxCNC's halui: not loaded (its GUI-side "
     "controls), said in one line)"),
    (S, "HAL", "POSTGUI_HALFILE", "", "has no value (a halcmd file LinuxCNC runs once its GUI "
     "is up: not run (its pins are the GUI's), said in one line)"),
    (S, "HAL", "SHUTDOWN", "", "has no value (a halcmd file LinuxCNC runs as it shuts down: "
     "not run, said in one line)"),
    # the empty value of any key the table lists
    (S, "HAL", "HALFILE", "", "has no value (a halcmd file the machine is wired by (run in order))"),
    (P, "STEPDRIVER", "MODEL", "", "has no value (the stepper driver's name (a note))"),
    (S, "JOINT_0", "MAX_VELOCITY", "", "has no value (the joint's top speed (planner, check, stepdir))"),
]


def _expected(path, text, line, section, key, value, tail):
    lines = text.splitlines()
    tail = re.sub(r"\{(\w+)\}", lambda m: str(_key_line(lines, section, m.group(1))[0]), tail)
    head = f"[{section}]{key} = {value} " if value else f"[{section}]{key} "
    return f"{path}:{line}: {head}{tail}"


@pytest.mark.parametrize("base,section,key,value,tail", CASES,
                         ids=[f"{c[1]}.{c[2]}={c[3]}" for c in CASES])
def test_a_broken_rule_is_refused_at_its_line(tmp_path, base, section, key, value, tail):
    text, line = with_key(base.read_text(), section, key, value)
    path = write(tmp_path, text)
    expected = _expected(path, text, line, section, key, value, tail)
    assert str(refused(path)) == expected
    # the readers see it the same way: they go through Ini.read
    with pytest.raises(ConfigError) as info:
        dk.Delta.from_ini(path)
    assert str(info.value) == expected


def test_every_key_of_the_table_has_a_broken_case():
    tested = {(re.sub(r"\AAXIS_[A-Z]\Z", "AXIS_L", re.sub(r"_\d+\Z", "_n", c[1])), c[2]) for c in CASES}
    table = {(re.sub(r"_\d+\Z", "_n", line[1:line.index("]")]), line[line.index("]") + 1:line.index(":")])
             for line in schema.describe()}
    assert table - tested == set()
    assert len(table) >= 60


def test_a_value_at_the_edge_of_its_rule_is_accepted(tmp_path):
    edges = [(P, "EMCMOT", "BASE_PERIOD", "0"), (P, "EMCMOT", "BASE_PERIOD", "1000000"),
             (P, "EMCMOT", "BASE_PERIOD", str(limits.MIN_THREAD_PERIOD_NS)),
             (S, "DISPLAY", "SAMPLE_PERIOD", str(limits.MIN_THREAD_PERIOD_NS)),
             (S, "EMCMOT", "SERVO_PERIOD", str(limits.MAX_THREAD_PERIOD_NS)),
             (S, "KINS", "JOINTS", "3"), (S, "KINS", "KINEMATICS", "deltakins conventions=seed"),
             (S, "KINS", "SWING_LIMIT", "90"), (S, "KINS", "MIN_CONDITIONING", "0"),
             (S, "KINS", "LINK_RADIUS", "0"), (S, "KINS", "lE", "-35.5"), (S, "KINS", "r", "0"),
             (S, "JOINT_0", "SCALE", "-80"), (S, "JOINT_0", "MIN_FERROR", "1.0"),
             (S, "JOINT_0", "STEPGEN_MAXACCEL", "0"), (S, "JOINT_0", "TYPE", "angular"),
             (S, "JOINT_0", "HOME", "85"), (S, "JOINT_3", "MIN_LIMIT", "-1e99"),
             (S, "CHAIN_0", "AXIS_TILT", "89.999"), (S, "CHAIN_0", "THETA_OFFSET", "-180"),
             (S, "TRAJ", "LINEAR_UNITS", "MM"), (S, "TRAJ", "LINEAR_UNITS", "1.0"),
             (S, "TRAJ", "LINEAR_UNITS", "inch"), (S, "TRAJ", "LINEAR_UNITS", "Imperial"),
             (S, "TRAJ", "LINEAR_UNITS", "0.03937007874015748"),
             (S, "TRAJ", "ANGULAR_UNITS", "degree"), (S, "HAL", "USER_TIMEOUT", "3600"),
             (S, "RS274NGC", "SUBROUTINE_PATH", "subs::../more:"),
             (S, "RS274NGC", "MAX_EXECUTED_LINES", str(2**63 - 1)),
             (S, "OBSTACLE_0", "TYPE", "BOX"), (S, "OBSTACLE_0", "MIN", "-700, -700, -1230"),
             (S, "OBSTACLE_1", "CENTER", "520,-520")]
    for base, section, key, value in edges:
        text, line = with_key(base.read_text(), section, key, value)
        ini = Ini.read(write(tmp_path, text))
        assert ini.find(section, key) == (value, line)


def test_rules_across_keys_and_sections_of_deltakins_own(tmp_path):
    sim = SIM.read_text()
    cases = [
        (sim + "[CHAIN_0]\nBASE_RADIUS = 160\nSIZE = 3\n", "SIZE = 3",
         "[CHAIN_0] unknown key 'SIZE' (known: BASE_RADIUS, BASE_ANGLE, BASE_HEIGHT, AXIS_YAW, "
         "AXIS_TILT, THETA_OFFSET, L1, L2, PLATFORM_RADIUS, PLATFORM_ANGLE, PLATFORM_HEIGHT)"),
        (sim + "[CHAIN_3]\nBASE_RADIUS = 160\n", "[CHAIN_3]",
         "[CHAIN_3]: the robot's chains are [CHAIN_0], [CHAIN_1] and [CHAIN_2]"),
        (sim + "[OBSTACLE_2]\nRADIUS = 3\n", "[OBSTACLE_2]", "[OBSTACLE_2] needs TYPE = box or cylinder"),
        (sim + "[OBSTACLE_2]\nTYPE = cylinder\nRADIUS = 3\nZ_MIN = 0\n", "[OBSTACLE_2]",
         "[OBSTACLE_2] (a cylinder) needs CENTER, Z_MAX"),
        (sim + "[OBSTACLE_2]\nTYPE = box\nMAX = 1 2 3\n", "[OBSTACLE_2]", "[OBSTACLE_2] (a box) needs MIN"),
        (sim + "[OBSTACLE_2]\nTYPE = box\nMIN = 0 0 0\nMAX = 1 1 1\nCOLOUR = red\n", "COLOUR = red",
         "[OBSTACLE_2] unknown key 'COLOUR' (known: TYPE, MIN, MAX, CENTER, RADIUS, Z_MIN, Z_MAX)"),
        (sim.replace("MAX_VELOCITY = 250.0", "MAX_VELOCITY = 250.0\nMAX_VELOCITY = 50", 1),
         "MAX_VELOCITY = 50", "[JOINT_0]MAX_VELOCITY is given again (first at line {first}, which is "
                              "the one LinuxCNC reads): keep one"),
        (sim + "[KINS]\nLINK_RADIUS = 20\n", "[KINS]", "[KINS] is given again (first at line {kins}; "
                                                        "LinuxCNC reads only the first): merge the two"),
    ]
    for text, marker, tail in cases:
        lines = text.splitlines()
        line = next(n for n, t in enumerate(lines, 1) if t.strip() == marker.strip())
        if marker.strip() == "[KINS]":
            line = [n for n, t in enumerate(lines, 1) if t.strip() == "[KINS]"][1]
        first = next(n for n, t in enumerate(lines, 1) if t.strip() == "MAX_VELOCITY = 250.0")
        kins = next(n for n, t in enumerate(lines, 1) if t.strip() == "[KINS]")
        path = write(tmp_path, text)
        expected = tail.replace("{first}", str(first)).replace("{kins}", str(kins))
        assert str(refused(path)) == f"{path}:{line}: " + expected
    # HALFILE repeats: every one counts, in order
    text, _ = with_key(sim, "HAL", "HALFILE", "sim.hal\nHALFILE = extra.hal")
    assert Ini.read(write(tmp_path, text)).getall("HAL", "HALFILE") == ["sim.hal", "extra.hal"]


def test_the_schema_and_the_c_model_agree_on_every_chain_parameter():
    """Each [CHAIN_n] rule at its bounds against csrc/kins/dk_model.c (the model built without
    the schema): accepted just inside, refused just outside, by both."""
    nominal = dk.Delta()
    fields = dict(dk.CHAIN_KEYS)
    assert set(fields) == set(schema.CHAIN.keys)
    for key, spec in schema.CHAIN.keys.items():
        rule = spec.kind
        for bound, is_open, outward in ((rule.lo, rule.lo_open, -math.inf),
                                        (rule.hi, rule.hi_open, math.inf)):
            inside = math.nextafter(bound, -outward) if is_open else bound
            outside = bound if is_open else math.nextafter(bound, outward)
            for value, ok in ((inside, True), (outside, False)):
                chain = dataclasses.replace(nominal.chains[0], **{fields[key]: value})
                try:
                    dk.Delta(chains=[chain, *nominal.chains[1:]])
                    model_ok = True
                except ValueError:
                    model_ok = False
                try:
                    rule.parse(repr(value))
                    schema_ok = True
                except schema.Bad:
                    schema_ok = False
                assert (key, value, model_ok, schema_ok) == (key, value, ok, ok)


def test_the_schemas_bounds_are_the_c_headers():
    header = (ROOT / "csrc" / "kins" / "dk_chain.h").read_text()
    defined = dict(re.findall(r"#define (DK_MAX_\w+) ([0-9e.]+)", header))
    assert float(defined["DK_MAX_LENGTH"]) == schema.MAX_LENGTH
    assert float(defined["DK_MAX_ANGLE"]) == schema.MAX_ANGLE


def test_every_key_the_package_reads_is_in_the_table():
    """Every literal [SECTION]KEY a module reads (ini.number, get, getfloat, getall,
    line_of, find) or a shipped HAL file substitutes has a rule."""
    call = re.compile(r"\.(?:number|get|getfloat|getall|line_of|find)\(\s*f?\"([A-Z][A-Z0-9_]*(?:\{\w\})?)\","
                      r"\s*\"([A-Za-z][A-Za-z0-9_]*)\"")
    read = set()
    for source in (ROOT / "src" / "deltakins").rglob("*.py"):
        for section, key in call.findall(source.read_text()):
            read.add((re.sub(r"\{\w\}", "X" if section.startswith("AXIS_") else "0", section), key))
    for hal in (ROOT / "hal").glob("*.hal"):
        read |= set(re.findall(r"\[([A-Z][A-Z0-9_]*)\]([A-Za-z0-9_]+)", hal.read_text()))
    assert len(read) >= 30
    missing = {(s, k) for s, k in read if schema.section_of(s) is None or k not in schema.section_of(s).keys}
    assert missing == set()


# -- the shipped configs and LinuxCNC's ------------------------------------------------------

def test_the_shipped_configs_pass_and_read_as_before():
    for path in (SIM, PARPORT):
        ini = Ini.read(path)
        raw = Ini.read(path, validate=False)
        assert ini.sections == raw.sections and len(ini.sections["KINS"]) >= 10
        assert ini.number("EMCMOT", "SERVO_PERIOD") == 1_000_000


LINUXCNC_EXTRAS = """
[EMC]
DEBUG = 0x7FFFFFFF
[DISPLAY]
CYCLE_TIME = 0.100
POSITION_OFFSET = RELATIVE
PROGRAM_PREFIX = ../nc_files
INCREMENTS = 1 mm, .01 in, .1mm, 1 mil
[FILTER]
PROGRAM_EXTENSION = .png,.gif,.jpg Grayscale Depth Image
PROGRAM_EXTENSION = .py Python Script
py = python
[RS274NGC]
PARAMETER_FILE = sim.var
RS274NGC_STARTUP_CODE = G17 G21 G40 G49 G64 P0.001 G80 G90 G94 G97 G98
[EMCMOT]
COMM_TIMEOUT = 1.0
TRAJ_PERIOD = 100000
[TASK]
TASK = milltask
CYCLE_TIME = 0.001
[HAL]
POSTGUI_HALFILE = postgui.hal
HALUI = halui
TWOPASS = on
[HALUI]
MDI_COMMAND = G53 G0 X0 Y0 Z-900
MDI_COMMAND = G53 G0 Z-800
[APPLICATIONS]
APP = sim_pin \\
ini.0.max_acceleration \\
ini.1.max_acceleration
[TRAJ]
DEFAULT_LINEAR_VELOCITY = 100
POSITION_FILE = position.txt
ARC_BLEND_ENABLE = 1
HOME = 0 0 -900 0
[AXIS_X]
MIN_LIMIT = -500
MAX_LIMIT = 500
MAX_VELOCITY = 2000
[JOINT_0]
BACKLASH = 0.000
HOME_OFFSET = 0.0
HOME_SEARCH_VEL = 0.0
HOME_SEQUENCE = 0
STEPGEN_MAXVEL = 300
P = 1000
FF1 = 1
[EMCIO]
TOOL_TABLE = tool.tbl
TOOL_CHANGE_POSITION = 0 0 -900
[PROBE]
Z_FEEDRATE = 50
"""


def _merged(base_text, extras: Ini):
    """``base_text`` with the keys of ``extras`` put into the sections it has (after
    their headers) and its other sections appended, as one config."""
    lines = base_text.splitlines()
    appended = []
    for section, entries in extras.sections.items():
        body = [f"{k} = {v}" for k, v, _ in entries]
        _, header = _key_line(lines, section, "\0")
        if header is None:
            appended += ["", f"[{section}]"] + body
        else:
            lines[header:header] = body
    return "\n".join(lines + appended) + "\n"


def test_linuxcnc_keys_deltakins_does_not_read_are_accepted(tmp_path):
    extras = Ini.parse(LINUXCNC_EXTRAS)
    assert extras.get("APPLICATIONS", "APP") == "sim_pin ini.0.max_acceleration ini.1.max_acceleration"
    text = _merged(SIM.read_text(), extras)
    ini = Ini.read(write(tmp_path, text))
    sim = Ini.read(SIM)
    for section, entries in sim.sections.items():   # what deltakins reads is sim.ini's
        for key, value, _ in entries:
            assert ini.get(section, key) == value
    assert ini.getall("HALUI", "MDI_COMMAND") == ["G53 G0 X0 Y0 Z-900", "G53 G0 Z-800"]


@pytest.mark.linuxcnc("samples")
def test_every_linuxcnc_sample_configs_other_keys_are_accepted(tmp_path):
    """LinuxCNC's own sample configs (by the hundred): their sections and keys that
    deltakins does not read, put into sim.ini, change nothing and are accepted."""
    used = 0
    for sample in sorted(LINUXCNC_CONFIGS.rglob("*.ini")):
        try:
            extras = Ini.parse(sample.read_text(encoding="utf-8"), str(sample))
        except (ConfigError, UnicodeDecodeError):
            continue  # its own syntax errors (a key without '=', #INCLUDE...) are not the point
        for section in list(extras.sections):
            spec = schema.section_of(section)
            if spec is not None:
                extras.sections[section] = [] if spec.closed else \
                    [e for e in extras.sections[section] if e[0] not in spec.keys]
        Ini.read(write(tmp_path, _merged(SIM.read_text(), extras)))
        used += 1
    assert used >= 200


# -- LinuxCNC's INI syntax ---------------------------------------------------------------------

def test_continuation_lines_join_as_linuxcnc_joins_them(tmp_path):
    text = SIM.read_text().replace("MAX_LINEAR_VELOCITY = 2000.0", "MAX_LINEAR_VELOCITY = 20\\\n00.0")
    ini = Ini.read(write(tmp_path, text))
    lines = text.splitlines()
    first = next(n for n, t in enumerate(lines, 1) if t.startswith("MAX_LINEAR_VELOCITY"))
    assert ini.find("TRAJ", "MAX_LINEAR_VELOCITY") == ("2000.0", first)
    # the lines after a continuation keep their own numbers
    after = next(n for n, t in enumerate(lines, 1) if t.startswith("MAX_LINEAR_ACCELERATION"))
    assert ini.line_of("TRAJ", "MAX_LINEAR_ACCELERATION") == after
    # a broken value on a continued line is reported at the key's first line
    bad = text.replace("= 20\\\n00.0", "= -20\\\n00.0")
    assert str(refused(write(tmp_path, bad))).startswith(f"{tmp_path / 'm.ini'}:{first}: "
                                                         "[TRAJ]MAX_LINEAR_VELOCITY = -2000.0 must be")
    # at most 20 joined lines (LinuxCNC's MAX_EXTEND_LINES), and never into a header
    ok = "[EMC]\nNOTE = " + "a\\\n" * 20 + "end\n"
    assert Ini.parse(ok).get("EMC", "NOTE") == "a" * 20 + "end"
    e = refused(write(tmp_path, "[EMC]\nNOTE = " + "a\\\n" * 21 + "end\n"))
    assert str(e) == (f"{tmp_path / 'm.ini'}:2: more than 20 lines joined by trailing backslashes "
                      "(LinuxCNC's limit)")
    e = refused(write(tmp_path, "[EMC]\nNOTE = a\\\n[KINS]\nR = 1\n"))
    assert str(e) == (f"{tmp_path / 'm.ini'}:2: the trailing backslash joins the next line, a [SECTION] "
                      "header, to this one")


def test_what_linuxcnc_would_read_otherwise_is_refused(tmp_path):
    p = tmp_path / "m.ini"
    cases = [
        ("[EMC]\n#INCLUDE joints.inc\n", 2, "#INCLUDE is not supported (LinuxCNC's launcher expands it, "
                                           "deltakins does not): put the included lines here"),
        ("[EMC]\nMACHINE = a\x00b\n", 2, "control character '\\x00' in column 12: not a line of text"),
        ("[EMC]\n\nMACHINE = \x1b[31mred\n", 3, "control character '\\x1b' in column 11: not a line of text"),
        ("[EMC]\nMACHINE = a\rb\n", 2, "control character '\\r' in column 12: not a line of text"),
        ("[KINS] trailing words\n", 1, "bad section header '[KINS] trailing words'"),
        ("[]\n", 1, "bad section header '[]'"),
        ("[KINS]\nR 163.7\n", 2, "expected KEY = VALUE, got 'R 163.7'"),
    ]
    for text, line, message in cases:
        e = refused(write(tmp_path, text))
        assert str(e) == f"{p}:{line}: {message}"
        assert "\x1b" not in str(e) and "\x00" not in str(e)
    # a comment after a header, a byte-order mark and DOS line ends read as LinuxCNC reads them
    sim = SIM.read_text()
    dos = "\ufeff" + sim.replace("[KINS]\n", "[KINS]   # the robot\n").replace("\n", "\r\n")
    assert Ini.read(write(tmp_path, dos)).sections == Ini.read(SIM).sections
    bad = dos.replace("MAX_VELOCITY = 250.0", "MAX_VELOCITY = -250.0", 1)
    line = next(n for n, t in enumerate(sim.splitlines(), 1) if t.startswith("MAX_VELOCITY"))
    assert str(refused(write(tmp_path, bad))).startswith(f"{p}:{line}: [JOINT_0]MAX_VELOCITY = -250.0 ")


def test_numbers_are_cs(tmp_path):
    for value, problem in (("1_000", "is not a number as C reads one (digits, '.', an exponent)"),
                           ("0x10", "is not a number"), ("1e999", "is not finite"),
                           ("9" * 400, "is not finite"), ("-inf", "is not finite"), ("NaN", "is not finite"),
                           ("12 mm", "is not a number"), ("1,5", "is not a number")):
        text, line = with_key(SIM.read_text(), "KINS", "l2", value)
        path = write(tmp_path, text)
        shown = value if len(value) <= 60 else repr(value[:57]) + "..."
        assert str(refused(path)) == f"{path}:{line}: [KINS]l2 = {shown} {problem}"
    for value in ("1244", "+1244", "1244.", ".5e4", "1.244E3", "-0"):
        text, _ = with_key(SIM.read_text(), "KINS", "lE", value)
        assert Ini.read(write(tmp_path, text)).number("KINS", "lE") == float(value)


# -- files that are no config -------------------------------------------------------------------

def test_files_that_are_no_config_are_refused_at_once(tmp_path):
    big = tmp_path / "big.ini"
    with open(big, "wb") as fh:   # sparse: no disk, but its size is the size
        fh.truncate(limits.MAX_TEXT_FILE_BYTES + 1)
    binary = write(tmp_path, b"[KINS]\nR = \xff\xfe\n", "binary.ini")
    cases = [("/dev/zero", "/dev/zero: is not a regular file (a device, a FIFO or a socket)"),
             (tmp_path, f"{tmp_path}: is a folder, not a file"),
             (big, f"{big}: is {limits.MAX_TEXT_FILE_BYTES + 1} bytes, more than the "
                   f"{limits.MAX_TEXT_FILE_BYTES} that deltakins reads"),
             (binary, f"{binary}: is not a text file (utf-8: byte 11 cannot be decoded)"),
             (tmp_path / "missing.ini",
              f"{tmp_path / 'missing.ini'}: cannot read: No such file or directory")]
    for path, message in cases:
        t0 = time.monotonic()
        e = refused(path)
        assert (str(e), e.line) == (message, None)
        assert time.monotonic() - t0 < 1.0


def test_the_commands_refuse_a_fifo_or_dev_zero_as_config_at_once(tmp_path):
    fifo = tmp_path / "fifo.ini"
    os.mkfifo(fifo)   # nobody writes it: reading it would block for ever
    runs = [("ik", "0", "0", "-900", "--config", "/dev/zero"),
            ("check", "gcode/standard_cycle.ngc", "--config", fifo),
            ("hal", "hal/sim.hal", "--ini", "/dev/zero")]
    with ThreadPoolExecutor(len(runs)) as pool:
        results = list(pool.map(lambda a: deltakins(*a, timeout=60), runs))
    for args, p in zip(runs, results):
        path = args[-1]
        assert p.returncode == 2, p.stderr
        assert f"{path}: is not a regular file (a device, a FIFO or a socket)" in p.stderr
        assert p.elapsed < 30


def test_every_command_refuses_a_bad_config_with_its_line(tmp_path):
    """ik, fk, check, run, hal --ini, workspace, design, calibrate, simulate-measurements,
    latency-test: the same message, exit 2, before anything runs."""
    text, line = with_key(SIM.read_text(), "EMCMOT", "SERVO_PERIOD", "1000000.5")
    bad = write(tmp_path, text)
    message = f"{bad}:{line}: [EMCMOT]SERVO_PERIOD = 1000000.5 must be an integer number of ns"
    runs = [("ik", "0", "0", "-900", "--config", bad), ("fk", "10", "10", "10", "--config", bad),
            ("check", "gcode/standard_cycle.ngc", "--config", bad),
            ("run", "gcode/standard_cycle.ngc", "--config", bad, "--trace", tmp_path / "t.csv"),
            ("hal", "hal/sim.hal", "--ini", bad),
            ("workspace", "--config", bad, "--resolution", "50"),
            ("design", "--diameter", "500", "--height", "200", "--config", bad, "--samples", "8"),
            ("calibrate", "--plan", "10", "--config", bad, "-o", tmp_path / "plan.ngc"),
            ("simulate-measurements", "--config", bad, "-o", tmp_path / "m.csv"),
            ("latency-test", "--seconds", "5", "--config", bad)]
    before = bad.read_bytes()
    with ThreadPoolExecutor(len(runs)) as pool:
        results = list(pool.map(lambda a: deltakins(*a, timeout=90), runs))
    for args, p in zip(runs, results):
        assert (args[0], p.returncode) == (args[0], 2), p.stdout + p.stderr
        assert message in p.stderr, (args[0], p.stderr)
        assert p.elapsed < 30   # refused before the 5 s latency test, the scan, the search
    assert bad.read_bytes() == before
    assert not any((tmp_path / name).exists() for name in ("t.csv", "plan.ngc", "m.csv"))


def test_an_empty_halfile_is_refused_at_its_line_not_read_as_a_folder(tmp_path):
    text, line = with_key(SIM.read_text(), "HAL", "HALFILE", "")
    bad = write(tmp_path, text)
    p = deltakins("run", "gcode/standard_cycle.ngc", "--config", bad)
    assert p.returncode == 2
    assert f"{bad}:{line}: [HAL]HALFILE has no value (a halcmd file the machine is wired by (run in order))" \
        in p.stderr
    assert "Is a directory" not in p.stderr and ":0:" not in p.stderr


def test_a_chain_tilted_90_deg_is_reported_at_its_own_line(tmp_path):
    text = SIM.read_text() + "\n[CHAIN_0]\nAXIS_TILT = 90\n"
    bad = write(tmp_path, text)
    line = len(text.splitlines())
    p = deltakins("ik", "0", "0", "-900", "--config", bad)
    assert p.returncode == 2
    assert f"{bad}:{line}: [CHAIN_0]AXIS_TILT = 90 must be > -90 and < 90 deg" in p.stderr
    assert "bad geometry" not in p.stderr


# -- random mutations of the shipped configs -------------------------------------------------------

_HOSTILE = ["nan", "NaN", "inf", "-inf", "1e308", "-1e308", "1e999", "9" * 400, "-1", "0", "-0", "",
            "abc", "1e-320", "0x10", "1_000", "1,5", "2 3", "\t", "-", ".", "1e", "True", "1000000.5",
            "4.0", "-1e99", "box", "cylinder", "motmod", "sim.hal", ":", "a:b", "\x00", "\x1b[2J"]
VALUES = st.one_of(st.sampled_from(_HOSTILE),
                   st.floats(allow_nan=True, allow_infinity=True).map(repr),
                   st.integers(-2**70, 2**70).map(str),
                   st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\n"),
                           max_size=12))
MUTATIONS = st.lists(st.tuples(st.sampled_from(["value", "value", "value", "duplicate", "drop", "insert"]),
                               st.integers(0, 10**6), st.integers(0, 10**6), VALUES),
                     min_size=1, max_size=4)
_FOLDER = tempfile.mkdtemp(prefix="dk-hostile-config-")


def mutate(text: str, mutations) -> str:
    lines = text.splitlines()
    for op, i, j, value in mutations:
        keys = [n for n, t in enumerate(lines) if "=" in t and not t.lstrip().startswith(("#", ";", "["))]
        if op == "value" and keys:
            n = keys[i % len(keys)]
            lines[n] = lines[n].split("=", 1)[0] + "= " + value
        elif op == "duplicate" and lines:
            lines.insert(j % (len(lines) + 1), lines[i % len(lines)])
        elif op == "drop" and lines:
            del lines[i % len(lines)]
        elif op == "insert":
            lines.insert(i % (len(lines) + 1), value)
    return "\n".join(lines) + "\n"


def load(path):
    """The config as every reader takes it: the robot, the check's limits and obstacles,
    the planner's and the workspace's limits, the following errors, the drawing."""
    ini = Ini.read(path)
    robot = dk.Delta.from_ini(ini)
    check = CheckConfig.from_ini(ini)
    planner = limits_from_ini(ini)
    WorkspaceLimits.from_ini(ini)
    parallelogram_width(ini)
    obstacle_shapes(ini)
    numbers = [robot.R, robot.r, robot.l1, robot.l2, robot.lE, check.link_radius,
               *planner.joint_velocity, *planner.joint_acceleration]
    # a limit the config leaves out is no limit (+-inf), never NaN
    bounds = [check.swing_limit, check.elbow_min, check.elbow_max, *check.joint_min, *check.joint_max]
    return numbers, bounds


@settings(max_examples=250, deadline=5000, suppress_health_check=[HealthCheck.too_slow])
@given(base=st.sampled_from([SIM, PARPORT]), mutations=MUTATIONS)
def test_mutated_configs_load_or_are_refused_with_a_line(base, mutations):
    path = Path(_FOLDER) / "mutated.ini"
    path.write_text(mutate(base.read_text(), mutations), encoding="utf-8")
    t0 = time.monotonic()
    try:
        numbers, bounds = load(path)
    except ConfigError as exc:
        message = str(exc)
        assert message.startswith(f"{path}:")
        # a line, unless a whole section is missing; never the C model's own refusal,
        # which the schema reports at the key's line first
        assert exc.line is not None or "no [" in message, message
        assert exc.line is None or 1 <= exc.line <= len(path.read_text().split("\n"))
        assert "bad geometry" not in message and "\x1b" not in message and "\x00" not in message
    else:
        assert all(math.isfinite(v) for v in numbers)
        assert min(numbers[-8:]) > 0
        assert not np.isnan(bounds).any()
    assert time.monotonic() - t0 < 5.0
