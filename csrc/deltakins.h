/*
 * deltakins.h - the C interface of the deltakins kinematics core.
 *
 * Closed-form kinematics of a rotary DELTA robot in the minimal-parameter model of
 * Milutinovic et al. (Belgrade DELTA robot), for the nominal robot and for the exact
 * robot with per-chain geometric errors.  Pure C99: no globals, no allocation, no
 * Python; every function checks its arguments and reports per point.
 *
 * Conventions (base frame {B}: origin at the centre of the actuated joints, z up,
 * the platform below the base, chain i = 0, 1, 2 at gamma_i = 0, 120, 240 deg):
 *   b_i   actuated joint position, p_i platform joint position in {P} (parallel to {B})
 *   a_i   upper-arm direction = cos(theta_i) e1_i + sin(theta_i) e2_i; nominally
 *         e1_i = [cos g, sin g, 0] (outward), e2_i = [0, 0, 1]: theta > 0 raises the elbow
 *   chain constraint (seed eq. 14): |p + p_i - b_i - l1 a_i|^2 = l2^2
 *   tool point x_E = x_P, y_E = y_P, z_E = z_P - lE (seed eqs. 3-4)
 * Units: mm and degrees at this interface; Jacobians in mm per radian.
 *
 * Arrays are row-major, one point per row: xyz[3*k + c], theta[3*k + c].  Batch
 * functions return the number of points whose status is not DK_OK, or a negative
 * DK_BAD_ARGUMENT when the call itself is malformed (NULL model or array, n < 0,
 * unknown branch).  Where a status is not DK_OK the point's outputs are NaN.
 * Input and output arrays may be the same array; otherwise they must not overlap.
 */
#ifndef DELTAKINS_H
#define DELTAKINS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* Status of one point (low byte), with the chains involved in bits 8..10. */
#define DK_OK 0
#define DK_UNREACHABLE 1     /* a chain has no real solution: outside the workspace */
#define DK_NONFINITE 2       /* NaN or infinity in the input */
#define DK_SINGULAR 3        /* the quantity does not exist at a singular pose */
#define DK_BAD_ARGUMENT 4    /* NULL pointer, negative count, unknown branch */
#define DK_BAD_GEOMETRY 5    /* model parameters not finite, lengths not positive */
#define DK_OUT_OF_RANGE 6    /* |coordinate| > 1e75 mm or |angle| > 1e15 deg */
#define DK_CHAIN_SHIFT 8     /* status >> DK_CHAIN_SHIFT: bit i set = chain i */
#define DK_CODE_MASK 255

/* Branch selectors. */
#define DK_ELBOW_OUT 0       /* inverse: the seed's first solution (larger theta) */
#define DK_ELBOW_IN 1
#define DK_PLATFORM_BELOW 0  /* forward: platform below the plane of the elbows */
#define DK_PLATFORM_ABOVE 1

/* Pose classes (dk_singularity's kind): bit 0 inverse, bit 1 direct singular. */
#define DK_REGULAR 0
#define DK_INVERSE_SINGULAR 1
#define DK_DIRECT_SINGULAR 2
#define DK_COMBINED_SINGULAR 3

/* One chain as the user describes it: the exact model's parameters.  The nominal
   robot has base (R, 120 i deg, 0), no axis errors, no offset, platform
   (r, 120 i deg, 0). */
typedef struct dk_chain_params {
    double base_radius;     /* mm: distance of the actuated joint from the z axis */
    double base_angle;      /* deg: its azimuth gamma_i */
    double base_height;     /* mm: its z */
    double axis_yaw;        /* deg: joint axis turned about z, away from the tangent */
    double axis_tilt;       /* deg: joint axis turned about the chain's radial line */
    double theta_offset;    /* deg: joint zero error, true angle = commanded + offset */
    double l1;              /* mm: upper arm, actuated joint to elbow */
    double l2;              /* mm: forearm (parallelogram), elbow to platform joint */
    double platform_radius; /* mm: platform joint, distance from the platform centre */
    double platform_angle;  /* deg: its azimuth in {P} */
    double platform_height; /* mm: its z in {P} */
} dk_chain_params;

