"""Calibration speed and how it scales with the number of poses, the analytic
identification Jacobian beside scipy's finite differences, in one run.

    python benchmarks/bench_calibrate.py [--poses 30 60 120 240] [--repeats 5]

A simulated robot (configs/sim.ini with errors N(0, 0.5 mm / 0.3 deg) on all 33 chain
parameters), measured at N valid poses with 0.01 mm noise.  Per N:

* ``fit, analytic``: one least-squares fit of the 24 identifiable parameters
  (``identify.fit``: scipy's Levenberg-Marquardt, MINPACK, with the implicit-function
  Jacobian, vectorised numpy over the poses; the model is the C forward kinematics);
* ``fit, 2-point``: the same fit with scipy's finite-difference Jacobian (the reference:
  24 extra model evaluations per Jacobian);
* ``calibrate()``: the whole procedure with the analytic Jacobian: data checks, the
  structural SVD, the fit, outlier screening, standard errors, the workspace
  uncertainty and 5-fold cross-validation (5 more fits);

best of REPEATS wall-clock seconds, the model evaluations (forward kinematics of all
N poses, the finite-difference ones included), and the accuracy on 200
held-out poses against the true robot (both fits reach the same minimum: their
difference is printed).
"""
from __future__ import annotations

import argparse
import platform
import time
from pathlib import Path

import numpy as np

import deltakins as dk
from deltakins import calibration as cal
from deltakins.calibration import identify
from deltakins.calibration import params as P
from deltakins.calibration.poses import candidates

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "configs" / "sim.ini"


def best(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, nargs="+", default=[30, 60, 120, 240])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="small sizes, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    if args.quick:
        args.poses, args.repeats = [30, 60], 1
    controller = dk.Delta.from_ini(SIM)
    true = cal.perturb(controller, 0.5, 0.3, np.random.default_rng(1))
    n_max = max(args.poses)
    _, targets = candidates(SIM, n_max + 200, np.random.default_rng(2))
    sim = cal.simulate(controller, targets, true=true, noise=0.01, seed=3)
    held = sim.measurements.joints[n_max:]
    truth = true.forward(held)
    _, _, free = cal.structure(controller)
    q0 = P.vector(controller.chains)
    cal.calibrate(sim.measurements.subset(np.arange(30)), SIM)  # warm-up: imports, caches

    print(f"deltakins calibration benchmark: {platform.processor() or platform.machine()}, "
          f"numpy {np.__version__}, best of {args.repeats}")
    print(f"{'poses':>5} | {'fit analytic':>12} {'nfev':>4} | {'fit 2-point':>11} {'nfev':>4} "
          f"{'speed-up':>8} | {'calibrate()':>11} | {'held-out RMS':>12} | {'|dq| a-fd':>9}")
    for n in args.poses:
        m = sim.measurements.subset(np.arange(n))
        ta, fa = best(lambda m=m: identify.fit(m.joints, m.points, q0, free, controller),
                      args.repeats)
        tf, ff = best(lambda m=m: identify.fit(m.joints, m.points, q0, free, controller,
                                               jac="2-point"), args.repeats)
        tc, c = best(lambda m=m: cal.calibrate(m, SIM), args.repeats)
        err = np.linalg.norm(c.robot.forward(held) - truth, axis=1)
        print(f"{n:>5} | {ta * 1e3:>9.1f} ms {fa.nfev:>4} | {tf * 1e3:>8.1f} ms {ff.nfev:>4} "
              f"{tf / ta:>7.1f}x | {tc * 1e3:>8.1f} ms | {np.sqrt(np.mean(err ** 2)):>9.4f} mm | "
              f"{np.abs(fa.q - ff.q).max():>9.1e}")


if __name__ == "__main__":
    main()
