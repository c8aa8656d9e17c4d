"""Jacobians against finite differences, singularities where theory puts them,
conditioning, and the passive joint angles."""
import math

import numpy as np
import pytest
from support.robots import random_chains, reference_of, regular_poses

import deltakins as dk

H = 1e-6  # rad, central-difference step


def fd_jacobian(robot, theta):
    """dx/dtheta (mm/rad) by central differences of the robot's own forward()."""
    cols = []
    for j in range(3):
        step = np.zeros(3)
        step[j] = math.degrees(H)
        cols.append((robot.forward(theta + step) - robot.forward(theta - step)) / (2 * H))
    return np.stack(cols, axis=-1)


@pytest.mark.parametrize("exact", [False, True])
def test_jacobian_matches_finite_differences_of_forward(geometry, rng, exact):
    robot = dk.Delta(**geometry)
    if exact:
        robot = robot.with_chains(random_chains(robot, rng, 1.0))
    theta, xyz = regular_poses(robot, 300, rng)
    J = robot.jacobian(xyz)
    fd = fd_jacobian(robot, theta)
    scale = np.abs(J).max(axis=(1, 2), keepdims=True)
    assert (np.abs(J - fd) / scale).max() < 1e-7
    # and against the independent reference's forward (Newton's method)
    ref_fd = reference_of(robot).jacobian_fd(theta[:50])
    assert (np.abs(J[:50] - ref_fd) / scale[:50]).max() < 1e-6


def test_jacobian_relations(geometry, rng):
    robot = dk.Delta(**geometry)
    theta, xyz = regular_poses(robot, 200, rng)
    J, Jx, Jt = robot.jacobians(xyz)
    # J_x xdot = J_theta thetadot for every thetadot
    np.testing.assert_allclose(Jx @ J, Jt[:, None, :] * np.eye(3), rtol=0,
                               atol=1e-9 * np.abs(Jt).max())
    # rows of J_x are the forearms: length l2, from the elbow to the platform joint
    np.testing.assert_allclose(np.linalg.norm(Jx, axis=2), geometry["l2"], rtol=1e-12)
    ref = reference_of(robot)
    P = xyz + [0, 0, robot.lE]
    for i, c in enumerate(ref.chains):
        elbow = c.b + c.l1 * c.arm(theta[:, i])
        np.testing.assert_allclose(Jx[:, i], P + c.p - elbow, rtol=0, atol=1e-9)
        da = np.cross(c.arm(theta[:, i]), c.axis)  # d a / d theta = a x axis
        np.testing.assert_allclose(Jt[:, i], c.l1 * np.einsum("ij,ij->i", Jx[:, i], da),
                                   rtol=1e-12, atol=1e-6)


def test_velocity_mapping_by_motion(rng):
    """A small joint motion moves the tool by J @ dtheta (first order)."""
    robot = dk.Delta()
    theta, xyz = regular_poses(robot, 100, rng)
    dtheta = rng.normal(size=(len(theta), 3)) * 1e-7  # rad
    moved = robot.forward(theta + np.degrees(dtheta))
    predicted = xyz + np.einsum("nij,nj->ni", robot.jacobian(xyz), dtheta)
    assert np.abs(moved - predicted).max() < 1e-9


def boundary_point(robot, start, direction, iters=200):
    """Bisect the reachability boundary along a ray from a reachable start."""
    lo, hi = 0.0, 1.0
    while not np.isnan(robot.inverse_status([start + hi * direction])[0]).any():
        hi *= 2.0
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if np.isnan(robot.inverse_status([start + mid * direction])[0]).any():
            hi = mid
        else:
            lo = mid
    return start + lo * direction, start + hi * direction


