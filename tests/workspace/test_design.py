"""deltakins design: the optimiser's result meets every constraint it was given (checked
here independently, with Delta.inverse_status, passive_angles, condition_number and
the Jacobian, on points of our own on and in the required cylinder), it is no worse
by its criterion than the config's geometry, the assessment agrees with the workspace
module's largest cylinder, an impossible requirement exits 1, OUT.ini round trips and
``deltakins workspace`` finds the cylinder in it, the CLI's exit codes.

Small searches (64 samples, one local start) keep this file fast."""
import json
import math
from dataclasses import replace

import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins.cli import main
from deltakins.workspace import WorkspaceLimits, largest_cylinder, scan
from deltakins.workspace.design import (BEGIN, Bounds, Requirement, assess, design, parse_bounds,
                                        write_ini)

SIM = ROOT / "configs" / "sim.ini"
SIM_GEO = dict(R=163.7, r=43.9, l1=524.0, l2=1244.0)
QUICK = dict(samples=64, starts=1, max_local=25, resolution_mm=10.0)
CLI_QUICK = ["--samples", "64", "--starts", "1", "--local-evals", "25", "--resolution", "10"]


@pytest.fixture(scope="module")
def limits():
    return WorkspaceLimits.from_ini(SIM)


def cylinder_points(radius, zb, zt, seed=1):
    """Our own points: the side (720 directions every 1 mm of height), both end discs
    (a 4 mm grid and their rims), and 30000 random points inside."""
    phi = np.linspace(0.0, 2 * np.pi, 720, endpoint=False)
    zs = np.linspace(zb, zt, int(math.ceil(zt - zb)) + 1)
    P, Z = np.meshgrid(phi, zs)
    side = np.stack([radius * np.cos(P), radius * np.sin(P), Z], axis=-1).reshape(-1, 3)
    g = np.arange(-radius, radius + 4.0, 4.0)
    X, Y = np.meshgrid(g, g)
    keep = X ** 2 + Y ** 2 <= radius ** 2
    caps = [np.column_stack([X[keep], Y[keep], np.full(keep.sum(), z)]) for z in (zb, zt)]
    rng = np.random.default_rng(seed)
    rr = radius * np.sqrt(rng.uniform(0, 1, 30000))
    aa = rng.uniform(0, 2 * np.pi, 30000)
    inside = np.column_stack([rr * np.cos(aa), rr * np.sin(aa), rng.uniform(zb, zt, 30000)])
    return np.concatenate([side, *caps, inside])


def usable_here(robot, limits, pts):
    """Usable, by the kinematics' functions only (not the workspace kernel)."""
    theta, status = robot.inverse_status(pts)
    ok = status == 0
    th = np.where(ok[:, None], theta, 0.0)
    lo, hi = np.array(limits.joint_min), np.array(limits.joint_max)
    ok &= np.all((th >= lo - 1e-9) & (th <= hi + 1e-9), axis=1)
    swing, elbow = robot.passive_angles(np.where(ok[:, None], pts, [0.0, 0.0, -1000.0]))
    ok &= np.abs(swing).max(axis=1) <= limits.swing_limit
    ok &= (elbow.min(axis=1) >= limits.elbow_min) & (elbow.max(axis=1) <= limits.elbow_max)
    cond = robot.condition_number(np.where(ok[:, None], pts, [0.0, 0.0, -1000.0]))
    ok &= 1.0 / cond >= limits.min_conditioning
    return ok


def gci_here(robot, radius, zb, zt, step=10.0):
    """Mean 1/cond(J) over a regular grid in the cylinder."""
    g = np.arange(-radius, radius + 1e-9, step)
    X, Y = np.meshgrid(g, g)
    keep = X ** 2 + Y ** 2 <= radius ** 2
    pts = np.concatenate([np.column_stack([X[keep], Y[keep], np.full(keep.sum(), z)])
                          for z in np.linspace(zb, zt, int(math.ceil((zt - zb) / step)) + 1)])
    return float(np.mean(1.0 / robot.condition_number(pts)))


