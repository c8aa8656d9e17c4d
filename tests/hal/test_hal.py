"""The HAL core: LinuxCNC's pin and signal rules, halcmd commands and files, simulated
time, and the same final pin values as LinuxCNC's halrun for the same files."""
import subprocess
import sys

import pytest
from support.halrun import functions, halrun, table

from deltakins.config import Ini
from deltakins.hal import (
    BIT,
    FLOAT,
    IN,
    IO,
    OUT,
    RO,
    S32,
    U32,
    Hal,
    Halcmd,
    HalError,
    HalFileError,
    component,
)


def fresh():
    out = []
    return Halcmd(out=out.append), out


def test_signal_rules():
    hal = Hal()
    c = component("c", hal)
    a, b = c.newpin("a", BIT, OUT), c.newpin("b", BIT, IN)
    c.newpin("o2", BIT, OUT)
    f = c.newpin("f", FLOAT, IN)
    io1, io2 = c.newpin("io1", BIT, IO), c.newpin("io2", BIT, IO)
    hal.net("s", ["c.a", "c.b"])
    with pytest.raises(HalError, match="already has OUT pin 'c.a'"):
        hal.net("s", ["c.o2"])                       # one writer
    with pytest.raises(HalError, match="type"):
        hal.net("s", ["c.f"])                        # types match
    with pytest.raises(HalError, match="already linked"):
        hal.net("t", ["c.b"])                        # a pin on one signal
    with pytest.raises(HalError, match="already has writer"):
        hal.sets("s", "1")                           # sets on a driven signal
    with pytest.raises(HalError, match="connected to a signal"):
        hal.setp("c.b", "1")                         # setp on a linked pin
    with pytest.raises(HalError, match="not writable"):
        hal.setp("c.o2", "1")                        # setp on an OUT pin
    hal.net("bidir", ["c.io1", "c.io2"])             # IO pins share a signal
    with pytest.raises(HalError, match="I/O pins"):
        hal.net("bidir", ["c.o2"])
    with pytest.raises(HalError, match="same as a pin"):
        hal.net("c.f", ["c.o2"])
    a.value = True
    assert b.value is True and hal.gets("s") is True
    q = c.newparam("q", S32, RO)
    with pytest.raises(HalError, match="not writable"):
        hal.setp("c.q", "3")
    u = c.newparam("u", U32)
    with pytest.raises(HalError, match="out of range"):
        hal.setp("c.u", "-1")
    hal.setp("c.u", "0x10")
    assert u.value == 16 and q.value == 0 and f.value == 0.0 and io1.value is False and io2.value is False
    hal.unlink("c.b")
    assert b.value is True  # keeps the value it had through the signal


def test_component_api_like_linuxcnc():
    hal = Hal()
    c = component("my", hal)
    c.newpin("x", FLOAT, IN)
    c.newpin("y", FLOAT, OUT)
    c.newparam("k", FLOAT)
    c.ready()
    c["x"] = 2.5
    c["k"] = 3
    assert c["x"] == 2.5 and c["k"] == 3.0 and c.is_ready
    with pytest.raises(KeyError):
        c["nope"]
    with pytest.raises(HalError, match="duplicate"):
        c.newpin("x", FLOAT, IN)


def test_halcmd_file_runs_components_in_simulated_time(tmp_path):
    hal_file = tmp_path / "t.hal"
    hal_file.write_text("""# a comment
loadrt threads name1=fast period1=100000 name2=slow period2=1000000
loadrt and2 count=2
loadrt scale names=sc
loadrt siggen
addf and2.0 slow
addf sc slow
addf siggen.0.update fast
setp and2.0.in0 1
setp and2.0.in1 TRUE
setp sc.gain 2.5
setp sc.offset [KINS]lE
net a and2.0.out => and2.1.in0
net x sc.in
sets x 4
newsig lonely float
start
loadusr -w sleep 0.05
stop
getp sc.out
gets a
getp and2.1.in0
""")
    ini = Ini.parse("[KINS]\nlE = 1\n")
    out = []
    cmd = Halcmd(ini=ini, out=out.append)
    cmd.run_file(str(hal_file))
    assert out == ["11", "TRUE", "TRUE"]
    assert cmd.hal.threads["slow"].ticks == 50 and cmd.hal.threads["fast"].ticks == 500
    assert cmd.hal.time_ns == 50_000_000


