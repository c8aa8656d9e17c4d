/*
 * dk_parport.c - hal_parport's functions over an emulated port.
 *
 * The port keeps every register write that changes a register, with its time: that
 * is what the lines do, and what a driver or a waveform behind the port sees.  The
 * functions run in the base thread, tens of thousands of times a second, so they are
 * C on the pins' memory (dk_hal.c runs them).
 */
#include "dk_parport.h"

#define DATA_OFFSET 0
#define CONTROL_OFFSET 2
#define CONTROL_BITS 0x0F  /* the control register has four lines */

/* Store a register's value, log it when it changes the register or is its first
   write.  The caller has checked that the log has room. */
static void put(dk_parport *port, int reg, uint32_t value, int64_t time_ns)
{
    uint8_t flag = reg == 0 ? DK_PARPORT_DATA : DK_PARPORT_CONTROL;
    uint8_t *r = reg == 0 ? &port->data : &port->control;
    uint8_t stored = (uint8_t)(reg == 0 ? (value & 0xFF) : (value & CONTROL_BITS));
    int changed = stored != *r || (port->written & flag) == 0;
    *r = stored;
    port->write_count++;
    if (!changed)
        return;
    port->written = (uint8_t)(port->written | flag);
    int64_t *out = port->log + 3 * port->log_len++;
    out[0] = time_ns;
    out[1] = port->base + (reg == 0 ? DATA_OFFSET : CONTROL_OFFSET);
    out[2] = (int64_t)stored;
}

static int room(const dk_parport *port, ptrdiff_t n)
{
    return port->log != NULL && port->log_len >= 0
           && port->log_capacity - port->log_len >= n;
}

int dk_parport_plan(dk_parport *port)
{
    if (port == NULL)
        return -DK_BAD_ARGUMENT;
    /* a line's level is its HAL value xor its invert parameter, then the hardware's
       own inversion: one xor of the word with a mask after the pins are gathered (a
       line without a pin is 0 before the hardware's inversion); a fixed line's value
       is in the mask too (for reset, a fixed -reset line's is not: it is 'false') */
    uint32_t flip = port->hw_flip, fixed_reset = 0;
    int n = 0, any_reset = 0;
    for (int pass = 0; pass < 2; pass++) {
        /* the lines without -reset first: reset reads only those, the first n_kept */
        for (int b = 0; b < DK_PARPORT_LINES; b++) {
            const _Bool *pin = port->out[b];
            if (pin == NULL || port->reset[b] != (pass == 1))
                continue;
            uint32_t bit = (uint32_t)1 << b;
            any_reset |= pass;
            if (port->invert[b])
                flip ^= bit;
            if ((port->fixed & bit) == 0) {
                port->line_pin[n] = pin;
                port->line_bit[n] = (uint8_t)b;
                n++;
            } else if (*pin) {
                if (pass == 0)
                    flip ^= bit;
                else
                    fixed_reset |= bit;
            }
        }
        if (pass == 0)
            port->n_kept = n;
    }
    port->n_out = n;
    port->any_reset = any_reset;
    port->flip_reset = flip;
    port->flip_write = flip ^ fixed_reset;
    port->n_regs = ((port->registers & DK_PARPORT_DATA) != 0)
                   + ((port->registers & DK_PARPORT_CONTROL) != 0);
    int k = 0;
    for (int p = 0; p < DK_PARPORT_PINS; p++) {
        _Bool *pins[2] = {port->in[p], port->in_not[p]};
        for (int neg = 0; neg < 2; neg++) {
            if (pins[neg] == NULL)
                continue;
            port->input_pin[k] = pins[neg];
            port->input_level[k] = (uint8_t)p;
            port->input_not[k] = (uint8_t)neg;
            k++;
        }
    }
    port->n_inputs = k;
    port->planned = 1;
    return DK_OK;
}

/* The registers' word from the first n of the plan's lines, then flipped: all of
   them and flip_write for write; for reset the n_kept without -reset and flip_reset
   (the others at their HAL 'false': a 0 here, their invert parameter in the mask). */
static uint32_t word(const dk_parport *port, int n, uint32_t flip)
{
    uint32_t w = 0;
    for (int i = 0; i < n; i++)
        w |= (uint32_t)*port->line_pin[i] << port->line_bit[i];
    return w ^ flip;
}

/* What is behind the connector hears of a change once per function call (a write of
   both registers is one instant on the wire). */
static void tell(const dk_parport *port, ptrdiff_t logged_before, int64_t time_ns)
{
    if (port->on_change != NULL && port->log_len != logged_before) {
        uint32_t registers = (uint32_t)port->data | ((uint32_t)port->control << 8);
        port->on_change(port->on_change_arg, time_ns, registers ^ port->hw_flip);
    }
}

