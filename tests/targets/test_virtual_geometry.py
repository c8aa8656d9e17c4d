"""deltakins.targets.virtual.geometry: the virtual robot's parts, checked against the geometry
itself (lengths, parallelism, where the joints must be), not against the code that
builds them: the upper arms start at b_i and have length l1, both rods of each
parallelogram have length l2, stay parallel and w apart, the platform and the tool are
where forward() puts them, the marker turns with the 4th axis, the exact model keeps
every chain's own lengths, and the vectorised result is the per-sample one."""
import math

import numpy as np
import pytest
from support import ROOT
from support.robots import GEOMETRIES, random_chains, regular_poses

import deltakins as dk
from deltakins.check import obstacles_from_ini
from deltakins.config import ConfigError, Ini
from deltakins.targets.virtual.geometry import (
    DEFAULT_PARALLELOGRAM_WIDTH,
    BoxShape,
    CylinderShape,
    RobotGeometry,
    obstacle_shapes,
    parallelogram_width,
    robot_geometry,
)

SIM = ROOT / "configs" / "sim.ini"
W = 100.0


def norm(v):
    return np.linalg.norm(v, axis=-1)


def unit(v):
    return v / norm(v)[..., None]


def chain_points(robot):
    """b_i (base frame) and p_i (platform frame) from the chains' parameters, as the
    Chain docstring defines them."""
    b, p = [], []
    for c in robot.chains:
        g, q = math.radians(c.base_angle), math.radians(c.platform_angle)
        b.append([c.base_radius * math.cos(g), c.base_radius * math.sin(g), c.base_height])
        p.append([c.platform_radius * math.cos(q), c.platform_radius * math.sin(q), c.platform_height])
    return np.array(b), np.array(p)


def poses(robot, n=60, seed=5):
    rng = np.random.default_rng(seed)
    theta, xyz = regular_poses(robot, n, rng)
    a = rng.uniform(-360.0, 360.0, len(theta))
    return theta, a, xyz


@pytest.fixture
def robot(geometry):
    return dk.Delta(**geometry)


@pytest.fixture(params=[0, 1, 2])
def exact_robot(request):
    base = dk.Delta(**GEOMETRIES["desktop"])
    rng = np.random.default_rng(100 + request.param)
    return base.with_chains(random_chains(base, rng, size=2.0))


