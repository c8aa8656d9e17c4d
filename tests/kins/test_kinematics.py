"""Inverse and forward kinematics: published vectors, the independent reference,
round trips (nominal and exact model), batching, and bad input."""
import math

import numpy as np
import pytest
from support.robots import GEOMETRIES, WILLIAMS, random_chains, reference_of, regular_poses

import deltakins as dk
from deltakins.kinematics import _as_rows

TOL = 1e-9  # mm and deg


# -- published test vectors ------------------------------------------------------------

def test_williams_inverse_is_20_547_deg_on_all_joints():
    # Williams, "The Delta Parallel Robot: Kinematics Solutions": -20.547 deg with
    # knee-down positive, i.e. +20.547 in these conventions (theta > 0 raises the elbow).
    theta = dk.Delta(**WILLIAMS).inverse([0.0, 0.0, -900.0])
    assert theta == pytest.approx([20.547] * 3, abs=5e-4)
    assert np.ptp(theta) < 1e-12


def test_williams_forward_at_zero_is_minus_1064_45():
    xyz = dk.Delta(**WILLIAMS).forward([0.0, 0.0, 0.0])
    assert xyz == pytest.approx([0.0, 0.0, -1064.45], abs=5e-3)
    # and exactly: the platform hangs l2 below the elbows' circle of radius R - r + l1
    R, r, l1, l2 = WILLIAMS["R"], WILLIAMS["r"], WILLIAMS["l1"], WILLIAMS["l2"]
    assert xyz[2] == pytest.approx(-math.sqrt(l2**2 - (R - r + l1) ** 2), abs=1e-10)


def test_symmetric_pose_closed_form(geometry):
    """With equal joint angles the platform is on the axis, at a height known by hand."""
    robot = dk.Delta(**geometry)
    R, r, l1, l2, lE = (geometry[k] for k in ("R", "r", "l1", "l2", "lE"))
    for t in (-20.0, 0.0, 15.0, 40.0):
        rt = math.radians(t)
        rho = R - r + l1 * math.cos(rt)
        z = l1 * math.sin(rt) - math.sqrt(l2**2 - rho**2) - lE
        assert robot.forward([t, t, t]) == pytest.approx([0.0, 0.0, z], abs=1e-10)
        assert robot.inverse([0.0, 0.0, z]) == pytest.approx([t, t, t], abs=1e-10)


# -- against the independent numpy reference --------------------------------------------

def test_inverse_matches_reference_point_for_point(geometry, rng):
    robot = dk.Delta(**geometry)
    theta, xyz = regular_poses(robot, 2000, rng)
    ref = reference_of(robot)
    np.testing.assert_allclose(robot.inverse(xyz), ref.inverse(xyz), rtol=0, atol=TOL)
    np.testing.assert_allclose(robot.inverse(xyz, elbow="in"), ref.inverse(xyz, False),
                               rtol=0, atol=TOL)


def test_forward_matches_reference_point_for_point(geometry, rng):
    robot = dk.Delta(**geometry)
    theta, xyz = regular_poses(robot, 2000, rng)
    ref = reference_of(robot)
    np.testing.assert_allclose(robot.forward(theta), ref.forward(theta), rtol=0, atol=TOL)
    above = robot.forward(theta, platform="above")
    np.testing.assert_allclose(above, ref.forward(theta, below=False), rtol=0, atol=TOL)
    assert (above[:, 2] > xyz[:, 2]).all()


def test_unreachable_points_agree_with_reference(geometry, rng):
    robot = dk.Delta(**geometry)
    scale = geometry["l1"] + geometry["l2"]
    pts = rng.uniform(-1.2 * scale, 1.2 * scale, (20000, 3))
    ours = np.isnan(robot.inverse(pts)).any(axis=1)
    ref = np.isnan(reference_of(robot).inverse(pts)).any(axis=1)
    assert 0.05 < ours.mean() < 0.95
    assert (ours == ref).all()


# -- round trips ---------------------------------------------------------------------

