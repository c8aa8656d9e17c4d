"""Running .hal files under LinuxCNC's halrun, and reading halcmd's show tables."""
import fcntl
import os
import re
import subprocess
import tempfile


from .linuxcnc import HALRUN  # noqa: F401 (the tests name it with halrun)


MODULE_DIR = "/usr/lib/linuxcnc/modules"
# in private namespaces (LinuxCNC's fixed shared-memory keys and its processes stay in
# them; --net, with its loopback up, or rtapi_app never becomes ready), with the
# modules of a folder laid over LinuxCNC's (rtapi_app loads modules from there only)
_ISOLATED = """ip link set lo up 2>/dev/null
if [ -n "$DK_MODULES" ]; then
    mount -t overlay overlay -o "lowerdir=$DK_MODULES:{modules}" {modules} || exit 97
fi
exec "$@"
""".format(modules=MODULE_DIR)


def halrun(path, cwd=None, modules=None, ini=None) -> subprocess.CompletedProcess:
    """``halrun -f path`` as an unprivileged uid (rtapi_app refuses to run as root): its
    socket goes in a directory that uid may write.  The system's python3 comes first
    on PATH: LinuxCNC's hal module is installed for it, not for a virtualenv's.
    ``modules``: a folder of modules (deltakins.so) loadable as LinuxCNC's own;
    ``ini``: the INI whose [SECTION]KEY the file names (halrun -i)."""
    fifo = tempfile.mkdtemp(prefix="deltakins-rtapi-", dir="/tmp")
    os.chmod(fifo, 0o777)
    env = dict(os.environ, RTAPI_UID="65534", RTAPI_FIFO_PATH=os.path.join(fifo, "fifo"),
               PATH="/usr/bin:" + os.environ.get("PATH", ""), DK_MODULES=str(modules or ""))
    # one LinuxCNC session on the machine at a time: a second halrun finds the first's
    # shared memory ("Realtime already running"), so runs from parallel test sessions queue
    with open("/tmp/deltakins-halrun.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        return subprocess.run(["unshare", "--ipc", "--pid", "--fork", "--net", "--mount",
                               "--mount-proc", "sh", "-c", _ISOLATED, "sh", HALRUN,
                               *(["-i", str(ini)] if ini else []), "-f", str(path)], capture_output=True, text=True, env=env,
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
