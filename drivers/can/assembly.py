"""Epoch assembly: the frames of one epoch (equal counters) become one sample, or one counted rejection.

An epoch group (a triad's XY and Z messages, or the GPS fix's five) keeps up to two pending epochs: the newest
counter, and the one before it while it still lacks a message. A frame with either counter fills its message's
slot; a frame with a newer counter starts the next epoch, and the older pending epoch, if any, is rejected
(``incomplete_epoch``), never dropped silently, as it is when the newer one completes first (its sample would go
back in time). So a frame of the next epoch that passes the last frame of this one (a sensor sending by
identifier priority from several transmit mailboxes) costs no epoch. So is a pending
epoch that began more than ``epoch_timeout_s`` (receive time) before the frame that arrives now: after an
outage the counter may have come round to the pending value, and its frames belong to another epoch. Frames behind
the counter are ``out_of_order``; more of them in a row than two whole epochs have (a sensor restart, an outage of
more than half the counter's range) and the counter is taken anew from the next one, as after a bus reopen
(:meth:`EpochAssembler.reset_sequence`); ``seq`` goes on increasing across such restarts. Value faults
found in a frame (out of range, not finite, bad status) mark the whole epoch, which is rejected once when it
completes or is superseded. A complete epoch's sensor time is unwrapped and checked (backwards, jump) before the
sample is built.

Sensor time. The raw time stamp is unwrapped with the wrap count that puts it nearest to the last accepted time
plus the receive time elapsed since, so a short clock (12 bits of ms wrap every 4.096 s) stays right across an
outage, and a stamp that is more than half a wrap ahead counts as a step back. An epoch whose time does not advance
is ``time_backwards``; one that runs ahead of the receive time elapsed since the last accepted epoch by more than
``max_time_jump_s`` is ``time_jump``. Neither moves the reference: only accepted epochs do (and epochs rejected
for their values whose time passes both checks, since they still show the sensor clock moving on). After
``time_resync_after`` epochs in a row going backwards (a restart), or ahead on one consistent new timeline (a clock
that was set), the sensor's new clock is taken and ``time`` stays continuous (sensor time policy).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from alphanav.drivers.base import SequenceTracker, SeqVerdict
from alphanav.drivers.can.binding import GroupBinding, ValueSlot, channel_field
from alphanav.drivers.can.codec import RawValues
from alphanav.drivers.can.config import IDENTITY, ArrayMap, GpsMap, TriadMap
from alphanav.drivers.clocksync import ClockOffset
from alphanav.estimator.samples import (
    AccelArraySample,
    AngularAcceleration,
    AngularRate,
    GpsFix,
    Sample,
    SpecificForce,
)

#: reject(reason, detail, frames discarded)
Reject = Callable[[str, str, int], None]
Fault = tuple[str, str]

TRIAD_CLASSES: dict[str, Any] = {
    "angular_acceleration": AngularAcceleration,
    "specific_force": SpecificForce,
    "angular_rate": AngularRate,
}


def _value(v: ValueSlot) -> tuple[int, int, float, float, float]:
    return v.slot, v.index, v.dbc_scale, v.dbc_offset, v.factor


class EpochAssembler:
    """Pairs the frames of one group by counter and turns complete epochs into samples (see the module doc)."""

    def __init__(
        self,
        group: GroupBinding,
        *,
        source: str,
        time_policy: str,
        time_offset_s: float,
        reject: Reject,
        clock_offset: ClockOffset | None = None,
    ) -> None:
        self.kind = group.kind
        self._group = group
        self._source = source
        self._reject = reject
        self._use_sensor_time = time_policy == "sensor"
        self._time_offset_s = time_offset_s
        # time policy "host": the source's sensor-to-host offset (None otherwise)
        self._host_offset = clock_offset if time_policy == "host" else None
        if time_policy == "host" and clock_offset is None:
            raise ValueError("time_policy 'host' needs a ClockOffset")
        self._size = len(group.messages)
        self._counter_index = group.counter
        self._seq = SequenceTracker(group.counter_modulus) if group.counter is not None else None
        self._time_at = group.time
        self._tick = group.time_tick_s
        self._per_tick = 1.0 / group.time_tick_s if group.time is not None else 0.0
        self._modulus = group.time_modulus
        self._half_modulus = group.time_modulus // 2
        self._status_slot, self._status_index = group.status if group.status is not None else (-1, -1)
        self._status_mask = group.status_reject_mask
        self._max_jump_s = group.config.max_time_jump_s
        self._resync_after = group.config.time_resync_after
        self._epoch_timeout = group.config.epoch_timeout_s
        self._seq_restart_after = 2 * len(group.messages) + 1  # out-of-order frames in a row
        self._old_run = 0
        # the newest pending epoch: its frames' values by slot, their number, its first fault, counter, the receive
        # time of its first frame, and its seq
        self._parts: list[RawValues | None] = [None] * self._size
        self._n = 0
        self._fault: Fault | None = None
        self._pending: int | None = None
        self._began = 0.0
        self._epoch_seq = -1
        # the epoch before it, while it lacks a message: the same fields (_swap exchanges the two)
        self._prev_parts: list[RawValues | None] = [None] * self._size
        self._prev_fault: Fault | None = None
        self._prev_pending: int | None = None
        self._prev_n, self._prev_began, self._prev_seq = 0, 0.0, -1
        self._seq_unwrapped = -1  # the counter unwrapped, at the newest epoch begun
        # the reference of the time checks: the last accepted epoch (unwrapped ticks, s, receive time)
        self._last_ticks = 0
        self._last_time: float | None = None
        self._last_receive = 0.0
        self._time_shift_s = 0.0  # added to the sensor time after clock restarts, to keep `time` continuous
        self._backwards_run = 0
        self._jump_run = 0  # epochs in a row ahead on one new timeline, the latest of them at:
        self._jump_ticks = 0
        self._jump_receive = 0.0
        # statistics for health
        self.epochs = 0  # samples built
        self.parts_used = 0  # frame parts in those samples
        self.lost_epochs = 0
        self.clock_resyncs = 0
        self.sequence_resyncs = 0
        self.last_time_sensor: float | None = None

    @property
    def pending_frames(self) -> int:
        """Frames held in the pending epochs (neither a sample nor a rejection yet)."""
        return self._n + self._prev_n

    def add(self, slot: int, values: RawValues, fault: Fault | None, time_receive: float, out: list[Sample]) -> None:
        """Take one frame's extracted raw values for message ``slot`` of the group."""
        idx = self._counter_index
        if idx is None:  # a single-message group without counter: every frame is an epoch
            self._seq_unwrapped += 1
            self._epoch_seq = self._seq_unwrapped
            self._parts[0] = values
            self._n = 1
            self._fault = fault
            self._check_status(0, values)
            self._finish(time_receive, out)
            return
        counter = values[idx[slot]]
        if counter != self._pending:
            # a frame of the older pending epoch: its fields become the current ones until the end of this call
            older = counter == self._prev_pending and self._take_previous(time_receive)
            if not older and not self._begin(int(counter), slot, time_receive):
                return
        else:
            older = False
            if time_receive - self._began > self._epoch_timeout:  # the counter came round again: another epoch
                self._drop_all()
                self._restart_sequence(int(counter), time_receive)
        if self._parts[slot] is not None:
            self._reject("duplicate", f"{self._group.messages[slot]}: counter {counter} received twice", 1)
        else:
            self._parts[slot] = values
            self._n += 1
            if fault is not None and self._fault is None:
                self._fault = (fault[0], f"{self._group.messages[slot]}: {fault[1]}")
            if slot == self._status_slot:
                self._check_status(slot, values)
            if self._n == self._size:
                if self._prev_n and not older:  # the older epoch would now complete late: its sample would go
                    self._drop_previous()  # back in time
                self._finish(time_receive, out)
        if older:
            self._swap()

    def _take_previous(self, time_receive: float) -> bool:
        """Swap the older pending epoch in to take a frame, or reject it when it is stale (then False)."""
        if time_receive - self._prev_began > self._epoch_timeout:
            self._drop_previous()
            return False
        self._swap()
        return True

    def _swap(self) -> None:
        """Exchange the newest pending epoch with the one before it."""
        self._parts, self._prev_parts = self._prev_parts, self._parts
        self._n, self._prev_n = self._prev_n, self._n
        self._fault, self._prev_fault = self._prev_fault, self._fault
        self._pending, self._prev_pending = self._prev_pending, self._pending
        self._began, self._prev_began = self._prev_began, self._began
        self._epoch_seq, self._prev_seq = self._prev_seq, self._epoch_seq

    def _drop_previous(self) -> None:
        """Reject the older pending epoch as incomplete (or for its fault)."""
        self._swap()
        self._drop_pending("incomplete_epoch")
        self._swap()

    def _drop_all(self) -> None:
        """Reject both pending epochs, the older first."""
        if self._prev_n:
            self._drop_previous()
        if self._n:
            self._drop_pending("incomplete_epoch")

    def _check_status(self, slot: int, values: RawValues) -> None:
        if slot == self._status_slot and self._fault is None:
            status = int(values[self._status_index])
            if status & self._status_mask:
                self._fault = ("bad_status", f"{self._group.messages[slot]}: status 0x{status:02x}")

    def _begin(self, counter: int, slot: int, time_receive: float) -> bool:
        """A frame with a counter other than the pending one: start its epoch, or reject the frame."""
        seq = self._seq
        assert seq is not None
        pending = self._n or self._prev_n
        if pending:
            self._expire(time_receive)
        verdict, step = seq.check(counter)
        if verdict is SeqVerdict.OLD:
            self._old_run += 1
            if self._old_run < self._seq_restart_after:
                name = self._group.messages[slot]
                self._reject("out_of_order", f"{name}: counter {counter} is {-step} behind the current epoch", 1)
                return False
            self._drop_all()
            self._restart_sequence(counter, time_receive)
            return True
        self._old_run = 0
        if verdict is SeqVerdict.DUPLICATE:
            name = self._group.messages[slot]
            self._reject("duplicate", f"{name}: counter {counter} of an epoch already complete", 1)
            return False
        if pending:
            if self._prev_n:  # a third epoch begins: the oldest cannot complete in order any more
                self._drop_previous()
            if self._n:  # the newest so far becomes the older pending epoch
                self._swap()
        if verdict is SeqVerdict.GAP:
            self.lost_epochs += step - 1
            self._reject("sequence_gap", f"{self.kind}: {step - 1} epoch(s) lost before counter {counter}", 0)
        if verdict is SeqVerdict.FIRST:  # the very first epoch, or the first after reset_sequence
            self._seq_unwrapped = counter if self._seq_unwrapped < 0 else self._seq_unwrapped + 1
        else:
            self._seq_unwrapped += step
        self._pending = counter
        self._began = time_receive
        self._epoch_seq = self._seq_unwrapped
        return True

    def _expire(self, time_receive: float) -> None:
        """Reject the pending epochs that began more than ``epoch_timeout_s`` before ``time_receive``."""
        if self._prev_n and time_receive - self._prev_began > self._epoch_timeout:
            self._drop_previous()
        if self._n and time_receive - self._began > self._epoch_timeout:
            self._drop_pending("incomplete_epoch")

    def _restart_sequence(self, counter: int, time_receive: float) -> None:
        """Take ``counter`` as the new start of the sequence (nothing is pending): its epoch begins now."""
        assert self._seq is not None
        self._seq.reset()
        self._seq.check(counter)
        self._seq_unwrapped += 1
        self._old_run = 0
        self.sequence_resyncs += 1
        self._pending = counter
        self._began = time_receive
        self._epoch_seq = self._seq_unwrapped

    def reset_sequence(self) -> None:
        """The frames stopped (a bus reopen): reject the pending epoch and forget the counter, keep the clock."""
        self.flush()
        if self._seq is not None and self._seq_unwrapped >= 0:
            self._seq.reset()
            self._old_run = 0
            self.sequence_resyncs += 1

    def _drop_pending(self, reason: str) -> None:
        missing = [m for m, p in zip(self._group.messages, self._parts, strict=True) if p is None]
        if self._fault is not None:
            reason, detail = self._fault
        else:
            detail = f"{self.kind}: counter {self._pending} lacks {', '.join(missing)}"
        self._reject(reason, detail, self._n)
        self._clear()

    def _clear(self) -> None:
        self._parts = [None] * self._size
        self._n = 0
        self._fault = None
        self._pending = None

    def flush(self) -> None:
        """Reject the pending epochs, if any (the source ended or closed): nothing is left uncounted."""
        self._drop_all()

    def _finish(self, time_receive: float, out: list[Sample]) -> None:
        parts, n, fault = self._parts, self._n, self._fault
        self._clear()
        time_at = self._time_at
        if fault is not None:
            if time_at is not None:
                self._advance_time(int(parts[time_at[0]][time_at[1]]), time_receive)  # type: ignore[index]
            self._reject(fault[0], fault[1], n)
            return
        time_sensor = None
        if time_at is not None:
            raw = int(parts[time_at[0]][time_at[1]])  # type: ignore[index]
            time_sensor = self._check_time(raw, n, time_receive)
            if time_sensor is None:
                return
        if self._use_sensor_time:
            time = time_sensor + self._time_shift_s + self._time_offset_s  # type: ignore[operator]
        elif self._host_offset is not None and time_sensor is not None:  # "host" always has a clock
            offset = self._host_offset
            offset.observe_one_way(time_sensor, time_receive)
            time = time_sensor + offset.applied(time_sensor)
        else:
            time = time_receive
        self._build(parts, time, time_sensor, time_receive, n, out)  # type: ignore[arg-type]

    def _unwrap(self, raw: int, time_receive: float) -> int:
        """``raw`` in ticks on the unwrapped timeline: nearest to the last accepted time plus the receive time since."""
        if self._last_time is None:
            return raw
        elapsed = time_receive - self._last_receive
        expected = self._last_ticks + elapsed / self._tick if elapsed > 0.0 else self._last_ticks
        m = self._modulus
        return raw + m * round((expected - raw) / m)

    def _check_time(self, raw: int, n: int, time_receive: float) -> float | None:
        """The unwrapped sensor time in s, or None when the epoch was rejected for its time (see the module doc)."""
        last = self._last_time
        if last is None:
            ticks = raw
            t = raw * self._tick
        else:  # self._unwrap, inlined: this runs once per epoch
            elapsed = time_receive - self._last_receive
            ticks = self._last_ticks
            x = elapsed * self._per_tick if elapsed > 0.0 else 0.0  # the step the receive time expects, ticks
            m, half = self._modulus, self._half_modulus
            if x < half:  # the usual case, without a division: the forward step, or the step back, nearest to x
                d = (raw - ticks) % m
                ticks += d if d <= x + half else d - m
            else:
                ticks = raw + m * round((ticks + x - raw) / m)
            t = ticks * self._tick
            dt = t - last
            if dt <= 0.0:
                self._jump_run = 0
                self._backwards_run += 1
                detail = f"{self.kind}: sensor time {t:.6f} s does not advance past {last:.6f} s"
                if self._backwards_run >= self._resync_after:
                    self._resync(raw, time_receive)  # a restarted clock: its own value, no wraps yet
                    detail += f" ({self._resync_after} times in a row: clock resynchronized)"
                self._reject("time_backwards", detail, n)
                return None
            ahead = dt - elapsed if elapsed > 0.0 else dt
            if ahead > self._max_jump_s:
                self._time_jump(ticks, ahead, n, time_receive)
                return None
        self._backwards_run = self._jump_run = 0
        self._last_ticks, self._last_time, self._last_receive = ticks, t, time_receive
        self.last_time_sensor = t
        return t

    def _time_jump(self, ticks: int, ahead: float, n: int, time_receive: float) -> None:
        """Reject an epoch ahead of the receive clock; take its timeline once enough epochs in a row agree on it."""
        self._backwards_run = 0
        run = self._jump_run
        if (
            run
            and ticks > self._jump_ticks
            and (ticks - self._jump_ticks) * self._tick - (time_receive - self._jump_receive) <= self._max_jump_s
        ):
            run += 1
        else:
            run = 1
        self._jump_run, self._jump_ticks, self._jump_receive = run, ticks, time_receive
        detail = f"{self.kind}: sensor time ran {ahead:.6f} s ahead of the receive time"
        if run >= self._resync_after:
            self._resync(ticks, time_receive)  # a clock that was set: keep its wraps
            detail += f" ({self._resync_after} times in a row on one timeline: clock resynchronized)"
        self._reject("time_jump", detail, n)

    def _advance_time(self, raw: int, time_receive: float) -> None:
        """An epoch rejected for its values: its time moves the reference on when it passes both time checks."""
        ticks = self._unwrap(raw, time_receive)
        t = ticks * self._tick
        last = self._last_time
        if last is not None:
            dt = t - last
            elapsed = time_receive - self._last_receive
            if dt <= 0.0 or (dt - elapsed if elapsed > 0.0 else dt) > self._max_jump_s:
                return
        self._backwards_run = self._jump_run = 0
        self._last_ticks, self._last_time, self._last_receive = ticks, t, time_receive

    def _resync(self, ticks: int, time_receive: float) -> None:
        """Take the sensor's new clock at ``ticks``, shifted so that ``time`` stays continuous and increasing.

        The new clock's value maps to the last accepted time plus the receive time elapsed since; the sensor's own
        ``time_sensor`` follows its new clock.
        """
        last = self._last_time
        anchor = ticks * self._tick
        if last is not None:
            self._time_shift_s += last + max(0.0, time_receive - self._last_receive) - anchor
        if self._host_offset is not None:
            self._host_offset.reset()  # the offset of the old clock says nothing of the new one
        self._last_ticks, self._last_time, self._last_receive = ticks, anchor, time_receive
        self._backwards_run = self._jump_run = 0
        self.clock_resyncs += 1

    def _build(
        self, parts: list[RawValues], time: float, time_sensor: float | None, time_receive: float, n: int, out: list
    ) -> None:
        raise NotImplementedError


