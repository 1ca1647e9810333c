"""Build hooks (the rest of the build is pyproject.toml): the wheel ships no development files, and the compiled
estimator kernel is built (cffi, ``estimator/kernel/build.py``; optional: a machine without a C compiler installs
alphanav with the numpy estimator, which says so in its status).

The repository's own scripts stay in the repository and run from a clone: ``tools/check.py`` (the test suite as CI
runs it), ``tools/vcan_vm.py`` (the vcan VM), ``tools/arm64_check.py`` (the aarch64 stage), ``tools/cache.py``
(their cache directory) and ``tools/mavgen_dialect.py`` (regenerating the committed dialect
module; the module itself ships). ``tools/bootstrap.sh`` is no package data either. An editable install maps the
folders themselves, so a clone's ``.venv`` still has them.
"""

from setuptools import setup
from setuptools.command.build_py import build_py

#: (package, module) of the development scripts left out of the wheel (tests/tools/test_wheel.py checks it).
DEV_MODULES = frozenset(
    {
        ("alphanav.tools", "check"),
        ("alphanav.tools", "vcan_vm"),
        ("alphanav.tools", "mavgen_dialect"),
        ("alphanav.tools", "arm64_check"),
        ("alphanav.tools", "cache"),
    }
)


class BuildPyWithoutDevModules(build_py):
    """``build_py`` that skips :data:`DEV_MODULES`."""

    def find_package_modules(self, package: str, package_dir: str) -> list[tuple[str, str, str]]:
        modules = super().find_package_modules(package, package_dir)
        return [m for m in modules if (m[0], m[1]) not in DEV_MODULES]


setup(cmdclass={"build_py": BuildPyWithoutDevModules}, cffi_modules=["estimator/kernel/build.py:ffibuilder"])
