/*
 * dk_analysis.c - what a pose is like: analytic Jacobians (differentiating seed
 * eq. 14: f_i . xdot = l1_i (f_i . a'_i) thetadot_i), singularity classification and
 * conditioning, and the passive joint angles of the parallelograms.
 */
#include "dk_kins.h"
#include "dk_chain.h"

typedef struct chain_pose {
    double a[3];   /* upper-arm unit vector */
    double da[3];  /* d a / d theta, unit */
    double f[3];   /* forearm, elbow to platform joint, mm */
} chain_pose;

/* The pose of every chain at tool point xyz with joint angles theta (deg). */
static void poses_at(const dk_model *m, const double *xyz, const double *theta,
                     chain_pose pc[3])
{
    double P[3] = {xyz[0], xyz[1], dk_platform_z(m, xyz[2])};
    for (int i = 0; i < 3; i++) {
        const dk_chain *c = &m->chain[i];
        double st, ct;
        dk_sincosd(theta[i] + c->offset, &st, &ct);
        for (int j = 0; j < 3; j++) {
            pc[i].a[j] = ct * c->e1[j] + st * c->e2[j];
            pc[i].da[j] = -st * c->e1[j] + ct * c->e2[j];
            pc[i].f[j] = P[j] + c->joint[j] - (c->base[j] + c->l1 * pc[i].a[j]);
        }
    }
}

/* Visit the pose at every point, solved by dk_inverse itself so that the analysis
   and the inverse kinematics agree on every point's reachability, to the last bit
   at the workspace boundary.  pc is NULL where the status is not DK_OK. */
typedef void (*pose_visitor)(void *ctx, ptrdiff_t k, int32_t status, const chain_pose *pc);

/* for_each_pose, the joint angles and statuses kept in theta_out (n x 3) and
   status_out (n) where they are not NULL: the poses solved once for all a caller
   needs of them. */
static ptrdiff_t for_each_solved_pose(const dk_model *m, ptrdiff_t n, const double *xyz,
                                      int branch, pose_visitor visit, void *ctx,
                                      double *theta_out, int32_t *status_out)
{
    double theta[3 * DK_BLOCK];
    int32_t status[DK_BLOCK];
    ptrdiff_t failed = 0;
    for (ptrdiff_t start = 0; start < n; start += DK_BLOCK) {
        int nb = n - start < DK_BLOCK ? (int)(n - start) : DK_BLOCK;
        failed += dk_inverse(m, nb, xyz + 3 * start, theta, status, branch);
        for (int k = 0; theta_out && k < 3 * nb; k++)
            theta_out[3 * start + k] = theta[k];
        for (int k = 0; status_out && k < nb; k++)
            status_out[start + k] = status[k];
        for (int k = 0; k < nb; k++) {
            chain_pose pc[3];
            int ok = status[k] == DK_OK;
            if (ok)
                poses_at(m, xyz + 3 * (start + k), theta + 3 * k, pc);
            visit(ctx, start + k, status[k], ok ? pc : NULL);
        }
    }
    return failed;
}

static ptrdiff_t for_each_pose(const dk_model *m, ptrdiff_t n, const double *xyz,
                               int branch, pose_visitor visit, void *ctx)
{
    return for_each_solved_pose(m, n, xyz, branch, visit, ctx, NULL, NULL);
}

static double dot3(const double *u, const double *v)
{
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
}

static double det3(double M[3][3])
{
    return M[0][0] * (M[1][1] * M[2][2] - M[1][2] * M[2][1]) -
           M[0][1] * (M[1][0] * M[2][2] - M[1][2] * M[2][0]) +
           M[0][2] * (M[1][0] * M[2][1] - M[1][1] * M[2][0]);
}

/* J = Jx^-1 diag(jt) by the adjugate; returns 0 where Jx is singular: where the
   determinant of Jx with unit rows is below DK_DIRECT_EPS, J's entries would be
   rounding noise of size 1/det, not a Jacobian. */
#define DK_DIRECT_EPS 1e-12

static int overall_jacobian(double Jx[3][3], const double jt[3], double J[3][3])
{
    double det = det3(Jx);
    double scale = 1.0;
    for (int i = 0; i < 3; i++)
        scale *= sqrt(Jx[i][0] * Jx[i][0] + Jx[i][1] * Jx[i][1] + Jx[i][2] * Jx[i][2]);
    if (!(fabs(det) > DK_DIRECT_EPS * scale))
        return 0;
    double inv = 1.0 / det;
    for (int r = 0; r < 3; r++) {
        int r1 = (r + 1) % 3, r2 = (r + 2) % 3;
        for (int c = 0; c < 3; c++) {
            int c1 = (c + 1) % 3, c2 = (c + 2) % 3;
            /* (Jx^-1)[r][c] = cofactor of Jx[c][r] / det */
            double cof = Jx[c1][r1] * Jx[c2][r2] - Jx[c1][r2] * Jx[c2][r1];
            J[r][c] = cof * inv * jt[c];
        }
    }
    return 1;
}

