"""Links: opening MAVLink connections from configuration, through pymavlink, and reading raw bytes from them.

``udpin:``, ``udpout:``, ``tcp:`` and ``tcpin:`` URLs are opened with ``mavutil.mavlink_connection``, serial
devices with ``mavutil.mavserial`` (which needs pyserial; the device path is passed explicitly so that
``mavlink_connection``'s guessing from the name cannot mistake it for a log file), ``.tlog`` files with
:class:`drivers.mavlink.tlog.TlogReader`. A link only moves bytes: every read returns chunks with their receive
time (``time.monotonic()``; a tlog's recorded stamps in replay), and framing happens in the decoder. That keeps
pymavlink's message parsing, and with it the process-wide dialect it would use (see
:mod:`drivers.mavlink.dialect`), out of the data path. Sockets are read directly where pymavlink's ``recv``
would hide a closed connection (its TCP classes print and return empty bytes on EOF).

Failures of the link itself (a refused connection, a reset, a vanished serial device, an unreadable file)
raise :class:`drivers.base.DriverError` with the cause chained; the source reopens the link with back-off.
"""

from __future__ import annotations

import contextlib
import os
import select
import socket
import stat
import time
from typing import Any, Protocol

from alphanav.drivers.base import DriverError
from alphanav.drivers.mavlink.config import LinkConfig
from alphanav.drivers.mavlink.tlog import TlogReader, log_counts
from alphanav.drivers.socket_stats import kernel_drops, receive_buffer

#: Datagrams (or stream reads) taken per read call at most, so one busy link cannot starve its caller.
MAX_CHUNKS_PER_READ = 256
#: tlog records per read call when replaying as fast as possible.
TLOG_RECORDS_PER_READ = 512
_STREAM_READ_SIZE = 1 << 16
_NET_PREFIXES = ("udpin:", "udpout:", "tcp:", "tcpin:")


class Link(Protocol):
    """What the source needs of a link."""

    url: str
    #: Each chunk holds whole frames (UDP datagrams, tlog records): frame it on its own.
    datagram: bool
    #: A log being replayed (no writing, no stall detection, receive times from the log).
    replay: bool

    def read(self, timeout: float) -> list[tuple[bytes, float]]:
        """Chunks of bytes with their receive times, waiting up to ``timeout`` s for the first."""
        ...

    def write(self, data: bytes) -> None:
        """Send ``data`` (best effort; a failure of the link raises DriverError)."""
        ...

    @property
    def ended(self) -> bool:
        """Nothing more will come (end of a log)."""
        ...

    def close(self) -> None:
        """Release the link."""
        ...


def link_kind(url: str) -> str:
    """``"udpin"``, ``"udpout"``, ``"tcp"``, ``"tcpin"``, ``"serial"`` or ``"tlog"``; ValueError when malformed."""
    for prefix in _NET_PREFIXES:
        if url.startswith(prefix):
            host, sep, port = url[len(prefix) :].rpartition(":")
            if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"link url {url!r}: expected {prefix}HOST:PORT")
            return prefix[:-1]
    if url.lower().endswith(".tlog"):
        return "tlog"
    if url.startswith("serial:"):
        return "serial"
    if ":" in url:
        raise ValueError(f"link url {url!r}: unknown scheme (udpin:, udpout:, tcp:, tcpin:, a device, a .tlog)")
    return "serial"


def _wait_readable(fd: Any, timeout: float) -> bool:
    try:
        readable, _, _ = select.select([fd], [], [], max(0.0, timeout))
    except (OSError, ValueError) as exc:  # a closed descriptor
        raise DriverError(f"link closed while waiting: {exc}") from exc
    return bool(readable)


def _mavutil() -> Any:
    # imported on first use: importing mavutil loads its own default dialect and sets MAVLINK_DIALECT
    from pymavlink import mavutil  # noqa: PLC0415 - deliberately lazy, see above

    return mavutil


def _connect(cfg: LinkConfig, failure: str, **options: Any) -> Any:
    """``mavutil.mavlink_connection`` of ``cfg.url``; DriverError ``failure url: cause`` when it fails."""
    try:
        return _mavutil().mavlink_connection(
            cfg.url, source_system=cfg.own_system_id, source_component=cfg.own_component_id, **options
        )
    except OSError as exc:
        raise DriverError(f"{failure} {cfg.url}: {exc}") from exc


#: The receive buffer asked for a UDP link's socket: the default (~208 KiB, each small datagram costing ~1 KiB of
#: it) holds ~0.1 s of a 1 kHz stream of two messages per epoch, so a reader thread held up that long on a loaded
#: machine lost datagrams; 4 MiB (Linux's default net.core.rmem_max) holds ~2 s.
UDP_RECEIVE_BUFFER_BYTES = 4 << 20


