"""Regenerate the pymavlink module of the project dialect with pymavlink's own generator (mavgen).

``python -m alphanav.tools.mavgen_dialect`` rewrites ``drivers/mavlink/generated/alphanav.py`` from
``drivers/mavlink/alphanav.xml``; ``--check`` only compares and exits 1 when the committed module differs (a test
runs the check, so the XML and the module cannot drift apart).

mavgen resolves ``<include>`` relative to the XML file and writes the file names it was given into the module's
header, so the generation runs in a temporary folder holding ``alphanav.xml`` and the definitions it includes
(``common.xml`` -> ``standard.xml`` -> ``minimal.xml``), copied from the ``dialects/v20`` folder of the installed
pymavlink. The output therefore depends on the pymavlink version (pinned in ``tools/constraints.txt``): after an
upgrade, run this tool and commit the result.

A HIL simulator in another language generates its sender the same way, e.g. C:
``python -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0 --output=out alphanav.xml`` in such a folder.
"""

from __future__ import annotations

import argparse
import importlib.util
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DIALECT_XML = ROOT / "drivers" / "mavlink" / "alphanav.xml"
GENERATED = ROOT / "drivers" / "mavlink" / "generated" / "alphanav.py"

_INCLUDE = re.compile(r"<include>\s*([^<\s]+)\s*</include>")


def pymavlink_definitions_dir() -> Path:
    """The ``dialects/v20`` folder of the installed pymavlink (found without importing pymavlink)."""
    spec = importlib.util.find_spec("pymavlink")
    if spec is None or not spec.submodule_search_locations:
        raise RuntimeError("pymavlink is not installed in this interpreter")
    return Path(next(iter(spec.submodule_search_locations))) / "dialects" / "v20"


def included_definitions(xml: Path, definitions: Path) -> list[str]:
    """File names of every definition ``xml`` includes, directly or through its includes, in first-seen order."""
    seen: list[str] = []
    pending = _INCLUDE.findall(xml.read_text(encoding="utf-8"))
    while pending:
        name = pending.pop(0)
        if name in seen:
            continue
        seen.append(name)
        pending.extend(_INCLUDE.findall((definitions / name).read_text(encoding="utf-8")))
    return seen


def generate(xml: Path = DIALECT_XML) -> bytes:
    """The pymavlink (Python 3, MAVLink 2) module mavgen generates from ``xml``, as bytes."""
    definitions = pymavlink_definitions_dir()
    with tempfile.TemporaryDirectory(prefix="alphanav-mavgen-") as tmp:
        work = Path(tmp)
        shutil.copyfile(xml, work / xml.name)
        for name in included_definitions(xml, definitions):
            shutil.copyfile(definitions / name, work / name)
        (work / "out").mkdir()
        out = work / "out" / f"{xml.stem}.py"
        cmd = [
            sys.executable,
            "-m",
            "pymavlink.tools.mavgen",
            "--lang=Python3",
            "--wire-protocol=2.0",
            f"--output={out}",
            xml.name,
        ]
        done = subprocess.run(cmd, cwd=work, capture_output=True, text=True, check=False)
        if done.returncode != 0 or not out.exists():
            raise RuntimeError(f"mavgen failed ({done.returncode}):\n{done.stdout}\n{done.stderr}")
        return out.read_bytes()


def main(argv: list[str] | None = None) -> int:
    """Regenerate (or ``--check``) the committed module; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m alphanav.tools.mavgen_dialect", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 when the module is out of date")
    parser.add_argument("--output", type=Path, default=GENERATED, help=f"module to write (default {GENERATED})")
    args = parser.parse_args(argv)
    fresh = generate()
    current = args.output.read_bytes() if args.output.exists() else b""
    if args.check:
        if fresh != current:
            print(f"{args.output} is out of date: run python -m alphanav.tools.mavgen_dialect", file=sys.stderr)
            return 1
        print(f"{args.output} is up to date")
        return 0
    if fresh != current:
        args.output.write_bytes(fresh)
        print(f"wrote {args.output} ({len(fresh)} bytes)")
    else:
        print(f"{args.output} unchanged")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