static void rows_of(const chain_pose pc[3], double Jx[3][3], double jt[3],
                    const dk_model *m)
{
    for (int i = 0; i < 3; i++) {
        for (int j = 0; j < 3; j++)
            Jx[i][j] = pc[i].f[j];
        jt[i] = m->chain[i].l1 * dot3(pc[i].f, pc[i].da);
    }
}

static void fill_nan(double *p, int count)
{
    if (p)
        for (int j = 0; j < count; j++)
            p[j] = NAN;
}

typedef struct jacobian_out {
    const dk_model *m;
    double *J, *Jx, *Jtheta;
    int32_t *status;
    ptrdiff_t singular;
} jacobian_out;

static void visit_jacobian(void *ctx, ptrdiff_t k, int32_t st, const chain_pose *pc)
{
    jacobian_out *o = ctx;
    double X[3][3], jt[3], Jo[3][3];
    if (pc) {
        rows_of(pc, X, jt, o->m);
        if (!overall_jacobian(X, jt, Jo)) {
            st = DK_SINGULAR;
            o->singular++;
        }
    }
    if (o->Jx) {
        if (pc)
            for (int j = 0; j < 9; j++) o->Jx[9 * k + j] = X[j / 3][j % 3];
        else
            fill_nan(o->Jx + 9 * k, 9);
    }
    if (o->Jtheta) {
        if (pc)
            for (int j = 0; j < 3; j++) o->Jtheta[3 * k + j] = jt[j];
        else
            fill_nan(o->Jtheta + 3 * k, 3);
    }
    if (o->J) {
        if (st == DK_OK)
            for (int j = 0; j < 9; j++) o->J[9 * k + j] = Jo[j / 3][j % 3];
        else
            fill_nan(o->J + 9 * k, 9);
    }
    if (o->status)
        o->status[k] = st;
}

ptrdiff_t dk_jacobian(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                      double *J, double *Jx, double *Jtheta, int32_t *status)
{
    if (dk_args_bad(m, n, xyz, branch))
        return -DK_BAD_ARGUMENT;
    jacobian_out o = {m, J, Jx, Jtheta, status, 0};
    return for_each_pose(m, n, xyz, branch, visit_jacobian, &o) + o.singular;
}

/* kappa(J) = kappa(J^-1), and J^-1 = diag(1/jt) Jx is formed exactly (no inversion):
   its singular values by Jacobi give the condition number to full precision. */
static double condition_number(double X[3][3], const double jt[3])
{
    double Ji[3][3], sv[3];
    if (jt[0] == 0.0 || jt[1] == 0.0 || jt[2] == 0.0)
        return INFINITY;
    for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++)
            Ji[r][c] = X[r][c] / jt[r];
    dk_sv3(Ji, sv);
    double hi = fmax(sv[0], fmax(sv[1], sv[2])), lo = fmin(sv[0], fmin(sv[1], sv[2]));
    return lo > 0.0 ? hi / lo : INFINITY;
}

typedef struct singularity_out {
    const dk_model *m;
    double tol, *det_x, *det_theta, *cond;
    int32_t *kind, *status;
} singularity_out;

static void visit_singularity(void *ctx, ptrdiff_t k, int32_t st, const chain_pose *pc)
{
    singularity_out *o = ctx;
    double dx = NAN, dt = NAN, kap = NAN;
    int32_t cls = -1;
    if (pc) {
        double X[3][3], jt[3], U[3][3], g[3];
        rows_of(pc, X, jt, o->m);
        for (int i = 0; i < 3; i++) {
            double len = sqrt(dot3(pc[i].f, pc[i].f));
            for (int j = 0; j < 3; j++)
                U[i][j] = pc[i].f[j] / len;
            g[i] = dot3(U[i], pc[i].da);
        }
        dx = det3(U);
        dt = g[0] * g[1] * g[2];
        double gmin = fmin(fabs(g[0]), fmin(fabs(g[1]), fabs(g[2])));
        cls = (gmin < o->tol ? DK_INVERSE_SINGULAR : 0) |
              (fabs(dx) < o->tol ? DK_DIRECT_SINGULAR : 0);
        kap = condition_number(X, jt);
    }
    if (o->det_x) o->det_x[k] = dx;
    if (o->det_theta) o->det_theta[k] = dt;
    if (o->cond) o->cond[k] = kap;
    if (o->kind) o->kind[k] = cls;
    if (o->status) o->status[k] = st;
}

