"""``alphanav run`` as a subprocess for the tests: its structured log lines parsed as they come, a Zenoh
subscriber beside it, and a fake systemd notify socket."""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from alphanav.bridge.client import NavSubscriber, ReceivedState
from alphanav.bridge.session import SessionConfig, open_session

ROOT = Path(__file__).resolve().parents[2]
_PAIR = re.compile(r'([\w.]+)=("(?:[^"\\]|\\.)*"|\S*)')


def parse_line(line: str) -> dict[str, str]:
    """The ``key=value`` pairs of one log line (quoted values unquoted)."""
    out = {}
    for key, raw in _PAIR.findall(line):
        quoted = raw.startswith('"')
        out[key] = raw[1:-1].replace('\\"', '"').replace("\\n", "\n").replace("\\\\", "\\") if quoted else raw
    return out


class DaemonProcess:
    """``python -m alphanav.tools.cli run ARGS`` with its stderr events and stdout collected on threads."""

    def __init__(self, *args: str, env: dict[str, str] | None = None) -> None:
        full_env = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
        full_env.pop("JOURNAL_STREAM", None)
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "alphanav.tools.cli", "run", *args],
            cwd=ROOT,
            env=full_env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.events: list[dict[str, str]] = []
        self.stderr: list[str] = []
        self.stdout: list[str] = []
        self._cond = threading.Condition()
        self._threads = [
            threading.Thread(target=self._read_stderr, daemon=True),
            threading.Thread(target=self._read_stdout, daemon=True),
        ]
        for t in self._threads:
            t.start()

    def _read_stderr(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            with self._cond:
                self.stderr.append(line)
                if "event=" in line:
                    self.events.append(parse_line(line))
                self._cond.notify_all()

    def _read_stdout(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.stdout.append(line)

    def wait_event(self, name: str, timeout_s: float = 30.0) -> dict[str, str]:
        """The first event ``name``; fails with the log on timeout or when the process ends without it."""

        def find() -> dict[str, str] | None:
            return next((e for e in self.events if e.get("event") == name), None)

        deadline = time.monotonic() + timeout_s
        with self._cond:
            while (found := find()) is None:
                left = deadline - time.monotonic()
                if left <= 0 or (self.proc.poll() is not None and not self._threads[0].is_alive()):
                    pytest.fail(f"no event {name!r} within {timeout_s} s; log:\n{''.join(self.stderr[-40:])}")
                self._cond.wait(min(left, 0.2))
        return found

    def events_named(self, name: str) -> list[dict[str, str]]:
        with self._cond:
            return [e for e in self.events if e.get("event") == name]

    def wait(self, timeout_s: float = 30.0) -> int:
        """Wait for the exit; returns the status (kills and fails on timeout)."""
        try:
            rc = self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait(10)
            pytest.fail(f"the daemon did not exit within {timeout_s} s; log:\n{''.join(self.stderr[-40:])}")
        for t in self._threads:
            t.join(10)
        return rc

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        for t in self._threads:
            t.join(10)
        for stream in (self.proc.stdout, self.proc.stderr):
            if stream is not None:
                stream.close()


@contextmanager
def daemon_process(*args: str, env: dict[str, str] | None = None) -> Iterator[DaemonProcess]:
    proc = DaemonProcess(*args, env=env)
    try:
        yield proc
    finally:
        proc.close()


@contextmanager
def subscriber(
    endpoint: str, vehicle: str, tmp_path: Path, on_state: Callable[[ReceivedState], None]
) -> Iterator[NavSubscriber]:
    """A NavSubscriber in this process, connected to ``endpoint`` (multicast scouting off)."""
    quick = tmp_path / "quick_open.json5"
    quick.write_text("{ open: { return_conditions: { connect_scouted: false } } }\n")
    cfg = SessionConfig(connect=(endpoint,), listen=(), multicast_scouting=False, zenoh_config_file=str(quick))
    with open_session(cfg) as session, NavSubscriber(session, vehicle=vehicle, on_state=on_state) as sub:
        yield sub


class NotifySocket:
    """A Unix datagram socket standing in for systemd's ``$NOTIFY_SOCKET``; collects the messages."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        self.sock.bind(str(path))
        self.sock.settimeout(0.2)
        self.messages: list[list[str]] = []  # each datagram's KEY=VALUE lines

    def receive_until(self, predicate: Callable[[list[list[str]]], bool], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while not predicate(self.messages):
            if time.monotonic() > deadline:
                return False
            try:
                self.messages.append(self.sock.recv(4096).decode().splitlines())
            except TimeoutError:
                continue
        return True

    def index(self, assignment: str, after: int = -1) -> int | None:
        """Index of the first datagram after ``after`` holding ``assignment`` (``READY=1``) or a ``KEY=`` prefix."""
        for i in range(after + 1, len(self.messages)):
            if any(
                line == assignment or (assignment.endswith("=") and line.startswith(assignment))
                for line in self.messages[i]
            ):
                return i
        return None

    def close(self) -> None:
        self.sock.close()


def received_as_dict(r: ReceivedState) -> dict[str, Any]:
    """A received state as the dict :func:`tests.integration.daemon_helpers.judge` reads."""
    st = r.to_nav_state()
    return {"time": st.time, "lat": st.lat, "lon": st.lon, "height": st.height, "std": st.std}
