"""Calibration and compensation: the exact model identified from measured tool points.

>>> from deltakins import calibration as cal
>>> meas = cal.read_measurements("MEAS.csv")            # j0,j1,j2,x,y,z
>>> result = cal.calibrate(meas, "configs/sim.ini")     # Calibration
>>> print(cal.format_report(result))
>>> cal.write_config("OUT.ini", result, config="configs/sim.ini", data="MEAS.csv")
>>> robot = deltakins.Delta.from_ini("OUT.ini")         # the exact model: compensation

One module per concern: :mod:`.params` (the parameter vector and the chains),
:mod:`.measurements` (the CSV), :mod:`.identify` (the residual, its analytic Jacobian,
the fit), :mod:`.observability` (SVD, merging, observability indices, D-optimal
selection), :mod:`.fit` (the procedure), :mod:`.report`, :mod:`.inifile` (the
output config), :mod:`.poses` (valid measurement poses), :mod:`.planning` (the measurement
program), :mod:`.simulation` (a robot with errors, measured).  Needs scipy (the fit).
"""
from __future__ import annotations

import os
from typing import Optional

from .fit import Calibration, calibrate, cross_validate, structure
from .measurements import CalibrationError, Measurements
from .measurements import read as read_measurements
from .measurements import write as write_measurements
from .planning import Plan, PlanError, plan
from .report import format_report, summary_comments
from .simulation import Simulated, perturb, simulate

__all__ = [
    "Calibration", "CalibrationError", "Measurements", "Plan", "PlanError", "Simulated",
    "calibrate", "cross_validate", "format_report", "perturb", "plan", "read_measurements",
    "simulate", "structure", "write_config", "write_measurements",
]


def write_config(out_path: "str | os.PathLike[str]", result: Calibration, *,
                 config: Optional[str] = None, data: Optional[str] = None) -> str:
    """Write OUT.ini: the input config (or a [KINS]-only one) with the calibrated
    [CHAIN_0]..[CHAIN_2] and a comment block (see :mod:`.inifile`); returns the text."""
    from . import inifile

    return inifile.write(out_path, result.robot, config=None if config is None else os.fspath(config),
                         comments=summary_comments(result), data=data)