ptrdiff_t dk_singularity(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                         double tol, double *det_x, double *det_theta, double *cond,
                         int32_t *kind, int32_t *status)
{
    if (dk_args_bad(m, n, xyz, branch) || !(tol >= 0.0 && tol < 1.0))
        return -DK_BAD_ARGUMENT;
    singularity_out o = {m, tol, det_x, det_theta, cond, kind, status};
    return for_each_pose(m, n, xyz, branch, visit_singularity, &o);
}

typedef struct passive_out {
    const dk_model *m;
    double *swing, *elbow;
    int32_t *status;
} passive_out;

static void visit_passive(void *ctx, ptrdiff_t k, int32_t st, const chain_pose *pc)
{
    passive_out *o = ctx;
    for (int i = 0; i < 3; i++) {
        double sw = NAN, el = NAN;
        if (pc) {
            const dk_chain *c = &o->m->chain[i];
            const double *a = pc[i].a, *f = pc[i].f;
            double fa = dot3(f, c->axis), f1 = dot3(f, c->e1), f2 = dot3(f, c->e2);
            sw = dk_rad2deg(dk_atan2(fa, sqrt(f1 * f1 + f2 * f2)));
            double axf[3] = {a[1] * f[2] - a[2] * f[1], a[2] * f[0] - a[0] * f[2],
                             a[0] * f[1] - a[1] * f[0]};
            el = dk_rad2deg(dk_atan2(dot3(axf, c->axis), -dot3(a, f)));
        }
        if (o->swing) o->swing[3 * k + i] = sw;
        if (o->elbow) o->elbow[3 * k + i] = el;
    }
    if (o->status) o->status[k] = st;
}

ptrdiff_t dk_passive(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                     double *swing, double *elbow, int32_t *status)
{
    if (dk_args_bad(m, n, xyz, branch))
        return -DK_BAD_ARGUMENT;
    passive_out o = {m, swing, elbow, status};
    return for_each_pose(m, n, xyz, branch, visit_passive, &o);
}

typedef struct figures_out {
    passive_out passive;
    double *cond;
} figures_out;

static void visit_figures(void *ctx, ptrdiff_t k, int32_t st, const chain_pose *pc)
{
    figures_out *o = ctx;
    visit_passive(&o->passive, k, st, pc);
    if (o->cond) {  /* dk_singularity's cond alone, by the same function */
        double X[3][3], jt[3];
        if (pc)
            rows_of(pc, X, jt, o->passive.m);
        o->cond[k] = pc ? condition_number(X, jt) : NAN;
    }
}

ptrdiff_t dk_pose_figures(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                          double *theta, int32_t *status, double *swing, double *elbow,
                          double *cond)
{
    if (dk_args_bad(m, n, xyz, branch) || !theta || !status || !swing || !elbow)
        return -DK_BAD_ARGUMENT;
    figures_out o = {{m, swing, elbow, NULL}, cond};
    return for_each_solved_pose(m, n, xyz, branch, visit_figures, &o, theta, status);
}

/* The math kernels' own loops, compiled like the IK/FK kernels (DK_KERNEL) so that
   what the tests measure is what those kernels compute. */
DK_KERNEL
static ptrdiff_t atan2_loop(ptrdiff_t n, const double *restrict y, const double *restrict x,
                            double *restrict out)
{
    ptrdiff_t failed = 0;
    for (ptrdiff_t k = 0; k < n; k++) {
        int ok = dk_isfinite(y[k]) & dk_isfinite(x[k]);
        double a = dk_atan2(ok ? y[k] : 0.0, ok ? x[k] : 0.0);
        out[k] = ok ? a : NAN;
        failed += !ok;
    }
    return failed;
}

DK_KERNEL
static ptrdiff_t sincosd_loop(ptrdiff_t n, const double *restrict deg, double *restrict s,
                              double *restrict c)
{
    ptrdiff_t failed = 0;
    for (ptrdiff_t k = 0; k < n; k++) {
        int ok = dk_isfinite(deg[k]);
        double sn, cs;
        dk_sincosd(ok ? deg[k] : 0.0, &sn, &cs);
        s[k] = ok ? sn : NAN;
        c[k] = ok ? cs : NAN;
        failed += !ok;
    }
    return failed;
}

ptrdiff_t dk_atan2_batch(ptrdiff_t n, const double *y, const double *x, double *out)
{
    if (n < 0 || (n > 0 && (!y || !x || !out)))
        return -DK_BAD_ARGUMENT;
    return atan2_loop(n, y, x, out);
}

ptrdiff_t dk_sincosd_batch(ptrdiff_t n, const double *deg, double *s, double *c)
{
    if (n < 0 || (n > 0 && (!deg || !s || !c)))
        return -DK_BAD_ARGUMENT;
    return sincosd_loop(n, deg, s, c);
}
