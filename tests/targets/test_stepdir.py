"""G-code to motor steps and back: the waveform on the parallel port, decoded from the VCD
file alone, moves the joints to the program, tracks it, and keeps every pulse's timing;
the stepper drivers behind the port count and check the same edges."""
import math
import re
from pathlib import Path

import numpy as np
import pytest
from support.halrun import halrun, table

import deltakins as dk
from deltakins.cli import main
from deltakins.config import Ini
from deltakins.hal import Halcmd
from deltakins.run import run_program

ROOT = Path(__file__).resolve().parents[2]
PARPORT = ROOT / "configs" / "parport.ini"
PINOUT = {0: (3, 2), 1: (5, 4), 2: (7, 6), 3: (9, 8)}  # joint: (step pin, dir pin)


def read_vcd(path):
    """{wire name: (times ns, levels)} from a VCD file: a small reader of its own, so
    that the checks do not go through the code that wrote it."""
    text = Path(path).read_text()
    assert re.search(r"\$timescale\s+1 ns\s+\$end", text)
    scopes, names = [], {}
    header, _, body = text.partition("$enddefinitions")
    for word in re.finditer(r"\$scope\s+\w+\s+(\S+)\s+\$end|\$upscope|\$var\s+wire\s+1\s+(\S+)\s+(\S+)",
                            header):
        if word.group(1):
            scopes.append(word.group(1))
        elif word.group(0) == "$upscope":
            scopes.pop()
        else:
            names[word.group(2)] = ".".join(scopes + [word.group(3)])
    changes = {name: ([], []) for name in names.values()}
    now = 0
    for token in body.split():
        if token.startswith("#"):
            now = int(token[1:])
        elif token[0] in "01" and token[1:] in names:
            times, levels = changes[names[token[1:]]]
            times.append(now)
            levels.append(token[0] == "1")
    return {name: (np.array(t, dtype=np.int64), np.array(v, dtype=bool)) for name, (t, v) in changes.items()}


def level_at(wave, t):
    """The wire's level just before time t (the value set by the last change < t)."""
    times, levels = wave
    k = np.searchsorted(times, t, side="left") - 1
    return np.where(k >= 0, levels[np.maximum(k, 0)], False)


def decode(waves, joint):
    """(rise times, +1/-1 per step) of a joint: steps on the rising edges of its step
    wire, negative where its dir wire is high (as stepgen drives it)."""
    step_pin, dir_pin = PINOUT[joint]
    times, levels = waves[f"parport.0.pin_{step_pin:02d}_out"]
    rising = times[1:][levels[1:] & ~levels[:-1]]
    if len(levels) and levels[0]:
        rising = np.concatenate([times[:1], rising])
    high = level_at(waves[f"parport.0.pin_{dir_pin:02d}_out"], rising + 1)
    return rising, np.where(high, -1, 1)


@pytest.fixture(scope="module")
def cycle(tmp_path_factory):
    out = tmp_path_factory.mktemp("cycle")
    vcd, trace = out / "cycle.vcd", out / "cycle.csv"
    s = run_program(ROOT / "gcode" / "standard_cycle.ngc", PARPORT, trace=str(trace), vcd=str(vcd))
    return s, read_vcd(vcd), np.genfromtxt(trace, delimiter=",", names=True), out


def test_the_waveform_moves_every_joint_to_the_program(cycle):
    s, waves, rows, _ = cycle
    ini = Ini.read(PARPORT)
    robot = dk.Delta.from_ini(ini)
    assert s.aborted is None
    decoded = []
    for j in range(3):
        scale = ini.number(f"JOINT_{j}", "SCALE")
        rises, sign = decode(waves, j)
        assert len(rises) > 500  # it did step, both ways
        assert set(sign) == {-1, 1}
        angle = sign.sum() / scale
        decoded.append(angle)
        # the counts took the joint to the commanded angle, within a step
        assert abs(angle - rows[f"j{j}"][-1]) <= 1.0 / scale
        # and the driver behind the port counted the same steps
        assert s.joint_steps[j].steps == sign.sum()
    # the tool ends on the program's last point within one step's worth of motion
    tool = robot.forward(decoded)
    last = np.array([rows["x"][-1], rows["y"][-1], rows["z"][-1]])
    one_step = sum(np.linalg.norm(robot.forward(np.array(decoded) + np.eye(3)[j] / 80.0) - tool)
                   for j in range(3))
    assert np.linalg.norm(tool - last) <= one_step
    assert s.pose_error == pytest.approx(np.linalg.norm(tool - last), abs=1e-9)