def check_arms_and_rods(robot, g, theta, width):
    """The length and parallelism checks, per chain with that chain's own l1, l2."""
    b, _ = chain_points(robot)
    l1 = np.array([c.l1 for c in robot.chains])
    l2 = np.array([c.l2 for c in robot.chains])
    T = len(theta)
    # upper arms: from b_i, of length l1_i
    assert g.upper_arms.shape == (T, 3, 2, 3)
    np.testing.assert_allclose(g.upper_arms[:, :, 0], np.broadcast_to(b, (T, 3, 3)), atol=1e-9)
    np.testing.assert_allclose(norm(g.upper_arms[:, :, 1] - g.upper_arms[:, :, 0]),
                               np.broadcast_to(l1, (T, 3)), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(g.upper_arms[:, :, 1], g.elbows, atol=1e-12)
    # both rods of every parallelogram: length l2_i, parallel, w apart at both ends
    assert g.rods.shape == (T, 3, 2, 2, 3)
    rod = g.rods[..., 1, :] - g.rods[..., 0, :]                         # (T, 3, 2, 3)
    np.testing.assert_allclose(norm(rod), np.broadcast_to(l2[:, None], (T, 3, 2)), rtol=1e-9)
    np.testing.assert_allclose(rod[:, :, 0], rod[:, :, 1], atol=1e-9)   # same vector: parallel
    np.testing.assert_allclose(norm(g.rods[:, :, 1, 0] - g.rods[:, :, 0, 0]), width, rtol=1e-12)
    np.testing.assert_allclose(norm(g.rods[:, :, 1, 1] - g.rods[:, :, 0, 1]), width, rtol=1e-12)
    # ... and parallel to the forearm line elbow -> platform joint, midway between them
    np.testing.assert_allclose(rod[:, :, 0], g.joints - g.elbows, atol=1e-9)
    np.testing.assert_allclose(g.rods[:, :, :, 0].mean(axis=2), g.elbows, atol=1e-9)
    np.testing.assert_allclose(g.rods[:, :, :, 1].mean(axis=2), g.joints, atol=1e-9)
    # the cross links: the rods' ends, w long, along the joint axis: perpendicular to the
    # upper arm (which turns about that axis), and the same direction at both ends
    np.testing.assert_allclose(g.elbow_links, g.rods[:, :, :, 0], atol=0)
    np.testing.assert_allclose(g.platform_links, g.rods[:, :, :, 1], atol=0)
    cross_e = g.elbow_links[:, :, 1] - g.elbow_links[:, :, 0]
    cross_p = g.platform_links[:, :, 1] - g.platform_links[:, :, 0]
    np.testing.assert_allclose(norm(cross_e), width, rtol=1e-12)
    np.testing.assert_allclose(cross_e, cross_p, atol=1e-9)
    arm = unit(g.upper_arms[:, :, 1] - g.upper_arms[:, :, 0])
    np.testing.assert_allclose(np.einsum("tij,tij->ti", arm, cross_e / width), 0.0, atol=1e-12)


def check_platform_and_tool(robot, g, theta, a):
    T = len(theta)
    _, p = chain_points(robot)
    tool = robot.forward(theta)
    np.testing.assert_allclose(g.tool_point, tool, atol=1e-9)
    platform = tool + [0.0, 0.0, robot.lE]
    np.testing.assert_allclose(g.platform_center, platform, atol=1e-9)
    np.testing.assert_allclose(g.joints, platform[:, None, :] + p, atol=1e-9)
    # the closed triangle through the three platform joints
    assert g.platform_triangle.shape == (T, 4, 3)
    np.testing.assert_allclose(g.platform_triangle[:, :3], g.joints, atol=0)
    np.testing.assert_allclose(g.platform_triangle[:, 3], g.joints[:, 0], atol=0)
    # the plate: the closed hexagon through the rods' platform ends, whose edges 0, 2, 4
    # have the platform joints at their middles
    hexagon = g.platform_outline
    assert hexagon.shape == (T, 7, 3)
    np.testing.assert_allclose(hexagon[:, 6], hexagon[:, 0], atol=0)
    np.testing.assert_allclose(hexagon[:, :6].reshape(T, 3, 2, 3), g.rods[:, :, :, 1], atol=0)
    np.testing.assert_allclose((hexagon[:, 0:6:2] + hexagon[:, 1:6:2]) / 2, g.joints, atol=1e-9)
    # the tool: platform centre down lE to the tool point
    np.testing.assert_allclose(g.tool[:, 0], platform, atol=1e-9)
    np.testing.assert_allclose(g.tool[:, 1], tool, atol=1e-9)
    np.testing.assert_allclose(g.tool[:, 0] - g.tool[:, 1], np.broadcast_to([0, 0, robot.lE], (T, 3)),
                               atol=1e-9)
    # the marker: from the tool point, horizontal, at the angle a about z
    m = g.tool_marker[:, 1] - g.tool_marker[:, 0]
    np.testing.assert_allclose(g.tool_marker[:, 0], tool, atol=1e-9)
    np.testing.assert_allclose(m[:, 2], 0.0, atol=1e-12)
    angle = np.degrees(np.arctan2(m[:, 1], m[:, 0]))
    np.testing.assert_allclose((angle - a + 180.0) % 360.0 - 180.0, 0.0, atol=1e-9)


def test_nominal_robot_parts(robot):
    theta, a, xyz = poses(robot)
    g = robot_geometry(robot, theta, a, W)
    assert isinstance(g, RobotGeometry) and len(g) == len(theta)
    np.testing.assert_allclose(g.tool_point, xyz, atol=1e-6)  # the poses' own tool points
    check_arms_and_rods(robot, g, theta, W)
    check_platform_and_tool(robot, g, theta, a)
    # the nominal actuated joints: R [cos g, sin g, 0] at 0, 120, 240 deg; axes tangent
    gam = np.radians([0.0, 120.0, 240.0])
    b = robot.R * np.column_stack([np.cos(gam), np.sin(gam), np.zeros(3)])
    np.testing.assert_allclose(g.upper_arms[0, :, 0], b, atol=1e-9)
    tangent = np.column_stack([-np.sin(gam), np.cos(gam), np.zeros(3)])
    cross = g.elbow_links[:, :, 1] - g.elbow_links[:, :, 0]
    np.testing.assert_allclose(cross, np.broadcast_to(W * tangent, cross.shape), atol=1e-9)


def test_exact_model_keeps_each_chains_lengths(exact_robot):
    robot = exact_robot
    assert robot.is_exact
    theta, a, _ = poses(robot, seed=11)
    width = 23.0
    g = robot_geometry(robot, theta, a, width)
    check_arms_and_rods(robot, g, theta, width)
    check_platform_and_tool(robot, g, theta, a)
    # each chain's upper arm turns about its own (yawed and tilted) joint axis: the
    # elbows of one chain over all poses lie in a plane through b_i normal to the cross
    # links, at distance l1_i from b_i
    b, _ = chain_points(robot)
    for i, c in enumerate(robot.chains):
        n = unit(g.elbow_links[0, i, 1] - g.elbow_links[0, i, 0])
        np.testing.assert_allclose((g.elbows[:, i] - b[i]) @ n, 0.0, atol=1e-9)
        # the axis as the Chain docstring describes it: the tangent turned by the yaw
        # about z and by the tilt about the (yawed) radial line
        phi, tilt = math.radians(c.base_angle + c.axis_yaw), math.radians(c.axis_tilt)
        axis = [-math.sin(phi) * math.cos(tilt), math.cos(phi) * math.cos(tilt), math.sin(tilt)]
        np.testing.assert_allclose(n, axis, atol=1e-12)


def test_vectorised_equals_per_sample_loop(exact_robot):
    robot = exact_robot
    theta, a, _ = poses(robot, n=25, seed=3)
    g = robot_geometry(robot, theta, a, 40.0)
    for k in range(len(theta)):
        one = robot_geometry(robot, theta[k], a[k], 40.0)
        assert len(one) == 1
        for name, whole in vars(g).items():
            if isinstance(whole, np.ndarray) and name != "axes":
                np.testing.assert_allclose(whole[k], getattr(one, name)[0], rtol=0, atol=1e-9,
                                           err_msg=name)
        sample = g.at(k)
        np.testing.assert_array_equal(sample.rods, one.rods)


def test_base_outline_and_motors(exact_robot):
    for robot in (dk.Delta(), exact_robot):
        theta, a, _ = poses(robot, n=5)
        g = robot_geometry(robot, theta, a, W, motor_length=80.0)
        b, _ = chain_points(robot)
        T = len(theta)
        # the triangle and the circle pass through the three actuated joints
        np.testing.assert_allclose(g.base_triangle[0], np.vstack([b, b[:1]]), atol=1e-9)
        circle = g.base_outline[0]
        np.testing.assert_allclose(circle[0], circle[-1], atol=0)
        centre = circle[:-1].mean(axis=0)  # equally spaced points: the mean is the centre
        rho = norm(circle - centre)
        np.testing.assert_allclose(rho, rho[0], rtol=1e-9)
        np.testing.assert_allclose(norm(b - centre), rho[0], rtol=1e-9)
        # the motors: 80 mm along the joint axes, centred on b_i; all static
        np.testing.assert_allclose(g.motors.mean(axis=2), np.broadcast_to(b, (T, 3, 3)), atol=1e-9)
        motor = g.motors[:, :, 1] - g.motors[:, :, 0]
        cross = g.elbow_links[:, :, 1] - g.elbow_links[:, :, 0]
        np.testing.assert_allclose(motor, cross * (80.0 / W), atol=1e-9)
        for name in ("base_outline", "base_triangle", "motors"):
            arr = getattr(g, name)
            assert arr.shape[0] == T and (arr == arr[:1]).all()
        if robot.is_exact:
            assert abs(b[:, 2]).max() > 0  # base heights: the outline is not the z = 0 circle


def test_nominal_base_circle_is_radius_R():
    robot = dk.Delta.from_ini(SIM)
    g = robot_geometry(robot, np.zeros((2, 3)), [0.0, 0.0], W)
    np.testing.assert_allclose(norm(g.base_outline[0]), robot.R, rtol=1e-12)
    np.testing.assert_allclose(g.base_outline[0][:, 2], 0.0, atol=1e-12)


def test_marker_length_and_segments():
    robot = dk.Delta(**GEOMETRIES["desktop"])
    theta = np.array([[10.0, 20.0, 30.0], [0.0, 0.0, 0.0], [40.0, 5.0, -10.0]])
    a = np.array([0.0, 90.0, -135.0])
    g = robot_geometry(robot, theta, a, 30.0, marker_length=12.0)
    np.testing.assert_allclose(norm(g.tool_marker[:, 1] - g.tool_marker[:, 0]), 12.0)
    np.testing.assert_allclose(g.tool_marker[1, 1] - g.tool_marker[1, 0], [0.0, 12.0, 0.0], atol=1e-12)
    seg = g.segments()
    assert set(seg) == {"motors", "upper_arms", "rods", "elbow_links", "platform_links", "tool",
                        "tool_marker"}
    for name, s in seg.items():
        assert s.ndim == 4 and s.shape[0] == 3 and s.shape[2:] == (2, 3), name
    assert seg["rods"].shape == (3, 6, 2, 3)
    np.testing.assert_array_equal(seg["rods"][:, 2:4], g.rods[:, 1])
    lines = g.polylines()
    assert lines["platform_outline"].shape == (3, 7, 3)
    assert lines["platform_triangle"].shape == (3, 4, 3)
    # a (T, 4) joint array carries the 4th axis; a scalar a is every sample's
    g4 = robot_geometry(robot, np.column_stack([theta, a]), None, 30.0)
    np.testing.assert_allclose(g4.a, a)
    np.testing.assert_allclose(robot_geometry(robot, theta, 45.0, 30.0).a, [45.0] * 3)


def test_unassemblable_samples_are_nan():
    robot = dk.Delta(R=100.0, r=30.0, l1=100.0, l2=120.0)
    theta = np.array([[80.0, 80.0, 80.0], [-90.0, 90.0, 90.0]])
    _, status = robot.forward_status(theta)
    assert status[0] == 0 and status[1] != 0
    g = robot_geometry(robot, theta, [0.0, 0.0], 20.0)
    assert g.valid.tolist() == [True, False]
    assert np.isnan(g.rods[1]).all() and np.isnan(g.tool_point[1]).all()
    assert np.isfinite(g.rods[0]).all() and np.isfinite(g.upper_arms).all()
    assert len(robot_geometry(robot, np.zeros((0, 3)), np.zeros(0), 20.0)) == 0


def test_bad_arguments():
    robot = dk.Delta()
    with pytest.raises(ValueError, match="thetas"):
        robot_geometry(robot, np.zeros((4, 2)), np.zeros(4), W)
    with pytest.raises(ValueError, match="a must be"):
        robot_geometry(robot, np.zeros((4, 3)), np.zeros(3), W)
    with pytest.raises(ValueError, match="width"):
        robot_geometry(robot, np.zeros((4, 3)), np.zeros(4), 0.0)


def test_parallelogram_width_from_ini(tmp_path):
    assert parallelogram_width(SIM) == 100.0
    assert parallelogram_width(ROOT / "configs" / "parport.ini") == 100.0
    assert parallelogram_width(Ini.read(SIM)) == 100.0
    plain = Ini.parse("[KINS]\nR = 100\nr = 30\nl1 = 100\nl2 = 250\n")
    assert parallelogram_width(plain) == DEFAULT_PARALLELOGRAM_WIDTH == 100.0
    assert parallelogram_width(Ini.parse("[KINS]\nPARALLELOGRAM_WIDTH = 42.5\n")) == 42.5
    for bad in ("0", "-5", "wide"):
        with pytest.raises(ConfigError, match="PARALLELOGRAM_WIDTH"):
            parallelogram_width(Ini.parse(f"[KINS]\nR = 1\nPARALLELOGRAM_WIDTH = {bad}\n"))


def test_obstacle_shapes_of_sim_ini():
    shapes = obstacle_shapes(SIM)
    assert [type(s) for s in shapes] == [BoxShape, CylinderShape]
    box, cyl = shapes
    # configs/sim.ini: the table MIN -700 -700 -1300, MAX 700 700 -1230; the post at
    # (520, -520), radius 40, z -1300 .. -700
    assert box.name == "OBSTACLE_0"
    np.testing.assert_allclose(box.center, [0.0, 0.0, -1265.0])
    np.testing.assert_allclose(box.half_size, [700.0, 700.0, 35.0])
    np.testing.assert_allclose(box.min, [-700, -700, -1300])
    np.testing.assert_allclose(box.max, [700, 700, -1230])
    assert cyl.name == "OBSTACLE_1"
    np.testing.assert_allclose(cyl.center, [520.0, -520.0, -1000.0])
    assert (cyl.radius, cyl.z_min, cyl.z_max, cyl.length) == (40.0, -1300.0, -700.0, 600.0)
    # the same obstacles as the checker's (one parser), from a path, an Ini or its list
    ini = Ini.read(SIM)
    assert [s.name for s in obstacle_shapes(ini)] == [o.name for o in obstacles_from_ini(ini)]
    assert obstacle_shapes(obstacles_from_ini(ini))[0].name == "OBSTACLE_0"


def test_obstacle_shapes_errors_are_the_checkers():
    bad = Ini.parse("[KINS]\nR = 1\n[OBSTACLE_0]\nTYPE = sphere\n")
    with pytest.raises(ConfigError, match="box or cylinder") as mine:
        obstacle_shapes(bad)
    with pytest.raises(ConfigError) as theirs:
        obstacles_from_ini(bad)
    assert str(mine.value) == str(theirs.value)
    assert obstacle_shapes(Ini.parse("[KINS]\nR = 1\n")) == []


def test_platform_plate_is_a_convex_hexagon():
    """The nominal plate, seen from above, turns left at every corner (anticlockwise):
    the rods' ends are taken in order round the platform (while w < 2 sqrt(3) r, the
    cross links do not cross)."""
    robot = dk.Delta.from_ini(SIM)
    theta, a, _ = poses(robot, n=10)
    g = robot_geometry(robot, theta, a, parallelogram_width(SIM))
    hexagon = g.platform_outline[:, :6]
    edge = np.roll(hexagon, -1, axis=1) - hexagon
    turn = np.cross(edge, np.roll(edge, -1, axis=1))[..., 2]
    assert (turn > 0).all()
    # flat, at the platform's height
    np.testing.assert_allclose(g.platform_outline[..., 2] - g.platform_center[:, None, 2], 0.0,
                               atol=1e-9)
