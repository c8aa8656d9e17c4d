"""The virtual robot's recording, read back from the .rrd file: the platform follows the
trace, the drawn arms keep the kinematics, the outputs and obstacles are there, and the
recording stays bounded (decimated by the sampler's thread)."""
import math
import os
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rerun")
from rerun.chunk import RrdReader  # noqa: E402

import deltakins as dk  # noqa: E402
from deltakins.cli import main  # noqa: E402
from deltakins.config import Ini  # noqa: E402
from deltakins.run import run_program  # noqa: E402
from support.rrd import column, entities  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
SIM = ROOT / "configs" / "sim.ini"
PROGRAM = ROOT / "gcode" / "pick_and_place.ngc"


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    out = tmp_path_factory.mktemp("virtual")
    rrd, trace = out / "pp.rrd", out / "pp.csv"
    s = run_program(PROGRAM, SIM, trace=str(trace), rrd=str(rrd))
    return s, entities(rrd), np.genfromtxt(trace, delimiter=",", names=True), rrd


def test_the_platform_track_is_the_trace(recording):
    s, e, rows, _ = recording
    times, positions = column(e["/robot/platform"], "Points3D:positions")
    t = np.array(times)
    p = np.array([v[0] for v in positions])
    period = Ini.read(SIM).number("DISPLAY", "SAMPLE_PERIOD") * 1e-9
    # one frame each display period, from the first to the end of the run (the HAL may
    # run a little past the program's end: the robot then stands at its last point)
    assert t[0] == pytest.approx(period) and t[-1] >= s.duration - period
    np.testing.assert_allclose(np.diff(t), period, atol=1e-9)
    # at the same times, the trace's tool point through FK of the feedback (lE = 0)
    k = np.minimum(np.searchsorted(rows["t"], t - 1e-9), len(rows) - 1)
    fb = np.stack([rows["fb_x"][k], rows["fb_y"][k], rows["fb_z"][k]], axis=1)
    during = t <= rows["t"][-1] + 1e-9
    assert np.abs(rows["t"][k] - t)[during].max() < 1e-6
    np.testing.assert_allclose(p, fb, atol=1e-3)  # rerun stores float32


def test_the_drawn_arms_keep_the_kinematics(recording):
    _, e, _, _ = recording
    robot = dk.Delta.from_ini(SIM)
    _, upper = column(e["/robot/arms/upper"], "LineStrips3D:strips")
    _, forearms = column(e["/robot/arms/forearm"], "LineStrips3D:strips")
    _, platform = column(e["/robot/platform"], "Points3D:positions")
    for k in range(0, len(upper), 97):  # sampled times
        arms = np.array(upper[k])       # (3 chains, 2 points, 3)
        loops = np.array(forearms[k])   # (3 chains, 5 points: rod, link, rod, link, back)
        np.testing.assert_allclose(np.linalg.norm(arms[:, 1] - arms[:, 0], axis=1), robot.l1, atol=2e-3)
        rods = np.stack([loops[:, 1] - loops[:, 0], loops[:, 2] - loops[:, 3]], axis=1)
        np.testing.assert_allclose(np.linalg.norm(rods, axis=2), robot.l2, atol=2e-3)
        np.testing.assert_allclose(rods[:, 0], rods[:, 1], atol=2e-3)  # the rods stay parallel
        # the elbow (the upper arm's end) is the middle of the elbow's cross link, and
        # it is where the kinematics puts it for the platform drawn at that time
        np.testing.assert_allclose((loops[:, 0] + loops[:, 3]) / 2, arms[:, 1], atol=2e-3)
        links = robot.links(np.array(platform[k]), robot.inverse(np.array(platform[k])))
        np.testing.assert_allclose(arms[:, 1], links.elbow[0], atol=5e-3)


def test_the_outputs_and_the_obstacles_are_there(recording):
    s, e, _, _ = recording
    times, texts = column(e["/events"], "TextLog:text")
    texts = [row[0] for row in texts]
    switched = [(t, text) for t, text in zip(times, texts) if text.startswith("vacuum")]
    # every M64/M65 of the program, at its time (to the display period)
    assert len(switched) == len(s.outputs) > 0
    period = Ini.read(SIM).number("DISPLAY", "SAMPLE_PERIOD") * 1e-9
    for (t, text), (t_out, _, on) in zip(switched, s.outputs):
        assert text == f"vacuum {'on' if on else 'off'}"
        assert t_out <= t + 1e-9 <= t_out + period + 1e-9
    _, colors = column(e["/robot/tool/tip"], "Points3D:colors")
    assert len({c[0] for c in colors}) == 2  # the tip shows both states
    assert {"/world/obstacles/OBSTACLE_0", "/world/obstacles/OBSTACLE_1"} <= set(e)
    _, boxes = column(e["/world/obstacles/OBSTACLE_0"], "Boxes3D:half_sizes")
    np.testing.assert_allclose(boxes[0][0], [700, 700, 35])
    _, lengths = column(e["/world/obstacles/OBSTACLE_1"], "Cylinders3D:lengths")
    assert lengths[0] == [600.0]
    for path in ("/plots/joints", "/plots/joint_velocity", "/plots/passive/swing", "/plots/passive/elbow",
                 "/plots/passive/limits", "/plots/tool_speed", "/plots/following_error", "/paths/programmed",
                 "/paths/executed", "/robot/base"):
        assert path in e


