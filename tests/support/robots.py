"""The robots the tests use: the shipped default, a FlexPicker-like one, a desktop one and one
whose platform is wider than its base; random geometric errors; poses well inside the
workspace."""
import math

import deltakins as dk

from .reference import RefDelta, elbow_side

#: Williams' FlexPicker-like robot: base side 567, platform side 76, L 524, l 1244.
WILLIAMS = dict(R=math.sqrt(3) * 567 / 6, r=math.sqrt(3) * 76 / 3, l1=524.0, l2=1244.0)

GEOMETRIES = {
    "default": dict(dk.DEFAULT_GEOMETRY),
    "williams": dict(WILLIAMS, lE=0.0),
    "desktop": dict(R=100.0, r=30.0, l1=100.0, l2=250.0, lE=35.0),
    "wide-platform": dict(R=60.0, r=90.0, l1=200.0, l2=420.0, lE=-10.0),
}


def random_chains(robot, rng, size=1.0):
    """The robot's chains with random geometric errors of about ``size`` mm / deg."""
    out = []
    for c in robot.chains:
        u = lambda: rng.uniform(-size, size)  # noqa: E731
        out.append(dk.Chain(
            base_radius=c.base_radius + u(), base_angle=c.base_angle + u(),
            l1=c.l1 + u(), l2=c.l2 + u(),
            platform_radius=c.platform_radius + u(), platform_angle=c.platform_angle + u(),
            base_height=u(), axis_yaw=u(), axis_tilt=u(), theta_offset=u(),
            platform_height=u()))
    return out


def reference_of(robot):
    return RefDelta.from_chains(robot.chains, robot.lE)


def regular_poses(robot, n, rng, lo=-30.0, hi=70.0, max_cond=40.0):
    """Up to n joint vectors and their tool points, well inside the elbow-out,
    platform-below assembly (away from both kinds of singularity)."""
    theta = rng.uniform(lo, hi, (4 * n, 3))
    xyz, status = robot.forward_status(theta)
    keep = status == 0
    theta, xyz = theta[keep], xyz[keep]
    side = elbow_side(reference_of(robot), xyz, theta)
    keep = (side > math.sin(math.radians(3))).all(axis=1)
    theta, xyz = theta[keep], xyz[keep]
    cond = robot.condition_number(xyz)
    keep = cond < max_cond
    return theta[keep][:n], xyz[keep][:n]
