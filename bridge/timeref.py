"""Which clock a navigation state's ``time`` is on, and its UTC (Unix) time of validity.

``NavState.time`` is the estimator's time of validity on the samples' common time base. That base is one of
(:class:`TimeBase`):

``host_monotonic``
    The publishing host's ``CLOCK_MONOTONIC`` (``time.monotonic()``): receive times, or sensor times mapped onto
    the host clock by the drivers' clock-offset estimate (CAN ``time_policy = "host"``/``"receive"``, MAVLink
    with ``time.offset_s`` unset or ``time.policy = "receive"``). The Unix time of validity is
    ``time + (time.time() - time.monotonic())``, the two host clocks read at publication; its error is the
    host's own wall-clock error (NTP/PTP), plus at most a few microseconds between the two reads.
``sensor``
    A sensor's own clock with a fixed configured offset (CAN ``time_policy = "sensor"``, MAVLink
    ``time.offset_s`` set). The Unix time of validity is estimated one way: the smallest ``t_recv - time`` seen
    over the last ``window_s`` (the receive delay at its fastest, as :mod:`drivers.clocksync` does for its
    one-way observations), plus the host's Unix-minus-monotonic offset. It is late by that smallest delay
    (transport and decode, typically under a millisecond) and follows a drifting sensor clock within the window.
``replay``
    The recorded times of a log being replayed. No Unix time is declared (``time_unix`` is null): a log's clock
    is whatever its recorder used, and the replay does not guess it.

:class:`ClockReference` computes ``time_unix`` per state on the publishing thread and describes the mapping for
the status reply (:class:`bridge.schema.TimeReference`).
"""

from __future__ import annotations

import math
import time
from collections import deque
from enum import StrEnum


class TimeBase(StrEnum):
    """The clock ``NavState.time`` is on (see the module docstring)."""

    HOST_MONOTONIC = "host_monotonic"
    SENSOR = "sensor"
    REPLAY = "replay"


_HOW = {
    TimeBase.HOST_MONOTONIC: "time_unix = time + (time.time() - time.monotonic()), both host clocks read per state",
    TimeBase.SENSOR: (
        "time_unix = time + min(t_recv_mono - time over the window) + (time.time() - time.monotonic()): one way, "
        "late by the smallest receive delay"
    ),
    TimeBase.REPLAY: "no Unix time: the replayed log's own time base",
}


class ClockReference:
    """The mapping of one run's estimator time onto Unix time.

    Parameters
    ----------
    base : TimeBase
    detail : str
        Where the base comes from, for humans (``"can0: time_policy = \\"host\\""``).
    window_s : float
        ``sensor`` base: window of the smallest receive delay, s of estimator time.
    """

    def __init__(self, base: TimeBase | str = TimeBase.HOST_MONOTONIC, *, detail: str = "", window_s: float = 10.0):
        self.base = TimeBase(base)
        self.detail = detail
        self._window = window_s
        self._delays: deque[tuple[float, float]] = deque()  # (time, t_recv - time), increasing delays
        #: The latest offset applied, s (``time_unix - time``), or None before the first state or without one.
        self.unix_offset_s: float | None = None

    @property
    def how(self) -> str:
        """The formula, for the status reply."""
        return _HOW[self.base]

    def to_unix(self, t: float, t_recv_mono: float | None = None) -> float | None:
        """The Unix time of validity of a state of time ``t`` (completed by a frame received at ``t_recv_mono``).

        Call on one thread, in state order (the publishing thread). None when the mapping is unknown.
        """
        if self.base is TimeBase.REPLAY or not math.isfinite(t):
            return None
        host_unix = time.time() - time.monotonic()
        if self.base is TimeBase.HOST_MONOTONIC:
            offset = host_unix
        else:
            delays = self._delays
            if t_recv_mono is not None and math.isfinite(t_recv_mono):
                d = t_recv_mono - t
                while delays and delays[-1][1] >= d:  # a monotonic deque: the front is the window's minimum
                    delays.pop()
                delays.append((t, d))
            while delays and delays[0][0] < t - self._window:
                delays.popleft()
            if not delays:
                return None
            offset = delays[0][1] + host_unix
        self.unix_offset_s = offset
        return t + offset
