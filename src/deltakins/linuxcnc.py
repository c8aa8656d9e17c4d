"""deltakins' kinematics as a LinuxCNC 2.9 kinematics module (``deltakins.so``).

:func:`build_module` compiles csrc/linuxcnc/dk_lcnc_kins.c (the LinuxCNC interface:
kinematicsForward, kinematicsInverse, kinematicsType, not switchable, its HAL pins) with
exactly the kinematics sources and compiler flags of the Python extension
(:mod:`deltakins._csources`), and links it as LinuxCNC's Makefile.modinc links a uspace
module: the symbols the module exports (EXPORT_SYMBOL's .rtapi_export section) global,
every other one local.  :func:`install` puts it where rtapi_app loads modules from.

Needs a C compiler, binutils (ld, objcopy) and LinuxCNC's headers (Debian's
``linuxcnc-uspace-dev``: /usr/include/linuxcnc).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sysconfig
import tempfile
from pathlib import Path
from typing import List, Optional

from . import _csources

MODULE_NAME = "deltakins"
#: where LinuxCNC 2.9's rtapi_app loads modules from (Debian's linuxcnc-uspace)
MODULE_DIR = Path("/usr/lib/linuxcnc/modules")
INCLUDE_DIR = Path("/usr/include/linuxcnc")
#: LinuxCNC's defines for a uspace realtime module (Makefile.modinc's RTFLAGS)
LINUXCNC_DEFINES = ["-DRTAPI", "-D_GNU_SOURCE", "-Drealtime", "-D__MODULE__", "-DUSPACE",
                    "-DSIM"]


class BuildError(RuntimeError):
    """The module cannot be built or installed here: what is missing, or the tool's
    message."""


def csrc_dir() -> Path:
    """The C sources: the checkout's csrc/, or the copy an installed package carries."""
    here = Path(__file__).resolve().parent
    for candidate in (here.parents[1] / "csrc", here / "data" / "csrc"):
        if (candidate / _csources.LINUXCNC_MODULE_SOURCE).is_file():
            return candidate
    raise BuildError("the C sources are not there (csrc/, or deltakins/data/csrc in an "
                     "installed package)")


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        raise BuildError(f"{name} not found: building the LinuxCNC module needs a C "
                         "compiler and binutils (apt-get install gcc binutils)")
    return path


def _run(args: List[str], cwd: Path) -> None:
    proc = subprocess.run(args, cwd=cwd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"{' '.join(args[:2])}...: {(proc.stderr or proc.stdout).strip()[-2000:]}")


def kinematics_flags() -> List[str]:
    """The flags the Python extension's kinematics are compiled with (Python's own
    CFLAGS first, as setuptools puts them, then ours), and -fPIC."""
    python = (sysconfig.get_config_var("CFLAGS") or "").split()
    return python + list(_csources.CFLAGS) + ["-fPIC"]


def build_module(dest: "str | os.PathLike[str]", include: Optional[Path] = None) -> Path:
    """Build ``deltakins.so`` into the folder ``dest``; returns its path."""
    include = Path(include) if include is not None else INCLUDE_DIR
    if not (include / "kinematics.h").is_file() or not (include / "rtapi.h").is_file():
        raise BuildError(f"LinuxCNC's headers are not in {include} (kinematics.h, rtapi.h): "
                         "install linuxcnc-uspace-dev")
    cc, ld, objcopy = _tool(sysconfig.get_config_var("CC").split()[0] or "cc"), _tool("ld"), \
        _tool("objcopy")
    src = csrc_dir()
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="deltakins-module-") as tmp:
        work = Path(tmp)
        objects = []
        for name in _csources.KINEMATICS_SOURCES:
            obj = work / (Path(name).stem + ".o")
            _run([cc, *kinematics_flags(), f"-I{src}", "-c", str(src / name), "-o", str(obj)], work)
            objects.append(obj)
        glue = work / "dk_lcnc_kins.o"
        _run([cc, "-std=gnu99", "-O2", "-fPIC", "-Wall", "-Wextra", *LINUXCNC_DEFINES,
              f"-I{src}", f"-I{include}", "-c", str(src / _csources.LINUXCNC_MODULE_SOURCE),
              "-o", str(glue)], work)
        objects.append(glue)
        combined = work / "combined.o"
        _run([ld, "-d", "-r", "-o", str(combined), *map(str, objects)], work)
        symbols = work / "exports.sym"
        _run([objcopy, "-j", ".rtapi_export", "-O", "binary", str(combined), str(symbols)], work)
        names = [n for n in symbols.read_bytes().split(b"\0") if n]
        script = work / "exports.ver"
        script.write_text("{ global : " + "".join(f"{n.decode()}; " for n in names)
                          + "local : * ; };\n")
        out = work / f"{MODULE_NAME}.so"
        _run([cc, "-shared", "-Bsymbolic", f"-Wl,--version-script,{script}", "-o", str(out),
              *map(str, objects), "-lm"], work)
        target = dest / out.name
        shutil.copyfile(out, target)
        os.chmod(target, 0o644)
    return target


def install(dest: Optional["str | os.PathLike[str]"] = None) -> Path:
    """Build the module and put it in ``dest`` (default: LinuxCNC's module folder)."""
    folder = Path(dest) if dest is not None else MODULE_DIR
    if dest is None and not folder.is_dir():
        raise BuildError(f"{folder} does not exist: is LinuxCNC 2.9 (linuxcnc-uspace) "
                         "installed? (--dest DIR builds it anywhere)")
    return build_module(folder)
