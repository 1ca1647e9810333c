"""The kernel's drop counter and receive buffer of a socket (drivers/socket_stats.py), and the CAN source
counting what the kernel dropped as ``kernel_overflow``.

This kernel has no CAN, but SO_MEMINFO and SO_RCVBUF behave the same on every socket family: a UDP socket on
loopback, whose datagrams are delivered (or dropped) within the sender's ``sendto``, stands in for the raw CAN
socket. The vcan0 test in tests/integration/test_can_vcan.py does the same on a real SocketCAN socket.
"""

from __future__ import annotations

import socket
from collections.abc import Iterator

import can
import pytest

from alphanav.drivers.can import BusConfig, CanConfig, CanSource
from alphanav.drivers.socket_stats import kernel_drops, receive_buffer, set_receive_buffer
from tests.drivers.can_golden import SOURCE

SENT = 300  # below the kernel's per-CPU backlog (netdev_max_backlog, 1000): every drop is the socket's


@pytest.fixture
def udp_pair() -> Iterator[tuple[socket.socket, socket.socket]]:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setblocking(False)
    yield rx, tx
    rx.close()
    tx.close()


def _flood(rx: socket.socket, tx: socket.socket, n: int = SENT) -> None:
    for i in range(n):
        tx.sendto(i.to_bytes(16, "little"), rx.getsockname())


def _drain(rx: socket.socket) -> int:
    got = 0
    while True:
        try:
            rx.recv(64)
        except BlockingIOError:
            return got
        got += 1


def test_a_full_receive_buffer_drops_and_the_counter_says_how_many(
    udp_pair: tuple[socket.socket, socket.socket],
) -> None:
    rx, tx = udp_pair
    assert kernel_drops(rx) == 0
    small = set_receive_buffer(rx, 1)  # the kernel's minimum
    assert 0 < small < receive_buffer(tx)
    _flood(rx, tx)
    dropped = kernel_drops(rx)
    received = _drain(rx)
    assert dropped is not None and dropped > 0 and received > 0
    assert received + dropped == SENT


def test_a_larger_buffer_is_granted_and_reported_doubled(udp_pair: tuple[socket.socket, socket.socket]) -> None:
    rx, _ = udp_pair
    granted = set_receive_buffer(rx, 1 << 20)  # as root SO_RCVBUFFORCE passes net.core.rmem_max
    assert granted == receive_buffer(rx) >= 1 << 20


def test_a_closed_socket_gives_no_count() -> None:
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as unix:
        unix.close()  # a closed socket: getsockopt fails
        assert kernel_drops(unix) is None


class _BusWithSocket(can.BusABC):
    """python-can's virtual bus, exposing a real kernel socket as its ``socket`` (as SocketcanBus does)."""

    def __init__(self, sock: socket.socket) -> None:
        self._inner = can.Bus(interface="virtual", channel="socket-stats", ignore_config=True)
        self.socket = sock
        super().__init__(channel="socket-stats")

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self._inner.recv(timeout), False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._inner.send(msg, timeout)

    def shutdown(self) -> None:
        self._inner.shutdown()
        super().shutdown()


def test_the_can_source_counts_the_kernels_drops_as_kernel_overflow(
    udp_pair: tuple[socket.socket, socket.socket],
) -> None:
    rx, tx = udp_pair
    config = CanConfig(
        source=SOURCE, bus=BusConfig(interface="virtual", channel="socket-stats", receive_buffer_bytes=1)
    )
    with CanSource(config, bus_factory=lambda _cfg, _filters: _BusWithSocket(rx)) as src:
        assert src.health().counts["kernel_dropped"] == 0
        _flood(rx, tx)
        expected = kernel_drops(rx)
        assert expected
        src.poll(0.0)
        health = src.health()
    assert health.counts["kernel_dropped"] == expected
    assert health.rejected["kernel_overflow"] == expected
    assert "receive buffer" in health.rejected_detail["kernel_overflow"]
    assert health.detail["bus"]["receive_buffer_bytes"] == receive_buffer(rx)


def test_a_bus_without_a_socket_reports_no_buffer_and_no_drops() -> None:
    config = CanConfig(source=SOURCE, bus=BusConfig(interface="virtual", channel="no-socket"))
    with CanSource(config) as src:
        src.poll(0.0)
        health = src.health()
    assert health.counts["kernel_dropped"] == 0 and "kernel_overflow" not in health.rejected
    assert health.detail["bus"]["receive_buffer_bytes"] is None
