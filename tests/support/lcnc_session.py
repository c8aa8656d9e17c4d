"""A whole LinuxCNC 2.9 session, headless: its task, io and motion run a program on a
trivkins machine whose [DISPLAY]DISPLAY is a Python script (the ``linuxcnc`` module:
E-stop reset, machine on, auto mode, run, wait for the end), while LinuxCNC's own
sampler takes a row per servo period of the pins asked for (halsampler writes them
to a file) and the program LOGs what it wants (#5399, say).

The session runs in its own namespaces (``unshare --ipc --pid --fork --net --mount
--mount-proc``: LinuxCNC's fixed shared-memory keys and its processes stay in them,
and everything it started ends with it) and under the lock the halrun harness takes,
so that it never meets another LinuxCNC.  Available as root, with LinuxCNC and its
Python module installed (``available()``)."""
import os
import shutil
import subprocess
import tempfile
import textwrap
from dataclasses import dataclass
from typing import Dict, List

import numpy as np

SYSTEM_PYTHON = "/usr/bin/python3"
LOCK = "/tmp/deltakins-halrun.lock"  # the halrun harness's: one LinuxCNC at a time


def available() -> bool:
    if os.geteuid() != 0 or not all(shutil.which(p) for p in ("linuxcnc", "unshare", "flock",
                                                              "halsampler")):
        return False
    probe = subprocess.run([SYSTEM_PYTHON, "-c", "import linuxcnc"], capture_output=True)
    return probe.returncode == 0


INI = """[EMC]
VERSION = 1.1
MACHINE = deltakins-conformance
DEBUG = 0
[DISPLAY]
DISPLAY = {dir}/display.py
CYCLE_TIME = 0.1
[TASK]
TASK = milltask
CYCLE_TIME = 0.001
[RS274NGC]
PARAMETER_FILE = session.var
[EMCMOT]
EMCMOT = motmod
COMM_TIMEOUT = 1.0
BASE_PERIOD = 0
SERVO_PERIOD = 1000000
[EMCIO]
EMCIO = io
CYCLE_TIME = 0.100
TOOL_TABLE = session.tbl
[HAL]
HALFILE = session.hal
[TRAJ]
COORDINATES = X Y Z
LINEAR_UNITS = mm
ANGULAR_UNITS = degree
DEFAULT_LINEAR_VELOCITY = 50
MAX_LINEAR_VELOCITY = 50
DEFAULT_LINEAR_ACCELERATION = 500
MAX_LINEAR_ACCELERATION = 500
NO_FORCE_HOMING = 1
[KINS]
KINEMATICS = trivkins
JOINTS = 3
""" + "".join(f"""[AXIS_{a}]
MAX_VELOCITY = 50
MAX_ACCELERATION = 500
MIN_LIMIT = -1000
MAX_LIMIT = 1000
""" for a in "XYZ") + "".join(f"""[JOINT_{j}]
TYPE = LINEAR
MAX_VELOCITY = 50
MAX_ACCELERATION = 500
MIN_LIMIT = -1000
MAX_LIMIT = 1000
FERROR = 10
MIN_FERROR = 10
HOME_SEQUENCE = 0
""" for j in range(3))

HAL = """loadrt [KINS]KINEMATICS
loadrt [EMCMOT]EMCMOT servo_period_nsec=[EMCMOT]SERVO_PERIOD num_joints=[KINS]JOINTS
addf motion-command-handler servo-thread
addf motion-controller servo-thread
net j0 joint.0.motor-pos-cmd => joint.0.motor-pos-fb
net j1 joint.1.motor-pos-cmd => joint.1.motor-pos-fb
net j2 joint.2.motor-pos-cmd => joint.2.motor-pos-fb
net estop-loop iocontrol.0.user-enable-out iocontrol.0.emc-enable-in
net tool-prep-loop iocontrol.0.tool-prepare iocontrol.0.tool-prepared
net tool-change-loop iocontrol.0.tool-change iocontrol.0.tool-changed
{extra}
loadrt sampler depth=30000 cfg={cfg}
addf sampler.0 servo-thread
{nets}
loadusr {dir}/sampler.sh
"""