/* One chain as the kernels use it (derived by dk_model_init). */
typedef struct dk_chain {
    double base[3];   /* b_i, mm */
    double e1[3];     /* unit: upper-arm direction at theta = 0 */
    double e2[3];     /* unit: e1 x axis, the direction the elbow rises */
    double axis[3];   /* unit: the actuated joint axis */
    double joint[3];  /* p_i in {P}, mm */
    double l1, l2;    /* mm */
    double offset;    /* deg */
    double l1l1_l2l2; /* l1^2 - l2^2, mm^2 */
} dk_chain;

typedef struct dk_model {
    dk_chain chain[3];
    dk_chain_params params[3];
    double lE;        /* mm: tool length below the platform */
} dk_model;

/* The nominal chain i (0, 1, 2) of a robot with base radius R, platform radius r,
   upper arm l1, forearm l2.  Returns DK_OK or DK_BAD_ARGUMENT. */
int dk_chain_nominal(dk_chain_params *out, int i, double R, double r,
                     double l1, double l2);

/* Build a model from three chains and the tool length.  Returns DK_OK, or
   DK_BAD_GEOMETRY (the model is then left zeroed), or DK_BAD_ARGUMENT. */
int dk_model_init(dk_model *m, const dk_chain_params *params, double lE);

/* The nominal robot: dk_chain_nominal for each chain, then dk_model_init. */
int dk_model_nominal(dk_model *m, double R, double r, double l1, double l2, double lE);

/* Inverse kinematics: tool points (n x 3, mm) to joint angles (n x 3, deg, wrapped to
   (-180, 180]).  branch: DK_ELBOW_OUT or DK_ELBOW_IN.  status may be NULL. */
ptrdiff_t dk_inverse(const dk_model *m, ptrdiff_t n, const double *xyz, double *theta,
                     int32_t *status, int branch);

/* Forward kinematics: joint angles (n x 3, deg) to tool points (n x 3, mm).
   branch: DK_PLATFORM_BELOW or DK_PLATFORM_ABOVE: of the two intersections of the
   three spheres (mirror images in the plane of their centres, the elbows moved in by
   the platform joint offsets), the lower or the upper.  status may be NULL;
   DK_UNREACHABLE there means the angles cannot be assembled, DK_SINGULAR that the
   sphere centres are collinear. */
ptrdiff_t dk_forward(const dk_model *m, ptrdiff_t n, const double *theta, double *xyz,
                     int32_t *status, int branch);

/* One point each way, for callers with one pose at a time (a servo period).
   Return the point's status. */
int dk_inverse1(const dk_model *m, double x, double y, double z, double *theta3,
                int branch);
int dk_forward1(const dk_model *m, double t0, double t1, double t2, double *xyz3,
                int branch);

/* Jacobians at tool points (IK with the given elbow branch first).  With f_i the
   forearm vector (elbow to platform joint, mm) and a'_i = d a_i / d theta_i:
     Jx (n x 3 x 3): row i = f_i^T                          [mm]
     Jtheta (n x 3): diagonal, l1_i f_i . a'_i             [mm^2 / rad]
     J (n x 3 x 3) = Jx^-1 diag(Jtheta): xdot = J thetadot [mm / rad]
   so that Jx xdot = diag(Jtheta) thetadot.  Any output may be NULL.  Where Jx is
   singular (its determinant with unit rows below 1e-12, where J's entries would be
   rounding noise) J is NaN and the status DK_SINGULAR; Jx and Jtheta are still given. */
ptrdiff_t dk_jacobian(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                      double *J, double *Jx, double *Jtheta, int32_t *status);

/* Singularity analysis at tool points:
     det_x:     det of Jx with unit rows, in [-1, 1] (0: direct singular, the forearms
                parallel to one plane)
     det_theta: product of f_i^ . a'_i, in [-1, 1] (0: inverse singular, a forearm in
                line with its upper arm in the arm plane: a workspace boundary)
     cond:      2-norm condition number of J (inf at a singular pose)
     kind:      DK_REGULAR, DK_INVERSE_SINGULAR, DK_DIRECT_SINGULAR or
                DK_COMBINED_SINGULAR: |det_x| < tol, min_i |f_i^ . a'_i| < tol
   Any output may be NULL. */