def test_the_decoded_joints_track_the_command_within_the_following_error(cycle):
    s, waves, rows, _ = cycle
    ini = Ini.read(PARPORT)
    t_ns = np.round(rows["t"] * 1e9).astype(np.int64)
    for j in range(3):
        scale = ini.number(f"JOINT_{j}", "SCALE")
        rises, sign = decode(waves, j)
        # the joint's angle at each servo tick, from the steps before it
        angle = np.concatenate([[0], np.cumsum(sign)])[np.searchsorted(rises, t_ns, side="right")] / scale
        error = np.abs(rows[f"j{j}"] - angle)
        assert error.max() <= ini.number(f"JOINT_{j}", "FERROR")
        # motion's following error compares the command of the tick before with the
        # feedback at this one: the same from the waveform gives the same largest error
        lagged = np.abs(rows[f"j{j}"][:-1] - angle[1:])
        assert lagged.max() == pytest.approx(s.max_following_error[j], abs=1e-5)


def test_every_pulse_keeps_the_configured_timing(cycle):
    s, waves, _, _ = cycle
    ini = Ini.read(PARPORT)
    base = int(ini.number("EMCMOT", "BASE_PERIOD"))
    reset_time = int(ini.number("JOINT_0", "STEPLEN"))
    dirsetup = math.ceil(ini.number("JOINT_0", "DIRSETUP") / base) * base
    for j in range(3):
        step_pin, dir_pin = PINOUT[j]
        times, levels = waves[f"parport.0.pin_{step_pin:02d}_out"]
        times, levels = times[1:], levels[1:]  # after the $dumpvars of time 0
        rises, falls = times[levels], times[~levels]
        assert len(rises) == len(falls) and np.all(falls > rises)
        high = falls - rises
        low = rises[1:] - falls[:-1]
        assert high.min() >= reset_time >= ini.number("STEPDRIVER", "MIN_HIGH")
        assert low.min() >= base - reset_time >= ini.number("STEPDRIVER", "MIN_LOW")
        dir_times = waves[f"parport.0.pin_{dir_pin:02d}_out"][0][1:]
        assert len(dir_times) > 2  # reversals happened
        # a step never rises within dirsetup of a dir change, nor dir changes within
        # dirhold of a step
        gap_after_dir = rises[:, None] - dir_times[None, :]
        assert not np.any((gap_after_dir >= 0) & (gap_after_dir < dirsetup))
        gap_after_fall = dir_times[:, None] - falls[None, :]
        assert not np.any((gap_after_fall >= 0) & (gap_after_fall < ini.number("JOINT_0", "DIRHOLD")))
    assert all(js.violations == 0 for js in s.joint_steps)


def test_the_vcd_names_and_the_gtkwave_save_file(cycle):
    _, waves, _, out = cycle
    text = (out / "cycle.vcd").read_text()
    assert "$scope module parport.0 $end" in text
    for pin in (1, 2, 3, 4, 5, 6, 7, 8, 9, 14):
        assert f"parport.0.pin_{pin:02d}_out" in waves
    gtkw = (out / "cycle.gtkw").read_text()
    assert '[dumpfile] "' in gtkw and "-joint 0" in gtkw
    assert gtkw.index("pin_03_out") < gtkw.index("pin_02_out") < gtkw.index("-joint 1")
    # the vacuum (pin 14, inverted by the hardware) switched with the program's outputs
    times, levels = waves["parport.0.pin_14_out"]
    assert len(times) > 2 and levels.any()


