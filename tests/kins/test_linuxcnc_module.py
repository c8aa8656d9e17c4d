"""deltakins' kinematics as LinuxCNC 2.9's kinematics module (deltakins.so, built by
``deltakins linuxcnc install`` from the package's own kinematics sources): loaded by
LinuxCNC's halrun with its pins, and inside LinuxCNC's whole stack (task, motion,
headless) in place of rotarydeltakins: the same joints for the same program, and the
exact model's joints those of deltakins' own Delta.inverse.  The modules are laid over
LinuxCNC's module folder in private namespaces (tests/support/halrun.py, lcnc_session.py)."""
from __future__ import annotations

import re

import numpy as np
import pytest

from support import lcnc_session
from support.halrun import halrun, table
from support.hostile import deltakins, expect
import deltakins as dk


KEYS = ("base-radius", "base-angle", "base-height", "axis-yaw", "axis-tilt", "theta-offset",
        "l1", "l2", "platform-radius", "platform-angle", "platform-height")
GEOMETRY = {"platformradius": 163.7, "thighlength": 524.0, "shinlength": 1244.0,
            "footradius": 43.9}  # configs/sim.ini's R, l1, l2, r
BIG = 2.0 ** 40  # halsampler prints %f: values are sampled times 2^40, divided back


@pytest.mark.linuxcnc("module")
def test_the_module_loads_with_its_pins(modules, tmp_path):
    """loadrt deltakins: rotarydeltakins' four lengths (its defaults), toollength, exact,
    the chains' keys (the nominal chains of the default lengths), status, fail-count,
    with their types and directions."""
    hal = tmp_path / "k.hal"
    hal.write_text("loadrt deltakins\nshow pin\n")
    pins = table(halrun(hal, modules=modules).stdout)
    expected = {f"deltakins.{n}": ("float", "IN") for n in (*GEOMETRY, "toollength")}
    expected.update({f"deltakins.chain.{i}.{k}": ("float", "IN") for i in range(3) for k in KEYS})
    expected.update({"deltakins.exact": ("bit", "IN"), "deltakins.status": ("s32", "OUT"),
                     "deltakins.fail-count": ("u32", "OUT")})
    assert {n: v[:2] for n, v in pins.items()} == expected
    values = {n: v[2] for n, v in pins.items()}
    assert [values[f"deltakins.{n}"] for n in (*GEOMETRY, "toollength")] == ["10", "10", "14", "6", "0"]
    for i in range(3):
        chain = dk.Chain.nominal(i, R=10.0, r=6.0, l1=10.0, l2=14.0)
        got = [float(values[f"deltakins.chain.{i}.{k}"]) for k in KEYS]
        want = [getattr(chain, k.replace("-", "_")) for k in KEYS]
        np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.linuxcnc("module")
@pytest.mark.parametrize("value", ["bogus", "", "SEED", "seed2"])
def test_an_unknown_convention_is_refused_by_name(modules, tmp_path, value):
    """conventions= is rotarydelta or seed; anything else: loadrt fails, saying so."""
    hal = tmp_path / "k.hal"
    hal.write_text(f"loadrt deltakins conventions={value}\nshow pin\n")
    p = halrun(hal, modules=modules)
    assert p.returncode != 0
    assert "rotarydelta" in p.stdout + p.stderr and "deltakins.status" not in p.stdout


@pytest.mark.linuxcnc("module")
@pytest.mark.parametrize("value", ["rotarydelta", "seed"])
def test_both_conventions_load(modules, tmp_path, value):
    hal = tmp_path / "k.hal"
    hal.write_text(f"loadrt deltakins conventions={value}\nshow pin deltakins.status\n")
    p = halrun(hal, modules=modules)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "deltakins.status" in table(p.stdout)


def test_a_dest_that_is_a_file_is_refused(tmp_path):
    f = tmp_path / "file"
    f.write_text("x")
    expect(deltakins("linuxcnc", "install", "--dest", f, timeout=60), 2)


# -- inside LinuxCNC's whole stack --------------------------------------------------------