ptrdiff_t dk_singularity(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                         double tol, double *det_x, double *det_theta, double *cond,
                         int32_t *kind, int32_t *status);

/* Passive joint angles at tool points, per chain (n x 3, deg):
     swing: the forearm's angle out of the arm plane (the plane normal to the actuated
            axis), positive towards the axis direction; the parallelogram's shear
     elbow: in the arm plane, the angle at the elbow from the upper arm (elbow to
            actuated joint) to the forearm, positive in the elbow-out assembly;
            +-180 with the arm stretched straight
   Either output may be NULL. */
ptrdiff_t dk_passive(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                     double *swing, double *elbow, int32_t *status);

/* The vectorised math the kernels use, exported so that it can be tested:
   atan2 in radians, and sine and cosine of an angle in degrees. */
ptrdiff_t dk_atan2_batch(ptrdiff_t n, const double *y, const double *x, double *out);
ptrdiff_t dk_sincosd_batch(ptrdiff_t n, const double *deg, double *s, double *c);

/* -- G-code: the interpreter's fast path (the interpreter itself is Python) ------- */

/* The modal state the fast path reads and updates (lengths in program units). */
typedef struct dk_gstate {
    double pos[6];         /* x y z a b c, program coordinates */
    double feed;           /* F, units per minute */
    int motion;            /* G code in tenths (0, 10, 20, 30, 800), -1 for none */
    int plane;             /* 170, 180, 190 */
    int absolute;          /* G90 (else G91) */
    int ijk_absolute;      /* G90.1 (else G91.1) */
    double arc_tolerance;  /* radius mismatch allowed, program units */
    unsigned axes_off;     /* bit (letter - 'a') of each axis the machine has not: a line
                              naming one is not plain (the interpreter refuses it) */
} dk_gstate;

#define DK_GCMD_FEED_RATE 1  /* v[0] */
#define DK_GCMD_TRAVERSE 2   /* v[0..5] */
#define DK_GCMD_FEED 3       /* v[0..5] */
#define DK_GCMD_ARC 4        /* first/second end, first/second centre, axis end, a b c */

typedef struct dk_gcmd {
    int kind;
    int line;      /* 0-based, counted from the first line of the call */
    int n;         /* N word, -1 for none */
    int rotation;  /* ARC: turns, + counter-clockwise */
    double v[9];
} dk_gcmd;

/* Interpret the plain motion lines (words G0-G3 X Y Z A B C I J K R F, optional N;
   nothing else) of text from *offset on, at most max_lines, stopping at the first line
   that is not plain or that would be an error: that line is the full interpreter's.
   Returns the number of lines done, with *offset after them, the commands in cmds and
   their number in *ncmds (max_cmds >= 2). */
ptrdiff_t dk_gcode_plain(dk_gstate *st, const char *text, ptrdiff_t len, ptrdiff_t *offset,
                         ptrdiff_t max_lines, dk_gcmd *cmds, ptrdiff_t max_cmds,
                         ptrdiff_t *ncmds);

/* The centre of an R-format arc, LinuxCNC's construction (both interpreters use this
   one, so they agree to the bit): DK_ARC_OK or why not. */
#define DK_ARC_OK 0
#define DK_ARC_SAME_POINT 1
#define DK_ARC_RADIUS_TOO_SMALL 2
#define DK_ARC_BAD_ARGUMENT 3
int dk_arc_center_r(int code, double s1, double s2, double e1, double e2, double radius,
                    double tolerance, double *c1, double *c2);

/* libm's hypot, as LinuxCNC uses it (Python's math.hypot rounds differently). */
double dk_hypot(double a, double b);

/* -- Planning: TOPP-RA passes (src/deltakins/planner/topp.py) --------------------- */

#define DK_TOPP_MAX_ROWS 64