def test_the_plots_follow_the_trace(recording):
    _, e, rows, _ = recording
    times, joints = column(e["/plots/joints"], "Scalars:scalars")
    t = np.array(times)
    k = np.minimum(np.searchsorted(rows["t"], t - 1e-9), len(rows) - 1)
    j = np.array(joints)
    # the trace CSV has 6 decimals
    np.testing.assert_allclose(j[:, :3], np.stack([rows[f"fb_j{i}"][k] for i in range(3)], axis=1), atol=1e-6)
    np.testing.assert_allclose(j[:, 3], rows["a"][k], atol=1e-6)
    _, velocity = column(e["/plots/joint_velocity"], "Scalars:scalars")
    v = np.array(velocity)
    np.testing.assert_allclose(v[1:, :3], np.diff(j[:, :3], axis=0) / np.diff(t)[:, None],
                               rtol=1e-9, atol=1e-6)


def test_a_long_recording_stays_bounded(tmp_path):
    # a 3-minute program: frames at the display period, not at the servo period, and
    # the file grows with the simulated time, not faster
    long_ngc = tmp_path / "long3.ngc"
    body = "G1 X200 Y0 Z-1000 F6000\nG1 X-200 Y100 Z-1050\nG4 P5\nG1 X0 Y-150 Z-950\nG4 P5\n"
    long_ngc.write_text("G21 G90\nG0 X0 Y0 Z-1000\n" + body * 15 + "M2\n")
    rrd = tmp_path / "long.rrd"
    s = run_program(long_ngc, SIM, rrd=str(rrd))
    assert s.duration > 150
    e = entities(rrd)
    times, _ = column(e["/robot/platform"], "Points3D:positions")
    assert s.duration / 0.02 - 1 <= len(times) <= (s.duration + 0.1) / 0.02 + 1
    assert os.path.getsize(rrd) / s.duration < 40_000  # bytes per simulated second


