"""The ``deltakins design`` command's body (its parser is in deltakins.cli): the
config's limits and geometry, the overrides and the bounds from the arguments, the
search, and the outputs written together."""
from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Tuple

from ..grid import WorkspaceLimits
from .plot import plot_design
from .problem import Requirement, parse_bounds, requirement_problem, search_problem
from .report import design_report, design_summary, write_ini
from .search import design

def design_command(args, default_config) -> int:
    """``deltakins design`` (its parser is in deltakins.cli).  Exit status: 0 a design
    meets the requirement, 1 none within the bounds does, 2 bad input.  The outputs
    (-o, --png, --json) are written to temporary files beside them and renamed when all
    are complete; one naming the config or another output is refused."""
    import json
    import sys

    from ...config import Ini
    from ...files import InputFileError, OutputError, Outputs
    from ..grid import GridError

    def err(text: str) -> None:
        print(f"deltakins design: {text}", file=sys.stderr)

    if args.png:
        try:
            import matplotlib  # noqa: F401
        except ImportError:
            err("--png needs matplotlib: pip install 'deltakins[viz]'")
            return 2
    try:
        import scipy.optimize  # noqa: F401
    except ImportError:
        err("needs scipy: pip install scipy")
        return 2
    problem = search_problem(args.samples, args.starts, args.local_evals, args.seed,
                             ("--samples", "--starts", "--local-evals", "--seed"))
    if not problem and not (math.isfinite(args.resolution) and args.resolution > 0):
        problem = f"--resolution {args.resolution!r} must be a positive number of mm"
    if problem:
        err(problem)
        return 2
    t0 = time.perf_counter()
    config = args.config or str(default_config())
    name = args.config or "configs/sim.ini (embedded)"
    from ...pipeline import machine_robot

    ini = Ini.read(config)
    robot0 = machine_robot(ini)
    limits = WorkspaceLimits.from_ini(ini)
    try:
        limits = _override(limits, args)
        if robot0.frame != "seed":  # the search builds the seed's robots: its joint sign
            limits, robot0 = limits.with_joints_negated(), robot0.with_frame("seed")
        req = Requirement(args.diameter, args.height, args.z_top, args.min_gci, args.min_speed, args.max_arms)
        start = {"R": robot0.R, "r": robot0.r, "l1": robot0.l1, "l2": robot0.l2}
        bounds = parse_bounds(args.bounds, robot0.r, start)
    except ValueError as exc:
        err(str(exc))
        return 2
    nothing, too_fine = requirement_problem(req, bounds)
    if too_fine:
        err(too_fine)
        return 2
    try:
        with Outputs(inputs=[config]) as outputs:
            # refused before the search if one names the config or another output; -o is
            # claimed only if there is a design to write
            files = {flag: outputs.claim(path, flag) for flag, path in
                     (("--png", args.png), ("--json", args.json)) if path}
            if args.output:
                outputs.check(args.output, "-o")
            if nothing:
                outputs.discard()
                for path in (args.output, args.png, args.json):
                    if path:
                        print(f"  {path}: not written (nothing fits)")
                err(f"no geometry within the bounds meets the requirement, {req.describe()}: "
                    f"{nothing}")
                return 1
            if robot0.is_exact:
                print(f"  note: {name} has an exact model ([CHAIN_n]); the design is of the "
                      "nominal robot")
            res = design(limits, req, args.criterion, bounds, lE=robot0.lE, start=start,
                         samples=args.samples, starts=args.starts, max_local=args.local_evals,
                         seed=args.seed, resolution_mm=args.resolution,
                         progress=lambda text: print(f"  {text}"))
            lines = design_summary(res, name)
            written = []
            if args.output:
                if res.feasible:
                    write_ini(outputs.claim(args.output, "-o"), res, config=config)
                    written.append(f"ini {args.output}")
                else:
                    print(f"  {args.output}: not written (no design meets the requirement)")
            if args.png:
                t = time.perf_counter()
                plot_design(res, files["--png"], config_robot=robot0)
                res.timing["png"] = time.perf_counter() - t
                written.append(f"png {args.png}")
            res.timing["command"] = time.perf_counter() - t0
            if args.json:
                with open(files["--json"], "w", encoding="utf-8") as fh:
                    json.dump(design_report(res, config=name), fh, indent=2, allow_nan=False)
                    fh.write("\n")
                written.append(f"json {args.json}")
    except (OutputError, InputFileError) as exc:
        err(str(exc))
        return 2
    except GridError as exc:
        err(f"the verifying scan: --resolution {args.resolution:g}: {exc}")
        return 2
    for line in lines:
        print(line)
    if written:
        print(f"  wrote {', '.join(written)}")
    print(f"  {res.timing['command']:.1f} s in all")
    if not res.feasible:
        g = res.best.geometry
        err(f"no geometry within the bounds meets the requirement, {req.describe()}: the nearest, "
            f"R={g['R']:g} r={g['r']:g} l1={g['l1']:g} l2={g['l2']:g} mm, misses "
            f"{'; '.join(res.misses) or 'it'}")
        return 1
    return 0


def _override(limits: WorkspaceLimits, args) -> WorkspaceLimits:
    kw = {}
    if getattr(args, "joint_range", None):
        lo, hi = _range(args.joint_range, "--joint-range")
        kw.update(joint_min=(lo,) * 3, joint_max=(hi,) * 3)
    if getattr(args, "elbow_range", None):
        lo, hi = _range(args.elbow_range, "--elbow-range")
        kw.update(elbow_min=lo, elbow_max=hi)
    if getattr(args, "swing_limit", None) is not None:
        if args.swing_limit <= 0:
            raise ValueError("--swing-limit must be positive")
        kw["swing_limit"] = args.swing_limit
    if getattr(args, "min_conditioning", None) is not None:
        if not 0.0 <= args.min_conditioning <= 1.0:
            raise ValueError("--min-conditioning must be in [0, 1] (it is 1/cond(J))")
        kw["min_conditioning"] = args.min_conditioning
    return replace(limits, **kw) if kw else limits


def _range(text: str, what: str) -> Tuple[float, float]:
    lo_s, colon, hi_s = text.partition(":")
    try:
        lo, hi = float(lo_s), float(hi_s)
    except ValueError:
        raise ValueError(f"{what} {text!r}: expected MIN:MAX in degrees") from None
    if not colon or not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ValueError(f"{what} {text!r}: expected MIN:MAX in degrees with MIN <= MAX")
    return lo, hi