/* Time-optimal x = (ds/dt)^2 on a grid s (n points, non-decreasing; a repeated point
   is a junction) under the rows a u + b x <= c (n x m, row-major) and x <= xmax, from
   x_start to x_end: lo/hi receive the controllable sets, x the profile.  Returns 0,
   -DK_BAD_ARGUMENT, or k > 0 when no admissible speed exists at grid point k - 1. */
ptrdiff_t dk_topp(ptrdiff_t n, const double *s, const double *a, const double *b,
                  const double *c, int m, const double *xmax, double x_start, double x_end,
                  double *lo, double *hi, double *x);

/* A short English description of a status code. */
const char *dk_status_message(int32_t status);

/* Software step generator: LinuxCNC's stepgen in position mode, step types 0
   (step/dir), 1 (up/down) and 2 (quadrature), each channel its own.
   The position is a DDS accumulator: 'accum' holds counts in fixed point with
   DK_STEPGEN_PICKOFF fraction bits and a half-count offset, so steps fall half-way
   between integer counts; every base period 'addval' is added and a step is made
   when bit DK_STEPGEN_PICKOFF toggles.  Timing parameters are in ns as the user sets
   them (rounded up to whole base periods by dk_stepgen_update_freq, which writes the
   rounded values back); the timers count base periods.  One deliberate difference
   from LinuxCNC: after the dir pin changes, the accumulator waits dirsetup before it
   may step (LinuxCNC can step in the period of the change when a reversal starts long
   after the last step, or soon after it when the reversal starts late in the
   dirhold+dirsetup window); otherwise the counts are LinuxCNC's.
   The step types (dk_stepgen_init_type) differ in the two output pins, 'step' and
   'dir' below: step/dir for type 0; up/down for type 1 (each step a steplen pulse on
   up when forward, on down when back); phase-A/phase-B for type 2 (the Gray code
   A B = 10, 11, 01, 00 forward, one state a step: state = counts mod 4, each lasting
   at least steplen).  Types 1 and 2 have no dirsetup and type 2 no stepspace (held at
   0); their dirhold is LinuxCNC's 'dirdelay': a step the other way comes at least
   steplen + dirdelay after the last step (0 allowed for type 2 only).  Without a
   dirsetup, types 1 and 2 are LinuxCNC's exactly. */
#define DK_STEPGEN_PICKOFF 28

typedef struct dk_stepgen_params {  /* the HAL parameters; in/out: clamped as LinuxCNC */
    double position_scale;   /* steps per unit; |scale| < 1e-20 is replaced by 1 */
    double maxvel;           /* units/s; 0 = only the step-rate ceiling; clamped to it */
    double maxaccel;         /* units/s^2; 0 = one servo period to full speed */
    uint32_t steplen;        /* ns, step high (type 2: a state); 0 is one base period */
    uint32_t stepspace;      /* ns, step low between steps (type 2: held at 0) */
    uint32_t dirsetup;       /* ns, dir change to step rising edge (types 1, 2: 0) */
    uint32_t dirhold;        /* ns, step fall to dir change (types 1, 2: dirdelay) */
} dk_stepgen_params;

typedef struct dk_stepgen {
    int64_t accum;           /* position in counts, fixed point (the 'rawcount') */
    int64_t addval;          /* accum increment per base period: the frequency */
    int64_t target_addval;   /* addval update_freq asks for */
    int64_t deltalim;        /* largest change of addval per base period (0: none) */
    double freq;             /* steps/s commanded (the 'frequency' parameter) */
    double old_pos_cmd;      /* previous position command, counts */
    int64_t base_period_ns;  /* make_pulses' period, as last seen */
    int64_t rounded_for_ns;  /* the base period the timing below was rounded for */
    uint32_t old_steplen, old_stepspace, old_dirsetup, old_dirhold; /* ns, last seen */
    int32_t step_len, step_space, dir_setup, dir_hold;              /* base periods */
    int32_t timer_step;      /* base periods until the step pin falls */
    int32_t timer_dir;       /* base periods until the dir pin may change */
    int32_t timer_reverse;   /* base periods until a step the other way is allowed */
    int32_t timer_setup;     /* base periods until a step after a dir change is allowed */
    int32_t hold_dds;        /* 1: accumulator frozen until timer_reverse runs out */
    int32_t curr_dir;        /* +1, -1, or 0 before the first move */
    int32_t enable;          /* the enable pin, copied in by the caller */
    int32_t rawcount;        /* accum >> PICKOFF, as s32 */
    int32_t step_type;       /* 0 step/dir, 1 up/down, 2 quadrature */
    int32_t state;           /* the quadrature state 0..3 (counts mod 4) */
    uint8_t step, dir;       /* the output pins: step/dir, up/down or phase-A/phase-B */
    /* set by the HAL functions (dk_stepgen_*_funct): the first value of this channel
       that could not be followed, and when; the stepgen then holds */
    int32_t fault;           /* DK_STEPGEN_FAULT_*: 0 none */
    double fault_value;
    int64_t fault_ns;
} dk_stepgen;