def test_the_viewer_without_a_display_says_so_and_records(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    rrd = tmp_path / "v.rrd"
    prog = tmp_path / "short.ngc"
    prog.write_text("G21 G90\nG0 X0 Y0 Z-1000\nG1 X100 F6000\nM2\n")
    assert main(["run", str(prog), "--viewer", "--rrd", str(rrd)]) == 0
    err = capsys.readouterr().err
    assert "no display here" in err and f"recording to {rrd}" in err
    assert "/robot/platform" in entities(rrd)


def test_recording_needs_the_virtual_robot_in_the_hal(tmp_path, capsys):
    # sim.hal without its last line (the vrobot user component)
    hal_file = tmp_path / "bare.hal"
    hal_file.write_text("".join(line for line in (ROOT / "hal" / "sim.hal").read_text().splitlines(True)
                                if "deltakins.targets.virtual.vrobot" not in line))
    ini = tmp_path / "bare.ini"
    ini.write_text(SIM.read_text().replace("HALFILE = sim.hal", f"HALFILE = {hal_file}"))
    rrd = tmp_path / "x.rrd"
    program = str(ROOT / "gcode" / "standard_cycle.ngc")
    assert main(["run", program, "--config", str(ini), "--rrd", str(rrd)]) == 2
    assert "load no virtual robot" in capsys.readouterr().err
    assert not rrd.exists()


def test_the_stepper_machine_shows_where_the_steps_put_the_arms(tmp_path):
    rrd = tmp_path / "steps.rrd"
    s = run_program(ROOT / "gcode" / "standard_cycle.ngc", ROOT / "configs" / "parport.ini", rrd=str(rrd))
    times, joints = column(entities(rrd)["/plots/joints"], "Scalars:scalars")
    scale = 80.0
    counts = np.array(joints)[:, :3] * scale  # the drivers' counts: whole steps
    np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
    np.testing.assert_allclose(np.array(joints)[-1, :3], [j.position for j in s.joint_steps[:3]], atol=1e-9)


def test_the_recording_carries_its_blueprint(recording):
    *_, rrd = recording
    reader = RrdReader(str(rrd))
    (blueprint,) = reader.blueprints()
    paths = {c.entity_path for c in reader.stream(store=blueprint).to_chunks()}
    views = [p for p in paths if p.startswith("/view/") and p.count("/") == 2]
    assert len(views) == 7  # the 3D view, five plots, the event log


def test_the_jerk_limited_machine_plots_its_joints_jerk(tmp_path):
    """[TRAJ]PLANNER_TYPE = 1: /plots/joint_jerk (its own view in the blueprint), the
    third differences of the recorded samples: each an average of the servo samples'
    jerks between them, so within the joints' limit; not plotted on type 0."""
    ini = tmp_path / "jerk.ini"
    text = SIM.read_text().replace("[TRAJ]\n", "[TRAJ]\nPLANNER_TYPE = 1\nMAX_LINEAR_JERK = 1e6\n", 1)
    for j in range(4):
        text = text.replace(f"[JOINT_{j}]\n", f"[JOINT_{j}]\nMAX_JERK = 100000\n", 1)
    ini.write_text(text.replace("HALFILE = sim.hal", f"HALFILE = {ROOT / 'hal' / 'sim.hal'}"))
    rrd = tmp_path / "jerk.rrd"
    run_program(ROOT / "gcode" / "standard_cycle.ngc", ini, rrd=str(rrd))
    e = entities(rrd)
    times, jerk = column(e["/plots/joint_jerk"], "Scalars:scalars")
    _, joints = column(e["/plots/joints"], "Scalars:scalars")
    j, q, t = np.array(jerk), np.array(joints), np.array(times)
    spacing = np.median(np.diff(t))
    np.testing.assert_allclose(j[3:], np.diff(q, n=3, axis=0) / spacing ** 3, rtol=1e-9, atol=1e-3)
    assert np.abs(j).max() <= 100000 * (1 + 1e-6) and np.abs(j).max() > 1000
    reader = RrdReader(str(rrd))
    (blueprint,) = reader.blueprints()
    paths = {c.entity_path for c in reader.stream(store=blueprint).to_chunks()}
    assert len([p for p in paths if p.startswith("/view/") and p.count("/") == 2]) == 8


def test_the_trapezoidal_planner_plots_no_jerk(recording):
    _, e, _, _ = recording
    assert "/plots/joint_jerk" not in e


@pytest.mark.parametrize("removed", [False, True])
def test_the_viewer_the_check_and_the_workspace_read_the_same_passive_limits(tmp_path, removed):
    """[KINS] SWING_LIMIT, ELBOW_MIN, ELBOW_MAX as the check reads them, the workspace
    too, and the virtual robot: with the keys given, and with none (no limit, where the
    viewer used to flag 90 deg and [0, 180] that the check accepted)."""
    from deltakins.check import CheckConfig
    from deltakins.targets.virtual.recorder import Recorder
    from deltakins.workspace import WorkspaceLimits
    from support.hostile import config

    gone = {"KINS": {k: None for k in ("SWING_LIMIT", "ELBOW_MIN", "ELBOW_MAX")}} if removed else {}
    ini = config(tmp_path, gone)
    check, ws = CheckConfig.from_ini(ini), WorkspaceLimits.from_ini(ini)
    rec = Recorder(str(ini), rrd=str(tmp_path / "r.rrd"), say=lambda s: None)
    expected = (math.inf, -math.inf, math.inf) if removed else (35.0, 10.0, 170.0)
    assert (check.swing_limit, check.elbow_min, check.elbow_max) == expected
    assert (ws.swing_limit, ws.elbow_min, ws.elbow_max) == expected
    assert (rec.swing_limit, *rec.elbow_range) == expected


@pytest.mark.parametrize("shape", [(1, 2, 3), (7, 5, 3), (1362, 2, 3), (0, 5, 3)])
def test_the_strips_are_the_arrow_array_rerun_makes_of_them(tmp_path, shape):
    """The recorder hands rerun its strips as an Arrow array made at once: the very
    array rerun's own (strip by strip) conversion makes of the same points."""
    import rerun as rr

    from deltakins.targets.virtual.recorder import Recorder

    rec = Recorder(str(SIM), rrd=str(tmp_path / "r.rrd"))
    points = np.random.default_rng(shape[0]).normal(0, 500, shape)
    ours = rec._strips(points)
    theirs = rr.components.LineStrip3DBatch(points).pa_array
    assert ours.type == theirs.type and ours.equals(theirs)
    rec.close(aborted=None, t_end=0.0)