class TriadAssembler(EpochAssembler):
    """XY and Z frames -> AngularAcceleration, SpecificForce or AngularRate in the body frame."""

    def __init__(self, group: GroupBinding, **kwargs: Any) -> None:
        super().__init__(group, **kwargs)
        cfg = group.config
        assert isinstance(cfg, TriadMap)
        self._cls = TRIAD_CLASSES[group.kind]
        self._ax = _value(group.values["x"])
        self._ay = _value(group.values["y"])
        self._az = _value(group.values["z"])
        self._C_bs = None if cfg.C_bs == IDENTITY else cfg.C_bs

    def _build(
        self, parts: list[RawValues], time: float, time_sensor: float | None, time_receive: float, n: int, out: list
    ) -> None:
        sl, ix, s, o, f = self._ax
        x = (parts[sl][ix] * s + o) * f
        sl, ix, s, o, f = self._ay
        y = (parts[sl][ix] * s + o) * f
        sl, ix, s, o, f = self._az
        z = (parts[sl][ix] * s + o) * f
        rot = self._C_bs
        if rot is not None:
            (a, b, c), (d, e, g), (h, i, j) = rot
            x, y, z = a * x + b * y + c * z, d * x + e * y + g * z, h * x + i * y + j * z
        self.epochs += 1
        self.parts_used += n
        out.append(self._cls(time, (x, y, z), time_sensor, time_receive, self._source, self._epoch_seq))


