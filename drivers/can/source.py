"""A live CAN source: a python-can bus read through a :class:`~drivers.can.decoder.CanDecoder`.

:class:`CanSource` is what the daemon's reader thread calls: ``poll(timeout)`` returns the samples of the frames
received within ``timeout``; a bus that fails (``OSError``, the interface going down or away, bus-off reported by
error frames) is closed, reported in ``health()`` (:class:`~drivers.base.SourceHealth`), and reopened with the
shared back-off (:class:`~drivers.base.Reconnect`). The decoder keeps its
counts and sensor clocks across a reopen; the epochs pending when the bus failed are rejected
(``incomplete_epoch``) and the epoch counters start over (:meth:`CanDecoder.reset_sequences`), since no frame of
the next bus can complete them and a counter's step across an outage of unknown length means nothing. ``poll``
never raises for a bus failure; ``close()`` flushes the pending epochs into counted rejections.

On SocketCAN the socket's receive buffer can be set (``bus.receive_buffer_bytes``), and the frames the kernel
dropped because the buffer was full (a process too slow for its bus) are read from the socket after every batch
(:mod:`drivers.socket_stats`) and counted as the rejection ``kernel_overflow``: frames lost before any
check could see them.

Receive times are on the host's monotonic clock: python-can stamps frames with wall-clock epoch seconds (the
kernel's SO_TIMESTAMPNS on SocketCAN, ``time.time()`` on ``virtual``), which are moved onto ``time.monotonic()``
by the offset between the two clocks, read at every poll so that a wall-clock step does not move them, and held
between steps (:class:`~drivers.clocksync.WallToMonotonic`) so that a thread preempted between the two clock
reads does not move them either.
"""

from __future__ import annotations

import dataclasses
import socket
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any, Protocol

import can

from alphanav.drivers.base import LinkState, Reconnect, RejectionCounter, SourceHealth
from alphanav.drivers.can.config import BusConfig, CanConfig
from alphanav.drivers.can.decoder import CanDecoder
from alphanav.drivers.can.errors import BusErrorState
from alphanav.drivers.clocksync import WallToMonotonic
from alphanav.drivers.socket_stats import kernel_drops, receive_buffer, rmem_max, set_receive_buffer
from alphanav.estimator.samples import Sample


class FrameDecoder(Protocol):
    """What a bus source and a log replay need of a decoder: the DBC decoder, or another protocol's on CAN
    (:class:`drivers.dronecan.DroneCanDecoder`)."""

    bus_errors: BusErrorState
    #: Where a replay counts the parts of a log that are no frame (``bad_line``, ``damaged_log``).
    rejections: RejectionCounter

    def feed(self, msg: can.Message, time_receive: float, out: list[Sample]) -> None: ...

    def flush(self) -> None: ...

    def reset_sequences(self) -> None: ...

    def receive_filters(self) -> list[dict[str, int | bool]]: ...

    def health(self) -> dict[str, object]: ...

    def source_health(self, link: LinkState) -> SourceHealth: ...


class BusSourceConfig(Protocol):
    """A source configuration with a bus (:class:`CanConfig`, :class:`drivers.dronecan.DroneCanConfig`)."""

    @property
    def bus(self) -> BusConfig: ...

    @property
    def source(self) -> str: ...


#: Opens a bus from its configuration and the receive filters (None: receive everything).
BusFactory = Callable[[BusConfig, list[dict[str, Any]] | None], can.BusABC]

# A frame time stamp this far from "now" is not a wall-clock time (some interfaces count from their own start):
# the frame is stamped with the host's time of reception instead (and the fallback counted).
_TIMESTAMP_AHEAD_S = 0.5
_TIMESTAMP_BEHIND_S = 30.0


def open_bus(config: BusConfig, filters: list[dict[str, Any]] | None) -> can.BusABC:
    """Open the configured python-can bus, with ``ignore_config=True`` and the given receive filters.

    SocketCAN applies the filters in the kernel; interfaces without hardware or kernel filtering apply them in
    python-can (:meth:`can.BusABC.recv`), which still keeps foreign frames from the decoder.
    """
    kwargs: dict[str, Any] = {
        "interface": config.interface,
        "channel": config.channel,
        "ignore_config": True,
        "receive_own_messages": config.receive_own_messages,
        "can_filters": filters,
    }
    if config.fd:
        kwargs["fd"] = True
    if config.bitrate:
        kwargs["bitrate"] = config.bitrate
    if config.data_bitrate:
        kwargs["data_bitrate"] = config.data_bitrate
    return can.Bus(**kwargs)


