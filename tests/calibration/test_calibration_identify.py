"""Calibration: the analytic identification Jacobian, identifiability (which parameters
merge and why), recovery from noise-free data."""
import math

import numpy as np
import pytest
from support.robots import random_chains, regular_poses

import deltakins as dk
from deltakins.calibration import calibrate, identify, structure
from deltakins.calibration import observability as obs
from deltakins.calibration import params as P
from deltakins.calibration.measurements import Measurements

GEOS = {
    "default": dict(dk.DEFAULT_GEOMETRY),
    "desktop": dict(R=100.0, r=30.0, l1=100.0, l2=250.0, lE=35.0),
}
PLATFORM = {"platform_radius", "platform_angle", "platform_height"}


def exact_robot(geo, rng, size=1.0):
    nominal = dk.Delta(**geo)
    return nominal.with_chains(random_chains(nominal, rng, size))


@pytest.mark.parametrize("name", sorted(GEOS))
def test_analytic_jacobian_matches_finite_differences(name, rng):
    robot = exact_robot(GEOS[name], rng)
    theta, x = regular_poses(robot, 40, rng)
    q = P.vector(robot.chains)
    J = identify.jacobian(q, theta, x, robot.lE)
    Jfd = identify.jacobian_fd(q, theta, robot, step=1e-6)
    assert J.shape == (len(theta), 3, 33)
    # per column, relative to the column's size (central differences: error ~ h^2)
    scale = np.abs(Jfd).max(axis=(0, 1))
    err = np.abs(J - Jfd).max(axis=(0, 1)) / np.maximum(scale, 1e-12)
    assert err.max() < 1e-6, dict(zip(P.names(), err))


def test_the_numpy_geometry_is_the_c_models(rng):
    """identify.predict is the C FK; the Jacobian's geometry must be the same model:
    its forearm vectors have length l2 at the FK's points."""
    robot = exact_robot(GEOS["desktop"], rng)
    theta, x = regular_poses(robot, 20, rng)
    g = identify.geometry(P.vector(robot.chains))
    phi = np.radians(theta + g.offset)[..., None]
    elbow = g.b + g.l1[:, None] * (np.cos(phi) * g.e1 + np.sin(phi) * g.e2)
    f = (x + [0.0, 0.0, robot.lE])[:, None, :] + g.p - elbow
    np.testing.assert_allclose(np.linalg.norm(f, axis=2), np.broadcast_to(g.l2, (len(x), 3)),
                               rtol=1e-12)
    np.testing.assert_allclose(robot.links(x, theta).elbow, elbow, atol=1e-9)


def analytic_null_space(q):
    """The 9 directions tool positions cannot see: in each chain, the base joint and the
    platform joint moved together by the same vector (x, y or z), the axis kept (the
    change in base_angle undone in axis_yaw)."""
    out = []
    for i in range(3):
        c = dict(zip(P.FIELDS, q[i * P.PER_CHAIN:(i + 1) * P.PER_CHAIN]))
        gb, gp = math.radians(c["base_angle"]), math.radians(c["platform_angle"])
        for d in np.eye(3):
            v = np.zeros(P.N_PARAMS)
            radial_b = np.array([math.cos(gb), math.sin(gb), 0])
            tangent_b = np.array([-math.sin(gb), math.cos(gb), 0])
            radial_p = np.array([math.cos(gp), math.sin(gp), 0])
            tangent_p = np.array([-math.sin(gp), math.cos(gp), 0])
            dgb = math.degrees(d @ tangent_b / c["base_radius"])
            v[P.index("base_radius", i)] = d @ radial_b
            v[P.index("base_angle", i)] = dgb
            v[P.index("axis_yaw", i)] = -dgb
            v[P.index("base_height", i)] = d[2]
            v[P.index("platform_radius", i)] = d @ radial_p
            v[P.index("platform_angle", i)] = math.degrees(d @ tangent_p / c["platform_radius"])
            v[P.index("platform_height", i)] = d[2]
            out.append(v)
    return np.array(out).T


@pytest.mark.parametrize("name", sorted(GEOS))
def test_rank_deficiency_is_exactly_the_base_platform_null_space(name, rng):
    robot = exact_robot(GEOS[name], rng)
    theta, x = regular_poses(robot, 60, rng)
    q = P.vector(robot.chains)
    scale = P.scales(q)
    J = identify.jacobian(q, theta, x, robot.lE).reshape(-1, 33)
    an = obs.analyse(J, scale)
    assert an.rank == 24 and an.singular_values[24] < 1e-12 * an.singular_values[0]
    assert an.singular_values[23] > 1e-4 * an.singular_values[0]
    N = analytic_null_space(q)
    # the analytic directions change no tool point ...
    assert np.abs(J @ N).max() < 1e-9 * np.abs(J).max()
    # ... and span the numerical null space (in the scaled coordinates)
    Ns = np.linalg.qr(N / scale[:, None])[0]
    residual = an.null - Ns @ (Ns.T @ an.null)
    assert np.linalg.norm(residual) < 1e-8


