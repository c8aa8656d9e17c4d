/*
 * dk_workspace.c - the workspace scan: at every point the inverse kinematics
 * (dk_inverse), the active and passive joint limits, the conditioning of J, the
 * determinants of J_x and J_theta, and the speed and force the joints can give the
 * tool in every direction; over points, over a grid (with per-slice statistics) and
 * along rays (where a set is left, bisected).  See dk_workspace.h.
 *
 * Points go through in blocks of DK_BLOCK: the inverse kinematics first (AoS, as
 * dk_inverse takes them), then one branch-free loop over the block in SoA form that
 * the compiler vectorises (DK_KERNEL: picked per instruction set at load time).
 */
#include "dk_workspace.h"
#include "kins/dk_chain.h"

#define WS_B DK_BLOCK
#define WS_SQRT3 1.7320508075688772

/* One chain's constants for the kernel. */
typedef struct ws_chain {
    double e1[3], e2[3], axis[3];
    double base[3], joint[3];
    double l1, off;
    double q;           /* l1 / l1 of chain 0: the conditioning's row scale */
    double jmin, jmax;  /* deg */
    double vl;          /* mm/s per unit |f^ . a'|: max_velocity (rad/s) * l1 */
    double tau;         /* N mm */
} ws_chain;

typedef struct ws_consts {
    ws_chain c[3];
    double lE;
    double swing_max, elbow_min, elbow_max, min_cond;
    int branch;
} ws_consts;

/* A block's results, SoA. */
typedef struct ws_block {
    double flags[WS_B];
    double cond[WS_B], detx[WS_B], dett[WS_B], speed[WS_B], force[WS_B];
    double redo[WS_B];  /* 1.0: the conditioning is to be redone by Jacobi */
} ws_block;

DK_INLINE double dk_min(double a, double b) { return a < b ? a : b; }
DK_INLINE double dk_max(double a, double b) { return a > b ? a : b; }

static int bad_number(double v) { return v != v; }

/* Check the limits and fold them with the model into the kernel's constants. */
static int ws_setup(const dk_model *m, const dk_ws_limits *lim, ws_consts *K)
{
    if (!m || !lim)
        return 0;
    if (lim->branch != DK_ELBOW_OUT && lim->branch != DK_ELBOW_IN)
        return 0;
    if (bad_number(lim->swing_max) || bad_number(lim->elbow_min) ||
        bad_number(lim->elbow_max) || lim->elbow_min > lim->elbow_max ||
        !(lim->min_conditioning >= 0.0 && lim->min_conditioning <= 1.0))
        return 0;
    for (int i = 0; i < 3; i++) {
        const dk_chain *c = &m->chain[i];
        ws_chain *w = &K->c[i];
        if (bad_number(lim->joint_min[i]) || bad_number(lim->joint_max[i]) ||
            lim->joint_min[i] > lim->joint_max[i] ||
            !(lim->max_velocity[i] >= 0.0) || !(lim->max_torque[i] >= 0.0))
            return 0;
        for (int j = 0; j < 3; j++) {
            w->e1[j] = c->e1[j];
            w->e2[j] = c->e2[j];
            w->axis[j] = c->axis[j];
            w->base[j] = c->base[j];
            w->joint[j] = c->joint[j];
        }
        w->l1 = c->l1;
        w->off = c->offset;
        w->q = c->l1 / m->chain[0].l1;
        w->jmin = lim->joint_min[i];
        w->jmax = lim->joint_max[i];
        w->vl = lim->max_velocity[i] * (DK_DEG2RAD_HI + DK_DEG2RAD_LO) * c->l1;
        w->tau = lim->max_torque[i] * 1000.0;
    }
    K->lE = m->lE;
    K->swing_max = lim->swing_max;
    K->elbow_min = lim->elbow_min;
    K->elbow_max = lim->elbow_max;
    K->min_cond = lim->min_conditioning;
    K->branch = lim->branch;
    return 1;
}

/* One chain at one point: the unit forearm u, g = u . a' (a' = d a / d theta), and
   the chain's limits folded into *jok (active) and *pok (passive) as 0.0 / 1.0. */
typedef struct ws_pose {
    double u[3];
    double g;
} ws_pose;

