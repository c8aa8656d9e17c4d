"""What of LinuxCNC 2.9 (Debian's linuxcnc-uspace) is installed here, for the tests that
compare deltakins with it.  A test names the parts it needs with the ``linuxcnc`` marker::

    @pytest.mark.linuxcnc("halrun")              # halrun and halcmd
    @pytest.mark.linuxcnc("rs274")               # the standalone G-code interpreter
    @pytest.mark.linuxcnc("session")             # a whole headless LinuxCNC (task, io, motion)
    @pytest.mark.linuxcnc("module")              # halrun and the headers to build deltakins.so
    @pytest.mark.linuxcnc("python")              # rotarydeltakins for the system's python3
    @pytest.mark.linuxcnc("samples")             # its sample configurations and hallib

and is skipped where one is missing, unless DELTAKINS_REQUIRE_LINUXCNC is set (CI sets
it), where the test fails instead: the comparisons never vanish silently."""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
from pathlib import Path
from typing import Callable, Dict, List, Sequence

SYSTEM_PYTHON = "/usr/bin/python3"
HALRUN = shutil.which("halrun")
HEADERS = os.path.isfile("/usr/include/linuxcnc/kinematics.h")
HALLIB = Path("/usr/share/linuxcnc/hallib")
SAMPLES = Path("/usr/share/doc/linuxcnc/examples/sample-configs")


def _system_python_has(module: str) -> bool:
    return shutil.which(SYSTEM_PYTHON) is not None and subprocess.run(
        [SYSTEM_PYTHON, "-c", f"import {module}"], capture_output=True).returncode == 0


def _rs274() -> bool:
    from .rs274 import have_rs274
    return have_rs274()


def _session() -> bool:
    from .lcnc_session import available
    return available()


PARTS: Dict[str, Callable[[], bool]] = {
    "halrun": lambda: HALRUN is not None,
    "halsampler": lambda: HALRUN is not None and shutil.which("halsampler") is not None,
    "rs274": _rs274,
    "session": _session,
    "module": lambda: HALRUN is not None and HEADERS,
    "python": lambda: _system_python_has("rotarydeltakins"),
    "samples": lambda: (HALLIB / "sim_rdelta.hal").is_file()
    and (SAMPLES / "sim" / "axis" / "rdelta.ini").is_file(),
}


@functools.lru_cache(maxsize=None)
def has(part: str) -> bool:
    if part not in PARTS:
        raise ValueError(f"linuxcnc marker: unknown part {part!r} (one of {', '.join(PARTS)})")
    return PARTS[part]()


def missing(parts: Sequence[str]) -> List[str]:
    """The parts of ``parts`` not installed here."""
    return [p for p in parts if not has(p)]


def require(*parts: str) -> None:
    """Skip the calling test where one of ``parts`` is missing (fail instead where
    DELTAKINS_REQUIRE_LINUXCNC is set): the ``linuxcnc`` marker's rule, for fixtures."""
    import pytest

    gone = missing(parts or ("halrun",))
    if gone:
        why = f"LinuxCNC 2.9's {', '.join(gone)} not installed here"
        if os.environ.get("DELTAKINS_REQUIRE_LINUXCNC"):
            pytest.fail(why + " (DELTAKINS_REQUIRE_LINUXCNC is set)", pytrace=False)
        pytest.skip(why)


def present(part: str) -> bool:
    """Whether ``part`` is here, for a test whose comparison with LinuxCNC is one of
    its parts (the rest runs without it); missing where DELTAKINS_REQUIRE_LINUXCNC is
    set, the test fails."""
    if has(part):
        return True
    if os.environ.get("DELTAKINS_REQUIRE_LINUXCNC"):
        import pytest
        pytest.fail(f"LinuxCNC 2.9's {part} not installed here (DELTAKINS_REQUIRE_LINUXCNC is set)",
                    pytrace=False)
    return False