class GpsAssembler(EpochAssembler):
    """The GPS frames -> GpsFix (lat/lon in rad, accuracies as 1-sigma, velocity only when valid)."""

    def __init__(self, group: GroupBinding, **kwargs: Any) -> None:
        super().__init__(group, **kwargs)
        cfg = group.config
        assert isinstance(cfg, GpsMap)
        self._cfg = cfg
        self._values = {name: _value(v) for name, v in group.values.items()}
        self._raw = dict(group.raw)
        self._has_vel = "vel_n" in self._values

    def _si(self, parts: list[RawValues], name: str) -> float:
        sl, ix, s, o, f = self._values[name]
        return float((parts[sl][ix] * s + o) * f)

    def _raw_int(self, parts: list[RawValues], name: str, default: int) -> int:
        at = self._raw.get(name)
        return default if at is None else int(parts[at[0]][at[1]])

    def _build(
        self, parts: list[RawValues], time: float, time_sensor: float | None, time_receive: float, n: int, out: list
    ) -> None:
        cfg = self._cfg
        fix_type = self._raw_int(parts, "fix_type", 3)
        if fix_type < cfg.min_fix_type:
            self._reject("no_fix", f"gps: fix type {fix_type} below {cfg.min_fix_type}", n)
            return
        pos_std_ne, pos_std_d = self._si(parts, "pos_std_ne"), self._si(parts, "pos_std_d")
        if not (pos_std_ne > 0.0 and pos_std_d > 0.0):
            self._reject("bad_accuracy", f"gps: position accuracy {pos_std_ne} m, {pos_std_d} m", n)
            return
        v_eb_n = vel_std = None
        if self._has_vel and self._raw_int(parts, "vel_valid", 1):
            vel_std = self._si(parts, "vel_std")
            if not vel_std > 0.0:
                self._reject("bad_accuracy", f"gps: velocity accuracy {vel_std} m/s", n)
                return
            v_eb_n = (self._si(parts, "vel_n"), self._si(parts, "vel_e"), self._si(parts, "vel_d"))
        self.epochs += 1
        self.parts_used += n
        out.append(
            GpsFix(
                time=time,
                lat=self._si(parts, "lat"),
                lon=self._si(parts, "lon"),
                height=self._si(parts, "height"),
                pos_std_ne=pos_std_ne,
                pos_std_d=pos_std_d,
                v_eb_n=v_eb_n,
                vel_std=vel_std,
                fix_type=fix_type,
                num_sats=self._raw_int(parts, "num_sats", 0),
                lever_arm_b=cfg.lever_arm_b,
                time_sensor=time_sensor,
                time_receive=time_receive,
                source=self._source,
                seq=self._epoch_seq,
            )
        )