def test_inverse_singularity_at_a_stretched_chain():
    """Chain 0 stretched straight (its forearm continuing its upper arm, in its arm
    plane) is on its workspace boundary: J_theta loses rank there, and a hair further
    chain 0 alone can no longer reach."""
    robot = dk.Delta(R=60.0, r=90.0, l1=200.0, l2=420.0)  # r > R: the others still reach
    t = math.radians(-70.0)
    a0 = np.array([math.cos(t), 0.0, math.sin(t)])
    base_to_joint = np.array([robot.R - robot.r, 0.0, 0.0])
    inside = base_to_joint + (robot.l1 + robot.l2 - 1e-9) * a0
    outside = base_to_joint + (robot.l1 + robot.l2 + 1e-6) * a0
    assert robot.inverse_status([outside])[1][0] >> 8 == 0b001
    assert robot.inverse(inside)[0] == pytest.approx(-70.0, abs=1e-3)
    s = robot.singularity(inside, tol=1e-4)
    assert abs(s.det_theta) < 1e-5 and abs(s.det_x) > 1e-3
    assert s.kind == dk.PoseKind.INVERSE_SINGULAR and s.cond > 1e4
    Jt = robot.jacobians(inside).Jtheta
    assert abs(Jt[0]) < 1e-5 * robot.l1 * robot.l2 < min(abs(Jt[1:]))
    passive = robot.passive_angles(inside)
    assert abs(abs(passive.elbow[0]) - 180.0) < 0.01 and abs(passive.swing[0]) < 1e-9
    # a regular pose is regular
    assert robot.singularity([0.0, 0.0, -400.0]).kind == dk.PoseKind.REGULAR


def test_inverse_singularity_on_a_general_boundary(rng):
    """Anywhere on the workspace boundary the chain that runs out has J_theta -> 0,
    although its forearm is out of its arm plane."""
    robot = dk.Delta().with_chains(random_chains(dk.Delta(), rng, 1.0))
    for _ in range(5):
        d = rng.normal(size=3)
        inside, outside = boundary_point(robot, np.array([0.0, 0.0, -1100.0]), d / np.linalg.norm(d))
        chains = robot.inverse_status([outside])[1][0] >> 8
        i = [k for k in range(3) if chains >> k & 1][0]
        s = robot.singularity(inside, tol=1e-3)
        Jt = robot.jacobians(inside).Jtheta
        assert abs(Jt[i]) / (robot.l1 * robot.l2) < 1e-4
        assert s.kind & dk.PoseKind.INVERSE_SINGULAR


def test_direct_singularity_forearms_parallel_to_one_plane():
    """With l2 short enough the forearms can all lie horizontal: equal angles t with
    R - r + l1 cos t = l2 put the platform in the plane of the elbows, det J_x = 0."""
    R, r, l1, l2 = 163.7, 43.9, 524.0, 600.0
    robot = dk.Delta(R, r, l1, l2)
    t = math.degrees(math.acos((l2 - R + r) / l1))
    z = l1 * math.sin(math.radians(t))
    xyz = robot.forward([t, t, t])
    assert xyz == pytest.approx([0, 0, z], abs=1e-6)
    s = robot.singularity([0.0, 0.0, z], elbow="in", tol=1e-6)
    assert abs(s.det_x) < 1e-9 and s.kind == dk.PoseKind.DIRECT_SINGULAR
    assert s.cond > 1e12
    assert robot.inverse([0.0, 0.0, z], elbow="in") == pytest.approx([t] * 3, abs=1e-6)
    with pytest.raises(dk.SingularPoseError):
        robot.jacobian([0.0, 0.0, z], elbow="in")
    J = robot.jacobian([[0.0, 0.0, z], [0.0, 0.0, z - 300]], elbow="in")
    assert np.isnan(J[0]).all() and np.isfinite(J[1]).all()
    # approaching it, conditioning degrades without bound
    conds = [robot.singularity([0.0, 0.0, z - h], elbow="in").cond for h in (10, 1, 0.1)]
    assert conds[0] < conds[1] < conds[2]


def test_combined_singularity():
    """Folded flat: R + l1 - r = l2 puts the platform at the origin with every forearm
    lying back along its upper arm, singular both ways."""
    robot = dk.Delta(R=100.0, r=50.0, l1=100.0, l2=150.0)
    s = robot.singularity([0.0, 0.0, 0.0], tol=1e-6)
    assert s.kind == dk.PoseKind.COMBINED_SINGULAR
    # At an inverse singularity the two roots merge and theta depends on the square
    # root of the discriminant: one rounding in it moves theta by about sqrt(eps).
    assert robot.inverse([0.0, 0.0, 0.0]) == pytest.approx([0.0, 0.0, 0.0], abs=1e-5)


def test_condition_number_matches_numpy(geometry, rng):
    robot = dk.Delta(**geometry)
    theta, xyz = regular_poses(robot, 500, rng)
    ours = robot.condition_number(xyz)
    theirs = np.linalg.cond(robot.jacobian(xyz))
    np.testing.assert_allclose(ours, theirs, rtol=1e-9)


