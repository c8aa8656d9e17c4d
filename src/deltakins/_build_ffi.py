"""cffi build script (out-of-line API mode) for the C kinematics core in csrc/.

The cdef is cut from csrc/deltakins.h between its cdef-begin and cdef-end markers, so
the declarations Python sees are the ones the C compiler sees: they cannot drift.
Run by setuptools through ``cffi_modules`` in setup.py.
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
SOURCES = _csources.KINEMATICS_SOURCES + _csources.OTHER_SOURCES
CFLAGS = _csources.CFLAGS


def cdef_text(header: Path) -> str:
    text = header.read_text()
    begin = text.index("/* cdef-begin")
    end = text.index("/* cdef-end */")
    return text[begin:end]


# deltakins.h is the core's interface; the headers after it declare more of it (each
# includes deltakins.h and has its own cdef markers)
HEADERS = ["deltakins.h", "dk_motion.h", "dk_sampler.h", "dk_workspace.h"]

ffibuilder = FFI()
ffibuilder.cdef("".join(cdef_text(CSRC / h) for h in HEADERS if (CSRC / h).exists()))
ffibuilder.set_source(
    "deltakins._kinematics",
    "".join(f'#include "{h}"\n' for h in HEADERS if (CSRC / h).exists()),
    sources=[str((CSRC / s).relative_to(ROOT)) for s in SOURCES if (CSRC / s).exists()],
    include_dirs=[str(CSRC.relative_to(ROOT))],
    extra_compile_args=CFLAGS,
    libraries=["m"],
)

if __name__ == "__main__":
    ffibuilder.compile(verbose=True)
