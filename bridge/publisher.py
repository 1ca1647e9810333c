"""NavPublisher: navigation states out over Zenoh without ever stalling the estimator.

``publish(state)`` costs the estimator a decimation check and a hand-off to a bounded queue (a few us); a
publishing thread serializes the state and puts it on Zenoh. Measured on this project's 2-core development
machine (``python -m alphanav.tools.bench.zenoh_latency``), a Zenoh ``put`` to a subscriber in another process costs
about 30 us median and up to milliseconds when the link is busy, which is why it is not done on the caller's
thread.

If the output cannot keep up, the queue overflows: the *oldest* queued state is dropped to make room (the
freshest state is worth most to a control consumer, as with PX4's and ROS 2's latest-value streams), counted as
``dropped["queue_full"]`` and published in the health stream and status reply. Every accepted state has a
``pub_seq``, so subscribers also see each loss as a gap.

Quality of service (defaults; all configurable):

- congestion control ``block``: Zenoh waits for its transmission queue rather than discarding. The wait happens
  on the publishing thread, never on the estimator's, and turns into counted ``queue_full`` drops if it lasts; so
  every state lost at the publisher is counted in one place. With ``drop``, Zenoh discards silently when its own
  queue is full (subscribers still see the gap): measured at 1 kHz on loopback on a loaded machine it lost
  14 to 25 of 10,000 states in one run out of two or three, ``block`` none. ``drop`` suits fleets where one
  stalled consumer must not hold back the others: with ``block`` a consumer whose link stops draining holds the
  stream back until Zenoh closes its link (``transport/link/tx/queue/congestion_control/block/wait_before_close``,
  5 s by default; set it in the Zenoh JSON5 file).
- priority ``real_time``, Zenoh's highest data priority: navigation states pass bulk traffic on a shared link.
- express off: Zenoh batches messages only while the link is busy, so batching absorbs a burst (after a
  scheduling stall) without adding latency otherwise; express messages each take a transmission-queue slot and
  were lost in bursts in our measurements.

The health stream (``alphanav.health.v1``, ``health_period_s``) is put with congestion control ``drop``: each
message carries cumulative counters, so losing one loses nothing, and it never holds the state stream back. It is
put by the same thread, so while Zenoh holds the state stream back, the health stream waits too.
"""

from __future__ import annotations

import dataclasses
import logging
import queue
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Final

import msgspec
import zenoh

from alphanav.estimator.domain import above, at_least, check_domains, count, setting
from alphanav.estimator.state import NavState

from .keys import DEFAULT_PREFIX, DEFAULT_VEHICLE, KeySpace
from .schema import (
    SCHEMA_HEALTH,
    SCHEMA_NAV_STATE,
    SCHEMA_STATUS,
    BridgeSettings,
    DaemonStatus,
    HealthMessage,
    NonFiniteError,
    PayloadFormat,
    PublisherStats,
    StatusMessage,
    TimeReference,
    encode,
    encode_state,
    encoding,
    finite_or_none,
    finite_ratios_message,
    mono_clock_id,
    state_message,
)
from .timeref import ClockReference

log = logging.getLogger(__name__)

PRIORITIES: Final = {
    "real_time": zenoh.Priority.REAL_TIME,
    "interactive_high": zenoh.Priority.INTERACTIVE_HIGH,
    "interactive_low": zenoh.Priority.INTERACTIVE_LOW,
    "data_high": zenoh.Priority.DATA_HIGH,
    "data": zenoh.Priority.DATA,
    "data_low": zenoh.Priority.DATA_LOW,
    "background": zenoh.Priority.BACKGROUND,
}
CONGESTION_CONTROLS: Final = {"block": zenoh.CongestionControl.BLOCK, "drop": zenoh.CongestionControl.DROP}

#: Reasons a state accepted for publication can be lost; stable names, published in health and status.
DROP_REASONS: Final = ("queue_full", "non_finite", "encode_error", "put_error", "closed")


