"""sd_notify over a real Unix datagram socket standing in for systemd."""

from __future__ import annotations

import os
import socket
from pathlib import Path

from alphanav.tools.daemon.sdnotify import Notifier


def test_messages_arrive_as_datagrams(tmp_path: Path) -> None:
    path = tmp_path / "notify.sock"
    with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as server:
        server.bind(str(path))
        server.settimeout(2.0)
        env = {"NOTIFY_SOCKET": str(path), "WATCHDOG_USEC": "200000", "WATCHDOG_PID": str(os.getpid())}
        with Notifier(env) as n:
            assert n.enabled and n.watchdog_interval_s == 0.1
            n.ready("1 state published")
            assert n.watchdog(now=10.0)
            assert not n.watchdog(now=10.05)  # within the interval: no second ping
            assert n.watchdog(now=10.11)
            n.status("running\nsecond line dropped")
            n.stopping()
        got = [server.recv(4096).decode() for _ in range(5)]
    assert got == [
        "READY=1\nSTATUS=1 state published",
        "WATCHDOG=1",
        "WATCHDOG=1",
        "STATUS=running",
        "STOPPING=1",
    ]


def test_without_notify_socket_nothing_happens() -> None:
    n = Notifier({})
    assert not n.enabled
    n.ready()
    assert not n.watchdog()
    n.close()


def test_watchdog_for_another_pid_is_not_ours(tmp_path: Path) -> None:
    n = Notifier({"NOTIFY_SOCKET": str(tmp_path / "x"), "WATCHDOG_USEC": "1000", "WATCHDOG_PID": "1"})
    assert n.watchdog_interval_s is None
    n.send("READY=1")  # no listener: counted, not raised
    assert n.failures == 1
    n.close()
