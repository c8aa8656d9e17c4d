"""The machine's HAL files are LinuxCNC's: hal/sim.hal and hal/parport.hal under
``deltakins hal --ini`` (motmod and the kinematics module load there too), and under
LinuxCNC's own ``halrun -I -f`` with the same INI (in private namespaces, deltakins'
module laid over LinuxCNC's folder), end with the same pins, parameters, signals,
functions and threads, where both can run the file: what only one of them has (a
parallel port this machine lacks, LinuxCNC's io and GUI programs that need its whole
stack, deltakins' own simulated parts) is taken out of both first.  LinuxCNC's
sim_rdelta.hal likewise."""
from __future__ import annotations

import os
import re
import shutil
import tempfile
from pathlib import Path

import pytest

from support import linuxcnc
from support.halrun import functions, halrun, table
from support.hostile import PARPORT, ROOT, SIM, deltakins, expect

HALLIB = Path("/usr/share/linuxcnc/hallib")
SAMPLES = Path("/usr/share/doc/linuxcnc/examples/sample-configs/sim/axis")

# what one of the two cannot run here: deltakins' own simulated parts (the part sensor,
# the stepper drivers, the virtual robot), the parallel port (none on this machine),
# LinuxCNC's io and GUI programs (they need its task and NML, or a display)
_ONE_SIDED = re.compile(r"^(partsensor|conveyor|vrobot|stepdriver|parport|iocontrol|rotarydelta"
                        r"|hal_manualtoolchange)(\.|$)")
_ONE_SIDED_MODULES = ("partsensor", "stepdriver", "hal_parport")
_ARROWS = ("=>", "<=", "<=>")
# motmod's pins and functions that LinuxCNC's has and deltakins' motion does not
_MOTMOD_ONLY = ("axis.", "joint.", "motion.", "tc.", "traj.", "spindle.")


def both_can_run(text: str) -> str:
    """The HAL file without what only one of the two runs (see the module doc)."""
    out = []
    for line in text.splitlines():
        w = line.split()
        if not w or w[0].startswith("#") or w[0] == "loadusr":
            continue
        if w[0] == "loadrt" and w[1] in _ONE_SIDED_MODULES:
            continue
        if w[0] == "net":
            rest = [t for t in w[2:] if t in _ARROWS or not _ONE_SIDED.match(t)]
            if any(t not in _ARROWS for t in rest):
                while rest[-1] in _ARROWS:
                    rest.pop()
                out.append(" ".join(["net", w[1], *rest]))
            continue
        if any(_ONE_SIDED.match(t) for t in w[1:]):
            continue
        out.append(line)
    return "\n".join(out) + "\nshow pin\nshow param\nshow sig\nshow funct\nshow thread\n"


_SIG = re.compile(r"^(bit|float|s32|u32|s64|u64)\s+(\S+)\s+(\S+)\s*$", re.M)
_THREAD = re.compile(r"^\s*(\d+)\s+(?:YES|NO)\s+(\S+)(?:\s+\(.*\))?\s*$", re.M)


def signals(text: str) -> dict:
    return {m.group(3): (m.group(1), m.group(2)) for m in _SIG.finditer(text.split("Signals:")[-1])}


def threads(text: str) -> dict:
    return {m.group(2): int(m.group(1)) for m in _THREAD.finditer(text.split("Realtime Threads:")[-1])}


def _compare(tmp_path, modules, hal: Path, ini: Path):
    folder = Path(tempfile.mkdtemp(prefix="deltakins-hal-", dir="/tmp"))
    os.chmod(folder, 0o755)
    try:
        body = both_can_run(hal.read_text())
        ours_file, theirs_file = folder / "ours.hal", folder / "theirs.hal"
        ours_file.write_text(body)
        # LinuxCNC's launcher loads its planner and homing modules before the HAL files
        theirs_file.write_text("loadrt tpmod\nloadrt homemod\n" + body)
        for f in (ours_file, theirs_file):
            os.chmod(f, 0o644)
        theirs = halrun(theirs_file, modules=modules, ini=ini)
        assert theirs.returncode == 0, theirs.stdout[-2000:] + theirs.stderr[-2000:]
        ours = deltakins("hal", ours_file, "--ini", ini, timeout=60)
        expect(ours, 0)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    a = table(theirs.stdout)
    # (deltakins hal --ini loads io first, as LinuxCNC's launcher does; halrun cannot)
    b = {n: v for n, v in table(ours.stdout).items() if not _ONE_SIDED.match(n)}
    assert len(b) > 100
    assert set(b) <= set(a), sorted(set(b) - set(a))
    assert {n: a[n] for n in b} == b  # every pin and parameter, its type, direction, value
    extra = {n for n in set(a) - set(b) if not n.startswith(_MOTMOD_ONLY)}
    assert extra == set()  # what LinuxCNC has more is its motmod's alone
    assert signals(ours.stdout) == signals(theirs.stdout) != {}  # (no io pin is on one)
    assert threads(ours.stdout) == threads(theirs.stdout) != {}
    assert set(functions(ours.stdout)) <= set(functions(theirs.stdout))
    return a, b


@pytest.mark.linuxcnc("module")
@pytest.mark.parametrize("hal, ini", [(ROOT / "hal" / "sim.hal", SIM),
                                      (ROOT / "hal" / "parport.hal", PARPORT)])
def test_the_shipped_hal_files_end_as_under_linuxcncs_halrun(tmp_path, modules, hal, ini):
    _, ours = _compare(tmp_path, modules, hal, ini)
    assert ours["deltakins.platformradius"][2] == "163.7"  # set from [KINS] by the file


@pytest.mark.linuxcnc("module")
@pytest.mark.linuxcnc("samples")
def test_linuxcncs_rotary_delta_hal_file_ends_as_under_halrun(tmp_path, modules):
    ini = tmp_path / "rdelta.ini"
    shutil.copy(SAMPLES / "rdelta.ini", ini)
    os.chmod(tmp_path, 0o755)
    _, ours = _compare(tmp_path, modules, HALLIB / "sim_rdelta.hal", ini)
    assert ours["rotarydeltakins.shinlength"][2] == "18"  # sets sl 18


@pytest.mark.parametrize("hal, ini", [("sim.hal", SIM), ("parport.hal", PARPORT)])
def test_deltakins_hal_runs_the_machines_own_files(hal, ini):
    """As `halrun -f FILE -i INI`: motmod and the kinematics module load, motion with no
    program; exit 0 and LinuxCNC's names."""
    p = deltakins("hal", ROOT / "hal" / hal, "--ini", ini, timeout=60)
    expect(p, 0)


def test_the_sample_hal_file_runs_under_deltakins_hal(tmp_path):
    """sim_rdelta.hal (with the io and the vismach model it loads) under deltakins
    hal: its components and pins; the skipped programs said."""
    linuxcnc.require("samples")
    ini = tmp_path / "rdelta.ini"
    shutil.copy(SAMPLES / "rdelta.ini", ini)
    hal = tmp_path / "run.hal"
    # (io loads first, as LinuxCNC's launcher loads it: the INI says [EMCIO]EMCIO = io)
    hal.write_text(f"source {HALLIB / 'sim_rdelta.hal'}\nshow pin rotarydelta\n")
    p = deltakins("hal", hal, "--ini", ini, timeout=60)
    expect(p, 0)
    pins = table(p.stdout)
    assert pins["rotarydelta.pfr"] == ("float", "IN", "10")
    assert pins["rotarydelta.sl"] == ("float", "IN", "18")