INI = lcnc_session.INI.split("[TRAJ]")[0] + """[TRAJ]
COORDINATES = X Y Z A
LINEAR_UNITS = mm
ANGULAR_UNITS = degree
DEFAULT_LINEAR_VELOCITY = 200
MAX_LINEAR_VELOCITY = 200
DEFAULT_LINEAR_ACCELERATION = 2000
MAX_LINEAR_ACCELERATION = 2000
NO_FORCE_HOMING = 1
[KINS]
KINEMATICS = {kins}
JOINTS = 4
""" + "".join(f"""[AXIS_{a}]
MAX_VELOCITY = 200
MAX_ACCELERATION = 2000
MIN_LIMIT = {lo}
MAX_LIMIT = {hi}
""" for a, lo, hi in (("X", -1500, 1500), ("Y", -1500, 1500), ("Z", -1500, 0),
                       ("A", -720, 720))) + "".join(f"""[JOINT_{j}]
TYPE = ANGULAR
MAX_VELOCITY = 2000
MAX_ACCELERATION = 20000
MIN_LIMIT = -720
MAX_LIMIT = 720
FERROR = 100
MIN_FERROR = 100
HOME_SEQUENCE = 0
""" for j in range(4))

PROGRAM = """G21 G90 G64 P0.5
G0 X0 Y0 Z-900
G1 X100 Y50 Z-950 A30 F6000
G2 X150 Y0 I0 J-50
G1 X-100 Y-80 Z-1000 A-45
G3 X-100 Y80 I0 J80 Z-980
G4 P0.2
M2
"""


def _machine_hal(kins: str, exact=None, geometry=None) -> str:
    """The session's extra HAL: joint 3's loopback, the geometry on the module's pins,
    and the joints through scale (x 2^40) to the sampler."""
    lines = ["net j3 joint.3.motor-pos-cmd => joint.3.motor-pos-fb", "loadrt scale count=7"]
    lines += [f"setp {kins}.{name} {value}" for name, value in {**GEOMETRY, **(geometry or {})}.items()]
    if exact is not None:
        lines.append("setp deltakins.exact 1")
        for i, chain in enumerate(exact.chains):
            lines += [f"setp deltakins.chain.{i}.{k} {getattr(chain, k.replace('-', '_'))!r}"
                      for k in KEYS]
    for j in range(4):
        lines += [f"addf scale.{j} servo-thread", f"setp scale.{j}.gain {BIG!r}",
                  f"net jcmd{j} joint.{j}.pos-cmd => scale.{j}.in", f"net big{j} scale.{j}.out"]
    for k, a in enumerate("xyz"):  # the commanded world point, likewise
        lines += [f"addf scale.{4 + k} servo-thread", f"setp scale.{4 + k}.gain {BIG!r}",
                  f"net wcmd{a} axis.{a}.pos-cmd => scale.{4 + k}.in",
                  f"net big{a} scale.{4 + k}.out"]
    return "\n".join(lines) + "\n"


def _session(kins: str, modules, program=PROGRAM, exact=None, more_pins=None, done=True,
             geometry=None):
    pins = {f"=>big{j}": "f" for j in range(4)}
    pins.update({f"=>big{a}": "f" for a in "xyz"})
    pins.update(more_pins or {})
    s = lcnc_session.run(program, pins, extra_hal=_machine_hal(kins, exact, geometry),
                         ini=INI.replace("{kins}", kins), modules=str(modules), timeout=120,
                         home=True)
    assert ("done" in s.display) == done, s.output[-3000:] + "\n".join(s.display)
    joints = np.column_stack([s.rows[f"big{j}"] / BIG for j in range(4)])
    s.world = np.column_stack([s.rows[f"big{a}"] / BIG for a in "xyz"])
    return s, joints


def _moving(joints):
    """The samples from the first that moves on (homing leaves rounding noise of 1e-14
    deg: not a move), to the program's end (it holds its last point after it)."""
    first = int(np.argmax(np.any(np.abs(joints - joints[0]) > 1e-9, axis=1)))
    moved = np.flatnonzero(np.any(joints[1:] != joints[:-1], axis=1))
    return joints[first:moved[-1] + 2]


