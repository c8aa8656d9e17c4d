/*
 * dk_topp.c - the TOPP-RA passes (src/deltakins/planner/topp.py explains the method):
 * backward, the controllable speed sets; forward, the fastest admissible profile.
 * Every stage is a linear program in two variables (u, x), solved exactly by
 * enumerating the vertices of its feasible polygon.
 */
#include <math.h>

#include "dk_topp.h"

/* Whether lo > hi by no more than rounding (relative to their size). */
static int within_rounding(double lo, double hi)
{
    return lo - hi <= 1e-9 * (fabs(lo) + fabs(hi)) + 1e-12;
}

/* min and max of x over {a u + b x <= c (m rows), 0 <= x <= xmax,
   lo <= x + 2 delta u <= hi}; 0 if empty.  u is eliminated (Fourier-Motzkin): a row
   with a > 0 bounds u from above, one with a < 0 from below, and each pair of the two
   holds for some u exactly when one linear bound on x holds.  The range is the
   intersection of those bounds: (rows above) x (rows below) steps, where enumerating
   the polygon's vertices took (rows)^2 vertices tested against every row. */
static int lp_bounds(const double *a, const double *b, const double *c, int m, double xmax,
                     double delta, double lo, double hi, double *xmin_out, double *xmax_out)
{
    double ua[DK_TOPP_MAX_ROWS + 1], uc[DK_TOPP_MAX_ROWS + 1], ub[DK_TOPP_MAX_ROWS + 1];
    double da[DK_TOPP_MAX_ROWS + 1], dc[DK_TOPP_MAX_ROWS + 1], db[DK_TOPP_MAX_ROWS + 1];
    int nu = 0, nd = 0;
    double x_lo = 0.0, x_hi = xmax;
    for (int k = 0; k < m + 2; k++) {
        /* the m rows, then the two of the next stage's range: lo <= x + 2 delta u <= hi */
        double ak = k < m ? a[k] : (k == m ? 2 * delta : -2 * delta);
        double bk = k < m ? b[k] : (k == m ? 1.0 : -1.0);
        double ck = k < m ? c[k] : (k == m ? hi : -lo);
        if (ak > 0.0) {
            ua[nu] = ak; ub[nu] = bk; uc[nu] = ck; nu++;
        } else if (ak < 0.0) {
            da[nd] = ak; db[nd] = bk; dc[nd] = ck; nd++;
        } else if (bk > 0.0) {      /* a row on x alone */
            if (ck / bk < x_hi) x_hi = ck / bk;
        } else if (bk < 0.0) {
            if (ck / bk > x_lo) x_lo = ck / bk;
        } else if (!(ck >= 0.0)) {  /* a row that binds nothing here must hold: 0 <= c */
            return 0;
        }
    }
    for (int i = 0; i < nd; i++) {
        for (int j = 0; j < nu; j++) {
            /* (c_i - b_i x) / a_i <= u <= (c_j - b_j x) / a_j: coef x <= rhs */
            double coef = ua[j] * db[i] - da[i] * ub[j];
            double rhs = ua[j] * dc[i] - da[i] * uc[j];
            if (coef > 0.0) {
                if (rhs / coef < x_hi) x_hi = rhs / coef;
            } else if (coef < 0.0) {
                if (rhs / coef > x_lo) x_lo = rhs / coef;
            } else if (!within_rounding(0.0, rhs)) {  /* parallel, and apart */
                return 0;
            }
        }
    }
    if (!(x_lo <= x_hi)) {
        if (!within_rounding(x_lo, x_hi))  /* (NaN included) */
            return 0;
        x_lo = x_hi;  /* one speed, found from both sides to rounding */
    }
    *xmin_out = x_lo > 0.0 ? x_lo : 0.0;
    *xmax_out = x_hi > 0.0 ? x_hi : 0.0;
    return 1;
}

ptrdiff_t dk_topp(ptrdiff_t n, const double *s, const double *a, const double *b,
                  const double *c, int m, const double *xmax, double x_start, double x_end,
                  double *lo, double *hi, double *x)
{
    if (n < 2 || !s || !a || !b || !c || !xmax || !lo || !hi || !x || m < 0 ||
        m > DK_TOPP_MAX_ROWS || !(x_start >= 0.0) || !(x_end >= 0.0))
        return -DK_BAD_ARGUMENT;
    double end = x_end < xmax[n - 1] ? x_end : xmax[n - 1];
    lo[n - 1] = hi[n - 1] = end;
    for (ptrdiff_t i = n - 2; i >= 0; i--) {
        double delta = s[i + 1] - s[i];
        if (!lp_bounds(a + i * m, b + i * m, c + i * m, m, xmax[i], delta, lo[i + 1],
                       hi[i + 1], &lo[i], &hi[i]))
            return i + 1;  /* no admissible speed at grid point i: report it (1-based) */
    }
    double x0 = x_start > lo[0] ? x_start : lo[0];
    x[0] = x0 < hi[0] ? x0 : hi[0];
    for (ptrdiff_t i = 0; i + 1 < n; i++) {
        double delta = s[i + 1] - s[i];
        if (delta <= 0.0) {  /* a junction's two grid points: the same speed */
            double v = x[i] > lo[i + 1] ? x[i] : lo[i + 1];
            x[i + 1] = v < hi[i + 1] ? v : hi[i + 1];
            continue;
        }
        double u_hi = (hi[i + 1] - x[i]) / (2 * delta);
        double u_lo = (lo[i + 1] - x[i]) / (2 * delta);
        for (int k = 0; k < m; k++) {
            double ak = a[i * m + k], rhs = c[i * m + k] - b[i * m + k] * x[i];
            if (ak > 1e-15 && rhs / ak < u_hi)
                u_hi = rhs / ak;
            else if (ak < -1e-15 && rhs / ak > u_lo)
                u_lo = rhs / ak;
        }
        double u = u_hi >= u_lo ? u_hi : u_lo;
        double v = x[i] + 2 * delta * u;
        v = v > lo[i + 1] ? v : lo[i + 1];
        x[i + 1] = v < hi[i + 1] ? v : hi[i + 1];
    }
    return 0;
}