/* dk_stepgen.fault: what was not usable (non-finite, or a scale of |s| < 1e-20, which
   LinuxCNC replaces by 1 without a word). */
#define DK_STEPGEN_FAULT_NONE 0
#define DK_STEPGEN_FAULT_COMMAND 1   /* position-cmd */
#define DK_STEPGEN_FAULT_SCALE 2     /* position-scale */
#define DK_STEPGEN_FAULT_MAXVEL 3    /* maxvel */
#define DK_STEPGEN_FAULT_MAXACCEL 4  /* maxaccel */

/* A channel of step type 0, 1 or 2 at rest at count 0, with LinuxCNC's initial
   values for that type in *params (which may be NULL).  Returns DK_OK or
   -DK_BAD_ARGUMENT (sg NULL, another step type). */
int dk_stepgen_init_type(dk_stepgen *sg, dk_stepgen_params *params, int step_type);
/* dk_stepgen_init_type of step type 0. */
int dk_stepgen_init(dk_stepgen *sg, dk_stepgen_params *params);

/* Servo rate: round the timing parameters, clamp maxvel/maxaccel, and choose the
   frequency that follows position_cmd (units) with the limits.  servo_period_ns > 0.
   Returns DK_OK or -DK_BAD_ARGUMENT (NULL, bad period, a command, scale, maxvel or
   maxaccel that is not finite, step_type not 0-2), nothing changed. */
int dk_stepgen_update_freq(dk_stepgen *sg, dk_stepgen_params *params, double position_cmd,
                           int enable, int64_t servo_period_ns);

/* Base rate: n_base_periods periods of base_period_ns for n_channels channels; the
   two output pins (step and dir, up and down, or phase-A and phase-B) of period k,
   channel c go to out_step/out_dir[k * n_channels + c] (either may be NULL).  Returns
   DK_OK or -DK_BAD_ARGUMENT (a channel's step_type not 0-2: nothing is run). */
int dk_stepgen_make_pulses(dk_stepgen *channels, ptrdiff_t n_channels,
                           ptrdiff_t n_base_periods, int64_t base_period_ns,
                           uint8_t *out_step, uint8_t *out_dir);

/* The position now: counts (s32) and position_fb = counts / scale (without the
   half-count offset).  *params' scale is validated as update_freq does.  Outputs may
   be NULL.  Returns DK_OK or -DK_BAD_ARGUMENT. */
int dk_stepgen_capture_position(const dk_stepgen *sg, dk_stepgen_params *params,
                                int32_t *counts, double *position_fb);

/* -- the HAL: functions on pins in C memory, run by threads ----------------------

   As in LinuxCNC, a component's pins are pointers: a pin on a signal points at the
   signal's value, an unlinked pin at its own (src/deltakins/hal/core.py repoints
   them on link and unlink).  A HAL function is (funct, arg): it reads and writes
   through the pointers in *arg.  Bit pins are _Bool, float pins double. */
typedef int (*dk_hal_funct)(void *arg, int64_t now_ns, int64_t period_ns);

typedef struct dk_hal_call {
    dk_hal_funct funct;
    void *arg;
} dk_hal_call;

