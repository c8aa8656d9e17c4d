"""cffi build script (out-of-line API mode) for the C kinematics core in csrc/.

The cdef is cut from csrc/deltakins.h between its cdef-begin and cdef-end markers, so
the declarations Python sees are the ones the C compiler sees: they cannot drift.
Run by setuptools through ``cffi_modules`` in setup.py.
"""
from pathlib import Path

from cffi import FFI

ROOT = Path(__file__).resolve().parents[2]
CSRC = ROOT / "csrc"
SOURCES = ["dk_model.c", "dk_inverse.c", "dk_forward.c", "dk_analysis.c", "dk_gcode.c",
           "dk_topp.c", "dk_hal.c", "dk_stepgen.c", "dk_parport.c", "dk_driver.c", "dk_motion.c",
           "dk_sampler.c", "dk_workspace.c"]
# -fno-trapping-math lets the compiler turn the kernels' selects into vector blends
# and -fno-math-errno lets sqrt be one instruction (neither changes a result);
# -ffp-contract=fast fuses a*b+c into one correctly rounded FMA where the target has
# it: fewer roundings (more accurate, never less) and a third fewer instructions.
# -fno-wrapv undoes the -fwrapv that Python's own CFLAGS put first (the C core has no
# signed overflow to define; wrapping semantics cost the vectoriser about 10 %).
CFLAGS = ["-std=c99", "-O3", "-ffp-contract=fast", "-fno-math-errno", "-fno-trapping-math",
          "-fno-wrapv", "-Wall", "-Wextra"]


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
