"""cffi build scripts (out-of-line API mode): one extension per subsystem of csrc/, as
_csources.EXTENSIONS lists them (deltakins._kins, _gcode, _planner, _hal).

Each cdef is cut from its headers between their cdef-begin and cdef-end markers, so
the declarations Python sees are the ones the C compiler sees: they cannot drift.  A
file that is not there fails the build.  Run by setuptools through ``cffi_modules`` in
setup.py (one entry per extension: ``_build_ffi.py:kins`` ...).
"""
import importlib.util
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[2]
CSRC = ROOT / "csrc"
# the source lists and flags, shared with the LinuxCNC module's build (loaded by path:
# setuptools runs this file on its own, outside the package)
_spec = importlib.util.spec_from_file_location("_csources", Path(__file__).with_name("_csources.py"))
_csources = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_csources)


def _existing(name: str) -> Path:
    path = CSRC / name
    if not path.is_file():
        raise FileNotFoundError(f"csrc/{name}: listed in _csources.py but not there")
    return path


def cdef_text(header: Path) -> str:
    text = header.read_text()
    begin = text.index("/* cdef-begin")
    end = text.index("/* cdef-end */")
    return text[begin:end]


def builder(name: str) -> FFI:
    spec = _csources.EXTENSIONS[name]
    ffi = FFI()
    ffi.cdef("".join(cdef_text(_existing(h)) for h in spec["headers"]))
    ffi.set_source(
        f"deltakins.{name}",
        "".join(f'#include "{h}"\n' for h in spec["headers"]),
        sources=[str(_existing(s).relative_to(ROOT)) for s in spec["sources"]],
        include_dirs=[str(CSRC.relative_to(ROOT))],
        extra_compile_args=spec["flags"],
        libraries=["m"],
    )
    return ffi


kins = builder("_kins")
gcode = builder("_gcode")
planner = builder("_planner")
hal = builder("_hal")

if __name__ == "__main__":
    for ffi in (kins, gcode, planner, hal):
        ffi.compile(verbose=True)