def speed_here(robot, limits, pts):
    """Least over the points of the tool speed available in every direction: the
    velocity polytope {J thetadot : |thetadot_i| <= vmax_i} has faces at distance
    vmax_i / |row i of J^-1| from the origin."""
    vmax = np.radians(np.array(limits.max_velocity))
    J = robot.jacobian(pts)
    rows = np.linalg.norm(np.linalg.inv(J), axis=-1)
    return float(np.min(vmax / rows))


def check_meets(res, limits):
    """Every constraint of res.requirement, independently."""
    req = res.requirement
    robot = dk.Delta(**res.geometry, lE=res.lE)
    zb, zt = res.best.z_bottom_mm, res.best.z_top_mm
    assert zt - zb == pytest.approx(req.height_mm)
    if req.z_top_mm is not None:
        assert zt == pytest.approx(req.z_top_mm)
    pts = cylinder_points(req.radius_mm, zb, zt)
    ok = usable_here(robot, limits, pts)
    assert ok.all(), f"{(~ok).sum()} points not usable, e.g. {pts[~ok][:3]}"
    bounds = res.bounds
    for k in ("R", "r", "l1", "l2"):
        assert getattr(bounds, k)[0] - 1e-9 <= res.geometry[k] <= getattr(bounds, k)[1] + 1e-9
    if req.min_gci is not None:
        assert gci_here(robot, req.radius_mm, zb, zt) >= req.min_gci - 1e-3
    if req.min_speed is not None:
        assert speed_here(robot, limits, pts) >= req.min_speed * (1 - 1e-6)
    if req.max_arms_mm is not None:
        assert res.geometry["l1"] + res.geometry["l2"] <= req.max_arms_mm + 1e-9
    return robot, pts


@pytest.fixture(scope="module")
def arms(limits):
    return design(limits, Requirement(1130.0, 250.0), "arms", start=SIM_GEO, **QUICK)


def test_arms_meets_the_requirement_and_beats_the_config(arms, limits):
    assert arms.feasible, arms.misses
    check_meets(arms, limits)
    assert arms.geometry["l1"] + arms.geometry["l2"] < 1768.0 - 100.0  # much smaller than sim.ini's
    ver = arms.verification
    assert ver.ok and ver.failed == 0 and ver.points > 100_000
    assert ver.largest.diameter_mm >= 1130.0  # the scan's largest cylinder that tall
    assert arms.evaluations["global"] == 65 and arms.evaluations["local"] > 5
    assert arms.start is not None and arms.start.feasible


def test_constraints_gci_speed_arms(limits):
    req = Requirement(1000.0, 200.0, min_gci=0.33, min_speed=450.0, max_arms_mm=1600.0)
    res = design(limits, req, "arms", start=SIM_GEO, **QUICK)
    assert res.feasible, res.misses
    robot, pts = check_meets(res, limits)
    assert res.verification.gci >= 0.33 and res.verification.min_speed >= 450.0


@pytest.mark.parametrize("criterion", ["gci", "speed"])
def test_criterion_no_worse_than_the_config(limits, criterion):
    req = Requirement(1000.0, 200.0, max_arms_mm=1768.0)
    res = design(limits, req, criterion, start=SIM_GEO, **QUICK)
    assert res.feasible, res.misses
    robot, pts = check_meets(res, limits)
    own = dk.Delta(**SIM_GEO)
    zb = res.start.z_bottom_mm
    if criterion == "gci":
        mine = gci_here(robot, 500.0, res.best.z_bottom_mm, res.best.z_top_mm)
        theirs = gci_here(own, 500.0, zb, zb + 200.0)
        assert res.value >= res.start_verification.gci
        assert mine >= theirs - 2e-3
    else:
        mine = speed_here(robot, limits, pts)
        theirs = speed_here(own, limits, cylinder_points(500.0, zb, zb + 200.0))
        assert res.value >= res.start_verification.min_speed
        assert mine >= theirs * (1 - 1e-3)


