/*
 * dk_sampler.c - LinuxCNC's sampler: a FIFO of samples of HAL pins (dk_sampler.h).
 */
#include "dk_sampler.h"

#include <string.h>

static int type_of(char c)
{
    switch (c) {
    case 'f': case 'F': return DK_SAMPLER_FLOAT;
    case 'b': case 'B': return DK_SAMPLER_BIT;
    case 's': case 'S': return DK_SAMPLER_S32;
    case 'u': case 'U': return DK_SAMPLER_U32;
    default: return 0;
    }
}

int dk_sampler_init(dk_sampler *s, const char *cfg, uint32_t depth, double *rows,
                    int64_t *times)
{
    if (s == NULL)
        return -DK_BAD_ARGUMENT;
    memset(s, 0, sizeof *s);
    if (cfg == NULL || depth == 0 || rows == NULL || times == NULL)
        return -DK_BAD_ARGUMENT;
    int n = 0;
    for (const char *c = cfg; *c != '\0'; c++) {
        int t = type_of(*c);
        if (t == 0 || n >= DK_SAMPLER_MAX_PINS) {
            memset(s, 0, sizeof *s);
            return -DK_BAD_ARGUMENT;
        }
        s->types[n++] = t;
    }
    if (n == 0)
        return -DK_BAD_ARGUMENT;
    s->n_pins = n;
    s->depth = depth;
    s->rows = rows;
    s->times = times;
    return n;
}

/* The FIFO's own fields are consistent (what a caller may have broken). */
static int fifo_ok(const dk_sampler *s)
{
    return s->rows != NULL && s->times != NULL && s->depth >= 1 && s->write_at < s->depth
           && s->read_at < s->depth && s->n_pins >= 1 && s->n_pins <= DK_SAMPLER_MAX_PINS;
}

static uint32_t advance(const dk_sampler *s, uint32_t k)
{
    k++;
    return k >= s->depth ? 0 : k;
}

/* LinuxCNC's hal_stream_writable: room for one more row */
static int writable(const dk_sampler *s)
{
    return advance(s, s->write_at) != s->read_at;
}

/* LinuxCNC's hal_stream_depth, what curr-depth shows: in - out, plus depth - 1 when
   negative (one short of the rows held once the ring has wrapped) */
static int32_t stream_depth(const dk_sampler *s)
{
    int64_t d = (int64_t)s->write_at - (int64_t)s->read_at;
    if (d < 0)
        d += (int64_t)s->depth - 1;
    return (int32_t)d;
}

static ptrdiff_t rows_held(const dk_sampler *s)
{
    int64_t d = (int64_t)s->write_at - (int64_t)s->read_at;
    return (ptrdiff_t)(d < 0 ? d + (int64_t)s->depth : d);
}

int dk_sampler_funct(void *arg, int64_t now_ns, int64_t period_ns)
{
    dk_sampler *s = arg;
    (void)period_ns;
    if (s == NULL || !fifo_ok(s) || s->enable == NULL || s->full == NULL
        || s->curr_depth == NULL || s->overruns == NULL || s->sample_num == NULL)
        return -DK_BAD_ARGUMENT;
    for (int32_t m = 0; m < s->n_pins; m++) {
        const void *p;
        switch (s->types[m]) {
        case DK_SAMPLER_FLOAT: p = s->f[m]; break;
        case DK_SAMPLER_BIT: p = s->b[m]; break;
        case DK_SAMPLER_S32: p = s->s[m]; break;
        case DK_SAMPLER_U32: p = s->u[m]; break;
        default: return -DK_BAD_ARGUMENT;
        }
        if (p == NULL)
            return -DK_BAD_ARGUMENT;
    }
    if (!*s->enable) {
        *s->curr_depth = stream_depth(s);
        *s->full = !writable(s);
        return DK_OK;
    }
    if (!writable(s)) {
        /* full: the sample is lost */
        s->num_overruns++;
        *s->overruns = (int32_t)((uint32_t)*s->overruns + 1u);
        *s->full = 1;
        *s->curr_depth = (int32_t)s->depth;
        return DK_OK;
    }
    double *row = s->rows + (size_t)s->write_at * (size_t)(1 + s->n_pins);
    row[0] = (double)s->this_sample++;
    for (int32_t m = 0; m < s->n_pins; m++) {
        double v;
        switch (s->types[m]) {
        case DK_SAMPLER_FLOAT: v = *s->f[m]; break;
        case DK_SAMPLER_BIT: v = *s->b[m] ? 1.0 : 0.0; break;
        case DK_SAMPLER_S32: v = (double)*s->s[m]; break;
        default: v = (double)*s->u[m]; break;
        }
        row[1 + m] = v;
    }
    s->times[s->write_at] = now_ns;
    s->write_at = advance(s, s->write_at);
    *s->full = 0;
    *s->curr_depth = stream_depth(s);
    return DK_OK;
}

ptrdiff_t dk_sampler_rows(const dk_sampler *s)
{
    if (s == NULL || !fifo_ok(s))
        return -DK_BAD_ARGUMENT;
    return rows_held(s);
}

ptrdiff_t dk_sampler_read(dk_sampler *s, double *rows, int64_t *times, ptrdiff_t max_rows)
{
    if (s == NULL || !fifo_ok(s) || max_rows < 0 || (rows == NULL && max_rows > 0))
        return -DK_BAD_ARGUMENT;
    size_t width = (size_t)(1 + s->n_pins);
    ptrdiff_t n = 0;
    while (n < max_rows && s->read_at != s->write_at) {
        memcpy(rows + (size_t)n * width, s->rows + (size_t)s->read_at * width,
               width * sizeof *rows);
        if (times != NULL)
            times[n] = s->times[s->read_at];
        s->read_at = advance(s, s->read_at);
        n++;
    }
    return n;
}
