/*
 * dk_obstacle.h - whether straight segments come within a margin of an obstacle: the
 * check's collision test of the robot's bodies (the tool, the upper arms, the
 * forearms, each a segment) against a config's [OBSTACLE_n] boxes and cylinders.
 *
 * Exact for the whole segment, not samples along it (a thin table cannot slip between
 * two samples).  The obstacle grown by the margin is the box with its sides moved out
 * by it, the cylinder with its radius and both ends grown by it: a little more than
 * the true clearance at a box's edges and corners, never less.
 *
 * A box by the slab method: per axis the parameters t at which a + t (b - a) enters
 * and leaves [lo - margin, hi + margin] (a segment parallel to the slab is inside it
 * everywhere or nowhere); it hits where the latest entry is no later than the earliest
 * exit, within 0 <= t <= 1.  A cylinder (axis along z): the part of the segment within
 * its z range grown by the margin, whose distance to the axis seen from above is that
 * from the centre to a 2D segment, at most radius + margin.
 *
 * Pure C99, no globals; every input must be finite (DK_BAD_ARGUMENT otherwise, nothing
 * written), the margin >= 0, a box's lo <= hi, a cylinder's radius >= 0, z_min <= z_max.
 */
#ifndef DK_OBSTACLE_H
#define DK_OBSTACLE_H

#include <stddef.h>
#include <stdint.h>

#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* hit[k] = 1 where segment a[k] -> b[k] (points of 3 doubles, n of them) comes within
   margin of the box [lo, hi] (3 each), 0 elsewhere. */
int dk_segments_hit_box(const double *a, const double *b, ptrdiff_t n, const double *lo,
                        const double *hi, double margin, uint8_t *hit);

/* The same for the cylinder of the given radius about the vertical line through
   (cx, cy), from z_min to z_max. */
int dk_segments_hit_cylinder(const double *a, const double *b, ptrdiff_t n, double cx,
                             double cy, double z_min, double z_max, double radius,
                             double margin, uint8_t *hit);

/* cdef-end */

#endif /* DK_OBSTACLE_H */
