import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

import deltakins as dk  # noqa: E402
from reference import RefDelta, elbow_side  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]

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


@pytest.fixture(params=sorted(GEOMETRIES))
def geometry(request):
    return GEOMETRIES[request.param]


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def modules():
    """deltakins.so, built by the command a user runs (deltakins linuxcnc install
    --dest), in a folder LinuxCNC's unprivileged rtapi_app may read (pytest's tmp_path
    is root's alone): laid over LinuxCNC's module folder by halrun.py and
    lcnc_session.py."""
    import os
    import shutil
    import tempfile

    from hostile import deltakins, expect

    folder = tempfile.mkdtemp(prefix="deltakins-modules-", dir="/tmp")
    os.chmod(folder, 0o755)
    try:
        expect(deltakins("linuxcnc", "install", "--dest", folder, timeout=120), 0, "deltakins.so")
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)
