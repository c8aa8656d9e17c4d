/*
 * dk_parport.h - hal_parport over an emulated PC parallel port.
 */
#ifndef DK_PARPORT_H
#define DK_PARPORT_H

#include "hal/dk_hal.h"

/* cdef-begin: the text from here to cdef-end is also cffi's cdef (no preprocessor
   directives but integer #defines, no macros in declarations). */

/* -- hal_parport: the emulated port and its HAL functions ------------------------------

   The two output registers as one 16-bit word: bit b of the data register (base+0)
   is bit b, bit b of the control register (base+2) is bit 8 + b.  Connector pins
   are numbered 1..17 (index pin - 1 in the arrays). */
#define DK_PARPORT_DATA 1     /* 'registers' bits: the register has output pins */
#define DK_PARPORT_CONTROL 2
#define DK_PARPORT_LINES 12   /* word bits 0-7 data, 8-11 control */
#define DK_PARPORT_PINS 17

typedef struct dk_parport {
    int64_t base;             /* the port's address */
    uint32_t registers;       /* DK_PARPORT_* bits: the registers written */
    uint32_t hw_flip;         /* word bits the hardware inverts (control pins 1, 14, 17) */
    _Bool *out[DK_PARPORT_LINES];       /* pin-NN-out per word bit; NULL: not an output */
    _Bool invert[DK_PARPORT_LINES];     /* pin-NN-out-invert */
    _Bool reset[DK_PARPORT_LINES];      /* pin-NN-out-reset */
    uint32_t reset_time;      /* ns after write that reset writes */
    _Bool *in[DK_PARPORT_PINS];         /* pin-NN-in; NULL: not an input */
    _Bool *in_not[DK_PARPORT_PINS];     /* pin-NN-in-not */
    _Bool levels[DK_PARPORT_PINS];      /* the levels driven into the connector's inputs */
    uint8_t data, control;    /* the registers */
    uint8_t written;          /* DK_PARPORT_* bits: registers written at least once */
    _Bool wrote;              /* write has run: last_write_ns is valid */
    int64_t last_write_ns;
    int64_t write_count;      /* every register write */
    /* (time ns, address, value) of every write that changes its register (or is its
       first): what the lines do.  The owner empties it; a function that could
       overflow it fails (-DK_BAD_ARGUMENT) before writing anything. */
    int64_t *log;
    ptrdiff_t log_len, log_capacity;  /* in triples */
    /* what is behind the connector (a stepper driver model): called after every write
       that changed a line, with the time and the levels of the output lines on the
       wire (the word's bits, after the invert parameters and the hardware's
       inversions); NULL: nothing */
    void (*on_change)(void *arg, int64_t time_ns, uint32_t wire);
    void *on_change_arg;
    /* What read, write and reset do, worked out from out, invert, reset, in, in_not,
       hw_flip and registers once rather than every base period (they change only
       when the HAL is wired or a parameter set): the functions work it out again
       when 'planned' is 0, which whoever changes one of those fields sets
       (src/deltakins/targets/stepper/parport.py does on every link, unlink and setp of the port's
       pins and parameters; a zeroed port starts unplanned). */
    _Bool planned;
    /* word bits of the out lines whose pin is on no signal, set by the HAL (0: none
       known): such a pin's value changes only by a setp, which clears 'planned', so
       the plan takes its value then, not every base period */
    uint32_t fixed;
    int32_t n_out;            /* output lines read every period: a pin, not fixed */
    int32_t n_kept;           /* the first n_kept of them have no -reset */
    int32_t any_reset;        /* an out line (read or fixed) has its -reset set */
    const _Bool *line_pin[DK_PARPORT_LINES];  /* their pins, the -reset lines last */
    uint8_t line_bit[DK_PARPORT_LINES];       /* their word bits */
    /* the bits flipped after the pins are gathered: invert, hw_flip and the fixed
       lines' levels (for reset, those with -reset at their HAL 'false') */
    uint32_t flip_write, flip_reset;
    int32_t n_regs;           /* registers a store writes (0-2) */
    int32_t n_inputs;         /* in and in-not pins */
    _Bool *input_pin[2 * DK_PARPORT_PINS];
    uint8_t input_level[2 * DK_PARPORT_PINS]; /* the index of its level in levels[] */
    uint8_t input_not[2 * DK_PARPORT_PINS];   /* 1: an in-not pin, the level negated */
} dk_parport;

/* parport.N.read (inputs to their pins), parport.N.write (the out pins, inverted as
   asked, to the registers at now_ns) and parport.N.reset (reset_time after the last
   write, the -reset lines back to their HAL 'false'), arg a dk_parport. */
int dk_parport_read_funct(void *arg, int64_t now_ns, int64_t period_ns);
int dk_parport_write_funct(void *arg, int64_t now_ns, int64_t period_ns);
int dk_parport_reset_funct(void *arg, int64_t now_ns, int64_t period_ns);
/* Their quiet ticks (dk_hal_quiet, dk_hal_pass): read's when every input pin holds
   its level already; write's and reset's when the registers hold the word they would
   store (and the log has room for it, as a tick would need).  Passing them counts
   their register writes; nothing is logged, nothing behind the connector hears. */
ptrdiff_t dk_parport_read_quiet(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t most);
ptrdiff_t dk_parport_write_quiet(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t most);
ptrdiff_t dk_parport_reset_quiet(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t most);
void dk_parport_read_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n);
void dk_parport_write_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n);
void dk_parport_reset_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n);
/* Work out the port's plan now (the functions do when 'planned' is 0); DK_OK or
   -DK_BAD_ARGUMENT (port NULL). */
int dk_parport_plan(dk_parport *port);
/* One register write (offset 0 or 2), logged as the functions' are.  Returns DK_OK or
   -DK_BAD_ARGUMENT (bad offset, full log). */
int dk_parport_store(dk_parport *port, int64_t time_ns, int offset, uint32_t value);

/* cdef-end */

#endif /* DK_PARPORT_H */
