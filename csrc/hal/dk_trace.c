/*
 * dk_trace.c - a run's trace, a chunk of rows at a time (dk_trace.h): one pass over
 * the rows where numpy made a dozen (the finite test, the joint rates, the path error).
 */
#include <math.h>

#include "hal/dk_trace.h"

static int all_finite(const double *v, ptrdiff_t count)
{
    for (ptrdiff_t c = 0; c < count; c++) {
        if (!isfinite(v[c]))
            return 0;
    }
    return 1;
}

/* How many leading rows are finite where the trace needs them to be. */
static ptrdiff_t finite_rows(ptrdiff_t n, ptrdiff_t wc, ptrdiff_t wp, ptrdiff_t width,
                             const double *cmd, const double *fb, const double *pts,
                             const double *fb_xyz)
{
    for (ptrdiff_t i = 0; i < n; i++) {
        if (!all_finite(cmd + i * wc, 3) || !all_finite(fb + i * wc, 3)
            || !all_finite(pts + i * wp, width) || !all_finite(fb_xyz + 3 * i, 3))
            return i;
    }
    return n;
}

/* The rates' peaks over rows [0, k), row 0 following prev where there is one. */
static void rate_peaks(ptrdiff_t k, ptrdiff_t wc, ptrdiff_t width, const double *t,
                       const double *cmd, int has_prev, double prev_t,
                       const double *prev_cmd, double *peak)
{
    for (ptrdiff_t c = 0; c < width; c++) {
        double top = -INFINITY;
        int any = 0, nan = 0;
        for (ptrdiff_t i = has_prev ? 0 : 1; i < k; i++) {
            double t0 = i > 0 ? t[i - 1] : prev_t;
            double c0 = i > 0 ? cmd[(i - 1) * wc + c] : prev_cmd[c];
            double dt = t[i] - t0;
            if (!(dt > 1e-12))
                continue;
            double rate = fabs(cmd[i * wc + c] - c0) / dt;
            any = 1;
            if (isnan(rate))
                nan = 1;
            else if (rate > top)
                top = rate;
        }
        if (any && !nan)
            peak[c] = fmax(peak[c], top);
    }
}

ptrdiff_t dk_trace_chunk(ptrdiff_t n, ptrdiff_t wc, ptrdiff_t wp, ptrdiff_t width,
                         const double *t, const double *cmd, const double *fb,
                         const double *pts, const double *fb_xyz, int32_t *has_prev,
                         double *prev_t, double *prev_cmd, double *max_err, double *peak)
{
    if (n < 0 || wc < 3 || width < 3 || width > wc || width > wp || !t || !cmd || !fb
        || !pts || !fb_xyz || !has_prev || !prev_t || !prev_cmd || !max_err || !peak)
        return -DK_BAD_ARGUMENT;
    ptrdiff_t k = finite_rows(n, wc, wp, width, cmd, fb, pts, fb_xyz);
    if (k == 0)
        return 0;
    double worst = *max_err;
    for (ptrdiff_t i = 0; i < k; i++) {
        const double *a = fb_xyz + 3 * i, *b = pts + i * wp;
        double dx = a[0] - b[0], dy = a[1] - b[1], dz = a[2] - b[2];
        double err = sqrt((dx * dx + dy * dy) + dz * dz);
        if (err > worst)
            worst = err;
    }
    *max_err = worst;
    rate_peaks(k, wc, width, t, cmd, *has_prev, *prev_t, prev_cmd, peak);
    *has_prev = 1;
    *prev_t = t[k - 1];
    for (ptrdiff_t c = 0; c < wc; c++)
        prev_cmd[c] = cmd[(k - 1) * wc + c];
    return k;
}
