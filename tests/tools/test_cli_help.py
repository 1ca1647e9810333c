"""``alphanav COMMAND --help``: every command answers with text written for a terminal, without importing the
heavy libraries (the reason it answers at once; measured, not timed, here), and the options mean one thing."""

from __future__ import annotations

import argparse
import importlib
import json
import re
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

from alphanav.tools import cli

#: reStructuredText that a docstring may hold and a terminal should not show.
MARKUP = re.compile(r"``|::|:(mod|class|func|meth|data|attr|exc|obj|ref):`")
#: Libraries that ``--help`` must not import (numpy, scipy and the I/O libraries take seconds on a loaded machine).
HEAVY = ("numpy", "scipy", "zenoh", "can", "cantools", "pymavlink", "matplotlib", "msgspec", "tqdm")

#: Runs ``alphanav ARGS`` through the entry point, then names on stderr the heavy modules that got imported.
_PROBE = """
import json, sys
from alphanav.tools.cli import main
try:
    status = main(sys.argv[1:])
except SystemExit as exc:
    status = exc.code
sys.stdout.flush()
heavy = sorted(m for m in json.loads(sys.argv[0]) if m in sys.modules)
print("PROBE " + json.dumps({"status": status, "heavy": heavy}), file=sys.stderr)
"""


def _probe(*args: str) -> tuple[int, str, list[str]]:
    done = subprocess.run(
        [sys.executable, "-c", _PROBE.replace("sys.argv[0]", repr(json.dumps(HEAVY))), *args],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    lines = [line for line in done.stderr.splitlines() if line.startswith("PROBE ")]
    assert lines, done.stderr
    result = json.loads(lines[-1][6:])
    return result["status"], done.stdout, result["heavy"]


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_every_help_is_plain_text_and_imports_nothing_heavy(command: str) -> None:
    status, out, heavy = _probe(command, "--help")
    assert status == 0
    assert out.startswith(f"usage: alphanav {command}")
    assert not MARKUP.search(out), MARKUP.search(out)
    assert heavy == [], f"alphanav {command} --help imported {heavy}"


def test_the_top_level_help_names_every_command() -> None:
    status, out, heavy = _probe("--help")
    assert status == 0 and heavy == []
    assert not MARKUP.search(out)
    for command in cli.COMMANDS:
        assert f"\n  {command} " in out


def test_sim_list_imports_nothing_heavy_and_shows_the_simulator_s_own_tables() -> None:
    status, out, heavy = _probe("sim", "--list")
    assert status == 0 and heavy == []
    from alphanav.tools import sim_cli
    from alphanav.tools.sim import GRADES, Start, describe_scenarios
    from alphanav.tools.sim.files import FORMATS

    # sim_cli cannot import the simulator (that is the point), so its copies are checked against it here
    assert list(sim_cli.SCENARIOS) == describe_scenarios()
    assert list(sim_cli.GRADES) == [(name, desc) for name, (_, desc) in GRADES.items()]
    assert sim_cli.FORMATS == FORMATS
    from alphanav.tools.sim.files import EXTRA_FORMATS

    assert sim_cli.EXTRA_FORMATS == EXTRA_FORMATS
    start = Start()
    assert (
        start.lat_deg,
        start.lon_deg,
        start.height_m,
    ) == (sim_cli.START_LAT_DEG, sim_cli.START_LON_DEG, sim_cli.START_HEIGHT_M)
    for name, desc in [*sim_cli.SCENARIOS, *sim_cli.GRADES]:
        assert f"  {name:<13} {desc}\n" in out


def _parser(command: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=f"alphanav {command}")
    importlib.import_module(cli.COMMANDS[command][0]).configure(parser)
    return parser


@pytest.mark.parametrize("command", sorted(cli.COMMANDS))
def test_v_means_verbose_wherever_it_exists(command: str) -> None:
    for action in _parser(command)._actions:
        if "-v" in action.option_strings:
            assert action.dest == "verbose" and "--verbose" in action.option_strings


def test_version_is_the_package_metadata_s() -> None:
    status, out, heavy = _probe("--version")
    assert status == 0 and heavy == []
    assert out == f"alphanav {metadata.version('alphanav')}\n"


def test_terminal_text_removes_the_markup_and_keeps_the_words() -> None:
    doc = "Examples::\n\n    alphanav x\n\nSee :mod:`.can_decode`, :class:`~a.B` and ``--out``.\n\n::\n\n    y\n"
    assert cli.terminal_text(doc) == "Examples:\n\n    alphanav x\n\nSee can_decode, a.B and --out.\n\n    y\n"


def test_a_missing_extra_is_named_with_its_pip_command(tmp_path: Path) -> None:
    # matplotlib hidden as if not installed (None in sys.modules: find_spec says absent, import fails)
    script = (
        "import sys; sys.modules['matplotlib'] = None\n"
        "from alphanav.tools.cli import main\n"
        f"raise SystemExit(main(['paper', '--quick', '--out', {str(tmp_path / 'figs')!r}]))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == cli.MISSING_STATUS
    assert "alphanav paper: needs matplotlib, which the extra [paper] installs: pip install 'alphanav[paper]'" in (
        done.stderr
    )
    assert not (tmp_path / "figs").exists()  # it stopped before the runs, not after minutes of them


def test_a_development_command_outside_a_clone_says_where_it_runs() -> None:
    text = cli.missing_module_message("vcan-vm", "alphanav.tools.vcan_vm")
    assert "a development command" in text and "clone" in text
    assert "incomplete" in cli.missing_module_message("run", "msgspec")
