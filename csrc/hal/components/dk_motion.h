/*
 * dk_motion.h - the motion module's servo-rate function (LinuxCNC's motmod, fed by the
 * planner's trajectory) in C: src/deltakins/hal/motion.py holds the pins and feeds it
 * the trajectory block by block.
 *
 * What the function does each servo tick, in this order (the Python motion module did
 * the same, and these results are bit for bit its):
 *   1. every joint: amp-enable-out = the machine enabled (motion.enable TRUE, the
 *      E-stop input TRUE where there is one, no misc error); f-error = motor-pos-cmd -
 *      motor-pos-fb (the command of the previous tick against the feedback now); the
 *      largest |f-error| so far; with the limits checked and the program not over,
 *      f-error-lim = max(MIN_FERROR, FERROR * |commanded velocity| / MAX_VELOCITY)
 *      (FERROR when MAX_VELOCITY <= 0), and beyond it f-errored and the program
 *      aborts (the last joint over its limit in that tick is the one reported);
 *      with the program not over, a motor-pos-fb that is not finite (NaN, inf) aborts
 *      it whether or not the limits are checked, and in place of a following error
 *      of the same tick (the first such joint is the one reported: NaN compares
 *      false with any limit, so no limit would ever catch it);
 *   2. over (ended, aborted): nothing more;  motion.enable false, the E-stop input
 *      (iocontrol.0.emc-enable-in, where there is one) false or a
 *      motion.misc-error-NN input true: the program aborts, current-vel 0, the
 *      joints hold;  no sample and no event left and the caller has said the
 *      program ended: done, in-position, current-vel 0;
 *   3. a sample with a value that is not finite (its time, its point's n_axes
 *      values, or joints 0-2) aborts the program before any of it reaches a pin or
 *      the trace; else the next sample: joints 0-2 from the sample's joints, joint n
 *      of 3 and after from the point's coordinate n (the extra axes a b c u v w in
 *      order, as rotarydeltakins passes them through), 0 for a joint beyond them; the commanded velocities (value - previous
 *      command) / dt and current-vel = |point - last point| (x y z, as Python's
 *      math.dist computes it) / dt when time moved on since the last sample;
 *      axis.*.pos-cmd, program-line; in-position false; one trace row.
 *   4. the events (outputs, the spindle, waits...: the caller applies them) take
 *      effect at the first sample whose planned time is at or after theirs: before
 *      that sample is commanded, the function returns -DK_MOTION_EVENT (with no
 *      sample left, as soon as one is pending); the caller applies the events due
 *      and runs the tick again;
 *   5. a wait (M66, started by the caller) holds the program at a stop: each tick
 *      the input's condition is checked (L0 immediate; L1 rise, L2 fall: the other
 *      level seen first, then this one; L3 high; L4 low) and then the timeout (the
 *      time held so far, whole periods, against timeout_ns); until either, the
 *      joints hold, current-vel 0, in-position TRUE, and a trace row per period at
 *      the tick's time; every later planned time is shifted by the time held
 *      (shift), so the trajectory goes on where it stopped.  A wait that would hold
 *      past time_limit_ns (the HAL's time limit) aborts the program.
 * Pins are pointers, as a C HAL component's are (see dk_hal_funct in hal/dk_hal.h).
 */
#ifndef DK_MOTION_H
#define DK_MOTION_H

#include "hal/dk_hal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* dk_motion_funct's statuses besides DK_OK and -DK_BAD_ARGUMENT, returned negated
   before the tick has changed anything: the caller fixes the cause and runs the same
   tick again. */
#define DK_MOTION_STARVED 16     /* a sample is needed and the block has none left:
                                    load the next block (or set 'ended') */
#define DK_MOTION_TRACE_FULL 17  /* a row is to be recorded and the trace is full:
                                    empty it (trace_len = 0) */
#define DK_MOTION_EVENT 18       /* an event is due before the next sample (with no
                                    sample left: an event is pending): apply the due
                                    events (event_time is when they take effect) */