/* n_ticks ticks of a thread: tick t at first_ns + t * period_ns calls every function
   of calls[] in order.  Returns DK_OK, -DK_BAD_ARGUMENT for a malformed call, or the
   first negative status a function returned, with *failed = t * n_calls + c of that
   call (the ticks before it, and the calls before it in its tick, have run). */
int dk_hal_run(const dk_hal_call *calls, ptrdiff_t n_calls, ptrdiff_t n_ticks,
               int64_t first_ns, int64_t period_ns, ptrdiff_t *failed);
/* The same, the first tick starting at calls[first_call] (0 <= first_call < n_calls,
   or 0 without calls): to resume a tick after the failed call's cause was fixed
   (a block loaded, a log emptied) without running the calls before it again.
   dk_hal_run is dk_hal_run_from with first_call 0. */
int dk_hal_run_from(const dk_hal_call *calls, ptrdiff_t n_calls, ptrdiff_t n_ticks,
                    ptrdiff_t first_call, int64_t first_ns, int64_t period_ns,
                    ptrdiff_t *failed);

/* Threads of C functions run together, as the HAL's simulated time runs them: every
   tick due by end_ns in time order, at a shared instant the thread of lower index
   first (the caller orders them fastest first).  A thread's next_ns is its next
   tick's time and ticks its count, both updated.  On the first call that fails, the
   run stops with *failed_thread, *failed_call; that tick stays due (next_ns, ticks
   unchanged, the calls before the failed one have run), and when its cause is fixed
   the run goes on with resume_thread, resume_call = those two (-1: a fresh start).
   Returns DK_OK, -DK_BAD_ARGUMENT, or the failed call's status. */
typedef struct dk_hal_thread {
    const dk_hal_call *calls;
    ptrdiff_t n_calls;
    int64_t period_ns;
    int64_t next_ns;
    int64_t ticks;
} dk_hal_thread;

int dk_hal_run_threads(dk_hal_thread *threads, ptrdiff_t n_threads, int64_t end_ns,
                       ptrdiff_t resume_thread, ptrdiff_t resume_call,
                       ptrdiff_t *failed_thread, ptrdiff_t *failed_call);

/* A probe: a HAL function that only notes when it ran, (now_ns, tag) pairs in a log
   that probes may share; it fails (-DK_BAD_ARGUMENT) when the log is full.  What the
   order of ticks and threads is checked with. */
typedef struct dk_hal_probe_log {
    int64_t *entries;         /* 2 * capacity */
    ptrdiff_t len, capacity;
} dk_hal_probe_log;

typedef struct dk_hal_probe {
    dk_hal_probe_log *log;
    int64_t tag;
} dk_hal_probe;

int dk_hal_probe_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* LinuxCNC's logic gates as HAL functions (and2, or2, xor2: out from in0 and in1;
   not: out = !in0), so that a servo thread with a gate in it still runs all in C. */
#define DK_LOGIC_AND2 0
#define DK_LOGIC_OR2 1
#define DK_LOGIC_XOR2 2
#define DK_LOGIC_NOT 3

typedef struct dk_logic {
    int32_t op;              /* DK_LOGIC_* */
    _Bool *in0;
    _Bool *in1;              /* unused by not (may be NULL) */
    _Bool *out;
} dk_logic;

/* Returns DK_OK, or -DK_BAD_ARGUMENT (NULL arg or pin, an unknown op). */
int dk_logic_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* A part sensor on a conveyor, in simulated time: part k (k = 0, 1, ...) is due at
   first + k * interval seconds of HAL time (only part 0 when interval is 0; at most
   max_parts parts when it is > 0) and arrives at the first tick at or after that
   with the sensor free and enable TRUE (parts queue behind the one at the sensor).
   A part leaves on a rising edge of pick (the gripper took it) or, when hold > 0,
   hold seconds after it came (it went by).  A part stays at least one tick and the
   sensor is free at least one tick between two parts, so that every part is an edge.
   out is TRUE while a part is there; parts, picked and missed count them.  first,
   interval and hold must be finite and >= 0, max_parts >= 0: otherwise nothing
   changes and fault is set (DK_PARTSENSOR_BAD_PARAMS) until they are. */
