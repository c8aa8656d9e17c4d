/*
 * dk_check.h - what the check needs at the tool points of a move, in one call: the
 * inverse kinematics, the passive joints' extremes, the conditioning and the robot's
 * bodies as segments (for dk_obstacle), where the check made four calls (and as many
 * passes through Python) for them.
 *
 * The figures are those of the kinematics' own functions (dk_inverse, dk_passive,
 * dk_singularity, through dk_pose_figures, which solves each pose once for all three:
 * a block of points at a time on the stack), so the check's messages are theirs to
 * the digit.
 */
#ifndef DK_CHECK_H
#define DK_CHECK_H

#include <stddef.h>
#include <stdint.h>

#include "kins/dk_kins.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

#define DK_CHECK_BODIES 7   /* the tool, then per chain the upper arm and the forearm */

/* At n tool points (n x 3, mm), elbow branch `branch`:
     theta (n x 3, deg) and status (n): dk_inverse's
     swing (n): the largest |swing| of the three chains; elbow_lo, elbow_hi (n): the
       smallest and largest elbow angle (deg, dk_passive's)
     cond (n): the condition number of J (dk_singularity's), or NULL: not computed
     starts, ends (n x DK_CHECK_BODIES x 3, mm): the bodies as segments: the tool
       (tool point to the platform's centre, lE above it), then per chain the upper
       arm (actuated joint to elbow) and the forearm (elbow to platform joint)
   Where status is not DK_OK every output of the point but status is NaN.  Returns
   the number of such points, or -DK_BAD_ARGUMENT. */
ptrdiff_t dk_check_points(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                          double *theta, int32_t *status, double *swing, double *elbow_lo,
                          double *elbow_hi, double *cond, double *starts, double *ends);

/* cdef-end */

#endif /* DK_CHECK_H */