DK_INLINE ws_pose ws_chain_pose(const ws_chain *c, double swing_max, double elbow_min,
                                double elbow_max, double X, double Y, double Zp, double t,
                                double *jok, double *pok)
{
    double st, ct;
    dk_sincosd(t + c->off, &st, &ct);
    double P[3] = {X, Y, Zp};
    double a[3], da[3], f[3];
    for (int j = 0; j < 3; j++) {
        a[j] = ct * c->e1[j] + st * c->e2[j];
        da[j] = -st * c->e1[j] + ct * c->e2[j];
        f[j] = P[j] + c->joint[j] - (c->base[j] + c->l1 * a[j]);
    }
    double ff = f[0] * f[0] + f[1] * f[1] + f[2] * f[2];
    double inv = 1.0 / sqrt(ff > 0.0 ? ff : 1.0);
    ws_pose p;
    for (int j = 0; j < 3; j++)
        p.u[j] = f[j] * inv;
    p.g = p.u[0] * da[0] + p.u[1] * da[1] + p.u[2] * da[2];
    /* the passive joints, as dk_passive */
    double fa = f[0] * c->axis[0] + f[1] * c->axis[1] + f[2] * c->axis[2];
    double f1 = f[0] * c->e1[0] + f[1] * c->e1[1] + f[2] * c->e1[2];
    double f2 = f[0] * c->e2[0] + f[1] * c->e2[1] + f[2] * c->e2[2];
    double sw = dk_rad2deg(dk_atan2(fa, sqrt(f1 * f1 + f2 * f2)));
    double axf[3] = {a[1] * f[2] - a[2] * f[1], a[2] * f[0] - a[0] * f[2],
                     a[0] * f[1] - a[1] * f[0]};
    double ya = axf[0] * c->axis[0] + axf[1] * c->axis[1] + axf[2] * c->axis[2];
    double xa = -(a[0] * f[0] + a[1] * f[1] + a[2] * f[2]);
    double el = dk_rad2deg(dk_atan2(ya, xa));
    int passive = (fabs(sw) <= swing_max) & (el >= elbow_min) & (el <= elbow_max);
    int active = (t >= c->jmin) & (t <= c->jmax);
    *pok = passive ? *pok : 0.0;
    *jok = active ? *jok : 0.0;
    return p;
}

DK_INLINE void cross3(const double *u, const double *v, double *w)
{
    w[0] = u[1] * v[2] - u[2] * v[1];
    w[1] = u[2] * v[0] - u[0] * v[2];
    w[2] = u[0] * v[1] - u[1] * v[0];
}

DK_INLINE double dot3(const double *u, const double *v)
{
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
}

/* 1/cond of W = diag(k) U (rows k_i u_i, |u_i| = 1) from the invariants of the Gram
   matrix G = W W^T, whose eigenvalues are the squared singular values l1 >= l2 >= l3:
   c1 = l1 l2 + l1 l3 + l2 l3 is the sum of the squared 2x2 minors of W (the squared
   cross products of its rows, n_i = |u_{i+1} x u_{i+2}|^2), c0 = l1 l2 l3 = det(W)^2.
   l1 by the trigonometric solution of the characteristic cubic (accurate unless the
   two largest coincide), then l2 + l3 = (c1 - c0 / l1) / l1 and l2 l3 = c0 / l1 give
   l2 without the cancellation the trigonometric l2 suffers when l2, l3 << l1; and
   1/cond = sqrt(l3 / l1) = |det W| / (l1 sqrt(l2)).  Where two eigenvalues nearly
   coincide (the z axis of the nominal robot, isotropic poses) the roots lose half
   their digits: *degenerate is set there and the caller redoes the point with
   ws_conditioning_jacobi. */