class ArrayAssembler(EpochAssembler):
    """The header and channel frames of an accelerometer array -> AccelArraySample (``f_k`` in m/s^2, the
    configured order; no rotation: each value is along its accelerometer's own axis)."""

    def __init__(self, group: GroupBinding, **kwargs: Any) -> None:
        super().__init__(group, **kwargs)
        cfg = group.config
        assert isinstance(cfg, ArrayMap)
        self._channels = tuple(_value(group.values[channel_field(k)]) for k in range(len(cfg.channels)))

    def _build(
        self, parts: list[RawValues], time: float, time_sensor: float | None, time_receive: float, n: int, out: list
    ) -> None:
        f_k = tuple((parts[sl][ix] * s + o) * f for sl, ix, s, o, f in self._channels)
        self.epochs += 1
        self.parts_used += n
        out.append(AccelArraySample(time, f_k, time_sensor, time_receive, self._source, self._epoch_seq))


def make_assembler(group: GroupBinding, **kwargs: Any) -> EpochAssembler:
    """The assembler of a bound group (triad, GPS or accelerometer array)."""
    if group.kind == "gps":
        return GpsAssembler(group, **kwargs)
    if group.kind == "accel_array":
        return ArrayAssembler(group, **kwargs)
    return TriadAssembler(group, **kwargs)
