"""Hostile input to the kinematics API and to the analysis commands (workspace, design,
calibrate, simulate-measurements): every case gives a clear error or a correct answer,
in bounded time and memory, never a crash, a traceback or a lost file."""
import mmap
import os
import resource
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from support import ROOT

import deltakins as dk
from deltakins import _parallel, limits
from deltakins.kinematics import lib

SIM = ROOT / "configs" / "sim.ini"
MEMORY = 3 << 30  # bytes of address space a command may have
TIMEOUT = 60.0


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY, MEMORY))


def cli(*args, cwd=None, patch="", timeout=TIMEOUT):
    """``deltakins ARGS`` in a subprocess under an address-space limit, with ``patch``
    (Python, e.g. smaller limits) run first; a timeout is a failure, not a hang.
    Asserts that no traceback reached stderr."""
    code = ("import sys\n" + patch + "\nfrom deltakins.cli import main\n"
            "sys.exit(main(sys.argv[1:]))")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True,
                          text=True, cwd=cwd or ROOT, timeout=timeout, preexec_fn=_limit_memory,
                          env=env)
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc


# -- out= ---------------------------------------------------------------------------------

POINTS = np.array([[0.0, 0.0, -900.0], [100.0, -50.0, -1000.0], [0.0, 0.0, -5000.0]])


def _read_only():
    a = np.zeros((3, 3))
    a.flags.writeable = False
    return a


BAD_OUTS = {
    "read-only array": (_read_only, "read-only"),
    "bytes": (lambda: bytes(72), "not bytes"),
    "bytearray": (lambda: bytearray(72), "not bytearray"),
    "memoryview": (lambda: memoryview(bytearray(72)), "not memoryview"),
    "list": (lambda: [[0.0] * 3] * 3, "not list"),
    "float32": (lambda: np.zeros((3, 3), np.float32), "dtype is float32"),
    "big-endian": (lambda: np.zeros((3, 3), ">f8"), "dtype is >f8"),
    "int": (lambda: np.zeros((3, 3), np.int64), "dtype is int64"),
    "wrong shape": (lambda: np.zeros((3, 4)), "shape is (3, 4)"),
    "flat": (lambda: np.zeros(9), "shape is (9,)"),
    "0-d": (lambda: np.array(0.0), "shape is ()"),
    "Fortran order": (lambda: np.asfortranarray(np.zeros((3, 3))), "not C-contiguous"),
    "strided view": (lambda: np.zeros((6, 3))[::2], "not C-contiguous"),
    "matrix": (lambda: np.asmatrix(np.zeros((3, 3))), "not matrix"),
    "False": (lambda: False, "not bool"),
}


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")  # np.matrix
@pytest.mark.parametrize("name", list(BAD_OUTS))
@pytest.mark.parametrize("method", ["inverse", "forward"])
def test_out_that_cannot_take_the_result_is_a_value_error(name, method):
    make, why = BAD_OUTS[name]
    out = make()
    before = bytes(out) if isinstance(out, (bytes, bytearray, memoryview)) else None
    values = POINTS if method == "inverse" else np.array([[20.0, 20.0, 20.0]] * 3)
    with pytest.raises(ValueError, match="out must be a writeable C-contiguous float64") as info:
        getattr(dk.Delta(), method)(values, out=out)
    assert why in str(info.value)
    if before is not None:
        assert bytes(out) == before  # nothing was written into it


