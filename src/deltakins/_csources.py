"""Which C sources make what, and how they are compiled: read by the cffi build
(_build_ffi.py) and by the LinuxCNC module's build (deltakins.linuxcnc), so that both
compile the kinematics from the same files with the same flags (LinuxCNC's joints are
then deltakins' to the bit).  No imports: setuptools runs the build script by path."""

#: the kinematics (nominal and exact model, inverse, forward): the cffi extension's and
#: the LinuxCNC module's
KINEMATICS_SOURCES = ["dk_model.c", "dk_inverse.c", "dk_forward.c"]
#: the headers they include
KINEMATICS_HEADERS = ["deltakins.h", "dk_chain.h", "dk_math.h"]
#: the rest of the cffi extension: analysis, the G-code fast path, the planner's TOPP
#: passes, the HAL components and threads, the workspace
OTHER_SOURCES = ["dk_analysis.c", "dk_gcode.c", "dk_topp.c", "dk_hal.c", "dk_stepgen.c",
                 "dk_parport.c", "dk_driver.c", "dk_motion.c", "dk_sampler.c",
                 "dk_workspace.c"]
#: the LinuxCNC kinematics module's own file (csrc/linuxcnc/)
LINUXCNC_MODULE_SOURCE = "linuxcnc/dk_lcnc_kins.c"

# -fno-trapping-math lets the compiler turn the kernels' selects into vector blends
# and -fno-math-errno lets sqrt be one instruction (neither changes a result);
# -ffp-contract=fast fuses a*b+c into one correctly rounded FMA where the target has
# it: fewer roundings (more accurate, never less) and a third fewer instructions.
# -fno-wrapv undoes the -fwrapv that Python's own CFLAGS put first (the C core has no
# signed overflow to define; wrapping semantics cost the vectoriser about 10 %).
CFLAGS = ["-std=c99", "-O3", "-ffp-contract=fast", "-fno-math-errno", "-fno-trapping-math",
          "-fno-wrapv", "-Wall", "-Wextra"]
