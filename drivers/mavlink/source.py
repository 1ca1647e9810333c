"""MavlinkSource: a configured MAVLink link as a source of samples, for the daemon's reader threads.

::

    with MavlinkSource(MavlinkConfig(link=LinkConfig(url="udpin:0.0.0.0:14550"))) as src:
        while running:
            for sample in src.poll(0.1):
                queue.put(sample)
            status = src.health()

:meth:`MavlinkSource.poll` waits up to its timeout for bytes, decodes them (:mod:`drivers.mavlink.decoder`) and
returns the samples; it never raises for anything on the wire, nor for a failure of the link: a link that fails
(a connection refused or reset, a serial device unplugged) is closed, reported in :meth:`~MavlinkSource.health`,
and reopened after the shared back-off (:class:`~drivers.base.Reconnect`), doubling from ``reopen_initial_s`` to
``reopen_max_s``. A live link with no
accepted message for ``stall_timeout_s`` is reported as stalled. On live links the source sends a HEARTBEAT
and a TIMESYNC request once a second by default (signed when signing is configured). A tlog link ends:
:attr:`~MavlinkSource.ended` becomes True once every record has been decoded.

``poll`` is meant for one reader thread; ``health`` and ``close`` may be called from any thread.
"""

from __future__ import annotations

import contextlib
import threading
import time
from collections.abc import Callable
from types import TracebackType
from typing import Any

from alphanav.drivers.base import DriverError, LinkState, Reconnect, SourceHealth
from alphanav.drivers.mavlink.config import MavlinkConfig
from alphanav.drivers.mavlink.decoder import MavlinkDecoder
from alphanav.drivers.mavlink.dialect import mavlink, new_mavlink
from alphanav.drivers.mavlink.links import UDP_RECEIVE_BUFFER_BYTES, Link, UdpLink, link_kind, open_link
from alphanav.drivers.mavlink.signing import signing_timestamp
from alphanav.drivers.mavlink.tlog_batch import BatchTlogLink, RecordRun, RunFeeder
from alphanav.drivers.socket_stats import rmem_max
from alphanav.estimator.samples import Sample


class _LinkWriter:
    """The ``file`` of the sending MAVLink object: writes packed messages to the current link."""

    def __init__(self) -> None:
        self.link: Link | None = None

    def write(self, data: bytes) -> None:
        if self.link is not None:
            self.link.write(data)


