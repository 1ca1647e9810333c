"""Build hook (the rest of the build is pyproject.toml): the wheel ships no development files.

The repository's own scripts stay in the repository and run from a clone: ``tools/check.py`` (the test suite as CI
runs it), ``tools/vcan_vm.py`` (the vcan VM) and ``tools/mavgen_dialect.py`` (regenerating the committed dialect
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
    }
)


class BuildPyWithoutDevModules(build_py):
    """``build_py`` that skips :data:`DEV_MODULES`."""

    def find_package_modules(self, package: str, package_dir: str) -> list[tuple[str, str, str]]:
        modules = super().find_package_modules(package, package_dir)
        return [m for m in modules if (m[0], m[1]) not in DEV_MODULES]


setup(cmdclass={"build_py": BuildPyWithoutDevModules})
