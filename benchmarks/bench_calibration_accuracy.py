"""Calibration accuracy over many simulated robots: the nominal model, 60 random poses
and 60 planned poses, on held-out poses against the true robot.

    python benchmarks/bench_calibration_accuracy.py [--robots 20] [--held-out 1000] [--poses 60]

Each robot is configs/sim.ini with errors N(0, 0.5 mm / 0.3 deg) on all 33 chain
parameters (``cal.perturb``, robot k seeded 1000 + k).  It is measured with 0.01 mm noise
per coordinate at N poses, twice:

* ``random``: N valid poses drawn for it (``poses.candidates``, seeded 2000 + k: reachable,
  regular, within the limits with margins, as the planner's candidates);
* ``planned``: the N poses of ``deltakins calibrate --plan N`` (``cal.plan(SIM, N)``, its
  default seed 0; the same program for every robot, as a user would run it);

and each data set is calibrated with ``cal.calibrate`` (the whole procedure, 5-fold
cross-validation included).  The held-out poses are other valid poses (seed 99), the
same for every robot.  Per robot and model (nominal = the config's, or calibrated):

* prediction error: |model.forward(theta) - true.forward(theta)| at the held-out joints;
* compensation: the target commanded through the model's inverse kinematics and the
  true robot moved there: |true.forward(model.inverse(x)) - x| at the held-out targets;
* fit residual RMS (``Calibration.after``) and 5-fold cross-validation RMS (both against
  the noisy measured points), and the condition number of the scaled identification
  Jacobian of the 24 identifiable parameters at the estimate (``Calibration.data.cond``).

Prints the README's markdown table: medians and worst over the robots.
"""
from __future__ import annotations

import argparse
import math
import platform
import time
from pathlib import Path

import numpy as np

import deltakins as dk
from deltakins import calibration as cal
from deltakins.calibration.poses import candidates

ROOT = Path(__file__).resolve().parents[1]
SIM = ROOT / "configs" / "sim.ini"
ERROR_MM, ERROR_DEG, NOISE = 0.5, 0.3, 0.01


def rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e ** 2)))


def mm(v: float) -> str:
    """Two significant figures below 1 mm, one decimal above (0.0071, 0.031, 5.1, 11.2)."""
    if not math.isfinite(v) or v <= 0:
        return f"{v:g}"
    return f"{v:.{max(1, 1 - math.floor(math.log10(v)))}f}"


def errors(model: dk.Delta, true: dk.Delta, held_th: np.ndarray, held_x: np.ndarray):
    """(prediction errors, compensation errors, compensation targets the model's IK
    cannot reach), mm, at the held-out poses."""
    pred = np.linalg.norm(model.forward(held_th) - true.forward(held_th), axis=1)
    comp = np.linalg.norm(true.forward(model.inverse(held_x)) - held_x, axis=1)
    lost = int(np.isnan(comp).sum())
    return pred, comp[~np.isnan(comp)], lost


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=20)
    ap.add_argument("--held-out", type=int, default=1000)
    ap.add_argument("--poses", type=int, default=60)
    ap.add_argument("--quick", action="store_true", help="2 robots, 200 held-out poses, as the test suite runs it (it completes and its checks hold; no figure to keep)")
    args = ap.parse_args()
    if args.quick:
        args.robots, args.held_out = 2, 200
    t0 = time.perf_counter()
    controller = dk.Delta.from_ini(SIM)
    n = args.poses
    plan = cal.plan(SIM, n)  # deltakins calibrate --plan N (seed 0)
    held_th, held_x = candidates(SIM, args.held_out, np.random.default_rng(99))
    cols = ("nominal", "random", "planned")
    rows = {c: {"rms": [], "max": [], "comp": [], "comp_max": [], "fit": [], "cv": [],
                "cond": [], "warnings": 0, "lost": 0, "poses": []} for c in cols}
    for k in range(args.robots):
        true = cal.perturb(controller, ERROR_MM, ERROR_DEG, np.random.default_rng(1000 + k))
        _, random_x = candidates(SIM, n, np.random.default_rng(2000 + k))
        models = {"nominal": controller}
        for name, targets in (("random", random_x), ("planned", plan.points)):
            sim = cal.simulate(controller, targets, true=true, noise=NOISE, seed=3000 + k)
            c = cal.calibrate(sim.measurements, SIM)
            r = rows[name]
            r["fit"].append(c.after[0])
            r["cv"].append(c.cv["rms"])
            r["cond"].append(c.data.cond)
            r["warnings"] += len(c.warnings)
            r["poses"].append(int(c.used.sum()))
            models[name] = c.robot
        for name, model in models.items():
            pred, comp, lost = errors(model, true, held_th, held_x)
            r = rows[name]
            r["rms"].append(rms(pred))
            r["max"].append(float(pred.max()))
            r["comp"].append(rms(comp))
            r["comp_max"].append(float(comp.max()))
            r["lost"] += lost

    def med(c, key):
        return float(np.median(rows[c][key]))

    def worst(c, key):
        return float(np.max(rows[c][key]))

    R = args.robots
    print(f"deltakins calibration accuracy: {platform.processor() or platform.machine()}, "
          f"numpy {np.__version__}; {R} robots, errors N(0, {ERROR_MM:g} mm / {ERROR_DEG:g} deg), "
          f"noise {NOISE:g} mm, {n} poses, {len(held_x)} held-out poses, {SIM.relative_to(ROOT)}")
    print(f"plan: {len(plan.points)} poses of {plan.candidates} candidates; "
          f"poses fitted (min) random {min(rows['random']['poses'])}, "
          f"planned {min(rows['planned']['poses'])}; calibrate() warnings: random "
          f"{rows['random']['warnings']}, planned {rows['planned']['warnings']}; held-out targets "
          f"a model's IK cannot reach: {sum(rows[c]['lost'] for c in cols)}")
    print()
    print(f"| | nominal model | {n} random poses | {n} planned poses |")
    print("| --- | --- | --- | --- |")
    print(f"| held-out prediction error, RMS (median / worst of {R} robots) | "
          + " | ".join(f"{mm(med(c, 'rms'))} / {mm(worst(c, 'rms'))} mm" for c in cols) + " |")
    print(f"| held-out prediction error, max (median of {R}) | "
          + " | ".join(f"{mm(med(c, 'max'))} mm" for c in cols) + " |")
    print("| compensation: real tool vs target, RMS (median / worst) | "
          + " | ".join(f"{mm(med(c, 'comp'))} / {mm(worst(c, 'comp'))} mm" for c in cols) + " |")
    print("| fit residual RMS / 5-fold cross-validation RMS (vs noisy points, median) | | "
          + " | ".join(f"{mm(med(c, 'fit'))} / {mm(med(c, 'cv'))} mm" for c in cols[1:]) + " |")
    print(f"| condition number of the scaled identification Jacobian (median / worst) | | "
          + " | ".join(f"{med(c, 'cond'):.0f} / {worst(c, 'cond'):.0f}" for c in cols[1:]) + " |")
    print()
    print("compensation, max (median of the robots): "
          + ", ".join(f"{c} {mm(med(c, 'comp_max'))} mm" for c in cols)
          + f" ({time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    main()
