/*
 * dk_sampler.h - LinuxCNC's sampler (a realtime FIFO of samples of HAL pins, read by
 * the user program halsampler) as a C HAL function: src/deltakins/hal/sampler.py
 * holds the pins and reads the FIFO, src/deltakins/hal/halsampler.py is halsampler.
 *
 * The FIFO is LinuxCNC 2.9's hal_stream, as halrun shows it behaves:
 *   - 'depth' slots, write_at (LinuxCNC's 'in', the next write) and read_at ('out',
 *     the next read): it is full when write_at + 1 (mod depth) == read_at, so it
 *     holds at most depth - 1 rows;
 *   - a sample taken when it is full is dropped: the stream's overrun count and the
 *     overruns pin go up by one, full is TRUE, curr-depth is depth;
 *   - else the row goes in with the stream's sample number (0, 1, 2... counting only
 *     the rows written, so a drop leaves no gap in them), full is FALSE and
 *     curr-depth is LinuxCNC's hal_stream_depth: write_at - read_at, plus depth - 1
 *     (not depth) when that is negative, so after the ring has wrapped it is one
 *     short of the rows held (LinuxCNC's own arithmetic, kept so the pins are its);
 *   - enable FALSE: no sample; curr-depth as above and full = no room for one more;
 *   - the sample-num pin is exported and never written, as in 2.9.
 * Besides LinuxCNC's row (the sample number, then every pin) each row keeps the HAL
 * time of its tick.  Pins are pointers, as a C HAL component's are (see dk_hal_funct
 * in hal/dk_hal.h); every value is stored as a double (exact for bit, s32 and u32).
 */
#ifndef DK_SAMPLER_H
#define DK_SAMPLER_H

#include "hal/dk_hal.h"

#ifdef __cplusplus
extern "C" {
#endif

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

#define DK_SAMPLER_MAX_PINS 21      /* LinuxCNC's HAL_STREAM_MAX_PINS */

/* the types of the data pins (cfg letters f, b, s, u in either case) */
#define DK_SAMPLER_FLOAT 1
#define DK_SAMPLER_BIT 2
#define DK_SAMPLER_S32 3
#define DK_SAMPLER_U32 4

typedef struct dk_sampler {
    /* pins */
    _Bool *enable;           /* in */
    _Bool *full;             /* out */
    int32_t *curr_depth;     /* out */
    int32_t *overruns;       /* io: + 1 for every sample dropped */
    int32_t *sample_num;     /* io: not used (as LinuxCNC 2.9's) */
    /* the data pins: column m (0 <= m < n_pins) is the pointer of types[m]'s type
       (f for float, b bit, s s32, u u32; the other three unused) */
    double *f[DK_SAMPLER_MAX_PINS];
    _Bool *b[DK_SAMPLER_MAX_PINS];
    int32_t *s[DK_SAMPLER_MAX_PINS];
    uint32_t *u[DK_SAMPLER_MAX_PINS];
    int32_t types[DK_SAMPLER_MAX_PINS];
    int32_t n_pins;
    /* the FIFO, on storage the caller owns and keeps alive */
    uint32_t depth;          /* slots (>= 1): at most depth - 1 rows */
    uint32_t write_at, read_at;  /* < depth: LinuxCNC's in and out */
    uint32_t this_sample;    /* the sample number of the next row written */
    uint32_t num_overruns;   /* samples dropped (the stream's own count) */
    double *rows;            /* depth * (1 + n_pins): the sample number, then the pins */
    int64_t *times;          /* depth: the HAL time (ns) of each row's tick */
} dk_sampler;

/* An empty FIFO of 'depth' slots on rows[depth * (1 + n)] and times[depth], n the
   number of letters of cfg ("fbsu", either case, 1 to DK_SAMPLER_MAX_PINS), every
   pin pointer NULL (the caller points them before the function runs).  Returns n, or
   -DK_BAD_ARGUMENT (NULL pointer, depth 0, a letter not f b s u, no letter or too
   many: *s is then zeroed). */
int dk_sampler_init(dk_sampler *s, const char *cfg, uint32_t depth, double *rows,
                    int64_t *times);

/* The sampler.N function, arg a dk_sampler: one sample when enable is TRUE, at
   now_ns.  Returns DK_OK, or -DK_BAD_ARGUMENT (NULL arg or pin, a count or index out
   of range, a type not DK_SAMPLER_*) before anything is changed. */
int dk_sampler_funct(void *arg, int64_t now_ns, int64_t period_ns);

/* The rows in the FIFO (the true count, which curr-depth is not always), or
   -DK_BAD_ARGUMENT. */
ptrdiff_t dk_sampler_rows(const dk_sampler *s);

/* Take up to max_rows rows out of the FIFO, oldest first: row k to
   rows[k * (1 + n_pins) ...] and its time to times[k] (times may be NULL).  Returns
   how many, or -DK_BAD_ARGUMENT (NULL s or rows with max_rows > 0, max_rows < 0, a
   broken FIFO) with nothing taken. */
ptrdiff_t dk_sampler_read(dk_sampler *s, double *rows, int64_t *times, ptrdiff_t max_rows);

/* cdef-end */

#ifdef __cplusplus
}
#endif

#endif /* DK_SAMPLER_H */
