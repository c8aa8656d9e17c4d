"""hal_parport, emulated: LinuxCNC's pins over the three registers, writes time-stamped."""
import pytest
from support.halrun import functions, halrun, table

from deltakins.hal import Hal, Halcmd, HalError
from deltakins.targets.stepper.parport import load_parport, parse_cfg


def test_cfg_strings_as_linuxcnc_takes_them():
    assert parse_cfg("0x378 out") == [(0x378, "out")]
    assert parse_cfg("0x378 0x278 in") == [(0x378, "out"), (0x278, "in")]
    assert parse_cfg("0 x") == [(0, "x")]
    with pytest.raises(HalError, match="neither an address nor a mode"):
        parse_cfg("0x378 sideways")


def port(cfg="0x378 out"):
    h = Hal()
    (p,) = load_parport(h, cfg)
    return h, p


def test_outputs_reach_the_registers_with_the_hardware_inversions():
    h, p = port()
    h.setp("parport.0.pin-03-out", "1")          # bit 1 of the data register
    h.setp("parport.0.pin-02-out-invert", "1")   # pin 2 low in HAL, high on the wire
    h.setp("parport.0.pin-01-out", "1")          # control bit 0 is inverted by the hardware
    h.time_ns = 5000
    p.write()
    assert p.regs.data == 0b11
    assert p.regs.control & 1 == 0 and p.regs.level(1)
    # pins 14 and 17 low on the wire: their inverted control bits are set; 16 is not inverted
    assert p.regs.control == 0b1010
    assert p.regs.writes == [(5000, 0x378, 0b11), (5000, 0x37A, 0b1010)]
    assert [p.regs.level(n) for n in range(2, 10)] == [True, True] + [False] * 6


def test_reset_returns_the_step_pins_reset_time_after_the_write():
    h, p = port()
    h.setp("parport.0.reset-time", "5000")
    h.setp("parport.0.pin-03-out-reset", "1")
    h.setp("parport.0.pin-03-out", "1")
    h.setp("parport.0.pin-02-out", "1")
    h.time_ns = 100_000
    p.write()
    p.reset()
    data = [(t, v) for t, a, v in p.regs.writes if a == 0x378]
    # pin 3 (the step) back low 5 us after the write; pin 2 (the direction) kept
    assert data == [(100_000, 0b11), (105_000, 0b01)]


def test_inputs_read_back_with_pin_11_inverted_on_the_register():
    h, p = port()
    p.regs.inputs.update({10: True, 11: True, 15: False})
    assert p.regs.status() & 0x80 == 0  # the busy line reads inverted
    p.read()
    assert h.pins["parport.0.pin-10-in"].value and h.pins["parport.0.pin-11-in"].value
    assert not h.pins["parport.0.pin-11-in-not"].value and h.pins["parport.0.pin-15-in-not"].value


def test_in_mode_makes_the_data_pins_inputs():
    h, p = port("0x278 in")
    assert "parport.0.pin-02-in" in h.pins and "parport.0.pin-02-out" not in h.pins
    assert "parport.0.pin-01-out" in h.pins


def test_loadrt_and_functions_in_a_thread():
    out = []
    cmd = Halcmd(out=out.append)
    for line in ['loadrt hal_parport cfg="0x378 out"', "loadrt threads name1=base period1=20000",
                 "addf parport.0.read base", "addf parport.0.write base", "addf parport.0.reset base",
                 "setp parport.0.reset-time 5000", "setp parport.0.pin-07-out-reset 1",
                 "setp parport.0.pin-07-out 1", "start", "loadusr -w sleep 0.0001"]:
        cmd.command(line)
    regs = cmd.hal.parports[0].regs
    data = [(t, v) for t, a, v in regs.writes if a == 0x378]
    assert [t for t, _ in data] == [20000, 25000, 40000, 45000, 60000, 65000, 80000, 85000,
                                    100000, 105000]
    assert [v for _, v in data] == [0x20, 0] * 5  # pin 7 = bit 5, a pulse every base period


@pytest.mark.linuxcnc("halrun")
# ("in" mode is left out: LinuxCNC's driver writes the control register to turn the data
# lines round, which faults without a real port; its pins are checked above)
@pytest.mark.parametrize("cfg", ["0x378 out", "0x378 x", "0x378 out 0x278 x"])
def test_same_pins_parameters_and_functions_as_linuxcncs(tmp_path, cfg):
    text = f'loadrt hal_parport cfg="{cfg}"\nshow pin\nshow param\nshow funct\n'
    path = tmp_path / "pp.hal"
    path.write_text(text)
    proc = halrun(path)
    theirs = table(proc.stdout), functions(proc.stdout)
    assert len(theirs[0]) > 30, proc.stdout + proc.stderr
    out = []
    Halcmd(out=out.append).run_file(str(path))
    ours = "\n".join(out)
    assert (table(ours), functions(ours)) == theirs


# -- batches: parport.N.write / reset over many base periods in one C call -------------

WAVES = {"wave.out0": "stepgen.0.step", "wave.out1": "stepgen.1.step", "wave.out2": "stepgen.2.dir"}


