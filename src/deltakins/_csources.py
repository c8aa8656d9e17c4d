"""Which C sources make what, and how they are compiled: read by the cffi builds
(_build_ffi.py: one extension per subsystem of csrc/) and by the LinuxCNC module's build
(deltakins.linuxcnc), so that both compile the kinematics from the same files with the
same flags (LinuxCNC's joints are then deltakins' to the bit).  No imports: setuptools
runs the build script by path.  Paths are relative to csrc/, which is the include path
(a file includes another subsystem's header as "kins/dk_kins.h")."""

# -ffp-contract=fast fuses a*b+c into one correctly rounded FMA where the target has
# it: fewer roundings (more accurate, never less) and a third fewer instructions.
# -fno-trapping-math lets the compiler turn the kernels' selects into vector blends
# and -fno-math-errno lets sqrt be one instruction (neither changes a result).
# -fno-wrapv undoes the -fwrapv that Python's own CFLAGS put first (the C core has no
# signed overflow to define; wrapping semantics cost the vectoriser about 10 %).
FAST = ["-std=c99", "-O3", "-ffp-contract=fast", "-fno-math-errno", "-fno-trapping-math",
        "-fno-wrapv", "-Wall", "-Wextra"]
# Code whose results are promised equal to another program's (LinuxCNC's stepgen and
# rs274, the Python motion module's arithmetic) is rounded operation by operation:
# no fused multiply-add on any target.
EXACT = [("-ffp-contract=off" if f == "-ffp-contract=fast" else f) for f in FAST]

#: the kinematics (nominal and exact model, inverse, forward): the LinuxCNC module's
KINEMATICS_SOURCES = ["kins/dk_model.c", "kins/dk_inverse.c", "kins/dk_forward.c"]
#: the headers they include
KINEMATICS_HEADERS = ["dk_status.h", "kins/dk_kins.h", "kins/dk_chain.h", "kins/dk_math.h"]

#: the Python extensions: deltakins.NAME -> the headers whose cdef-begin..cdef-end
#: text is its cdef (in order), its sources, its flags
EXTENSIONS = {
    # the kinematics and what is computed over them point by point: Jacobians,
    # singularities, passive joints, the workspace scan, segments against obstacles,
    # the check's figures at a move's points
    "_kins": {"headers": ["dk_status.h", "kins/dk_kins.h", "workspace/dk_workspace.h",
                          "workspace/dk_obstacle.h", "workspace/dk_check.h"],
              "sources": KINEMATICS_SOURCES + ["kins/dk_analysis.c",
                                               "workspace/dk_workspace.c",
                                               "workspace/dk_obstacle.c",
                                               "workspace/dk_check.c"],
              "flags": FAST},
    # the G-code interpreter's fast path (its arithmetic is rs274's)
    "_gcode": {"headers": ["dk_status.h", "gcode/dk_gcode.h", "gcode/dk_canon_text.h"],
               "sources": ["gcode/dk_gcode.c", "gcode/dk_canon_text.c"], "flags": EXACT},
    # the planner's time-optimal passes, the planned samples' joint rates
    "_planner": {"headers": ["dk_status.h", "planner/dk_topp.h", "planner/dk_rates.h"],
                 "sources": ["planner/dk_topp.c", "planner/dk_rates.c"], "flags": FAST},
    # the HAL's threads and its C components, the run's trace as motion gives it, the
    # port's waveform (--vcd)
    "_hal": {"headers": ["dk_status.h", "hal/dk_hal.h", "hal/components/dk_logic.h",
                         "hal/components/dk_stepgen.h", "hal/components/dk_parport.h",
                         "hal/components/dk_driver.h", "hal/components/dk_motion.h",
                         "hal/components/dk_sampler.h", "hal/dk_trace.h", "hal/dk_vcd.h"],
             "sources": ["hal/dk_hal.c", "hal/dk_trace.c", "hal/dk_vcd.c", "hal/components/dk_logic.c",
                         "hal/components/dk_stepgen.c", "hal/components/dk_parport.c",
                         "hal/components/dk_driver.c", "hal/components/dk_motion.c",
                         "hal/components/dk_sampler.c"],
             "flags": EXACT},
}

#: the LinuxCNC kinematics module's own file
LINUXCNC_MODULE_SOURCE = "linuxcnc/dk_lcnc_kins.c"
#: the flags the kinematics are compiled with, in the extension and in the module
CFLAGS = EXTENSIONS["_kins"]["flags"]