/* Why the program stopped early (dk_motion.abort). */
#define DK_MOTION_RUNNING 0        /* not aborted (running, or ended normally) */
#define DK_MOTION_ENABLE_LOST 1    /* motion.enable went false */
#define DK_MOTION_FERROR 2         /* a joint's following error beyond its limit */
#define DK_MOTION_NONFINITE_FB 3   /* a joint's motor-pos-fb not finite (NaN, inf) */
#define DK_MOTION_BAD_SAMPLE 4     /* a sample of the trajectory not finite */
#define DK_MOTION_BAD_EVENT 5      /* an event motion cannot apply (set by the caller) */
#define DK_MOTION_WAIT_LIMIT 6     /* a wait held the program up to the time limit */
#define DK_MOTION_ESTOP 7          /* the E-stop input (iocontrol.0.emc-enable-in) false */
#define DK_MOTION_MISC_ERROR 8     /* a motion.misc-error-NN input true (abort_joint: N) */
#define DK_MOTION_BAD_INPUT 9      /* an analog input a wait read is not finite
                                      (abort_joint: its number, abort_value: it) */

/* How a wait ends (dk_motion_wait.mode: M66's L word). */
#define DK_MOTION_WAIT_IMMEDIATE 0
#define DK_MOTION_WAIT_RISE 1
#define DK_MOTION_WAIT_FALL 2
#define DK_MOTION_WAIT_HIGH 3
#define DK_MOTION_WAIT_LOW 4
#define DK_MOTION_NO_TIMEOUT -1    /* dk_motion_wait.timeout_ns: none */

/* dk_motion.abort_joint of DK_MOTION_BAD_SAMPLE: the sample's value that is not
   finite, 0 to n_axes - 1 the point's x y z a ..., then n_axes + 0-2 joints 0-2, or
   this for its time. */
#define DK_MOTION_SAMPLE_TIME -1

/* A point's coordinates at most (x y z a b c u v w) and at least (x y z a); the trace's
   cmd and fb rows have n_axes columns, joints 0 to n_axes - 1 (NaN for one not there). */
#define DK_MOTION_AXES 9
#define DK_MOTION_MIN_AXES 4

typedef struct dk_motion_joint {
    /* pins (joint.N.*) */
    _Bool *amp_enable_out;
    double *pos_cmd;
    double *motor_pos_cmd;
    double *motor_pos_fb;    /* in */
    double *f_error;
    double *f_error_lim;
    _Bool *f_errored;
    /* the INI's following-error limits (deg, deg, deg/s); used with check_ferror */
    double ferror, min_ferror, max_velocity;
    /* state */
    double vel_cmd;          /* deg/s: of the last command (0 until time has moved) */
    double max_ferror;       /* deg: the largest |f-error| so far */
} dk_motion_joint;

/* The wait in progress (M66): on digital input (or analog input, analog) index,
   until mode's condition or timeout_ns (DK_MOTION_NO_TIMEOUT or >= 0) of holding. */
typedef struct dk_motion_wait {
    _Bool active;            /* set by the caller to start it; 0 once it is over */
    _Bool analog;
    int32_t mode;            /* DK_MOTION_WAIT_* (an analog input: IMMEDIATE only) */
    ptrdiff_t index;
    int64_t timeout_ns;
    int64_t held_ns;         /* ns held so far (the caller starts it at 0) */
    _Bool armed;             /* RISE, FALL: the level before the edge has been seen */
    _Bool timed_out;         /* once over: it ended on its timeout */
    double result;           /* once over: the input's value then (0/1, the analog
                                value), or -1 on the timeout (LinuxCNC's #5399) */
} dk_motion_wait;