@dataclass(frozen=True, kw_only=True)
class PublisherConfig:
    """What the bridge publishes and how.

    Attributes
    ----------
    prefix, vehicle : str
        Key prefix and vehicle name (:class:`bridge.keys.KeySpace`).
    payload_format : str
        ``"json"`` (default) or ``"msgpack"`` (compact).
    every_n : int
        Publish every Nth state handed in (1: every epoch).
    max_rate_hz : float
        At most this many states per second of *estimator* time (0: no limit). Estimator time, not wall time, so
        a replay publishes the same states at any speed.
    priority : str
        Zenoh priority of the state stream: ``real_time``, ``interactive_high``, ``interactive_low``,
        ``data_high``, ``data``, ``data_low``, ``background``.
    congestion_control : str
        ``"block"`` or ``"drop"`` (see the module docstring).
    express : bool
        Zenoh express (no batching) for the state stream.
    queue_depth : int
        States the publishing queue holds before dropping the oldest: 1024 is about 1 s at 1 kHz. After the
        process is descheduled (seen here for a few hundred ms on a loaded 2-core machine), the estimator works
        off its input backlog in a burst while holding the GIL, and the publishing thread drains only once the
        burst is over; the queue must hold that burst. 256 lost states in such a test run.
    health_period_s : float
        Period of the health stream, s.
    """

    prefix: str = DEFAULT_PREFIX
    vehicle: str = DEFAULT_VEHICLE
    payload_format: str = "json"
    every_n: int = setting(1, count(1))
    max_rate_hz: float = setting(0.0, at_least(0.0, "Hz", note="0: no limit"))
    priority: str = "real_time"
    congestion_control: str = "block"
    express: bool = False
    queue_depth: int = setting(1024, count(1))
    health_period_s: float = setting(1.0, above(0.0, "s"))

    def __post_init__(self) -> None:
        check_domains(self)
        KeySpace(prefix=self.prefix, vehicle=self.vehicle)
        formats = [f.value for f in PayloadFormat]
        if self.payload_format not in formats:
            raise ValueError(f"payload_format {self.payload_format!r} is not one of {', '.join(formats)}")
        if self.priority not in PRIORITIES:
            raise ValueError(f"priority {self.priority!r} is not one of {', '.join(PRIORITIES)}")
        if self.congestion_control not in CONGESTION_CONTROLS:
            raise ValueError(
                f"congestion_control {self.congestion_control!r} is not one of {', '.join(CONGESTION_CONTROLS)}"
            )

    @property
    def keys(self) -> KeySpace:
        """The key expressions of this vehicle."""
        return KeySpace(prefix=self.prefix, vehicle=self.vehicle)


StatusProvider = Callable[[], DaemonStatus]
#: Counters of the other outputs (ROS 2, MAVLink) by name, for the status reply's ``outputs``.
OutputsProvider = Callable[[], dict[str, dict[str, int]]]

_STOP: Final = object()


