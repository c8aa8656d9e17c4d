"""Benchmark deltakins' inverse (IK) and forward (FK) kinematics against plain numpy
and LinuxCNC's ``rotarydeltakins``, side by side in one run.

    python benchmarks/bench_kinematics.py [--n N]        # N = 1_000_000 by default

What is measured (default geometry R=163.7, r=43.9, l1=524, l2=1244, lE=0 mm):

* ``deltakins (C)``: ``Delta().inverse(points, out=buf)`` / ``.forward(joints, out=buf)``
  over N points, float64 C-contiguous (N, 3) inputs and outputs allocated beforehand.
* ``numpy``: the same equations written here in numpy, vectorised over all N points with
  preallocated temporaries (``numpy_inverse`` / ``numpy_forward`` below); its results
  are checked against the C ones (max |difference|) so that the race is fair.
  ``numpy, blocked`` is the same code run over cache-sized slices of the arrays (a
  Python loop per block of BLOCK points, not per point): the fastest numpy we know.
* ``rotarydeltakins``: LinuxCNC's per-point module, only installed for the system Python
  (/usr/bin/python3), so it runs in a subprocess: a Python loop of ``r.inverse(x, y, z)``
  / ``r.forward(j0, j1, j2)`` over the first LCNC_N points, inputs mapped to its
  conventions (theta_lcnc = -theta, (x, y)_lcnc = (y, -x)) and its results compared back.
* ``scalar``: latency of one call with a Python list, ``robot.inverse([x, y, z])``.

Batch figures are ns per point (best of REPEATS after a warm-up call), scalar ones us per
call (timeit, best of REPEATS); ``speed-up`` is the best numpy time over the C time.
The last column is the target and whether the figure meets it.  Inputs: joint angles
uniform in [-20, 60] deg (FK) and their FK results (IK), all reachable.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import time
import timeit

import numpy as np

import deltakins

R, r, L1, L2 = 163.7, 43.9, 524.0, 1244.0          # mm, the default geometry (lE = 0)
GAMMA = np.radians([0.0, 120.0, 240.0])             # chain azimuths
COS_G, SIN_G = np.cos(GAMMA), np.sin(GAMMA)
REPEATS = 7
BLOCK = 8192                                        # points per slice, numpy blocked
LCNC_N = 200_000                                    # points timed with rotarydeltakins
TARGETS = {"ik": 25.0, "fk": 30.0, "speedup": 5.0, "scalar": 1.5}


# -- numpy implementation of the same equations ------------------------------------------

def numpy_inverse(P, out, w):
    """Joint angles (deg, wrapped to (-180, 180]) of platform points P (n, 3) into out.

    Per chain, d = P + p_i - b_i = P - (R - r) u_i; A = 2 l1 d.u_i, B = 2 l1 d_z,
    C = l1^2 + |d|^2 - l2^2 and th = atan2(B, A) + acos(C / sqrt(A^2 + B^2)) (the factor
    2 l1 cancels in the atan2 and goes to the denominator of the acos).  w: a dict of
    preallocated (n,) temporaries.  Rows with an unreachable chain become NaN."""
    x, y, z = P[:, 0], P[:, 1], P[:, 2]
    D = r - R
    k0, z2, du, t, acc = w["k0"], w["z2"], w["a"], w["b"], w["c"]
    # |d|^2 + l1^2 - l2^2 = |P|^2 + 2 D (P.u_i) + D^2 + l1^2 - l2^2: shared part in k0
    np.multiply(z, z, out=z2)
    np.multiply(x, x, out=k0)
    np.multiply(y, y, out=t)
    k0 += t
    k0 += z2
    k0 += D * D + L1 * L1 - L2 * L2
    with np.errstate(invalid="ignore"):
        for i in range(3):
            np.multiply(x, COS_G[i], out=du)
            np.multiply(y, SIN_G[i], out=t)
            du += t                                     # P.u_i
            np.multiply(du, 2.0 * D, out=acc)
            acc += k0                                   # C
            du += D                                     # d.u_i
            np.multiply(du, du, out=t)                  # (np.hypot is 4x slower)
            t += z2
            np.sqrt(t, out=t)
            t *= 2.0 * L1                               # sqrt(A^2 + B^2)
            acc /= t
            np.arccos(acc, out=acc)                     # NaN where unreachable
            np.arctan2(z, du, out=t)
            t += acc
            col = out[:, i]
            np.multiply(t, 180.0 / np.pi, out=col)
            np.subtract(col, 360.0, out=col, where=col > 180.0)
    np.add(out[:, 0], out[:, 1], out=t)                 # NaN if any chain is
    t += out[:, 2]
    bad = np.isnan(t)
    if bad.any():
        out[bad] = np.nan
    return out


def numpy_forward(T, out, w):
    """Platform points (mm) of joint angles T (n, 3) (deg) into out: the lower
    intersection of the spheres centred s_i = b_i + l1 a_i - p_i, radius l2.

    s_i = (rho_i cos g_i, rho_i sin g_i, l1 sin th_i) with rho_i = R - r + l1 cos th_i.
    Subtracting sphere 0 from spheres 1, 2 leaves two planes; solve them for x, y as
    linear functions of z (Cramer), put those into sphere 0 and take the lower root of
    the quadratic in z.  NaN where the spheres do not meet."""
    sx, sy, sz, n = w["sx"], w["sy"], w["sz"], w["n"]
    t = w["t"]
    for i in range(3):
        np.multiply(T[:, i], np.pi / 180.0, out=t)
        np.sin(t, out=sz[i])
        np.cos(t, out=t)
        t *= L1
        t += R - r                                      # rho_i
        np.multiply(t, COS_G[i], out=sx[i])
        np.multiply(t, SIN_G[i], out=sy[i])
        np.multiply(t, t, out=n[i])
        sz[i] *= L1
        np.multiply(sz[i], sz[i], out=t)
        n[i] += t
        n[i] *= 0.5                                     # |s_i|^2 / 2
    # planes (s_j - s_0) . X = (|s_j|^2 - |s_0|^2) / 2, j = 1, 2: rows (a_j, b_j, c_j | h_j)
    a1, b1, c1, h1, a2, b2, c2, h2 = (w[k] for k in ("a1", "b1", "c1", "h1", "a2", "b2", "c2", "h2"))
    for a, b, c, h, j in ((a1, b1, c1, h1, 1), (a2, b2, c2, h2, 2)):
        np.subtract(sx[j], sx[0], out=a)
        np.subtract(sy[j], sy[0], out=b)
        np.subtract(sz[j], sz[0], out=c)
        np.subtract(n[j], n[0], out=h)
    det, u, v = w["det"], w["u"], w["v"]
    np.multiply(a1, b2, out=det)
    np.multiply(a2, b1, out=t)
    det -= t
    np.divide(1.0, det, out=det)                        # 1 / det
    # x = X0 + Xz z, y = Y0 + Yz z
    X0, Xz, Y0, Yz = w["X0"], w["Xz"], w["Y0"], w["Yz"]
    for res, p, q, r_, s in ((X0, h1, b2, h2, b1), (Xz, c2, b1, c1, b2),
                             (Y0, a1, h2, a2, h1), (Yz, a2, c1, a1, c2)):
        np.multiply(p, q, out=res)                      # res = (p q - r_ s) / det
        np.multiply(r_, s, out=t)
        res -= t
        res *= det
    X0 -= sx[0]                                         # now x - s0x = X0 + Xz z
    Y0 -= sy[0]
    qa, qb, qc = u, v, det                              # qa z^2 + 2 qb z + qc = 0
    np.multiply(Xz, Xz, out=qa)
    np.multiply(Yz, Yz, out=t)
    qa += t
    qa += 1.0
    np.multiply(Xz, X0, out=qb)
    np.multiply(Yz, Y0, out=t)
    qb += t
    qb -= sz[0]
    np.multiply(X0, X0, out=qc)
    np.multiply(Y0, Y0, out=t)
    qc += t
    np.multiply(sz[0], sz[0], out=t)
    qc += t
    qc -= L2 * L2
    np.multiply(qb, qb, out=t)                          # discriminant / 4
    qc *= qa
    t -= qc
    with np.errstate(invalid="ignore"):
        np.sqrt(t, out=t)                               # NaN where the spheres miss
    t += qb
    np.negative(t, out=t)
    zc = out[:, 2]
    np.divide(t, qa, out=zc)                            # the lower root: z
    np.multiply(Xz, zc, out=t)
    np.add(X0, t, out=out[:, 0])
    out[:, 0] += sx[0]
    np.multiply(Yz, zc, out=t)
    np.add(Y0, t, out=out[:, 1])
    out[:, 1] += sy[0]
    out[np.isnan(zc)] = np.nan
    return out


def ik_workspace(n):
    return {k: np.empty(n) for k in ("k0", "z2", "a", "b", "c")}


def fk_workspace(n):
    w = {k: np.empty((3, n)) for k in ("sx", "sy", "sz", "n")}
    for k in ("t", "a1", "b1", "c1", "h1", "a2", "b2", "c2", "h2",
              "det", "u", "v", "X0", "Xz", "Y0", "Yz"):
        w[k] = np.empty(n)
    return w


def blocked(fn, make_workspace, block=BLOCK):
    """fn run over slices of ``block`` rows, reusing one block-sized workspace."""
    w = make_workspace(block)
    tail = {}

    def run(a, out):
        n = a.shape[0]
        for s in range(0, n - n % block, block):
            fn(a[s:s + block], out[s:s + block], w)
        if n % block:
            m = n % block
            if m not in tail:
                tail.clear()
                tail[m] = make_workspace(m)
            fn(a[n - m:], out[n - m:], tail[m])
        return out
    return run


# -- timing ------------------------------------------------------------------------------

def best_ns_per_point(call, n, repeats=REPEATS):
    """Best wall time of call() over `repeats` runs after one warm-up, in ns per point."""
    call()
    best = min(_timed(call) for _ in range(repeats))
    return best / n * 1e9


def _timed(call):
    t = time.perf_counter()
    call()
    return time.perf_counter() - t


def scalar_us(call, repeats=REPEATS):
    timer = timeit.Timer(call)
    number, _ = timer.autorange()
    return min(timer.repeat(repeats, number)) / number * 1e6


LCNC_CODE = r"""
import json, sys, time
try:
    import rotarydeltakins as r