DK_INLINE double ws_conditioning(const double k[3], const double *u0, const double *u1,
                                 const double *u2, double detU, const double n[3],
                                 double *degenerate)
{
    double g00 = k[0] * k[0], g11 = k[1] * k[1], g22 = k[2] * k[2];
    double g01 = k[0] * k[1] * dot3(u0, u1);
    double g02 = k[0] * k[2] * dot3(u0, u2);
    double g12 = k[1] * k[2] * dot3(u1, u2);
    double qq = (g00 + g11 + g22) * (1.0 / 3.0);
    double b0 = g00 - qq, b1 = g11 - qq, b2 = g22 - qq;
    double p1 = g01 * g01 + g02 * g02 + g12 * g12;
    double p = sqrt((b0 * b0 + b1 * b1 + b2 * b2 + 2.0 * p1) * (1.0 / 6.0));
    double detB = b0 * (b1 * b2 - g12 * g12) - g01 * (g01 * b2 - g12 * g02) +
                  g02 * (g01 * g12 - b1 * g02);
    double pp = p > 0.0 ? p : 1.0;
    double r = detB / (2.0 * pp * pp * pp);
    r = p > 0.0 ? r : 1.0;
    r = r > 1.0 ? 1.0 : (r < -1.0 ? -1.0 : r);
    double phi = dk_atan2(sqrt((1.0 - r) * (1.0 + r)), r) * (1.0 / 3.0);
    double sp, cp;
    dk_sincosd(dk_rad2deg(phi), &sp, &cp);
    double l1 = qq + 2.0 * p * cp;
    double detW = k[0] * k[1] * k[2] * detU;
    double m12 = k[1] * k[2], m20 = k[2] * k[0], m01 = k[0] * k[1];
    double c1 = m12 * m12 * n[0] + m20 * m20 * n[1] + m01 * m01 * n[2];
    double l1s = l1 > 0.0 ? l1 : 1.0;
    double prod = detW * detW / l1s;        /* l2 l3 */
    double sum = (c1 - prod) / l1s;         /* l2 + l3 */
    double disc = sum * sum - 4.0 * prod;
    double l2 = 0.5 * (sum + sqrt(disc > 0.0 ? disc : 0.0));
    /* two eigenvalues within 1 % of each other: there the roots of the cubic (or of
       the quadratic) lose half their digits; such points are redone by Jacobi */
    double close23 = disc < 1e-4 * sum * sum ? 1.0 : 0.0;
    double close12 = (1.0 - r) * (1.0 + r) < 1e-4 ? 1.0 : 0.0;
    *degenerate = close23 + close12;
    double den = l1 * sqrt(l2 > 0.0 ? l2 : 0.0);
    double c = fabs(detW) / (den > 0.0 ? den : 1.0);
    c = den > 0.0 ? c : 0.0;
    return c < 1.0 ? c : 1.0;
}

/* 1/cond(J) of one point by Jacobi, for the points ws_conditioning cannot do well. */
static double ws_conditioning_jacobi(const ws_consts *K, double x, double y, double z,
                                     double t0, double t1, double t2)
{
    double jok = 1.0, pok = 1.0, Zp = z + K->lE;
    const double t[3] = {t0, t1, t2};
    ws_pose p[3];
    for (int i = 0; i < 3; i++)
        p[i] = ws_chain_pose(&K->c[i], K->swing_max, K->elbow_min, K->elbow_max, x, y, Zp,
                             t[i], &jok, &pok);
    double q[3] = {K->c[0].q * p[0].g, K->c[1].q * p[1].g, K->c[2].q * p[2].g};
    double kk[3] = {q[1] * q[2], q[0] * q[2], q[0] * q[1]};
    double W[3][3], sv[3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++)
            W[i][j] = kk[i] * p[i].u[j];
    dk_sv3(W, sv);
    double hi = fmax(sv[0], fmax(sv[1], sv[2])), lo = fmin(sv[0], fmin(sv[1], sv[2]));
    return hi > 0.0 ? lo / hi : 0.0;
}