def test_round_trips_nominal(geometry, rng):
    robot = dk.Delta(**geometry)
    theta, xyz = regular_poses(robot, 5000, rng)
    assert len(theta) > 1000
    np.testing.assert_allclose(robot.inverse(xyz), theta, rtol=0, atol=TOL)
    np.testing.assert_allclose(robot.forward(robot.inverse(xyz)), xyz, rtol=0, atol=TOL)


@pytest.mark.parametrize("size", [0.1, 1.0, 3.0])
def test_round_trips_exact_model(geometry, rng, size):
    nominal = dk.Delta(**geometry)
    robot = nominal.with_chains(random_chains(nominal, rng, size))
    assert robot.is_exact and not nominal.is_exact
    theta, xyz = regular_poses(robot, 3000, rng)
    assert len(theta) > 500
    np.testing.assert_allclose(robot.inverse(xyz), theta, rtol=0, atol=TOL)
    np.testing.assert_allclose(robot.forward(robot.inverse(xyz)), xyz, rtol=0, atol=TOL)
    ref = reference_of(robot)
    np.testing.assert_allclose(robot.inverse(xyz), ref.inverse(xyz), rtol=0, atol=TOL)
    np.testing.assert_allclose(robot.forward(theta), ref.forward(theta), rtol=0, atol=TOL)
    # the errors matter: the nominal model puts the same joints somewhere else
    assert np.abs(nominal.forward(theta) - xyz).max() > 0.05 * size


def test_exact_model_with_zero_errors_is_the_nominal_model(rng):
    nominal = dk.Delta()
    same = dk.Delta.exact(nominal.chains, nominal.lE)
    theta, xyz = regular_poses(nominal, 500, rng)
    assert np.array_equal(same.inverse(xyz), nominal.inverse(xyz))
    assert not same.is_exact


def test_inverse_satisfies_the_chain_equations(rng):
    """Seed eq. 14 holds at the solution: the residual, not just a round trip."""
    robot = dk.Delta().with_chains(random_chains(dk.Delta(), rng, 2.0))
    theta, xyz = regular_poses(robot, 1000, rng)
    ref = reference_of(robot)
    res = ref.residual(xyz + [0, 0, robot.lE], robot.inverse(xyz))
    assert np.abs(res).max() < 1e-9 * robot.l2**2


def test_elbow_in_is_the_other_root(rng):
    robot = dk.Delta()
    theta, xyz = regular_poses(robot, 1000, rng)
    t_in = robot.inverse(xyz, elbow="in")
    assert (np.abs(t_in - theta) > 1.0).all()
    np.testing.assert_allclose(robot.forward(t_in), xyz, rtol=0, atol=TOL)


def test_fourth_axis_passes_through():
    robot = dk.Delta()
    out = robot.inverse([[0.0, 0.0, -900.0, 37.5], [0.0, 0.0, -5000.0, 12.0]])
    assert out.shape == (2, 4)
    assert out[0, 3] == 37.5 and np.isnan(out[1]).all()
    back = robot.forward(out[:1])
    assert back[0] == pytest.approx([0.0, 0.0, -900.0, 37.5], abs=1e-10)


# -- shapes, dtypes, copies -------------------------------------------------------------

def test_shapes():
    robot = dk.Delta()
    assert robot.inverse([0, 0, -900]).shape == (3,)
    assert robot.inverse(np.zeros((0, 3))).shape == (0, 3)
    grid = np.tile([0.0, 0.0, -900.0], (2, 5, 1))
    assert robot.inverse(grid).shape == (2, 5, 3)
    assert robot.forward(robot.inverse(grid)).shape == (2, 5, 3)
    assert robot.jacobian(grid).shape == (2, 5, 3, 3)
    with pytest.raises(ValueError, match="last axis"):
        robot.inverse([1.0, 2.0])
    with pytest.raises(ValueError, match="last axis"):
        robot.inverse(5.0)