def test_halcmd_errors_name_file_and_line(tmp_path):
    cases = {
        "loadrt nosuch\n": (1, "module 'nosuch' not found"),
        "loadrt and2\n\nsetp and2.0.out 1\n": (3, "not writable"),
        "loadrt and2\nnet s and2.0.in0\nsetp and2.0.in0 1\n": (3, "connected to a signal"),
        "frobnicate\n": (1, "Unknown command"),
        "loadrt and2\naddf and2.0 nothread\n": (2, "thread 'nothread' not found"),
        "setp [NOPE]KEY 1\n": (1, "no INI file"),
        "echo $DELTAKINS_SURELY_UNSET\n": (1, "not set"),
        "loadrt and2\nsetp and2.0.in0 maybe\n": (2, "invalid"),
    }
    for text, (line, words) in cases.items():
        path = tmp_path / "e.hal"
        path.write_text(text)
        with pytest.raises(HalFileError) as info:
            Halcmd(out=lambda s: None).run_file(str(path))
        assert info.value.line == line and words in info.value.message, text
        assert str(info.value).startswith(f"{path}:{line}: ")


def test_continuation_quotes_alias_source_addf_positions(tmp_path):
    (tmp_path / "inner.hal").write_text("setp and2.0.in0 1\n")
    path = tmp_path / "t.hal"
    path.write_text(f"""loadrt threads name1=t period1=1000000
loadrt and2 count=3
addf and2.0 t
addf and2.1 t 1
addf and2.2 \\
  t 2
alias pin and2.0.in1 "enable"
setp enable 1
source {tmp_path / "inner.hal"}
start
loadusr -w sleep 0.001
getp and2.0.out
echo "two words"
""")
    out = []
    cmd = Halcmd(out=out.append)
    cmd.run_file(str(path))
    assert [f.name for f in cmd.hal.threads["t"].functions] == ["and2.1", "and2.2", "and2.0"]
    assert out == ["TRUE", "two words"]
    cmd.command("delf and2.2 t")
    assert [f.name for f in cmd.hal.threads["t"].functions] == ["and2.1", "and2.0"]