class MavlinkSource:
    """Samples from one configured MAVLink link (see the module docstring).

    Parameters
    ----------
    config : MavlinkConfig
    clock : callable
        Host monotonic time in seconds (``time.monotonic``): back-off, stall detection, sending.
    wall_clock : callable
        UNIX time in seconds, for MAVLink signing timestamps.
    link_opener : callable
        Opens a link from its configuration (:func:`drivers.mavlink.links.open_link`).
    """

    def __init__(
        self,
        config: MavlinkConfig,
        *,
        clock: Callable[[], float] = time.monotonic,
        wall_clock: Callable[[], float] = time.time,
        link_opener: Callable[[Any], Link] = open_link,
    ) -> None:
        link_kind(config.link.url)  # a malformed url fails here, at start-up
        self.config = config
        self._clock = clock
        self._open_link = link_opener
        self._replay = config.link.is_tlog
        self.decoder = MavlinkDecoder(config, replay=self._replay, wall_clock=wall_clock)
        self._lock = threading.Lock()
        self._link: Link | None = None
        self._writer = _LinkWriter()
        self._mav = new_mavlink(
            self._writer, system_id=config.link.own_system_id, component_id=config.link.own_component_id
        )
        if config.signing is not None:
            signing = self._mav.signing
            signing.secret_key = config.signing.secret_key()
            signing.link_id = config.signing.link_id
            signing.sign_outgoing = True
            signing.timestamp = signing_timestamp(wall_clock())
        self._closed = threading.Event()  # set by close(); waits on it end at once then
        #: The link's state, opens, failures and back-off.
        self.link = Reconnect(config.link.reopen_initial_s, config.link.reopen_max_s, now=clock())
        self._ended = False
        self._opened_at = 0.0
        self._stalled = False
        self._stalls = 0
        self._next_heartbeat = 0.0
        self._next_timesync = 0.0
        self._sent = 0
        self._log_counts: dict[str, int] | None = None  # a tlog's reader counts, once read to its end
        #: What fed the runs of a tlog read by :class:`~drivers.mavlink.tlog_batch.BatchTlogLink` (None otherwise).
        self.run_feeder: RunFeeder | None = None
        #: Datagrams the kernel dropped for a UDP link's socket (its receive buffer was full), over every link
        #: opened: counted as ``kernel_overflow``; the daemon flags the states after it (``INPUT_DROPPED``).
        self.kernel_dropped = 0
        self._try_open()

    # -- link management ---------------------------------------------------------------------------------

    def _try_open(self) -> None:
        """Open the link (outside the lock: a connect may take seconds) and install it, unless closed meanwhile."""
        try:
            link = self._open_link(self.config.link)
        except DriverError as exc:
            with self._lock:
                if not self._closed.is_set():
                    self._failed(exc)
            return
        with self._lock:
            if not self._closed.is_set():
                now = self._clock()
                self._link = self._writer.link = link
                self.link.opened()
                self._opened_at = now
                self._stalled = False
                self._next_heartbeat = self._next_timesync = now
                return
        with contextlib.suppress(OSError):  # close() ran while the link was opening: it must not outlive it
            link.close()

    def _wait(self, seconds: float) -> None:
        """Wait ``seconds``, or less when ``close()`` is called meanwhile."""
        self._closed.wait(seconds)

    def _failed(self, exc: DriverError) -> list[Sample]:
        """Close a failed link and schedule the next attempt; returns what its last bytes still decode to.

        The bytes a stream link left in the framer cannot be continued by the next connection: the frames
        among them are decoded now and an incomplete one is counted as ``truncated``.
        """
        samples = self.decoder.finish(self._clock()) if self._link is not None else []
        if self._link is not None:
            with contextlib.suppress(OSError):  # the link is already broken; nothing more to release
                self._link.close()
        self._link = self._writer.link = None
        why = str(exc) if exc.__cause__ is None else f"{exc} ({exc.__cause__!r})"
        self.link.failed(why, self._clock())
        return samples

    # -- the reader's loop -------------------------------------------------------------------------------

    def poll(self, timeout: float = 0.1) -> list[Sample]:
        """Samples decoded from what arrived within ``timeout`` s (possibly none); never raises for link trouble."""
        if self._closed.is_set() or self._ended:
            return []
        if self._link is None:
            wait = self.link.next_attempt - self._clock()
            if wait > 0:
                self._wait(min(wait, timeout))
                return []
            self._try_open()
            if self._link is None:
                return []
        link = self._link
        if isinstance(link, BatchTlogLink):
            return self._poll_batch(link)
        try:
            chunks = link.read(timeout)
        except DriverError as exc:
            with self._lock:
                return [] if self._closed.is_set() else self._failed(exc)
        samples: list[Sample] = []
        with self._lock:
            if self._closed.is_set():
                return []
            decoder = self.decoder
            final = link.datagram
            for data, t_receive in chunks:
                samples += decoder.feed(data, t_receive, final=final)
            if final and not link.replay:
                self._count_kernel_drops(link)
            if chunks:
                self.link.data_flowed()  # bytes flowed: the link works again
            if link.replay:
                if link.ended:
                    samples += self._end_of_log(link, chunks[-1][1] if chunks else 0.0)
                return samples
            now = self._clock()
            self._check_stall(now)
            try:
                self._send_periodic(now)
            except DriverError as exc:
                samples += self._failed(exc)
        return samples

    def _poll_batch(self, link: BatchTlogLink) -> list[Sample]:
        """A tlog read by runs of records (:mod:`drivers.mavlink.tlog_batch`): as a poll of its records."""
        try:
            items = link.read_block()
        except DriverError as exc:
            with self._lock:
                return [] if self._closed.is_set() else self._failed(exc)
        samples: list[Sample] = []
        with self._lock:
            if self._closed.is_set():
                return []
            t_last = 0.0
            for item in items:
                if isinstance(item, RecordRun):
                    if self.run_feeder is None:
                        self.run_feeder = RunFeeder(self.decoder)
                    samples += self.run_feeder.feed(item)
                    t_last = int(item.stamps_us[-1]) * 1e-6
                else:
                    samples += self.decoder.feed(item[0], item[1], final=True)
                    t_last = item[1]
            if items:
                self.link.data_flowed()
            if link.ended:
                samples += self._end_of_log(link, t_last)
        return samples

    def _end_of_log(self, link: Link, t_last: float) -> list[Sample]:
        """A replayed log's end (caller holds the lock): the decoder's last samples, the reader's counts kept, the
        link closed and the source ended."""
        samples = self.decoder.finish(t_last)
        self._log_counts = link.log_counts()  # type: ignore[attr-defined]
        link.close()
        self._link = self._writer.link = None
        self._ended = True
        return samples

    def _count_kernel_drops(self, link: Link) -> None:
        """What the kernel dropped since the last read (caller holds the lock): ``kernel_overflow``."""
        if not isinstance(link, UdpLink):
            return
        new = link.new_kernel_drops()
        if not new:
            return
        self.kernel_dropped += new
        rejected = self.decoder.rejected
        rejected.counts["kernel_overflow"] += new
        rejected.last_detail["kernel_overflow"] = (
            f"{new} datagrams dropped by the kernel: the socket's receive buffer ({link.receive_buffer_bytes()} "
            f"bytes) was full (it asks for {UDP_RECEIVE_BUFFER_BYTES}, capped by net.core.rmem_max: "
            f"{rmem_max()}); the reader fell behind"
        )

    def _check_stall(self, now: float) -> None:
        last = self.decoder.last_message_time
        since = now - (last if last is not None and last > self._opened_at else self._opened_at)
        stalled = since > self.config.link.stall_timeout_s
        if stalled and not self._stalled:
            self._stalls += 1
        self._stalled = stalled

    def _send_periodic(self, now: float) -> None:
        cfg = self.config.link
        if cfg.heartbeat_interval_s is not None and now >= self._next_heartbeat:
            self._mav.heartbeat_send(
                mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
            )
            self._sent += 1
            self._next_heartbeat = now + cfg.heartbeat_interval_s
        if cfg.timesync_interval_s is not None and now >= self._next_timesync:
            ts1 = int(now * 1e9)
            self.decoder.timesync.sent(ts1)
            self._mav.timesync_send(0, ts1)
            self._sent += 1
            self._next_timesync = now + cfg.timesync_interval_s

    # -- status and lifetime -----------------------------------------------------------------------------

    @property
    def ended(self) -> bool:
        """A replayed log has been decoded to its end."""
        return self._ended

    def health(self) -> SourceHealth:
        """The link's state and the decoder's counters; safe from any thread."""
        with self._lock:
            now = self._clock()
            dec = self.decoder
            last = dec.last_message_time
            link = self.link
            if self._closed.is_set():
                state = LinkState.CLOSED
            elif self._ended:
                state = LinkState.ENDED
            elif self._replay and link.state is LinkState.UP:
                state = LinkState.REPLAY
            elif self._stalled and link.state is LinkState.UP:
                state = LinkState.STALLED
            else:
                state = link.state
            detail: dict[str, object] = {
                "link": {
                    "url": self.config.link.url,
                    "last_message_age_s": None if last is None or self._replay else max(0.0, now - last),
                    "messages_sent": self._sent,
                }
            }
            detail.update(dec.health())
            live = self._link
            log = self._log_counts if live is None or not live.replay else live.log_counts()  # type: ignore[attr-defined]
            if log is not None:
                detail["log"] = log
            return SourceHealth(
                source=self.config.name,
                link=state,
                frames=dec.framer.frames_out,
                rejected=dec.rejected.snapshot(),
                rejected_total=dec.rejected.total,
                rejected_detail=dict(sorted(dec.rejected.last_detail.items())),
                ignored=dec.ignored.snapshot(),
                opens=link.opens,
                failures=link.failures,
                stalls=self._stalls,
                last_error=link.last_error,
                reopen_in_s=link.reopen_in_s(now),
                counts={"kernel_dropped": self.kernel_dropped},
                detail=detail,
            )

    def close(self) -> None:
        """Close the link; further polls return nothing, a poll waiting to reopen returns now. Idempotent.

        A link that a running poll is opening meanwhile is closed as soon as it is open.
        """
        with self._lock:
            if self._closed.is_set():
                return
            self._closed.set()
            self.link.closed()
            link, self._link = self._link, None
            self._writer.link = None
        if link is not None:
            link.close()

    def __enter__(self) -> MavlinkSource:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
