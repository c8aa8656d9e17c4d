"""Generate the polynomial behind dk_atan2 in csrc/dk_math.h.

atan(t) = t + t^3 * Q(t^2) on |t| <= tan(pi/8); Q is a near-minimax (Chebyshev)
fit computed in 60-digit arithmetic, then the double-precision evaluation is checked
against mpmath's atan.  Run: python tools/gen_atan_poly.py [degree]
"""
import sys

import mpmath as mp
import numpy as np

mp.mp.dps = 60
S_MAX = mp.tan(mp.pi / 8) ** 2


def g(s):
    if s < mp.mpf("1e-30"):
        return mp.mpf(-1) / 3
    t = mp.sqrt(s)
    return (mp.atan(t) - t) / (s * t)


def fit(degree):
    poly, err = mp.chebyfit(g, [0, S_MAX], degree + 1, error=True)
    return [float(c) for c in poly], err  # highest power first


def eval_double(coeffs, t):
    s = t * t
    q = np.full_like(t, coeffs[0])
    for c in coeffs[1:]:
        q = q * s + c
    return t + t * s * q


def check(coeffs, n=20000):
    ts = np.linspace(0, float(mp.tan(mp.pi / 8)), n)
    approx = eval_double(coeffs, ts)
    worst = 0.0
    for t, a in zip(ts[1:], approx[1:]):
        exact = mp.atan(mp.mpf(t))
        ulp = np.spacing(float(exact))
        worst = max(worst, abs(float(mp.mpf(a) - exact)) / ulp)
    return worst


if __name__ == "__main__":
    degree = int(sys.argv[1]) if len(sys.argv) > 1 else 11
    coeffs, err = fit(degree)
    print(f"/* degree {degree} in t^2, fit error {float(err):.3e}, "
          f"max error {check(coeffs):.3f} ulp */")
    for c in coeffs:
        print(f"    {c!r},")
