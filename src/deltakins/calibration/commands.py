"""The ``calibrate`` and ``simulate-measurements`` subcommands (their parsers are in
deltakins.cli).  Exit status as the CLI's: 0 done (warnings on stderr), 1 refused (a
plan the config's limits do not allow), 2 bad input (the data, the config, usage)."""
from __future__ import annotations

import os
import sys

import numpy as np

EXIT_OK, EXIT_REFUSED, EXIT_BAD_INPUT = 0, 1, 2


def _err(text: str) -> None:
    print(text, file=sys.stderr)


def _need_scipy(what: str) -> bool:
    try:
        import scipy.optimize  # noqa: F401
    except ImportError:
        _err(f"deltakins {what} needs scipy: pip install scipy")
        return False
    return True


def calibrate_command(args, default_config) -> int:
    from ..config import ConfigError
    from . import CalibrationError, PlanError, calibrate, format_report, plan, \
        read_measurements, write_config

    config = args.config or str(default_config())
    if args.plan is not None:
        if args.measurements:
            _err("deltakins calibrate: --plan N makes a measurement program; give no MEAS.csv")
            return EXIT_BAD_INPUT
        if args.plan < 1:
            _err(f"deltakins calibrate: --plan {args.plan}: the number of poses must be >= 1")
            return EXIT_BAD_INPUT
        try:
            p = plan(config, args.plan, seed=args.seed, dwell=args.dwell)
        except PlanError as exc:
            _err(f"deltakins calibrate --plan: {exc}")
            return EXIT_REFUSED
        except ValueError as exc:
            if isinstance(exc, ConfigError):
                raise
            _err(f"deltakins calibrate --plan: {exc}")
            return EXIT_REFUSED
        if args.output:
            with open(args.output, "w", encoding="utf-8") as fh:
                fh.write(p.program)
        else:
            sys.stdout.write(p.program)
        o, r = p.observability, p.random
        out = sys.stderr if not args.output else sys.stdout
        print(f"{args.output or 'plan'}: {len(p.points)} poses out of {p.candidates} valid "
              f"candidates; observability O1 {o['O1']:.4g} (random poses {r['O1']:.4g}), "
              f"condition number {o['cond']:.4g} (random {r['cond']:.4g}), O3 {o['O3']:.4g} "
              f"(random {r['O3']:.4g}); the program passes deltakins check"
              + (f" ({p.replaced} candidate(s) replaced: their moves failed it)" if p.replaced else ""),
              file=out)
        return EXIT_OK
    if not args.measurements:
        _err("deltakins calibrate: give MEAS.csv (or --plan N)")
        return EXIT_BAD_INPUT
    if not args.output:
        _err("deltakins calibrate: -o OUT.ini is required (the calibrated config)")
        return EXIT_BAD_INPUT
    if not _need_scipy("calibrate"):
        return EXIT_BAD_INPUT
    try:
        meas = read_measurements(args.measurements)
        cal = calibrate(meas, config, folds=args.folds, reject_outliers=not args.keep_outliers)
    except CalibrationError as exc:
        _err(f"deltakins calibrate: {exc}")
        return EXIT_BAD_INPUT
    print(format_report(cal, source=config, warnings=False))
    for w in cal.warnings:
        _err(f"deltakins calibrate: warning: {w}")
    write_config(args.output, cal, config=config, data=args.measurements)
    print(f"wrote {args.output}: the exact model ([CHAIN_0]..[CHAIN_2]); deltakins run "
          f"--config {args.output} compensates with it")
    return EXIT_OK


def simulate_command(args, default_config) -> int:
    from ..kinematics import Delta
    from . import inifile, perturb, simulate, write_measurements
    from .poses import candidates, program_poses

    config = args.config or str(default_config())
    for name in ("error_mm", "error_deg", "noise"):
        if getattr(args, name) < 0:
            _err(f"deltakins simulate-measurements: --{name.replace('_', '-')} must be >= 0")
            return EXIT_BAD_INPUT
    controller = Delta.from_ini(config)
    rng = np.random.default_rng(args.seed)
    if args.program:
        from ..gcode import GCodeError
        from ..run import home_point
        from ..config import Ini
        try:
            targets, _ = program_poses(args.program, start=home_point(Ini.read(config), controller))
        except GCodeError as exc:
            _err(str(exc))
            return EXIT_BAD_INPUT
        if len(targets) == 0:
            _err(f"{args.program}: no poses: the program dwells (G4) nowhere")
            return EXIT_BAD_INPUT
    else:
        if args.poses < 1:
            _err("deltakins simulate-measurements: --poses must be >= 1")
            return EXIT_BAD_INPUT
        _, targets = candidates(config, args.poses, rng)
    true = perturb(controller, args.error_mm, args.error_deg, rng)
    sim = simulate(controller, targets, true=true, noise=args.noise,
                   seed=int(rng.integers(2**31)))
    m = sim.measurements
    lost = len(targets) - len(m)
    write_measurements(args.output, m.joints, m.points, comments=[
        f"deltakins simulate-measurements: config {os.path.abspath(config)}",
        f"errors: every chain parameter N(0, {args.error_mm:g} mm / {args.error_deg:g} deg); "
        f"noise N(0, {args.noise:g} mm) per coordinate; seed {args.seed}",
        "j0,j1,j2: the commanded joint angles (deg); x,y,z: the measured tool point (mm)"])
    e = np.linalg.norm(sim.exact_points - sim.targets, axis=1)
    print(f"wrote {args.output}: {len(m)} poses; the robot with errors is off its targets by "
          f"{np.sqrt(np.mean(e ** 2)):.4g} mm RMS, {e.max():.4g} mm max")
    if lost:
        _err(f"deltakins simulate-measurements: warning: {lost} target(s) the robot with errors "
             "cannot reach were left out")
    if args.truth:
        inifile.write(args.truth, sim.true, config=config,
                      comments=["the simulated robot's true geometry (deltakins "
                                f"simulate-measurements, seed {args.seed})"])
        print(f"wrote {args.truth}: the true model, for comparison")
    return EXIT_OK
