"""What every driver shares: the source contract, the rejection counter, wrapping-counter and wrapping-clock
trackers, errors.

The contract (python-can's ``BusABC`` and ``BusState`` are the model): every driver has ``poll(timeout) ->
list[Sample]``, ``health() -> SourceHealth`` and ``close()`` (:class:`Driver`); its bus or link is in one
:class:`LinkState`; it reopens a failed bus or link with one back-off policy (:class:`Reconnect`). A reader of
health (the daemon, the replay summary) never needs to know which driver it holds; a new driver (DroneCAN, a
serial IMU) implements the same three things.

A bad frame or message is data, not an exception: a driver records it as a rejection with a reason and goes
on. Only a failure of the bus or link itself raises :class:`DriverError`, with the cause chained.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum, StrEnum
from typing import Protocol

from alphanav.estimator.samples import Sample


class DriverError(Exception):
    """The bus or link failed (not a bad frame: those are rejections)."""


class LinkState(StrEnum):
    """The state of a source's bus or link, the same words for every driver (published in status and logs)."""

    #: Not opened yet.
    OPENING = "opening"
    #: Open; data flows or may.
    UP = "up"
    #: Open, but nothing accepted for the driver's stall timeout.
    STALLED = "stalled"
    #: Failed and closed; reopened after a back-off (:class:`Reconnect`).
    DOWN = "down"
    #: Reading a recorded log.
    REPLAY = "replay"
    #: A recorded log read to its end.
    ENDED = "ended"
    #: Closed by its owner.
    CLOSED = "closed"


@dataclass(frozen=True, slots=True)
class SourceHealth:
    """One driver's health, typed and the same for every driver.

    Attributes
    ----------
    source : str
        The source's configured name.
    link : LinkState
    frames : int
        Frames (CAN) or MAVLink packets taken from the bus or link.
    rejected : Mapping[str, int]
        Rejections by reason, sorted by reason (see :class:`RejectionCounter`).
    rejected_total : int
        The rejections that discarded data (a counted sequence gap keeps its frame: it is in ``rejected`` only).
    rejected_detail : Mapping[str, str]
        The latest detail of each rejection reason (what was wrong and where).
    ignored : Mapping[str, int]
        Valid input no sample is made of (a message nobody maps), by reason: counted, not an error.
    opens, failures, stalls : int
        Times the bus or link was opened, failed, and stalled.
    last_error : str
        Why the bus or link last failed ("" if never).
    reopen_in_s : float or None
        Seconds to the next reopen attempt while ``DOWN``.
    counts : Mapping[str, int]
        The driver's own counters for the status (``lost_epochs``, ``filtered_frames``, ...).
    detail : Mapping[str, object]
        The driver's full diagnostic report (decoder groups, clocks, senders), plain types for JSON.
    """

    source: str
    link: LinkState
    frames: int
    rejected: Mapping[str, int] = field(default_factory=dict)
    rejected_total: int = 0
    rejected_detail: Mapping[str, str] = field(default_factory=dict)
    ignored: Mapping[str, int] = field(default_factory=dict)
    opens: int = 0
    failures: int = 0
    stalls: int = 0
    last_error: str = ""
    reopen_in_s: float | None = None
    counts: Mapping[str, int] = field(default_factory=dict)
    detail: Mapping[str, object] = field(default_factory=dict)

    @property
    def finished(self) -> bool:
        """A recorded log has been read to its end."""
        return self.link is LinkState.ENDED

    def counters(self) -> dict[str, int]:
        """Flat integer counters for the status: ``frames``, ``rejected``, ``ignored``, the driver's counts,
        ``link_opens``, ``link_failures``, ``link_stalls``, ``rejected.<reason>``, ``ignored.<reason>``."""
        out = {"frames": self.frames, "rejected": self.rejected_total, "ignored": sum(self.ignored.values())}
        out.update(self.counts)
        out.update(link_opens=self.opens, link_failures=self.failures, link_stalls=self.stalls)
        out.update({f"rejected.{k}": n for k, n in self.rejected.items()})
        out.update({f"ignored.{k}": n for k, n in self.ignored.items()})
        return out


class Driver(Protocol):
    """What every driver implements (python-can's ``BusABC`` plays this part for buses)."""

    def poll(self, timeout: float) -> list[Sample]:
        """Samples of what arrived within ``timeout`` s; never raises for a bad frame or a failed bus or link."""
        ...

    def health(self) -> SourceHealth:
        """The driver's health; safe to call from any thread."""
        ...

    def close(self) -> None:
        """Close the bus or link; idempotent."""
        ...