static int store_word(dk_parport *port, uint32_t w, int64_t time_ns)
{
    /* (the caller has planned: n_regs is that of 'registers') */
    if (!room(port, port->n_regs))
        return -DK_BAD_ARGUMENT;
    ptrdiff_t before = port->log_len;
    if (port->registers & DK_PARPORT_DATA)
        put(port, 0, w & 0xFF, time_ns);
    if (port->registers & DK_PARPORT_CONTROL)
        put(port, 1, (w >> 8) & 0xFF, time_ns);
    tell(port, before, time_ns);
    return DK_OK;
}

int dk_parport_read_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_parport *port = arg;
    (void)now_ns;
    (void)period_ns;
    if (port == NULL)
        return -DK_BAD_ARGUMENT;
    if (!port->planned)
        dk_parport_plan(port);
    /* the pins give the connector's level: the status register's own inversion
       (pin 11) is undone by the driver, as LinuxCNC's does */
    const _Bool *levels = port->levels;
    for (int i = 0, n = port->n_inputs; i < n; i++)
        *port->input_pin[i] = levels[port->input_level[i]] ^ port->input_not[i];
    return DK_OK;
}

int dk_parport_write_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_parport *port = arg;
    (void)period_ns;
    if (port == NULL)
        return -DK_BAD_ARGUMENT;
    if (!port->planned)
        dk_parport_plan(port);
    int rc = store_word(port, word(port, port->n_out, port->flip_write), now_ns);
    if (rc == DK_OK) {
        port->last_write_ns = now_ns;
        port->wrote = 1;
    }
    return rc;
}

int dk_parport_reset_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_parport *port = arg;
    (void)now_ns;
    (void)period_ns;
    if (port == NULL)
        return -DK_BAD_ARGUMENT;
    if (!port->wrote)
        return DK_OK;
    if (!port->planned)
        dk_parport_plan(port);
    if (!port->any_reset)
        return DK_OK;  /* no out line has its -reset set */
    return store_word(port, word(port, port->n_kept, port->flip_reset),
                      port->last_write_ns + (int64_t)port->reset_time);
}

/* -- quiet ticks ---------------------------------------------------------------------- */

/* Whether storing word w would change no register (each written before) and the log
   has the room a store checks for. */
static int holds_word(const dk_parport *port, uint32_t w)
{
    if (!room(port, port->n_regs))
        return 0;
    if ((port->registers & DK_PARPORT_DATA)
        && ((port->written & DK_PARPORT_DATA) == 0 || port->data != (uint8_t)(w & 0xFF)))
        return 0;
    if ((port->registers & DK_PARPORT_CONTROL)
        && ((port->written & DK_PARPORT_CONTROL) == 0
            || port->control != (uint8_t)((w >> 8) & CONTROL_BITS)))
        return 0;
    return 1;
}

ptrdiff_t dk_parport_read_quiet(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t most)
{
    const dk_parport *port = arg;
    (void)now_ns;
    (void)period_ns;
    if (port == NULL || !port->planned)
        return 0;  /* the function's tick plans first */
    for (int i = 0, n = port->n_inputs; i < n; i++) {
        if (*port->input_pin[i] != (port->levels[port->input_level[i]] ^ port->input_not[i]))
            return 0;
    }
    return most;
}

ptrdiff_t dk_parport_write_quiet(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t most)
{
    const dk_parport *port = arg;
    (void)now_ns;
    (void)period_ns;
    if (port == NULL || !port->planned)
        return 0;
    return holds_word(port, word(port, port->n_out, port->flip_write)) ? most : 0;
}

ptrdiff_t dk_parport_reset_quiet(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t most)
{
    const dk_parport *port = arg;
    (void)now_ns;
    (void)period_ns;
    if (port == NULL || !port->planned)
        return 0;
    if (!port->any_reset)
        return most;
    /* (whether write has run yet or not: in a quiet tick it runs before) */
    return holds_word(port, word(port, port->n_kept, port->flip_reset)) ? most : 0;
}

void dk_parport_read_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n)
{
    (void)arg;
    (void)now_ns;
    (void)period_ns;
    (void)n;  /* the pins hold their levels already */
}

void dk_parport_write_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n)
{
    dk_parport *port = arg;
    if (port == NULL || n <= 0)
        return;
    port->write_count += (int64_t)n * port->n_regs;
    port->last_write_ns = now_ns + (int64_t)(n - 1) * period_ns;
    port->wrote = 1;
}

void dk_parport_reset_pass(void *arg, int64_t now_ns, int64_t period_ns, ptrdiff_t n)
{
    dk_parport *port = arg;
    (void)now_ns;
    (void)period_ns;
    if (port == NULL || n <= 0 || !port->wrote || !port->any_reset)
        return;
    port->write_count += (int64_t)n * port->n_regs;
}

int dk_parport_store(dk_parport *port, int64_t time_ns, int offset, uint32_t value)
{
    if (port == NULL || (offset != DATA_OFFSET && offset != CONTROL_OFFSET) || !room(port, 1))
        return -DK_BAD_ARGUMENT;
    ptrdiff_t before = port->log_len;
    put(port, offset == DATA_OFFSET ? 0 : 1, value, time_ns);
    tell(port, before, time_ns);
    return DK_OK;
}
