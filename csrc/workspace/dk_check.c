/*
 * dk_check.c - the check's figures at a move's tool points (dk_check.h).
 */
#include <math.h>

#include "kins/dk_math.h"
#include "workspace/dk_check.h"

#define BLOCK 64  /* points per call of the kinematics' batch functions */

/* Point k's bodies from its joints (deg) and tool point: the elbow of chain i at
   b_i + l1 (cos t e1 + sin t e2), t = theta_i + offset_i (the true angle). */
static void bodies(const dk_model *m, const double *p, const double *theta, double *s,
                   double *e)
{
    double platform[3] = {p[0], p[1], p[2] + m->lE};
    for (int c = 0; c < 3; c++) {
        s[c] = p[c];
        e[c] = platform[c];
    }
    for (int i = 0; i < 3; i++) {
        const dk_chain *ch = &m->chain[i];
        double sn, cs, elbow[3];
        dk_sincosd(theta[i] + ch->offset, &sn, &cs);
        for (int c = 0; c < 3; c++)
            elbow[c] = ch->base[c] + ch->l1 * (cs * ch->e1[c] + sn * ch->e2[c]);
        double *arm_s = s + 3 * (1 + 2 * i), *arm_e = e + 3 * (1 + 2 * i);
        for (int c = 0; c < 3; c++) {
            arm_s[c] = ch->base[c];
            arm_e[c] = elbow[c];
            arm_s[3 + c] = elbow[c];
            arm_e[3 + c] = platform[c] + ch->joint[c];
        }
    }
}

/* The largest and smallest of three, NaN if one is (as numpy's max and min). */
static double max3(double a, double b, double c)
{
    if (isnan(a) || isnan(b) || isnan(c))
        return NAN;
    return a > b ? (a > c ? a : c) : (b > c ? b : c);
}

static double min3(double a, double b, double c)
{
    return -max3(-a, -b, -c);
}

static void not_a_point(ptrdiff_t k, double *theta, double *swing, double *elbow_lo,
                        double *elbow_hi, double *cond, double *starts, double *ends)
{
    for (int c = 0; c < 3; c++)
        theta[3 * k + c] = NAN;
    swing[k] = elbow_lo[k] = elbow_hi[k] = NAN;
    if (cond)
        cond[k] = NAN;
    for (int c = 0; c < 3 * DK_CHECK_BODIES; c++)
        starts[3 * DK_CHECK_BODIES * k + c] = ends[3 * DK_CHECK_BODIES * k + c] = NAN;
}

ptrdiff_t dk_check_points(const dk_model *m, ptrdiff_t n, const double *xyz, int branch,
                          double *theta, int32_t *status, double *swing, double *elbow_lo,
                          double *elbow_hi, double *cond, double *starts, double *ends)
{
    if (!m || !xyz || !theta || !status || !swing || !elbow_lo || !elbow_hi || !starts ||
        !ends || n < 0 || (branch != DK_ELBOW_OUT && branch != DK_ELBOW_IN))
        return -DK_BAD_ARGUMENT;
    ptrdiff_t bad = 0;
    for (ptrdiff_t lo = 0; lo < n; lo += BLOCK) {
        ptrdiff_t count = n - lo < BLOCK ? n - lo : BLOCK;
        double sw[3 * BLOCK], el[3 * BLOCK], cn[BLOCK];
        ptrdiff_t failed = dk_pose_figures(m, count, xyz + 3 * lo, branch, theta + 3 * lo,
                                           status + lo, sw, el, cond ? cn : NULL);
        if (failed < 0)
            return failed;
        bad += failed;
        for (ptrdiff_t q = 0; q < count; q++) {
            ptrdiff_t k = lo + q;
            if (status[k] != DK_OK) {
                not_a_point(k, theta, swing, elbow_lo, elbow_hi, cond, starts, ends);
                continue;
            }
            const double *s3 = sw + 3 * q, *e3 = el + 3 * q;
            swing[k] = max3(fabs(s3[0]), fabs(s3[1]), fabs(s3[2]));
            elbow_lo[k] = min3(e3[0], e3[1], e3[2]);
            elbow_hi[k] = max3(e3[0], e3[1], e3[2]);
            if (cond)
                cond[k] = cn[q];
            bodies(m, xyz + 3 * k, theta + 3 * k, starts + 3 * DK_CHECK_BODIES * k,
                   ends + 3 * DK_CHECK_BODIES * k);
        }
    }
    return bad;
}
