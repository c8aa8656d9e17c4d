"""What several subcommands share: the default machine, and the refusal of a machine in
inches by the analyses that report in mm."""
from __future__ import annotations

import sys
from typing import Optional

from . import EXIT_BAD_INPUT


def _default_config():
    from pathlib import Path

    from ..config import ConfigError

    here = Path(__file__).resolve().parents[1]  # the package: deltakins/
    for candidate in (here / "data" / "sim.ini", here.parents[1] / "configs" / "sim.ini"):
        if candidate.exists():
            return candidate
    raise ConfigError("sim.ini", None, "no --config given and no embedded configs/sim.ini")


def _metric_only(args, command: str) -> Optional[int]:
    """The analyses whose reports are in mm (workspace, design, calibration) refuse a
    machine in inches (exit 2) rather than label inches as mm."""
    if not getattr(args, "config", None):
        return None
    from ..config import Ini, machine_units

    if machine_units(Ini.read(args.config)) != "mm":
        print(f"{args.config}: deltakins {command}: [TRAJ]LINEAR_UNITS is inch; its figures "
              "are in mm: give it the machine in mm (its lengths times 25.4)", file=sys.stderr)
        return EXIT_BAD_INPUT
    return None
