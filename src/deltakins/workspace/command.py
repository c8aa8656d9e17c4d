"""``deltakins workspace``: the command (the analysis is in :mod:`.grid`, :mod:`.cylinder`,
:mod:`.analysis`).

Exit status: 0 done, 1 no usable cylinder, 2 bad input (the config, a flag, a grid too
large for limits.MAX_WORKSPACE_POINTS, an output that names the config or another
output).  The outputs (--json, --png, --rrd) are written to temporary files beside
them and renamed when all are complete: an interrupted or failed command leaves the
previous files, never a truncated one.
"""
from __future__ import annotations

import math
import sys

EXIT_OK, EXIT_REFUSED, EXIT_BAD_INPUT = 0, 1, 2


def _err(text: str) -> None:
    print(f"deltakins workspace: {text}", file=sys.stderr)


def _bad_flags(args) -> str:
    """Why the flags cannot be used (parsers other than deltakins.cli's included), or ''."""
    for flag, value in (("--resolution", args.resolution), ("--height", args.height)):
        if value is None and flag == "--height":
            continue
        try:
            ok = math.isfinite(float(value)) and float(value) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            return f"{flag} {value!r}: must be a positive number of mm"
    return ""


def workspace_command(args, default_config) -> int:
    import json
    import time

    from ..files import InputFileError, OutputError, Outputs
    from . import analyse, summary
    from .analysis import json_ready
    from .grid import GridError

    problem = _bad_flags(args)
    if problem:
        _err(problem)
        return EXIT_BAD_INPUT
    for wanted, module, extra in ((args.png, "matplotlib", "viz"), (args.rrd, "rerun", "viewer")):
        if wanted:
            try:
                __import__(module)
            except ImportError:
                _err(f"{'--png' if module == 'matplotlib' else '--rrd'} needs {module}: "
                     f"pip install 'deltakins[{extra}]'")
                return EXIT_BAD_INPUT
    config = args.config or str(default_config())
    t0 = time.perf_counter()
    try:
        with Outputs(inputs=[config]) as outputs:
            # claimed first: an output naming the config or another output is refused
            # before the scan; each is renamed into place only when all are written
            files = {flag: outputs.claim(path, flag) for flag, path in
                     (("--json", args.json), ("--png", args.png), ("--rrd", args.rrd)) if path}
            try:
                ws, cyl, rep = analyse(config, resolution_mm=float(args.resolution),
                                       height=args.height, refine=not args.coarse,
                                       config_name=args.config or "configs/sim.ini (embedded)")
            except GridError as exc:
                raise GridError(f"--resolution {float(args.resolution):g}: {exc}") from None
            lines = summary(rep)
            if args.png:
                from .plots import plot_report
                t = time.perf_counter()
                plot_report(ws, cyl, rep, files["--png"])
                rep["timing_s"]["png"] = time.perf_counter() - t
            if args.rrd:
                from .record import record
                t = time.perf_counter()
                record(ws, cyl, rep, files["--rrd"], summary_lines=lines)
                rep["timing_s"]["rrd"] = time.perf_counter() - t
            rep["timing_s"]["total"] = time.perf_counter() - t0
            if args.json:
                with open(files["--json"], "w", encoding="utf-8") as fh:
                    json.dump(json_ready(rep), fh, indent=2, allow_nan=False)
                    fh.write("\n")
    except (GridError, OutputError, InputFileError) as exc:
        _err(str(exc))
        return EXIT_BAD_INPUT
    for line in lines:
        print(line)
    written = [f"{what} {name}" for what, name in (("json", args.json), ("png", args.png), ("rrd", args.rrd))
               if name]
    if written:
        extra = "".join(f", {k} {rep['timing_s'][k]:.2f} s" for k in ("png", "rrd") if k in rep["timing_s"])
        print(f"  wrote {', '.join(written)}; {rep['timing_s']['total']:.2f} s in all{extra}")
    if cyl is None:
        lo, hi = rep["usable_extent_mm"]["z"]
        why = ("the robot has no regular workspace under these limits" if lo is None or not args.height
               else f"the usable workspace spans z {lo:.0f} .. {hi:.0f} mm")
        _err(f"{config}: no usable disc on the z axis"
             + (f" {args.height:g} mm tall" if args.height else "") + f": {why}")
        return EXIT_REFUSED
    return EXIT_OK
