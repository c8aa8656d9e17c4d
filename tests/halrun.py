"""Running .hal files under LinuxCNC's halrun, and reading halcmd's show tables."""
import fcntl
import os
import re
import shutil
import subprocess
import tempfile

HALRUN = shutil.which("halrun")


def halrun(path, cwd=None) -> subprocess.CompletedProcess:
    """``halrun -f path`` as an unprivileged uid (rtapi_app refuses to run as root): its
    socket goes in a directory that uid may write.  The system's python3 comes first
    on PATH: LinuxCNC's hal module is installed for it, not for a virtualenv's."""
    fifo = tempfile.mkdtemp(prefix="deltakins-rtapi-", dir="/tmp")
    os.chmod(fifo, 0o777)
    env = dict(os.environ, RTAPI_UID="65534", RTAPI_FIFO_PATH=os.path.join(fifo, "fifo"),
               PATH="/usr/bin:" + os.environ.get("PATH", ""))
    # one LinuxCNC session on the machine at a time: a second halrun finds the first's
    # shared memory ("Realtime already running"), so runs from parallel test sessions queue
    with open("/tmp/deltakins-halrun.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return subprocess.run([HALRUN, "-f", str(path)], capture_output=True, text=True, env=env,
                              timeout=120, cwd=cwd)


_ROW = re.compile(r"^\s*\d+\s+(bit|float|s32|u32|s64|u64)\s+(IN|OUT|I/O|RO|RW)\s+(\S+)\s+(\S+)", re.M)
_FUNCT = re.compile(r"^\s*\d+\s+[0-9a-f]+\s+[0-9a-f]+\s+(?:YES|NO)\s+\d+\s+(\S+)\s*$", re.M)
TIMING = (".time", ".tmax", ".tmax-increased")  # the functions' own timing: never equal


def table(text: str) -> dict:
    """name -> (type, dir, value) of every pin and parameter row of show pin/param."""
    return {m.group(4): m.groups()[:3] for m in _ROW.finditer(text) if not m.group(4).endswith(TIMING)}


def functions(text: str) -> list:
    """The function names of show funct, sorted."""
    return sorted(_FUNCT.findall(text))