typedef struct dk_motion {
    ptrdiff_t n_joints;
    dk_motion_joint *joints;
    ptrdiff_t n_axes;              /* the points' width, DK_MOTION_MIN_AXES..DK_MOTION_AXES */
    /* pins */
    double *axis[DK_MOTION_AXES];  /* axis.x/y/z/a/.../w.pos-cmd (the first n_axes) */
    int32_t *program_line;         /* motion.program-line */
    double *current_vel;           /* motion.current-vel */
    _Bool *in_position;            /* motion.in-position */
    _Bool *enable;                 /* motion.enable (in) */
    _Bool check_ferror;            /* the joints' following-error limits apply */
    /* inputs (pins, in): motion.digital-in-NN, motion.analog-in-NN,
       motion.misc-error-NN; estop: the slot of iocontrol.0.emc-enable-in's pin (a
       pin of another component), or NULL for none */
    ptrdiff_t n_din, n_ain, n_misc;
    _Bool **din;
    double **ain;
    _Bool **misc;
    _Bool **estop;
    /* the current block (arrays the caller owns and keeps alive): sample k is at
       time t[k] (s), point points[n_axes k ..] (x y z mm, then a ...), joints
       joint_samples[3k..3k+2] (deg), from program line lines[k]; next_sample is the
       one the next tick commands */
    ptrdiff_t n_samples, next_sample;
    const double *t;
    const double *points;
    const double *joint_samples;
    const int32_t *lines;
    _Bool ended;                   /* set by the caller: there is no block after this one */
    /* events: the caller's, pending; next_event the planned time of the first */
    _Bool has_event;
    double next_event;
    double event_time;             /* with -DK_MOTION_EVENT: the time the due events
                                      take effect (the sample's, or the tick's) */
    dk_motion_wait wait;
    int64_t waits;                 /* waits over */
    int64_t last_wait_ns;          /* ns the last wait over held */
    int64_t held_ns;               /* ns every wait held, in all */
    double shift;                  /* s: held_ns * 1e-9, added to every planned time */
    int64_t time_limit_ns;         /* a wait is not held past this HAL time (INT64_MAX:
                                      no limit) */
    /* state */
    double time;                   /* s: the time of the last sample commanded */
    double last[DK_MOTION_AXES];   /* the last point commanded, when has_last */
    _Bool has_last;
    _Bool done;                    /* the program is over (ended or aborted) */
    int32_t abort;                 /* DK_MOTION_RUNNING or why it aborted */
    ptrdiff_t abort_joint;         /* _FERROR, _NONFINITE_FB: the joint; _BAD_SAMPLE:
                                      the value's column (DK_MOTION_SAMPLE_TIME, 0-6);
                                      _MISC_ERROR, _BAD_INPUT: the input */
    double abort_ferror, abort_limit;  /* _FERROR: the joint's f-error and limit */
    double abort_value;            /* _NONFINITE_FB, _BAD_SAMPLE, _BAD_INPUT: the value */
    double abort_sample_time;      /* _BAD_SAMPLE: the sample's time (s) */
    int32_t abort_line;            /* _BAD_SAMPLE: the sample's program line */
    double abort_time;             /* s: 'time' when it aborted */
    /* the trace: a row per tick that commanded a sample, as the pins are at the end
       of the tick: time, joint.N.pos-cmd and joint.N.motor-pos-fb (N = 0 to
       n_axes - 1), axis.*.pos-cmd, program-line.  Row r is trace_t[r],
       trace_cmd[n_axes r ..], trace_fb[n_axes r ..], trace_point[n_axes r ..],
       trace_line[r]; the caller empties it. */
    _Bool record;                  /* 0: no trace (the arrays may then be NULL) */
    ptrdiff_t trace_len, trace_capacity;  /* rows */
    double *trace_t;
    double *trace_cmd;
    double *trace_fb;
    double *trace_point;
    int32_t *trace_line;
} dk_motion;

/* motion-controller, arg a dk_motion.  The trajectory has its own clock (the samples'
   times, shifted by the waits); period_ns is what a tick of a wait holds, now_ns is
   checked against time_limit_ns.  Returns DK_OK, -DK_MOTION_STARVED,
   -DK_MOTION_TRACE_FULL or -DK_MOTION_EVENT (fix and call again: nothing was changed
   but, where a wait ended in this tick, the wait's end), or -DK_BAD_ARGUMENT (NULL
   arg or pin, a count out of range, a block or trace array missing, a trace with no
   room at all, a wait on an input that is not there, period_ns <= 0). */
int dk_motion_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* The distance between two points of n coordinates as Python's math.dist computes it
   (CPython 3.11's vector_norm: scaled, exactly squared, compensated sum, corrected
   square root), so that current-vel is what the Python motion module gave, to the
   bit.  Returns DK_OK or -DK_BAD_ARGUMENT (NULL pointer, n < 0). */
int dk_motion_dist(ptrdiff_t n, const double *p, const double *q, double *out);

/* cdef-end */

#ifdef __cplusplus
}
#endif

#endif /* DK_MOTION_H */