def test_fixed_top(limits):
    req = Requirement(1000.0, 200.0, z_top_mm=-800.0)
    res = design(limits, req, "arms", start=SIM_GEO, **QUICK)
    assert res.feasible, res.misses
    check_meets(res, limits)
    assert res.best.z_top_mm == pytest.approx(-800.0)


def test_assessment_agrees_with_the_workspace_module(limits):
    """The rays' largest cylinder that tall against largest_cylinder on a scan, for the
    symmetric limits (a 60 deg sector of directions) and for unequal joint ranges (the
    whole circle)."""
    req = Requirement(1000.0, 250.0)
    lopsided = replace(limits, joint_max=(85.0, 60.0, 85.0))
    for lim in (limits, lopsided):
        a = assess(SIM_GEO, lim, req, margins=False)
        cyl = largest_cylinder(scan(dk.Delta(**SIM_GEO), lim, 5.0), height=250.0)
        assert a.largest_diameter_mm == pytest.approx(cyl.diameter_mm, abs=1.0)
        assert a.feasible == (cyl.diameter_mm >= 1000.0)
    # only R - r matters
    b = assess(dict(SIM_GEO, R=213.7, r=93.9), limits, req, margins=False)
    a = assess(SIM_GEO, limits, req, margins=False)
    assert b.largest_diameter_mm == pytest.approx(a.largest_diameter_mm, abs=1e-6)
    assert b.gci == pytest.approx(a.gci, abs=1e-9)


def test_bounds_parsing():
    b = parse_bounds("R=100:400,r=20:100,l1=200:900,l2=500:1800", 43.9)
    assert b == Bounds((100.0, 400.0), (20.0, 100.0), (200.0, 900.0), (500.0, 1800.0))
    b = parse_bounds("l1=300", 43.9, SIM_GEO)
    assert b.l1 == (300.0, 300.0) and b.r == (43.9, 43.9) and b.R == (81.85, 327.4)
    assert parse_bounds(None, 43.9, dict(SIM_GEO, l2=2500.0)).l2 == (625.0, 5000.0)
    for bad in ("R=400:100", "x=1:2", "R=a:b", "R=1:2,R=2:3", "l1=0:100", "R"):
        with pytest.raises(ValueError):
            parse_bounds(bad, 43.9)
    for bad in (dict(diameter_mm=-1, height_mm=100), dict(diameter_mm=100, height_mm=0),
                dict(diameter_mm=100, height_mm=100, min_gci=2.0)):
        with pytest.raises(ValueError):
            Requirement(**bad)


# -- the command ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cli_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("design")
    out, png, js = d / "out.ini", d / "out.png", d / "out.json"
    rc = main(["design", "--diameter", "1130", "--height", "250", "--config", str(SIM), "-o", str(out),
               "--png", str(png), "--json", str(js), *CLI_QUICK])
    return rc, d, out, png, js


def test_cli_writes_a_config_the_workspace_command_agrees_with(cli_run, limits, capsys):
    rc, d, out, png, js = cli_run
    assert rc == 0
    rep = json.loads(js.read_text())
    assert rep["feasible"] and rep["criterion"]["name"] == "arms"
    robot = dk.Delta.from_ini(out)
    for k in ("R", "r", "l1", "l2"):
        assert getattr(robot, k) == pytest.approx(rep["design"][f"{k}_mm"], abs=1e-9)
    assert WorkspaceLimits.from_ini(out) == limits
    text = out.read_text()
    assert text.count(BEGIN) == 1 and "# Passive joint limits (deg)" in text and "[OBSTACLE_1]" in text
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # deltakins workspace finds the cylinder in the new config
    wj = d / "ws.json"
    assert main(["workspace", "--config", str(out), "--height", "250", "--resolution", "10",
                 "--json", str(wj)]) == 0
    cyl = json.loads(wj.read_text())["cylinder"]
    assert cyl["diameter_mm"] >= 1130.0
    # a design from the design: one design block, the geometry replaced again
    out2 = d / "out2.ini"
    assert main(["design", "--diameter", "900", "--height", "200", "--config", str(out), "-o", str(out2),
                 *CLI_QUICK]) == 0
    text2 = out2.read_text()
    assert text2.count(BEGIN) == 1 and "Ø900 x 200" in text2
    assert dk.Delta.from_ini(out2).l1 != robot.l1
    capsys.readouterr()