class UdpLink:
    """``udpin:`` (listen; answers go to the peers heard) or ``udpout:`` (send to a listener) via mavutil."""

    datagram = True
    replay = False

    def __init__(self, cfg: LinkConfig) -> None:
        self.url = cfg.url
        self._conn = _connect(cfg, "cannot open")
        with contextlib.suppress(OSError, AttributeError):  # best effort: the kernel caps it at net.core.rmem_max
            self._conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RECEIVE_BUFFER_BYTES)
        self._drops_seen = self._kernel_drops() or 0  # a new socket starts at 0

    def _kernel_drops(self) -> int | None:
        port = getattr(self._conn, "port", None)
        return kernel_drops(port) if isinstance(port, socket.socket) else None

    def receive_buffer_bytes(self) -> int | None:
        """The socket's receive buffer as the kernel reports it (None where there is no socket to ask)."""
        port = getattr(self._conn, "port", None)
        return receive_buffer(port) if isinstance(port, socket.socket) else None

    def new_kernel_drops(self) -> int:
        """Datagrams the kernel dropped for this socket since the last call (its receive buffer was full): lost
        before any byte of them was read, so only this counter knows."""
        drops = self._kernel_drops()
        if drops is None or drops <= self._drops_seen:
            return 0
        new, self._drops_seen = drops - self._drops_seen, drops
        return new

    def read(self, timeout: float) -> list[tuple[bytes, float]]:
        conn = self._conn
        if not _wait_readable(conn.port, timeout):
            return []
        out: list[tuple[bytes, float]] = []
        while len(out) < MAX_CHUNKS_PER_READ:
            try:
                data = conn.recv()  # one datagram; "" when none is waiting; remembers udpin peers for write()
            except OSError as exc:
                raise DriverError(f"{self.url}: {exc}") from exc
            if not data:
                break
            out.append((bytes(data), time.monotonic()))
        return out

    def write(self, data: bytes) -> None:
        self._conn.write(data)  # mavudp swallows socket errors (no listener yet): UDP is best effort

    @property
    def ended(self) -> bool:
        return False

    def close(self) -> None:
        self._conn.close()


class _StreamLink:
    """A byte stream: read the socket or device directly, so that EOF and resets are seen."""

    datagram = False
    replay = False
    url = ""

    def _fd(self) -> Any:
        raise NotImplementedError

    def _recv(self) -> bytes:
        raise NotImplementedError

    def read(self, timeout: float) -> list[tuple[bytes, float]]:
        if not _wait_readable(self._fd(), timeout):
            return []
        out: list[tuple[bytes, float]] = []
        while len(out) < MAX_CHUNKS_PER_READ:
            data = self._recv()
            if not data:
                break
            out.append((data, time.monotonic()))
        return out

    def _recv_socket(self, sock: socket.socket, closed: str) -> bytes:
        """What a non-blocking stream socket has; DriverError on errors and when the other end closed."""
        try:
            data = sock.recv(_STREAM_READ_SIZE)
        except BlockingIOError:
            return b""
        except OSError as exc:
            raise DriverError(f"{self.url}: {exc}") from exc
        if not data:
            raise DriverError(f"{self.url}: {closed}")
        return data

    def _send_socket(self, sock: socket.socket, data: bytes) -> None:
        try:
            sock.sendall(data)
        except BlockingIOError:
            pass  # the send buffer is full: drop a heartbeat rather than block the reader
        except OSError as exc:
            raise DriverError(f"{self.url}: {exc}") from exc

    @property
    def ended(self) -> bool:
        return False


class TcpLink(_StreamLink):
    """``tcp:HOST:PORT``: a client connection (mavutil.mavtcp, one connection attempt per open)."""

    def __init__(self, cfg: LinkConfig) -> None:
        self.url = cfg.url
        # retries=0: one attempt; the source does the retrying, with back-off, without blocking for seconds
        self._conn = _connect(cfg, "cannot connect", retries=0)
        self._sock: socket.socket = self._conn.port

    def _fd(self) -> Any:
        return self._sock

    def _recv(self) -> bytes:
        return self._recv_socket(self._sock, "connection closed by the peer")

    def write(self, data: bytes) -> None:
        self._send_socket(self._sock, data)

    def close(self) -> None:
        self._conn.close()


class TcpServerLink(_StreamLink):
    """``tcpin:HOST:PORT``: listen and serve one client (mavutil.mavtcpin); a client leaving is a link failure."""

    def __init__(self, cfg: LinkConfig) -> None:
        self.url = cfg.url
        self._conn = _connect(cfg, "cannot listen on")
        self._listen: socket.socket = self._conn.listen
        self._client: socket.socket | None = None

    def _fd(self) -> Any:
        return self._client if self._client is not None else self._listen

    def _recv(self) -> bytes:
        if self._client is None:
            try:
                client, _ = self._listen.accept()
            except BlockingIOError:
                return b""
            except OSError as exc:
                raise DriverError(f"{self.url}: accept failed: {exc}") from exc
            client.setblocking(False)
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._client = self._conn.port = client
            return b""
        return self._recv_socket(self._client, "the client closed the connection")

    def read(self, timeout: float) -> list[tuple[bytes, float]]:
        if self._client is None:  # accept first, then read what the client sent within the same call
            super().read(timeout)
            if self._client is None:
                return []
            timeout = 0.0
        return super().read(timeout)

    def write(self, data: bytes) -> None:
        if self._client is not None:
            self._send_socket(self._client, data)

    def close(self) -> None:
        self._conn.close()  # closes the client (self._conn.port) and the listening socket


