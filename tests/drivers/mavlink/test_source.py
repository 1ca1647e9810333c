"""MavlinkSource's own logic: reopening with back-off, closing, health from other threads."""

from __future__ import annotations

import itertools
import socket
import threading
import time
from contextlib import closing

import pytest

from alphanav.drivers.base import DriverError, LinkState
from alphanav.drivers.mavlink import LinkConfig, MavlinkConfig, MavlinkSource
from alphanav.drivers.mavlink.links import Link, open_link
from tests.drivers.mavlink.mavsend import Sender


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_failed_opens_back_off_doubling_up_to_the_maximum(monkeypatch: pytest.MonkeyPatch) -> None:
    """The schedule of attempts, on a fake clock; the link opener stands for a peer that is not up."""
    clock = _Clock()
    attempts: list[float] = []

    def opener(cfg: LinkConfig) -> Link:
        attempts.append(clock.now)
        raise DriverError("cannot connect tcp:127.0.0.1:9: refused")

    cfg = MavlinkConfig(link=LinkConfig(url="tcp:127.0.0.1:9", reopen_initial_s=0.1, reopen_max_s=0.5))
    src = MavlinkSource(cfg, clock=clock, link_opener=opener)
    monkeypatch.setattr(src, "_wait", lambda s: setattr(clock, "now", clock.now + s))  # waits on the fake clock
    for _ in range(100):  # 5 s of polling
        src.poll(0.05)
    gaps = [round(b - a, 3) for a, b in itertools.pairwise(attempts)]
    assert gaps[:4] == [0.1, 0.2, 0.4, 0.5] and set(gaps[4:]) == {0.5}
    health = src.health()
    assert health.link is LinkState.DOWN and health.failures == len(attempts) and health.opens == 0
    assert "refused" in health.last_error and 0.0 <= health.reopen_in_s <= 0.5
    src.close()


def _udp_source() -> tuple[MavlinkSource, int]:
    with closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    return MavlinkSource(MavlinkConfig(link=LinkConfig(url=f"udpin:127.0.0.1:{port}"))), port


def test_close_is_idempotent_and_a_closed_source_returns_nothing() -> None:
    src, _ = _udp_source()
    assert src.health().link is LinkState.UP
    src.close()
    src.close()
    assert src.poll(0.01) == [] and src.health().link is LinkState.CLOSED


def test_health_may_be_read_from_another_thread_while_polling() -> None:
    src, port = _udp_source()
    errors: list[BaseException] = []
    stop = threading.Event()

    def reader() -> None:
        try:
            while not stop.is_set():
                src.poll(0.01)
        except BaseException as exc:  # reported below
            errors.append(exc)

    thread = threading.Thread(target=reader)
    thread.start()
    s = Sender()
    with closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as tx:
        reports = []
        for k in range(300):
            tx.sendto(s.highres_imu(1000 * (k + 1)), ("127.0.0.1", port))
            tx.sendto(s.heartbeat(), ("127.0.0.1", port))
            reports.append(src.health())
    stop.set()
    thread.join(5.0)
    src.close()
    assert not errors
    assert all(r.link is LinkState.UP for r in reports)
    messages = [r.detail["messages"] for r in reports]
    assert messages == sorted(messages)  # counters only grow


def test_close_during_a_slow_reopen_closes_the_new_link() -> None:
    """A reopen that takes 0.3 s (TCP SYN retries, a serial device) while close() is called from another thread:
    the link it opens is closed, not left open behind a closed source. The link is a real UDP socket."""
    with closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    opened: list[Link] = []
    connecting = threading.Event()

    def slow_opener(cfg: LinkConfig) -> Link:
        if not opened and not connecting.is_set():
            connecting.set()
            raise DriverError("peer not up yet")  # the first open fails: poll() will reopen
        time.sleep(0.3)
        opened.append(open_link(cfg))
        return opened[-1]

    cfg = MavlinkConfig(link=LinkConfig(url=f"udpin:127.0.0.1:{port}", reopen_initial_s=0.01))
    src = MavlinkSource(cfg, link_opener=slow_opener)
    time.sleep(0.02)
    reader = threading.Thread(target=src.poll, args=(0.05,))
    reader.start()
    time.sleep(0.1)
    src.close()
    reader.join(2.0)
    assert not reader.is_alive()
    assert src.health().link is LinkState.CLOSED
    assert len(opened) == 1 and opened[0]._conn.port.fileno() == -1  # type: ignore[attr-defined]


def test_close_interrupts_the_back_off_wait_of_a_poll() -> None:
    def opener(cfg: LinkConfig) -> Link:
        raise DriverError("cannot connect tcp:127.0.0.1:9: refused")

    cfg = MavlinkConfig(link=LinkConfig(url="tcp:127.0.0.1:9", reopen_initial_s=5.0, reopen_max_s=5.0))
    src = MavlinkSource(cfg, link_opener=opener)
    reader = threading.Thread(target=src.poll, args=(3.0,))
    start = time.monotonic()
    reader.start()
    time.sleep(0.05)
    src.close()
    reader.join(2.0)
    assert not reader.is_alive() and time.monotonic() - start < 1.0


def test_datagrams_the_kernel_drops_are_counted_as_kernel_overflow() -> None:
    """A reader that fell behind a full receive buffer: the datagrams the kernel dropped never reach the driver,
    so only the socket's drop counter knows; every datagram sent is then read or counted as dropped."""
    src, port = _udp_source()
    link = src._link
    assert link is not None
    link._conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1)  # type: ignore[attr-defined]  # the minimum
    s = Sender()
    sent = 400
    with closing(socket.socket(socket.AF_INET, socket.SOCK_DGRAM)) as tx:
        for k in range(sent):  # delivered (or dropped) by the time sendto returns: loopback, no reader running
            tx.sendto(s.highres_imu(1000 * (k + 1)), ("127.0.0.1", port))
    end = time.monotonic() + 30.0  # a hang guard: the loop ends when every datagram is accounted for
    while src.health().frames + src.kernel_dropped < sent and time.monotonic() < end:
        src.poll(0.01)
    health = src.health()
    src.close()
    assert 0 < src.kernel_dropped < sent and health.frames + src.kernel_dropped == sent
    assert health.counts["kernel_dropped"] == src.kernel_dropped
    assert health.rejected["kernel_overflow"] == src.kernel_dropped
    assert "dropped by the kernel" in health.rejected_detail["kernel_overflow"]
