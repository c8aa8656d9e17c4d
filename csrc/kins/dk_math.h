/*
 * dk_math.h - branch-free, vectorisable elementary functions for the kernels.
 *
 * libm's atan2/sin/cos are calls the compiler cannot vectorise, and they cost most of
 * a scalar IK/FK loop.  These inline versions are written with selects instead of
 * branches so that a loop calling them vectorises; their accuracy is within about one
 * unit in the last place (tests/kins/test_c_api.py measures it against extended precision).
 * Internal to csrc/: not part of the public interface.
 */
#ifndef DK_MATH_H
#define DK_MATH_H

#include <float.h>
#include <math.h>

/* Kernels are compiled for several instruction sets and picked at load time where the
   toolchain supports it (GCC on x86-64 Linux), so one build is both portable and fast. */
#if defined(__GNUC__) && !defined(__clang__) && defined(__x86_64__) && \
    defined(__linux__) && !defined(DK_NO_CLONES)
#define DK_KERNEL __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
#else
#define DK_KERNEL
#endif

#if defined(__GNUC__)
#define DK_INLINE static inline __attribute__((always_inline))
#else
#define DK_INLINE static inline
#endif

/* Constants split into a double and its remainder, for correctly rounded sums. */
#define DK_PI_HI 3.141592653589793
#define DK_PI_LO 1.2246467991473532e-16
#define DK_PI_2_HI 1.5707963267948966
#define DK_PI_2_LO 6.123233995736766e-17
#define DK_PI_4_HI 0.7853981633974483
#define DK_PI_4_LO 3.061616997868383e-17
#define DK_RAD2DEG_HI 57.29577951308232
#define DK_RAD2DEG_LO (-1.9878495670576283e-15)
#define DK_DEG2RAD_HI 0.017453292519943295
#define DK_DEG2RAD_LO 2.9486522708701687e-19
#define DK_TAN_PI_8 0.41421356237309503

DK_INLINE int dk_isfinite(double v) { return fabs(v) <= DBL_MAX; }

/* atan(t) for |t| <= tan(pi/8): t + t^3 Q(t^2), Q a degree-10 near-minimax fit
   (tools/gen_atan_poly.py: 0.6 ulp over the interval). */
DK_INLINE double dk_atan_reduced(double t)
{
    double s = t * t;
    double q = -0.01917688711906226;
    q = q * s + 0.03923165829558719;
    q = q * s - 0.0508544973794026;
    q = q * s + 0.0585814891280221;
    q = q * s - 0.06664511447381948;
    q = q * s + 0.07692183190826087;
    q = q * s - 0.09090904578123903;
    q = q * s + 0.11111111015256361;
    q = q * s - 0.14285714284666542;
    q = q * s + 0.1999999999999552;
    q = q * s - 0.3333333333333333;
    return t + t * s * q;
}

/* atan(num / den) for 0 <= num <= den (the first octant), reduced to |t| <= tan(pi/8)
   by atan(u) = pi/4 + atan((u - 1)/(u + 1)) folded into the one division.  Split in
   two around that division so that a caller can line up several divisions. */
DK_INLINE void dk_atan_octant_prepare(double num, double den, double *n, double *d,
                                      int *shift)
{
    int sh = num > DK_TAN_PI_8 * den;
    double dd = sh ? num + den : den;
    *n = sh ? num - den : num;
    *d = dd > 0.0 ? dd : 1.0;  /* 0 / 0: atan2(0, 0) = 0 */
    *shift = sh;
}

DK_INLINE double dk_atan_octant_finish(double ratio, int shift)
{
    double a = dk_atan_reduced(ratio);
    return shift ? (a + DK_PI_4_LO) + DK_PI_4_HI : a;
}

DK_INLINE double dk_atan_octant(double num, double den)
{
    double n, d;
    int shift;
    dk_atan_octant_prepare(num, den, &n, &d, &shift);
    return dk_atan_octant_finish(n / d, shift);
}

/* atan2(y, x) in radians, in [-pi, pi]; atan2(0, 0) = 0.  Finite arguments only.
   By symmetry to the first octant, then dk_atan_octant. */
DK_INLINE double dk_atan2(double y, double x)
{
    double ax = fabs(x), ay = fabs(y);
    int swap = ay > ax;
    double a = dk_atan_octant(swap ? ax : ay, swap ? ay : ax);
    a = swap ? (DK_PI_2_LO - a) + DK_PI_2_HI : a;
    a = x < 0.0 ? (DK_PI_LO - a) + DK_PI_HI : a;
    return y < 0.0 ? -a : a;
}

/* atan2(y, x) when r = hypot(x, y) is already known, cheaper than dk_atan2: by the
   half-angle identities tan(t/2) = y / (r + x) for x >= 0 and cot(t/2) = y / (r - x)
   for x < 0, whose denominators r + |x| never cancel, |t/2| (or pi/2 - |t/2|) lies in
   the first octant with no swap.  In two halves around the division, which the
   caller makes (dk_inverse.c lines up three). */
DK_INLINE void dk_atan2_norm_prepare(double y, double x, double r, double *n, double *d,
                                     int *shift)
{
    dk_atan_octant_prepare(fabs(y), r + fabs(x), n, d, shift);
}