DK_KERNEL
static void ws_kernel(const ws_consts *K, int nb, const double *restrict x,
                      const double *restrict y, const double *restrict z,
                      const double *restrict t0, const double *restrict t1,
                      const double *restrict t2, const double *restrict ok,
                      ws_block *restrict o)
{
    const ws_chain ch0 = K->c[0], ch1 = K->c[1], ch2 = K->c[2];
    const ws_chain *c0 = &ch0, *c1 = &ch1, *c2 = &ch2;
    const double lE = K->lE;
    const double smax = K->swing_max, emin = K->elbow_min, emax = K->elbow_max;
    nb &= ~(DK_LANES - 1);  /* padded by the caller */
    for (int k = 0; k < nb; k++) {
        double jok = 1.0, pok = 1.0;
        double Zp = z[k] + lE;
        ws_pose p0 = ws_chain_pose(c0, smax, emin, emax, x[k], y[k], Zp, t0[k], &jok, &pok);
        ws_pose p1 = ws_chain_pose(c1, smax, emin, emax, x[k], y[k], Zp, t1[k], &jok, &pok);
        ws_pose p2 = ws_chain_pose(c2, smax, emin, emax, x[k], y[k], Zp, t2[k], &jok, &pok);
        double x12[3], x20[3], x01[3];
        cross3(p1.u, p2.u, x12);
        cross3(p2.u, p0.u, x20);
        cross3(p0.u, p1.u, x01);
        double detU = dot3(p0.u, x12);
        double q0 = c0->q * p0.g, q1 = c1->q * p1.g, q2 = c2->q * p2.g;
        double kk[3] = {q1 * q2, q0 * q2, q0 * q1};
        double nn[3] = {dot3(x12, x12), dot3(x20, x20), dot3(x01, x01)};
        double degenerate;
        double cinv = ws_conditioning(kk, p0.u, p1.u, p2.u, detU, nn, &degenerate);
        double a0 = fabs(p0.g), a1 = fabs(p1.g), a2 = fabs(p2.g);
        double v0 = c0->vl * a0, v1 = c1->vl * a1, v2 = c2->vl * a2;
        double v = dk_min(v0, dk_min(v1, v2));
        /* |J e_i| = l1_i |g_i| |u_{i+1} x u_{i+2}| / |det U| */
        double d0 = c0->l1 * a0 * sqrt(nn[0]);
        double d1 = c1->l1 * a1 * sqrt(nn[1]);
        double d2 = c2->l1 * a2 * sqrt(nn[2]);
        double w0 = d0 > 0.0 ? c0->tau / (d0 > 0.0 ? d0 : 1.0) : INFINITY;
        double w1 = d1 > 0.0 ? c1->tau / (d1 > 0.0 ? d1 : 1.0) : INFINITY;
        double w2 = d2 > 0.0 ? c2->tau / (d2 > 0.0 ? d2 : 1.0) : INFINITY;
        double adet = fabs(detU);
        double F = adet > 0.0 ? adet * dk_min(w0, dk_min(w1, w2)) : 0.0;
        o->redo[k] = degenerate;
        o->flags[k] = ok[k] * (1.0 + 2.0 * jok + 4.0 * pok);
        o->cond[k] = cinv;
        o->detx[k] = detU;
        o->dett[k] = p0.g * p1.g * p2.g;
        o->speed[k] = v;
        o->force[k] = F;
    }
}

/* nb <= WS_B points (AoS, mm) through the inverse kinematics and the kernel.  Rows the
   inverse kinematics cannot solve get flags 0 (their values are to be ignored); the
   others are packed together first, so that the kernel only works on those.  Unless
   `all`, so are the points beyond the active joint limits: their flags are
   DK_WS_REACHABLE alone. */
static void ws_eval(const dk_model *m, const ws_consts *K, int nb, const double *xyz,
                    ws_block *o, int all)
{
    double theta[3 * WS_B];
    int32_t st[WS_B];
    double x[WS_B], y[WS_B], z[WS_B], t0[WS_B], t1[WS_B], t2[WS_B], ok[WS_B];
    int idx[WS_B];
    ws_block packed;
    dk_inverse(m, nb, xyz, theta, st, K->branch);
    int na = 0;
    for (int k = 0; k < nb; k++) {
        o->flags[k] = 0.0;
        if (st[k] != DK_OK)
            continue;
        if (!all) {
            const double *t = theta + 3 * k;
            int inside = 1;
            for (int i = 0; i < 3; i++)
                inside &= (t[i] >= K->c[i].jmin) & (t[i] <= K->c[i].jmax);
            if (!inside) {
                o->flags[k] = (double)DK_WS_REACHABLE;
                continue;
            }
        }
        x[na] = xyz[3 * k];
        y[na] = xyz[3 * k + 1];
        z[na] = xyz[3 * k + 2];
        t0[na] = theta[3 * k];
        t1[na] = theta[3 * k + 1];
        t2[na] = theta[3 * k + 2];
        ok[na] = 1.0;
        idx[na++] = k;
    }
    if (na == 0)
        return;
    int np = dk_padded(na);
    for (int k = na; k < np; k++)
        x[k] = y[k] = z[k] = t0[k] = t1[k] = t2[k] = ok[k] = 0.0;
    ws_kernel(K, np, x, y, z, t0, t1, t2, ok, &packed);
    for (int a = 0; a < na; a++) {
        int k = idx[a];
        if (packed.redo[a] != 0.0)
            packed.cond[a] = ws_conditioning_jacobi(K, x[a], y[a], z[a], t0[a], t1[a], t2[a]);
        o->flags[k] = packed.flags[a] + (packed.cond[a] >= K->min_cond ? 8.0 : 0.0);
        o->cond[k] = packed.cond[a];
        o->detx[k] = packed.detx[a];
        o->dett[k] = packed.dett[a];
        o->speed[k] = packed.speed[a];
        o->force[k] = packed.force[a];
    }
}