def test_deltakins_hal_command(tmp_path):
    path = tmp_path / "t.hal"
    path.write_text("loadrt not\nsetp not.0.in 1\nloadrt threads name1=t period1=1000000\n"
                    "addf not.0 t\nstart\nloadusr -w sleep 0.01\ngetp not.0.out\n")
    proc = subprocess.run([sys.executable, "-m", "deltakins", "hal", str(path)],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and proc.stdout.strip() == "FALSE"
    bad = tmp_path / "bad.hal"
    bad.write_text("loadrt not\nsetp not.0.out 1\n")
    proc = subprocess.run([sys.executable, "-m", "deltakins", "hal", str(bad)],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith(f"{bad}:2: ")


# -- conformance with LinuxCNC's halrun ------------------------------------------------


CONFORMANCE = {
    "logic": """loadrt threads name1=t period1=1000000
loadrt and2 count=2
loadrt or2
loadrt xor2
loadrt not
addf and2.0 t
addf and2.1 t
addf or2.0 t
addf xor2.0 t
addf not.0 t
setp and2.0.in0 1
setp and2.0.in1 1
net a and2.0.out => and2.1.in0 or2.0.in0 xor2.0.in0 not.0.in
setp xor2.0.in1 1
start
loadusr -w sleep 0.05
stop
show pin
""",
    "arithmetic": """loadrt threads name1=t period1=1000000
loadrt scale count=2
loadrt sum2
loadrt mux2
loadrt limit1
loadrt lowpass
addf scale.0 t
addf scale.1 t
addf sum2.0 t
addf mux2.0 t
addf limit1.0 t
addf lowpass.0 t
setp scale.0.in 3
setp scale.0.gain 2.5
setp scale.0.offset -1
net s0 scale.0.out => sum2.0.in0 mux2.0.in1 limit1.0.in lowpass.0.in
setp sum2.0.in1 4
setp sum2.0.gain1 0.5
setp mux2.0.sel 1
setp limit1.0.max 5
setp lowpass.0.gain 0.5
start
loadusr -w sleep 0.05
stop
show pin
""",
}


def show_values(text):
    """name -> value of every pin and parameter of halcmd's show output."""
    return {name: row[2] for name, row in table(text).items()}


@pytest.mark.linuxcnc("halrun")
@pytest.mark.parametrize("name", sorted(CONFORMANCE))
def test_same_final_pin_values_as_halrun(tmp_path, name):
    path = tmp_path / f"{name}.hal"
    path.write_text(CONFORMANCE[name])
    proc = halrun(path)
    theirs = show_values(proc.stdout)
    assert theirs, proc.stdout + proc.stderr
    out = []
    Halcmd(out=out.append).run_file(str(path))
    assert show_values("\n".join(out)) == theirs


@pytest.mark.linuxcnc("halrun")
def test_components_have_linuxcncs_pins_and_parameters(tmp_path):
    """Every component: the same pin and parameter names, types, directions and
    initial values as LinuxCNC's, and the same function names."""
    from deltakins.hal.components import MAKERS
    text = "".join(f"loadrt {name}\n" for name in sorted(MAKERS)) + "show pin\nshow param\nshow funct\n"
    path = tmp_path / "all.hal"
    path.write_text(text)
    proc = halrun(path)
    out = []
    cmd = Halcmd(out=out.append)
    cmd.run_file(str(path))
    theirs = table(proc.stdout)
    assert len(theirs) > 60 and table("\n".join(out)) == theirs
    assert len(functions(proc.stdout)) == len(MAKERS)
    assert sorted(cmd.hal.functions) == functions(proc.stdout) == functions("\n".join(out))


def test_the_module_api_reads_like_linuxcncs_hal_module():
    import deltakins.hal as hal
    h = Hal()
    c = hal.component("passthrough", hal=h)
    c.newpin("in", hal.HAL_FLOAT, hal.HAL_IN)
    c.newpin("out", hal.HAL_FLOAT, hal.HAL_OUT)
    c.newparam("gain", hal.HAL_FLOAT, hal.HAL_RW)
    c.ready()
    assert hal.component_exists("passthrough", hal=h) and not hal.component_exists("x", hal=h)
    hal.new_sig("sig-in", hal.HAL_FLOAT, hal=h)
    hal.connect("passthrough.in", "sig-in", hal=h)
    assert not hal.pin_has_writer("passthrough.in", hal=h)
    hal.set_s("sig-in", 2.5, hal=h)
    hal.set_p("passthrough.gain", 3, hal=h)
    c["out"] = c["in"] * c["gain"]  # the body of a user component's loop
    assert hal.get_value("passthrough.out", hal=h) == 7.5 and hal.get_value("sig-in", hal=h) == 2.5
    hal.new_sig("sig-out", hal.HAL_FLOAT, hal=h)
    hal.connect("passthrough.out", "sig-out", hal=h)
    assert h.signals["sig-out"].value == 7.5
    with pytest.raises(HalError, match="connected to a signal"):
        hal.set_p("passthrough.in", 1.0, hal=h)  # halcmd's rule: not on a linked pin
    with pytest.raises(HalError):
        hal.get_value("nothing", hal=h)
    hal.disconnect("passthrough.in", hal=h)
    hal.set_p("passthrough.in", 1.0, hal=h)
    assert c["in"] == 1.0


SIGGEN = """loadrt threads name1=t period1=1000000
loadrt siggen
addf siggen.0.update t
setp siggen.0.frequency 0.37
setp siggen.0.amplitude 2.5
setp siggen.0.offset 0.25
start
loadusr -w sleep 0.3
stop
show pin siggen
start
loadusr -w sleep 0.9
stop
show pin siggen
"""


@pytest.mark.linuxcnc("halrun")
def test_siggen_waves_are_linuxcncs(tmp_path):
    """halrun's ticks are the wall clock's, so its phase is not ours: from each of its
    snapshots the phase is read off the sawtooth, and ours, put at that phase, must show
    the same square, triangle, sine, cosine and clock.  Its threads are stopped for each
    snapshot (a tick between two pins' lines made them disagree, once in CI)."""
    path = tmp_path / "siggen.hal"
    path.write_text(SIGGEN)
    snapshots = [table(block) for block in halrun(path).stdout.split("Component Pins:")[1:]]
    assert len(snapshots) == 2
    for theirs in snapshots:
        value = {name.split(".")[-1]: v for name, (_, _, v) in theirs.items()}
        phase = ((float(value["sawtooth"]) - 0.25) / 2.5 + 1.0) / 2.0
        h = Hal()
        Halcmd(h, out=lambda s: None).run_text(
            "loadrt siggen\nsetp siggen.0.amplitude 2.5\nsetp siggen.0.offset 0.25\n"
            f"setp siggen.0.frequency {phase * 1000!r}\n")
        h.functions["siggen.0.update"].run(1000000)  # one tick of 1 ms: the phase
        for wave in ("square", "triangle", "sine", "cosine", "sawtooth"):
            assert h.getp(f"siggen.0.{wave}") == pytest.approx(float(value[wave]), abs=2e-5), wave
        assert h.getp("siggen.0.clock") == (value["clock"] == "TRUE")