DISPLAY = '''#!/usr/bin/python3
import linuxcnc, time
out = open("{dir}/display.log", "w")
s, c, e = linuxcnc.stat(), linuxcnc.command(), linuxcnc.error_channel()
for _ in range(100):
    try:
        s.poll()
        break
    except linuxcnc.error:
        time.sleep(0.1)
for state in (linuxcnc.STATE_ESTOP_RESET, linuxcnc.STATE_ON):
    c.state(state)
    c.wait_complete()
if {home}:  # kinematics that are not trivkins run a program only once homed
    c.mode(linuxcnc.MODE_MANUAL)
    c.wait_complete()
    c.home(-1)
    c.wait_complete()
    t0 = time.time()
    while time.time() - t0 < 30:
        s.poll()
        if all(s.homed[:s.joints]):
            break
        time.sleep(0.05)
c.mode(linuxcnc.MODE_AUTO)
c.wait_complete()
c.program_open("{dir}/program.ngc")
c.wait_complete()
c.auto(linuxcnc.AUTO_RUN, 0)
started, t0 = False, time.time()
while time.time() - t0 < {timeout}:
    s.poll()
    message = e.poll()
    if message:
        print("error", message[1], file=out, flush=True)
        if message[0] in (linuxcnc.NML_ERROR, linuxcnc.OPERATOR_ERROR):
            break  # the program has stopped
    started |= s.interp_state != linuxcnc.INTERP_IDLE
    if started and s.interp_state == linuxcnc.INTERP_IDLE:
        print("done", file=out, flush=True)
        break
    time.sleep(0.01)
time.sleep(0.3)
'''

RUN = """#!/bin/bash
export RTAPI_UID=65534 RTAPI_FIFO_PATH={dir}/rtapi/fifo PATH=/usr/bin:$PATH RUNTESTS=1
ip link set lo up 2>/dev/null
if [ -n "{modules}" ]; then  # more modules, loadable as LinuxCNC's own
    mount -t overlay overlay -o "lowerdir={modules}:/usr/lib/linuxcnc/modules" \
        /usr/lib/linuxcnc/modules || exit 97
fi
cd {dir}
linuxcnc session.ini
"""


@dataclass
class Session:
    rows: Dict[str, np.ndarray]   # pin -> its value per servo period (sample order)
    log: List[str]                # the program's LOG lines
    display: List[str]            # what the display script said ("done", errors)
    output: str                   # the launcher's output


def run(program: str, pins: Dict[str, str], extra_hal: str = "", timeout: float = 150.0,
        ini: str = INI, hal: str = HAL, modules: str = "", home: bool = False) -> Session:
    """``program`` (its text; ``{log}`` in it is the LOG file's path) on LinuxCNC;
    ``pins``: name -> sampler letter (b, f, s, u) of each pin to sample, in order.
    ``ini``, ``hal``: the machine's files (templates as INI and HAL: ``{dir}``,
    ``{extra}``, ``{cfg}``, ``{nets}``); ``modules``: a folder of modules laid over
    LinuxCNC's (rtapi_app loads them from its own folder only); ``home``: home every
    joint first (where they are: the INI's joints have no home switches)."""
    folder = tempfile.mkdtemp(prefix="deltakins-lcnc-", dir="/tmp")
    try:
        os.chmod(folder, 0o777)
        os.mkdir(os.path.join(folder, "rtapi"))
        os.chmod(os.path.join(folder, "rtapi"), 0o777)
        names = list(pins)
        nets = "\n".join(f"net s{k} {name} => sampler.0.pin.{k}"
                         if not name.startswith("=>") else f"net {name[2:]} => sampler.0.pin.{k}"
                         for k, name in enumerate(names))
        files = {
            "session.ini": ini.format(dir=folder),
            "session.hal": hal.format(dir=folder, cfg="".join(pins.values()), nets=nets,
                                      extra=textwrap.dedent(extra_hal)),
            "session.tbl": "",
            "display.py": DISPLAY.format(dir=folder, timeout=timeout, home=home),
            "sampler.sh": f"#!/bin/bash\nexec halsampler -c 0 > {folder}/samples.txt\n",
            "run.sh": RUN.format(dir=folder, modules=modules),
            "program.ngc": program.format(log=os.path.join(folder, "log.txt")),
        }
        for name, text in files.items():
            path = os.path.join(folder, name)
            with open(path, "w") as f:
                f.write(text)
            os.chmod(path, 0o755)
        proc = subprocess.run(["flock", LOCK, "unshare", "--ipc", "--pid", "--fork", "--net",
                               "--mount", "--mount-proc", os.path.join(folder, "run.sh")],
                              capture_output=True, text=True, timeout=timeout + 90)
        samples = np.loadtxt(os.path.join(folder, "samples.txt"), ndmin=2)
        if samples.shape[1] != len(names):  # the session did not run: say what it said
            raise AssertionError(f"LinuxCNC's sampler gave {samples.shape[1]} columns, not "
                                 f"{len(names)}:\n{(proc.stdout + proc.stderr)[-3000:]}")
        rows = {name.lstrip("=>"): samples[:, k] for k, name in enumerate(names)}
        return Session(rows, _lines(os.path.join(folder, "log.txt")),
                       _lines(os.path.join(folder, "display.log")), proc.stdout + proc.stderr)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _lines(path: str) -> List[str]:
    try:
        with open(path) as f:
            return [line.rstrip("\n") for line in f]
    except OSError:
        return []