ptrdiff_t dk_ws_points(const dk_model *m, const dk_ws_limits *lim, ptrdiff_t n,
                       const double *xyz, const dk_ws_values *out)
{
    ws_consts K;
    if (!ws_setup(m, lim, &K) || n < 0 || (n > 0 && !xyz))
        return -DK_BAD_ARGUMENT;
    ws_block o;
    ptrdiff_t not_usable = 0;
    for (ptrdiff_t s = 0; s < n; s += WS_B) {
        int nb = n - s < WS_B ? (int)(n - s) : WS_B;
        ws_eval(m, &K, nb, xyz + 3 * s, &o, 1);
        for (int k = 0; k < nb; k++) {
            ptrdiff_t q = s + k;
            uint8_t fl = (uint8_t)o.flags[k];
            int solved = fl & DK_WS_REACHABLE;
            not_usable += fl != DK_WS_USABLE;
            if (!out)
                continue;
            if (out->flags) out->flags[q] = fl;
            if (out->conditioning) out->conditioning[q] = solved ? o.cond[k] : NAN;
            if (out->det_x) out->det_x[q] = solved ? o.detx[k] : NAN;
            if (out->det_theta) out->det_theta[q] = solved ? o.dett[k] : NAN;
            if (out->speed) out->speed[q] = solved ? o.speed[k] : NAN;
            if (out->force) out->force[q] = solved ? o.force[k] : NAN;
        }
    }
    return not_usable;
}

static void stats_init(double *row)
{
    for (int c = 0; c < DK_WS_NSTATS; c++)
        row[c] = 0.0;
    row[DK_WS_STAT_MIN_COND_WS] = INFINITY;
    row[DK_WS_STAT_MIN_SPEED_WS] = INFINITY;
    row[DK_WS_STAT_MIN_SPEED_US] = INFINITY;
    row[DK_WS_STAT_MIN_FORCE_WS] = INFINITY;
    row[DK_WS_STAT_MIN_FORCE_US] = INFINITY;
    row[DK_WS_STAT_MIN_R2_NOT_US] = INFINITY;
    row[DK_WS_STAT_MIN_R2_NOT_WS] = INFINITY;
    row[DK_WS_STAT_MIN_DET_X_WS] = INFINITY;
    row[DK_WS_STAT_MAX_DET_X_WS] = -INFINITY;
    row[DK_WS_STAT_MIN_DET_T_WS] = INFINITY;
    row[DK_WS_STAT_MAX_DET_T_WS] = -INFINITY;
    row[DK_WS_STAT_MAX_SPEED_US] = -INFINITY;
    row[DK_WS_STAT_MAX_COND_US] = -INFINITY;
}