@pytest.mark.linuxcnc("session", "module")
def test_linuxcnc_runs_the_same_joints_with_deltakins_as_with_rotarydeltakins(modules):
    """The same program (lines, arcs, blends, the A axis) in LinuxCNC with either
    kinematics module: the joint commands agree sample for sample, to 1e-12 deg."""
    for _ in range(3):  # run again where a late uspace tick shifted one session by a sample
        _, theirs = _session("rotarydeltakins", modules)
        _, ours = _session("deltakins", modules)
        theirs, ours = _moving(theirs), _moving(ours)
        if len(theirs) == len(ours):
            break
    assert len(theirs) == len(ours) and len(ours) > 2000  # the same trajectory, in time
    assert np.abs(theirs - ours).max() <= 1e-12  # (5e-14 deg measured)
    assert np.ptp(ours[:, :3], axis=0).min() > 5.0 and np.ptp(ours[:, 3]) > 50.0  # it moved


@pytest.mark.linuxcnc("session", "module")
def test_the_exact_model_in_linuxcnc_is_deltakins_own(modules):
    """A calibrated robot (chains with errors) on the module's pins, deltakins.exact
    TRUE: at each point the program holds (a dwell), LinuxCNC's joint commands are
    deltakins' own Delta.inverse of it (in LinuxCNC's frame, the module's default), to
    the bit."""
    import dataclasses

    rng = np.random.default_rng(15)
    chains = [dataclasses.replace(c, base_radius=c.base_radius + rng.normal(0, 1),
                                  base_height=rng.normal(0, 1), axis_yaw=rng.normal(0, 0.5),
                                  axis_tilt=rng.normal(0, 0.5), theta_offset=rng.normal(0, 0.5),
                                  l1=c.l1 + rng.normal(0, 1), l2=c.l2 + rng.normal(0, 1))
              for c in (dk.Chain.nominal(i, 163.7, 43.9, 524.0, 1244.0) for i in range(3))]
    exact = dk.Delta.exact(chains)
    theirs = exact.with_frame("rotarydelta")
    points = [(0.0, 0.0, -900.0), (120.0, -40.0, -1000.0), (-80.0, 150.0, -950.0)]
    program = "G21 G90\n" + "".join(f"G0 X{x} Y{y} Z{z}\nG4 P0.3\n" for x, y, z in points) + "M2\n"
    s, joints = _session("deltakins", modules, program, exact,
                         {"deltakins.fail-count": "u"})
    assert (s.rows["deltakins.fail-count"] == 0).all()
    exact_hits = 0
    still = np.flatnonzero(np.all(joints[1:] == joints[:-1], axis=1)
                           & np.all(s.world[1:] == s.world[:-1], axis=1))
    for x, y, z in points:
        at = still[np.abs(s.world[still] - [x, y, z]).max(axis=1) < 1e-9]
        assert len(at) > 100, (x, y, z)  # it held there for the dwell
        k = at[-1]
        wx, wy, wz = s.world[k]
        want = theirs.inverse([wx, wy, wz])
        # (the seed's frame through the mapping: the same to rounding)
        assert np.abs(want + exact.inverse([-wy, wx, wz])).max() <= 1e-12
        assert np.abs(joints[k, :3] - want).max() <= 1e-12
        if (s.world[k] == [x, y, z]).all():  # the planner put it exactly there: then
            # LinuxCNC's command is its cubic filter's (p + 4 p + p) / 6 of deltakins'
            # inverse, to the bit (the filter's sum rounds: not always p itself)
            exact_hits += 1
            np.testing.assert_array_equal(joints[k, :3], (want + 4 * want + want) / 6)
    assert exact_hits >= 2


