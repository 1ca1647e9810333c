"""Relating a sender's clock to the host clock: ``host_time = sender_time + offset``, estimated robustly.

Shared by the drivers: the MAVLink driver keeps one :class:`ClockOffset` per sender and clock domain
(:mod:`drivers.mavlink.clocksync`), the CAN driver one per source under its ``time_policy = "host"``
(:mod:`drivers.can.assembly`). "Host time" is the receive clock: ``time.monotonic()`` on live links and buses, the
recorded time stamps in a replay (so a replay computes the same offsets every time).

Observations
    *One way*: every accepted time-stamped message gives ``receive_time - sender_time = offset + latency`` with
    latency >= 0. The minimum over a sliding window (``window_s``) removes the latency down to the smallest one
    in the window, robust to any number of late messages (queues, bursts, radio retries), which only make
    observations larger.

    *Round trip* (MAVLink TIMESYNC): a request sent at host time ``t1`` and answered with the sender's time ``tc1``
    at ``t4`` gives ``offset = (t1 + t4) / 2 - tc1`` with an error of at most half the round-trip time. The answer
    with the smallest round trip in the window wins; round trips are preferred over one-way observations while
    one is in the window. Every observation prunes both kinds by its host time, so once answers stop, the last
    round trip leaves the window and the one-way observations (which follow a drifting clock) take over.

The estimate used to time samples, :meth:`ClockOffset.applied`, does not follow the raw estimate in steps: it
slews towards it by at most ``slew`` seconds per second of sender time (1e-3 by default, 1 ms/s, far above
crystal drift), so a better minimum never makes sample times go backwards or bunch up. Only differences larger
than ``step_s`` (a clock that was set, or a first estimate) are applied as one step.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable


class ClockOffset:
    """Offset ``host - sender`` of one sender clock domain, from one-way and round-trip observations."""

    __slots__ = (
        "_applied",
        "_last_sender",
        "_one_way",
        "_round_trips",
        "_slew",
        "_step",
        "_window",
        "observations",
        "steps",
    )

    def __init__(self, *, window_s: float, slew: float, step_s: float) -> None:
        self._window = window_s
        self._slew = slew
        self._step = step_s
        self._one_way: deque[tuple[float, float]] = deque()  # (host time, offset + latency), increasing values
        self._round_trips: deque[tuple[float, float, float]] = deque()  # (host time, round trip, offset)
        self._applied: float | None = None
        self._last_sender = 0.0
        self.observations = 0
        self.steps = 0

    def observe_one_way(self, sender_s: float, host_s: float) -> None:
        """A message stamped ``sender_s`` on this clock arrived at host time ``host_s`` (both s)."""
        value = host_s - sender_s
        q = self._one_way
        while q and q[-1][1] >= value:  # a monotonic deque: the window's minimum is always q[0]
            q.pop()
        q.append((host_s, value))
        horizon = host_s - self._window
        while q[0][0] < horizon:
            q.popleft()
        rt = self._round_trips
        while rt and rt[0][0] < horizon:  # a round trip leaves the window too when the answers stop
            rt.popleft()
        self.observations += 1

    def observe_round_trip(self, offset_s: float, round_trip_s: float, host_s: float) -> None:
        """A TIMESYNC exchange measured ``offset_s`` with round trip ``round_trip_s``, answered at ``host_s``."""
        q = self._round_trips
        q.append((host_s, round_trip_s, offset_s))
        horizon = host_s - self._window
        while q and q[0][0] < horizon:
            q.popleft()
        self.observations += 1

    @property
    def estimate(self) -> float | None:
        """The raw estimate of the offset, s (None before any observation)."""
        if self._round_trips:
            return min(self._round_trips, key=lambda r: r[1])[2]
        if self._one_way:
            return self._one_way[0][1]
        return None

    @property
    def method(self) -> str | None:
        """``"timesync"`` (round trips), ``"one_way"``, or None."""
        if self._round_trips:
            return "timesync"
        return "one_way" if self._one_way else None

    @property
    def round_trip_s(self) -> float | None:
        """The smallest round-trip time in the window, s."""
        return min(r[1] for r in self._round_trips) if self._round_trips else None

    def applied(self, sender_s: float) -> float:
        """The offset to add to a sender time ``sender_s`` now: the estimate, slewed; needs an observation."""
        target = self.estimate
        assert target is not None, "applied() needs an observation first"
        current = self._applied
        if current is None or abs(target - current) > self._step:
            if current is not None:
                self.steps += 1
            self._applied = target
        else:
            advance = sender_s - self._last_sender
            if advance > 0.0:
                limit = self._slew * advance
                delta = target - current
                self._applied = current + (limit if delta > limit else -limit if delta < -limit else delta)
        self._last_sender = max(self._last_sender, sender_s)
        applied = self._applied
        assert applied is not None
        return applied

    def reset(self) -> None:
        """The sender's clock restarted: forget every observation."""
        self._one_way.clear()
        self._round_trips.clear()
        self._applied = None
        self._last_sender = 0.0

    def status(self) -> dict[str, object]:
        """Estimate, applied value, method and counts, for health reports."""
        return {
            "offset_s": self.estimate,
            "applied_offset_s": self._applied,
            "method": self.method,
            "round_trip_s": self.round_trip_s,
            "observations": self.observations,
            "steps": self.steps,
        }