static void stats_add(double *row, int fl, double r2, const ws_block *o, int k)
{
    int ws = (fl & DK_WS_WORKSPACE) == DK_WS_WORKSPACE, us = fl == DK_WS_USABLE;
    row[DK_WS_STAT_REACHABLE] += fl & DK_WS_REACHABLE;
    if (!us && r2 < row[DK_WS_STAT_MIN_R2_NOT_US])
        row[DK_WS_STAT_MIN_R2_NOT_US] = r2;
    if (!ws) {
        if (r2 < row[DK_WS_STAT_MIN_R2_NOT_WS])
            row[DK_WS_STAT_MIN_R2_NOT_WS] = r2;
        return;
    }
    double c = o->cond[k], v = o->speed[k], F = o->force[k];
    double dx = o->detx[k], dt = o->dett[k];
    row[DK_WS_STAT_WORKSPACE] += 1.0;
    row[DK_WS_STAT_SUM_COND_WS] += c;
    row[DK_WS_STAT_MIN_COND_WS] = dk_min(row[DK_WS_STAT_MIN_COND_WS], c);
    row[DK_WS_STAT_MIN_SPEED_WS] = dk_min(row[DK_WS_STAT_MIN_SPEED_WS], v);
    row[DK_WS_STAT_MIN_FORCE_WS] = dk_min(row[DK_WS_STAT_MIN_FORCE_WS], F);
    row[DK_WS_STAT_MIN_DET_X_WS] = dk_min(row[DK_WS_STAT_MIN_DET_X_WS], dx);
    row[DK_WS_STAT_MAX_DET_X_WS] = dk_max(row[DK_WS_STAT_MAX_DET_X_WS], dx);
    row[DK_WS_STAT_MIN_DET_T_WS] = dk_min(row[DK_WS_STAT_MIN_DET_T_WS], dt);
    row[DK_WS_STAT_MAX_DET_T_WS] = dk_max(row[DK_WS_STAT_MAX_DET_T_WS], dt);
    if (!us)
        return;
    row[DK_WS_STAT_USABLE] += 1.0;
    row[DK_WS_STAT_SUM_COND_US] += c;
    row[DK_WS_STAT_MIN_SPEED_US] = dk_min(row[DK_WS_STAT_MIN_SPEED_US], v);
    row[DK_WS_STAT_MAX_SPEED_US] = dk_max(row[DK_WS_STAT_MAX_SPEED_US], v);
    row[DK_WS_STAT_MIN_FORCE_US] = dk_min(row[DK_WS_STAT_MIN_FORCE_US], F);
    row[DK_WS_STAT_MAX_COND_US] = dk_max(row[DK_WS_STAT_MAX_COND_US], c);
}

static int coords_bad(ptrdiff_t n, const double *v)
{
    if (n <= 0 || !v)
        return 1;
    for (ptrdiff_t i = 0; i < n; i++)
        if (!dk_isfinite(v[i]))
            return 1;
    return 0;
}

ptrdiff_t dk_ws_grid(const dk_model *m, const dk_ws_limits *lim, ptrdiff_t nx,
                     const double *x, ptrdiff_t ny, const double *y, ptrdiff_t nz,
                     const double *z, ptrdiff_t k0, ptrdiff_t k1, int32_t all_values,
                     const dk_ws_maps *maps, double *stats)
{
    ws_consts K;
    if (!ws_setup(m, lim, &K) || coords_bad(nx, x) || coords_bad(ny, y) ||
        coords_bad(nz, z) || k0 < 0 || k1 < k0 || k1 > nz || nx > PTRDIFF_MAX / ny ||
        nx * ny > PTRDIFF_MAX / nz)
        return -DK_BAD_ARGUMENT;
    const ptrdiff_t plane = nx * ny;
    const ptrdiff_t first = k0 * plane, last = k1 * plane;
    if (stats)
        for (ptrdiff_t k = k0; k < k1; k++)
            stats_init(stats + k * DK_WS_NSTATS);
    double xyz[3 * WS_B], r2[WS_B];
    ptrdiff_t kz[WS_B];
    ws_block o;
    ptrdiff_t usable = 0;
    ptrdiff_t i = 0, j = 0, k = k0;  /* the indices of point `idx` */
    for (ptrdiff_t s = first; s < last; s += WS_B) {
        int nb = last - s < WS_B ? (int)(last - s) : WS_B;
        for (int b = 0; b < nb; b++) {
            xyz[3 * b] = x[i];
            xyz[3 * b + 1] = y[j];
            xyz[3 * b + 2] = z[k];
            r2[b] = x[i] * x[i] + y[j] * y[j];
            kz[b] = k;
            if (++i == nx) {
                i = 0;
                if (++j == ny) {
                    j = 0;
                    k++;
                }
            }
        }
        ws_eval(m, &K, nb, xyz, &o, all_values);
        for (int b = 0; b < nb; b++) {
            ptrdiff_t q = s + b;
            int fl = (int)o.flags[b];
            int solved = all_values ? fl & DK_WS_REACHABLE : (fl & DK_WS_WORKSPACE) == DK_WS_WORKSPACE;
            usable += fl == DK_WS_USABLE;
            if (stats)
                stats_add(stats + kz[b] * DK_WS_NSTATS, fl, r2[b], &o, b);
            if (!maps)
                continue;
            if (maps->flags) maps->flags[q] = (uint8_t)fl;
            if (maps->conditioning) maps->conditioning[q] = solved ? (float)o.cond[b] : NAN;
            if (maps->det_x) maps->det_x[q] = solved ? (float)o.detx[b] : NAN;
            if (maps->det_theta) maps->det_theta[q] = solved ? (float)o.dett[b] : NAN;
            if (maps->speed) maps->speed[q] = solved ? (float)o.speed[b] : NAN;
            if (maps->force) maps->force[q] = solved ? (float)o.force[b] : NAN;
        }
    }
    return usable;
}

