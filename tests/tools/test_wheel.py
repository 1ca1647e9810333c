"""The wheel: one top-level import package, every module of the repository's four folders in it (so that the
explicit package list of pyproject.toml cannot go stale), the data files, and none of the development files."""

from __future__ import annotations

import email.parser
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FOLDERS = ("estimator", "drivers", "bridge", "tools")
#: Development files that stay in the repository (setup.py's DEV_MODULES, tools/bootstrap.sh).
DEV_FILES = ("tools/bootstrap.sh", "tools/check.py", "tools/vcan_vm.py", "tools/mavgen_dialect.py")
#: Data the package reads at run time (DBC, dialect XML, examples, scenarios), as globs under the folders.
DATA = ("drivers/can/*.dbc", "drivers/mavlink/*.xml", "tools/examples/*", "tools/scenarios/*.toml")


def _source_copy(dest: Path) -> Path:
    """What a clean clone holds for the build: no venv, no earlier build/ or egg-info (setuptools reuses both)."""
    skip = shutil.ignore_patterns(".venv", ".git", "build", "dist", "*.egg-info", "__pycache__", ".cache", "tests")
    shutil.copytree(REPO, dest, symlinks=True, ignore=skip)
    return dest


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> zipfile.ZipFile:
    import setuptools

    major, minor = (int(x) for x in setuptools.__version__.split(".")[:2])
    assert (major, minor) >= (77, 0), f"setuptools {setuptools.__version__}: pip install -e '.[dev]' again"
    tmp = tmp_path_factory.mktemp("wheel")
    src = _source_copy(tmp / "src")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp / "dist"),
            str(src),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    (path,) = (tmp / "dist").glob("alphanav-*.whl")
    return zipfile.ZipFile(path)


def _names(wheel: zipfile.ZipFile) -> set[str]:
    return set(wheel.namelist())


def test_exactly_one_top_level_import_package(wheel: zipfile.ZipFile) -> None:
    tops = {name.split("/", 1)[0] for name in _names(wheel)}
    (dist_info,) = (t for t in tops if t.endswith(".dist-info"))
    assert tops - {dist_info} == {"alphanav"}
    assert wheel.read(f"{dist_info}/top_level.txt").decode().split() == ["alphanav"]


def test_every_package_and_module_of_the_four_folders_is_in_it(wheel: zipfile.ZipFile) -> None:
    names = _names(wheel)
    packages = [p.parent for folder in FOLDERS for p in (REPO / folder).rglob("__init__.py")]
    assert len(packages) >= 10
    for package in packages:
        assert f"alphanav/{package.relative_to(REPO).as_posix()}/__init__.py" in names, package
    modules = {
        f"alphanav/{p.relative_to(REPO).as_posix()}"
        for folder in FOLDERS
        for p in (REPO / folder).rglob("*.py")
        if p.relative_to(REPO).as_posix() not in DEV_FILES and "__pycache__" not in p.parts
    }
    assert modules - names == set()
    assert {n for n in names if n.endswith(".py")} - modules == {"alphanav/__init__.py"}


def test_no_development_files(wheel: zipfile.ZipFile) -> None:
    names = _names(wheel)
    for dev in DEV_FILES:
        assert (REPO / dev).is_file(), dev  # still in the repository
        assert f"alphanav/{dev}" not in names
    assert not [n for n in names if n.startswith("alphanav/tests/") or n.endswith((".sh", "constraints.txt"))]


def test_the_data_files_are_in_it(wheel: zipfile.ZipFile) -> None:
    names = _names(wheel)
    data = [p for pattern in DATA for p in REPO.glob(pattern) if p.is_file()]
    assert {p.suffix for p in data} >= {".dbc", ".xml", ".toml", ".service"}
    for p in data:
        assert f"alphanav/{p.relative_to(REPO).as_posix()}" in names, p


def test_the_runtime_needs_no_tool_only_library(wheel: zipfile.ZipFile) -> None:
    (meta,) = (n for n in _names(wheel) if n.endswith(".dist-info/METADATA"))
    message = email.parser.Parser().parsestr(wheel.read(meta).decode())
    requires = message.get_all("Requires-Dist") or []
    runtime = {
        r.split(";")[0].split(">")[0].split("<")[0].split("=")[0].strip().lower() for r in requires if "extra" not in r
    }
    assert "numpy" in runtime and "eclipse-zenoh" in runtime
    assert not runtime & {"matplotlib", "pytest", "hypothesis", "ruff", "mypy", "import-linter", "lxml", "setuptools"}
    assert any(r.startswith("matplotlib") and 'extra == "paper"' in r for r in requires)
    assert set(message.get_all("Provides-Extra") or []) == {"paper", "dev"}
    assert message["License-File"] == "LICENSE" or message["License-Expression"] == "Apache-2.0"
