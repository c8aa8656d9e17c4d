"""deltakins workspace: the scan kernel against the kinematics' own functions and the
independent numpy model, volumes (convergence with resolution, Monte Carlo), the largest
cylinder (usable at every sampled point, maximal, independent of the voxel size), the
conditioning of symmetric poses against its closed form and finite differences, speed
and force against their definitions, the JSON, the CLI's exit codes, PNG and rerun."""
import json
import math
from dataclasses import replace
import subprocess
import sys

import numpy as np
import pytest
from support import ROOT
from support.reference import RefDelta

import deltakins as dk
from deltakins._kins import ffi, lib
from deltakins.cli import main
from deltakins.workspace import (JOINTS, REACHABLE, USABLE, WORKSPACE, WorkspaceLimits, evaluate,
                                 largest_cylinder, ray_exit, report, scan)
from deltakins.workspace.analysis import json_ready

SIM = ROOT / "configs" / "sim.ini"


@pytest.fixture(scope="module")
def robot():
    return dk.Delta.from_ini(SIM)


@pytest.fixture(scope="module")
def limits():
    return WorkspaceLimits.from_ini(SIM)


@pytest.fixture(scope="module")
def ws10(robot, limits):
    return scan(robot, limits, 10.0)


@pytest.fixture(scope="module")
def ws20(robot, limits):
    return scan(robot, limits, 20.0)


@pytest.fixture(scope="module")
def cyl10(ws10):
    return largest_cylinder(ws10)


def ref_of(robot):
    return RefDelta.nominal(robot.R, robot.r, robot.l1, robot.l2, robot.lE)


def usable_directly(robot, limits, pts):
    """Usable by direct evaluation: reach and joint limits from the independent numpy
    model, passive joints and conditioning from the kinematics core (Jacobi SVD)."""
    theta = ref_of(robot).inverse(pts)
    ok = ~np.isnan(theta).any(axis=1)
    th = np.where(ok[:, None], theta, 0.0)
    ok &= np.all((th >= limits.joint_min) & (th <= limits.joint_max), axis=1)
    idx = np.nonzero(ok)[0]
    swing, elbow = robot.passive_angles(pts[idx])
    fine = ((np.abs(swing).max(axis=1) <= limits.swing_limit) & (elbow.min(axis=1) >= limits.elbow_min)
            & (elbow.max(axis=1) <= limits.elbow_max))
    fine &= 1.0 / robot.condition_number(pts[idx]) >= limits.min_conditioning
    ok[idx] = fine
    return ok


def random_box_points(ws, n, seed):
    (x0, x1), (y0, y1), (z0, z1) = ws.bounds
    return np.random.default_rng(seed).uniform([x0, y0, z0], [x1, y1, z1], (n, 3))


# -- the kernel against the kinematics -----------------------------------------------------

def test_kernel_agrees_with_the_kinematics(robot, limits, ws10):
    pts = random_box_points(ws10, 200_000, 1)
    ev = evaluate(robot, limits, pts)
    theta, status = robot.inverse_status(pts)
    solved = status == 0
    assert np.array_equal((ev.flags & REACHABLE) != 0, solved)
    th = np.where(solved[:, None], theta, 0.0)
    joints = solved & np.all((th >= -60) & (th <= 85), axis=1)
    assert np.array_equal((ev.flags & (REACHABLE | JOINTS)) == WORKSPACE, joints)
    assert np.array_equal(ev.usable, usable_directly(robot, limits, pts))
    s = robot.singularity(pts[solved])
    assert np.allclose(ev.conditioning[solved], 1.0 / s.cond, rtol=1e-10, atol=1e-15)
    assert np.allclose(ev.det_x[solved], s.det_x, atol=1e-13)
    assert np.allclose(ev.det_theta[solved], s.det_theta, atol=1e-13)
    assert np.isnan(ev.conditioning[~solved]).all() and np.isnan(ev.speed[~solved]).all()


