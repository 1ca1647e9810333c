"""NavSubscriber: receive alphanav's navigation states as typed messages, with gaps and latency accounted.

::

    with open_session(SessionConfig(mode="client", connect=("tcp/10.0.0.2:7447",))) as session:
        with NavSubscriber(session, vehicle="uav1", on_state=lambda r: print(r.message.seq)) as sub:
            ...
            print(sub.stats().lost, sub.stats().latency.p99)

On creation the subscriber declares its subscription first and then asks the latest-state queryable, so a late
joiner has the latest state at once and misses nothing in between. States arrive on a Zenoh thread; ``on_state``
is called there, once per new state, in order: duplicates and states older than one already delivered (a
latest-state reply that lost the race against the stream) are counted and not delivered.

Latency is measured with the publisher's monotonic clock when both run on the same host (same
``mono_clock_id``), else with the wall clocks, which then must be synchronized (NTP, PTP) for the figure to mean
anything; :attr:`ReceivedState.clock` says which.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import zenoh

from alphanav.estimator.state import NavState

from .keys import DEFAULT_PREFIX, DEFAULT_VEHICLE, KeySpace
from .schema import NavStateMessage, SchemaError, StatusMessage, decode, decode_state, mono_clock_id
from .tracking import GapTracker, LatencyWindow, Percentiles, SeqCheck, SeqVerdict

log = logging.getLogger(__name__)


class QueryError(RuntimeError):
    """A queryable answered with an error reply."""


@dataclass(frozen=True, slots=True)
class ReceivedState:
    """One navigation state as this subscriber received it.

    Attributes
    ----------
    message : NavStateMessage
    key_expr : str
    t_recv_mono, t_recv_unix : float
        When this subscriber's callback got it, ``time.monotonic()`` and ``time.time()``, s.
    latency_s : float
        Publication -> this callback, s. For a latest-state reply, the age of the state instead.
    frame_latency_s : float or None
        The daemon's receipt of the frame that completed the epoch -> this callback, s; None when the publisher
        did not pass the frame's receive time.
    clock : str
        ``"monotonic"`` (same host) or ``"unix"`` (wall clocks of two hosts).
    check : SeqCheck
        Verdict of the gap tracker and the states found missing just before this one.
    from_query : bool
        True for a latest-state reply, False for a stream sample.
    """

    message: NavStateMessage
    key_expr: str
    t_recv_mono: float
    t_recv_unix: float
    latency_s: float
    frame_latency_s: float | None
    clock: str
    check: SeqCheck
    from_query: bool

    def to_nav_state(self) -> NavState:
        """The estimator's NavState carried by this message."""
        return self.message.to_nav_state()


@dataclass(frozen=True, slots=True)
class SubscriberStats:
    """Counters and latency of a subscriber since it opened."""

    #: States decoded and delivered (stream and latest-state replies).
    received: int
    #: Samples that could not be decoded, by reason (``unknown_encoding``, ``schema_mismatch``, ``malformed``).
    decode_errors: dict[str, int]
    #: Gap events, states lost in them, publisher restarts seen, duplicates and late states not delivered.
    gaps: int
    lost: int
    restarts: int
    duplicates: int
    out_of_order: int
    #: The publisher run followed and the last ``pub_seq`` received of it.
    run_id: str | None
    last_pub_seq: int | None
    #: Publication -> callback, and frame receipt -> callback, over the latest window of stream samples, s.
    latency: Percentiles
    frame_latency: Percentiles
    #: Stream samples received in the last second, Hz.
    rate_hz: float
    #: Whether the publisher's liveliness token is present (None before the first news of it).
    publisher_alive: bool | None
    #: Exceptions raised by ``on_state`` (logged, counted, never propagated into Zenoh).
    callback_errors: int


