import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # tests/support as the package support

from support import linuxcnc  # noqa: E402
from support.robots import GEOMETRIES  # noqa: E402


@pytest.fixture(params=sorted(GEOMETRIES))
def geometry(request):
    return GEOMETRIES[request.param]


@pytest.fixture
def rng():
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def modules():
    """deltakins.so, built by the command a user runs (deltakins linuxcnc install
    --dest), in a folder LinuxCNC's unprivileged rtapi_app may read (pytest's tmp_path
    is root's alone): laid over LinuxCNC's module folder by halrun.py and
    lcnc_session.py.  The one fixture of LinuxCNC's: its tests are marked
    ``linuxcnc("module")`` or ``linuxcnc("session", "module")``."""
    import os
    import shutil
    import tempfile

    from support.hostile import deltakins, expect

    linuxcnc.require("module")
    folder = tempfile.mkdtemp(prefix="deltakins-modules-", dir="/tmp")
    os.chmod(folder, 0o755)
    try:
        expect(deltakins("linuxcnc", "install", "--dest", folder, timeout=120), 0, "deltakins.so")
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def pytest_runtest_setup(item):
    """The ``linuxcnc`` marker: the parts of LinuxCNC a test compares with (support/linuxcnc.py)."""
    for mark in item.iter_markers("linuxcnc"):
        linuxcnc.require(*mark.args)

