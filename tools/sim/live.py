"""Live mode: the simulated frames and packets sent at real-time pace onto a python-can bus and a MAVLink UDP link.

:func:`timed_items` turns simulation chunks into one time-ordered stream of CAN frames and MAVLink packets (the
same ones the log files hold). :class:`LiveSender` sends such a stream from a background thread, pacing each
item at its transmit time (scaled by ``speed``); it is what the daemon's demo and the end-to-end tests start::

    with LiveSender(Simulator("car-figure8", duration_s=3600.0), can_link=CanLink(channel="demo"),
                    udp=UdpLink(port=14550)) as sender:
        ...  # the daemon receives; sender.stop() or leaving the block ends it

The simulation runs lazily in the sender's thread, one chunk ahead, so an hour-long run needs no memory up front.
"""

from __future__ import annotations

import socket
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Protocol

import can

from .can_out import CanEncoder
from .mavlink_out import MavlinkEncoder
from .simulate import SimResult, Simulator
from .timeline import Reorderer, Timed


class FrameEncoder(Protocol):
    """What turns simulation chunks into timed CAN frames (:class:`~.can_out.CanEncoder`,
    :class:`~.dronecan_out.DroneCanEncoder`, :class:`Frames`)."""

    def encode(self, result: SimResult) -> list[Timed[can.Message]]: ...


class Frames:
    """Several encoders' frames on one bus (e.g. alphanav.dbc IMU frames and a DroneCAN GNSS node)."""

    def __init__(self, *encoders: FrameEncoder) -> None:
        self.encoders = encoders

    def encode(self, result: SimResult) -> list[Timed[can.Message]]:
        # the encoder's index in the rank: equal times from two encoders come in a fixed order
        return [
            Timed(it.time_s, (*it.rank, i), it.item) for i, e in enumerate(self.encoders) for it in e.encode(result)
        ]


@dataclass(frozen=True)
class CanLink:
    """A python-can bus to send on (``virtual`` by default: in-process, for tests and the demo)."""

    interface: str = "virtual"
    channel: str = "alphanav"
    bitrate: int = 0  # 0: leave the interface's default
    #: Stamp each frame with the wall-clock time it was due, not the time it went out (``virtual`` only, whose
    #: receivers get the sender's stamps): a sender thread that stalls on a loaded machine then changes no
    #: receive time the decoder sees, so a live run decodes as its log replays (the tests' comparison).
    scheduled_stamps: bool = False


@dataclass(frozen=True)
class UdpLink:
    """A MAVLink UDP destination (pymavlink's ``udpout:host:port``)."""

    host: str = "127.0.0.1"
    port: int = 14550


def timed_items(
    chunks: Iterable[SimResult],
    *,
    can_encoder: FrameEncoder | None = None,
    mavlink_encoder: MavlinkEncoder | None = None,
) -> Iterator[Timed[can.Message | bytes]]:
    """CAN frames (``can.Message``) and MAVLink packets (``bytes``) of the chunks, in transmit-time order.

    Items of equal time come IMU before GPS and CAN before MAVLink.
    """
    order: Reorderer[can.Message | bytes] = Reorderer()
    for chunk in chunks:
        items: list[Timed[can.Message | bytes]] = []
        if can_encoder is not None:
            items.extend(Timed(it.time_s, (*it.rank, 0), it.item) for it in can_encoder.encode(chunk))
        if mavlink_encoder is not None:
            items.extend(Timed(it.time_s, (*it.rank, 1), it.item) for it in mavlink_encoder.encode(chunk))
        safe = (int(chunk.imu.seq[-1]) + 1) / chunk.config.rate_hz
        yield from order.push(items, safe)
    yield from order.flush()


