"""deltakins check: every kind of violation found at its line, along the whole path
(an arc whose end points are reachable but whose middle is not), good programs pass."""
import subprocess
import sys

import numpy as np

from conftest import ROOT

from deltakins.check import CheckConfig, check_program
from deltakins.planner import Limits, limits_from_ini

SIM = (ROOT / "configs" / "sim.ini").read_text()
RELAXED = {"MIN_LIMIT = -60.0": "MIN_LIMIT = -90.0", "SWING_LIMIT = 35.0": "SWING_LIMIT = 60.0",
           "ELBOW_MAX = 170.0": "ELBOW_MAX = 179.0", "MIN_CONDITIONING = 0.05": "MIN_CONDITIONING = 0.0"}


def config(tmp_path, obstacles=False, **override):
    text = SIM if obstacles else SIM[:SIM.index("[OBSTACLE_0]")]
    for old, new in RELAXED.items():
        text = text.replace(old, new)
    for key, value in override.items():
        lines = [ln if not ln.startswith(f"{key} =") else f"{key} = {value}" for ln in text.splitlines()]
        text = "\n".join(lines)
    path = tmp_path / "m.ini"
    path.write_text(text)
    return path


def program(tmp_path, body):
    path = tmp_path / "p.ngc"
    path.write_text("G21 G90 G64\nG0 X0 Y0 Z-1000\n" + body + "\nM2\n")
    return path


def kinds(violations):
    return sorted({(v.line, v.kind.split("_")[0] if v.kind.startswith("joint") else v.kind)
                   for v in violations})


def test_good_programs_pass():
    for name in ("pick_and_place.ngc", "adept_cycle.ngc", "arcs.ngc", "calibration_poses.ngc"):
        assert check_program(ROOT / "gcode" / name, ROOT / "configs" / "sim.ini") == []


def test_an_arc_reachable_at_both_ends_but_not_in_the_middle(tmp_path):
    prog = program(tmp_path, "G1 X-600 Z-1200 F6000\nG18\nG2 X600 Z-1200 I600 K0\nG17")
    found = check_program(prog, config(tmp_path))
    assert {v.line for v in found} == {5}  # the end points (lines 3 and 5) are fine
    (out,) = [v for v in found if v.kind == "workspace"]
    assert "outside the workspace at (" in str(out) and str(out).startswith(f"{prog}:5: ")
    assert out.point[2] < -1700  # well down the arc
    from deltakins import Delta
    robot = Delta.from_ini(ROOT / "configs" / "sim.ini")
    robot.inverse([-600.0, 0.0, -1200.0]), robot.inverse([600.0, 0.0, -1200.0])  # reachable


def test_active_joint_limit(tmp_path):
    prog = program(tmp_path, "G1 Z-1700 F6000\nG1 Z-1000")
    found = check_program(prog, config(tmp_path, MIN_LIMIT=-60.0))
    # going down (line 3) and coming back up from there (line 4)
    assert {(v.line, v.kind) for v in found} == {(n, f"joint_limit_{j}") for n in (3, 4)
                                                 for j in range(3)}
    assert "beyond [JOINT_0]MIN_LIMIT = -60" in str(found[0])


def test_passive_limits(tmp_path):
    prog = program(tmp_path, "G1 X900 F6000\nG1 X0\nG1 Z-1745\nG1 Z-1000")
    found = check_program(prog, config(tmp_path, SWING_LIMIT=35.0, ELBOW_MAX=150.0))
    got = {(v.line, v.kind) for v in found}
    assert got == {(3, "swing"), (4, "swing"), (5, "elbow_max"), (6, "elbow_max")}


def test_singularity(tmp_path):
    prog = program(tmp_path, "G1 Z-1745 F6000")
    found = check_program(prog, config(tmp_path, MIN_CONDITIONING=0.15))
    assert [(v.line, v.kind) for v in found] == [(3, "singularity")]
    assert "too close to a singularity" in str(found[0])


def test_collisions_with_the_table_and_the_post(tmp_path):
    prog = program(tmp_path, "G1 Z-1240 F6000\nG0 Z-1000\nG0 X520 Y-520 Z-1000\nG0 X0 Y0")
    found = check_program(prog, config(tmp_path, obstacles=True))
    got = {(v.line, v.kind) for v in found}
    assert (3, "collision OBSTACLE_0") in got
    table = next(v for v in found if v.line == 3)
    assert "the tool, forearm 0, forearm 1 and forearm 2 collide with [OBSTACLE_0]" in str(table)
    assert any(line == 5 and kind.endswith("OBSTACLE_1") for line, kind in got)
    assert not any(line == 2 for line, _ in got)
    assert (4, "collision OBSTACLE_0") in got  # it starts down there


def test_joint_speed_and_acceleration_of_the_planned_trajectory(tmp_path):
    """The planner keeps to the limits; planned with twice the machine's limits, the
    trajectory is caught at the lines where it is too fast."""
    cfg = CheckConfig.from_ini(config(tmp_path))
    machine = limits_from_ini(cfg.ini)
    doubled = Limits([2 * v for v in machine.joint_velocity], [2 * a for a in machine.joint_acceleration],
                     2 * machine.linear_velocity, 2 * machine.linear_acceleration)
    prog = program(tmp_path, "G1 X-300 Y-300 Z-1100 F60000\nG4 P0.1\nG1 X300 Y300 Z-900\nG4 P0.1")
    found = check_program(prog, cfg, planner_limits=doubled)
    got = {(v.line, v.kind.split("_")[0]) for v in found}
    assert (3, "velocity") in got or (3, "acceleration") in got
    assert (5, "velocity") in got or (5, "acceleration") in got
    assert check_program(prog, cfg) == []  # planned with the machine's own limits: fine


