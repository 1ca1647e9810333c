"""The daemon on a real SocketCAN ``vcan0``: canplayer plays a simulated candump log, ``alphanav run`` (with a
CAN-only configuration: IMU and GPS on alphanav.dbc frames) reads it and writes its states, and they equal, byte
for byte, what ``alphanav replay`` makes of the same log.

Runs where the kernel has CAN (inside the VM of ``tools/vcan_vm.py``; see ``test_can_vcan.py``). The daemon runs
in this test's process, through the command's own ``run()``: under the VM's emulation every new interpreter
spends about a minute importing numpy and scipy, which the test process has done already. canplayer plays the
log at its recorded pace, which is a quarter of the sensor's (see ``make_daemon_vcan_log``), so that the emulated
daemon mostly keeps up; its socket's receive buffer holds the whole log, so the kernel drops nothing even where it
does not. The log is committed (``tests/integration/data/daemon_vcan.log``).
Output capture is off around the run: pytest's capture files are unlinked temporary files, which the VM's 9p
file system cannot truncate once something was written to them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import os
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

from alphanav.drivers.can.config import ALPHANAV_SIGNALS, SignalMap
from alphanav.tools import replay as replay_cmd
from alphanav.tools.daemon import main as run_cmd
from tests.integration.make_daemon_vcan_log import LOG
from tests.integration.test_can_vcan import CHANNEL, vcan0  # noqa: F401 (the fixture: vcan0 up, or skip)

pytestmark = pytest.mark.vcan

EXAMPLE = Path(__file__).resolve().parents[2] / "tools" / "examples" / "can-sensor-unit.toml"


class _Started(logging.Handler):
    """Set when the daemon logs ``event=started`` (its bus is open from then on)."""

    def __init__(self) -> None:
        super().__init__(logging.INFO)
        self.started = threading.Event()

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(record, "kv", None) is not None and record.getMessage() == "started":
            self.started.set()


def _wait_lines(path: Path, count: int, timeout_s: float) -> None:
    """Until ``path`` holds ``count`` lines (the replay's states: what the daemon must have made of the frames it
    read), or ``timeout_s`` passed: a hang guard only (a daemon that lost frames never gets there, and fails)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and path.read_bytes().count(b"\n") >= count:
            return
        time.sleep(0.1)


def _args(configure: object, argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    configure(parser)  # type: ignore[operator]
    return parser.parse_args(argv)


def test_the_daemon_on_vcan0_gives_the_states_of_the_replay(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with capsys.disabled():
        _run_and_compare(tmp_path)


def _toml_value(v: object) -> str:
    if dataclasses.is_dataclass(v):
        fields = dataclasses.fields(v)
        return "{ " + ", ".join(f"{f.name} = {_toml_value(getattr(v, f.name))}" for f in fields) + " }"
    if isinstance(v, tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(v)  # str, int, float, bool: TOML writes them as JSON does


def _signals_toml(signals: SignalMap) -> str:
    """``signals`` as the ``[can.signals.<kind>]`` tables of the daemon's configuration, every field written."""
    out = []
    for kind in dataclasses.fields(signals):
        group = getattr(signals, kind.name)
        if group is not None:
            out.append(f"[can.signals.{kind.name}]")
            values = ((f.name, getattr(group, f.name)) for f in dataclasses.fields(group))
            out += [f"{name} = {_toml_value(v)}" for name, v in values if v is not None]  # None: the default
    return "\n".join(out) + "\n"


def _run_and_compare(tmp_path: Path) -> None:
    config = tmp_path / "unit.toml"
    # a receive buffer that holds the whole log (3,125 frames): a daemon starved on the loaded emulated CPU falls
    # behind canplayer, but the kernel drops nothing (the default buffer holds about 300 frames)
    bus = f'channel = "{CHANNEL}"\nreceive_buffer_bytes = {8 << 20}'
    text = EXAMPLE.read_text().replace('channel = "can0"', bus)
    # the shipped map, with 0.2 s for an epoch's frames (below the counter's wrap at this log's pace): canplayer in
    # the emulated VM, sharing its CPU with the emulated daemon, can stall inside an epoch for more than 50 ms,
    # which the log's own stamps, read by the replay, never do
    text = text.replace("[can.bus]", _signals_toml(ALPHANAV_SIGNALS.with_triads(epoch_timeout_s=0.2)) + "\n[can.bus]")
    config.write_text(text + "\n[pipeline]\npublish = false\n")
    live, replayed = tmp_path / "live.jsonl", tmp_path / "replay.jsonl"
    # the replay first: its count of states is what the live daemon must reach before it is stopped (comparing what
    # both saw, not waiting for a quiet period, which a daemon held up on the loaded emulated CPU would fake)
    argv = ["--config", str(config), "--can", f"unit={LOG}", "--out", str(replayed), "--no-progress"]
    assert replay_cmd.run(_args(replay_cmd.configure, argv)) == 0
    expected = replayed.read_bytes().count(b"\n")
    handler = _Started()
    logging.getLogger("alphanav").addHandler(handler)
    player: dict[str, object] = {}

    def play() -> None:
        try:
            if not handler.started.wait(300.0):
                player["error"] = "the daemon did not start"
                return
            cmd = ["canplayer", "-I", str(LOG), f"{CHANNEL}=can0"]
            player["rc"] = subprocess.run(cmd, timeout=300, check=False).returncode
            _wait_lines(live, expected, timeout_s=600.0)  # the daemon worked off every frame played
        finally:
            os.kill(os.getpid(), signal.SIGTERM)  # what systemd would send: the daemon stops cleanly

    thread = threading.Thread(target=play, daemon=True)
    thread.start()
    try:
        status = run_cmd.run(_args(run_cmd.configure, ["--config", str(config), "--out", str(live)]))
    finally:
        logging.getLogger("alphanav").removeHandler(handler)
        thread.join(30.0)
    assert status == 0 and player.get("rc") == 0, player
    states = live.read_bytes()
    assert states.count(b"\n") > 250  # 2.5 s at 200 Hz, after a second of levelling
    assert states == replayed.read_bytes()
