"""Machine configs: LinuxCNC INI rules, Delta.from_ini, errors naming file and line."""
import math

import numpy as np
import pytest
from support import ROOT
from support.robots import random_chains

import deltakins as dk
from deltakins.config import ConfigError, Ini

SIM = ROOT / "configs" / "sim.ini"


def write(tmp_path, text, name="m.ini"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_sim_ini_is_the_default_geometry():
    robot = dk.Delta.from_ini(SIM)
    assert (robot.R, robot.r, robot.l1, robot.l2, robot.lE) == (163.7, 43.9, 524.0, 1244.0, 0.0)
    assert not robot.is_exact
    assert np.array_equal(robot.inverse([0, 0, -900]), dk.Delta().inverse([0, 0, -900]))


def test_sim_ini_joint_limits_cover_the_working_range():
    ini = Ini.read(SIM)
    robot = dk.Delta.from_ini(SIM)
    lo, hi = ini.getfloat("JOINT_0", "MIN_LIMIT"), ini.getfloat("JOINT_0", "MAX_LIMIT")
    theta = robot.inverse([[0, 0, -800.0], [0, 0, -1500.0], [300, 300, -1100]])
    assert ((theta >= lo) & (theta <= hi)).all()
    assert ini.getfloat("EMCMOT", "SERVO_PERIOD") == 1_000_000


def test_ini_rules_are_linuxcncs():
    ini = Ini.parse("# comment\n; other\n[HAL]\nHALFILE = a.hal\nHALFILE = b.hal\n"
                    "[KINS]\nR = 1\nr = 2\nNOTE = x = y # kept\n")
    assert ini.getall("HAL", "HALFILE") == ["a.hal", "b.hal"]
    assert ini.get("HAL", "HALFILE") == "a.hal"          # the first one counts
    assert ini.getfloat("KINS", "R") == 1.0 and ini.getfloat("KINS", "r") == 2.0
    assert ini.get("KINS", "NOTE") == "x = y # kept"
    assert ini.get("KINS", "MISSING", "d") == "d"


def test_exact_model_from_chain_sections(tmp_path, rng):
    nominal = dk.Delta()
    chains = random_chains(nominal, rng, 0.5)
    lines = ["[KINS]", "R = 163.7", "r = 43.9", "l1 = 524", "l2 = 1244", "lE = 12.5"]
    for i, c in enumerate(chains):
        lines.append(f"[CHAIN_{i}]")
        for key, attr in dk.CHAIN_KEYS.items():
            lines.append(f"{key} = {getattr(c, attr)!r}")
    robot = dk.Delta.from_ini(write(tmp_path, "\n".join(lines)))
    assert robot.is_exact and robot.lE == 12.5 and robot.chains == tuple(chains)
    expect = nominal.with_chains(chains)
    p = [[10.0, -20.0, -1000.0]]
    assert np.abs(robot.inverse(p) - dk.Delta(lE=12.5, chains=chains).inverse(p)).max() == 0
    assert np.abs(robot.inverse(p) - expect.inverse(p)).max() > 1e-3  # lE matters


def test_partial_chain_section_defaults_to_nominal(tmp_path):
    robot = dk.Delta.from_ini(write(tmp_path, "[KINS]\nR=163.7\nr=43.9\nl1=524\nl2=1244\n"
                                    "[CHAIN_1]\nTHETA_OFFSET = 0.25\n"))
    assert robot.is_exact
    assert robot.chains[1].theta_offset == 0.25 and robot.chains[1].base_angle == 120.0
    assert robot.chains[0] == dk.Chain.nominal(0, 163.7, 43.9, 524, 1244)
    t = robot.inverse([0, 0, -900])
    t0 = dk.Delta().inverse([0, 0, -900])
    assert t[1] == pytest.approx(t0[1] - 0.25, abs=1e-12) and t[0] == t0[0]


@pytest.mark.parametrize("text,line,words", [
    ("[KINS]\nR = 163.7\nr = 43.9\nl1 = abc\nl2 = 1244\n", 4, "not a number"),
    ("[KINS]\nR = 163.7\nr = 43.9\nl1 = 524\n", 1, "has no l2"),
    ("[EMC]\nX = 1\n", None, "no [KINS] section"),
    ("[KINS]\nR = 163.7\nr = 43.9\nl1 = 524\nl2 = inf\n", 5, "not finite"),
    ("[KINS]\nR = 1\nr = 1\nl1 = 1\nl2 = 2\n[CHAIN_0]\nBASE_RADIUS = 1\nSIZE = 3\n", 8, "unknown key 'SIZE'"),
    ("[KINS\nR = 1\n", 1, "bad section header"),
    ("[KINS]\nR 163.7\n", 2, "expected KEY = VALUE"),
    ("R = 1\n", 1, "outside any [SECTION]"),
    ("[KINS]\nKINEMATICS = trivkins\nR=1\nr=1\nl1=1\nl2=2\n", 2,
     "[KINS]KINEMATICS = trivkins must be 'rotarydeltakins' or 'deltakins'"),
    # the geometry is checked at its own line (config_schema), before the C model sees it
    ("[KINS]\nR = 163.7\nr = 43.9\nl1 = -524\nl2 = 1244\n", 4, "[KINS]l1 = -524 must be > 0 and <= 1e+09 mm"),
])
def test_config_errors_name_file_and_line(tmp_path, text, line, words):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        dk.Delta.from_ini(path)
    msg = str(info.value)
    assert msg.startswith(f"{path}:{line}: " if line else f"{path}: ")
    assert words in msg


def test_unreadable_config(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        dk.Delta.from_ini(tmp_path / "missing.ini")
    binary = tmp_path / "b.ini"
    binary.write_bytes(b"\xff\xfe\x00\x81")
    with pytest.raises(ConfigError, match="not a text file"):
        dk.Delta.from_ini(binary)
    assert math.isfinite(dk.Delta.from_ini(SIM).R)
