/*
 * dk_rates.c - the worst joint speed and acceleration of servo samples (dk_rates.h).
 * The arithmetic is numpy's of the same differences (a - b, then / dt), so that the
 * check's figures do not depend on which computed them.
 */
#include <math.h>

#include "dk_rates.h"

#define SAME_SAMPLE 1e-12  /* s: two samples closer than this are one */

/* Whether rate (over limit, less margin) is worse than the worst so far. */
static void consider(dk_rate_worst *worst, double rate, double limit, double margin,
                     ptrdiff_t sample, int column)
{
    double value = fabs(rate);
    double excess = isfinite(rate) ? value / limit - margin : INFINITY;
    if (excess > worst->excess) {
        worst->excess = excess;
        worst->value = value;
        worst->sample = sample;
        worst->column = column;
    }
}

static void reset(dk_rate_worst *worst)
{
    worst->excess = -INFINITY;
    worst->value = 0.0;
    worst->sample = -1;
    worst->column = -1;
}

ptrdiff_t dk_rates_worst(ptrdiff_t n, const double *t, const double *th, int w,
                         const double *vmax, const double *amax, double v_margin,
                         double a_margin, int skip_first, int skip_last,
                         dk_rate_worst *speed, dk_rate_worst *accel)
{
    if (n < 0 || !t || !th || !vmax || !amax || !speed || !accel || w < 1 ||
        w > DK_RATES_MAX_COLUMNS || skip_first < 0 || skip_last < 0 ||
        !isfinite(v_margin) || !isfinite(a_margin))
        return -DK_BAD_ARGUMENT;
    for (int j = 0; j < w; j++)
        if (!(vmax[j] > 0.0) || !(amax[j] > 0.0))
            return -DK_BAD_ARGUMENT;
    reset(speed);
    reset(accel);
    ptrdiff_t speeds = 0;  /* how many: the accelerations' range depends on it */
    for (ptrdiff_t i = 0; i + 1 < n; i++)
        speeds += t[i + 1] - t[i] > SAME_SAMPLE;
    ptrdiff_t acc_end = speeds - 1 - skip_last;  /* accelerations [skip_first, acc_end) */
    double prev[DK_RATES_MAX_COLUMNS];
    ptrdiff_t k = 0, prev_sample = -1;
    for (ptrdiff_t i = 0; i + 1 < n; i++) {
        double dt = t[i + 1] - t[i];
        if (!(dt > SAME_SAMPLE))
            continue;
        const double *a = th + i * w, *b = th + (i + 1) * w;
        /* acceleration k - 1: from speed k - 1 to speed k, over speed k's interval */
        int accelerating = speeds > 2 && k >= 1 && k - 1 >= skip_first && k - 1 < acc_end;
        for (int j = 0; j < w; j++) {
            double v = (b[j] - a[j]) / dt;
            consider(speed, v, vmax[j], v_margin, i + 1, j);
            if (accelerating)
                consider(accel, (v - prev[j]) / dt, amax[j], a_margin, prev_sample, j);
            prev[j] = v;
        }
        prev_sample = i + 1;
        k++;
    }
    return 0;
}