class NavPublisher:
    """Publishes navigation states, a health stream, a status and a latest-state queryable, and a liveliness token.

    Use as a context manager or call :meth:`close`. :meth:`publish` is meant for one producer thread (the
    estimator's); the status provider is called on a Zenoh thread and must be safe to call from there.

    Parameters
    ----------
    session : zenoh.Session
        An open session (:func:`bridge.session.open_session`); the caller keeps ownership and closes it after
        the publisher.
    config : PublisherConfig
    status_provider : callable returning DaemonStatus, optional
        Called for each status query; its result is the ``daemon`` part of the reply. An exception is answered
        as a Zenoh error reply and counted (``status_errors``).
    clock : ClockReference, optional
        The clock of the states' ``time`` (:mod:`bridge.timeref`): each state carries ``time_base`` and
        ``time_unix``, and the status reply the mapping. Without it, neither is published.
    outputs_provider : callable returning a dict, optional
        Counters of the outputs beside this one, for the status reply (called on a Zenoh thread).
    """

    def __init__(
        self,
        session: zenoh.Session,
        config: PublisherConfig | None = None,
        *,
        status_provider: StatusProvider | None = None,
        clock: ClockReference | None = None,
        outputs_provider: OutputsProvider | None = None,
    ) -> None:
        self.config = cfg = config or PublisherConfig()
        self.keys = keys = cfg.keys
        self.run_id = uuid.uuid4().hex
        self._session = session
        self._provider = status_provider
        self.clock = clock
        self._outputs = outputs_provider
        self._time_base = str(clock.base) if clock is not None else ""
        self._fmt = PayloadFormat(cfg.payload_format)
        self._state_encoding = encoding(SCHEMA_NAV_STATE, self._fmt)
        self._health_encoding = encoding(SCHEMA_HEALTH, self._fmt)
        self._status_encoding = encoding(SCHEMA_STATUS, self._fmt)
        self._clock_id = mono_clock_id()
        self._t_open = time.monotonic()
        self._min_interval_s = 1.0 / cfg.max_rate_hz if cfg.max_rate_hz > 0 else 0.0

        # Counters. Each is written by one thread only (publish() or the publishing thread or the Zenoh query
        # thread), so no update is lost; readers may see a snapshot a few states old.
        self._states_in = 0
        self._decimated = 0
        self._accepted = 0
        self._published = 0
        self._published_unmatched = 0  # put while no subscriber matched: nobody can have received them
        self._matching = False
        self._dropped = dict.fromkeys(DROP_REASONS, 0)  # queue_full and closed: publish(); others: thread
        self._high_water = 0
        self._status_queries = 0
        self._status_errors = 0
        self._rate_hz = 0.0
        self._warned: set[str] = set()

        self._next_due: float | None = None
        self._latest_state: NavState | None = None
        self._latest_payload: bytes | None = None

        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._closed = False

        self._undeclare: list[Callable[[], None]] = []
        try:
            self._state_pub = session.declare_publisher(
                keys.state,
                encoding=self._state_encoding,
                congestion_control=CONGESTION_CONTROLS[cfg.congestion_control],
                priority=PRIORITIES[cfg.priority],
                express=cfg.express,
            )
            self._undeclare.append(self._state_pub.undeclare)
            # Zenoh's matching status: whether any subscriber's declaration matches the state key now. A put
            # is never a delivery; this says whether anyone could have received it (an ACL that denies the
            # subscriber, a wrong key, no consumer at all: no match).
            self._matching = bool(getattr(self._state_pub.matching_status, "matching", False))
            matching_listener = self._state_pub.declare_matching_listener(self._on_matching)
            self._undeclare.append(matching_listener.undeclare)  # undone before the publisher (popped first)
            self._health_pub = session.declare_publisher(
                keys.health,
                encoding=self._health_encoding,
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.DATA,
            )
            self._undeclare.append(self._health_pub.undeclare)
            state_queryable = session.declare_queryable(keys.state, self._answer_latest, complete=True)
            self._undeclare.append(state_queryable.undeclare)
            status_queryable = session.declare_queryable(keys.status, self._answer_status, complete=True)
            self._undeclare.append(status_queryable.undeclare)
            token = session.liveliness().declare_token(keys.liveliness)
            self._undeclare.append(token.undeclare)
        except zenoh.ZError:
            self._undeclare_all()
            raise

        self._thread = threading.Thread(target=self._run, name=f"alphanav-publish-{keys.vehicle}", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------------------------------------------------
    # The estimator's side

    def publish(self, state: NavState, t_recv_mono: float | None = None) -> bool:
        """Hand ``state`` over for publication and return at once.

        Parameters
        ----------
        state : NavState
        t_recv_mono : float, optional
            When the frame that completed this epoch was received, ``time.monotonic()`` s; published as
            ``t_recv_mono`` so that subscribers measure frame-to-subscriber latency.

        Returns
        -------
        bool
            True if the state was queued for publication; False if the decimation skipped it or the publisher is
            closed (counted as ``dropped["closed"]``).
        """
        self._states_in += 1
        self._latest_state = state
        if not self._due(state.time):
            self._decimated += 1
            return False
        with self._lock:
            if self._closed:
                self._dropped["closed"] += 1
                return False
            item = (state, t_recv_mono, self._accepted)
            self._accepted += 1
            q = self._queue
            if q.qsize() >= self.config.queue_depth:
                try:
                    q.get_nowait()  # the oldest: latest-value semantics
                    self._dropped["queue_full"] += 1
                except queue.Empty:  # the publishing thread took it meanwhile
                    pass
            q.put(item)
            depth = q.qsize()
            self._high_water = max(self._high_water, depth)
        return True

    def set_decimation(self, *, every_n: int, max_rate_hz: float) -> None:
        """Change the decimation while publishing (the daemon's SIGHUP reload); checked like the configuration.

        Raises
        ------
        ValueError
            For values :class:`PublisherConfig` refuses.
        """
        config = dataclasses.replace(self.config, every_n=every_n, max_rate_hz=max_rate_hz)
        # two attribute stores, each atomic: a state decided between them uses one old and one new setting
        self._min_interval_s = 1.0 / max_rate_hz if max_rate_hz > 0 else 0.0
        self.config = config

    def _due(self, t: float) -> bool:
        """Decimation: every Nth state, and at most ``max_rate_hz`` in estimator time."""
        if self.config.every_n > 1 and (self._states_in - 1) % self.config.every_n:
            return False
        interval = self._min_interval_s
        if interval <= 0.0:
            return True
        due = self._next_due
        # Time going backwards is an estimator reset or a new replay: start the grid again.
        if due is None or t < due - 2.0 * interval:
            self._next_due = t + interval
            return True
        if t < due - 1e-9:
            return False
        # Step on a fixed grid so that the mean rate is exact; re-anchor after a pause of the input.
        self._next_due = due + interval if t < due + interval else t + interval
        return True

    # ----------------------------------------------------------------------------------------------------------
    # The publishing thread

    def _run(self) -> None:
        period = self.config.health_period_s
        next_health = time.monotonic() + period
        published_at_health = 0
        t_health = time.monotonic()
        q = self._queue
        while True:
            timeout = next_health - time.monotonic()
            try:
                item = q.get(timeout=timeout) if timeout > 0 else q.get_nowait()
            except queue.Empty:
                item = None
            if item is _STOP:
                return
            if item is not None:
                self._send_state(*item)
            now = time.monotonic()
            if now >= next_health:
                self._rate_hz = (self._published - published_at_health) / (now - t_health)
                published_at_health, t_health = self._published, now
                self._send_health()
                next_health += period
                if next_health <= now:
                    next_health = now + period

    def _drop(self, reason: str, detail: str) -> None:
        self._dropped[reason] += 1
        if reason not in self._warned:  # the first of each reason is logged; all are counted
            self._warned.add(reason)
            log.warning(
                "navigation state dropped (%s): %s; further drops of this reason are only counted", reason, detail
            )

    def _send_state(self, state: NavState, t_recv_mono: float | None, pub_seq: int) -> None:
        try:
            msg = state_message(
                state,
                run_id=self.run_id,
                pub_seq=pub_seq,
                t_pub_mono=time.monotonic(),
                t_pub_unix=time.time(),
                t_recv_mono=t_recv_mono,
                mono_clock_id=self._clock_id,
                time_base=self._time_base,
                time_unix=self.clock.to_unix(state.time, t_recv_mono) if self.clock is not None else None,
            )
            payload = encode_state(msg, self._fmt)
        except NonFiniteError as exc:
            self._drop("non_finite", str(exc))
            return
        except (ValueError, TypeError, NotImplementedError, msgspec.EncodeError) as exc:
            self._drop("encode_error", f"state seq {getattr(state, 'seq', '?')}: {exc}")
            return
        try:
            self._state_pub.put(payload)
        except zenoh.ZError as exc:
            self._drop("put_error", f"state seq {state.seq}: {exc}")
            return
        self._latest_payload = payload
        self._published += 1
        if not self._matching:
            self._published_unmatched += 1

    def _on_matching(self, status: object) -> None:
        """Zenoh's matching listener (on a Zenoh thread): a subscriber matches the state key now, or none."""
        self._matching = bool(getattr(status, "matching", status))

    def _send_health(self) -> None:
        state = self._latest_state
        non_finite: list[str] = []  # a NaN would be written as null, which means "no update yet": named instead
        msg = HealthMessage(
            schema=SCHEMA_HEALTH,
            run_id=self.run_id,
            t_pub_mono=time.monotonic(),
            t_pub_unix=time.time(),
            mono_clock_id=self._clock_id,
            uptime_s=time.monotonic() - self._t_open,
            seq=None if state is None else state.seq,
            time=None if state is None else finite_or_none(state.time, "time", non_finite),
            mode=None if state is None else str(state.mode),
            health=None if state is None else state.health,
            health_names=() if state is None else tuple(state.health_names()),
            test_ratios=None if state is None else finite_ratios_message(state.test_ratios, non_finite),
            publisher=self.stats(),
            non_finite=tuple(non_finite),
        )
        try:
            self._health_pub.put(encode(msg, self._fmt))
        except zenoh.ZError as exc:
            log.warning("health message not published: %s", exc)

    # ----------------------------------------------------------------------------------------------------------
    # Queryables (called on Zenoh's threads)

    def _answer_latest(self, query: zenoh.Query) -> None:
        with query:
            payload = self._latest_payload
            if payload is not None:  # nothing published yet: no reply, as a Zenoh storage would do
                query.reply(self.keys.state, payload, encoding=self._state_encoding)

    def _answer_status(self, query: zenoh.Query) -> None:
        with query:
            daemon = None
            if self._provider is not None:
                try:
                    daemon = self._provider()
                except Exception as exc:  # the provider is the daemon's code: report it, never crash Zenoh's thread
                    self._status_errors += 1
                    query.reply_err(f"alphanav status provider failed: {type(exc).__name__}: {exc}")
                    return
            self._status_queries += 1
            query.reply(self.keys.status, encode(self.status(daemon), self._fmt), encoding=self._status_encoding)

    # ----------------------------------------------------------------------------------------------------------
    # Introspection and close

    def stats(self) -> PublisherStats:
        """The publisher's counters now."""
        dropped = dict(self._dropped)
        lost = sum(dropped.values()) - dropped["closed"]
        return PublisherStats(
            states_in=self._states_in,
            decimated=self._decimated,
            accepted=self._accepted,
            published=self._published,
            subscribers_matching=self._matching,
            published_unmatched=self._published_unmatched,
            dropped=dropped,
            queued=max(0, self._accepted - self._published - lost),
            queue_high_water=self._high_water,
            queue_depth=self.config.queue_depth,
            rate_hz=self._rate_hz,
            status_queries=self._status_queries,
            status_errors=self._status_errors,
        )

    def status(self, daemon: DaemonStatus | None = None) -> StatusMessage:
        """The status reply as it would be sent now, with ``daemon`` as its daemon part."""
        cfg = self.config
        return StatusMessage(
            schema=SCHEMA_STATUS,
            run_id=self.run_id,
            vehicle=self.keys.vehicle,
            keys=self.keys.table(),
            t_pub_mono=time.monotonic(),
            t_pub_unix=time.time(),
            mono_clock_id=self._clock_id,
            uptime_s=time.monotonic() - self._t_open,
            settings=BridgeSettings(
                payload_format=cfg.payload_format,
                every_n=cfg.every_n,
                max_rate_hz=cfg.max_rate_hz,
                priority=cfg.priority,
                congestion_control=cfg.congestion_control,
                express=cfg.express,
                queue_depth=cfg.queue_depth,
                health_period_s=cfg.health_period_s,
            ),
            publisher=self.stats(),
            daemon=daemon,
            time_reference=self.time_reference(),
            outputs=self._outputs() if self._outputs is not None else {},
        )

    def time_reference(self) -> TimeReference | None:
        """The mapping of the states' ``time`` to UTC, as the status reply states it (None without a clock)."""
        clock = self.clock
        if clock is None:
            return None
        return TimeReference(
            time_base=str(clock.base), detail=clock.detail, how=clock.how, unix_offset_s=clock.unix_offset_s
        )

    @property
    def matching(self) -> bool:
        """Whether at least one subscriber matches the state stream now (Zenoh's matching status)."""
        status: object = self._state_pub.matching_status
        # zenoh 1.10's stub says bool; the object is a MatchingStatus with a ``matching`` attribute.
        return bool(getattr(status, "matching", status))

    def flush(self, timeout_s: float = 1.0) -> bool:
        """Wait until every queued state is published or dropped; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while self.stats().queued:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.001)
        return True

    def close(self, timeout_s: float = 2.0) -> None:
        """Publish what is queued (up to ``timeout_s``), then undeclare everything. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._queue.put(_STOP)
        self._thread.join(timeout_s)
        if self._thread.is_alive():
            log.warning("publishing thread still busy after %.1f s; undeclaring anyway", timeout_s)
        self._undeclare_all()

    def _undeclare_all(self) -> None:
        while self._undeclare:
            undeclare = self._undeclare.pop()
            try:
                undeclare()
            except zenoh.ZError as exc:  # already gone with a closed session
                log.debug("undeclare: %s", exc)

    def __enter__(self) -> NavPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