def test_read_only_memory_map_is_refused_not_a_crash(tmp_path):
    """A read-only mmap'd buffer: the C core writing there was a segfault.  In a
    subprocess, so that a regression is a failure, not a dead test run."""
    path = tmp_path / "buffer.bin"
    path.write_bytes(b"\x00" * 72)
    code = f"""
import mmap, numpy as np, deltakins as dk
f = open({str(path)!r}, "rb")
m = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
out = np.frombuffer(m, dtype=np.float64).reshape(3, 3)
for memmap in (out, np.memmap({str(path)!r}, dtype=np.float64, mode="r", shape=(3, 3))):
    try:
        dk.Delta().inverse([[0.0, 0.0, -900.0]] * 3, out=memmap)
    except ValueError as exc:
        print("refused:", exc)
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.count("refused:") == 2 and proc.stdout.count("it is read-only") == 2
    assert path.read_bytes() == b"\x00" * 72


def test_a_writeable_memory_map_is_a_fine_out(tmp_path):
    path = tmp_path / "buffer.bin"
    path.write_bytes(b"\x00" * 72)
    out = np.memmap(path, dtype=np.float64, mode="r+", shape=(3, 3))
    robot = dk.Delta()
    assert robot.inverse(POINTS, out=out) is out
    out.flush()
    np.testing.assert_array_equal(np.fromfile(path).reshape(3, 3), robot.inverse(POINTS))


def test_out_overlapping_the_input_other_than_in_place_is_refused():
    robot = dk.Delta()
    work = np.zeros((4, 3))
    work[:3] = POINTS
    snapshot = work.copy()
    with pytest.raises(ValueError, match="does not overlap the input"):
        robot.inverse(work[:3], out=work[1:])   # shifted by one row
    with pytest.raises(ValueError, match="does not overlap the input"):
        robot.inverse(work[1:], out=work[:3])
    flat = work.reshape(-1)
    with pytest.raises(ValueError, match="does not overlap the input"):
        robot.forward(flat[1:10].reshape(3, 3), out=flat[:9].reshape(3, 3))
    np.testing.assert_array_equal(work, snapshot)  # the input is untouched


@pytest.mark.parametrize("columns", [3, 4])
def test_in_place_equals_out_of_place(columns, rng):
    robot = dk.Delta()
    pts = rng.uniform([-400, -400, -1300, -90], [400, 400, -800, 90], (5000, 4))[:, :columns]
    pts[::7] = [0.0, 0.0, -5000.0, 1.0][:columns]  # unreachable rows too
    expect = robot.inverse(pts)
    work = pts.copy()
    assert robot.inverse(work, out=work) is work
    np.testing.assert_array_equal(work, expect)
    joints = expect.copy()
    back = robot.forward(joints)
    assert robot.forward(joints, out=joints) is joints
    np.testing.assert_array_equal(joints, back)


def test_in_place_single_point_error_names_the_input():
    robot = dk.Delta()
    p = np.array([0.0, 0.0, -900.0, np.nan])
    with pytest.raises(ValueError, match=r"input \(0, 0, -900, nan\) is not finite"):
        robot.inverse(p, out=p)


# -- many Python threads at once ------------------------------------------------------------

def test_many_threads_with_changing_thread_counts_are_bit_identical(rng):
    """12 Python threads, each big batches with 8 pool threads on this machine's cores,
    4 of them changing set_num_threads meanwhile: no error (was "cannot schedule new
    futures after shutdown" in half the calls), every result bit for bit the
    single-threaded one, in bounded time."""
    robot = dk.Delta()
    n = 3 * _parallel.MIN_ROWS_PER_THREAD + 11
    pts = rng.uniform([-400, -400, -1300], [400, 400, -800], (n, 3))
    pts[::1000] = np.nan
    before = dk.get_num_threads()
    dk.set_num_threads(1)
    expect_inv = robot.inverse(pts)
    expect_fwd = robot.forward(expect_inv[: n // 2])
    expect_sing = robot.singularity(pts[: n // 2]).cond
    dk.set_num_threads(8)
    errors, wrong = [], []

    def hammer(k):
        try:
            for i in range(4):
                if k % 3 == 0:
                    dk.set_num_threads(1 + (k + i) % 8)
                if not np.array_equal(robot.inverse(pts), expect_inv, equal_nan=True):
                    wrong.append(("inverse", k))
                if not np.array_equal(robot.forward(expect_inv[: n // 2]), expect_fwd, equal_nan=True):
                    wrong.append(("forward", k))
                if not np.array_equal(robot.singularity(pts[: n // 2]).cond, expect_sing, equal_nan=True):
                    wrong.append(("singularity", k))
        except Exception as exc:  # noqa: BLE001 - every failure is reported
            errors.append(repr(exc))

    threads = [threading.Thread(target=hammer, args=(k,), daemon=True) for k in range(12)]
    t0 = time.monotonic()
    try:
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=max(1.0, 120.0 - (time.monotonic() - t0)))
        assert not any(t.is_alive() for t in threads), "threads still running: a hang"
    finally:
        dk.set_num_threads(before)
    assert errors == [] and wrong == []


def test_an_interrupt_while_waiting_lets_every_worker_finish_first():
    """SIGINT (or SIGTERM's exception) in the calling thread while the pool works: the
    call raises only when no range is running any more, every one begun run to its
    end, none begun later (the workers write into the caller's arrays: unwound early,
    they were freed under the C code, a segfault when deltakins workspace was stopped
    by SIGTERM).  The interrupt comes from the first worker as it starts, whatever the
    machine's load: while the calling thread still hands the other ranges over, or
    works on its own."""
    import signal
    begun, ended = [], []
    main = threading.main_thread().ident
    sent = threading.Event()

    def call(lo, hi):
        begun.append(lo)
        if lo and not sent.is_set():
            sent.set()
            signal.pthread_kill(main, signal.SIGINT)
        time.sleep(0.3 if lo else 0.0)
        ended.append(lo)
        return hi - lo

    before = dk.get_num_threads()
    dk.set_num_threads(4)
    # Python's own SIGINT handler, whatever the suite was started from (a shell's
    # background job has SIGINT ignored)
    handler = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        for _ in range(3):
            begun.clear(), ended.clear(), sent.clear()
            with pytest.raises(KeyboardInterrupt):
                _parallel.run_split(4 * _parallel.MIN_ROWS_PER_THREAD, call)
            assert sent.is_set() and sorted(begun) == sorted(ended)  # none still running
            time.sleep(0.5)
            assert sorted(begun) == sorted(ended)  # and none begun since
        assert _parallel.run_split(4 * _parallel.MIN_ROWS_PER_THREAD,
                                   lambda lo, hi: hi - lo) == 4 * _parallel.MIN_ROWS_PER_THREAD
    finally:
        signal.signal(signal.SIGINT, handler)
        dk.set_num_threads(before)


def test_set_num_threads_refuses_nonsense():
    before = dk.get_num_threads()
    for bad in (0, -1, True, 2.0, "4", limits.MAX_KINEMATICS_THREADS + 1, 10**30):
        with pytest.raises(ValueError, match="number of threads"):
            dk.set_num_threads(bad)
    assert dk.get_num_threads() == before


# -- the 4th column follows the finiteness rule of x, y, z ----------------------------------

@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_fourth_column_makes_the_row_a_fault(bad):
    robot = dk.Delta()
    pts = np.array([[0.0, 0.0, -900.0, 10.0], [0.0, 0.0, -900.0, bad], [50.0, 0.0, -950.0, -5.0]])
    snapshot = pts.copy()
    theta = robot.inverse(pts)
    assert np.isnan(theta[1]).all() and np.isfinite(theta[[0, 2]]).all()
    assert theta[0, 3] == 10.0 and theta[2, 3] == -5.0
    theta_s, status = robot.inverse_status(pts)
    assert list(status) == [0, lib.DK_NONFINITE, 0]
    np.testing.assert_array_equal(theta_s, theta)
    joints = np.array([[20.0, 20.0, 20.0, 1.0], [20.0, 20.0, 20.0, bad]])
    xyz, status = robot.forward_status(joints)
    assert list(status) == [0, lib.DK_NONFINITE] and np.isnan(xyz[1]).all()
    np.testing.assert_array_equal(robot.forward(joints), xyz)
    # the analyses of tool points: NaN on that row as for a NaN x
    x_nan = pts.copy()
    x_nan[1] = [np.nan, 0.0, -900.0, 0.0]
    for name in ("jacobian", "condition_number"):
        a, b = getattr(robot, name)(pts), getattr(robot, name)(x_nan)
        np.testing.assert_array_equal(a, b)
        assert np.isnan(a[1]).all() and np.isfinite(a[[0, 2]]).all()
    for a, b in zip(robot.passive_angles(pts), robot.passive_angles(x_nan)):
        np.testing.assert_array_equal(a, b)
    assert robot.singularity(pts).kind[1] == -1
    links = robot.links(pts)
    assert np.isnan(links.elbow[1]).all() and np.isnan(links.joint[1]).all()
    assert np.isfinite(links.joint[0]).all()
    np.testing.assert_array_equal(pts, snapshot)  # the input is never written to


@pytest.mark.parametrize("bad", [np.nan, np.inf])
@pytest.mark.parametrize("method", ["inverse", "forward", "jacobian", "jacobians", "singularity",
                                    "condition_number", "passive_angles", "links"])
def test_one_point_non_finite_anywhere_raises_not_finite(method, bad):
    """The same exception and wording for a bad 4th value as for a bad x."""
    robot = dk.Delta()
    base = [20.0, 20.0, 20.0] if method == "forward" else [0.0, 0.0, -900.0]
    for where in (0, 3):
        value = base + [5.0]
        value[where] = bad
        for form in (value, np.array(value), tuple(value)):
            with pytest.raises(ValueError) as info:
                getattr(robot, method)(form)
            text = str(info.value)
            assert type(info.value) is ValueError and "is not finite" in text, text
            assert "workspace" not in text and "chain" not in text


def test_links_with_non_finite_joints_or_points():
    """Given joints, the elbows come from them and the platform joints from the points:
    a non-finite value (a 4th one too) makes NaN the part that depends on it."""
    robot = dk.Delta()
    pts = np.array([[0.0, 0.0, -900.0, 0.0]] * 3)
    joints = robot.inverse(pts)
    joints[1, 2] = np.inf
    pts[2, 3] = np.nan
    links = robot.links(pts, joints)
    assert np.isnan(links.elbow[1]).all() and np.isfinite(links.joint[1]).all()
    assert np.isfinite(links.elbow[2]).all() and np.isnan(links.joint[2]).all()
    expect = robot.links(pts[0])
    np.testing.assert_array_equal(links.elbow[0], expect.elbow)
    np.testing.assert_array_equal(links.joint[1], expect.joint)
    np.testing.assert_array_equal(links.elbow[2], expect.elbow)
    with pytest.raises(ValueError, match="shape of points"):
        robot.links(pts, joints[:1])


# -- every public method, every kind of bad value -------------------------------------------

POINT_METHODS = ["inverse", "inverse_status", "jacobian", "jacobians", "singularity",
                 "condition_number", "passive_angles", "links"]
JOINT_METHODS = ["forward", "forward_status"]


def _call(robot, method, value):
    return getattr(robot, method)(value)


@pytest.mark.parametrize("method", POINT_METHODS + JOINT_METHODS)
@pytest.mark.parametrize("value", [
    "abc", "0 0 -900", b"\x00\x00\x00", ["0", "0", "-900"], [1j, 0.0, -900.0], [None, 0.0, 0.0],
    [10**400, 0, 0], np.array([0, 0, -900], dtype=object).astype(str), [[1, 2, 3], [4, 5]],
    np.array(["2020-01-01"] * 3, dtype="M8[D]"), {"x": 1},
], ids=["str", "str3", "bytes", "strings", "complex", "None", "huge-int", "str-array",
        "ragged", "dates", "dict"])
def test_what_is_not_numbers_is_a_value_error(method, value):
    with pytest.raises(ValueError, match="numbers|last axis"):
        _call(dk.Delta(), method, value)


@pytest.mark.parametrize("method", POINT_METHODS + JOINT_METHODS)
def test_object_arrays_of_numbers_are_numbers(method):
    robot = dk.Delta()
    value = [20.0, 20.0, 20.0] if method in JOINT_METHODS else [10.0, -20.0, -900.0]
    obj = np.array([value, value], dtype=object)
    a, b = _call(robot, method, obj), _call(robot, method, np.array([value, value]))
    for x, y in zip(a if isinstance(a, tuple) else [a], b if isinstance(b, tuple) else [b]):
        np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("method", POINT_METHODS + JOINT_METHODS)
def test_empty_and_zero_dimensional(method):
    robot = dk.Delta()
    for cols in range(3, 10):
        res = _call(robot, method, np.zeros((0, cols)))
        for arr in res if isinstance(res, tuple) else [res]:
            assert arr.shape[:1] == (0,) or arr.shape == (3, 3)  # (links.base is (3, 3))
    for bad in (np.array(5.0), np.zeros((0,)), np.zeros((3, 0)), np.zeros((2, 10)),
                np.zeros((2, 2)), 7):
        with pytest.raises(ValueError, match="last axis"):
            _call(robot, method, bad)


@pytest.mark.parametrize("method", POINT_METHODS + JOINT_METHODS)
def test_negative_zero_is_zero(method):
    robot = dk.Delta()
    value = [0.0, 0.0, 30.0] if method in JOINT_METHODS else [0.0, 0.0, -900.0]
    neg = [-0.0, -0.0, value[2]]
    a, b = _call(robot, method, neg), _call(robot, method, value)
    for x, y in zip(a if isinstance(a, tuple) else [a], b if isinstance(b, tuple) else [b]):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12)


@pytest.mark.parametrize("method", POINT_METHODS)
def test_huge_points_are_outside_the_workspace(method):
    robot = dk.Delta()
    for p in ([1e300, 0.0, 0.0], [0.0, -1e300, -900.0], [1e76, 1e76, 1e76], [1.7e308, 0, 0]):
        if method == "inverse_status":
            theta, status = robot.inverse_status(p)
            assert status == lib.DK_OUT_OF_RANGE and np.isnan(theta).all()
            continue
        with pytest.raises(dk.WorkspaceError, match=r"outside the workspace: beyond 1e75 mm") as info:
            _call(robot, method, p)
        assert info.value.chains == (0, 1, 2)
    batch = _call(robot, method, np.array([[1e300, 0.0, 0.0], [0.0, 0.0, -900.0]]))
    first = batch if not isinstance(batch, tuple) else batch.elbow if method == "links" else batch[0]
    assert np.isnan(first[0]).all() and np.isfinite(first[1]).all()


def test_huge_joint_angles_are_out_of_range_or_exact():
    robot = dk.Delta()
    with pytest.raises(dk.WorkspaceError, match=r"joint angles \(1e\+20, 0, 0\) deg are out of range"):
        robot.forward([1e20, 0.0, 0.0])
    # within 1e15 deg the exact angle is used: 1e15 mod 360 = 280 deg
    np.testing.assert_allclose(robot.forward([1e15, 1e15, 1e15]), robot.forward([280.0] * 3),
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("args, status, text", [
    (["fk", "1e20", "0", "0"], 1, "deltakins fk: joint angles (1e+20, 0, 0) deg are out of range"),
    (["fk", "1e300", "1e300", "0"], 1, "are out of range"),
    (["ik", "1e300", "0", "0"], 1, "deltakins ik: point (1e+300, 0, 0) mm is outside the workspace"),
    (["ik", "0", "0", "1e20"], 1, "chains 0, 1, 2 cannot reach it"),
    (["ik", "nan", "0", "0"], 2, "not finite"),
    (["fk", "0", "inf", "0"], 2, "not finite"),
])
def test_ik_fk_with_huge_values_exit_cleanly(args, status, text):
    proc = cli(*args)
    assert proc.returncode == status and text in proc.stderr and proc.stdout == ""


def test_keyword_arguments_are_checked():
    robot = dk.Delta()
    for kw in ({"elbow": "up"}, {"elbow": None}, {"elbow": ["out"]}):
        with pytest.raises(ValueError, match="elbow must be one of"):
            robot.inverse([0.0, 0.0, -900.0], **kw)
    for tol in (np.nan, -1e-3, 1.0, "a", None):
        with pytest.raises(ValueError, match="tol must be"):
            robot.singularity([0.0, 0.0, -900.0], tol=tol)
    for kw in ({"R": "abc"}, {"l1": None}, {"l2": [1.0]}, {"lE": 1j}):
        with pytest.raises(ValueError, match="must be a number"):
            dk.Delta(**kw)
    for kw in ({"R": np.nan}, {"l2": np.inf}, {"l1": -1.0}, {"l1": 1e300}):
        with pytest.raises(ValueError, match="bad geometry"):
            dk.Delta(**kw)
    from dataclasses import replace
    for bad, text in (("abc", "chain 1 l2 must be a number"), (None, "chain 1 l2 must be a number"),
                      (np.nan, "bad geometry"), (-5.0, "bad geometry")):
        chains = list(robot.chains)
        chains[1] = replace(chains[1], l2=bad)
        for make in (dk.Delta.exact, robot.with_chains):
            with pytest.raises(ValueError, match=text):
                make(chains)


# -- the commands: helpers --------------------------------------------------------------------

def run_main(argv, capsys, **changes):
    """``deltakins ARGV`` in this process, with ``changes`` to the parsed arguments (what
    another parser might hand the command: NaN, a negative number); (status, out, err)."""
    from deltakins.cli import build_parser, main

    if changes:
        args = build_parser().parse_args([str(a) for a in argv])
        for key, value in changes.items():
            setattr(args, key, value)
        status = args.func(args)
    else:
        status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return status, out, err


@pytest.fixture
def config(tmp_path):
    """A copy of the shipped config (the commands must never write over it)."""
    path = tmp_path / "machine.ini"
    path.write_bytes(SIM.read_bytes())
    return path


def leftovers(folder):
    """Temporary outputs left behind (there must be none)."""
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".part"))


# -- workspace ----------------------------------------------------------------------------------

def test_workspace_huge_grid_is_refused_before_allocating(config):
    t0 = time.monotonic()
    proc = cli("workspace", "--config", config, "--resolution", "1e-3")
    assert proc.returncode == 2 and time.monotonic() - t0 < 30
    assert "deltakins workspace: --resolution 0.001: the scan at 0.001 mm" in proc.stderr
    assert f"more than the {limits.MAX_WORKSPACE_POINTS:,} a scan may have" in proc.stderr
    assert "4,499,720,334,005,040,001 points" in proc.stderr  # 1920001 x 1860001 x 1260001


def test_workspace_grid_limit_is_the_one_in_limits(config):
    proc = cli("workspace", "--config", config, "--resolution", "20",
               patch="import deltakins.limits as L; L.MAX_WORKSPACE_POINTS = 100_000")
    assert proc.returncode == 2
    assert "703,869 points (101 x 101 x 69), more than the 100,000" in proc.stderr


@pytest.mark.parametrize("value, text", [
    (1e300, "a resolution of 1e+300 mm is coarser than a tenth of the robot's arms"),
    (200.0, "at most 176.8 mm"),
    (float("nan"), "--resolution nan: must be a positive number"),
    (-5.0, "--resolution -5.0: must be a positive number"),
])
def test_workspace_resolution_out_of_range(config, capsys, value, text):
    status, _, err = run_main(["workspace", "--config", config], capsys, resolution=value)
    assert status == 2 and text in err


def test_workspace_huge_height_is_no_cylinder(config, capsys):
    status, _, err = run_main(["workspace", "--config", config, "--resolution", "20", "--coarse",
                               "--height", "1e300"], capsys)
    assert status == 1
    assert "no usable disc on the z axis 1e+300 mm tall: the usable workspace spans z" in err
    status, _, err = run_main(["workspace", "--config", config, "--resolution", "20"], capsys,
                              height=float("inf"))
    assert status == 2 and "--height inf: must be a positive number" in err


def test_workspace_outputs_never_over_the_config_or_each_other(config, tmp_path, capsys):
    original = config.read_bytes()
    link = tmp_path / "link.ini"
    link.symlink_to(config)
    for argv, text in (
            (["--json", config], f"--json {config} is an input of this run"),
            (["--json", link], f"--json {link} is an input of this run"),
            (["--rrd", config], "is an input of this run"),
            (["--json", tmp_path / "a.out", "--png", tmp_path / "a.out"],
             "--png " + str(tmp_path / "a.out") + " is also the --json"),
            (["--json", tmp_path], "is a folder")):
        status, _, err = run_main(["workspace", "--config", config, "--resolution", "20", *argv],
                                  capsys)
        assert status == 2 and text in err
    assert config.read_bytes() == original and not (tmp_path / "a.out").exists()
    assert leftovers(tmp_path) == []


def test_workspace_json_is_complete_or_the_old_one(config, tmp_path, capsys):
    import json
    out = tmp_path / "ws.json"
    out.write_text("previous report\n")
    status, _, _ = run_main(["workspace", "--config", config, "--resolution", "1e-3", "--json", out],
                            capsys)
    assert status == 2 and out.read_text() == "previous report\n"   # refused: kept
    status, _, _ = run_main(["workspace", "--config", config, "--resolution", "25", "--coarse",
                             "--json", out], capsys)
    assert status == 0 and json.loads(out.read_text())["grid"]["resolution_mm"] == 25.0
    assert leftovers(tmp_path) == []


def test_workspace_killed_leaves_the_old_json_or_a_complete_one(config, tmp_path):
    import json
    import signal
    out = tmp_path / "ws.json"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    for delay in (0.5, 1.5, 3.0):
        out.write_text("previous\n")
        proc = subprocess.Popen([sys.executable, "-m", "deltakins", "workspace", "--config", str(config),
                                 "--resolution", "8", "--json", str(out)], cwd=ROOT, env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                                preexec_fn=_limit_memory)
        time.sleep(delay)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=TIMEOUT)
        # (-15: killed before deltakins had started, as any program would be)
        assert proc.returncode in (0, 143, -signal.SIGTERM) and "Traceback" not in err, err
        text = out.read_text()
        # the old file, or (no interrupt; or one that came once the command had put its
        # output in place, and says so) the new one whole
        written = proc.returncode == 0 or f"{out} written (complete" in err
        assert text == "previous\n" if not written else json.loads(text)["grid"]
        if proc.returncode == 143 and not written:
            assert f"{out} kept as it was" in err
        assert leftovers(tmp_path) == []


# -- design -------------------------------------------------------------------------------------

QUICK = ["--samples", "4", "--starts", "1", "--local-evals", "5", "--resolution", "20"]


def test_design_a_cylinder_no_robot_can_hold_exits_1_at_once(config):
    t0 = time.monotonic()
    proc = cli("design", "--config", config, "--diameter", "1e9", "--height", "100", *QUICK)
    assert proc.returncode == 1 and time.monotonic() - t0 < 30
    assert ("no geometry within the bounds meets the requirement, a Ø1e+09 x 100 mm cylinder "
            "(z free): a usable disc's radius is at most l1 + l2, and the bounds allow l1 + l2 "
            "<= 3536 mm") in proc.stderr
    proc = cli("design", "--config", config, "--diameter", "400", "--height", "1e300", *QUICK)
    assert proc.returncode == 1 and "at most 2 (l1 + l2) tall" in proc.stderr


@pytest.mark.parametrize("argv, changes, text", [
    (["--height", "1e-6"], {}, "too small to search for: the height at least 3.536 mm"),
    (["--bounds", "R=nan:1"], {}, "bounds R=nan:1: need finite lo <= hi"),
    (["--bounds", "l1=inf:1"], {}, "bounds l1=inf:1: need finite lo <= hi"),
    (["--bounds", "l1=900:200"], {}, "bounds l1=900:200: need finite lo <= hi"),
    (["--bounds", "l1=1:1e300"], {}, "too small to search for"),
    (["--samples", "0"], {}, "--samples 0 is not within 1..65536"),
    (["--samples", "-1"], {}, "--samples -1 is not within"),
    (["--samples", "100000000000"], {}, "--samples 100000000000 is not within 1..65536"),
    (["--starts", "-1"], {}, "--starts -1 is not within 1..32"),
    (["--starts", "1000000"], {}, "--starts 1000000 is not within"),
    (["--local-evals", "1000000000000"], {}, "--local-evals 1000000000000 is not within 1..1000"),
    (["--local-evals", "-5"], {}, "--local-evals -5 is not within"),
    (["--seed", "-1"], {}, "--seed -1: must be 0 or more"),
    ([], {"samples": 2.5}, "--samples must be a whole number"),
    ([], {"resolution": float("nan")}, "--resolution nan must be a positive number"),
    ([], {"diameter": float("nan")}, "diameter must be a positive number"),
    ([], {"height": -1.0}, "height must be a positive number"),
    ([], {"z_top": float("inf")}, "z_top must be finite"),
])
def test_design_bad_input_exits_2(config, capsys, argv, changes, text):
    base = {"--diameter": "400", "--height": "100"}
    flags = [v for k, val in base.items() if k not in argv for v in (k, val)]
    status, _, err = run_main(["design", "--config", config, *flags, *QUICK, *argv], capsys,
                              **changes)
    assert status == 2 and text in err, err


def test_design_outputs_never_over_the_config_and_are_atomic(config, tmp_path, capsys):
    import json
    original = config.read_bytes()
    for argv, text in ((["-o", config], f"-o {config} is an input of this run"),
                       (["--json", config], "is an input of this run"),
                       (["-o", tmp_path / "x", "--json", tmp_path / "x"], "is also the --json")):
        status, _, err = run_main(["design", "--config", config, "--diameter", "400", "--height",
                                   "100", *QUICK, *argv], capsys)
        assert status == 2 and text in err
    assert config.read_bytes() == original and not (tmp_path / "x").exists()
    out, rep = tmp_path / "design.ini", tmp_path / "design.json"
    status, _, _ = run_main(["design", "--config", config, "--diameter", "400", "--height", "100",
                             *QUICK, "-o", out, "--json", rep], capsys)
    assert status == 0 and dk.Delta.from_ini(out).l1 > 0 and json.loads(rep.read_text())["feasible"]
    assert config.read_bytes() == original and leftovers(tmp_path) == []


def test_design_volume_grid_stays_bounded_for_a_flat_wide_cylinder():
    from deltakins.workspace.design import _volume_grid
    pts = _volume_grid(5e8, -100.0, 0.0, 300_000)   # was 2 x 15631^2 points, 1.8 GiB
    assert len(pts) <= 2 * 300_000 and np.isfinite(pts).all()
    assert pts[:, 2].min() == -100.0 and pts[:, 2].max() == 0.0


# -- calibrate ----------------------------------------------------------------------------------

def measurements(tmp_path, n=40, name="meas.csv"):
    """A measurement file of n poses of a robot with errors (as simulate-measurements)."""
    from deltakins import calibration as cal
    from deltakins.calibration.poses import candidates

    joints, _ = candidates(SIM, n, np.random.default_rng(5))
    true = cal.perturb(dk.Delta.from_ini(SIM), 0.5, 0.3, np.random.default_rng(6))
    path = tmp_path / name
    cal.write_measurements(path, joints, true.forward(joints))
    return path


@pytest.fixture
def meas(tmp_path):
    return measurements(tmp_path)


def _edit(path, line, new):
    lines = path.read_text().splitlines()
    lines[line - 1] = new(lines[line - 1])
    path.write_text("\n".join(lines) + "\n")


HEADER = 1  # write_measurements without comments: the header is line 1


@pytest.mark.parametrize("edit, line, text", [
    (lambda row: row + ",1,2", 5, "8 values, the header (line 1) has 6"),
    (lambda row: row.rsplit(",", 1)[0], 6, "5 values, the header (line 1) has 6"),
    (lambda row: "nan," + row.split(",", 1)[1], 7, "j0 = 'nan' is not finite"),
    (lambda row: row.rsplit(",", 1)[0] + ",-inf", 8, "z = '-inf' is not finite"),
    (lambda row: "1e300," + row.split(",", 1)[1], 9, "j0 = '1e300' is beyond the 1e+15 deg"),
    (lambda row: row.rsplit(",", 1)[0] + ",1e80", 10, "z = '1e80' is beyond the 1e+75 mm"),
    (lambda row: "j0,j1,j2,x,y,z,x", HEADER, "column x named twice"),
    (lambda row: "j0,j1,j2,x,y", HEADER, "missing column z"),
    (lambda row: '"' + row, 4, "not a CSV row" if sys.version_info < (3, 12) else "values"),
])
def test_calibrate_bad_rows_are_file_line_errors(meas, tmp_path, capsys, edit, line, text):
    _edit(meas, line, edit)
    before = meas.read_bytes()
    out = tmp_path / "out.ini"
    status, _, err = run_main(["calibrate", meas, "--config", SIM, "-o", out], capsys)
    assert status == 2 and not out.exists()
    if "CSV" in text:  # an unclosed quote swallows the rest of the file into one field
        assert f"{meas}:" in err
    else:
        assert f"deltakins calibrate: {meas}:{line}: {text}" in err, err
    assert meas.read_bytes() == before and leftovers(tmp_path) == []


def test_calibrate_empty_and_header_only_files(tmp_path, capsys):
    for text, expect in (("", "empty: no header"), ("j0,j1,j2,x,y,z\n", ":1: no measurements"),
                         ("# only a comment\n\n", "empty: no header")):
        path = tmp_path / "m.csv"
        path.write_text(text)
        status, _, err = run_main(["calibrate", path, "-o", tmp_path / "o.ini"], capsys)
        assert status == 2 and f"{path}" in err and expect in err


def test_calibrate_row_limit(tmp_path):
    path = measurements(tmp_path, 30)
    proc = cli("calibrate", path, "--config", SIM, "-o", tmp_path / "o.ini",
               patch="import deltakins.limits as L; L.MAX_MEASUREMENTS = 25")
    assert proc.returncode == 2
    assert f"{path}:27: more than 25 measurement rows" in proc.stderr   # row 26 is line 27


def test_calibrate_inputs_that_are_not_files(tmp_path):
    big = tmp_path / "big.csv"
    big.write_text("j0,j1,j2,x,y,z\n" + "1,2,3,4,5,6\n" * 200)
    t0 = time.monotonic()
    proc = cli("calibrate", "/dev/zero", "-o", tmp_path / "o.ini")
    assert proc.returncode == 2 and "/dev/zero: is not a regular file" in proc.stderr
    proc = cli("calibrate", big, "-o", tmp_path / "o.ini",
               patch="import deltakins.limits as L; L.MAX_TEXT_FILE_BYTES = 1000")
    assert proc.returncode == 2 and f"{big}: is 2415 bytes, more than the 1000" in proc.stderr
    assert time.monotonic() - t0 < 60


def test_calibrate_never_writes_over_its_inputs(meas, config, tmp_path, capsys):
    link = tmp_path / "link.csv"
    link.symlink_to(meas)
    data, ini = meas.read_bytes(), config.read_bytes()
    for out, text in ((meas, f"-o {meas} is an input of this run"),
                      (config, f"-o {config} is an input of this run"),
                      (link, f"-o {link} is an input of this run ({meas})")):
        status, _, err = run_main(["calibrate", meas, "--config", config, "-o", out], capsys)
        assert status == 2 and text in err
    status, _, err = run_main(["calibrate", "--plan", "5", "--config", config, "-o", config], capsys)
    assert status == 2 and "is an input of this run" in err
    assert meas.read_bytes() == data and config.read_bytes() == ini
    # and a good run writes the whole file at once
    out = tmp_path / "cal.ini"
    out.write_text("previous\n")
    status, _, _ = run_main(["calibrate", meas, "--config", config, "-o", out, "--folds", "0"], capsys)
    assert status == 0 and dk.Delta.from_ini(out).is_exact and leftovers(tmp_path) == []


@pytest.mark.parametrize("argv, changes, text", [
    (["--plan", "0"], {}, "--plan 0: must be from 1 to 500"),
    (["--plan", "-1"], {}, "--plan -1: must be from 1 to 500"),
    (["--plan", "100000000000000000000"], {}, "--plan 100000000000000000000: must be from 1 to 500"),
    (["--plan", "10", "--dwell", "-1"], {}, "--dwell -1: must be at least 0.001"),
    (["--plan", "10", "--dwell", "0"], {}, "--dwell 0: must be at least 0.001"),
    (["--plan", "10", "--dwell", "1e300"], {}, "more than the 3600 s a program may take"),
    (["--plan", "10"], {"dwell": float("nan")}, "--dwell nan: must be finite"),
    (["--plan", "10", "--seed", "-1"], {}, "--seed -1: must be 0 or more"),
    (["--plan", "10"], {"plan": 2.5}, "--plan 2.5: must be a whole number"),
])
def test_calibrate_plan_flags(config, capsys, argv, changes, text):
    status, out, err = run_main(["calibrate", "--config", config, *argv], capsys, **changes)
    assert status == 2 and text in err and out == ""


@pytest.mark.parametrize("folds, text", [
    ("-1", "--folds -1: must be from 0 to 100"), ("1000000", "--folds 1000000: must be from 0 to 100"),
    ("1", "--folds 1: must be 0 (no cross-validation) or at least 2"),
])
def test_calibrate_folds(meas, tmp_path, capsys, folds, text):
    status, _, err = run_main(["calibrate", meas, "-o", tmp_path / "o.ini", "--folds", folds], capsys)
    assert status == 2 and text in err and not (tmp_path / "o.ini").exists()


def test_plan_dwell_is_written_without_an_exponent():
    from deltakins.calibration.planning import _plain
    assert [_plain(v) for v in (2.0, 1.5, 0.001, 1234567.0, 0.0000004)] == \
        ["2", "1.5", "0.001", "1234567", "0"]


# -- simulate-measurements ----------------------------------------------------------------------

@pytest.mark.parametrize("argv, changes, text", [
    (["--poses", "100000000000000000000"], {}, "--poses 100000000000000000000: must be from 1 to 100,000"),
    (["--poses", "0"], {}, "--poses 0: must be from 1 to 100,000"),
    (["--poses", "-1"], {}, "--poses -1: must be from 1"),
    (["--error-mm", "1e300"], {}, "--error-mm 1e+300: must be at least 0 and at most 1768 (the robot's arms"),
    (["--error-mm", "-1"], {}, "--error-mm -1: must be at least 0"),
    (["--error-deg", "1e300"], {}, "--error-deg 1e+300: must be at least 0 and at most 90"),
    (["--error-deg", "-0.5"], {}, "--error-deg -0.5: must be at least 0"),
    (["--noise", "1e300"], {}, "--noise 1e+300: must be at least 0 and at most 1768"),
    (["--noise", "-1"], {}, "--noise -1: must be at least 0"),
    (["--seed", "-1"], {}, "--seed -1: must be 0 or more"),
    ([], {"noise": float("nan")}, "--noise nan: must be finite"),
    ([], {"error_mm": float("inf")}, "--error-mm inf: must be finite"),
    ([], {"poses": 1e20}, "--poses 1e+20: must be a whole number"),
    (["--error-mm", "600"], {}, "the robot with these random errors is not a robot"),
])
def test_simulate_measurements_bad_flags_exit_2(config, tmp_path, capsys, argv, changes, text):
    out = tmp_path / "m.csv"
    status, _, err = run_main(["simulate-measurements", "--config", config, "-o", out, "--poses", "5",
                               *argv], capsys, **changes)
    assert status == 2 and text in err, err
    assert not out.exists() and leftovers(tmp_path) == []


def test_simulate_measurements_huge_poses_in_a_subprocess(config, tmp_path):
    proc = cli("simulate-measurements", "--config", config, "-o", tmp_path / "m.csv",
               "--poses", "100000000000000000000")
    assert proc.returncode == 2 and "--poses 100000000000000000000: must be from 1" in proc.stderr


def test_simulate_measurements_endless_programs_stop(config, tmp_path):
    loop = tmp_path / "loop.ngc"
    loop.write_text("G21 G90\no1 while [1]\nG1 X0 Y0 Z-900 F1000\nG4 P1\nG1 X10 Y0 Z-900\nG4 P1\n"
                    "o1 endwhile\nM2\n")
    proc = cli("simulate-measurements", "--config", config, "-o", tmp_path / "m.csv", "--program",
               loop, patch="import deltakins.limits as L; L.MAX_MEASUREMENTS = 50")
    assert proc.returncode == 2
    assert f"{loop}:4: more than 50 measurement poses" in proc.stderr  # the 51st: line 4
    bare = tmp_path / "bare.ngc"
    bare.write_text("o1 while [1]\no1 endwhile\nM2\n")
    proc = cli("simulate-measurements", "--config", config, "-o", tmp_path / "m.csv", "--program",
               bare, "--max-lines", "2000")
    assert proc.returncode == 2 and f"{bare}:" in proc.stderr and "more than 2000 lines" in proc.stderr
    # the config's [RS274NGC]MAX_EXECUTED_LINES reaches the interpreter too
    limited = tmp_path / "limited.ini"
    limited.write_text(config.read_text() + "\n[RS274NGC]\nMAX_EXECUTED_LINES = 3000\n")
    proc = cli("simulate-measurements", "--config", limited, "-o", tmp_path / "m.csv", "--program",
               bare)
    assert proc.returncode == 2 and "more than 3000 lines" in proc.stderr
    assert not (tmp_path / "m.csv").exists() and leftovers(tmp_path) == []


def test_simulate_measurements_never_writes_over_its_inputs(config, tmp_path, capsys):
    program = tmp_path / "plan.ngc"
    program.write_text("G21 G90\nG1 X0 Y0 Z-900 F1000\nG4 P1\nG1 X50 Y0 Z-950\nG4 P1\nM2\n")
    before = {p: p.read_bytes() for p in (config, program)}
    out = tmp_path / "m.csv"
    for argv, text in ((["-o", out, "--truth", out], f"--truth {out} is also the -o"),
                       (["-o", config], f"-o {config} is an input of this run"),
                       (["-o", out, "--truth", config], f"--truth {config} is an input"),
                       (["-o", program, "--program", program], f"-o {program} is an input"),
                       (["-o", out, "--truth", program, "--program", program], "is an input")):
        status, _, err = run_main(["simulate-measurements", "--config", config, "--poses", "5", *argv],
                                  capsys)
        assert status == 2 and text in err
    assert all(p.read_bytes() == b for p, b in before.items()) and not out.exists()
    status, _, _ = run_main(["simulate-measurements", "--config", config, "--program", program,
                             "-o", out, "--truth", tmp_path / "true.ini"], capsys)
    assert status == 0 and len(dk.calibration.read_measurements(out)) == 2
    assert dk.Delta.from_ini(tmp_path / "true.ini").is_exact and leftovers(tmp_path) == []


def test_simulate_measurements_never_writes_over_a_subroutine_file(config, tmp_path, capsys):
    sub = tmp_path / "visit.ngc"
    sub.write_text("o<visit> sub\nG1 X#1 Y0 Z-900 F1000\nG4 P1\no<visit> endsub\nM2\n")
    program = tmp_path / "plan.ngc"
    program.write_text("G21 G90\no<visit> call [0]\no<visit> call [40]\nM2\n")
    before = sub.read_bytes()
    status, _, err = run_main(["simulate-measurements", "--config", config, "--program", program,
                               "-o", sub], capsys)
    assert status == 2 and f"-o {sub} is an input of this run" in err
    assert sub.read_bytes() == before and leftovers(tmp_path) == []
    status, _, _ = run_main(["simulate-measurements", "--config", config, "--program", program,
                             "-o", tmp_path / "m.csv"], capsys)
    assert status == 0 and len(dk.calibration.read_measurements(tmp_path / "m.csv")) == 2