def _port_run(batch, cfg, functions, lines):
    """The port's lines driven by three stepgens (C, so the base thread batches) that
    step at different rates and reverse."""
    cmd = Halcmd(out=lambda s: None)
    cmd.hal.batch = batch
    setup = [f'loadrt hal_parport cfg="{cfg}"', "loadrt stepgen step_type=0,0,0",
             "loadrt threads name1=base period1=20000 name2=servo period2=1000000",
             "addf stepgen.make-pulses base"]
    setup += [f"addf parport.0.{f} base" for f in functions]
    setup += ["addf stepgen.update-freq servo"]
    for j in range(3):
        setup += [f"setp stepgen.{j}.enable 1", f"setp stepgen.{j}.position-scale {40 * (j + 1)}",
                  f"setp stepgen.{j}.steplen {20000 * (j + 1)}", f"setp stepgen.{j}.maxaccel 0"]
    text = "\n".join(setup + lines)
    for ours, theirs in WAVES.items():
        text = text.replace(ours, theirs)
    cmd.run_text(text)
    hal = cmd.hal
    hal.start()
    states = []
    for n in range(12):
        if n == 5:  # a constant line that changes between batches
            hal.setp("parport.0.pin-01-out" if "parport.0.pin-01-out" in hal.pins
                     else "parport.0.pin-08-out", "1")
        for j in range(3):
            hal.setp(f"stepgen.{j}.position-cmd", str((n % 5) * (2 - j) - 3))
        hal.advance(0.00137 if n % 2 else 0.0031)
        (p,) = hal.parports
        states.append((p.regs.data, p.regs.control, p.regs.write_count, p.last_write_ns,
                       {name: pin.value for name, pin in hal.pins.items()}))
    (p,) = hal.parports
    return p.regs.writes, states


@pytest.mark.parametrize("cfg, functions, lines", [
    # steps on two data lines (reset), a direction inverted, a control line with a wave
    ("0x378 out", ["write", "reset"],
     ["net a wave.out0 => parport.0.pin-03-out", "net b wave.out1 => parport.0.pin-02-out",
      "net c wave.out2 => parport.0.pin-16-out", "setp parport.0.pin-03-out-reset 1",
      "setp parport.0.pin-16-out-reset 1", "setp parport.0.pin-02-out-invert 1",
      "setp parport.0.pin-14-out-invert 1", "setp parport.0.reset-time 5000"]),
    # reset-time longer than a base period, a reset line that is constant
    ("0x378 out", ["write", "reset"],
     ["net a wave.out0 => parport.0.pin-09-out", "setp parport.0.pin-09-out-reset 1",
      "setp parport.0.pin-01-out-reset 1", "setp parport.0.reset-time 45000"]),
    # write alone; and control lines as inputs (x): only the data register is written
    ("0x378 out", ["write"], ["net a wave.out0 => parport.0.pin-05-out"]),
    ("0x378 x", ["write", "reset"],
     ["net a wave.out0 => parport.0.pin-05-out", "setp parport.0.pin-05-out-reset 1"]),
    # data lines as inputs: only the control register, with its hardware inversions
    ("0x378 in", ["write", "reset"],
     ["net a wave.out0 => parport.0.pin-17-out", "net b wave.out1 => parport.0.pin-14-out",
      "setp parport.0.pin-17-out-reset 1"]),
    # reset alone in the thread: every reset at the time of the last write (none yet)
    ("0x378 out", ["reset"],
     ["net a wave.out0 => parport.0.pin-03-out", "setp parport.0.pin-03-out-reset 1"]),
])
def test_batched_writes_match_tick_by_tick(cfg, functions, lines, monkeypatch):
    from support.ticks import count_batches
    batches = []
    count_batches(monkeypatch, batches)
    writes, states = _port_run(True, cfg, functions, lines)
    assert len(batches) > 10
    assert (writes, states) == _port_run(False, cfg, functions, lines)
    if "write" in functions:
        assert len(writes) > 20


def test_batched_reset_after_a_write_outside_the_batch():
    # write run once by hand, then a thread of reset alone: the resets all carry the
    # time of that write, as reset() tick by tick gives
    def run(batch):
        h, p = port()
        h.batch = batch
        h.newthread("base", 20000)
        h.newthread("servo", 1000000)
        h.addf("parport.0.reset", "base")
        h.setp("parport.0.pin-03-out-reset", "1")
        h.setp("parport.0.pin-03-out", "1")
        h.setp("parport.0.reset-time", "3000")
        h.time_ns = 7000
        p.write()
        h.start()
        h.advance(0.0025)
        return p.regs.writes, p.regs.write_count, p.regs.data, p.regs.control

    assert run(True) == run(False)
    assert run(True)[0][-1] == (10000, 0x378, 0)


