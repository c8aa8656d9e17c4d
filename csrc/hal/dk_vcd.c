/*
 * dk_vcd.c - the VCD's value changes of the port's output pins (dk_vcd.h).
 *
 * One pass over the writes: the registers as each write leaves them, each pin's level
 * from its register's bit, and a line for each level that changed.  The text is what
 * the numpy version it replaces wrote (tests/targets/test_vcd.py compares them).
 */
#include "dk_vcd.h"

static int wave_ok(const dk_vcd_wave *w)
{
    if (w == NULL || w->n_pins < 0 || w->n_pins > 64)
        return 0;
    if (w->n_pins > 0 && (w->reg == NULL || w->bit == NULL || w->invert == NULL
                          || w->ids == NULL || w->id_end == NULL || w->levels == NULL))
        return 0;
    int32_t start = 0;
    for (int32_t k = 0; k < w->n_pins; k++) {
        if ((w->reg[k] != 0 && w->reg[k] != 1) || w->bit[k] < 0 || w->bit[k] > 7
            || w->invert[k] > 1 || w->id_end[k] <= start || w->id_end[k] - start > 16)
            return 0;
        start = w->id_end[k];
    }
    return 1;
}

ptrdiff_t dk_vcd_bound(const dk_vcd_wave *w, ptrdiff_t n_writes)
{
    if (!wave_ok(w) || n_writes < 0)
        return -DK_BAD_ARGUMENT;
    ptrdiff_t ids = w->n_pins > 0 ? w->id_end[w->n_pins - 1] : 0;
    /* "#" 20 digits or a sign "\n", and a level and "\n" a pin */
    ptrdiff_t per_write = 22 + 2 * (ptrdiff_t)w->n_pins + ids;
    if (n_writes > (PTRDIFF_MAX - 1) / per_write)
        return -DK_BAD_ARGUMENT;
    return n_writes * per_write;
}

/* "#t\n" at p; returns the end. */
static char *put_time(char *p, int64_t t)
{
    char digits[20];
    int n = 0;
    uint64_t u = t < 0 ? (uint64_t)0 - (uint64_t)t : (uint64_t)t;
    do {
        digits[n++] = (char)('0' + u % 10);
        u /= 10;
    } while (u != 0);
    *p++ = '#';
    if (t < 0)
        *p++ = '-';
    while (n > 0)
        *p++ = digits[--n];
    *p++ = '\n';
    return p;
}

ptrdiff_t dk_vcd_changes(dk_vcd_wave *w, const int64_t *writes, ptrdiff_t n_writes,
                         char *out, ptrdiff_t capacity)
{
    ptrdiff_t bound = dk_vcd_bound(w, n_writes);
    if (bound < 0 || (n_writes > 0 && (writes == NULL || out == NULL)) || capacity < bound)
        return -DK_BAD_ARGUMENT;
    /* the order first: nothing is written from writes out of it */
    for (ptrdiff_t i = 0; i < n_writes; i++) {
        if (writes[3 * i] < (i == 0 ? w->last_ns : writes[3 * (i - 1)]))
            return -DK_VCD_NOT_IN_ORDER;
    }
    char *p = out;
    int64_t stamped = w->last_ns;
    for (ptrdiff_t i = 0; i < n_writes; i++) {
        const int64_t *row = writes + 3 * i;
        if (row[1] == w->data_address)
            w->data = row[2];
        else if (row[1] == w->control_address)
            w->control = row[2];
        int32_t start = 0;
        for (int32_t k = 0; k < w->n_pins; k++) {
            int64_t value = w->reg[k] == 0 ? w->data : w->control;
            uint8_t level = (uint8_t)(((value >> w->bit[k]) & 1) ^ w->invert[k]);
            int32_t end = w->id_end[k];
            if (level != w->levels[k]) {
                if (row[0] != stamped) {
                    p = put_time(p, row[0]);
                    stamped = row[0];
                }
                *p++ = (char)('0' + level);
                for (int32_t c = start; c < end; c++)
                    *p++ = w->ids[c];
                *p++ = '\n';
                w->levels[k] = level;
                w->changes++;
            }
            start = end;
        }
    }
    w->last_ns = stamped;
    return p - out;
}
