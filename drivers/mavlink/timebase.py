"""The sensor time of a message stream: unwrapping ``time_boot_ms``, refusing steps back and jumps, restarts.

A *stream* is one message type of one instance from one sender (``HIGHRES_IMU`` id 0 of system 1, component 1).
Its time field (``time_usec`` in us, or ``time_boot_ms`` in ms, which wraps at 2^32 ms, about 49.7 days) is the
sensor's own time of validity. Successive messages of a stream must move forward in time, and by about as much
as the receive times move: a message whose time is not later than the previous one is refused as
``time_backwards``; one whose time runs ahead of the receive clock by more than ``max_jump_s`` (or falls back by
more than that) is refused as ``time_jump``. When ``confirm`` messages in a row agree on such a new timeline,
the sender has restarted (or its clock was set): the stream restarts on it and :attr:`StreamClock.was_reset`
tells the caller, who resets the sender's clock offset. Under the ``receive`` time policy jumps restart the
stream at once, but a time that is not later than the previous one is still refused.
"""

from __future__ import annotations

from alphanav.drivers.base import ClockUnwrapper

BOOT_MS_MODULUS = 2**32


class StreamClock:
    """Sensor time of one stream, in seconds on the sender's clock.

    Parameters
    ----------
    tick : float
        Seconds per count of the time field (1e-6 for ``time_usec``, 1e-3 for ``time_boot_ms``).
    wraps : bool
        The field wraps at 2^32 counts (``time_boot_ms``); ``time_usec`` (64 bits) does not.
    max_jump_s : float
        Largest difference between the step of the sensor time and the step of the receive time, s.
    confirm : int
        Consecutive messages on a new timeline that make it the stream's time (a sender restart).
    """

    __slots__ = (
        "_cand_n",
        "_cand_r",
        "_cand_t",
        "_confirm",
        "_last_r",
        "_last_raw",
        "_last_t",
        "_max_jump",
        "_tick",
        "_unwrapper",
        "resets",
        "was_reset",
    )

    def __init__(self, *, tick: float, wraps: bool, max_jump_s: float, confirm: int) -> None:
        self._tick = tick
        self._unwrapper = ClockUnwrapper(BOOT_MS_MODULUS, tick) if wraps else None
        self._max_jump = max_jump_s
        self._confirm = confirm
        self._last_t: float | None = None
        self._last_r = 0.0
        self._last_raw = 0
        self._cand_t = 0.0
        self._cand_r = 0.0
        self._cand_n = 0
        #: Restarts of the stream's timeline so far; ``was_reset`` is True right after the call that restarted it.
        self.resets = 0
        self.was_reset = False

    def _seconds(self, raw: int) -> float:
        """``raw`` in seconds on the stream's unwrapped timeline (negative steps kept as such)."""
        u = self._unwrapper
        if u is None:
            return raw * self._tick
        t = u.peek(raw)
        if t is None:  # a step back smaller than half the wrap: not a wrap
            assert self._last_t is not None
            return self._last_t - (self._last_raw - raw) * self._tick
        return t

    def _commit(self, raw: int, t_receive: float) -> float:
        u = self._unwrapper
        t = raw * self._tick if u is None else u.unwrap(raw)
        assert t is not None
        self._last_t = t
        self._last_r = t_receive
        self._last_raw = raw
        self._cand_n = 0
        return t

    def accept(self, raw: int, t_receive: float, *, strict: bool = True) -> float | str:
        """The sensor time (s) of a message with time field ``raw`` received at ``t_receive`` (s), or a refusal.

        With ``strict`` False (the ``receive`` time policy, where the sensor time is only reported) a time that is
        not newer than the last one (by less than ``max_jump_s``) is still refused as ``time_backwards``: it is
        the same measurement again (a repeated frame), or an older one. A jump, or a larger step back, restarts
        the stream at once.
        """
        self.was_reset = False
        if self._last_t is None:
            return self._commit(raw, t_receive)
        t = self._seconds(raw)
        dt = t - self._last_t
        ahead = dt - (t_receive - self._last_r)
        if dt > 0.0 and ahead <= self._max_jump:
            return self._commit(raw, t_receive)
        if dt <= 0.0 and dt > -self._max_jump:
            self._cand_n = 0
            return "time_backwards"
        if strict:
            # a jump: count how many messages in a row agree on the new timeline
            if self._cand_n and t > self._cand_t and (t - self._cand_t) - (t_receive - self._cand_r) <= self._max_jump:
                self._cand_n += 1
            else:
                self._cand_n = 1
            self._cand_t, self._cand_r = t, t_receive
            if self._cand_n < self._confirm:
                return "time_jump"
        return self._restart(raw, t_receive)

    def _restart(self, raw: int, t_receive: float) -> float:
        if self._unwrapper is not None:
            self._unwrapper.reset()
        self.resets += 1
        self.was_reset = True
        return self._commit(raw, t_receive)
