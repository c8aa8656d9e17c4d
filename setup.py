# The C core is built by cffi (out-of-line API mode); everything else is in pyproject.toml.
# The default machine (configs/sim.ini and the hal files it wires) is embedded in the
# package as deltakins/data/, so that an installed deltakins runs without a checkout.
import glob
import os
import shutil

from setuptools import setup
from setuptools.command.build_py import build_py

EMBEDDED = ["configs/sim.ini", *sorted(glob.glob("hal/*.hal"))]


class build_py_with_default_machine(build_py):
    def run(self):
        super().run()
        target = os.path.join(self.build_lib, "deltakins", "data")
        os.makedirs(target, exist_ok=True)
        for name in EMBEDDED:
            shutil.copy(name, target)


setup(cffi_modules=["src/deltakins/_build_ffi.py:ffibuilder"],
      cmdclass={"build_py": build_py_with_default_machine})