class SerialLink(_StreamLink):
    """A serial device at a baud rate (mavutil.mavserial, pyserial)."""

    def __init__(self, cfg: LinkConfig) -> None:
        self.url = cfg.url
        device = cfg.url[len("serial:") :] if cfg.url.startswith("serial:") else cfg.url
        try:
            if stat.S_ISREG(os.stat(device).st_mode):
                raise DriverError(f"{device} is a regular file, not a serial device (a log must end in .tlog)")
        except FileNotFoundError as exc:
            raise DriverError(f"serial device {device} does not exist") from exc
        try:
            self._conn = _mavutil().mavserial(
                device, baud=cfg.baud, source_system=cfg.own_system_id, source_component=cfg.own_component_id
            )
        except ImportError as exc:
            raise DriverError("serial links need pyserial (pip install pyserial)") from exc
        except OSError as exc:  # serial.SerialException is an OSError
            raise DriverError(f"cannot open serial device {device}: {exc}") from exc
        self._port = self._conn.port

    def _fd(self) -> Any:
        return self._port.fileno()

    def _recv(self) -> bytes:
        try:
            waiting = self._port.in_waiting
            data = self._port.read(waiting) if waiting else b""
        except OSError as exc:
            raise DriverError(f"{self.url}: {exc}") from exc
        return bytes(data)

    def read(self, timeout: float) -> list[tuple[bytes, float]]:
        chunks = super().read(timeout)
        if not chunks and _wait_readable(self._fd(), 0.0):
            # readable with nothing waiting: data just arrived, or the device hung up (a USB adapter pulled, the
            # other end of a pty closed), which pyserial reports as a SerialException on read
            try:
                data = bytes(self._port.read(1))
            except OSError as exc:
                raise DriverError(f"{self.url}: {exc}") from exc
            if data:
                chunks.append((data, time.monotonic()))
        return chunks

    def write(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except OSError as exc:
            raise DriverError(f"{self.url}: {exc}") from exc

    def close(self) -> None:
        self._conn.close()


class TlogLink:
    """A ``.tlog`` replayed as fast as possible (``replay_speed`` 0) or at a multiple of the recorded pace."""

    datagram = True
    replay = True

    def __init__(self, cfg: LinkConfig, *, clock: Any = time.monotonic, sleep: Any = time.sleep) -> None:
        self.url = cfg.url
        self._reader = TlogReader(cfg.url)
        self._speed = cfg.replay_speed
        self._clock = clock
        self._sleep = sleep
        self._start: tuple[float, float] | None = None  # (host time, log time) of the first record
        self._held: list[tuple[bytes, float]] = []

    def read(self, timeout: float) -> list[tuple[bytes, float]]:
        if self._speed <= 0:
            return self._reader.read(TLOG_RECORDS_PER_READ)
        deadline = self._clock() + timeout
        out: list[tuple[bytes, float]] = []
        while True:
            if not self._held:
                self._held = self._reader.read(64)
                if not self._held:
                    return out
            stamp = self._held[0][1]
            if self._start is None:
                self._start = (self._clock(), stamp)
            due = self._start[0] + (stamp - self._start[1]) / self._speed
            now = self._clock()
            if due > now:
                if out or due > deadline:
                    if not out:
                        self._sleep(max(0.0, deadline - now))
                    return out
                self._sleep(due - now)
            out.append(self._held.pop(0))

    def write(self, data: bytes) -> None:
        pass  # a log is read-only

    def log_counts(self) -> dict[str, int]:
        """What the reader met: records, resynchronisations (and bytes skipped), record time jumps."""
        return log_counts(self._reader)

    @property
    def ended(self) -> bool:
        return not self._held and self._reader.ended

    def close(self) -> None:
        self._reader.close()


def open_link(cfg: LinkConfig) -> Link:
    """Open the link ``cfg`` describes; DriverError when it cannot be opened, ValueError when malformed."""
    kind = link_kind(cfg.url)
    if kind in ("udpin", "udpout"):
        return UdpLink(cfg)
    if kind == "tcp":
        return TcpLink(cfg)
    if kind == "tcpin":
        return TcpServerLink(cfg)
    if kind == "tlog":
        return TlogLink(cfg)
    return SerialLink(cfg)