except ImportError:
    print(json.dumps(None)); sys.exit()
R, r_, l1, l2, reps, pts, jts = json.load(sys.stdin)
r.set_geometry(R, l1, l2, r_)   # platformradius, thighlength, shinlength, footradius
pts = [tuple(p) for p in pts]; jts = [tuple(j) for j in jts]
inv, fwd = r.inverse, r.forward
def loop_inv():
    for x, y, z in pts: inv(x, y, z)
def loop_fwd():
    for a, b, c in jts: fwd(a, b, c)
def best(f):
    f(); ts = []
    for _ in range(reps):
        t = time.perf_counter(); f(); ts.append(time.perf_counter() - t)
    return min(ts) / len(pts) * 1e9
res = {"ik": best(loop_inv), "fk": best(loop_fwd), "version": sys.version.split()[0]}
res["inv"] = [inv(*p) for p in pts[:10000]]
res["fwd"] = [fwd(*j) for j in jts[:10000]]
print(json.dumps(res))
"""


def time_rotarydeltakins(points, joints, n):
    """ns/point of LinuxCNC's rotarydeltakins under /usr/bin/python3, and the max
    |difference| of its results from deltakins'; None when it is not installed,
    {"error": message} when the subprocess failed."""
    if not os.path.exists("/usr/bin/python3"):
        return None
    pts = np.column_stack([points[:n, 1], -points[:n, 0], points[:n, 2]])  # (y, -x, z)
    data = json.dumps([R, r, L1, L2, 3, pts.tolist(), (-joints[:n]).tolist()])
    proc = subprocess.run(["/usr/bin/python3", "-c", LCNC_CODE], input=data,
                          capture_output=True, text=True)
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["?"])[-1]}
    res = json.loads(proc.stdout)
    if res is None:
        return None
    m = len(res["inv"])
    if any(v is None for v in res["inv"] + res["fwd"]):
        res["inv_diff"] = res["fwd_diff"] = float("nan")       # it found a point unreachable
        return res
    inv = -np.array(res["inv"])                                # back to our conventions
    fx, fy, fz = np.array(res["fwd"]).T
    fwd = np.column_stack([-fy, fx, fz])                       # (x, y) = (-y_lcnc, x_lcnc)
    res["inv_diff"] = float(np.max(np.abs(inv - joints[:m])))
    res["fwd_diff"] = float(np.max(np.abs(fwd - points[:m])))
    return res


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


# -- report ------------------------------------------------------------------------------

def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=1_000_000, help="points per batch (default 1e6)")
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    n = 20_000 if args.quick else args.n

    robot = deltakins.Delta(R, r, L1, L2)
    rng = np.random.default_rng(1)
    joints = np.ascontiguousarray(rng.uniform(-20.0, 60.0, (n, 3)))
    points = robot.forward(joints)
    assert not np.isnan(points).any(), "some random joint vector did not assemble"
    out_c, out_np = np.empty((n, 3)), np.empty((n, 3))
    ik_w, fk_w = ik_workspace(n), fk_workspace(n)
    ik_blk, fk_blk = blocked(numpy_inverse, ik_workspace), blocked(numpy_forward, fk_workspace)

    # correctness first: numpy vs C on the same inputs
    ik_diff = np.max(np.abs(numpy_inverse(points, out_np, ik_w) - robot.inverse(points, out=out_c)))
    rt_diff = np.max(np.abs(out_c - joints))
    fk_diff = np.max(np.abs(numpy_forward(joints, out_np, fk_w) - robot.forward(joints, out=out_c)))
    blk_diff = max(np.max(np.abs(ik_blk(points, out_np) - robot.inverse(points))),
                   np.max(np.abs(fk_blk(joints, out_np) - robot.forward(joints))))

    t = {}
    threads = deltakins.get_num_threads()
    deltakins.set_num_threads(1)
    t["ik", "c"] = best_ns_per_point(lambda: robot.inverse(points, out=out_c), n)
    t["fk", "c"] = best_ns_per_point(lambda: robot.forward(joints, out=out_c), n)
    deltakins.set_num_threads(threads)
    t["ik", "cmt"] = best_ns_per_point(lambda: robot.inverse(points, out=out_c), n)
    t["fk", "cmt"] = best_ns_per_point(lambda: robot.forward(joints, out=out_c), n)
    t["ik", "np"] = best_ns_per_point(lambda: numpy_inverse(points, out_np, ik_w), n)
    t["fk", "np"] = best_ns_per_point(lambda: numpy_forward(joints, out_np, fk_w), n)
    t["ik", "blk"] = best_ns_per_point(lambda: ik_blk(points, out_np), n)
    t["fk", "blk"] = best_ns_per_point(lambda: fk_blk(joints, out_np), n)
    p0, j0 = points[0].tolist(), joints[0].tolist()
    t["ik", "scalar"] = scalar_us(lambda: robot.inverse(p0))
    t["fk", "scalar"] = scalar_us(lambda: robot.forward(j0))
    lcnc = time_rotarydeltakins(points, joints, min(n, LCNC_N))

    def mark(what, value, target, higher_is_better=False):
        ok = value >= target if higher_is_better else value <= target
        return f"{what} {'ok' if ok else 'MISSED'}"

    print(f"deltakins {getattr(deltakins, '__version__', '?')}  numpy {np.__version__}  "
          f"Python {platform.python_version()}  CPU: {cpu_model()} ({os.cpu_count()} cpus)")
    print(f"N = {n:,} points, best of {REPEATS} after a warm-up; numpy blocked: {BLOCK} "
          f"points per slice\n")
    row = "{:<40}{:>14}{:>14}   {}"
    print(row.format("", "IK", "FK", "target"))
    ik, fk = t["ik", "c"], t["fk", "c"]
    print(row.format("deltakins C batch, 1 thread [ns/point]", f"{ik:.1f}", f"{fk:.1f}",
                     f"IK <= {TARGETS['ik']:g}, FK <= {TARGETS['fk']:g}: "
                     f"{mark('IK', ik, TARGETS['ik'])}, {mark('FK', fk, TARGETS['fk'])}"))
    print(row.format(f"deltakins C batch, {threads} threads", f"{t['ik', 'cmt']:.1f}",
                     f"{t['fk', 'cmt']:.1f}", "deltakins.set_num_threads; default: all cores"))
    print(row.format("numpy, whole arrays  [ns/point]", f"{t['ik', 'np']:.1f}", f"{t['fk', 'np']:.1f}", ""))
    print(row.format("numpy, blocked  [ns/point]", f"{t['ik', 'blk']:.1f}", f"{t['fk', 'blk']:.1f}", ""))
    for key, c, label in (("np", "c", "speed-up vs numpy whole, 1 thread"),
                          ("blk", "c", "speed-up vs numpy blocked, 1 thread"),
                          ("blk", "cmt", f"speed-up vs numpy blocked, {threads} thr.")):
        s_ik, s_fk = t["ik", key] / t["ik", c], t["fk", key] / t["fk", c]
        goal = TARGETS["speedup"]
        print(row.format(label, f"{s_ik:.1f}x", f"{s_fk:.1f}x", f">= {goal:g}x: "
                         f"{mark('IK', s_ik, goal, True)}, {mark('FK', s_fk, goal, True)}"))
    if lcnc is None:
        print(row.format("rotarydeltakins  [ns/point]", "not installed", "not installed", ""))
    elif "error" in lcnc:
        print(row.format("rotarydeltakins  [ns/point]", "failed", "failed", lcnc["error"]))
    else:
        print(row.format(f"rotarydeltakins (py {lcnc['version']}) [ns/point]",
                         f"{lcnc['ik']:.0f}", f"{lcnc['fk']:.0f}",
                         f"Python loop over {min(n, LCNC_N):,} points"))
        print(row.format("speed-up C vs rotarydeltakins", f"{lcnc['ik'] / t['ik', 'c']:.0f}x",
                         f"{lcnc['fk'] / t['fk', 'c']:.0f}x", ""))
    ik_s, fk_s = t["ik", "scalar"], t["fk", "scalar"]
    goal = TARGETS["scalar"]
    print(row.format("scalar call, list in  [us]", f"{ik_s:.2f}", f"{fk_s:.2f}",
                     f"<= {goal:g}: {mark('IK', ik_s, goal)}, {mark('FK', fk_s, goal)}"))

    print("\nchecks (max |difference|):")
    print(f"  numpy vs C:  IK {ik_diff:.2e} deg, FK {fk_diff:.2e} mm  "
          f"(blocked numpy vs C: {blk_diff:.2e})")
    print(f"  round trip inverse(forward(theta)) - theta: {rt_diff:.2e} deg")
    if lcnc is not None and "error" not in lcnc:
        print(f"  rotarydeltakins vs C (first {len(lcnc['inv']):,} points, conventions mapped): "
              f"IK {lcnc['inv_diff']:.2e} deg, FK {lcnc['fwd_diff']:.2e} mm")


if __name__ == "__main__":
    main()
