/*
 * dk_chain.h - the one chain equation every kernel shares, and the blocking helpers.
 * Internal to csrc/.
 */
#ifndef DK_CHAIN_H
#define DK_CHAIN_H

#include "dk_kins.h"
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

/* A block is padded to a multiple of DK_LANES points (the widest vector: 8 doubles)
   and the kernels loop over whole multiples, so every point goes through the same
   vector code: no scalar remainder loop, whose roundings (where multiply-adds are
   fused) could differ in the last bit.  A point's result does not depend on where it
   stands in a batch, nor on how a batch is split between threads. */
#define DK_LANES 8

DK_INLINE int dk_padded(int nb) { return (nb + DK_LANES - 1) & ~(DK_LANES - 1); }

/* The largest inputs the kernels take: beyond these the squares in the chain
   equation would overflow (points) or the reduction of an angle would no longer be
   exact (joint angles).  No robot is that large; such input is refused by status. */
#define DK_MAX_COORDINATE 1e75  /* mm */
#define DK_MAX_ANGLE 1e15       /* deg */
#define DK_MAX_LENGTH 1e9       /* mm, for the model's lengths and radii */

/* Copy rows [0, nb) of an n x 3 array into three arrays, zero-padded to
   dk_padded(nb).  A row that cannot be used is replaced by zeros and flagged in
   bad[]: DK_NONFINITE for NaN or infinity, DK_OUT_OF_RANGE beyond +-limit; others
   get DK_OK. */
DK_INLINE void dk_gather3(const double *rows, int nb, double limit, double *a, double *b,
                          double *c, double *bad)
{
    for (int k = 0; k < nb; k++) {
        double u = rows[3 * k], v = rows[3 * k + 1], w = rows[3 * k + 2];
        int finite = dk_isfinite(u) & dk_isfinite(v) & dk_isfinite(w);
        int small = (fabs(u) <= limit) & (fabs(v) <= limit) & (fabs(w) <= limit);
        a[k] = small ? u : 0.0;
        b[k] = small ? v : 0.0;
        c[k] = small ? w : 0.0;
        double why = finite ? (double)DK_OUT_OF_RANGE : (double)DK_NONFINITE;
        bad[k] = small ? (double)DK_OK : why;
    }
    for (int k = nb; k < dk_padded(nb); k++)
        a[k] = b[k] = c[k] = 0.0;
}

/* Write rows [0, nb) of an n x 3 array from three arrays, NaN where st[k] is not
   DK_OK; copy st to status unless it is NULL; return the number of failed points. */
DK_INLINE ptrdiff_t dk_scatter3(double *rows, int nb, const double *a, const double *b,
                                const double *c, const int32_t *st, int32_t *status)
{
    ptrdiff_t failed = 0;
    for (int k = 0; k < nb; k++) {
        int ok = st[k] == DK_OK;
        rows[3 * k] = ok ? a[k] : NAN;
        rows[3 * k + 1] = ok ? b[k] : NAN;
        rows[3 * k + 2] = ok ? c[k] : NAN;
        failed += !ok;
    }
    if (status)
        for (int k = 0; k < nb; k++)
            status[k] = st[k];
    return failed;
}

/* A point's status: its input flag, else the chain bits in mask (bit i = chain i)
   with the given code. */
DK_INLINE int32_t dk_point_status(double input, double mask, int32_t code)
{
    if (input != 0.0)
        return (int32_t)input;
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
