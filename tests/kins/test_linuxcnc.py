"""Conformance with LinuxCNC's rotarydeltakins (Debian's linuxcnc-uspace), through the
documented mapping: theta_lcnc = -theta, (x, y)_lcnc = (y, -x), z the same;
R = platformradius, l1 = thighlength, l2 = shinlength, r = footradius.

The module exists for the system Python only, so it runs in a subprocess; these tests
skip where LinuxCNC is not installed (CI installs it)."""
import json
import subprocess

import numpy as np
import pytest
from support.robots import GEOMETRIES, regular_poses

import deltakins as dk

SYSTEM_PYTHON = "/usr/bin/python3"

RUNNER = r"""
import json, sys
import rotarydeltakins as k
R, r, l1, l2, points, joints = json.load(sys.stdin)
k.set_geometry(R, l1, l2, r)   # platformradius, thighlength, shinlength, footradius
inv = [k.inverse(*p) for p in points]
fwd = [k.forward(*j) for j in joints]
print(json.dumps({"inv": inv, "fwd": fwd}))
"""


pytestmark = pytest.mark.linuxcnc("python")


def to_lcnc_xyz(p):
    p = np.asarray(p, float)
    return np.column_stack([p[:, 1], -p[:, 0], p[:, 2]])


def from_lcnc_xyz(q):
    q = np.asarray(q, float).reshape(-1, 3)
    return np.column_stack([-q[:, 1], q[:, 0], q[:, 2]])


def run_lcnc(geo, points, joints):
    """LinuxCNC's inverse of our points and forward of our joint vectors, mapped back to
    our conventions (NaN where it reports failure)."""
    payload = [geo["R"], geo["r"], geo["l1"], geo["l2"],
               to_lcnc_xyz(points).tolist(), (-np.asarray(joints, float)).tolist()]
    proc = subprocess.run([SYSTEM_PYTHON, "-c", RUNNER], input=json.dumps(payload),
                          capture_output=True, text=True, check=True)
    res = json.loads(proc.stdout)
    nan3 = [float("nan")] * 3
    inv = -np.array([v if v is not None else nan3 for v in res["inv"]], float)
    fwd = from_lcnc_xyz([v if v is not None else nan3 for v in res["fwd"]])
    return inv, fwd


@pytest.mark.parametrize("name", ["default", "williams", "desktop-no-tool"])
def test_random_poses_agree_with_rotarydeltakins(name, rng):
    geo = dict(GEOMETRIES["desktop"], lE=0.0) if name == "desktop-no-tool" else GEOMETRIES[name]
    robot = dk.Delta(**geo)
    theta, xyz = regular_poses(robot, 3000, rng)
    assert len(theta) > 1000
    inv, fwd = run_lcnc(geo, xyz, theta)
    np.testing.assert_allclose(robot.inverse(xyz), inv, rtol=0, atol=1e-9)
    np.testing.assert_allclose(robot.forward(theta), fwd, rtol=0, atol=1e-9)


def test_williams_vector_through_linuxcnc():
    geo = GEOMETRIES["williams"]
    inv, fwd = run_lcnc(geo, [[0.0, 0.0, -900.0]], [[0.0, 0.0, 0.0]])
    robot = dk.Delta(**geo)
    assert robot.inverse([0.0, 0.0, -900.0]) == pytest.approx(inv[0], abs=1e-12)
    assert robot.forward([0.0, 0.0, 0.0]) == pytest.approx(fwd[0], abs=1e-9)


def test_reachability_agrees_with_rotarydeltakins(rng):
    """Points spread over and beyond the workspace: both say reachable, or both not
    (leaving out points within a micrometre of the boundary, where one rounding decides)."""
    geo = GEOMETRIES["default"]
    robot = dk.Delta(**geo)
    pts = rng.uniform([-1600, -1600, -2000], [1600, 1600, 0], (5000, 3))
    ours = np.isnan(robot.inverse(pts)).any(axis=1)
    near = np.zeros(len(pts), bool)
    for f in (1 - 1e-6, 1 + 1e-6):
        near |= np.isnan(robot.inverse(pts * f)).any(axis=1) != ours
    inv, _ = run_lcnc(geo, pts, np.zeros((0, 3)))
    theirs = np.isnan(inv).any(axis=1)
    assert 0.1 < ours.mean() < 0.9
    assert (ours == theirs)[~near].all()
    both = ~ours & ~theirs
    np.testing.assert_allclose(robot.inverse(pts[both]), inv[both], rtol=0, atol=1e-8)


# -- the rotarydelta frame: LinuxCNC's own frame and joint sign, with no mapping ----------

