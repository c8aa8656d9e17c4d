"""The ``calibrate`` and ``simulate-measurements`` subcommands (their parsers are in
deltakins.cli).  Exit status as the CLI's: 0 done (warnings on stderr), 1 refused (a
plan the config's limits do not allow), 2 bad input (the data, the config, a flag out
of range, an output that names an input or another output).

Every flag is checked here, whatever parser built ``args``.  The outputs are written to
temporary files beside them and renamed when all are complete: an interrupted or
failed command leaves the previous files (or none), never a truncated one.
"""
from __future__ import annotations

import math
import os
import sys
from typing import Optional

import numpy as np

from .. import limits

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


def _whole(value, flag: str, lo: int, hi: Optional[int] = None) -> str:
    """Why ``value`` is not a whole number in lo..hi ('' if it is)."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        return f"{flag} {value!r}: must be a whole number"
    if value < lo or (hi is not None and value > hi):
        return f"{flag} {value}: must be " + (f"from {lo} to {hi:,}" if hi is not None
                                              else f"{lo} or more")
    return ""


def _real(value, flag: str, lo: float = 0.0, hi: float = math.inf, *, open_lo=False) -> str:
    """Why ``value`` is not a finite number in [lo, hi] (or (lo, hi]) ('' if it is)."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        return f"{flag} {value!r}: must be a number"
    if not math.isfinite(v):
        return f"{flag} {value!r}: must be finite"
    if v < lo or (open_lo and v == lo) or v > hi:
        return f"{flag} {v:g}: must be " + (f"more than {lo:g}" if open_lo else f"at least {lo:g}") \
            + (f" and at most {hi:g}" if math.isfinite(hi) else "")
    return ""


def _max_program_time(config) -> float:
    from ..config import Ini

    return Ini.read(config).number("TRAJ", "MAX_PROGRAM_TIME", limits.MAX_PROGRAM_TIME)


# -- calibrate -------------------------------------------------------------------------------

def _plan_problem(args, config) -> str:
    """Why the --plan flags cannot be used, or ''."""
    problem = (_whole(args.plan, "--plan", 1, limits.MAX_PLAN_POSES)
               or _real(args.dwell, "--dwell", 0.001)
               or _whole(args.seed, "--seed", 0))
    if problem:
        return problem
    most = _max_program_time(config)
    if args.plan * args.dwell > most:
        return (f"--dwell {args.dwell:g} s at {args.plan} poses is {args.plan * args.dwell:g} s of "
                f"dwelling, more than the {most:g} s a program may take ([TRAJ]MAX_PROGRAM_TIME)")
    return ""


def _plan(args, config) -> int:
    from ..config import ConfigError
    from ..files import InputFileError, OutputError, Outputs
    from . import plan

    problem = _plan_problem(args, config)
    if problem:
        _err(f"deltakins calibrate: {problem}")
        return EXIT_BAD_INPUT
    try:
        with Outputs(inputs=[config]) as outputs:
            target = outputs.claim(args.output, "-o") if args.output else None
            try:
                p = plan(config, args.plan, seed=args.seed, dwell=args.dwell)
            except ValueError as exc:
                if isinstance(exc, (ConfigError, InputFileError)):
                    raise
                _err(f"deltakins calibrate --plan: {exc}")
                outputs.discard()
                return EXIT_REFUSED
            if target:
                with open(target, "w", encoding="utf-8") as fh:
                    fh.write(p.program)
            else:
                sys.stdout.write(p.program)
    except (OutputError, InputFileError) as exc:
        _err(f"deltakins calibrate: {exc}")
        return EXIT_BAD_INPUT
    o, r = p.observability, p.random
    out = sys.stderr if not args.output else sys.stdout
    print(f"{args.output or 'plan'}: {len(p.points)} poses out of {p.candidates} valid "
          f"candidates; observability O1 {o['O1']:.4g} (random poses {r['O1']:.4g}), "
          f"condition number {o['cond']:.4g} (random {r['cond']:.4g}), O3 {o['O3']:.4g} "
          f"(random {r['O3']:.4g}); the program passes deltakins check"
          + (f" ({p.replaced} candidate(s) replaced: their moves failed it)" if p.replaced else ""),
          file=out)
    return EXIT_OK


def calibrate_command(args, default_config) -> int:
    from ..files import InputFileError, OutputError, Outputs
    from . import CalibrationError, calibrate, format_report, read_measurements, write_config

    config = args.config or str(default_config())
    if args.plan is not None:
        if args.measurements:
            _err("deltakins calibrate: --plan N makes a measurement program; give no MEAS.csv")
            return EXIT_BAD_INPUT
        return _plan(args, config)
    if not args.measurements:
        _err("deltakins calibrate: give MEAS.csv (or --plan N)")
        return EXIT_BAD_INPUT
    if not args.output:
        _err("deltakins calibrate: -o OUT.ini is required (the calibrated config)")
        return EXIT_BAD_INPUT
    folds = args.folds
    problem = _whole(folds, "--folds", 0, limits.MAX_CV_FOLDS)
    if not problem and folds == 1:
        problem = "--folds 1: must be 0 (no cross-validation) or at least 2"
    if problem:
        _err(f"deltakins calibrate: {problem}")
        return EXIT_BAD_INPUT
    if not _need_scipy("calibrate"):
        return EXIT_BAD_INPUT
    try:
        with Outputs(inputs=[args.measurements, config]) as outputs:
            target = outputs.claim(args.output, "-o")
            meas = read_measurements(args.measurements)
            cal = calibrate(meas, config, folds=folds, reject_outliers=not args.keep_outliers)
            write_config(target, cal, config=config, data=args.measurements)
    except (CalibrationError, OutputError, InputFileError) as exc:
        _err(f"deltakins calibrate: {exc}")
        return EXIT_BAD_INPUT
    print(format_report(cal, source=config, warnings=False))
    for w in cal.warnings:
        _err(f"deltakins calibrate: warning: {w}")
    print(f"wrote {args.output}: the exact model ([CHAIN_0]..[CHAIN_2]); deltakins run "
          f"--config {args.output} compensates with it")
    return EXIT_OK