#define DK_PARTSENSOR_BAD_PARAMS 1

typedef struct dk_partsensor {
    /* pins */
    _Bool *out;
    _Bool *pick;             /* in */
    _Bool *enable;           /* in */
    int32_t *parts;
    int32_t *picked;
    int32_t *missed;
    /* parameters */
    double first, interval, hold;  /* s */
    int32_t max_parts;       /* 0: no limit */
    /* state */
    int64_t arrived;         /* parts that came (the next due is part 'arrived') */
    int64_t n_picked, n_missed;
    int64_t arrived_ns;      /* when the part at the sensor came */
    _Bool present, last_pick;
    int32_t fault;           /* 0 or DK_PARTSENSOR_BAD_PARAMS */
} dk_partsensor;

/* Returns DK_OK, or -DK_BAD_ARGUMENT (NULL arg or pin). */
int dk_partsensor_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* stepgen as HAL functions: one call runs every channel. */
typedef struct dk_stepgen_pins {
    _Bool *enable;
    double *position_cmd;
    double *position_fb;
    int32_t *counts;
    _Bool *step;             /* the two output pins, as LinuxCNC's phase[0] and [1]: */
    _Bool *dir;              /* step/dir, up/down or phase-A/phase-B by the step type */
} dk_stepgen_pins;

typedef struct dk_stepgen_hal {
    ptrdiff_t n_channels;
    dk_stepgen *channels;
    dk_stepgen_params *params;
    dk_stepgen_pins *pins;
} dk_stepgen_hal;

/* stepgen.make-pulses (base thread), stepgen.update-freq and stepgen.capture-position
   (servo thread), arg a dk_stepgen_hal.  A value a channel cannot follow (update-freq:
   a position-cmd, position-scale, maxvel or maxaccel that is not finite, or a scale
   of |s| < 1e-20; capture-position: such a scale) is a fault: it is recorded in that
   channel (fault, fault_value, fault_ns = now_ns: the first only), and from then on
   every channel of the stepgen holds: no more steps (the frequency is 0 at once, a
   pulse under way ends as timed), position-fb and counts still follow the steps
   made.  A scale that is not finite leaves position-fb as it was. */
int dk_stepgen_make_pulses_funct(void *arg, int64_t now_ns, int64_t period_ns);
int dk_stepgen_update_freq_funct(void *arg, int64_t now_ns, int64_t period_ns);
int dk_stepgen_capture_position_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* -- hal_parport: the emulated port and its HAL functions ------------------------------

   The two output registers as one 16-bit word: bit b of the data register (base+0)
   is bit b, bit b of the control register (base+2) is bit 8 + b.  Connector pins
   are numbered 1..17 (index pin - 1 in the arrays). */
#define DK_PARPORT_DATA 1     /* 'registers' bits: the register has output pins */
#define DK_PARPORT_CONTROL 2
#define DK_PARPORT_LINES 12   /* word bits 0-7 data, 8-11 control */
#define DK_PARPORT_PINS 17

typedef struct dk_parport {
    int64_t base;             /* the port's address */
    uint32_t registers;       /* DK_PARPORT_* bits: the registers written */
    uint32_t hw_flip;         /* word bits the hardware inverts (control pins 1, 14, 17) */
    _Bool *out[DK_PARPORT_LINES];       /* pin-NN-out per word bit; NULL: not an output */
    _Bool invert[DK_PARPORT_LINES];     /* pin-NN-out-invert */
    _Bool reset[DK_PARPORT_LINES];      /* pin-NN-out-reset */
    uint32_t reset_time;      /* ns after write that reset writes */
    _Bool *in[DK_PARPORT_PINS];         /* pin-NN-in; NULL: not an input */
    _Bool *in_not[DK_PARPORT_PINS];     /* pin-NN-in-not */
    _Bool levels[DK_PARPORT_PINS];      /* the levels driven into the connector's inputs */
    uint8_t data, control;    /* the registers */
    uint8_t written;          /* DK_PARPORT_* bits: registers written at least once */
    _Bool wrote;              /* write has run: last_write_ns is valid */
    int64_t last_write_ns;
    int64_t write_count;      /* every register write */
    /* (time ns, address, value) of every write that changes its register (or is its
       first): what the lines do.  The owner empties it; a function that could
       overflow it fails (-DK_BAD_ARGUMENT) before writing anything. */
    int64_t *log;
    ptrdiff_t log_len, log_capacity;  /* in triples */
    /* what is behind the connector (a stepper driver model): called after every write
       that changed a line, with the time and the levels of the output lines on the
       wire (the word's bits, after the invert parameters and the hardware's
       inversions); NULL: nothing */
    void (*on_change)(void *arg, int64_t time_ns, uint32_t wire);
    void *on_change_arg;
} dk_parport;

