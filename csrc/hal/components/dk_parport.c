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

/* The registers' word from the out pins; the -reset lines at their HAL 'false' when
   'reset' (a line's level is its HAL value xor its invert parameter, then the
   hardware's own inversion).  *any_reset: whether an out line has its -reset set (one
   pass for both: reset runs every base period). */
static uint32_t word(const dk_parport *port, int reset, int *any_reset)
{
    uint32_t w = 0;
    int any = 0;
    for (int b = 0; b < DK_PARPORT_LINES; b++) {
        const _Bool *pin = port->out[b];
        if (pin == NULL)
            continue;
        _Bool r = port->reset[b];
        any |= r;
        _Bool value = reset && r ? 0 : *pin;
        w |= (uint32_t)(value != port->invert[b]) << b;
    }
    *any_reset = any;
    return w ^ port->hw_flip;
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
    int regs = (port->registers & DK_PARPORT_DATA) != 0;
    regs += (port->registers & DK_PARPORT_CONTROL) != 0;
    if (!room(port, regs))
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
    for (int p = 0; p < DK_PARPORT_PINS; p++) {
        /* the pins give the connector's level: the status register's own inversion
           (pin 11) is undone by the driver, as LinuxCNC's does */
        _Bool level = port->levels[p];
        _Bool *in = port->in[p], *in_not = port->in_not[p];
        if (in != NULL)
            *in = level;
        if (in_not != NULL)
            *in_not = !level;
    }
    return DK_OK;
}

int dk_parport_write_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_parport *port = arg;
    (void)period_ns;
    if (port == NULL)
        return -DK_BAD_ARGUMENT;
    int any_reset;
    int rc = store_word(port, word(port, 0, &any_reset), now_ns);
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
    int any;
    uint32_t w = word(port, 1, &any);
    if (!any)
        return DK_OK;
    return store_word(port, w, port->last_write_ns + (int64_t)port->reset_time);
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
