/*
 * dk_topp.h - the planner's time-optimal passes (TOPP-RA: reachability backwards,
 * the greedy profile forwards) over a grid of path positions.
 */
#ifndef DK_TOPP_H
#define DK_TOPP_H

#include <stddef.h>
#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

#define DK_TOPP_MAX_ROWS 64

/* Time-optimal x = (ds/dt)^2 on a grid s (n points, non-decreasing; a repeated point
   is a junction) under the rows a u + b x <= c (n x m, row-major) and x <= xmax, from
   x_start to x_end: lo/hi receive the controllable sets, x the profile.  Returns 0,
   -DK_BAD_ARGUMENT, or k > 0 when no admissible speed exists at grid point k - 1. */
ptrdiff_t dk_topp(ptrdiff_t n, const double *s, const double *a, const double *b,
                  const double *c, int m, const double *xmax, double x_start, double x_end,
                  double *lo, double *hi, double *x);

/* cdef-end */

#endif /* DK_TOPP_H */
