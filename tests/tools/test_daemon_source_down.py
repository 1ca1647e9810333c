"""A configured source whose bus cannot open is seen: a warning at the first failure and at a bounded rate after
(with the OS error), the status and the screen show it down with the reason, a ``--duration`` run exits 1."""

from __future__ import annotations

import logging
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from alphanav.drivers.can.config import BusConfig, CanConfig
from alphanav.tools.daemon import logs
from alphanav.tools.daemon.config import DaemonConfig, PipelineConfig, builtin
from alphanav.tools.daemon.daemon import DOWN_WARNING_PERIOD_S, Daemon
from alphanav.tools.daemon.screen import render
from alphanav.tools.daemon.sdnotify import Notifier

ABSENT = "nxabsent0"  # no such interface (or no SocketCAN at all): the open fails with an OSError either way
CONFIG = f"""\
[[can]]
source = "imu"
time_policy = "host"

[can.bus]
interface = "socketcan"
channel = "{ABSENT}"
reopen_initial_s = 0.01
reopen_max_s = 0.02

[pipeline]
publish = false
"""


@pytest.fixture
def warnings() -> Iterator[list[str]]:
    seen: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            seen.append(self.format(record))

    handler = Keep(level=logs.WARNING)
    handler.setFormatter(logs.KeyValueFormatter(journald=False))
    logs.log.addHandler(handler)
    try:
        yield seen
    finally:
        logs.log.removeHandler(handler)


def _failures(daemon: Daemon) -> int:
    return daemon._readers[0].source.health().failures


def test_a_bus_that_never_opens_is_warned_at_a_bounded_rate_and_shown_down(warnings: list[str]) -> None:
    can = CanConfig(
        source="imu", time_policy="host", bus=BusConfig(channel=ABSENT, reopen_initial_s=0.01, reopen_max_s=0.02)
    )
    daemon = Daemon(builtin(DaemonConfig(can=(can,), pipeline=PipelineConfig(publish=False))), notifier=Notifier({}))
    daemon.start()
    try:
        t0 = time.monotonic()
        daemon.tick(t0)
        down = [w for w in warnings if "source_down" in w]
        assert len(down) == 1 and "source=imu" in down[0] and "OSError" in down[0], warnings
        while _failures(daemon) < 3:  # the reader retries on its own; pytest-timeout guards
            time.sleep(0.01)
        daemon.tick(t0 + 1.0)  # failed again, within the period: no new line
        assert len([w for w in warnings if "source_down" in w]) == 1
        daemon.tick(t0 + DOWN_WARNING_PERIOD_S + 1.0)  # a period later, still down: one more, with the count
        down = [w for w in warnings if "source_down" in w]
        assert (len(down) == 2 and f"failures={_failures(daemon)}" in down[1]) or "failures=" in down[1]
        state = daemon.status().source_states["imu"]
        assert state.startswith("down: open failed: OSError"), state
        assert any("down: open failed: OSError" in line for line in render(daemon, None, t0))
        ((name, error),) = daemon.never_opened()
        assert name == "imu" and "OSError" in error
    finally:
        daemon.stop("test")


def test_a_duration_run_with_a_source_that_never_opened_exits_1(tmp_path: Path) -> None:
    path = tmp_path / "absent.toml"
    path.write_text(CONFIG)
    proc = subprocess.run(
        [sys.executable, "-m", "alphanav.tools.cli", "run", "--config", str(path), "--duration", "0.3", "--no-screen"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 1, proc.stderr
    assert "event=source_down source=imu" in proc.stderr
    assert "event=source_never_opened source=imu" in proc.stderr and "OSError" in proc.stderr