def test_command_line_exit_codes(tmp_path):
    def run(*args):
        return subprocess.run([sys.executable, "-m", "deltakins", "check", *args],
                              capture_output=True, text=True, cwd=ROOT)
    ok = run("gcode/adept_cycle.ngc")
    assert ok.returncode == 0 and ok.stdout.strip().endswith(": ok")
    bad = program(tmp_path, "G1 Z-1240 F6000")
    proc = run(str(bad), "--config", "configs/sim.ini")
    assert proc.returncode == 1 and f"{bad}:3: the tool, forearm 0" in proc.stdout
    assert all(line.startswith(f"{bad}:3: ") for line in proc.stdout.splitlines())
    broken = tmp_path / "broken.ngc"
    broken.write_text("G21\nG1 X1 X2\nM2\n")
    proc = run(str(broken))
    assert proc.returncode == 2 and proc.stderr.startswith(f"{broken}:2: ")
    proc = run("gcode/adept_cycle.ngc", "--config", str(tmp_path / "none.ini"))
    assert proc.returncode == 2 and "cannot read" in proc.stderr


def test_the_failing_example_fails_where_it_says():
    found = check_program(ROOT / "gcode" / "check_fails.ngc", ROOT / "configs" / "sim.ini")
    by_line = {}
    for v in found:
        by_line.setdefault(v.line, set()).add(v.kind)
    assert "workspace" in by_line[8]
    assert "collision OBSTACLE_0" in by_line[10]
    assert "joint_limit_0" in by_line[12]
    assert not ({7, 9} & set(by_line))  # the moves to the start points are fine


def test_preview_draws_the_path_and_marks_the_violations(tmp_path):
    import pytest
    pytest.importorskip("matplotlib")
    from deltakins.preview import preview
    out = tmp_path / "p.png"
    result = preview(ROOT / "gcode" / "adept_cycle.ngc", ROOT / "configs" / "sim.ini", out)
    assert out.stat().st_size > 10_000 and result["violations"] == []
    assert 5.0 < result["duration"] < 20.0
    result = preview(ROOT / "gcode" / "check_fails.ngc", ROOT / "configs" / "sim.ini", out)
    assert len(result["violations"]) >= 3 and result["duration"] != result["duration"]  # NaN


def test_a_link_through_a_thin_obstacle_is_caught_whatever_its_length():
    """The segments are tested whole: a 10 mm plate crossed by a long link between two
    of any fixed number of sample points is still a collision."""
    from deltakins.check import Obstacle
    plate = Obstacle("plate", "box", np.array([-500.0, -500.0, -5.0]), np.array([500.0, 500.0, 5.0]))
    post = Obstacle("post", "cylinder", np.array([0.0, 0.0, -100.0]), np.array([3.0, 0.0, 100.0]))
    # through it, stopping 1 mm short, beside it, wholly inside it
    a = np.array([[0.0, 0.0, -2000.0], [10.0, 10.0, -2000.0], [600.0, 0.0, -1.0], [0.0, 0.0, -2.0]])
    b = np.array([[0.0, 0.0, 1999.0], [10.0, 10.0, -6.0], [800.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    assert plate.hits(a, b, 0.0).tolist() == [True, False, False, True]
    assert plate.hits(a, b, 1.5).tolist() == [True, True, False, True]  # 1 mm short, 1.5 of margin
    # the post: crossed at its axis, passed 4 mm beside it, above it, inside it
    c = np.array([[-50.0, 0.0, 0.0], [-50.0, 4.0, 0.0], [-50.0, 0.0, 150.0], [1.0, 0.0, -90.0]])
    d = np.array([[50.0, 0.0, 0.0], [50.0, 4.0, 0.0], [50.0, 0.0, 150.0], [1.0, 0.0, 90.0]])
    assert post.hits(c, d, 0.0).tolist() == [True, False, False, True]
    assert post.hits(c, d, 1.5).tolist() == [True, True, False, True]


def test_exact_segments_agree_with_dense_sampling():
    from deltakins.check import Obstacle
    rng = np.random.default_rng(7)
    box = Obstacle("box", "box", np.array([-100.0, -60.0, -30.0]), np.array([80.0, 90.0, 20.0]))
    cyl = Obstacle("cyl", "cylinder", np.array([20.0, -10.0, -50.0]), np.array([40.0, 0.0, 70.0]))
    a = rng.uniform(-250, 250, (3000, 3))
    b = rng.uniform(-250, 250, (3000, 3))
    f = np.linspace(0.0, 1.0, 4001)[None, :, None]
    samples = a[:, None] + f * (b - a)[:, None]
    for ob in (box, cyl):
        exact = ob.hits(a, b, 5.0)
        dense = ob.inside(samples, 5.0).any(axis=1)
        assert np.all(exact >= dense)                 # never misses what the samples see
        assert (exact != dense).sum() <= 3            # and only grazing segments differ
        assert 300 < exact.sum() < 2900
