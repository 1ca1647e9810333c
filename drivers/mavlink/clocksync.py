"""Relating a sender's clocks to the host clock: ``host_time = sender_time + offset``, estimated robustly.

A MAVLink sender stamps messages with its boot clock (``time_boot_ms``, most ``time_usec``, TIMESYNC in ns) or
with UNIX time (a ``time_usec`` of 10^15 us or more, ``SYSTEM_TIME.time_unix_usec``). Each of these *domains*
gets its own :class:`~drivers.clocksync.ClockOffset` (the estimator is shared with the CAN driver). "Host time"
is the receive clock: ``time.monotonic()`` on live links, the recorded time stamps in tlog replay (so replay
computes the same offsets every time).

Observations
    *One way*: every accepted time-stamped message (and SYSTEM_TIME, and a sender's own TIMESYNC request)
    gives ``receive_time - sender_time = offset + latency`` with latency >= 0. The minimum over a sliding
    window (``window_s``) removes the latency down to the smallest one in the window, robust to any number of
    late messages (queues, bursts, radio retries), which only make observations larger.

    *Round trip*: the driver sends TIMESYNC requests (``tc1 = 0``, ``ts1`` = host time in ns); a sender
    answers with ``tc1`` = its time and ``ts1`` mirrored. With ``t1`` the request's and ``t4`` the answer's
    host time, ``offset = (t1 + t4) / 2 - tc1`` with an error of at most half the round-trip time (exactly
    zero when the two directions take equally long). The answer with the smallest round trip in the window
    wins. While a round trip is in the window it is preferred over one-way observations; when answers stop it
    leaves the window like any observation and the one-way estimate takes over.

The estimate used to time samples, :meth:`ClockOffset.applied`, does not follow the raw estimate in steps: it
slews towards it by at most ``slew`` seconds per second of sender time (1e-3 by default, 1 ms/s, far above
crystal drift), so a better minimum never makes sample times go backwards or bunch up. Only differences larger
than ``step_s`` (a clock that was set or a first estimate) are applied as one step.
"""

from __future__ import annotations

from collections import deque

from alphanav.drivers.clocksync import ClockOffset

__all__ = ["UNIX_USEC_THRESHOLD", "ClockOffset", "SenderClock", "TimesyncRequests"]

#: ``time_usec`` at or above this many microseconds is UNIX time (2001-09-09); below, time since boot.
UNIX_USEC_THRESHOLD = 10**15


class SenderClock:
    """The clock domains of one sender (system id, component id): ``"boot"`` and ``"unix"``."""

    __slots__ = ("boot", "resets", "unix", "unix_minus_boot_s")

    def __init__(self, *, window_s: float, slew: float, step_s: float) -> None:
        self.boot = ClockOffset(window_s=window_s, slew=slew, step_s=step_s)
        self.unix = ClockOffset(window_s=window_s, slew=slew, step_s=step_s)
        #: From SYSTEM_TIME: the sender's UNIX time minus its boot time, s (None until one arrives).
        self.unix_minus_boot_s: float | None = None
        self.resets = 0

    def domain(self, unix: bool) -> ClockOffset:
        """The offset of the UNIX or the boot domain."""
        return self.unix if unix else self.boot

    def system_time(self, time_unix_usec: int, boot_s: float, host_s: float) -> None:
        """A SYSTEM_TIME message (boot time already unwrapped, s): one observation of each domain, their relation."""
        self.boot.observe_one_way(boot_s, host_s)
        if time_unix_usec:  # 0: the sender does not know the UNIX time
            unix_s = time_unix_usec * 1e-6
            self.unix.observe_one_way(unix_s, host_s)
            self.unix_minus_boot_s = unix_s - boot_s

    def restarted(self) -> None:
        """The sender rebooted (a stream's time restarted): both domains start over."""
        self.boot.reset()
        self.unix.reset()
        self.unix_minus_boot_s = None
        self.resets += 1

    def status(self) -> dict[str, object]:
        """Both domains, the UNIX-boot relation and the restarts, for health reports."""
        return {
            "boot": self.boot.status(),
            "unix": self.unix.status(),
            "unix_minus_boot_s": self.unix_minus_boot_s,
            "resets": self.resets,
        }


class TimesyncRequests:
    """The TIMESYNC requests this host sent (their ``ts1``, host time in ns), to recognise the answers."""

    __slots__ = ("_sent",)

    def __init__(self, keep: int = 16) -> None:
        self._sent: deque[int] = deque(maxlen=keep)

    def sent(self, ts1_ns: int) -> None:
        """A request with ``ts1 = ts1_ns`` went out."""
        self._sent.append(ts1_ns)

    def answer(self, ts1_ns: int) -> float | None:
        """The host send time (s) of the request an answer mirrors, or None when it is not one of ours."""
        if ts1_ns in self._sent:
            return ts1_ns * 1e-9
        return None