class CanSource:
    """One live CAN bus decoded into samples; thread-safe ``health()``; a context manager.

    Parameters
    ----------
    config : CanConfig
        Decoder and bus configuration (another protocol's configuration with a ``bus``, given its ``decoder``).
    decoder : CanDecoder or FrameDecoder, optional
        The decoder to feed (by default a CanDecoder built from ``config``); it outlives bus reopens.
    bus_factory : callable, optional
        ``(BusConfig, filters) -> can.BusABC``; by default :func:`open_bus`.
    max_batch : int
        At most this many frames per ``poll`` (so a flooded bus still returns control).

    Raises
    ------
    ValueError
        At construction, for a configuration error: the DBC or map (see :class:`CanDecoder`), or an interface
        name python-can does not know. Failures of the bus itself are never raised: they are in ``health()``.
    """

    def __init__(
        self,
        config: CanConfig | BusSourceConfig,
        *,
        decoder: FrameDecoder | None = None,
        bus_factory: BusFactory = open_bus,
        max_batch: int = 2000,
    ) -> None:
        bus_cfg = config.bus
        if bus_cfg.interface not in can.VALID_INTERFACES:
            raise ValueError(
                f"bus.interface {bus_cfg.interface!r} is not a python-can interface; "
                f"known: {sorted(can.VALID_INTERFACES)}"
            )
        socketcan_errors = bus_cfg.error_frames == "socketcan" or (
            bus_cfg.error_frames == "auto" and bus_cfg.interface == "socketcan"
        )
        self.config = config
        if decoder is None:
            if not isinstance(config, CanConfig):
                raise TypeError("a configuration other than CanConfig needs its decoder")
            decoder = CanDecoder(config, decode_error_frames=socketcan_errors)
        self.decoder: FrameDecoder = decoder
        self._factory = bus_factory
        self._filters = self.decoder.receive_filters() if bus_cfg.kernel_filters else None
        self._max_batch = max_batch
        self._bus: can.BusABC | None = None
        self._poll_lock = threading.Lock()  # one poll at a time, read and decode: close() waits for it
        self._io_lock = threading.Lock()  # the bus: open, recv, shutdown
        self._state_lock = threading.Lock()  # the decoder and counters: feed vs health
        self._closed = threading.Event()
        self._bus_off_seen = self.decoder.bus_errors.bus_off_events
        #: The bus's state, opens, failures and back-off.
        self.link = Reconnect(bus_cfg.reopen_initial_s, bus_cfg.reopen_max_s, now=time.monotonic())
        self.timestamp_fallbacks = 0
        self._wall_offset = WallToMonotonic()
        self._socket: socket.socket | None = None  # the SocketCAN socket of the open bus, if it has one
        self._drops_seen = 0  # the kernel's drop counter of that socket when last read
        self.kernel_dropped = 0  # frames the kernel dropped, over every bus opened
        self.receive_buffer_bytes: int | None = None  # as the kernel reports it for the open socket
        self._try_open()

    # -- the bus ------------------------------------------------------------------------------------------------

    def _try_open(self) -> bool:
        try:
            bus = self._factory(self.config.bus, self._filters)
        except (can.CanError, OSError, ValueError, NotImplementedError) as exc:
            self._failed(f"open failed: {type(exc).__name__}: {exc}")
            return False
        self._bus = bus
        self._watch_socket(bus)
        self.link.opened()
        return True

    def _watch_socket(self, bus: can.BusABC) -> None:
        """The bus's SocketCAN socket (python-can's ``socket`` attribute): its receive buffer, drop counter base."""
        sock = getattr(bus, "socket", None)
        if not isinstance(sock, socket.socket):
            self._socket = None
            return
        want = self.config.bus.receive_buffer_bytes
        try:
            self.receive_buffer_bytes = set_receive_buffer(sock, want) if want else receive_buffer(sock)
        except OSError:
            self.receive_buffer_bytes = None
        self._socket = sock
        self._drops_seen = kernel_drops(sock) or 0  # a new socket starts at 0; an odd interface may not

    def _count_kernel_drops(self) -> None:
        """Frames the kernel dropped since the last read: counted as ``kernel_overflow`` (caller holds io_lock)."""
        sock = self._socket
        drops = kernel_drops(sock) if sock is not None else None
        if drops is None or drops <= self._drops_seen:
            return
        new, self._drops_seen = drops - self._drops_seen, drops
        cap = rmem_max()
        detail = (
            f"{new} frames dropped by the kernel: the socket's receive buffer ({self.receive_buffer_bytes} bytes) "
            f"was full; set bus.receive_buffer_bytes higher (net.core.rmem_max is {cap})"
        )
        with self._state_lock:
            self.kernel_dropped += new
            self.decoder.rejections.counts["kernel_overflow"] += new
            self.decoder.rejections.last_detail["kernel_overflow"] = detail

    def _failed(self, why: str) -> None:
        """Close the bus (if open), record why, and schedule the next open with exponential backoff."""
        bus, self._bus = self._bus, None
        if bus is not None:
            self._count_kernel_drops()  # what the kernel dropped before the failure
            self._socket = None
            try:
                bus.shutdown()
            except (can.CanError, OSError) as exc:
                why += f"; shutdown failed too: {exc}"
        self.link.failed(why, time.monotonic())

    # -- reading ------------------------------------------------------------------------------------------------

    def poll(self, timeout: float) -> list[Sample]:
        """Samples completed by the frames received within ``timeout`` s (or fewer, after ``max_batch`` frames).

        While the bus is down this waits (at most ``timeout``) for the next reopen attempt and makes it.
        """
        out: list[Sample] = []
        deadline = time.monotonic() + max(0.0, timeout)
        with self._poll_lock:  # held until the frames read are decoded, so close() cannot flush in between
            with self._io_lock:
                if self._closed.is_set():
                    return out
                if self._bus is None:
                    wait = min(deadline, self.link.next_attempt) - time.monotonic()
                    if wait > 0 and self._closed.wait(wait):
                        return out
                    if not self.link.due(time.monotonic()) or not self._try_open():
                        return out
                    if self.link.opens > 1:  # a reopen: nothing from before the failure can complete an epoch
                        with self._state_lock:
                            self.decoder.reset_sequences()
                frames = self._read(deadline)
            if frames:
                self._decode(frames, out)
        return out

    def _read(self, deadline: float) -> list[can.Message]:
        bus = self._bus
        assert bus is not None
        frames: list[can.Message] = []
        try:
            msg = bus.recv(timeout=max(0.0, deadline - time.monotonic()))
            while msg is not None:
                frames.append(msg)
                if len(frames) >= self._max_batch:
                    break
                msg = bus.recv(timeout=0.0)
        except (can.CanError, OSError, ValueError) as exc:
            self._failed(f"receive failed: {type(exc).__name__}: {exc}")
            return frames
        self._count_kernel_drops()
        return frames

    def _decode(self, frames: list[can.Message], out: list[Sample]) -> None:
        offset = self._wall_offset.offset()  # wall clock -> monotonic (held; see WallToMonotonic)
        now = time.monotonic()
        ahead, behind = now + _TIMESTAMP_AHEAD_S, now - _TIMESTAMP_BEHIND_S
        decoder = self.decoder
        with self._state_lock:
            data_frames = 0
            for msg in frames:
                t_rx = msg.timestamp + offset
                if not behind <= t_rx <= ahead:
                    t_rx = now
                    self.timestamp_fallbacks += 1
                decoder.feed(msg, t_rx, out)
                data_frames += not msg.is_error_frame
            errors = decoder.bus_errors
            if errors.bus_off_events > self._bus_off_seen:
                self._bus_off_seen = errors.bus_off_events
                bus_off = True
            else:
                bus_off = False
                if data_frames:
                    self.link.data_flowed()
                    if errors.state == "bus_off":  # frames arrive again: the controller recovered
                        errors.state = "error_active"
        if bus_off:
            with self._io_lock:
                if self._bus is not None:
                    self._failed("bus off (reported by an error frame)")

    # -- health, closing ----------------------------------------------------------------------------------------

    def health(self) -> SourceHealth:
        """The decoder's counts plus the bus: state, opens, failures, the latest error, the next attempt."""
        with self._state_lock:
            report = self.decoder.source_health(self.link.state)
        cfg, link = self.config.bus, self.link
        detail = dict(report.detail)
        detail["bus"] = {
            "interface": cfg.interface,
            "channel": cfg.channel,
            "last_error_time": link.last_error_time,
            "kernel_filters": self._filters is not None,
            "timestamp_fallbacks": self.timestamp_fallbacks,
            "wall_clock_steps": self._wall_offset.steps,
            "receive_buffer_bytes": self.receive_buffer_bytes,
        }
        counts = {**report.counts, "kernel_dropped": self.kernel_dropped}
        return dataclasses.replace(
            report,
            opens=link.opens,
            failures=link.failures,
            last_error=link.last_error,
            reopen_in_s=link.reopen_in_s(time.monotonic()),
            counts=counts,
            detail=detail,
        )

    def close(self) -> None:
        """Shut the bus down and count the pending epochs as rejected.

        Waits for a running ``poll`` to return (at most its timeout: a poll waiting to reopen the bus returns at
        once), so the frames it read are decoded before the flush and no epoch is left pending after ``close``.
        """
        self._closed.set()
        with self._poll_lock:
            with self._io_lock:
                bus, self._bus = self._bus, None
                if bus is not None:
                    try:
                        bus.shutdown()
                    except (can.CanError, OSError) as exc:
                        self.link.last_error = f"shutdown failed: {exc}"
                self.link.closed()
            with self._state_lock:
                self.decoder.flush()

    def __enter__(self) -> CanSource:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