def test_float64_c_contiguous_input_is_not_copied():
    a = np.zeros((100, 3))
    rows, lead, _ = _as_rows(a, "points")
    assert np.shares_memory(rows, a) and lead == (100,)
    for other in (a.astype(np.float32), np.asfortranarray(np.zeros((100, 3)))[:, :],
                  np.zeros((3, 100)).T):
        rows, _, _ = _as_rows(other, "points")
        assert rows.flags.c_contiguous and rows.dtype == np.float64


def test_other_dtypes_and_layouts_give_the_same_answer(rng):
    robot = dk.Delta()
    theta, xyz = regular_poses(robot, 200, rng)
    expect = robot.inverse(xyz)
    np.testing.assert_allclose(robot.inverse(xyz.T.copy().T), expect, rtol=0, atol=0)
    np.testing.assert_allclose(robot.inverse(xyz.tolist()), expect, rtol=0, atol=0)
    as32 = xyz.astype(np.float32)
    np.testing.assert_allclose(robot.inverse(as32), robot.inverse(as32.astype(float)))


def test_out_argument_and_in_place(rng):
    robot = dk.Delta()
    theta, xyz = regular_poses(robot, 300, rng)
    buf = np.empty_like(xyz)
    assert robot.inverse(xyz, out=buf) is buf
    np.testing.assert_allclose(buf, theta, rtol=0, atol=TOL)
    work = xyz.copy()
    robot.inverse(work, out=work)  # the C core reads a block before writing it
    np.testing.assert_array_equal(work, buf)
    with pytest.raises(ValueError, match="out must be"):
        robot.inverse(xyz, out=np.empty((300, 3), np.float32))


def test_scalar_fast_path_equals_batch(rng):
    """Bit for bit: a point's answer does not depend on where it stands in a batch."""
    robot = dk.Delta().with_chains(random_chains(dk.Delta(), rng, 1.0))
    theta, xyz = regular_poses(robot, 300, rng)
    batch_inv, batch_fwd = robot.inverse(xyz), robot.forward(theta)
    for k, (p, t) in enumerate(zip(xyz, theta)):
        assert np.array_equal(robot.inverse(list(p)), batch_inv[k])
        assert np.array_equal(robot.inverse(p), batch_inv[k])
        assert np.array_equal(robot.forward(tuple(t)), batch_fwd[k])
    assert np.array_equal(robot.inverse(xyz[7:]), batch_inv[7:])
    # a list of three points is a batch, not a point
    three = [list(p) for p in xyz[:3]]
    assert robot.inverse(three).shape == (3, 3)


# -- unreachable and bad input ----------------------------------------------------------

def test_single_unreachable_point_raises_naming_point_and_chain():
    robot = dk.Delta()
    with pytest.raises(dk.WorkspaceError) as info:
        robot.inverse([0.0, 0.0, -3000.0])
    assert info.value.chains == (0, 1, 2) and info.value.point == (0.0, 0.0, -3000.0)
    assert "(0, 0, -3000)" in str(info.value)
    assert isinstance(info.value, ValueError)
    # far out along -x only chain 0 (whose joint is at +x) falls short
    reach = robot.inverse_status([[-1500.0, 0.0, -900.0]])[1]
    with pytest.raises(dk.WorkspaceError) as info:
        robot.inverse([-1500.0, 0.0, -900.0])
    assert info.value.chains == tuple(i for i in range(3) if reach[0] >> (8 + i) & 1)
    assert "chain" in str(info.value)


def test_batch_never_raises_for_reachability():
    robot = dk.Delta()
    pts = np.array([[0, 0, -900.0], [0, 0, -3000.0], [0, 0, -950.0]])
    theta, status = robot.inverse_status(pts)
    assert np.isnan(theta[1]).all() and not np.isnan(theta[[0, 2]]).any()
    assert status[1] & 0xFF == dk.kinematics.lib.DK_UNREACHABLE
    assert status[1] >> 8 == 0b111 and status[0] == status[2] == 0