class Reconnect:
    """The link state of a bus or link and when to try it again after a failure.

    The delay after the k-th failure in a row is ``min(max_s, initial_s * 2**(k - 1))``; data flowing again
    (:meth:`data_flowed`) starts the doubling over. Times are the caller's monotonic clock, s.
    """

    __slots__ = ("_initial_s", "_max_s", "_streak", "failures", "last_error", "last_error_time", "next_attempt",
                 "opens", "state")  # fmt: skip

    def __init__(self, initial_s: float, max_s: float, *, now: float) -> None:
        self._initial_s = initial_s
        self._max_s = max_s
        self._streak = 0  # failures since data last flowed
        self.state = LinkState.OPENING
        self.opens = 0
        self.failures = 0
        self.last_error = ""
        self.last_error_time: float | None = None
        self.next_attempt = now

    def opened(self) -> None:
        """The bus or link is open."""
        self.opens += 1
        self.state = LinkState.UP

    def failed(self, why: str, now: float) -> None:
        """It failed (and was closed) at ``now`` because of ``why``: the next attempt after the back-off."""
        self._streak += 1
        self.failures += 1
        self.last_error = why
        self.last_error_time = now
        self.next_attempt = now + min(self._max_s, self._initial_s * 2 ** (self._streak - 1))
        if self.state is not LinkState.CLOSED:
            self.state = LinkState.DOWN

    def data_flowed(self) -> None:
        """Data came through: the next failure waits ``initial_s`` again."""
        self._streak = 0

    def due(self, now: float) -> bool:
        """It is time for the next attempt."""
        return now >= self.next_attempt

    def reopen_in_s(self, now: float) -> float | None:
        """Seconds to the next attempt while down, else None."""
        return max(0.0, self.next_attempt - now) if self.state is LinkState.DOWN else None

    def closed(self) -> None:
        """Closed by its owner: no further attempts."""
        self.state = LinkState.CLOSED


@dataclass
class RejectionCounter:
    """Rejections counted by reason, with the detail of the latest one of each reason.

    Reasons are short snake_case strings that stay stable across versions, because they are published in the
    status and health payloads (for example ``"unknown_id"``, ``"bad_length"``, ``"sequence_gap"``).
    """

    source: str
    counts: Counter[str] = field(default_factory=Counter)
    last_detail: dict[str, str] = field(default_factory=dict)

    def reject(self, reason: str, detail: str = "") -> None:
        """Count one rejection. ``detail`` names what was wrong and where (id, field, value)."""
        self.counts[reason] += 1
        if detail:
            self.last_detail[reason] = detail

    @property
    def total(self) -> int:
        """All rejections of all reasons."""
        return sum(self.counts.values())

    def snapshot(self) -> dict[str, int]:
        """A copy of the counts, sorted by reason, for status reports."""
        return dict(sorted(self.counts.items()))


class SeqVerdict(Enum):
    """How a received sequence counter relates to the previous one."""

    FIRST = "first"
    NEXT = "next"
    GAP = "gap"  # newer, with missing counts in between: accepted, the gap counted
    DUPLICATE = "duplicate"
    OLD = "out_of_order"  # older than the previous one: rejected


class SequenceTracker:
    """Classifies a counter that wraps at ``modulus`` (an 8-bit CAN counter, a MAVLink ``seq``).

    A step of 1 is the next value; 0 a duplicate; a step forward of less than ``modulus - max_behind`` a gap;
    anything else (a value at most ``max_behind`` behind) an older value arriving late. By default
    ``max_behind`` is half the modulus: a step of less than half forward is a gap, exactly half or more is late.
    ``lost`` counts the values skipped by gaps.
    """

    __slots__ = ("_gap_below", "_last", "_modulus", "lost")

    def __init__(self, modulus: int, *, max_behind: int | None = None) -> None:
        if max_behind is None:
            max_behind = modulus - modulus // 2
        if not 0 < max_behind < modulus:
            raise ValueError(f"max_behind must be in 1..{modulus - 1}, not {max_behind}")
        self._modulus = modulus
        self._gap_below = modulus - max_behind
        self._last: int | None = None
        self.lost = 0

    def check(self, value: int) -> tuple[SeqVerdict, int]:
        """Classify ``value`` and advance on NEXT and GAP. Returns the verdict and the step size."""
        last = self._last
        if last is None:
            self._last = value
            return SeqVerdict.FIRST, 0
        step = (value - last) % self._modulus
        if step == 1:
            self._last = value
            return SeqVerdict.NEXT, 1
        if step == 0:
            return SeqVerdict.DUPLICATE, 0
        if step < self._gap_below:
            self._last = value
            self.lost += step - 1
            return SeqVerdict.GAP, step
        return SeqVerdict.OLD, step - self._modulus

    def reset(self) -> None:
        """Forget the previous value (after a bus reopen, a link restart)."""
        self._last = None


class ClockUnwrapper:
    """Unwraps a free-running integer clock that wraps at ``modulus`` ticks into seconds.

    A value below the previous one by more than half the modulus is a wrap; by less, it is a step back in
    time, reported (not unwrapped) so the caller can reject it. A value above the previous one is taken as a step
    forward, however large: the caller checks forward steps against its receive clock (as the MAVLink
    :class:`~drivers.mavlink.timebase.StreamClock` does). The CAN driver, whose clocks may be short, picks the wrap
    count from the receive time elapsed instead (:mod:`drivers.can.assembly`).
    """

    __slots__ = ("_half", "_last", "_modulus", "_offset", "_tick")

    def __init__(self, modulus: int, tick: float) -> None:
        self._modulus = modulus
        self._half = modulus // 2
        self._tick = tick
        self._last: int | None = None
        self._offset = 0

    def unwrap(self, raw: int) -> float | None:
        """Seconds since the clock's zero, or None when ``raw`` goes backwards (nothing is changed then)."""
        last = self._last
        if last is not None and raw < last:
            if last - raw > self._half:
                self._offset += self._modulus
            else:
                return None
        self._last = raw
        return (self._offset + raw) * self._tick

    def peek(self, raw: int) -> float | None:
        """What :meth:`unwrap` would return, without advancing."""
        last = self._last
        offset = self._offset
        if last is not None and raw < last:
            if last - raw > self._half:
                offset += self._modulus
            else:
                return None
        return (offset + raw) * self._tick

    def reset(self) -> None:
        """Forget the history (the sensor restarted)."""
        self._last = None
        self._offset = 0