def test_port_functions_check_their_arguments():
    from deltakins._hal import ffi, lib
    bad = -lib.DK_BAD_ARGUMENT
    for funct in (lib.dk_parport_read_funct, lib.dk_parport_write_funct, lib.dk_parport_reset_funct):
        assert funct(ffi.NULL, 0, 20000) == bad
    h, p = port()
    c = p.regs.port
    c.log_capacity = c.log_len + 1  # room for one register write, not for write's two
    data = p.regs.data
    assert lib.dk_parport_write_funct(c, 0, 20000) == bad
    assert p.regs.data == data and c.log_len == 0 and c.write_count == 0
    assert lib.dk_parport_store(c, 0, 1, 5) == bad  # the status register is read-only
    calls = ffi.new("dk_hal_call[1]")
    failed = ffi.new("ptrdiff_t *")
    assert lib.dk_hal_run(calls, 1, 1, 0, 20000, failed) == bad  # a call without funct
    assert lib.dk_hal_run(calls, 0, 1, 0, 0, failed) == bad      # no period
    # through the HAL: a refusal is a HalError that names the function
    f = h.functions["parport.0.write"]
    f.prepare = None  # the HAL would make room: here it does not
    c.log_capacity = c.log_len
    with pytest.raises(HalError, match="parport.0.write: no room"):
        f.run(20000)


def _changing_run(replan_every_tick):
    """A base thread of read, make-pulses, write and reset while its wiring and
    parameters change between stretches: invert and -reset set and cleared, pins
    netted and unlinked, an unlinked pin set, the inputs changed.  With
    replan_every_tick, a Python function first in the thread has the port work its
    lines out again from its fields every tick, every out pin read (the
    straightforward computation); without, the port keeps its plan, with the values
    of the pins on no signal, until a link, unlink or setp."""
    from deltakins._hal import lib
    from deltakins.hal.core import Component
    cmd = Halcmd(out=lambda s: None)
    cmd.run_text("\n".join([
        'loadrt hal_parport cfg="0x378 out"', "loadrt stepgen step_type=0,0",
        "loadrt threads name1=base period1=20000 name2=servo period2=1000000",
        "addf parport.0.read base", "addf stepgen.make-pulses base",
        "addf parport.0.write base", "addf parport.0.reset base",
        "addf stepgen.update-freq servo",
        "setp stepgen.0.enable 1", "setp stepgen.1.enable 1",
        "setp stepgen.0.position-scale 50", "setp stepgen.1.position-scale 30",
        "setp stepgen.0.maxaccel 0", "setp stepgen.1.maxaccel 0",
        "setp parport.0.reset-time 5000",
        "net s0 stepgen.0.step => parport.0.pin-03-out",
        "net d0 stepgen.0.dir => parport.0.pin-02-out",
        "setp parport.0.pin-03-out-reset 1"]))
    hal = cmd.hal
    (p,) = hal.parports
    if replan_every_tick:
        comp = Component(hal, "replan")

        def tick(period):
            p.regs.port.fixed = 0  # every out pin read, whether on a signal or not
            p.regs.port.planned = False
        comp.export("tick", tick)
        comp.ready()
        hal.addf("replan.tick", "base", 1)
    changes = [
        ["setp parport.0.pin-02-out-invert 1"],
        ["net s1 stepgen.1.step => parport.0.pin-05-out", "setp parport.0.pin-05-out-reset 1"],
        ["setp parport.0.pin-03-out-reset 0", "setp parport.0.pin-16-out 1"],
        ["net d1 stepgen.1.dir => parport.0.pin-17-out", "setp parport.0.pin-17-out-invert 1"],
        ["unlinkp parport.0.pin-03-out", "setp parport.0.pin-03-out 1"],
        ["setp parport.0.pin-03-out-reset 1", "setp parport.0.pin-01-out 1"],
        ["setp parport.0.pin-03-out 0"],
        ["setp parport.0.pin-05-out-reset 0", "setp parport.0.pin-02-out-invert 0",
         "setp parport.0.pin-14-out-reset 1", "setp parport.0.pin-14-out 1"],
        ["unlinkp parport.0.pin-05-out", "net s1 parport.0.pin-09-out",
         "setp parport.0.pin-09-out-reset 1"],
        ["net in10 parport.0.pin-10-in", "net in12n parport.0.pin-12-in-not"],
    ]
    hal.start()
    states = []
    for n in range(len(changes) + 1):
        for j in range(2):
            hal.setp(f"stepgen.{j}.position-cmd", str((n % 3) * (1 + j) - 2 * j))
        p.regs.inputs.update({10: n % 2 == 0, 12: n % 3 == 0, 15: n % 2 == 1})
        hal.advance(0.0043)
        states.append((p.regs.data, p.regs.control, p.regs.write_count,
                       {name: pin.value for name, pin in hal.pins.items()
                        if name.startswith("parport")},
                       {name: sig.value for name, sig in hal.signals.items()}))
        if n < len(changes):
            cmd.run_text("\n".join(changes[n]))
    return p.regs.writes, states


def test_changes_mid_run_as_the_straightforward_computation():
    # the port works its lines out once; a setp, net or unlink mid-run must give what
    # working them out again every tick gives (every register write, time and value)
    writes, states = _changing_run(False)
    assert (writes, states) == _changing_run(True)
    # the changes do change the waveform: pins 5, 9, 14, 16 and 17 all reach the port
    assert len({v for t, a, v in writes if a == 0x378}) > 4
    assert len({v for t, a, v in writes if a == 0x37A}) > 2