@pytest.mark.parametrize("name", sorted(GEOS))
def test_the_merged_parameters_are_exactly_the_unidentifiable_ones(name, rng):
    robot = exact_robot(GEOS[name], rng)
    structural, merge, free = structure(robot)
    names = P.names()
    fixed = {names[k] for k in merge.fixed}
    assert fixed == {f"{f}_{i}" for f in PLATFORM for i in range(3)}
    assert len(merge.fixed) == P.N_PARAMS - structural.rank == 9
    theta, x = regular_poses(robot, 60, rng)
    q = P.vector(robot.chains)
    scale = P.scales(q)
    J = identify.jacobian(q, theta, x, robot.lE).reshape(-1, 33)
    # what is left is fully identifiable ...
    assert obs.analyse(J[:, free], scale[free]).rank == 24
    # ... and every merged parameter is unidentifiable: its column is the combination of
    # the free columns the report names (an error in it looks like those changes)
    for k in merge.fixed:
        combo = sum(c * J[:, j] for j, c in merge.into[k])
        assert np.abs(J[:, k] - combo).max() < 1e-9 * np.abs(J).max(), names[k]
        assert all(names[j].endswith(names[k][-2:]) for j, _ in merge.into[k])  # same chain
    # fixing any identifiable parameter instead would leave a null direction
    for f in ("l1", "theta_offset", "axis_tilt"):
        trial = free.copy()
        trial[P.index("platform_height", 0)] = True
        trial[P.index(f, 0)] = False
        assert obs.analyse(J[:, trial], scale[trial]).rank < 24


def test_merge_coefficients_read_as_the_report_says():
    robot = dk.Delta()
    _, merge, _ = structure(robot)
    names = P.names()
    into = {names[k]: {names[j]: c for j, c in merge.into[k]} for k in merge.fixed}
    assert into["platform_height_1"] == pytest.approx({"base_height_1": -1.0})
    assert into["platform_radius_0"] == pytest.approx({"base_radius_0": -1.0})
    ratio = robot.r / robot.R
    assert into["platform_angle_2"] == pytest.approx({"base_angle_2": -ratio, "axis_yaw_2": ratio})


def noise_free(robot_true, controller, rng, n=60):
    theta, _ = regular_poses(controller, n, rng)
    x = robot_true.forward(theta)
    ok = ~np.isnan(x).any(axis=1)
    return Measurements(theta[ok], x[ok], np.arange(ok.sum()) + 2, "<noise-free>")


@pytest.mark.parametrize("name", sorted(GEOS))
def test_noise_free_data_recover_the_identifiable_parameters(name, rng):
    controller = dk.Delta(**GEOS[name])
    # errors on the 24 identifiable parameters only: each is recovered as such
    q = P.vector(controller.chains)
    _, _, free = structure(controller)
    err = rng.normal(0.0, 1.0, 33) * np.where([P.unit(k) == "deg" for k in range(33)], 0.3, 0.5)
    true = P.robot(q + err * free, controller)
    cal = calibrate(noise_free(true, controller, rng), robot=controller, folds=0)
    np.testing.assert_allclose(cal.q[free], P.vector(true.chains)[free], atol=1e-6, rtol=0)
    assert cal.after[1] < 1e-8 and not cal.outliers
    # errors on all 33: the merged ones are absorbed, the 24 invariants recovered
    true = P.robot(q + err, controller)
    cal = calibrate(noise_free(true, controller, rng), robot=controller, folds=0)
    np.testing.assert_allclose(P.invariants(cal.q), P.invariants(P.vector(true.chains)),
                               atol=1e-6, rtol=0)
    theta, x = regular_poses(true, 50, rng)
    np.testing.assert_allclose(cal.robot.forward(theta), x, atol=1e-7)


def test_analytic_and_finite_difference_fits_agree(rng):
    controller = dk.Delta()
    true = P.robot(P.vector(controller.chains) + rng.normal(0, 0.3, 33), controller)
    meas = noise_free(true, controller, rng, 40)
    meas.points = meas.points + rng.normal(0, 0.01, meas.points.shape)
    _, _, free = structure(controller)
    a = identify.fit(meas.joints, meas.points, P.vector(controller.chains), free, controller)
    b = identify.fit(meas.joints, meas.points, P.vector(controller.chains), free, controller,
                     jac="2-point")
    # the same minimum (to well within the standard errors, ~0.01)
    np.testing.assert_allclose(a.q, b.q, atol=1e-4)
    assert np.sum(a.residual ** 2) == pytest.approx(np.sum(b.residual ** 2), rel=1e-6)
    assert a.nfev < b.nfev  # the finite differences cost model evaluations


def test_observability_indices_and_d_optimal_selection(rng):
    robot = dk.Delta()
    theta, x = regular_poses(robot, 400, rng)
    q = P.vector(robot.chains)
    _, _, free = structure(robot)
    scale = P.scales(q)
    Jc = identify.jacobian(q, theta, x, robot.lE)[:, :, free] * scale[free]
    chosen = obs.select_poses(Jc, 30)
    assert len(set(chosen)) == 30
    sv = lambda idx: np.linalg.svd(Jc[idx].reshape(-1, 24), compute_uv=False)  # noqa: E731
    best = obs.indices(sv(chosen), 30)
    for seed in range(5):
        idx = np.random.default_rng(seed).choice(len(theta), 30, replace=False)
        assert best["O1"] > obs.indices(sv(idx), 30)["O1"]
    o = obs.indices(np.array([4.0, 2.0, 1.0]), 4)
    assert o["O1"] == pytest.approx(2.0 / 2.0) and o["O2"] == 0.25 and o["O3"] == 1.0
    assert o["O4"] == 0.25