/* Ray states while they are worked on. */
#define RAY_MARCH 0
#define RAY_BISECT 1
#define RAY_DONE 2

ptrdiff_t dk_ws_ray_exit(const dk_model *m, const dk_ws_limits *lim, ptrdiff_t n,
                         const double *origin, const double *dir, const double *r_lo,
                         const double *r_hi, double step, double tol, int32_t require,
                         double *exit_rho)
{
    ws_consts K;
    if (!ws_setup(m, lim, &K) || n < 0 ||
        (n > 0 && (!origin || !dir || !r_lo || !r_hi || !exit_rho)) ||
        !(step > 0.0 && step < INFINITY) || !(tol > 0.0 && tol < INFINITY) ||
        (require & ~DK_WS_USABLE) != 0)
        return -DK_BAD_ARGUMENT;
    ptrdiff_t bad_start = 0;
    double xyz[3 * WS_B];
    ws_block o;
    for (ptrdiff_t s = 0; s < n; s += WS_B) {
        int nb = n - s < WS_B ? (int)(n - s) : WS_B;
        double good[WS_B], bad[WS_B], at[WS_B];
        ptrdiff_t jstep[WS_B];
        int state[WS_B], idx[WS_B];
        for (int b = 0; b < nb; b++) {
            ptrdiff_t q = s + b;
            double lo = r_lo[q], hi = r_hi[q];
            int fine = dk_isfinite(lo) & dk_isfinite(hi) & (hi >= lo);
            for (int c = 0; c < 3; c++)
                fine &= dk_isfinite(origin[3 * q + c]) & dk_isfinite(dir[3 * q + c]);
            state[b] = fine ? RAY_MARCH : RAY_DONE;
            exit_rho[q] = NAN;
            bad_start += !fine;
            jstep[b] = 0;
            good[b] = NAN;
            bad[b] = NAN;
        }
        for (;;) {
            /* the next sample of every ray still at work */
            int na = 0;
            for (int b = 0; b < nb; b++) {
                if (state[b] == RAY_DONE)
                    continue;
                ptrdiff_t q = s + b;
                double rho;
                if (state[b] == RAY_MARCH) {
                    rho = r_lo[q] + (double)jstep[b] * step;
                    rho = rho < r_hi[q] ? rho : r_hi[q];
                } else {
                    rho = 0.5 * (good[b] + bad[b]);
                }
                at[b] = rho;
                for (int c = 0; c < 3; c++)
                    xyz[3 * na + c] = origin[3 * q + c] + rho * dir[3 * q + c];
                idx[na++] = b;
            }
            if (na == 0)
                break;
            ws_eval(m, &K, na, xyz, &o, !(require & DK_WS_JOINTS));
            for (int a = 0; a < na; a++) {
                int b = idx[a];
                ptrdiff_t q = s + b;
                int in = ((int)o.flags[a] & require) == require;
                if (state[b] == RAY_MARCH) {
                    if (!in) {
                        if (jstep[b] == 0) {        /* the start is out */
                            state[b] = RAY_DONE;
                            bad_start++;
                            continue;
                        }
                        bad[b] = at[b];
                        state[b] = RAY_BISECT;
                    } else {
                        good[b] = at[b];
                        if (at[b] >= r_hi[q]) {    /* in all the way */
                            exit_rho[q] = INFINITY;
                            state[b] = RAY_DONE;
                            continue;
                        }
                        jstep[b]++;
                        continue;
                    }
                } else if (in) {
                    good[b] = at[b];
                } else {
                    bad[b] = at[b];
                }
                double mid = 0.5 * (good[b] + bad[b]);
                if (bad[b] - good[b] <= tol || mid <= good[b] || mid >= bad[b]) {
                    exit_rho[q] = good[b];
                    state[b] = RAY_DONE;
                }
            }
        }
    }
    return bad_start;
}
