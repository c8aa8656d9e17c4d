/*
 * dk_inverse.c - closed-form inverse kinematics: each chain independently solves
 * A cos(theta) + B sin(theta) = C (seed eq. 14) and takes the chosen root.
 */
#include "dk_kins.h"
#include "dk_chain.h"

/* One chain's constants, hoisted out of the loop: d = P + o, A = d.a, B = d.b. */
typedef struct ik_consts {
    double ox, oy, oz;  /* p_i - b_i + lE z (the tool-to-platform step folded in) */
    double ax, ay, az;  /* 2 l1 e1 */
    double bx, by, bz;  /* 2 l1 e2 */
    double c0;          /* l1^2 - l2^2 */
    double off;         /* deg */
} ik_consts;

static ik_consts ik_consts_of(const dk_chain *c, double lE)
{
    double k = 2.0 * c->l1;
    ik_consts q = {c->joint[0] - c->base[0], c->joint[1] - c->base[1],
                   c->joint[2] - c->base[2] + lE,
                   k * c->e1[0], k * c->e1[1], k * c->e1[2],
                   k * c->e2[0], k * c->e2[1], k * c->e2[2],
                   c->l1l1_l2l2, c->offset};
    return q;
}

/* One chain at one point, up to the division: the chain's root as (cos, sin)
   numerators (cn, sn), whose norm is rho^2 = A^2 + B^2 (the identity
   (AC - sBr)^2 + (BC + sAr)^2 = (A^2 + B^2)^2 when r^2 = A^2 + B^2 - C^2), so that
   atan2(sn, cn) takes the half-angle form of dk_atan2_norm; and `bit` added to *bad
   when the chain cannot reach. */
typedef struct ik_root {
    double cn, sn, num, den;
    int shift;
} ik_root;

DK_INLINE ik_root ik_prepare(const ik_consts *k, double s, double x, double y, double z,
                             double *bad, double bit)
{
    double dx = x + k->ox, dy = y + k->oy, dz = z + k->oz;
    double A = dx * k->ax + dy * k->ay + dz * k->az;
    double B = dx * k->bx + dy * k->by + dz * k->bz;
    double C = k->c0 + (dx * dx + dy * dy + dz * dz);
    ik_root q;
    double disc = dk_chain_root(A, B, C, s, &q.cn, &q.sn);
    *bad += disc >= 0.0 ? 0.0 : bit;
    dk_atan2_norm_prepare(q.sn, q.cn, A * A + B * B, &q.num, &q.den, &q.shift);
    return q;
}

DK_INLINE double ik_finish(const ik_consts *k, const ik_root *q, double ratio,
                           int with_offset)
{
    double t = dk_rad2deg(dk_atan2_norm_finish(q->sn, q->cn, ratio, q->shift));
    return with_offset ? dk_wrap180(t - k->off) : t;
}

/* All three chains in one loop, their divisions side by side: three independent
   dependency chains per iteration keep the vector units and the divider busy.
   with_offset is a constant at each call, so the compiler emits a loop without the
   offset-and-wrap work for the nominal model. */
DK_INLINE void ik_loop(const dk_model *m, double s, int nb, const double *restrict x,
                       const double *restrict y, const double *restrict z,
                       double *restrict t0, double *restrict t1, double *restrict t2,
                       double *restrict unreach, int with_offset)
{
    const ik_consts k0 = ik_consts_of(&m->chain[0], m->lE);
    const ik_consts k1 = ik_consts_of(&m->chain[1], m->lE);
    const ik_consts k2 = ik_consts_of(&m->chain[2], m->lE);
    nb &= ~(DK_LANES - 1);  /* padded by the caller; tells the compiler so */
    for (int i = 0; i < nb; i++) {
        double bad = 0.0;
        ik_root q0 = ik_prepare(&k0, s, x[i], y[i], z[i], &bad, 1.0);
        ik_root q1 = ik_prepare(&k1, s, x[i], y[i], z[i], &bad, 2.0);
        ik_root q2 = ik_prepare(&k2, s, x[i], y[i], z[i], &bad, 4.0);
        double w0 = q0.num / q0.den, w1 = q1.num / q1.den, w2 = q2.num / q2.den;
        t0[i] = ik_finish(&k0, &q0, w0, with_offset);
        t1[i] = ik_finish(&k1, &q1, w1, with_offset);
        t2[i] = ik_finish(&k2, &q2, w2, with_offset);
        unreach[i] = bad;
    }
}

DK_KERNEL
static void ik_block(const dk_model *m, double s, int nb, const double *restrict x,
                     const double *restrict y, const double *restrict z,
                     double *restrict t0, double *restrict t1, double *restrict t2,
                     double *restrict unreach)
{
    int offsets = m->chain[0].offset != 0.0 || m->chain[1].offset != 0.0 ||
                  m->chain[2].offset != 0.0;
    if (offsets)
        ik_loop(m, s, nb, x, y, z, t0, t1, t2, unreach, 1);
    else
        ik_loop(m, s, nb, x, y, z, t0, t1, t2, unreach, 0);
}

ptrdiff_t dk_inverse(const dk_model *m, ptrdiff_t n, const double *xyz, double *theta,
                     int32_t *status, int branch)
{
    if (dk_args_bad(m, n, xyz, branch) || (n > 0 && !theta))
        return -DK_BAD_ARGUMENT;
    /* (with theta negated, LinuxCNC's frame reaches the same assembly by the other root) */
    const double s = (branch == DK_ELBOW_OUT) == (m->frame != DK_FRAME_ROTARYDELTA) ? 1.0 : -1.0;
    double x[DK_BLOCK], y[DK_BLOCK], z[DK_BLOCK];
    double input[DK_BLOCK];
    double t0[DK_BLOCK], t1[DK_BLOCK], t2[DK_BLOCK], unreach[DK_BLOCK];
    ptrdiff_t failed = 0;
    for (ptrdiff_t start = 0; start < n; start += DK_BLOCK) {
        int nb = n - start < DK_BLOCK ? (int)(n - start) : DK_BLOCK;
        dk_gather3(xyz + 3 * start, nb, DK_MAX_COORDINATE, x, y, z, input);
        ik_block(m, s, dk_padded(nb), x, y, z, t0, t1, t2, unreach);
        int32_t st[DK_BLOCK];
        for (int k = 0; k < nb; k++)
            st[k] = dk_point_status(input[k], unreach[k], DK_UNREACHABLE);
        failed += dk_scatter3(theta + 3 * start, nb, t0, t1, t2, st,
                              status ? status + start : NULL);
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