class NavSubscriber:
    """Subscribes to one vehicle's navigation states and watches its publisher's liveliness.

    Parameters
    ----------
    session : zenoh.Session
        An open session; the caller closes it after the subscriber.
    prefix, vehicle : str
        Key prefix and vehicle name (:class:`bridge.keys.KeySpace`).
    on_state : callable(ReceivedState), optional
        Called on a Zenoh thread for each new state, in order.
    on_liveliness : callable(bool), optional
        Called with True when the publisher's liveliness token appears, False when it goes (the publisher
        closed, its process died, or the route to it, for example its router, went away).
    fetch_latest : bool
        Ask for the latest state once, right after subscribing.
    timeout_s : float
        Timeout of that query, s.
    latency_window : int
        Number of latest samples the latency percentiles are computed over.
    """

    def __init__(
        self,
        session: zenoh.Session,
        *,
        prefix: str = DEFAULT_PREFIX,
        vehicle: str = DEFAULT_VEHICLE,
        on_state: Callable[[ReceivedState], object] | None = None,
        on_liveliness: Callable[[bool], object] | None = None,
        fetch_latest: bool = True,
        timeout_s: float = 1.0,
        latency_window: int = 10_000,
    ) -> None:
        self.keys = KeySpace(prefix=prefix, vehicle=vehicle)
        self._session = session
        self._on_state = on_state
        self._on_liveliness = on_liveliness
        self._clock_id = mono_clock_id()
        # The stream's thread and a latest-state query may deliver concurrently; re-entrant so that on_state may
        # call stats().
        self._lock = threading.RLock()
        self._tracker = GapTracker()
        self._latency = LatencyWindow(latency_window)
        self._frame_latency = LatencyWindow(latency_window)
        self._recv_times: deque[float] = deque(maxlen=latency_window)
        self._received = 0
        self._decode_errors: dict[str, int] = {}
        self._callback_errors = 0
        self._alive: bool | None = None
        self._alive_event = threading.Condition()
        self._latest: ReceivedState | None = None

        self._undeclare: list[Callable[[], None]] = []
        try:
            sub = session.declare_subscriber(self.keys.state, self._on_sample)
            self._undeclare.append(sub.undeclare)
            live = session.liveliness().declare_subscriber(self.keys.liveliness, self._on_token, history=True)
            self._undeclare.append(live.undeclare)
        except zenoh.ZError:
            self.close()
            raise
        if fetch_latest:
            self.fetch_latest(timeout_s)

    # ----------------------------------------------------------------------------------------------------------

    def _on_sample(self, sample: zenoh.Sample) -> None:
        self._handle(sample, from_query=False)

    def _handle(self, sample: zenoh.Sample, *, from_query: bool) -> ReceivedState | None:
        t_mono, t_unix = time.monotonic(), time.time()
        try:
            msg = decode_state(sample.payload.to_bytes(), str(sample.encoding))
        except SchemaError as exc:
            with self._lock:
                self._decode_errors[exc.reason] = self._decode_errors.get(exc.reason, 0) + 1
            log.debug("undecodable state on %s: %s", sample.key_expr, exc)
            return None
        if msg.mono_clock_id and msg.mono_clock_id == self._clock_id:
            latency, clock = t_mono - msg.t_pub_mono, "monotonic"
        else:
            latency, clock = t_unix - msg.t_pub_unix, "unix"
        # The publisher's own delay (frame receipt -> publication) is on its one clock, whatever host we are on.
        frame = None if msg.t_recv_mono is None else latency + (msg.t_pub_mono - msg.t_recv_mono)
        with self._lock:
            check = self._tracker.check(msg.run_id, msg.pub_seq)
            if check.verdict in (SeqVerdict.DUPLICATE, SeqVerdict.OLD):
                return None
            received = ReceivedState(
                message=msg,
                key_expr=str(sample.key_expr),
                t_recv_mono=t_mono,
                t_recv_unix=t_unix,
                latency_s=latency,
                frame_latency_s=frame,
                clock=clock,
                check=check,
                from_query=from_query,
            )
            self._received += 1
            self._latest = received
            if not from_query:
                self._recv_times.append(t_mono)
                self._latency.add(latency)
                if frame is not None:
                    self._frame_latency.add(frame)
            if self._on_state is not None:
                try:
                    self._on_state(received)
                except Exception:  # the user's callback must not break the subscription; count and log it
                    self._callback_errors += 1
                    log.exception("on_state callback failed")
        return received

    def _on_token(self, sample: zenoh.Sample) -> None:
        alive = sample.kind == zenoh.SampleKind.PUT
        with self._alive_event:
            self._alive = alive
            self._alive_event.notify_all()
        if self._on_liveliness is not None:
            try:
                self._on_liveliness(alive)
            except Exception:  # as for on_state
                log.exception("on_liveliness callback failed")

    # ----------------------------------------------------------------------------------------------------------

    def fetch_latest(self, timeout_s: float = 1.0) -> ReceivedState | None:
        """Ask the publisher for its latest state; deliver it like a stream sample if it is new.

        Returns the reply as received (None when nothing answered within ``timeout_s``, nothing was published
        yet, or the stream had already delivered this state or a newer one).
        """
        result = None
        for reply in self._session.get(self.keys.state, timeout=timeout_s):
            if reply.ok is not None:
                result = self._handle(reply.ok, from_query=True) or result
        return result

    def fetch_status(self, timeout_s: float = 1.0) -> StatusMessage | None:
        """Query the publisher's status (None when nothing answered within ``timeout_s``).

        Raises
        ------
        QueryError
            The publisher answered with an error (its status provider failed).
        SchemaError
            The reply is not a valid ``alphanav.status.v1`` message.
        """
        for reply in self._session.get(self.keys.status, timeout=timeout_s):
            if reply.ok is not None:
                return decode(reply.ok.payload.to_bytes(), str(reply.ok.encoding), StatusMessage)
            if reply.err is not None:
                raise QueryError(f"{self.keys.status}: {reply.err.payload.to_string()}")
        return None

    @property
    def latest(self) -> ReceivedState | None:
        """The newest state delivered."""
        return self._latest

    @property
    def publisher_alive(self) -> bool | None:
        """Whether the publisher's liveliness token is present (None before the first news of it)."""
        return self._alive

    def wait_alive(self, alive: bool = True, timeout_s: float = 5.0) -> bool:
        """Wait until the publisher's liveliness is ``alive``; False on timeout."""
        with self._alive_event:
            return self._alive_event.wait_for(lambda: self._alive is alive, timeout_s)

    def stats(self) -> SubscriberStats:
        """Counters and latency now."""
        now = time.monotonic()
        with self._lock:
            tracker = self._tracker
            recent = sum(1 for t in self._recv_times if t > now - 1.0)
            return SubscriberStats(
                received=self._received,
                decode_errors=dict(self._decode_errors),
                gaps=tracker.gaps,
                lost=tracker.lost,
                restarts=tracker.restarts,
                duplicates=tracker.duplicates,
                out_of_order=tracker.out_of_order,
                run_id=tracker.run_id,
                last_pub_seq=tracker.last_seq,
                latency=self._latency.summary(),
                frame_latency=self._frame_latency.summary(),
                rate_hz=float(recent),
                publisher_alive=self._alive,
                callback_errors=self._callback_errors,
            )

    def close(self) -> None:
        """Undeclare the subscriptions. Idempotent."""
        while self._undeclare:
            undeclare = self._undeclare.pop()
            try:
                undeclare()
            except zenoh.ZError as exc:
                log.debug("undeclare: %s", exc)

    def __enter__(self) -> NavSubscriber:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