class WallToMonotonic:
    """The offset ``time.monotonic() - time.time()``, read so that a thread preempted mid-read does not move it.

    python-can stamps frames on the wall clock; the drivers work on the monotonic one. Reading the two clocks one
    after the other gives the offset plus however long the thread was held up between the reads: on a loaded
    machine that is tens of milliseconds, which would move every frame of a poll back by as much (and a
    counter's unwrap, or a time check, that relies on the receive time elapsed could then go wrong). So the wall
    clock is read between two monotonic reads; a reading whose two monotonic reads are more than ``bracket_s``
    apart is discarded (up to ``tries`` in a row; then the held offset stays). The offset is held and replaced
    only by a reading that differs by more than ``step_s``: the wall clock was set (counted in :attr:`steps`),
    or slewed by NTP that far. Receive times then move with the frames' own stamps only, and a replayed stream
    and a live one see the same receive-time differences.
    """

    __slots__ = ("_bracket", "_monotonic", "_offset", "_provisional", "_step", "_tries", "_wall", "discarded", "steps")

    def __init__(
        self,
        *,
        monotonic: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        bracket_s: float = 200e-6,
        step_s: float = 1e-3,
        tries: int = 3,
    ) -> None:
        self._monotonic, self._wall = monotonic, wall
        self._bracket, self._step, self._tries = bracket_s, step_s, tries
        self._offset: float | None = None
        self._provisional = False  # the held offset came from a reading that was held up (the first one)
        #: Readings discarded because the thread was held up between the reads.
        self.discarded = 0
        #: Times the held offset was replaced (the wall clock was set or slewed past ``step_s``).
        self.steps = 0

    def offset(self) -> float:
        """``monotonic - wall``, s: the held value, replaced when a clean reading differs by more than ``step_s``."""
        mono, wall = self._monotonic, self._wall
        reading = None
        for _ in range(self._tries):
            m0 = mono()
            w = wall()
            m1 = mono()
            if m1 - m0 <= self._bracket:
                reading = 0.5 * (m0 + m1) - w
                break
            self.discarded += 1
        held = self._offset
        if reading is None:  # every read was held up: keep what is held (a first offset: the best there is)
            if held is None:
                held, self._provisional = 0.5 * (m0 + m1) - w, True
        elif held is None or self._provisional:
            held, self._provisional = reading, False
        elif abs(reading - held) > self._step:
            held = reading
            self.steps += 1
        self._offset = held
        return held
