/*
 * dk_inverse.c - closed-form inverse kinematics: each chain independently solves
 * A cos(theta) + B sin(theta) = C (seed eq. 14) and takes the chosen root.
 */
#include "deltakins.h"
#include "dk_chain.h"

/* One chain over a block: the joint angle (deg) of every point, NaN where the chain
   cannot reach, and `bit` added to unreach[k] there.  Constants are hoisted into
   locals so that the loop has no memory dependence on the model and vectorises. */
DK_INLINE void ik_chain_block(const dk_chain *c, double lE, double s, int nb,
                              const double *restrict x, const double *restrict y,
                              const double *restrict z, double *restrict theta,
                              double *restrict unreach, double bit)
{
    const double ox = c->joint[0] - c->base[0];
    const double oy = c->joint[1] - c->base[1];
    const double oz = c->joint[2] - c->base[2] + lE;
    const double k = 2.0 * c->l1;
    const double ax = k * c->e1[0], ay = k * c->e1[1], az = k * c->e1[2];
    const double bx = k * c->e2[0], by = k * c->e2[1], bz = k * c->e2[2];
    const double c0 = c->l1l1_l2l2, off = c->offset;
    for (int i = 0; i < nb; i++) {
        double dx = x[i] + ox, dy = y[i] + oy, dz = z[i] + oz;
        double A = dx * ax + dy * ay + dz * az;
        double B = dx * bx + dy * by + dz * bz;
        double C = c0 + (dx * dx + dy * dy + dz * dz);
        double cn, sn;
        double disc = dk_chain_root(A, B, C, s, &cn, &sn);
        double t = dk_wrap180(dk_rad2deg(dk_atan2(sn, cn)) - off);
        int ok = disc >= 0.0;
        theta[i] = ok ? t : NAN;
        unreach[i] += ok ? 0.0 : bit;
    }
}

DK_KERNEL
static void ik_block(const dk_model *m, double s, int nb, const double *restrict x,
                     const double *restrict y, const double *restrict z,
                     double *restrict t0, double *restrict t1, double *restrict t2,
                     double *restrict unreach)
{
    for (int i = 0; i < nb; i++)
        unreach[i] = 0.0;
    ik_chain_block(&m->chain[0], m->lE, s, nb, x, y, z, t0, unreach, 1.0);
    ik_chain_block(&m->chain[1], m->lE, s, nb, x, y, z, t1, unreach, 2.0);
    ik_chain_block(&m->chain[2], m->lE, s, nb, x, y, z, t2, unreach, 4.0);
}

ptrdiff_t dk_inverse(const dk_model *m, ptrdiff_t n, const double *xyz, double *theta,
                     int32_t *status, int branch)
{
    if (dk_args_bad(m, n, xyz, branch) || (n > 0 && !theta))
        return -DK_BAD_ARGUMENT;
    const double s = branch == DK_ELBOW_OUT ? 1.0 : -1.0;
    double x[DK_BLOCK], y[DK_BLOCK], z[DK_BLOCK], nonfinite[DK_BLOCK];
    double t0[DK_BLOCK], t1[DK_BLOCK], t2[DK_BLOCK], unreach[DK_BLOCK];
    ptrdiff_t failed = 0;
    for (ptrdiff_t start = 0; start < n; start += DK_BLOCK) {
        int nb = n - start < DK_BLOCK ? (int)(n - start) : DK_BLOCK;
        dk_gather3(xyz + 3 * start, nb, x, y, z, nonfinite);
        ik_block(m, s, nb, x, y, z, t0, t1, t2, unreach);
        double *out = theta + 3 * start;
        for (int k = 0; k < nb; k++) {
            int32_t st = dk_point_status(nonfinite[k], unreach[k], DK_UNREACHABLE);
            int ok = st == DK_OK;
            out[3 * k] = ok ? t0[k] : NAN;
            out[3 * k + 1] = ok ? t1[k] : NAN;
            out[3 * k + 2] = ok ? t2[k] : NAN;
            if (status)
                status[start + k] = st;
            failed += !ok;
        }
    }
    return failed;
}

int dk_inverse1(const dk_model *m, double x, double y, double z, double *theta3,
                int branch)
{
    double p[3] = {x, y, z};
    int32_t st;
    ptrdiff_t r = dk_inverse(m, 1, p, theta3, &st, branch);
    return r < 0 ? (int)-r : (int)st;
}
