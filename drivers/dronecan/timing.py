"""The time of a DroneCAN message stream: the transfer's ``timestamp`` (uavcan.Timestamp, us) vs its receive time.

A *stream* is one message type from one node. Its ``timestamp`` field (56 bits of microseconds, 0 = unknown) is
the sensor's time of validity on the node's clock (a free-running boot clock, or the bus's synchronized time).
The checks are the MAVLink driver's (:class:`drivers.mavlink.timebase.StreamClock`, whose package this driver
does not import, as it would load pymavlink): a timestamp not later than the previous one is refused as
``time_backwards``; one whose step runs ahead of the receive time's step by more than ``max_jump_s`` is refused as
``time_jump`` until ``confirm`` transfers in a row agree on the new timeline, which is then a node restart (the
caller resets the node's clock offset). The mapping onto the host clock is the shared
:class:`drivers.clocksync.ClockOffset` (one per node: a node stamps all its messages with one clock).
"""

from __future__ import annotations

USEC = 1e-6


class StreamTime:
    """Sensor time of one stream, s on the node's clock; see the module docstring."""

    __slots__ = ("_cand_n", "_cand_r", "_cand_t", "_confirm", "_last_r", "_last_t", "_max_jump", "resets")

    def __init__(self, *, max_jump_s: float, confirm: int) -> None:
        self._max_jump = max_jump_s
        self._confirm = confirm
        self._last_t: float | None = None
        self._last_r = 0.0
        self._cand_t = 0.0
        self._cand_r = 0.0
        self._cand_n = 0
        self.resets = 0

    def accept(self, usec: int, t_receive: float) -> tuple[float, bool] | str:
        """``(sensor time s, restarted)`` for a timestamp of ``usec`` received at ``t_receive``, or a reason."""
        t = usec * USEC
        last = self._last_t
        if last is None:
            self._commit(t, t_receive)
            return t, False
        dt = t - last
        if dt > 0.0 and dt - (t_receive - self._last_r) <= self._max_jump:
            self._commit(t, t_receive)
            return t, False
        if -self._max_jump < dt <= 0.0:
            self._cand_n = 0
            return "time_backwards"
        if self._cand_n and t > self._cand_t and (t - self._cand_t) - (t_receive - self._cand_r) <= self._max_jump:
            self._cand_n += 1
        else:
            self._cand_n = 1
        self._cand_t, self._cand_r = t, t_receive
        if self._cand_n < self._confirm:
            return "time_jump"
        self.resets += 1
        self._commit(t, t_receive)
        return t, True

    def _commit(self, t: float, t_receive: float) -> None:
        self._last_t = t
        self._last_r = t_receive
        self._cand_n = 0
