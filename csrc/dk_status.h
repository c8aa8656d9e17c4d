/*
 * dk_status.h - the status codes every part of the C core returns: a point's or a
 * call's status in the low byte, the chains involved in bits 8..10 (kinematics).
 * Functions that fail as a call return the code negated (-DK_BAD_ARGUMENT).
 */
#ifndef DK_STATUS_H
#define DK_STATUS_H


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

/* cdef-end */

#endif /* DK_STATUS_H */