# -- simulate-measurements ----------------------------------------------------------------------

def _simulate_problem(args, controller) -> str:
    """Why the flags cannot be used, or ''.  A length error or a noise beyond the robot's
    arms (l1 + l2) makes no robot with errors and measures nothing; an angle error of
    90 deg or more leaves no actuated axis."""
    arms = controller.l1 + controller.l2
    for flag, value, hi in (("--error-mm", args.error_mm, arms), ("--noise", args.noise, arms)):
        problem = _real(value, flag, 0.0, hi)
        if problem:
            return problem + (" (the robot's arms, l1 + l2)" if "at most" in problem else "")
    problem = (_real(args.error_deg, "--error-deg", 0.0, 90.0) or _whole(args.seed, "--seed", 0))
    if not problem and not args.program:
        problem = _whole(args.poses, "--poses", 1, limits.MAX_MEASUREMENTS)
    return problem


def _targets(args, config, controller, rng, outputs):
    """The target tool points: where --program dwells, or --poses random valid ones."""
    from ..config import ConfigError, Ini
    from ..gcode import options_from_ini
    from ..pipeline import home_point
    from .measurements import CalibrationError
    from .poses import candidates, program_poses

    if not args.program:
        try:
            return candidates(config, args.poses, rng)[1]
        except ValueError as exc:  # the limits leave no room for poses
            if isinstance(exc, ConfigError):
                raise
            raise CalibrationError(str(exc), config) from None
    ini = Ini.read(config)
    options = options_from_ini(ini)
    if getattr(args, "max_lines", None):
        options["max_lines"] = args.max_lines
    files = []
    targets, _ = program_poses(args.program, start=home_point(ini, controller), files_read=files,
                               **options)
    outputs.refuse_inputs(files)  # a subroutine file the program called is an input too
    return targets


def simulate_command(args, default_config) -> int:
    from ..files import InputFileError, OutputError, Outputs
    from ..gcode import GCodeError
    from . import CalibrationError, inifile, perturb, simulate, write_measurements
    from .measurements import require_seed_frame

    config = args.config or str(default_config())
    from ..pipeline import machine_robot

    controller = machine_robot(config)
    try:
        require_seed_frame(controller, config)
    except CalibrationError as exc:
        _err(f"deltakins simulate-measurements: {exc}")
        return EXIT_BAD_INPUT
    problem = _simulate_problem(args, controller)
    if problem:
        _err(f"deltakins simulate-measurements: {problem}")
        return EXIT_BAD_INPUT
    rng = np.random.default_rng(args.seed)
    try:
        with Outputs(inputs=[config, args.program]) as outputs:
            meas_file = outputs.claim(args.output, "-o")
            truth_file = outputs.claim(args.truth, "--truth") if args.truth else None
            targets = _targets(args, config, controller, rng, outputs)
            if len(targets) == 0:
                raise CalibrationError("no poses: the program dwells (G4) nowhere" if args.program
                                       else "no valid poses within the config's limits",
                                       args.program or config)
            try:
                true = perturb(controller, args.error_mm, args.error_deg, rng)
            except ValueError as exc:  # the random errors make lengths negative, say
                raise CalibrationError(f"--error-mm {args.error_mm:g} / --error-deg "
                                       f"{args.error_deg:g}: the robot with these random errors is "
                                       f"not a robot ({exc}): give smaller errors") from None
            sim = simulate(controller, targets, true=true, noise=args.noise,
                           seed=int(rng.integers(2**31)))
            m = sim.measurements
            if len(m) == 0:
                raise CalibrationError(f"the robot with these errors reaches none of the "
                                       f"{len(targets)} targets: give smaller errors")
            _write(args, sim, meas_file, truth_file, config, write_measurements, inifile)
    except (GCodeError, CalibrationError, InputFileError, OutputError) as exc:
        _err(f"deltakins simulate-measurements: {exc}" if not isinstance(exc, GCodeError)
             else str(exc))
        return EXIT_BAD_INPUT
    e = np.linalg.norm(sim.exact_points - sim.targets, axis=1)
    print(f"wrote {args.output}: {len(m)} poses; the robot with errors is off its targets by "
          f"{np.sqrt(np.mean(e ** 2)):.4g} mm RMS, {e.max():.4g} mm max")
    lost = len(targets) - len(m)
    if lost:
        _err(f"deltakins simulate-measurements: warning: {lost} target(s) the robot with errors "
             "cannot reach were left out")
    if args.truth:
        print(f"wrote {args.truth}: the true model, for comparison")
    return EXIT_OK


def _write(args, sim, meas_file, truth_file, config, write_measurements, inifile) -> None:
    m = sim.measurements
    write_measurements(meas_file, m.joints, m.points, comments=[
        f"deltakins simulate-measurements: config {os.path.abspath(config)}",
        f"errors: every chain parameter N(0, {args.error_mm:g} mm / {args.error_deg:g} deg); "
        f"noise N(0, {args.noise:g} mm) per coordinate; seed {args.seed}",
        "j0,j1,j2: the commanded joint angles (deg); x,y,z: the measured tool point (mm)"])
    if truth_file:
        inifile.write(truth_file, sim.true, config=config,
                      comments=["the simulated robot's true geometry (deltakins "
                                f"simulate-measurements, seed {args.seed})"])
