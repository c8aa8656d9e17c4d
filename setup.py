# The C core is built by cffi (out-of-line API mode); everything else is in pyproject.toml.
from setuptools import setup

setup(cffi_modules=["src/deltakins/_build_ffi.py:ffibuilder"])
