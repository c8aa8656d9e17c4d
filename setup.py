# The C core is built by cffi (out-of-line API mode); everything else is in pyproject.toml.
# The default machine (configs/sim.ini and the hal files it wires) is embedded in the
# package as deltakins/data/, so that an installed deltakins runs without a checkout.
import glob
import importlib.util
import os
import shutil

from setuptools import setup
from setuptools.command.build_py import build_py

EMBEDDED = ["configs/sim.ini", *sorted(glob.glob("hal/*.hal"))]
# the C sources of LinuxCNC's kinematics module, so that an installed deltakins can
# build it (deltakins linuxcnc install): the kinematics and the module's own file
_spec = importlib.util.spec_from_file_location("_csources", "src/deltakins/_csources.py")
_csources = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_csources)
MODULE_SOURCES = [*_csources.KINEMATICS_SOURCES, *_csources.KINEMATICS_HEADERS,
                  _csources.LINUXCNC_MODULE_SOURCE]


class build_py_with_default_machine(build_py):
    def run(self):
        super().run()
        target = os.path.join(self.build_lib, "deltakins", "data")
        os.makedirs(target, exist_ok=True)
        for name in EMBEDDED:
            shutil.copy(name, target)
        for name in MODULE_SOURCES:
            path = os.path.join(target, "csrc", name)
            os.makedirs(os.path.dirname(path), exist_ok=True)
            shutil.copy(os.path.join("csrc", name), path)


setup(cffi_modules=[f"src/deltakins/_build_ffi.py:{name.lstrip('_')}" for name in _csources.EXTENSIONS],
      cmdclass={"build_py": build_py_with_default_machine})
