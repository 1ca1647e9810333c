"""The suite's stages (tools/check.py): the vcan stage collects only the vcan tests' files, so none may be elsewhere."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

from alphanav.tools.check import VCAN_TESTS, vcan_test_files

ROOT = Path(__file__).resolve().parents[2]
VCAN_MARK = re.compile(r"pytest\.mark\.vcan\b")


def test_every_test_marked_vcan_is_in_a_file_the_vcan_stage_collects() -> None:
    marked = sorted(
        str(p.relative_to(ROOT)) for p in (ROOT / "tests").rglob("test_*.py") if VCAN_MARK.search(p.read_text())
    )
    assert marked, "no test is marked vcan: the stage would run nothing"
    assert marked == vcan_test_files(), f"tests marked vcan must be in files named {VCAN_TESTS}"


def test_the_vcan_files_mark_every_test_vcan() -> None:
    # Collected with -m vcan: a test of these files without the mark (a module-wide one) would run nowhere.
    for name in vcan_test_files():
        module = importlib.import_module(name.removesuffix(".py").replace("/", "."))
        marks = module.pytestmark if isinstance(module.pytestmark, list) else [module.pytestmark]
        assert "vcan" in [mark.name for mark in marks], name
