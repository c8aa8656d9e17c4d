"""``deltakins calibrate`` and ``simulate-measurements`` (their bodies are in
deltakins.calibration.commands)."""
from __future__ import annotations

from .common import _default_config, _metric_only


def cmd_calibrate(args) -> int:
    from ..calibration.commands import calibrate_command

    return _metric_only(args, "calibrate") or calibrate_command(args, _default_config)


def cmd_simulate_measurements(args) -> int:
    from ..calibration.commands import simulate_command

    return (_metric_only(args, "simulate-measurements")
            or simulate_command(args, _default_config))
