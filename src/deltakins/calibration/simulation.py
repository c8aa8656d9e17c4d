"""A robot with geometric errors, measured: the calibration loop without hardware.

:func:`perturb` gives every one of the 33 exact-model parameters a random error
(normal, standard deviation ``error_mm`` for lengths and ``error_deg`` for angles);
:func:`simulate` commands that "real" robot to target poses with the joint angles the
controller's model (the config's) computes for them, and measures where its tool goes:
the true forward kinematics plus normal noise of ``noise`` mm per coordinate.
"""
from __future__ import annotations

from typing import Optional

import numpy as np

from ..kinematics import Delta
from . import params as P
from .measurements import Measurements
from ..records import record


def perturb(robot: Delta, error_mm: float = 0.5, error_deg: float = 0.3,
            rng: Optional[np.random.Generator] = None) -> Delta:
    """The robot with random errors on every chain parameter (see the module doc)."""
    rng = rng or np.random.default_rng()
    q = P.vector(robot.chains)
    size = np.array([error_deg if P.FIELDS[k % P.PER_CHAIN] in P.ANGLES else error_mm
                     for k in range(P.N_PARAMS)])
    return P.robot(q + rng.normal(0.0, 1.0, P.N_PARAMS) * size, robot)


@record
class Simulated:
    """A simulated calibration: the true robot, the controller's model, the measurements."""
    true: Delta                   # the "real" robot
    controller: Delta             # the model that computed the commands
    targets: np.ndarray           # (N, 3) where the controller meant the tool to go
    measurements: Measurements    # commanded joints, measured (true + noise) points
    exact_points: np.ndarray      # (N, 3) where the true tool went (no noise)


def simulate(controller: Delta, targets: np.ndarray, *, true: Optional[Delta] = None,
             error_mm: float = 0.5, error_deg: float = 0.3, noise: float = 0.01,
             seed: Optional[int] = None) -> Simulated:
    """Measurements of a robot with errors (``true``, or :func:`perturb` of the
    controller's) at target tool points (N, 3) mm, commanded through the controller's
    inverse kinematics."""
    rng = np.random.default_rng(seed)
    if true is None:
        true = perturb(controller, error_mm, error_deg, rng)
    targets = np.asarray(targets, dtype=float)[:, :3]
    joints = controller.inverse(targets)
    exact = true.forward(joints)
    ok = ~(np.isnan(joints).any(axis=1) | np.isnan(exact).any(axis=1))
    joints, exact, targets = joints[ok], exact[ok], targets[ok]
    measured = exact + rng.normal(0.0, noise, exact.shape) if noise > 0 else exact.copy()
    lines = np.arange(len(joints)) + 2  # as written by measurements.write without comments
    meas = Measurements(joints, measured, lines, "<simulated>")
    return Simulated(true, controller, targets, meas, exact)
