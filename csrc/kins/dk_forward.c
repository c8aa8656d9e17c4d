/*
 * dk_forward.c - closed-form forward kinematics: the platform point is where three
 * spheres meet, each centred at an elbow moved back by its platform joint offset
 * (s_i = b_i + l1_i a_i - p_i) with radius l2_i.
 *
 * Relative to s_0, the differences of the sphere equations give two planes
 * u_j . q = h_j (u_j = s_j - s_0, h_j = (|u_j|^2 + l2_0^2 - l2_j^2) / 2); their line
 * meets the plane of the centres at q0 = (h_1 (u_2 x e) + h_2 (e x u_1)) / |e|^2 with
 * e = u_1 x u_2, and the two solutions are q0 +- e sqrt(l2_0^2 - |q0|^2) / |e|.
 * This form holds for arbitrary centres and radii, i.e. for the exact model.
 */
#include "dk_kins.h"
#include "dk_chain.h"

/* Centres closer to collinear than this (sine of the angle between u_1 and u_2,
   squared) have no well-defined intersection: the pose is reported singular. */
#define DK_COLLINEAR_SIN2 1e-24

typedef struct fk_chain_consts {
    double kx, ky, kz;  /* b_i - p_i */
    double ax, ay, az;  /* l1 e1 */
    double bx, by, bz;  /* l1 e2 */
    double off;         /* deg */
} fk_chain_consts;

static fk_chain_consts fk_consts(const dk_chain *c)
{
    fk_chain_consts k = {
        c->base[0] - c->joint[0], c->base[1] - c->joint[1], c->base[2] - c->joint[2],
        c->l1 * c->e1[0], c->l1 * c->e1[1], c->l1 * c->e1[2],
        c->l1 * c->e2[0], c->l1 * c->e2[1], c->l1 * c->e2[2],
        c->offset};
    return k;
}

/* The sphere centre of one chain at joint angle t (deg). */
DK_INLINE void fk_centre(const fk_chain_consts *k, double t, double *sx, double *sy,
                         double *sz)
{
    double sn, cs;
    dk_sincosd(t + k->off, &sn, &cs);
    *sx = k->kx + cs * k->ax + sn * k->bx;
    *sy = k->ky + cs * k->ay + sn * k->by;
    *sz = k->kz + cs * k->az + sn * k->bz;
}

/* fail[k]: 0 ok, 1 the spheres do not meet, 2 the centres are collinear. */
DK_KERNEL
static void fk_block(const dk_model *m, double below, int nb, const double *restrict t0,
                     const double *restrict t1, const double *restrict t2,
                     double *restrict x, double *restrict y, double *restrict z,
                     double *restrict fail)
{
    const fk_chain_consts k0 = fk_consts(&m->chain[0]);
    const fk_chain_consts k1 = fk_consts(&m->chain[1]);
    const fk_chain_consts k2 = fk_consts(&m->chain[2]);
    const double r0 = m->chain[0].l2 * m->chain[0].l2;
    const double d1 = r0 - m->chain[1].l2 * m->chain[1].l2;
    const double d2 = r0 - m->chain[2].l2 * m->chain[2].l2;
    const double lE = m->lE;
    nb &= ~(DK_LANES - 1);  /* padded by the caller; tells the compiler so */
    for (int i = 0; i < nb; i++) {
        double s0x, s0y, s0z, s1x, s1y, s1z, s2x, s2y, s2z;
        fk_centre(&k0, t0[i], &s0x, &s0y, &s0z);
        fk_centre(&k1, t1[i], &s1x, &s1y, &s1z);
        fk_centre(&k2, t2[i], &s2x, &s2y, &s2z);
        double ux = s1x - s0x, uy = s1y - s0y, uz = s1z - s0z;
        double vx = s2x - s0x, vy = s2y - s0y, vz = s2z - s0z;
        double uu = ux * ux + uy * uy + uz * uz, vv = vx * vx + vy * vy + vz * vz;
        double ex = uy * vz - uz * vy, ey = uz * vx - ux * vz, ez = ux * vy - uy * vx;
        double ee = ex * ex + ey * ey + ez * ez;
        int flat = !(ee > DK_COLLINEAR_SIN2 * uu * vv);
        double inv_ee = 1.0 / (flat ? 1.0 : ee);
        double h1 = 0.5 * (uu + d1), h2 = 0.5 * (vv + d2);
        /* q0 = (h1 (v x e) + h2 (e x u)) / |e|^2 */
        double qx = (h1 * (vy * ez - vz * ey) + h2 * (ey * uz - ez * uy)) * inv_ee;
        double qy = (h1 * (vz * ex - vx * ez) + h2 * (ez * ux - ex * uz)) * inv_ee;
        double qz = (h1 * (vx * ey - vy * ex) + h2 * (ex * uy - ey * ux)) * inv_ee;
        double hh = r0 - (qx * qx + qy * qy + qz * qz);
        int meet = hh >= 0.0;
        /* Step along e away from the plane of the centres, downwards for "below". */
        double h = sqrt(meet ? hh : 0.0) * sqrt(inv_ee);
        double step = (ez > 0.0 ? -below : below) * h;
        double px = s0x + qx + step * ex, py = s0y + qy + step * ey;
        double pz = s0z + qz + step * ez;
        int ok = meet & !flat;
        x[i] = ok ? px : NAN;
        y[i] = ok ? py : NAN;
        z[i] = ok ? pz - lE : NAN;
        double why = meet ? 0.0 : 1.0;
        fail[i] = flat ? 2.0 : why;
    }
}

ptrdiff_t dk_forward(const dk_model *m, ptrdiff_t n, const double *theta, double *xyz,
                     int32_t *status, int branch)
{
    if (dk_args_bad(m, n, theta, branch) || (n > 0 && !xyz))
        return -DK_BAD_ARGUMENT;
    const double below = branch == DK_PLATFORM_BELOW ? 1.0 : -1.0;
    double t0[DK_BLOCK], t1[DK_BLOCK], t2[DK_BLOCK];
    double input[DK_BLOCK];
    double x[DK_BLOCK], y[DK_BLOCK], z[DK_BLOCK], fail[DK_BLOCK];
    ptrdiff_t failed = 0;
    for (ptrdiff_t start = 0; start < n; start += DK_BLOCK) {
        int nb = n - start < DK_BLOCK ? (int)(n - start) : DK_BLOCK;
        dk_gather3(theta + 3 * start, nb, DK_MAX_ANGLE, t0, t1, t2, input);
        fk_block(m, below, dk_padded(nb), t0, t1, t2, x, y, z, fail);
        int32_t st[DK_BLOCK];
        for (int k = 0; k < nb; k++)
            st[k] = input[k] != 0.0   ? (int32_t)input[k]
                    : fail[k] == 2.0  ? DK_SINGULAR
                    : fail[k] == 1.0  ? DK_UNREACHABLE
                                      : DK_OK;
        failed += dk_scatter3(xyz + 3 * start, nb, x, y, z, st, status ? status + start : NULL);
    }
    return failed;
}

int dk_forward1(const dk_model *m, double t0, double t1, double t2, double *xyz3,
                int branch)
{
    double t[3] = {t0, t1, t2};
    int32_t st;
    ptrdiff_t r = dk_forward(m, 1, t, xyz3, &st, branch);
    return r < 0 ? (int)-r : (int)st;
}