@pytest.mark.linuxcnc("session", "module")
def test_an_unreachable_point_is_refused_in_linuxcnc_with_the_chains_named(modules):
    """A move out of the workspace: LinuxCNC stops the program; deltakins.status is the
    C status of the failed inverse, DK_UNREACHABLE with the chains that cannot reach in
    its bits 8-10, and deltakins.fail-count counts the failed calls."""
    program = "G21 G90\nG0 X0 Y0 Z-900\nG1 Z-1900 F3000\nM2\n"
    s, joints = _session("deltakins", modules, program,
                         more_pins={"deltakins.status": "s", "deltakins.fail-count": "u"},
                         done=False)
    assert any("error" in line for line in s.display)
    status = s.rows["deltakins.status"].astype(int)
    assert status[0] == 0 and status[-1] != 0
    code, chains = status[-1] & 0xFF, status[-1] >> 8
    assert code == dk._kins.lib.DK_UNREACHABLE and chains == 0b111  # straight down: all three
    assert s.rows["deltakins.fail-count"][-1] >= 1
    assert np.abs(joints).max() < 90  # the joints never went where no pose is


@pytest.mark.linuxcnc("session", "module")
@pytest.mark.parametrize("geometry", [{"shinlength": -1244.0}, {"thighlength": 0.0}])
def test_a_bad_geometry_on_the_pins_is_refused_not_computed(modules, geometry):
    """A length that makes no robot: every kinematics call fails with DK_BAD_GEOMETRY
    (deltakins.status), nothing reaches a joint, the program does not run."""
    program = "G21 G90\nG0 X0 Y0 Z-900\nM2\n"
    s, joints = _session("deltakins", modules, program, geometry=geometry,
                         more_pins={"deltakins.status": "s", "deltakins.fail-count": "u"},
                         done=False)
    assert (s.rows["deltakins.status"][-1:] == dk._kins.lib.DK_BAD_GEOMETRY).all()
    assert s.rows["deltakins.fail-count"][-1] >= 1
    assert np.isfinite(joints).all() and np.abs(joints).max() < 1e-9


# -- deltakins linuxcnc config: the robot's own LinuxCNC configuration ----------------------

CALIBRATED = """
[CHAIN_0]
BASE_RADIUS = 164.5
BASE_HEIGHT = 0.8
AXIS_YAW = 0.3
THETA_OFFSET = -0.4
L1 = 524.9
[CHAIN_1]
BASE_ANGLE = 120.6
AXIS_TILT = -0.5
L2 = 1243.2
[CHAIN_2]
PLATFORM_RADIUS = 44.6
THETA_OFFSET = 0.7
"""


def _written_session(tmp_path, modules, config, program, more_pins=None, base_period=None,
                     without_port=False):
    """The configuration ``deltakins linuxcnc config`` writes, run by LinuxCNC headless:
    its INI and HAL as written, but the display (a script here) and the sampler."""
    folder = tmp_path / "lcnc"
    expect(deltakins("linuxcnc", "config", "--config", config, "-o", folder, "--name", "robot"),
           0, "robot.ini")
    ini = (folder / "robot.ini").read_text()
    assert "KINEMATICS = deltakins conventions=seed" in ini
    ini = (ini.replace("DISPLAY = axis", "DISPLAY = {dir}/display.py")
           .replace("robot.var", "session.var").replace("robot.tbl", "session.tbl")
           .replace("robot.hal", "session.hal"))
    if base_period is not None:  # (LinuxCNC's non-realtime threads: a base thread of
        # 20 us busies the machine so that the session crawls)
        ini = ini.replace("BASE_PERIOD = 20000", f"BASE_PERIOD = {base_period}")
        # (and its threads run late: the open-loop stepgens lag by more than FERROR)
        ini = re.sub(r"^(MIN_)?FERROR = .*$", lambda m: f"{m.group(1) or ''}FERROR = 100",
                     ini, flags=re.M)
    hal = (folder / "robot.hal").read_text()
    if without_port:  # this machine has no parallel port for hal_parport to drive
        hal = "".join(re.sub(r" parport\.0\.pin-01-out", "", line)  # (the drives' enable)
                      for line in hal.splitlines(keepends=True)
                      if "parport" not in line or "amp-enable-out" in line)
    hal += "{extra}" + lcnc_session.HAL.split("{extra}")[1]
    extra = "loadrt scale count=7\n" + "".join(
        f"addf scale.{k} servo-thread\nsetp scale.{k}.gain {BIG!r}\n"
        f"net c{k} {pin} => scale.{k}.in\nnet big{k} scale.{k}.out\n"
        for k, pin in enumerate([f"joint.{j}.pos-cmd" for j in range(4)]
                                + [f"axis.{a}.pos-cmd" for a in "xyz"]))
    pins = {f"=>big{k}": "f" for k in range(7)}
    pins.update(more_pins or {})
    s = lcnc_session.run(program, pins, extra_hal=extra,
                         ini=ini, hal=hal, modules=str(modules), home=True,
                         timeout=120)
    assert "done" in s.display, s.output[-3000:] + "\n".join(s.display)
    rows = np.column_stack([s.rows[f"big{k}"] / BIG for k in range(7)])
    if more_pins:
        return folder, rows[:, :4], rows[:, 4:], s
    return folder, rows[:, :4], rows[:, 4:]


