/*
 * dk_trace.h - a run's trace, a chunk of rows at a time (deltakins.trace): how far
 * its rows are finite, and the summary's figures over them.
 */
#ifndef DK_TRACE_H
#define DK_TRACE_H

#include <stddef.h>
#include <stdint.h>

#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* n rows of motion's trace: t (n), cmd and fb (n, wc: the joints), pts (n, wp: the
   points), fb_xyz (n, 3: the tool through the forward kinematics of fb), row-major.
   Returns k, the rows before the first whose cmd and fb columns 0-2, pts columns
   0..width-1 or fb_xyz are not all finite (n where every row is); over those k rows
   (none when k is 0):
   - *max_err becomes the larger of itself and the largest |fb_xyz - pts[:, :3]|,
     sqrt((dx*dx + dy*dy) + dz*dz), as numpy's norm rounds it;
   - peak[c], c < width, the larger (fmax) of itself and the largest
     |cmd[i, c] - cmd[i-1, c]| / (t[i] - t[i-1]) where t[i] - t[i-1] > 1e-12, the
     first row following the row (*prev_t, prev_cmd) where *has_prev is nonzero; a
     column with a NaN among them keeps its peak (numpy's max, then fmax);
   - *has_prev, *prev_t and prev_cmd (wc) become the last row's, for the next chunk.
   -DK_BAD_ARGUMENT: n < 0, width < 3 or beyond wc or wp, wc < 3, a NULL array. */
ptrdiff_t dk_trace_chunk(ptrdiff_t n, ptrdiff_t wc, ptrdiff_t wp, ptrdiff_t width,
                         const double *t, const double *cmd, const double *fb,
                         const double *pts, const double *fb_xyz, int32_t *has_prev,
                         double *prev_t, double *prev_cmd, double *max_err, double *peak);

/* cdef-end */

#endif
