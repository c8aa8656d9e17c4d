/*
 * dk_vcd.h - the parallel port's output pins as a VCD's value changes, from the
 * port's time-stamped register writes (deltakins.targets.stepper.stepdir's Waveform:
 * the header is pyvcd's, the changes, hundreds of thousands in a run, are these).
 */
#ifndef DK_VCD_H
#define DK_VCD_H

#include <stddef.h>
#include <stdint.h>

#include "dk_status.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

#define DK_VCD_NOT_IN_ORDER 32  /* a write earlier than the one before it, or than the
                                   last time written */

/* The wires of one VCD and what it has written so far.  A pin's level is bit 'bit'
   of its register (reg 0: the data register at data_address, 1: the control register
   at control_address), xor 'invert' (the hardware's inversion of a control line). */
typedef struct dk_vcd_wave {
    int32_t n_pins;
    const int32_t *reg;          /* per pin: 0 data, 1 control */
    const int32_t *bit;          /* per pin: 0-7 */
    const uint8_t *invert;       /* per pin: 0 or 1 */
    const char *ids;             /* the wires' identifiers, one after another */
    const int32_t *id_end;       /* per pin: where its identifier ends in ids */
    int64_t data_address, control_address;
    /* state, carried from one call to the next */
    int64_t data, control;       /* the registers before the next write */
    uint8_t *levels;             /* per pin: the level the VCD has (n_pins) */
    int64_t last_ns;             /* the last #time the VCD has */
    int64_t changes;             /* the value changes written so far */
} dk_vcd_wave;

/* The most bytes dk_vcd_changes writes for n_writes writes (a time and a change of
   every pin at each); -DK_BAD_ARGUMENT for a bad wave or n_writes < 0. */
ptrdiff_t dk_vcd_bound(const dk_vcd_wave *w, ptrdiff_t n_writes);

/* The value changes of the wave's pins over n_writes writes (rows of time ns,
   address, value), as VCD text into out: for each write that changes a pin, "#time"
   on its line where the time is not the last written, then "0id" or "1id" for each
   pin it changes, in pin order.  Returns the bytes written.  -DK_VCD_NOT_IN_ORDER for
   writes out of time order, -DK_BAD_ARGUMENT for a bad wave, NULL arrays, a negative
   count or less capacity than dk_vcd_bound: nothing written then, the state as it
   was. */
ptrdiff_t dk_vcd_changes(dk_vcd_wave *w, const int64_t *writes, ptrdiff_t n_writes,
                         char *out, ptrdiff_t capacity);

/* cdef-end */

#endif
