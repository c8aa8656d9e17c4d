"""Large batches split over threads give bit-identical results."""
import numpy as np
import pytest

import deltakins as dk
from deltakins import _parallel


@pytest.fixture
def many_threads():
    before = dk.get_num_threads()
    dk.set_num_threads(3)
    yield
    dk.set_num_threads(before)


def test_threaded_batches_equal_single_threaded(many_threads, rng):
    robot = dk.Delta()
    n = 3 * _parallel.MIN_ROWS_PER_THREAD + 17
    theta = rng.uniform(-30, 70, (n, 3))
    theta[::1000] = np.nan
    xyz_mt, st_mt = robot.forward_status(theta)
    J_mt = robot.jacobian(xyz_mt)
    sing_mt = robot.singularity(xyz_mt)
    pas_mt = robot.passive_angles(xyz_mt)
    inv_mt = robot.inverse(xyz_mt)
    dk.set_num_threads(1)
    xyz_1, st_1 = robot.forward_status(theta)
    assert np.array_equal(st_mt, st_1) and np.array_equal(xyz_mt, xyz_1, equal_nan=True)
    assert np.array_equal(robot.inverse(xyz_1), inv_mt, equal_nan=True)
    assert np.array_equal(robot.jacobian(xyz_1), J_mt, equal_nan=True)
    for a, b in zip(robot.singularity(xyz_1), sing_mt):
        assert np.array_equal(a, b, equal_nan=True)
    for a, b in zip(robot.passive_angles(xyz_1), pas_mt):
        assert np.array_equal(a, b, equal_nan=True)


def test_thread_setting():
    before = dk.get_num_threads()
    with pytest.raises(ValueError):
        dk.set_num_threads(0)
    dk.set_num_threads(None)
    assert dk.get_num_threads() >= 1
    dk.set_num_threads(before)


def test_run_split_covers_every_row():
    seen = []
    dk.set_num_threads(4)
    try:
        total = _parallel.run_split(10 * _parallel.MIN_ROWS_PER_THREAD + 3,
                                    lambda lo, hi: seen.append((lo, hi)) or hi - lo)
    finally:
        dk.set_num_threads(None)
    assert total == 10 * _parallel.MIN_ROWS_PER_THREAD + 3
    seen.sort()
    assert seen[0][0] == 0 and all(a[1] == b[0] for a, b in zip(seen, seen[1:]))
    assert len(seen) == 4


def test_threads_work_in_a_forked_child(rng):
    """A pool made before fork() must not hang the child."""
    import multiprocessing as mp
    if "fork" not in mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    robot = dk.Delta()
    big = np.tile([0.0, 0.0, -900.0], (4 * _parallel.MIN_ROWS_PER_THREAD, 1))
    dk.set_num_threads(2)
    try:
        robot.inverse(big)  # the parent now has a pool
        ctx = mp.get_context("fork")
        with ctx.Pool(1) as pool:
            result = pool.apply_async(_child_job).get(timeout=60)
    finally:
        dk.set_num_threads(None)
    assert result == pytest.approx(robot.inverse([0.0, 0.0, -900.0])[0])


def _child_job():
    robot = dk.Delta()
    big = np.tile([0.0, 0.0, -900.0], (4 * _parallel.MIN_ROWS_PER_THREAD, 1))
    return float(robot.inverse(big)[-1, 0])
