/*
 * dk_canon_text.h - canonical motion calls as text, as LinuxCNC's rs274 -g prints them.
 */
#ifndef DK_CANON_TEXT_H
#define DK_CANON_TEXT_H

#include <stddef.h>
#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

#define DK_CANON_TRAVERSE 0  /* STRAIGHT_TRAVERSE(x, y, z, a, b, c[, u, v, w]) */
#define DK_CANON_FEED 1      /* STRAIGHT_FEED(...) */
#define DK_CANON_ARC 2       /* ARC_FEED(4 values, rotation, 1 + 3 [+ 3] values) */
#define DK_CANON_MAX_VALUES 12

/* Lines k = 0..n_lines-1, numbered first_number + k: "%5d N..... NAME(" (or
   "%5d N%-6d" with the N word n_words[k] when it is >= 0), its counts[k] values from
   values (consecutively) each "%.4f" (ARC_FEED's fifth, the rotation, as an integer:
   the caller passes whole numbers there), joined by ", ", then ")\n".  Into out,
   NUL-terminated; returns the length without the NUL, -DK_BAD_ARGUMENT for a bad
   kind or count, -DK_OUT_OF_RANGE when capacity is too small.  printf's %.4f is the
   value's exact decimal expansion rounded, as Python's is: the same text. */
ptrdiff_t dk_canon_lines(const int *kinds, const long long *n_words, const int *counts,
                         ptrdiff_t n_lines, const double *values, long long first_number,
                         char *out, ptrdiff_t capacity);

/* cdef-end */

#endif /* DK_CANON_TEXT_H */
