/*
 * dk_gcode.h - the G-code interpreter's fast path: plain motion lines in C (the
 * interpreter itself is Python, src/deltakins/gcode/), and the arithmetic both share.
 */
#ifndef DK_GCODE_H
#define DK_GCODE_H

#include <stddef.h>
#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* The modal state the fast path reads and updates (lengths in program units). */
typedef struct dk_gstate {
    double pos[6];         /* x y z a b c, program coordinates */
    double feed;           /* F, units per minute */
    int motion;            /* G code in tenths (0, 10, 20, 30, 800), -1 for none */
    int plane;             /* 170, 180, 190 */
    int absolute;          /* G90 (else G91) */
    int ijk_absolute;      /* G90.1 (else G91.1) */
    double arc_tolerance;  /* LinuxCNC's RADIUS_TOLERANCE, program units: an R arc's
                              reach, an IJK arc's zero radius */
    unsigned axes_off;     /* bit (letter - 'a') of each axis the machine has not: a line
                              naming one is not plain (the interpreter refuses it) */
} dk_gstate;

#define DK_GCMD_FEED_RATE 1  /* v[0] */
#define DK_GCMD_TRAVERSE 2   /* v[0..5] */
#define DK_GCMD_FEED 3       /* v[0..5] */
#define DK_GCMD_ARC 4        /* first/second end, first/second centre, axis end, a b c */

typedef struct dk_gcmd {
    int kind;
    int line;      /* 0-based, counted from the first line of the call */
    int n;         /* N word, -1 for none */
    int rotation;  /* ARC: turns, + counter-clockwise */
    double v[9];
} dk_gcmd;

/* Interpret the plain motion lines (words G0-G3 X Y Z A B C I J K R F, optional N;
   nothing else) of text from *offset on, at most max_lines, stopping at the first line
   that is not plain or that would be an error: that line is the full interpreter's.
   Returns the number of lines done, with *offset after them, the commands in cmds and
   their number in *ncmds (max_cmds >= 2). */
ptrdiff_t dk_gcode_plain(dk_gstate *st, const char *text, ptrdiff_t len, ptrdiff_t *offset,
                         ptrdiff_t max_lines, dk_gcmd *cmds, ptrdiff_t max_cmds,
                         ptrdiff_t *ncmds);

/* The centre of an R-format arc, LinuxCNC's construction (both interpreters use this
   one, so they agree to the bit): DK_ARC_OK or why not. */
#define DK_ARC_OK 0
#define DK_ARC_SAME_POINT 1
#define DK_ARC_RADIUS_TOO_SMALL 2
#define DK_ARC_BAD_ARGUMENT 3
int dk_arc_center_r(int code, double s1, double s2, double e1, double e2, double radius,
                    double tolerance, double *c1, double *c2);

/* libm's hypot, as LinuxCNC uses it (Python's math.hypot rounds differently). */
double dk_hypot(double a, double b);

/* LinuxCNC's trigonometry in degrees: in long double with M_PIl (SIN[180] is -5e-20
   there, not 1.2e-16), the result rounded to double.  The argument checks (ASIN and
   ACOS of a value beyond [-1, 1]) are the interpreter's, before the call. */
double dk_sin_deg(double x);
double dk_cos_deg(double x);
double dk_tan_deg(double x);
double dk_asin_deg(double x);
double dk_acos_deg(double x);
double dk_atan2_deg(double y, double x);

/* cdef-end */

#endif /* DK_GCODE_H */