@pytest.mark.linuxcnc("session", "module")
@pytest.mark.parametrize("calibrated", [False, True])
def test_the_written_configuration_runs_the_robot_in_linuxcnc(tmp_path, modules, calibrated):
    """deltakins linuxcnc config of sim.ini (and of a calibrated copy: its [CHAIN_n]
    become setp lines of the chain pins): LinuxCNC runs a program on it, and where it
    holds a point its joints are deltakins' own inverse of it to 1e-12 (conventions=seed:
    the program's coordinates and the joint angles are deltakins')."""
    from support.hostile import SIM, config

    ini = config(tmp_path, extra=CALIBRATED) if calibrated else SIM
    robot = dk.Delta.from_ini(ini)
    assert robot.is_exact == calibrated
    points = [(0.0, 0.0, -900.0), (150.0, -60.0, -1050.0), (-90.0, 200.0, -980.0)]
    program = "G21 G90\n" + "".join(f"G1 X{x} Y{y} Z{z} F6000\nG4 P0.3\n" for x, y, z in points) + "M2\n"
    folder, joints, world = _written_session(tmp_path, modules, ini, program)
    assert ("setp deltakins.exact 1" in (folder / "robot.hal").read_text()) == calibrated
    for x, y, z in points:
        at = np.flatnonzero(np.abs(world - [x, y, z]).max(axis=1) < 1e-9)
        assert len(at) > 100, (x, y, z)
        k = at[-1]
        want = robot.inverse(world[k])
        assert np.abs(joints[k, :3] - want).max() <= 1e-12
        assert np.abs(want).max() > 5.0 or (x, y) == (0.0, 0.0)


@pytest.mark.parametrize("name", ["../x", ".hidden", "a/b"])
def test_a_config_name_with_a_folder_is_refused(tmp_path, name):
    p = deltakins("linuxcnc", "config", "-o", tmp_path / "out", "--name", name, timeout=60)
    expect(p, 2, "a file name, without a folder")
    assert not (tmp_path / "out").exists()


def test_the_written_configuration_keeps_deltakins_frame_and_sign(tmp_path):
    """conventions=seed: the joints' limits and HOME those of the deltakins INI."""
    from deltakins.config import Ini
    from support.hostile import SIM

    expect(deltakins("linuxcnc", "config", "--config", SIM, "-o", tmp_path, timeout=60), 0)
    ours = Ini.read(SIM)
    text = (tmp_path / "sim.ini").read_text()
    sections = {}
    current = None
    for line in text.splitlines():
        if line.startswith("["):
            current = sections.setdefault(line.strip("[]"), {})
        elif "=" in line and current is not None:
            key, value = (s.strip() for s in line.split("=", 1))
            current[key] = value
    for j in range(4):
        for key in ("MIN_LIMIT", "MAX_LIMIT", "HOME", "MAX_VELOCITY", "MAX_ACCELERATION"):
            assert float(sections[f"JOINT_{j}"][key]) == ours.number(f"JOINT_{j}", key), (j, key)
    assert sections["KINS"] == {"KINEMATICS": "deltakins conventions=seed", "JOINTS": "4"}
    assert sections["TRAJ"]["COORDINATES"] == "X Y Z A"


