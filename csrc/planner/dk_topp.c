/*
 * dk_topp.c - the TOPP-RA passes (src/deltakins/planner/topp.py explains the method):
 * backward, the controllable speed sets; forward, the fastest admissible profile.
 * Every stage is a linear program in two variables (u, x), solved exactly by
 * enumerating the vertices of its feasible polygon.
 */
#include <math.h>

#include "dk_topp.h"

/* min and max of x over {a u + b x <= c (m rows), 0 <= x <= xmax,
   lo <= x + 2 delta u <= hi}; 0 if empty. */
static int lp_bounds(const double *a, const double *b, const double *c, int m, double xmax,
                     double delta, double lo, double hi, double *xmin_out, double *xmax_out)
{
    double A[DK_TOPP_MAX_ROWS + 4], B[DK_TOPP_MAX_ROWS + 4], C[DK_TOPP_MAX_ROWS + 4];
    int rows = 0;
    for (int k = 0; k < m; k++) {
        if (a[k] == 0.0 && b[k] == 0.0) {  /* a row that binds nothing here: 0 <= c */
            if (!(c[k] >= 0.0))
                return 0;
            continue;
        }
        A[rows] = a[k];
        B[rows] = b[k];
        C[rows] = c[k];
        rows++;
    }
    A[rows] = 0.0;          B[rows] = 1.0;      C[rows] = xmax;
    A[rows + 1] = 0.0;      B[rows + 1] = -1.0; C[rows + 1] = 0.0;
    A[rows + 2] = 2 * delta; B[rows + 2] = 1.0;  C[rows + 2] = hi;
    A[rows + 3] = -2 * delta; B[rows + 3] = -1.0; C[rows + 3] = -lo;
    rows += 4;
    int found = 0;
    double best_lo = INFINITY, best_hi = -INFINITY;
    /* the rows in the order they are tested: a row that cut off a vertex goes first,
       as it likely cuts off the next ones too (the test is the conjunction of all
       rows, so the order changes the time, never the answer) */
    int order[DK_TOPP_MAX_ROWS + 4];
    for (int k = 0; k < rows; k++)
        order[k] = k;
    for (int i = 0; i < rows; i++) {
        for (int j = i + 1; j < rows; j++) {
            double det = A[i] * B[j] - A[j] * B[i];
            if (!(fabs(det) > 1e-12))
                continue;
            double u = (C[i] * B[j] - C[j] * B[i]) / det;
            double x = (A[i] * C[j] - A[j] * C[i]) / det;
            /* a vertex inside the range found already cannot change it: not tested */
            if (found && x >= best_lo && x <= best_hi)
                continue;
            int ok = 1;
            for (int t = 0; t < rows; t++) {
                int k = order[t];
                double au = A[k] * u, bx = B[k] * x;
                double slack = au + bx - C[k];
                /* relative to the terms' size: a vertex on a constraint is on it */
                ok = slack <= 1e-9 * (fabs(au) + fabs(bx) + fabs(C[k])) + 1e-12;
                if (!ok) {
                    order[t] = order[0];
                    order[0] = k;
                    break;
                }
            }
            if (ok) {
                found = 1;
                if (x < best_lo) best_lo = x;
                if (x > best_hi) best_hi = x;
            }
        }
    }
    if (!found)
        return 0;
    *xmin_out = best_lo > 0.0 ? best_lo : 0.0;
    *xmax_out = best_hi > 0.0 ? best_hi : 0.0;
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
