"""Everything else is in pyproject.toml; setup.py only adds the compiled estimator kernel (cffi, optional: a
machine without a C compiler installs alphanav with the numpy estimator)."""

from setuptools import setup

setup(cffi_modules=["estimator/kernel/build.py:ffibuilder"])