def test_speed_and_force_are_the_inscribed_radii_of_their_polytopes(robot, limits, ws10):
    """By the definition, over many directions, with the independent model's finite
    difference Jacobian: the speed the joints can give the tool in direction u is
    min_i vmax_i / |(J^-1 u)_i|, the force min_i tau_i / |(J^T u)_i|."""
    ref = ref_of(robot)
    pts = random_box_points(ws10, 4000, 2)
    ev = evaluate(robot, limits, pts)
    pts = pts[ev.workspace][:12]
    u = np.random.default_rng(3).normal(size=(20000, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    vmax = np.radians(250.0)
    at = evaluate(robot, limits, pts)
    for p, v_c, f_c in zip(pts, at.speed, at.force):
        J = ref.jacobian_fd(ref.inverse(p[None]))[0]
        speed = (vmax / np.abs(np.linalg.solve(J, u.T))).min(axis=0).min()
        force = (1000.0 / np.abs(J.T @ u.T)).min(axis=0).min()   # 1 N m = 1000 N mm
        assert v_c <= speed * (1 + 1e-6) and v_c >= 0.99 * speed
        assert f_c <= force * (1 + 1e-6) and f_c >= 0.99 * force


def test_non_finite_points_and_bad_limits(robot, limits):
    ev = evaluate(robot, limits, [[np.nan, 0, -1000], [0, 0, np.inf], [0, 0, -1000]])
    assert list(ev.flags[:2]) == [0, 0] and np.isnan(ev.conditioning[:2]).all()
    assert ev.flags[2] == USABLE
    bad = limits._c()
    bad.swing_max = float("nan")
    out = ffi.new("dk_ws_values *")
    xyz = ffi.from_buffer("double[]", np.zeros((1, 3)))
    assert lib.dk_ws_points(robot._model, bad, 1, xyz, out) == -lib.DK_BAD_ARGUMENT
    good = limits._c()
    assert lib.dk_ws_points(ffi.NULL, good, 1, xyz, out) == -lib.DK_BAD_ARGUMENT
    good.min_conditioning = 1.5
    assert lib.dk_ws_points(robot._model, good, 1, xyz, out) == -lib.DK_BAD_ARGUMENT
    x = np.array([0.0])
    assert lib.dk_ws_grid(robot._model, limits._c(), 1, ffi.from_buffer("double[]", x), 1,
                          ffi.from_buffer("double[]", x), 1, ffi.from_buffer("double[]", x), 0, 2, 0,
                          ffi.NULL, ffi.NULL) == -lib.DK_BAD_ARGUMENT
    with pytest.raises(ValueError):
        ray_exit(robot, limits, [[0, 0, -1000]], [[1, 0, 0]], 0.0, 100.0, step=0.0, tol=1e-3)
    with pytest.raises(ValueError):
        WorkspaceLimits(elbow="sideways")._c()


def test_ray_exit_is_where_dense_sampling_leaves_the_set(robot, limits):
    rng = np.random.default_rng(4)
    phi = rng.uniform(0, 2 * np.pi, 40)
    z = rng.uniform(-1400, -800, 40)
    o = np.column_stack([0 * z, 0 * z, z])
    d = np.column_stack([np.cos(phi), np.sin(phi), 0 * phi])
    e = ray_exit(robot, limits, o, d, 0.0, 1500.0, step=2.0, tol=1e-6)
    rho = np.arange(0, 1500, 0.05)
    for k in range(40):
        fl = evaluate(robot, limits, o[k] + rho[:, None] * d[k]).flags
        first_out = rho[np.argmax(fl != USABLE)]
        assert first_out - 0.05 - 1e-6 <= e[k] <= first_out
        assert evaluate(robot, limits, o[k] + e[k] * d[k]).flags == USABLE
        assert evaluate(robot, limits, o[k] + (e[k] + 2e-6) * d[k]).flags != USABLE
    assert np.isnan(ray_exit(robot, limits, [[0, 0, 0]], [[1, 0, 0]], 0.0, 10.0, step=1.0, tol=1e-3))[0]
    assert np.isinf(ray_exit(robot, limits, [[0, 0, -1000]], [[1, 0, 0]], 0.0, 10.0, step=1.0, tol=1e-3))[0]


# -- volumes -------------------------------------------------------------------------------

def test_volume_converges_with_resolution(robot, limits, ws20, ws10):
    ws7 = scan(robot, limits, 7.0)
    v20, v10, v7 = ws20.volume_mm3, ws10.volume_mm3, ws7.volume_mm3
    assert abs(v10 - v7) < abs(v20 - v7)
    assert abs(v10 - v7) / v7 < 2e-4 and abs(v20 - v7) / v7 < 1e-3
    assert abs(ws10.usable_volume_mm3 - ws7.usable_volume_mm3) / ws7.usable_volume_mm3 < 3e-3
    assert abs(ws10.gci - ws7.gci) < 1e-3
    # the scan's box holds the whole workspace: a wider box adds nothing
    wide = scan(robot, limits, 20.0, bounds=[[-1200, 1300], [-1200, 1200], [-1900, 0]])
    assert wide.volume_mm3 == v20 and wide.usable_volume_mm3 == ws20.usable_volume_mm3


def test_volume_agrees_with_monte_carlo(robot, limits, ws10):
    """Uniform random points in the scan's box: reach and joint limits by the numpy
    model, usability by direct evaluation; the voxel volumes within 4 sigma (plus the
    grid's own error, well under 0.1 %)."""
    n = 1_000_000
    pts = random_box_points(ws10, n, 5)
    box = np.prod([hi - lo for lo, hi in ws10.bounds])
    theta = ref_of(robot).inverse(pts)
    inside = ~np.isnan(theta).any(axis=1)
    inside[inside] = np.all((theta[inside] >= -60) & (theta[inside] <= 85), axis=1)
    p = inside.mean()
    sigma = box * math.sqrt(p * (1 - p) / n)
    assert abs(ws10.volume_mm3 - box * p) < 4 * sigma + 1e-3 * ws10.volume_mm3
    m = 300_000
    q = usable_directly(robot, limits, pts[:m]).mean()
    sigma_u = box * math.sqrt(q * (1 - q) / m)
    assert abs(ws10.usable_volume_mm3 - box * q) < 4 * sigma_u + 3e-3 * ws10.usable_volume_mm3


def test_gci_is_the_mean_conditioning_over_the_workspace(robot, limits, ws10):
    pts = random_box_points(ws10, 400_000, 6)
    theta = ref_of(robot).inverse(pts)
    inside = ~np.isnan(theta).any(axis=1)
    inside[inside] = np.all((theta[inside] >= -60) & (theta[inside] <= 85), axis=1)
    c = 1.0 / robot.condition_number(pts[inside])
    sigma = c.std() / math.sqrt(len(c))
    assert abs(ws10.gci - c.mean()) < 4 * sigma + 1e-3


def test_exact_model_scans_like_the_kinematics(limits):
    rng = np.random.default_rng(7)
    nominal = dk.Delta()
    chains = [replace(c, l2=c.l2 + rng.uniform(-2, 2), theta_offset=rng.uniform(-1, 1),
                      axis_tilt=rng.uniform(-0.5, 0.5)) for c in nominal.chains]
    real = nominal.with_chains(chains)
    ws = scan(real, limits, 25.0)
    assert abs(ws.volume_mm3 - scan(nominal, limits, 25.0).volume_mm3) / ws.volume_mm3 < 0.02
    pts = random_box_points(ws, 50_000, 8)
    ev = evaluate(real, limits, pts)
    theta, status = real.inverse_status(pts)
    assert np.array_equal((ev.flags & REACHABLE) != 0, status == 0)
    ok = status == 0
    assert np.allclose(ev.conditioning[ok], 1.0 / real.condition_number(pts[ok]), rtol=1e-10, atol=1e-15)
    cyl = largest_cylinder(ws)
    assert cyl is not None and cyl.verified


# -- the largest cylinder -------------------------------------------------------------------

def cylinder_points(cyl, n_side=720, seed=9):
    return cyl.sample(n_side=n_side, dz=1.0, step=4.0, n_inside=30000, seed=seed)


def test_every_point_of_the_cylinder_is_usable(robot, limits, cyl10):
    assert cyl10.verified and cyl10.verified_points > 100_000
    pts = cylinder_points(cyl10)
    assert usable_directly(robot, limits, pts).all()


def test_the_cylinder_is_maximal(robot, limits, cyl10):
    """A little wider, or a little longer at either end, and some point is not usable."""
    r, zb, zt = cyl10.radius_mm, cyl10.z_bottom_mm, cyl10.z_top_mm
    phi = np.linspace(0, 2 * np.pi, 7200, endpoint=False)

    def rim(radius, z):
        return np.column_stack([radius * np.cos(phi), radius * np.sin(phi), np.full_like(phi, z)])

    wider = np.concatenate([rim(r + 0.05, z) for z in np.linspace(zb, zt, 200)])
    assert not usable_directly(robot, limits, wider).all()
    for z in (zt + 0.05, zb - 0.05):
        g = np.linspace(-r, r, 301)
        X, Y = np.meshgrid(g, g)
        keep = X ** 2 + Y ** 2 <= r * r
        disc = np.column_stack([X[keep], Y[keep], np.full(keep.sum(), z)])
        assert not usable_directly(robot, limits, np.concatenate([disc, rim(r, z)])).all()


def test_the_cylinder_does_not_depend_on_the_voxel_size(ws20, cyl10):
    c20 = largest_cylinder(ws20)
    assert c20.verified
    assert abs(c20.diameter_mm - cyl10.diameter_mm) < 0.3
    assert abs(c20.height_mm - cyl10.height_mm) < 0.5
    assert abs(c20.volume_mm3 - cyl10.volume_mm3) / cyl10.volume_mm3 < 1e-4
    g20 = largest_cylinder(ws20, refine=False)
    assert g20.refined is False and g20.grid["diameter_mm"] == g20.diameter_mm
    # the grid's own answer is a voxel or so away
    assert abs(g20.diameter_mm - cyl10.diameter_mm) < 3 * ws20.resolution


def test_largest_diameter_for_a_height(ws10, cyl10, robot, limits):
    c = largest_cylinder(ws10, height=250.0)
    assert c.height_mm == pytest.approx(250.0) and c.z_top_mm - c.z_bottom_mm == pytest.approx(250.0)
    assert c.diameter_mm > cyl10.diameter_mm   # shorter, so wider
    assert c.verified and usable_directly(robot, limits, cylinder_points(c, 360)).all()
    assert largest_cylinder(ws10, height=5000.0) is None


def test_grid_disc_radius_is_exact_on_the_grid(ws10):
    R = ws10.disc_radius_grid()
    X, Y = np.meshgrid(ws10.x, ws10.y)
    r = np.hypot(X, Y)
    for k in range(0, len(ws10.z), 7):
        usable = ws10.usable[k]
        assert usable[r < R[k] - 1e-9].all()
        if np.isfinite(R[k]):
            assert not usable[np.abs(r - R[k]) < 1e-9].all()


# -- conditioning of symmetric poses ---------------------------------------------------------

def axis_conditioning(R, r, l1, l2, zP, theta_deg):
    """cond(J) on the z axis of the nominal robot, closed form: with rho = R - r +
    l1 cos(theta) and h = z_P - l1 sin(theta) (the forearm's horizontal and vertical
    parts), J_x^T J_x = diag(3 rho^2 / 2, 3 rho^2 / 2, 3 h^2) and J_theta = c I, so
    cond(J) = cond(J_x) = max(q, 1/q), q = sqrt(2) |h| / rho."""
    t = np.radians(theta_deg)
    rho = R - r + l1 * np.cos(t)
    h = zP - l1 * np.sin(t)
    q = math.sqrt(2.0) * np.abs(h) / rho
    return np.maximum(q, 1.0 / q), rho, h


@pytest.mark.parametrize("geometry", ["sim", "isotropic"])
def test_conditioning_on_the_axis_matches_the_closed_form(geometry, robot, limits):
    if geometry == "sim":
        rb = robot
        zs = np.linspace(-1550, -750, 9)
    else:
        # R = 200, r = 50, l1 = 400, l2 = 500: isotropic (q = 1) where rho = l2 sqrt(2/3)
        rb = dk.Delta(200.0, 50.0, 400.0, 500.0)
        zs = np.array([-800.0, -700.0, -594.1384228513434, -450.0])
    ref = ref_of(rb)
    pts = np.column_stack([0 * zs, 0 * zs, zs])
    theta = ref.inverse(pts)
    assert np.allclose(theta, theta[:, :1])            # the same angle on every chain
    kappa, rho, h = axis_conditioning(rb.R, rb.r, rb.l1, rb.l2, zs + rb.lE, theta[:, 0])
    assert np.allclose(rho ** 2 + h ** 2, rb.l2 ** 2)
    fd = np.array([np.linalg.cond(ref.jacobian_fd(t[None])[0]) for t in theta])
    assert np.allclose(fd, kappa, rtol=1e-6, atol=0)   # finite differences of the numpy model
    free = WorkspaceLimits()
    ev = evaluate(rb, free, pts)
    assert np.allclose(ev.conditioning, 1.0 / kappa, rtol=1e-12, atol=0)
    assert np.allclose(1.0 / rb.condition_number(pts), 1.0 / kappa, rtol=1e-12, atol=0)
    if geometry == "isotropic":
        assert ev.conditioning[2] == pytest.approx(1.0, abs=1e-12)
    # the speed on the axis: every chain's slab alike, vmax l1 |f^ . a'|
    lim = WorkspaceLimits(max_velocity=(250.0, 250.0, 250.0))
    t = np.radians(theta[:, 0])
    g = np.abs(rho * np.sin(t) + h * np.cos(t)) / rb.l2
    assert np.allclose(evaluate(rb, lim, pts).speed, np.radians(250.0) * rb.l1 * g, rtol=1e-12, atol=0)


# -- the report, the command line, the files -------------------------------------------------

def test_report_keys_and_units(ws20):
    cyl = largest_cylinder(ws20, refine=False)
    rep = json_ready(report(ws20, cyl, config=str(SIM)))
    json.dumps(rep, allow_nan=False)
    for key in ("volume_mm3", "usable_volume_mm3", "gci", "cylinder", "conditioning", "transmission",
                "singularities", "units", "grid", "limits", "timing_s"):
        assert key in rep
    for key in ("diameter_mm", "height_mm", "z_top_mm", "z_bottom_mm", "volume_mm3", "gci"):
        assert key in rep["cylinder"]
    assert rep["conditioning"]["characteristic_length_mm"] is None
    assert "no characteristic length" in rep["conditioning"]["measure"]
    assert rep["units"]["length"] == "mm" and rep["units"]["speed"] == "mm/s"
    assert rep["units"]["force"] == "N per N m of joint torque"
    assert rep["volume_mm3"] == ws20.volume_mm3 and rep["gci"] == ws20.gci
    assert 0 < rep["usable_volume_mm3"] < rep["volume_mm3"] < rep["ik_volume_mm3"]
    c = rep["cylinder"]
    assert c["height_mm"] == pytest.approx(c["z_top_mm"] - c["z_bottom_mm"])
    assert rep["singularities"]["direct_singular_surface_in_workspace"] is False


def test_cli_writes_the_json(tmp_path, capsys):
    out = tmp_path / "ws.json"
    assert main(["workspace", "--resolution", "20", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "largest cylinder" in text and "GCI" in text and "time: scan" in text
    rep = json.loads(out.read_text())
    assert rep["grid"]["resolution_mm"] == 20.0
    assert rep["cylinder"]["verified"] is True and rep["cylinder"]["refined"] is True
    assert rep["volume_mm3"] == pytest.approx(1.52e9, rel=2e-3)


def test_cli_exit_codes(tmp_path, capsys):
    bad = tmp_path / "bad.ini"
    bad.write_text(SIM.read_text().replace("MIN_LIMIT = -60.0", "MIN_LIMIT = low", 1))
    assert main(["workspace", "--config", str(bad), "--resolution", "20"]) == 2
    err = capsys.readouterr().err
    line = 1 + SIM.read_text().splitlines().index("MIN_LIMIT = -60.0")
    assert f"{bad}:{line}:" in err
    flip = tmp_path / "flip.ini"
    flip.write_text(SIM.read_text().replace("ELBOW_MIN = 10.0", "ELBOW_MIN = 175.0"))
    assert main(["workspace", "--config", str(flip), "--resolution", "20"]) == 2
    assert "ELBOW_MIN" in capsys.readouterr().err
    assert main(["workspace", "--resolution", "20", "--coarse", "--height", "5000"]) == 1
    assert "no usable disc" in capsys.readouterr().err
    proc = subprocess.run([sys.executable, "-m", "deltakins", "workspace", "--resolution", "-5"],
                          capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 2 and "--resolution" in proc.stderr


def test_png_and_rrd(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    pytest.importorskip("rerun")
    from rerun.chunk import RrdReader
    png, rrd = tmp_path / "ws.png", tmp_path / "ws.rrd"
    assert main(["workspace", "--resolution", "25", "--coarse", "--png", str(png), "--rrd", str(rrd)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 100_000
    paths = {chunk.entity_path for chunk in RrdReader(str(rrd)).stream().to_chunks()}
    for entity in ("/workspace/usable", "/workspace/cylinder", "/workspace/maps/conditioning",
                   "/workspace/images/speed", "/workspace/report"):
        assert entity in paths