/* parport.N.read (inputs to their pins), parport.N.write (the out pins, inverted as
   asked, to the registers at now_ns) and parport.N.reset (reset_time after the last
   write, the -reset lines back to their HAL 'false'), arg a dk_parport. */
int dk_parport_read_funct(void *arg, int64_t now_ns, int64_t period_ns);
int dk_parport_write_funct(void *arg, int64_t now_ns, int64_t period_ns);
int dk_parport_reset_funct(void *arg, int64_t now_ns, int64_t period_ns);
/* One register write (offset 0 or 2), logged as the functions' are.  Returns DK_OK or
   -DK_BAD_ARGUMENT (bad offset, full log). */
int dk_parport_store(dk_parport *port, int64_t time_ns, int offset, uint32_t value);

/* -- a stepper driver behind the port (csrc/dk_driver.c) -------------------------------

   Per motor: the step and dir lines it is wired to (connector pins), the driver's
   timing limits from its datasheet (ns), its steps per unit.  It counts a (micro)step
   on every rising edge of step, in the direction of dir at that instant (dir high on
   the wire is the negative direction, as stepgen drives it, unless dir_invert), and
   counts every edge that breaks a limit: a step high or low shorter than min_high /
   min_low, a rising step less than dir_setup after a dir change, a dir change less
   than dir_hold after a rising step.  Such a step may be missed or go the wrong way
   on real hardware: here it is counted and flagged. */
typedef struct dk_driver_pins {
    int32_t *counts;          /* steps counted (s32, wraps as LinuxCNC's counts do) */
    double *position_fb;      /* counts / scale */
    int32_t *violations;      /* every timing violation so far */
} dk_driver_pins;

typedef struct dk_driver {
    uint32_t step_pin, dir_pin;          /* connector pins (1-17; outputs of the port) */
    _Bool dir_invert;
    double scale;                        /* steps per unit; 0 is taken as 1 */
    uint32_t min_high, min_low, dir_setup, dir_hold;  /* ns */
    /* state */
    _Bool step, dir;                     /* the line levels seen last */
    _Bool seen_rise, seen_fall, seen_dir;
    int64_t t_rise, t_fall, t_dir;       /* ns: the last edges */
    int64_t count;
    int64_t min_interval;                /* ns between two rising steps, the least seen (0: none) */
    int32_t short_high, short_low, setup_violations, hold_violations;
    double peak_rate;                    /* steps/s: 1e9 / min_interval */
} dk_driver;

typedef struct dk_driver_bank {
    ptrdiff_t n_drivers;
    dk_driver *drivers;
    dk_driver_pins *pins;
    int32_t bad_pins;                    /* changes seen while a driver's pins were not output lines */
} dk_driver_bank;

/* The port's on_change hook: arg a dk_driver_bank. */
void dk_driver_on_change(void *arg, int64_t time_ns, uint32_t wire);
/* A driver at rest with the DRV8825's limits (1900 ns high and low, 650 ns set-up and
   hold), scale 1.  Returns DK_OK or -DK_BAD_ARGUMENT. */
int dk_driver_init(dk_driver *driver);
/* The bit of a connector pin in the port's output word, or -1 when it is not one of
   the output lines (data pins 2-9, control pins 1, 14, 16, 17). */
int dk_parport_line_bit(uint32_t pin);

/* cdef-end */

#ifdef __cplusplus
}
#endif

#endif /* DELTAKINS_H */
