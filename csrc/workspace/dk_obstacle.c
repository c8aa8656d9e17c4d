/*
 * dk_obstacle.c - segments against grown boxes and cylinders (see dk_obstacle.h).
 *
 * The operations are those of the check's numpy form, in its order (a division per
 * slab end, min/max, the 2D projection and hypot), so that a segment that grazes an
 * obstacle is judged the same way by both.
 */
#include <math.h>

#include "workspace/dk_obstacle.h"

/* Where a + t d enters (*t0) and leaves (*t1) [lo, hi] along one axis: -inf, inf when
   d = 0 and a is inside, inf, -inf when it is outside. */
static void slab(double a, double d, double lo, double hi, double *t0, double *t1)
{
    if (d == 0.0) {
        int inside = a >= lo && a <= hi;
        *t0 = inside ? -INFINITY : INFINITY;
        *t1 = inside ? INFINITY : -INFINITY;
        return;
    }
    double u = (lo - a) / d, v = (hi - a) / d;
    *t0 = u < v ? u : v;
    *t1 = u < v ? v : u;
}

static int all_finite(const double *v, ptrdiff_t n)
{
    for (ptrdiff_t i = 0; i < n; i++) {
        if (!isfinite(v[i]))
            return 0;
    }
    return 1;
}

static int segments_ok(const double *a, const double *b, ptrdiff_t n, const uint8_t *hit)
{
    return a != NULL && b != NULL && hit != NULL && n >= 0 && all_finite(a, 3 * n)
           && all_finite(b, 3 * n);
}

int dk_segments_hit_box(const double *a, const double *b, ptrdiff_t n, const double *lo,
                        const double *hi, double margin, uint8_t *hit)
{
    if (!segments_ok(a, b, n, hit) || lo == NULL || hi == NULL || !all_finite(lo, 3)
        || !all_finite(hi, 3) || !isfinite(margin) || margin < 0.0)
        return -DK_BAD_ARGUMENT;
    double glo[3], ghi[3];
    for (int i = 0; i < 3; i++) {
        if (lo[i] > hi[i])
            return -DK_BAD_ARGUMENT;
        glo[i] = lo[i] - margin;
        ghi[i] = hi[i] + margin;
    }
    for (ptrdiff_t k = 0; k < n; k++) {
        const double *p = a + 3 * k, *q = b + 3 * k;
        double enter = -INFINITY, leave = INFINITY;
        for (int i = 0; i < 3; i++) {
            double t0, t1;
            slab(p[i], q[i] - p[i], glo[i], ghi[i], &t0, &t1);
            if (t0 > enter)
                enter = t0;
            if (t1 < leave)
                leave = t1;
        }
        hit[k] = enter <= leave && leave >= 0.0 && enter <= 1.0;
    }
    return DK_OK;
}

int dk_segments_hit_cylinder(const double *a, const double *b, ptrdiff_t n, double cx,
                             double cy, double z_min, double z_max, double radius,
                             double margin, uint8_t *hit)
{
    if (!segments_ok(a, b, n, hit) || !isfinite(cx) || !isfinite(cy) || !isfinite(z_min)
        || !isfinite(z_max) || !isfinite(radius) || !isfinite(margin) || margin < 0.0
        || radius < 0.0 || z_min > z_max)
        return -DK_BAD_ARGUMENT;
    double reach = radius + margin;
    for (ptrdiff_t k = 0; k < n; k++) {
        const double *p = a + 3 * k, *q = b + 3 * k;
        double d[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]};
        double t0, t1;
        slab(p[2], d[2], z_min - margin, z_max + margin, &t0, &t1);
        double enter = t0 > 0.0 ? t0 : 0.0, leave = t1 < 1.0 ? t1 : 1.0;
        if (!(enter <= leave)) {
            hit[k] = 0;
            continue;
        }
        /* the part within the z range, seen from above, relative to the axis */
        double pa0 = p[0] + enter * d[0] - cx, pa1 = p[1] + enter * d[1] - cy;
        double pb0 = p[0] + leave * d[0] - cx, pb1 = p[1] + leave * d[1] - cy;
        double e0 = pb0 - pa0, e1 = pb1 - pa1;
        double ee = e0 * e0 + e1 * e1;
        double s = 0.0;
        if (ee > 0.0) {
            s = -(pa0 * e0 + pa1 * e1) / ee;
            s = s < 0.0 ? 0.0 : (s > 1.0 ? 1.0 : s);
        }
        hit[k] = hypot(pa0 + s * e0, pa1 + s * e1) <= reach;
    }
    return DK_OK;
}
