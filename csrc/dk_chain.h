/*
 * dk_chain.h - the one chain equation every kernel shares, and the blocking helpers.
 * Internal to csrc/.
 */
#ifndef DK_CHAIN_H
#define DK_CHAIN_H

#include "deltakins.h"
#include "dk_math.h"

/* The roots of A cos t + B sin t = C in closed form, scaled by rho^2 = A^2 + B^2:
   rho^2 cos t = A C - s B r,  rho^2 sin t = B C + s A r,  r = sqrt(A^2 + B^2 - C^2),
   s = +1 for the elbow-out root (the seed's first solution), -1 for elbow-in.
   Returns the discriminant A^2 + B^2 - C^2: negative means no real root (the
   numerators are then those of r = 0). */
DK_INLINE double dk_chain_root(double A, double B, double C, double s,
                               double *cn, double *sn)
{
    double disc = A * A + B * B - C * C;
    double r = sqrt(disc >= 0.0 ? disc : 0.0) * s;
    *cn = A * C - B * r;
    *sn = B * C + A * r;
    return disc;
}

/* Points are processed in blocks, transposed to one array per coordinate so that the
   kernels' loops have unit stride and vectorise. */
#define DK_BLOCK 256

/* Copy rows [0, nb) of an n x 3 array into three arrays; a row with a non-finite
   value is replaced by zeros and flagged in bad[] (1.0), others get 0.0. */
DK_INLINE void dk_gather3(const double *rows, int nb, double *a, double *b, double *c,
                          double *bad)
{
    for (int k = 0; k < nb; k++) {
        double u = rows[3 * k], v = rows[3 * k + 1], w = rows[3 * k + 2];
        int ok = dk_isfinite(u) & dk_isfinite(v) & dk_isfinite(w);
        a[k] = ok ? u : 0.0;
        b[k] = ok ? v : 0.0;
        c[k] = ok ? w : 0.0;
        bad[k] = ok ? 0.0 : 1.0;
    }
}

/* Status from a block's flags: nonfinite[k] != 0, else the chain bits in mask[k]
   (bit i = chain i) with the given code; returns whether the point failed. */
DK_INLINE int32_t dk_point_status(double nonfinite, double mask, int32_t code)
{
    if (nonfinite != 0.0)
        return DK_NONFINITE;
    int bits = (int)mask;
    return bits ? (code | (bits << DK_CHAIN_SHIFT)) : DK_OK;
}

/* The common argument check of the batch entry points. */
DK_INLINE int dk_args_bad(const dk_model *m, ptrdiff_t n, const void *in, int branch)
{
    return !m || n < 0 || (n > 0 && !in) || (branch != 0 && branch != 1);
}

/* Tool point to platform point: z_P = z_E + lE (seed eq. 3). */
DK_INLINE double dk_platform_z(const dk_model *m, double z_tool) { return z_tool + m->lE; }

#endif /* DK_CHAIN_H */
