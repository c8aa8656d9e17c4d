/*
 * dk_parport.c - hal_parport's register writes for a batch of base periods.
 *
 * The emulated port (src/deltakins/hal/parport.py) keeps every register write that
 * changes a register, with its time.  A batch of k base periods makes up to four
 * writes a tick (write's data and control bytes, then reset's); done with numpy they
 * were a dozen small array operations per batch, costing more than the step
 * generation itself.  Here the bytes are formed and compared with the register one
 * tick at a time, in the order the per-tick functions make them, so the kept writes
 * are exactly those of PortRegisters.write called one by one.
 */
#include "deltakins.h"

#define DATA_OFFSET 0
#define CONTROL_OFFSET 2
#define CONTROL_BITS 0x0F  /* the control register has four lines: write() keeps those */

/* One register write, as PortRegisters.write: store the value (masked to the
   register's width), keep (time, address, value) when it changes the register or is
   the register's first write.  Returns the triples added (0 or 1). */
static ptrdiff_t put(uint8_t *state, int reg, uint32_t value, int64_t time_ns, int64_t base,
                     int64_t *out)
{
    uint32_t flag = reg == 0 ? DK_PARPORT_DATA : DK_PARPORT_CONTROL;
    uint32_t stored = reg == 0 ? value : (value & CONTROL_BITS);
    int changed = value != state[reg] || (state[2] & flag) == 0;
    state[reg] = (uint8_t)stored;
    if (!changed)
        return 0;
    state[2] = (uint8_t)(state[2] | flag);
    out[0] = time_ns;
    out[1] = base + (reg == 0 ? DATA_OFFSET : CONTROL_OFFSET);
    out[2] = (int64_t)value;
    return 1;
}

/* The bytes of one function's writes in one tick, data first, as _store makes them. */
static ptrdiff_t put_both(uint8_t *state, uint32_t registers, uint32_t word, int64_t time_ns,
                          int64_t base, int64_t *out)
{
    ptrdiff_t n = 0;
    if (registers & DK_PARPORT_DATA)
        n += put(state, 0, word & 0xFF, time_ns, base, out);
    if (registers & DK_PARPORT_CONTROL)
        n += put(state, 1, (word >> 8) & 0xFF, time_ns, base, out + 3 * n);
    return n;
}

ptrdiff_t dk_parport_pack(ptrdiff_t n_ticks, ptrdiff_t n_waves, const uint8_t *waves,
                          const uint8_t *wave_bits, uint32_t levels, uint32_t flip,
                          uint32_t reset_mask, uint32_t registers, int do_write,
                          int64_t write_t0, int64_t write_dt, int do_reset, int64_t reset_t0,
                          int64_t reset_dt, int64_t base, uint8_t *state, int64_t *out,
                          ptrdiff_t out_capacity)
{
    if (n_ticks < 0 || n_waves < 0 || (n_waves > 0 && (waves == NULL || wave_bits == NULL))
        || state == NULL || out == NULL || (registers & ~(uint32_t)3) != 0
        || ((levels | flip | reset_mask) >> 16) != 0)
        return -DK_BAD_ARGUMENT;
    for (ptrdiff_t w = 0; w < n_waves; w++) {
        /* a wave's bit must be a line of the two registers, and clear in the constant
           levels (the wave alone decides it) */
        if (wave_bits[w] > 15 || (levels >> wave_bits[w] & 1) != 0)
            return -DK_BAD_ARGUMENT;
    }
    /* the worst case (every write changes its register) must fit: checked up front so
       that a short buffer fails before the state is touched */
    ptrdiff_t per_tick = ((registers & DK_PARPORT_DATA) != 0)
                         + ((registers & DK_PARPORT_CONTROL) != 0);
    per_tick *= (do_write != 0) + (do_reset != 0);
    if (per_tick != 0 && n_ticks > out_capacity / per_tick)
        return -DK_BAD_ARGUMENT;
    ptrdiff_t n = 0;
    for (ptrdiff_t t = 0; t < n_ticks; t++) {
        uint32_t word = levels;
        for (ptrdiff_t w = 0; w < n_waves; w++) {
            if (waves[w * n_ticks + t] != 0)
                word |= (uint32_t)1 << wave_bits[w];
        }
        if (do_write)
            n += put_both(state, registers, word ^ flip, write_t0 + t * write_dt, base,
                          out + 3 * n);
        if (do_reset)  /* the -reset lines back to their HAL 'false' */
            n += put_both(state, registers, (word & ~reset_mask) ^ flip,
                          reset_t0 + t * reset_dt, base, out + 3 * n);
    }
    return n;
}
