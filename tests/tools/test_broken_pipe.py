"""A reader that closes stdout early (``alphanav check-config x.toml | head -1``) ends any command quietly."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from alphanav.tools.cli import BROKEN_PIPE_STATUS

EXAMPLE = Path(__file__).resolve().parents[2] / "tools" / "examples" / "can-imu-mavlink-gps.toml"

# (arguments, exit status): argparse's help ignores a closed stdout itself and exits 0
COMMANDS = [
    (["check-config", str(EXAMPLE)], BROKEN_PIPE_STATUS),
    (["--version"], BROKEN_PIPE_STATUS),
    (["--help"], 0),
    (["replay", "--help"], 0),
]


@pytest.mark.parametrize(("argv", "status"), COMMANDS, ids=[" ".join(a[:2])[-40:] for a, _ in COMMANDS])
def test_a_closed_stdout_gives_no_traceback(argv: list[str], status: int) -> None:
    read_end, write_end = os.pipe()
    os.close(read_end)  # closed before the command writes: its first write fails, whatever the timing
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "alphanav.tools.cli", *argv],
            stdout=write_end,
            stderr=subprocess.PIPE,
            timeout=120,
            check=False,
        )
    finally:
        os.close(write_end)
    assert proc.stderr.decode() == ""
    assert proc.returncode == status