def test_ini_drops_an_exact_model(arms, tmp_path):
    src = tmp_path / "cal.ini"
    src.write_text(SIM.read_text() + "\n[CHAIN_0]\nL1 = 525.0\n")
    assert dk.Delta.from_ini(src).is_exact
    out = tmp_path / "new.ini"
    write_ini(out, arms, config=str(src))
    robot = dk.Delta.from_ini(out)
    assert not robot.is_exact and robot.l1 == arms.geometry["l1"]
    assert "[CHAIN_" not in out.read_text().replace("# the [CHAIN_n]", "")
    # and without a config: a [KINS]-only file
    out3 = tmp_path / "bare.ini"
    write_ini(out3, arms)
    assert dk.Delta.from_ini(out3).l2 == arms.geometry["l2"]


def test_cli_impossible_requirement_exits_1(tmp_path, capsys):
    out = tmp_path / "no.ini"
    rc = main(["design", "--diameter", "5000", "--height", "250", "-o", str(out), "--samples", "16",
               "--starts", "1", "--local-evals", "20", "--resolution", "20"])
    err = capsys.readouterr().err
    assert rc == 1
    assert "no geometry within the bounds meets the requirement" in err and "Ø5000" in err
    assert "the nearest, R=" in err and "misses" in err
    assert not out.exists()


@pytest.mark.parametrize("argv", [
    ["--diameter", "1130"],                                     # no height
    ["--diameter", "-5", "--height", "250"],
    ["--diameter", "1130", "--height", "250", "--bounds", "R=400:100"],
    ["--diameter", "1130", "--height", "250", "--bounds", "q=1:2"],
    ["--diameter", "1130", "--height", "250", "--criterion", "cost"],
    ["--diameter", "1130", "--height", "250", "--min-gci", "1.5"],
    ["--diameter", "1130", "--height", "250", "--joint-range=80:-60"],
    ["--diameter", "1130", "--height", "250", "--min-conditioning", "2"],
    ["--diameter", "1130", "--height", "250", "--samples", "0"],
    ["--diameter", "1130", "--height", "250", "--config", "/nonexistent.ini"],
])
def test_cli_bad_input_exits_2(argv, capsys):
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(["design", *argv]))
    assert exc.value.code == 2
    assert capsys.readouterr().err


def test_cli_limits_from_flags(tmp_path, capsys):
    js = tmp_path / "d.json"
    rc = main(["design", "--diameter", "800", "--height", "200", "--joint-range=-40:80",
               "--swing-limit", "30", "--min-conditioning", "0.1", "--bounds", "l1=200:700,l2=500:1500",
               "--json", str(js), *CLI_QUICK])
    assert rc == 0, capsys.readouterr()
    rep = json.loads(js.read_text())
    lim = rep["limits"]
    assert lim["joint_min_deg"] == [-40.0] * 3 and lim["joint_max_deg"] == [80.0] * 3
    assert lim["swing_limit_deg"] == 30.0 and lim["min_conditioning"] == 0.1
    geo = {k: rep["design"][f"{k}_mm"] for k in ("R", "r", "l1", "l2")}
    robot = dk.Delta(**geo)
    limits = WorkspaceLimits((-40.0,) * 3, (80.0,) * 3, 30.0, 10.0, 170.0, 0.1, (250.0,) * 3)
    c = rep["cylinder"]
    assert usable_here(robot, limits, cylinder_points(400.0, c["z_bottom_mm"], c["z_top_mm"])).all()
    assert 200.0 <= geo["l1"] <= 700.0 and 500.0 <= geo["l2"] <= 1500.0
