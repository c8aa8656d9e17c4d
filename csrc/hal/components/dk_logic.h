/*
 * dk_logic.h - small HAL components: LinuxCNC's logic gates (and2, or2, xor2, not)
 * and a part sensor on a conveyor.
 */
#ifndef DK_LOGIC_H
#define DK_LOGIC_H

#include "hal/dk_hal.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* LinuxCNC's logic gates as HAL functions (and2, or2, xor2: out from in0 and in1;
   not: out = !in0), so that a servo thread with a gate in it still runs all in C. */
#define DK_LOGIC_AND2 0
#define DK_LOGIC_OR2 1
#define DK_LOGIC_XOR2 2
#define DK_LOGIC_NOT 3

typedef struct dk_logic {
    int32_t op;              /* DK_LOGIC_* */
    _Bool *in0;
    _Bool *in1;              /* unused by not (may be NULL) */
    _Bool *out;
} dk_logic;

/* Returns DK_OK, or -DK_BAD_ARGUMENT (NULL arg or pin, an unknown op). */
int dk_logic_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* A part sensor on a conveyor, in simulated time: part k (k = 0, 1, ...) is due at
   first + k * interval seconds of HAL time (only part 0 when interval is 0; at most
   max_parts parts when it is > 0) and arrives at the first tick at or after that
   with the sensor free and enable TRUE (parts queue behind the one at the sensor).
   A part leaves on a rising edge of pick (the gripper took it) or, when hold > 0,
   hold seconds after it came (it went by).  A part stays at least one tick and the
   sensor is free at least one tick between two parts, so that every part is an edge.
   out is TRUE while a part is there; parts, picked and missed count them.  first,
   interval and hold must be finite and >= 0, max_parts >= 0: otherwise nothing
   changes and fault is set (DK_PARTSENSOR_BAD_PARAMS) until they are. */
#define DK_PARTSENSOR_BAD_PARAMS 1

typedef struct dk_partsensor {
    /* pins */
    _Bool *out;
    _Bool *pick;             /* in */
    _Bool *enable;           /* in */
    int32_t *parts;
    int32_t *picked;
    int32_t *missed;
    /* parameters */
    double first, interval, hold;  /* s */
    int32_t max_parts;       /* 0: no limit */
    /* state */
    int64_t arrived;         /* parts that came (the next due is part 'arrived') */
    int64_t n_picked, n_missed;
    int64_t arrived_ns;      /* when the part at the sensor came */
    _Bool present, last_pick;
    int32_t fault;           /* 0 or DK_PARTSENSOR_BAD_PARAMS */
} dk_partsensor;

/* Returns DK_OK, or -DK_BAD_ARGUMENT (NULL arg or pin). */
int dk_partsensor_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* cdef-end */

#endif /* DK_LOGIC_H */