DK_INLINE double dk_atan2_norm_finish(double y, double x, double ratio, int shift)
{
    double a = dk_atan_octant_finish(ratio, shift);
    a = a + a;
    a = x < 0.0 ? (DK_PI_LO - a) + DK_PI_HI : a;
    return y < 0.0 ? -a : a;
}

/* Sine and cosine of an angle in degrees.  The reduction to [-45, 45] deg is exact in
   degrees (deg - 90 q is representable), so no precision is lost to pi; the angle in
   radians is carried as r + rl (rl the rounding error of r, exact where the target
   fuses multiply-adds) into Taylor polynomials on |r| <= pi/4, whose truncation error
   is below 1e-19: within about one ulp. */
DK_INLINE void dk_sincosd(double deg, double *s_out, double *c_out)
{
    double q = floor(deg * (1.0 / 90.0) + 0.5);
    double y = deg - 90.0 * q;
    double r = y * DK_DEG2RAD_HI + y * DK_DEG2RAD_LO;
    double rl = (y * DK_DEG2RAD_HI - r) + y * DK_DEG2RAD_LO;
    double r2 = r * r;
    double sp = 1.0 / 355687428096000.0;
    sp = sp * r2 - 1.0 / 1307674368000.0;
    sp = sp * r2 + 1.0 / 6227020800.0;
    sp = sp * r2 - 1.0 / 39916800.0;
    sp = sp * r2 + 1.0 / 362880.0;
    sp = sp * r2 - 1.0 / 5040.0;
    sp = sp * r2 + 1.0 / 120.0;
    sp = sp * r2 - 1.0 / 6.0;
    sp = r + (rl + r * r2 * sp);
    double cp = 1.0 / 20922789888000.0;
    cp = cp * r2 - 1.0 / 87178291200.0;
    cp = cp * r2 + 1.0 / 479001600.0;
    cp = cp * r2 - 1.0 / 3628800.0;
    cp = cp * r2 + 1.0 / 40320.0;
    cp = cp * r2 - 1.0 / 720.0;
    cp = cp * r2 + 1.0 / 24.0;
    double hr2 = 0.5 * r2, r2err = r * r - r2; /* exact with a fused multiply-add */
    /* cos = (1 - r^2/2) + (r^4 C(r^2) - r rl): the roundings of r^2 and of 1 - r^2/2
       are added back, as they are the largest */
    double head = 1.0 - hr2;
    double tail = ((1.0 - head) - hr2) + (r2 * r2 * cp - (r * rl + 0.5 * r2err));
    cp = head + tail;
    /* quadrant m = q mod 4: (s, c) -> (s, c), (c, -s), (-s, -c), (-c, s) */
    double m = q - 4.0 * floor(q * 0.25);
    int odd = (m == 1.0) | (m == 3.0);
    double ss = odd ? cp : sp, cc = odd ? sp : cp;
    *s_out = m >= 2.0 ? -ss : ss;
    *c_out = ((m == 1.0) | (m == 2.0)) ? -cc : cc;
}

/* Radians to degrees with the constant's remainder, so that the product is correctly
   rounded in all but rare cases. */
DK_INLINE double dk_rad2deg(double rad)
{
    return rad * DK_RAD2DEG_HI + rad * DK_RAD2DEG_LO;
}

/* Wrap an angle in degrees that is within one turn of (-180, 180] into it. */
DK_INLINE double dk_wrap180(double deg)
{
    deg = deg > 180.0 ? deg - 360.0 : deg;
    return deg <= -180.0 ? deg + 360.0 : deg;
}

/* Singular values of a 3x3 matrix by one-sided Jacobi (Hestenes): rotate column pairs
   until they are orthogonal; the column norms are then the singular values, each to
   high relative accuracy (unlike eigenvalues of M^T M, which lose the small ones and
   any that are nearly repeated). */
static inline void dk_sv3(double M[3][3], double sv[3])
{
    for (int sweep = 0; sweep < 40; sweep++) {
        int rotated = 0;
        for (int k = 0; k < 3; k++) {
            int p = k == 2 ? 1 : 0, q = k == 0 ? 1 : 2;  /* (0,1) (0,2) (1,2) */
            double alpha = 0.0, beta = 0.0, gamma = 0.0;
            for (int r = 0; r < 3; r++) {
                alpha += M[r][p] * M[r][p];
                beta += M[r][q] * M[r][q];
                gamma += M[r][p] * M[r][q];
            }
            if (!(fabs(gamma) > DBL_EPSILON * sqrt(alpha * beta)))
                continue;
            rotated = 1;
            double zeta = (beta - alpha) / (2.0 * gamma);
            double t = (zeta >= 0.0 ? 1.0 : -1.0) / (fabs(zeta) + sqrt(1.0 + zeta * zeta));
            double c = 1.0 / sqrt(1.0 + t * t), s = c * t;
            for (int r = 0; r < 3; r++) {
                double mp = M[r][p], mq = M[r][q];
                M[r][p] = c * mp - s * mq;
                M[r][q] = s * mp + c * mq;
            }
        }
        if (!rotated)
            break;
    }
    for (int c = 0; c < 3; c++)
        sv[c] = sqrt(M[0][c] * M[0][c] + M[1][c] * M[1][c] + M[2][c] * M[2][c]);
}

#endif /* DK_MATH_H */