class LiveSender:
    """Sends a simulation live from a thread: ``start()``, ``stop()``, or use it as a context manager.

    Parameters
    ----------
    source : Simulator, SimResult or iterable of SimResult
        What to send (a Simulator is run lazily, ``chunk_s`` at a time).
    can_link : CanLink or None
        Bus to send the CAN frames on (opened by the sender, closed when it ends); None: no CAN.
    udp : UdpLink or None
        Destination of the MAVLink packets; None: no MAVLink.
    speed : float
        Pace relative to real time (2.0: twice as fast).
    chunk_s : float
        Simulation chunk length when ``source`` is a Simulator, s.
    can_encoder, mavlink_encoder : optional
        The encoders to use (by default :class:`~.can_out.CanEncoder` and :class:`~.mavlink_out.MavlinkEncoder`
        with their defaults), e.g. ``MavlinkEncoder(gps_message="HIL_GPS", include_imu=False)``; any
        :class:`FrameEncoder` for CAN (:class:`Frames` for several on one bus).
    can_key : callable, optional
        Counts the CAN frames sent by ``can_key(frame)`` in :attr:`sent_can_by` (e.g. by the receiver that reads
        them, when receivers on one bus each read only some frames).
    """

    def __init__(
        self,
        source: Simulator | SimResult | Iterable[SimResult],
        *,
        can_link: CanLink | None = None,
        udp: UdpLink | None = None,
        speed: float = 1.0,
        chunk_s: float = 1.0,
        can_encoder: FrameEncoder | None = None,
        mavlink_encoder: MavlinkEncoder | None = None,
        can_key: Callable[[can.Message], str] | None = None,
    ) -> None:
        if can_link is None and udp is None:
            raise ValueError("LiveSender needs a CAN link, a UDP link or both")
        if not speed > 0.0:
            raise ValueError(f"speed must be > 0, got {speed}")
        if can_link is not None and can_link.scheduled_stamps and can_link.interface != "virtual":
            raise ValueError(f"CanLink.scheduled_stamps needs the virtual interface, not {can_link.interface!r}")
        if isinstance(source, Simulator):
            self._chunks: Iterable[SimResult] = source.chunks(chunk_s)
        elif isinstance(source, SimResult):
            self._chunks = (source,)
        else:
            self._chunks = source
        self.can_link, self.udp, self.speed = can_link, udp, speed
        self._can_encoder, self._mavlink_encoder = can_encoder, mavlink_encoder
        self._can_key = can_key
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        #: Frames and packets sent so far.
        self.sent_can = 0
        self.sent_mavlink = 0
        #: CAN frames sent so far by ``can_key`` (empty without one); written by the sending thread only.
        self.sent_can_by: Counter[str] = Counter()
        #: The exception that ended the thread, if any.
        self.error: BaseException | None = None

    def start(self) -> LiveSender:
        """Open the links and start sending in a daemon thread; returns self."""
        if self._thread is not None:
            raise RuntimeError("LiveSender already started")
        bus = None
        if self.can_link is not None:
            kwargs: dict[str, Any] = {"bitrate": self.can_link.bitrate} if self.can_link.bitrate else {}
            if self.can_link.scheduled_stamps:
                kwargs["preserve_timestamps"] = True
            bus = can.Bus(
                interface=self.can_link.interface, channel=self.can_link.channel, ignore_config=True, **kwargs
            )
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if self.udp is not None else None
        self._thread = threading.Thread(target=self._run, args=(bus, sock), name="alphanav-sim-live", daemon=True)
        self._thread.start()
        return self

    def _run(self, bus: can.BusABC | None, sock: socket.socket | None) -> None:
        items = timed_items(
            self._chunks,
            can_encoder=(self._can_encoder or CanEncoder()) if bus is not None else None,
            mavlink_encoder=(self._mavlink_encoder or MavlinkEncoder()) if sock is not None else None,
        )
        stamp = self.can_link is not None and self.can_link.scheduled_stamps
        key = self._can_key
        try:
            t0: float | None = None
            wall0 = 0.0  # time.time() of t0: the scheduled stamps' origin
            for it in items:
                if t0 is None:
                    t0 = time.monotonic() - it.time_s / self.speed
                    wall0 = time.time() - it.time_s / self.speed
                delay = t0 + it.time_s / self.speed - time.monotonic()
                if delay > 0.0 and self._stop.wait(delay):
                    break
                if self._stop.is_set():
                    break
                if isinstance(it.item, can.Message):
                    assert bus is not None
                    if stamp:
                        it.item.timestamp = wall0 + it.time_s / self.speed
                    bus.send(it.item)
                    self.sent_can += 1
                    if key is not None:
                        self.sent_can_by[key(it.item)] += 1
                else:
                    assert sock is not None and self.udp is not None
                    sock.sendto(it.item, (self.udp.host, self.udp.port))
                    self.sent_mavlink += 1
        except BaseException as exc:  # reported through .error and re-raised by join()
            self.error = exc
        finally:
            if bus is not None:
                bus.shutdown()
            if sock is not None:
                sock.close()

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def join(self, timeout: float | None = None) -> bool:
        """Wait for the end of the stream; True if it ended. Re-raises an error of the sending thread."""
        if self._thread is None:
            raise RuntimeError("LiveSender not started")
        self._thread.join(timeout)
        if self.error is not None:
            raise RuntimeError("the live sender failed") from self.error
        return not self._thread.is_alive()

    def stop(self, timeout: float = 5.0) -> None:
        """Stop sending, close the links and wait for the thread (at most ``timeout`` s)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout)

    def __enter__(self) -> LiveSender:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()
