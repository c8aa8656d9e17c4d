"""The independent time-optimal reference: toppra (a test and benchmark dependency,
``pip install toppra``) on the same joint path and joint limits as the planner."""
from __future__ import annotations

import numpy as np


def toppra_time(robot, limits, path, samples: int = 2000, grid: int = 2001) -> float:
    """The time-optimal duration (s), from rest to rest, of ``path`` (anything with
    ``length`` and ``at(s)``: a Line, an Arc, a Chain) under the joint velocity and
    acceleration limits of ``limits``, computed by toppra on a spline through the
    joint path.  Joints that do not move are left out (they constrain nothing and
    upset toppra); the path is given to toppra on [0, 1], where it is best conditioned."""
    import toppra
    import toppra.algorithm as algo
    import toppra.constraint as constraint

    ss = np.linspace(0.0, path.length, samples)
    joints = robot.inverse(path.at(ss))
    moving = np.ptp(joints, axis=0) > 0
    spline = toppra.SplineInterpolator(ss / path.length, joints[:, moving])
    v = np.asarray(limits.joint_velocity, float)[:joints.shape[1]][moving]
    a = np.asarray(limits.joint_acceleration, float)[:joints.shape[1]][moving]
    instance = algo.TOPPRA([constraint.JointVelocityConstraint(np.column_stack([-v, v])),
                            constraint.JointAccelerationConstraint(np.column_stack([-a, a]))],
                           spline, gridpoints=np.linspace(0.0, 1.0, grid),
                           parametrizer="ParametrizeConstAccel")
    trajectory = instance.compute_trajectory(0, 0)
    if trajectory is None:
        raise RuntimeError("toppra found no parameterisation of the path")
    return float(trajectory.duration)
