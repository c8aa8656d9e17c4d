"""The kinematics modules as HAL components (deltakins.hal.kins): their pins as
LinuxCNC's, where they start, and the machine's geometry read from them; hostile
lines and values refused with the HAL file's line or the INI's."""
from __future__ import annotations

import pytest

import deltakins as dk
from deltakins.hal import Hal, Halcmd, HalFileError
from deltakins.hal.kins import robot_from_hal
from support.hostile import SIM, config, deltakins, expect, program


def hal_of(text: str, ini=None) -> Hal:
    from deltakins.config import Ini

    hal = Hal()
    Halcmd(hal, ini=Ini.read(ini) if ini else None, out=lambda s: None).run_text(text)
    return hal


def test_rotarydeltakins_pins_and_defaults_are_linuxcncs():
    hal = hal_of("loadrt rotarydeltakins\n")
    assert {n: (p.type, p.dir, p.value) for n, p in hal.pins.items()} == {
        "rotarydeltakins.platformradius": ("float", "in", 10.0),
        "rotarydeltakins.thighlength": ("float", "in", 10.0),
        "rotarydeltakins.shinlength": ("float", "in", 14.0),
        "rotarydeltakins.footradius": ("float", "in", 6.0)}
    robot = robot_from_hal(hal)
    assert robot.frame == "rotarydelta" and (robot.R, robot.l1, robot.l2, robot.r) == (10, 10, 14, 6)


def test_the_pins_start_at_kins_and_a_setp_wins():
    """[KINS]'s geometry where the INI has it; then the HAL's setp/sets."""
    hal = hal_of("loadrt deltakins conventions=seed\nsetp deltakins.shinlength 1250\n", SIM)
    robot = robot_from_hal(hal)
    assert robot.frame == "seed"
    assert (robot.R, robot.r, robot.l1, robot.l2) == (163.7, 43.9, 524.0, 1250.0)


def test_a_calibrated_ini_starts_the_chain_pins_and_exact(tmp_path):
    ini = config(tmp_path, extra="\n[CHAIN_1]\nL1 = 525.5\nAXIS_TILT = 0.3\n")
    hal = hal_of("loadrt deltakins\n", ini)
    assert hal.pins["deltakins.exact"].value is True
    assert hal.pins["deltakins.chain.1.l1"].value == 525.5
    robot = robot_from_hal(hal)
    assert robot.is_exact and robot.chains == dk.Delta.from_ini(ini).chains
    assert robot.frame == "rotarydelta"  # plain deltakins: LinuxCNC's frame, as its module


@pytest.mark.parametrize("text, words", [
    ("loadrt rotarydeltakins extra=1\n", "rotarydeltakins: Unknown parameter `extra=1'"),
    ("loadrt deltakins conventions=lcnc\n", "conventions=lcnc: it is rotarydelta"),
    ("loadrt deltakins colour=red\n", "deltakins: Unknown parameter `colour=red'"),
    ("loadrt rotarydeltakins\nloadrt deltakins\n", "a kinematics module is loaded already"),
    ("loadrt rotarydeltakins\nloadrt rotarydeltakins\n", "a kinematics module is loaded already"),
    ("loadrt rotarydeltakins\nsetp rotarydeltakins.shinlength nan\n", "nan"),
    ("loadrt rotarydeltakins\nsetp rotarydeltakins.shinlength 1e999\n", "inf"),
])
def test_bad_kinematics_lines_are_refused_at_their_line(text, words):
    with pytest.raises(HalFileError, match=words.replace("(", r"\(").replace("`", ".")):
        hal_of(text)


@pytest.mark.parametrize("value", ["-18", "0", "1e300"])
def test_pins_that_make_no_robot_are_refused_before_a_run(tmp_path, value):
    """A HAL file setting the shin length to a length that makes no robot: check and run
    refuse the machine (exit 2, the INI named), nothing runs."""
    hal = tmp_path / "sim.hal"
    ini = config(tmp_path)
    hal.write_text(hal.read_text().replace(
        "setp deltakins.shinlength [KINS]l2", f"setp deltakins.shinlength {value}"))
    p = program(tmp_path, "G21 G90\nG0 X0 Y0 Z-900\nM2\n")
    for command in ("check", "run"):
        expect(deltakins(command, p, "--config", ini, timeout=60), 2,
               "the kinematics module's pins make no robot")