def test_the_run_command_prints_the_steps_and_writes_the_waveform(tmp_path, capsys):
    vcd = tmp_path / "w.vcd"
    assert main(["run", str(ROOT / "gcode" / "standard_cycle.ngc"), "--config", str(PARPORT),
                 "--vcd", str(vcd)]) == 0
    out = capsys.readouterr().out
    for j in range(4):
        assert re.search(rf"joint {j}: -?\d+ steps, peak \d+ steps/s, 0 timing violations, "
                         r"largest following error [\d.e-]+ deg", out)
    assert "final pose error" in out and vcd.exists() and (tmp_path / "w.gtkw").exists()


# -- the step-rate ceiling and the driver's limits -----------------------------------

def _config(tmp_path, **changes):
    text = PARPORT.read_text().replace("HALFILE = parport.hal", f"HALFILE = {ROOT / 'hal' / 'parport.hal'}")
    for old, new in changes.items():
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "machine.ini"
    path.write_text(text)
    return path


def test_a_config_beyond_the_step_rate_ceiling_is_refused_before_any_step(tmp_path, capsys):
    # 800 steps/deg at 250 deg/s = 200 kHz: one step per base period of 20 us is 50 kHz
    ini = _config(tmp_path, **{"SCALE = 80.0": "SCALE = 800.0"})
    assert main(["run", str(ROOT / "gcode" / "standard_cycle.ngc"), "--config", str(ini)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"machine.ini:\d+: \[JOINT_0\]MAX_VELOCITY 250 x SCALE 800 = 200000 steps/s "
                     r"is more than stepgen.0 can make: 50000 steps/s", err)


def test_pulses_shorter_than_the_driver_needs_are_reported(tmp_path, capsys):
    # the step pin reset 1 us after it rose: under the DRV8825's 1.9 us
    text = (ROOT / "hal" / "parport.hal").read_text().replace(
        "setp parport.0.reset-time [JOINT_0]STEPLEN", "setp parport.0.reset-time 1000")
    hal_file = tmp_path / "short.hal"
    hal_file.write_text(text)
    ini = tmp_path / "short.ini"
    ini.write_text(PARPORT.read_text().replace("HALFILE = parport.hal", f"HALFILE = {hal_file}"))
    s = run_program(ROOT / "gcode" / "standard_cycle.ngc", ini)
    for j in range(3):
        js = s.joint_steps[j]
        assert js.violations == abs(js.steps) or js.violations >= 100
        assert s.hal.getp(f"stepdriver.{j}.short-high") == js.violations
    assert main(["run", str(ROOT / "gcode" / "standard_cycle.ngc"), "--config", str(ini)]) == 0
    out = capsys.readouterr()
    assert "timing violations" in out.out and "may have missed" in out.err


CEILING = """loadrt threads name1=base period1=20000 name2=servo period2=1000000
loadrt hal_parport cfg="0x378 out"
loadrt stepgen step_type=0
loadrt stepdriver count=1
addf stepgen.make-pulses base
addf parport.0.write base
addf stepgen.update-freq servo
addf stepgen.capture-position servo
net step stepgen.0.step => parport.0.pin-03-out
net dir stepgen.0.dir => parport.0.pin-02-out
setp stepgen.0.position-scale 1000
setp stepgen.0.steplen 20000
setp stepgen.0.stepspace 20000
setp stepgen.0.dirsetup 20000
setp stepgen.0.dirhold 40000
setp stepgen.0.maxvel 0
setp stepgen.0.maxaccel 0
setp stepgen.0.enable 1
setp stepdriver.0.step-pin 3
setp stepdriver.0.dir-pin 2
setp stepdriver.0.scale 1000
"""


def test_at_the_ceiling_and_on_reversals_the_timing_holds(tmp_path):
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text(CEILING)
    hal = cmd.hal
    hal.start()
    for target in (5.0, -3.0, 4.0, 0.0):  # far jumps: every one at the ceiling, reversing
        hal.setp("stepgen.0.position-cmd", str(target))
        hal.advance(0.5)
    assert hal.getp("stepgen.0.counts") == 0 == hal.getp("stepdriver.0.counts")
    # 1/(20 us + 20 us) = 25 kHz, exactly, and never more
    assert hal.getp("stepdriver.0.peak-rate") == pytest.approx(25000.0, rel=1e-12)
    vcd = tmp_path / "c.vcd"
    from deltakins.targets.stepper import stepdir
    port = hal.parports[0]
    stepdir.write_vcd(str(vcd), port.regs.writes, port.regs.base, [2, 3], hal.time_ns)
    waves = read_vcd(vcd)
    times, levels = waves["parport.0.pin_03_out"]
    rises, falls = times[1:][levels[1:]], times[1:][~levels[1:]]
    assert np.diff(rises).min() == 40000 and (falls - rises).min() == 20000
    dir_times = waves["parport.0.pin_02_out"][0][1:]
    assert len(dir_times) == 3
    for d in dir_times:
        assert (d - falls[falls <= d]).min() >= 40000 - 20000  # dirhold after the step's end
        assert (rises[rises >= d] - d).min() >= 20000          # dirsetup before the next rise
    assert hal.getp("stepdriver.0.violations") == 0


THEIRS_CEILING = """loadrt threads name1=base period1=20000 fp1=0 name2=servo period2=1000000
loadrt stepgen step_type=0
addf stepgen.make-pulses base
addf stepgen.update-freq servo
addf stepgen.capture-position servo
setp stepgen.0.position-scale 1000
setp stepgen.0.steplen 20000
setp stepgen.0.stepspace 20000
setp stepgen.0.maxvel 30
setp stepgen.0.maxaccel 0
setp stepgen.0.position-cmd 1000
setp stepgen.0.enable 1
start
loadusr -w sleep 0.3
show param stepgen.0.maxvel
show param stepgen.0.frequency
"""


@pytest.mark.linuxcnc("halrun")
def test_the_step_rate_limit_matches_linuxcnc(tmp_path):
    # mid-move at the ceiling: both clamp maxvel to 25 units/s and step at 25 kHz
    path = tmp_path / "ceiling.hal"
    path.write_text(THEIRS_CEILING)
    out = []
    Halcmd(out=out.append).run_text(THEIRS_CEILING)
    ours = table("\n".join(out))
    # LinuxCNC's stepgen works the ceiling out from the period its base thread was last
    # called with, and lowers maxvel for good; a user-space thread running late on a
    # loaded machine (the other tests) makes it a slower ceiling, such as 8.33 units/s
    # (one 60 us period).  That is the peer's timing, not its formula: up to four runs,
    # and the formula must agree with one whose thread kept time.
    runs = []
    for _ in range(4):
        runs.append(table(halrun(path).stdout))
        if runs[-1] == ours:
            break
    assert runs[-1] == ours, runs
    assert ours["stepgen.0.maxvel"][2] == "25" and ours["stepgen.0.frequency"][2] == "25000"


# -- the driver model on its own ------------------------------------------------------

def test_the_driver_counts_and_flags_each_kind_of_violation():
    from deltakins._hal import ffi, lib
    d = ffi.new("dk_driver *")
    lib.dk_driver_init(d)
    d.step_pin, d.dir_pin = 3, 2
    counts = ffi.new("int32_t *")
    fb = ffi.new("double *")
    bad = ffi.new("int32_t *")
    pins = ffi.new("dk_driver_pins *", {"counts": counts, "position_fb": fb, "violations": bad})
    bank = ffi.new("dk_driver_bank *", {"n_drivers": 1, "drivers": d, "pins": pins})
    STEP, DIR = 1 << 1, 1 << 0  # pins 3 and 2: data bits 1 and 0

    def wire(t, level):
        lib.dk_driver_on_change(bank, t, level)

    wire(0, 0)
    wire(10_000, STEP)              # +1
    wire(12_000, 0)                 # 2 us high: fine
    wire(20_000, STEP)              # +1, low 8 us
    wire(21_000, 0)                 # high 1 us: short high
    wire(22_000, STEP)              # low 1 us: short low
    wire(30_000, 0)
    wire(30_300, DIR)               # dir changes 8.3 us after the rise: fine
    wire(30_500, DIR | STEP)        # -1, set-up 200 ns, low 500 ns: set-up and short low
    wire(30_800, 0)                 # dir back 300 ns after that rise: hold violation (and short high)
    assert (d.short_high, d.short_low, d.setup_violations, d.hold_violations) == (2, 2, 1, 1)
    assert counts[0] == 2 and fb[0] == 2.0 and bad[0] == 6
    assert d.peak_rate == pytest.approx(1e9 / 2000)
    d.dir_invert = True
    wire(40_000, DIR)
    wire(50_000, DIR | STEP)        # dir high, inverted: +1
    assert counts[0] == 3
    d.scale = 0.0                   # taken as 1, never a division by zero
    wire(60_000, DIR)
    assert fb[0] == 3.0
    assert lib.dk_driver_init(ffi.NULL) == -lib.DK_BAD_ARGUMENT
    lib.dk_driver_on_change(ffi.NULL, 0, 0)  # ignored, not a crash
    d.step_pin = 10                 # an input pin: not a line the driver can be on
    bank.planned = False            # (a pin changed: the bank works its bits out again)
    wire(70_000, 0)
    assert bank.bad_pins == 1


def test_loading_the_drivers_needs_a_port():
    from deltakins.hal import HalFileError
    with pytest.raises(HalFileError, match="no parport.0"):
        Halcmd(out=lambda s: None).run_text("loadrt stepdriver count=2\n")
    with pytest.raises(HalFileError, match="unknown module argument 'ports'"):
        Halcmd(out=lambda s: None).run_text('loadrt hal_parport cfg="0x378"\nloadrt stepdriver ports=1\n')
    with pytest.raises(HalFileError, match="stepdriver: module already loaded"):
        Halcmd(out=lambda s: None).run_text('loadrt hal_parport cfg="0x378"\nloadrt stepdriver\n'
                                            "loadrt stepdriver\n")


def _rewired_run(replan_every_tick):
    """Two stepgens on the port, two drivers behind it, and mid-run: a driver moved to
    other pins by setp, a stepgen's outputs netted to other lines and unlinked, its
    enable netted.  With replan_every_tick, a Python function first in the base thread
    has the drivers work their lines' bits out again and make-pulses check its pins
    every tick (the straightforward computation); without, they keep them until a
    setp, link or unlink."""
    from deltakins.hal.core import Component
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text("\n".join([
        'loadrt hal_parport cfg="0x378 out"', "loadrt stepgen step_type=0,0",
        "loadrt stepdriver count=2 port=0",
        "loadrt threads name1=base period1=20000 name2=servo period2=1000000",
        "addf stepgen.make-pulses base", "addf parport.0.write base",
        "addf parport.0.reset base", "addf stepgen.update-freq servo",
        "setp parport.0.reset-time 5000",
        "net s0 stepgen.0.step => parport.0.pin-03-out", "net d0 stepgen.0.dir => parport.0.pin-02-out",
        "net s1 stepgen.1.step => parport.0.pin-05-out", "net d1 stepgen.1.dir => parport.0.pin-04-out",
        "setp parport.0.pin-03-out-reset 1", "setp parport.0.pin-05-out-reset 1",
        "setp parport.0.pin-07-out-reset 1",
        "setp stepdriver.0.step-pin 3", "setp stepdriver.0.dir-pin 2",
        "setp stepdriver.1.step-pin 5", "setp stepdriver.1.dir-pin 4",
        "setp stepgen.0.enable 1", "setp stepgen.1.enable 1",
        "setp stepgen.0.position-scale 40", "setp stepgen.1.position-scale 25",
        "setp stepgen.0.maxaccel 0", "setp stepgen.1.maxaccel 0"]))
    hal = cmd.hal
    if replan_every_tick:
        sg, drivers = hal.components["stepgen"], hal.components["stepdriver"]
        comp = Component(hal, "replan")

        def tick(period):
            sg.changed()
            drivers.changed()
        comp.export("tick", tick)
        comp.ready()
        hal.addf("replan.tick", "base", 1)
    changes = [
        ["setp stepdriver.1.step-pin 3", "setp stepdriver.1.dir-pin 2"],
        ["unlinkp parport.0.pin-05-out", "net s1 parport.0.pin-07-out",
         "setp stepdriver.0.step-pin 7", "setp stepdriver.0.dir-pin 4"],
        ["unlinkp stepgen.1.step", "net s1b stepgen.1.step => parport.0.pin-09-out",
         "setp stepdriver.1.step-pin 9", "setp stepdriver.1.dir-pin 6"],
        ["net en stepgen.0.enable", "setp stepdriver.0.step-pin 10"],
        ["sets en 1", "setp stepdriver.0.step-pin 3", "setp stepdriver.0.dir-pin 2"],
    ]
    hal.start()
    states = []
    for n in range(len(changes) + 1):
        for j in range(2):
            hal.setp(f"stepgen.{j}.position-cmd", str((n % 3) * (2 - j) - j))
        hal.advance(0.0051)
        states.append({name: pin.value for name, pin in hal.pins.items()})
        if n < len(changes):
            cmd.run_text("\n".join(changes[n]))
    (p,) = hal.parports
    d = hal.components["stepdriver"]
    return p.regs.writes, states, [hal.getp(f"stepdriver.{k}.{what}") for k in range(2)
                                   for what in ("counts", "short-high", "short-low",
                                                "setup-violations", "hold-violations")]


def test_drivers_and_stepgen_rewired_mid_run_as_the_straightforward_computation():
    writes, states, counters = _rewired_run(False)
    assert (writes, states, counters) == _rewired_run(True)
    # the drivers did follow their new pins: both counted steps after the moves
    assert states[-1]["stepdriver.0.counts"] != states[0]["stepdriver.0.counts"]
    assert states[2]["stepdriver.1.counts"] != states[0]["stepdriver.1.counts"]


TWO_DRIVERS = """loadrt threads name1=base period1=20000 name2=servo period2=1000000
loadrt hal_parport cfg="0x378 out"
loadrt stepgen step_type=0,0
loadrt stepdriver count=2 port=0
addf parport.0.read base
addf stepgen.make-pulses base
addf parport.0.write base
addf stepgen.update-freq servo
addf stepgen.capture-position servo
net s0 stepgen.0.step => parport.0.pin-03-out
net d0 stepgen.0.dir => parport.0.pin-02-out
net s1 stepgen.1.step => parport.0.pin-05-out
net d1 stepgen.1.dir => parport.0.pin-04-out
setp stepgen.0.position-scale 100
setp stepgen.1.position-scale 100
setp stepgen.0.steplen 20000
setp stepgen.1.steplen 20000
setp stepgen.0.enable 1
setp stepgen.1.enable 1
setp stepdriver.0.step-pin 3
setp stepdriver.0.dir-pin 2
setp stepdriver.1.step-pin 5
setp stepdriver.1.dir-pin 4
setp stepdriver.0.scale 100
setp stepdriver.1.scale 100
"""


def test_a_standing_drivers_pins_follow_a_setp_at_the_next_change_on_the_wire():
    # the drivers write the pins of those whose lines changed, and every driver's after
    # a setp: driver 1's scale set while it stands shows at driver 0's next step
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text(TWO_DRIVERS)
    hal = cmd.hal
    hal.start()
    hal.setp("stepgen.1.position-cmd", "2.0")
    hal.advance(0.5)
    assert hal.getp("stepdriver.1.counts") == 200 and hal.getp("stepdriver.1.position-fb") == 2.0
    assert hal.getp("stepdriver.0.counts") == 0
    hal.setp("stepdriver.1.scale", "50")
    hal.setp("stepgen.0.position-cmd", "1.0")  # only driver 0's lines change now
    hal.advance(0.5)
    assert hal.getp("stepdriver.0.counts") == 100 and hal.getp("stepdriver.0.position-fb") == 1.0
    assert hal.getp("stepdriver.1.counts") == 200 and hal.getp("stepdriver.1.position-fb") == 4.0
    assert hal.getp("stepdriver.0.violations") == 0 == hal.getp("stepdriver.1.violations")
