/*
 * dk_stepgen.h - LinuxCNC's stepgen: the step generator and its HAL functions.
 */
#ifndef DK_STEPGEN_H
#define DK_STEPGEN_H

#include "hal/dk_hal.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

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
    /* make-pulses has checked n_channels, channels, pins and the pins it uses (enable,
       step, dir): it runs every base period, they change only when the HAL is wired,
       so it checks them again only when this is 0, which whoever changes them sets
       (src/deltakins/hal/stepgen.py does on every link and unlink of its pins; a
       zeroed struct starts unchecked) */
    _Bool pulse_pins_checked;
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
/* make-pulses' quiet ticks (dk_hal_quiet, dk_hal_pass): every channel has no step
   pulse or reversal under way, no direction to change and its output pins as they
   will stay, and its accumulator is short of the next step (a channel at rest or
   disabled: any number of ticks); passing them adds the increments (ramping addval to
   its target as each tick would) and counts down the direction's hold and reversal
   timers a step left running. */
ptrdiff_t dk_stepgen_make_pulses_quiet(void *arg, int64_t now_ns, int64_t period_ns,
                                       ptrdiff_t most);
void dk_stepgen_make_pulses_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n);

/* cdef-end */

#endif /* DK_STEPGEN_H */