def test_condition_number_at_the_symmetric_pose_is_analytic(geometry):
    """On the axis with equal angles J_x and J_theta are both 'circulant', J is
    sigma_par along z and sigma_perp in the xy plane: cond = max/min of those."""
    robot = dk.Delta(**geometry)
    R, r, l1, lE = (geometry[k] for k in ("R", "r", "l1", "lE"))
    t = 20.0
    x, y, z = robot.forward([t, t, t])
    rt = math.radians(t)
    # forearm f = (r - R - l1 cos t) u + (z + lE - l1 sin t) ez, a' = -sin t u + cos t ez
    fu, fz = r - R - l1 * math.cos(rt), z + lE - l1 * math.sin(rt)
    jt = l1 * (-fu * math.sin(rt) + fz * math.cos(rt))
    # J_x = [fu U | fz 1] with U's rows the unit vectors u_i (U^T U = 3/2 I, and the
    # columns orthogonal since sum u_i = 0): singular values |fu| sqrt(3/2) (twice) and
    # |fz| sqrt(3); J = J_x^-1 jt has their reciprocals times |jt|.
    sigma_xy = abs(jt) / (abs(fu) * math.sqrt(1.5))
    sigma_z = abs(jt) / (abs(fz) * math.sqrt(3.0))
    expect = max(sigma_xy, sigma_z) / min(sigma_xy, sigma_z)
    assert robot.condition_number([x, y, z]) == pytest.approx(expect, rel=1e-10)


def test_passive_angles_match_geometry(rng):
    robot = dk.Delta().with_chains(random_chains(dk.Delta(), rng, 1.0))
    theta, xyz = regular_poses(robot, 300, rng)
    ref = reference_of(robot)
    P = xyz + [0, 0, robot.lE]
    swing, elbow = robot.passive_angles(xyz)
    for i, c in enumerate(ref.chains):
        a = c.arm(theta[:, i])
        f = P + c.p - (c.b + c.l1 * a)
        fhat = f / np.linalg.norm(f, axis=1, keepdims=True)
        np.testing.assert_allclose(swing[:, i], np.degrees(np.arcsin(fhat @ c.axis)), atol=1e-9)
        # elbow: angle between (-a) and the forearm's projection on the arm plane
        fp = f - np.outer(f @ c.axis, c.axis)
        cosang = np.einsum("ij,ij->i", -a, fp) / np.linalg.norm(fp, axis=1)
        np.testing.assert_allclose(np.abs(elbow[:, i]), np.degrees(np.arccos(cosang)), atol=1e-7)
    assert (elbow > 0).all()  # elbow-out poses
    assert (robot.passive_angles(xyz, elbow="in").elbow < 0).all()


def test_passive_swing_is_zero_in_the_arm_plane():
    robot = dk.Delta()
    swing, elbow = robot.passive_angles([0.0, 0.0, -1000.0])
    np.testing.assert_allclose(swing, 0.0, atol=1e-12)
    assert np.ptp(elbow) < 1e-10
    swing, _ = robot.passive_angles([0.0, 200.0, -1000.0])
    assert swing[0] > 5.0  # moving along +y (chain 0's axis direction) shears chain 0


def test_analysis_of_unreachable_and_non_finite_points():
    robot = dk.Delta()
    pts = [[0.0, 0.0, -3000.0], [np.nan, 0, 0], [0.0, 0.0, -900.0]]
    J = robot.jacobian(pts)
    assert np.isnan(J[:2]).all() and np.isfinite(J[2]).all()
    s = robot.singularity(pts)
    assert list(s.kind) == [-1, -1, 0] and np.isnan(s.cond[:2]).all()
    swing, elbow = robot.passive_angles(pts)
    assert np.isnan(swing[:2]).all() and np.isfinite(elbow[2]).all()
    with pytest.raises(dk.WorkspaceError):
        robot.jacobian([0.0, 0.0, -3000.0])
    with pytest.raises(ValueError, match="not finite"):
        robot.passive_angles([0.0, np.inf, -900.0])
    with pytest.raises(ValueError, match="tol"):
        robot.singularity([0, 0, -900], tol=2.0)
