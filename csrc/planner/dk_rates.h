/*
 * dk_rates.h - the joint rates of planned servo samples, by finite differences: the
 * worst speed and acceleration against their limits, in one pass (what the check
 * verifies of every planned block).
 */
#ifndef DK_RATES_H
#define DK_RATES_H

#include <stddef.h>
#include <stdint.h>
#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

#define DK_RATES_MAX_COLUMNS 16

/* The worst of one rate: excess = |rate| / limit - margin (the first largest, in
   sample then column order; -inf where there is no rate), the sample the rate ends at
   (a speed: the later of its two samples; an acceleration: its first speed's), the
   column, |rate|.  A rate that is not finite has an infinite excess. */
typedef struct dk_rate_worst {
    double excess;
    double value;
    ptrdiff_t sample;
    int32_t column;
} dk_rate_worst;

/* n samples: times t (s), values th (n x w, row-major, w <= DK_RATES_MAX_COLUMNS), the
   limits vmax, amax (w each, > 0, inf for none).  Two samples less than 1e-12 s apart
   are one: no speed between them.  The speeds are the differences of consecutive
   samples over their interval; the accelerations those of consecutive speeds over the
   later one's interval, where there are more than two speeds, leaving out the first
   skip_first and the last skip_last.  Returns 0 or -DK_BAD_ARGUMENT. */
ptrdiff_t dk_rates_worst(ptrdiff_t n, const double *t, const double *th, int w,
                         const double *vmax, const double *amax, double v_margin,
                         double a_margin, int skip_first, int skip_last,
                         dk_rate_worst *speed, dk_rate_worst *accel);

/* cdef-end */

#endif /* DK_RATES_H */
