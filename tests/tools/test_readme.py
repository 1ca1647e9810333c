"""The README and docs/: links that resolve, and the install the README documents is where the systemd unit
runs the command."""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
#: Pages that other branches of issue 16's split add beside these (remove a name once its page is merged).
PENDING: frozenset[str] = frozenset()


def _links(path: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", path.read_text(), flags=re.DOTALL)
    return [m for m in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text) if "://" not in m]


def test_every_relative_link_resolves() -> None:
    pages = [REPO / "README.md", REPO / "CHANGELOG.md", *sorted((REPO / "docs").glob("*.md"))]
    checked = 0
    for page in pages:
        for link in _links(page):
            target = (page.parent / link).resolve()
            if target.relative_to(REPO).as_posix() in PENDING:
                continue
            assert target.exists(), f"{page.relative_to(REPO)}: {link}"
            checked += 1
    assert checked > 20


def test_the_unit_runs_the_command_where_the_readme_installs_it() -> None:
    readme = (REPO / "README.md").read_text()
    (venv,) = set(re.findall(r"python3 -m venv (/\S+)", readme))
    unit = (REPO / "tools" / "examples" / "alphanav.service").read_text()
    execs = [line.split("=", 1)[1] for line in unit.splitlines() if line.startswith(("ExecStart=", "ExecStartPre="))]
    assert len(execs) == 2
    for command in execs:
        assert command.startswith(f"{venv}/bin/alphanav "), command
    assert f"{venv}/bin/pip install" in readme


def test_the_fresh_machine_commands_are_the_bootstrap_script_s_jobs() -> None:
    readme = (REPO / "README.md").read_text()
    fresh = readme.split("## On a fresh machine", 1)[1].split("\n## ", 1)[0]
    assert re.findall(r"^    (\./tools/bootstrap\.sh \w+)$", fresh, flags=re.MULTILINE) == [
        "./tools/bootstrap.sh run",
        "./tools/bootstrap.sh test",
    ]
    script = (REPO / "tools" / "bootstrap.sh").read_text()
    # what each job installs: the demo needs the package alone, the tests the [dev] extra
    assert re.findall(r"^\s*(run|test)\) target=(\S+) ;;$", script, flags=re.MULTILINE) == [
        ("run", "."),
        ("test", "'.[dev]'"),
    ]