def test_unassemblable_joints():
    robot = dk.Delta(R=100, r=30, l1=100, l2=120)
    with pytest.raises(dk.WorkspaceError, match="cannot be assembled"):
        robot.forward([90.0, -90.0, 0.0])
    xyz, status = robot.forward_status([[90.0, -90.0, 0.0], [70.0, 70.0, 70.0]])
    assert np.isnan(xyz[0]).all() and status[0] == 1 and status[1] == 0


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input(bad):
    robot = dk.Delta()
    with pytest.raises(ValueError, match="not finite"):
        robot.inverse([0.0, bad, -900.0])
    with pytest.raises(ValueError, match="not finite"):
        robot.forward([bad, 0.0, 0.0])
    theta, status = robot.inverse_status([[0.0, 0.0, bad], [0.0, 0.0, -900.0]])
    assert np.isnan(theta[0]).all() and status[0] == 2 and status[1] == 0
    xyz, status = robot.forward_status([[bad, 0.0, 0.0], [0.0, 0.0, 0.0]])
    assert np.isnan(xyz[0]).all() and status[0] == 2 and status[1] == 0


def test_huge_input_is_refused_not_garbage():
    robot = dk.Delta()
    lib = dk.kinematics.lib
    theta, status = robot.inverse_status([[1e200, 0, 0], [0, 0, -1e300], [1e-300, 0, -900],
                                          [0, 0, 3.4e152], [1e40, 0, 0]])
    assert np.isnan(theta[[0, 1, 3, 4]]).all()
    assert list(status) == [lib.DK_OUT_OF_RANGE] * 2 + [0, lib.DK_OUT_OF_RANGE, 1 | 7 << 8]
    with pytest.raises(dk.WorkspaceError, match="outside the workspace"):
        robot.inverse([0.0, 0.0, 1e100])
    xyz, status = robot.forward_status([[1e14, -1e14, 3e13], [1e16, 0, 0]])
    assert status[0] == 0 and np.isfinite(xyz[0]).all()  # angles wrap: still a pose
    assert status[1] == lib.DK_OUT_OF_RANGE and np.isnan(xyz[1]).all()
    # the exact angle is used: 1e14 deg is 1e14 mod 360 = 280 deg
    assert np.allclose(robot.forward([1e14, 1e14, 1e14]), robot.forward([280.0] * 3), atol=1e-9)
    with pytest.raises(ValueError, match="out of range"):
        robot.forward([1e16, 0.0, 0.0])


def test_non_numeric_input():
    robot = dk.Delta()
    with pytest.raises((TypeError, ValueError)):
        robot.inverse(["a", 0, 0])
    with pytest.raises(ValueError, match="elbow"):
        robot.inverse([0, 0, -900], elbow="up")
    with pytest.raises(ValueError, match="platform"):
        robot.forward([0, 0, 0], platform="left")


@pytest.mark.parametrize("kw", [dict(l1=-1.0), dict(l2=0.0), dict(R=math.nan),
                                dict(lE=math.inf), dict(r=-5.0)])
def test_bad_geometry(kw):
    with pytest.raises(ValueError, match="bad geometry"):
        dk.Delta(**kw)


def test_bad_chain_errors_refused():
    c = dk.Delta().chains
    bad = [c[0], c[1], dk.Chain(**{**c[2].__dict__, "axis_tilt": 95.0})]
    with pytest.raises(ValueError, match="bad geometry"):
        dk.Delta.exact(bad)
    with pytest.raises(TypeError):
        dk.Delta(chains=c[:2])


def test_attributes_and_repr():
    robot = dk.Delta()
    assert (robot.R, robot.r, robot.l1, robot.l2, robot.lE) == (163.7, 43.9, 524.0, 1244.0, 0.0)
    assert "R=163.7" in repr(robot)
    g = GEOMETRIES["desktop"]
    robot = dk.Delta(**g)
    assert robot.lE == 35.0 and robot.chains[1].base_angle == 120.0
