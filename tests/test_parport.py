"""hal_parport, emulated: LinuxCNC's pins over the three registers, writes time-stamped."""
import pytest
from halrun import HALRUN, functions, halrun, table

from deltakins.hal import Hal, Halcmd, HalError
from deltakins.hal.parport import load_parport, parse_cfg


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


@pytest.mark.skipif(HALRUN is None, reason="LinuxCNC's halrun is not installed")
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
