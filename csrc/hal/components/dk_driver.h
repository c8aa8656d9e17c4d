/*
 * dk_driver.h - a stepper driver behind the port: counts the steps it is sent and
 * flags every edge that breaks its timing.
 */
#ifndef DK_DRIVER_H
#define DK_DRIVER_H

#include "hal/dk_hal.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* -- a stepper driver behind the port (csrc/hal/components/dk_driver.c) -------------------------------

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
    int32_t step_bit, dir_bit;           /* the pins' bits in the port's word (-1: not
                                            an output line), as the bank last planned */
} dk_driver;

typedef struct dk_driver_bank {
    ptrdiff_t n_drivers;
    dk_driver *drivers;
    dk_driver_pins *pins;
    int32_t bad_pins;                    /* changes seen while a driver's pins were not output lines */
    /* the drivers' step_bit and dir_bit are those of their step_pin and dir_pin: the
       port calls on_change at every line change, the pins change only by setp, so
       on_change works the bits out again only when this is 0, which whoever changes
       a step_pin or dir_pin sets (src/deltakins/targets/stepper/stepdriver.py does on every setp
       of the drivers' parameters; a zeroed bank starts unplanned) */
    _Bool planned;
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

#endif /* DK_DRIVER_H */