def _raw_lcnc(geo, points, joints):
    """rotarydeltakins' inverse of points and forward of joints, in its own frame."""
    payload = [geo["R"], geo["r"], geo["l1"], geo["l2"], np.asarray(points, float).tolist(),
               np.asarray(joints, float).tolist()]
    proc = subprocess.run([SYSTEM_PYTHON, "-c", RUNNER], input=json.dumps(payload),
                          capture_output=True, text=True, check=True)
    res = json.loads(proc.stdout)
    nan3 = [float("nan")] * 3
    return (np.array([v if v is not None else nan3 for v in res["inv"]], float),
            np.array([v if v is not None else nan3 for v in res["fwd"]], float))


@pytest.mark.parametrize("name", ["default", "williams"])
def test_the_rotarydelta_frame_is_rotarydeltakins_itself(name, rng):
    """Delta(frame="rotarydelta") takes LinuxCNC's points and gives its joints as they
    are: rotarydeltakins' own inverse and forward, to 1e-9, no mapping anywhere."""
    geo = dict(GEOMETRIES[name], lE=0.0)
    seed = dk.Delta(**geo)
    theirs_frame = dk.Delta(**geo, frame="rotarydelta")
    theta, xyz = regular_poses(seed, 2000, rng)
    points = to_lcnc_xyz(xyz)  # the same poses, in LinuxCNC's frame
    inv, fwd = _raw_lcnc(geo, points, -theta)
    assert np.isfinite(inv).all() and np.isfinite(fwd).all()
    np.testing.assert_allclose(theirs_frame.inverse(points), inv, rtol=0, atol=1e-9)
    np.testing.assert_allclose(theirs_frame.forward(-theta), fwd, rtol=0, atol=1e-9)
    assert np.abs(theta).max() > 20.0  # not only poses near zero


def test_the_rotarydelta_frame_is_the_seed_turned_and_negated(rng):
    """Against the seed's frame through the documented mapping, for the exact model
    too: joints negated, points turned; Jacobian J_l = -T^-1 J_seed; the passive angles
    and conditioning unchanged; the links turned."""
    import dataclasses

    chains = [dataclasses.replace(dk.Chain.nominal(i, 163.7, 43.9, 524.0, 1244.0),
                                  base_height=rng.normal(0, 1), axis_yaw=rng.normal(0, 1),
                                  axis_tilt=rng.normal(0, 1), theta_offset=rng.normal(0, 2))
              for i in range(3)]
    seed = dk.Delta.exact(chains, lE=35.0)
    lcnc = seed.with_frame("rotarydelta")
    assert lcnc.chains == seed.chains and lcnc.frame == "rotarydelta"
    theta, xyz = regular_poses(seed, 2000, rng)
    p = to_lcnc_xyz(xyz)
    np.testing.assert_allclose(lcnc.inverse(p), -seed.inverse(xyz), rtol=0, atol=1e-10)
    np.testing.assert_allclose(lcnc.inverse(p, elbow="in"), -seed.inverse(xyz, elbow="in"),
                               rtol=0, atol=1e-10)
    np.testing.assert_allclose(lcnc.forward(-theta), p, rtol=0, atol=1e-9)
    T_inv = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # seed -> lcnc
    np.testing.assert_allclose(lcnc.jacobian(p), -T_inv @ seed.jacobian(xyz), rtol=1e-9, atol=1e-9)
    for a, b in zip(lcnc.passive_angles(p), seed.passive_angles(xyz)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
    np.testing.assert_allclose(lcnc.condition_number(p), seed.condition_number(xyz), rtol=1e-9)
    la, lb = lcnc.links(p), seed.links(xyz)
    np.testing.assert_allclose(la.elbow, lb.elbow @ T_inv.T, rtol=0, atol=1e-9)


def test_the_ini_names_the_frame(tmp_path):
    """[KINS]KINEMATICS as LinuxCNC's modules of those names work: rotarydeltakins and
    deltakins in LinuxCNC's frame, deltakins conventions=seed in the seed's."""
    from support.hostile import SIM

    text = SIM.read_text()
    for value, frame in (("rotarydeltakins", "rotarydelta"), ("deltakins", "rotarydelta"),
                         ("deltakins conventions=rotarydelta", "rotarydelta"),
                         ("deltakins conventions=seed", "seed")):
        ini = tmp_path / "m.ini"
        ini.write_text(text.replace("KINEMATICS = deltakins conventions=seed", f"KINEMATICS = {value}"))
        assert dk.Delta.from_ini(ini).frame == frame, value


def test_a_bad_frame_is_refused():
    with pytest.raises(ValueError, match="frame must be one of"):
        dk.Delta(frame="linuxcnc")