def test_the_configuration_never_writes_over_its_machine(tmp_path):
    """-o the machine's own folder with its own name: its INI (and HAL file) are the
    command's inputs, refused (exit 2), left as they were, no partial file beside."""
    import shutil
    from support.hostile import ROOT, SIM

    shutil.copy(SIM, tmp_path / "sim.ini")
    shutil.copy(ROOT / "hal" / "sim.hal", tmp_path / "sim.hal")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    p = deltakins("linuxcnc", "config", "--config", tmp_path / "sim.ini", "-o", tmp_path, timeout=60)
    expect(p, 2, "is an input of this run")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before


@pytest.mark.linuxcnc("session", "module")
def test_the_written_stepper_configuration_steps_the_motors_as_deltakins(tmp_path, modules):
    """From parport.ini: stepgen and hal_parport on the standard pinout, open loop.
    Where LinuxCNC holds a point, each arm's stepgen count is SCALE times deltakins'
    own joint angle there (the motors turn as deltakins drives them), to a step."""
    from deltakins.config import Ini
    from support.hostile import PARPORT

    ini = Ini.read(PARPORT)
    robot = dk.Delta.from_ini(ini)
    points = [(0.0, 0.0, -900.0), (150.0, -60.0, -1050.0)]
    program = "G21 G90\n" + "".join(f"G1 X{x} Y{y} Z{z} F1200\nG4 P0.5\n" for x, y, z in points) + "M2\n"
    counts = {f"stepgen.{j}.counts": "s" for j in range(3)}
    folder, joints, world, s = _written_session(tmp_path, modules, PARPORT, program, counts,
                                                base_period=100000, without_port=True)
    hal = (folder / "robot.hal").read_text()
    assert "loadrt stepgen" in hal and "parport.0.pin-03-out" in hal
    # the whole file, the port's lines too, is one LinuxCNC's halcmd takes (its
    # threads not started: there is no port here to write to; io's pins, which need
    # LinuxCNC's task, were in the session above)
    check = tmp_path / "check.hal"
    body = "".join(line for line in hal.splitlines(keepends=True) if "iocontrol" not in line)
    check.write_text("loadrt tpmod\nloadrt homemod\n" + body + "show pin\n")
    p = halrun(check, modules=modules, ini=folder / "robot.ini")
    assert p.returncode == 0, p.stdout + p.stderr
    shown = table(p.stdout)
    assert shown["parport.0.pin-03-out"][:2] == ("bit", "IN")
    assert shown["parport.0.pin-14-out"][:2] == ("bit", "IN")  # the vacuum's
    steps = np.column_stack([s.rows[f"stepgen.{j}.counts"] for j in range(3)])
    for x, y, z in points:
        at = np.flatnonzero(np.abs(world - [x, y, z]).max(axis=1) < 1e-9)
        assert len(at) > 100, (x, y, z)
        theta = robot.inverse([x, y, z])
        scale = np.array([ini.number(f"JOINT_{j}", "SCALE") for j in range(3)])
        assert np.abs(steps[at[-1]] - scale * theta).max() <= 1.0, (steps[at[-1]], scale * theta)
        assert np.abs(theta).max() > 5.0 or (x, y) == (0.0, 0.0)


def test_a_stepper_machine_beyond_the_ports_pins_is_refused(tmp_path):
    """Five stepper joints: the parallel port's standard pinout has four."""
    from support.hostile import PARPORT, config

    joint4 = ("\n[JOINT_4]\nTYPE = ANGULAR\nHOME = 0\nMIN_LIMIT = -90\nMAX_LIMIT = 90\n"
              "MAX_VELOCITY = 90\nMAX_ACCELERATION = 900\nSCALE = 10\nSTEPGEN_MAXACCEL = 1000\n"
              "STEPLEN = 2000\nSTEPSPACE = 2000\nDIRSETUP = 1000\nDIRHOLD = 1000\nFERROR = 1\n"
              "MIN_FERROR = 0.1\n")
    ini = config(tmp_path, {"KINS": {"JOINTS": "5"}}, base=PARPORT, extra=joint4)
    p = deltakins("linuxcnc", "config", "--config", ini, "-o", tmp_path / "out", timeout=60)
    expect(p, 2, "step/dir pins for 4 joints")
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
