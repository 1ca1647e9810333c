"""Bytes of one MAVLink source -> estimator samples; everything else a counted rejection or ignored message.

The pipeline for each chunk of bytes (a datagram, a stream read, a tlog record):

1. framing (:mod:`drivers.mavlink.framing`): CRC-checked frames; garbage, bad CRCs, unknown ids, truncation;
2. sender filter: the configured system and component id (``other_sender``, ignored);
3. signing (:mod:`drivers.mavlink.signing`) when a key is configured, before anything else may look at the
   message, so that forged traffic cannot disturb sequence tracking or time synchronisation. A message passed
   unsigned only because it is in ``accept_unsigned`` is used as configured, but it does not touch the state of
   its claimed sender: not the sequence counter, not the clock offsets (an unsigned SYSTEM_TIME or TIMESYNC is
   ignored as ``unsigned_time``; an unsigned sensor message is timed by an offset of its own);
4. sequence per sender (system id, component id): duplicates and late messages refused, gaps counted with
   the number of messages lost;
5. the message: the configured IMU, angular-acceleration and GNSS messages become samples (units and mounting
   in :mod:`drivers.mavlink.convert`, times in :mod:`drivers.mavlink.timebase`); SYSTEM_TIME and TIMESYNC
   feed the clock synchronisation (:mod:`drivers.mavlink.clocksync`); anything else is ignored, counted by
   type.

Rejections (bad data) and ignored messages (valid but not used) are counted separately, by reason, and never
raised. The decoder does no I/O; :class:`drivers.mavlink.source.MavlinkSource` drives it from a link, and the
benchmark and tests drive it with bytes directly.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from typing import Any

from alphanav.drivers.base import RejectionCounter, SequenceTracker, SeqVerdict
from alphanav.drivers.mavlink.clocksync import UNIX_USEC_THRESHOLD, SenderClock, TimesyncRequests
from alphanav.drivers.mavlink.config import MavlinkConfig
from alphanav.drivers.mavlink.convert import (
    AccelArrayConverter,
    AngularAccelConverter,
    GpsConverter,
    ImuConverter,
    Refusal,
    time_field,
)
from alphanav.drivers.mavlink.dialect import MESSAGES, MessageInfo, message_id
from alphanav.drivers.mavlink.framing import Frame, Framer
from alphanav.drivers.mavlink.signing import SignatureVerifier, signing_timestamp
from alphanav.drivers.mavlink.timebase import StreamClock
from alphanav.estimator.samples import (
    AccelArraySample,
    AngularAcceleration,
    AngularRate,
    GpsFix,
    Sample,
    SpecificForce,
)

#: Every reason a message (or stretch of bytes) is rejected as bad data; stable names, published in health.
REJECTION_REASONS = (
    # framing (drivers.mavlink.framing)
    "bad_prefix",
    "bad_crc",
    "unknown_message",
    "truncated",
    "bad_length",
    "mavlink1",
    # signing (drivers.mavlink.signing)
    "unsigned",
    "bad_signature",
    "signature_replay",
    "signature_stale",
    "signature_future",
    # sequence, per sender
    "duplicate",
    "out_of_order",
    "conflicting_stream",  # a second counter under one sender id: another sender claims it
    # values (drivers.mavlink.convert)
    "not_finite",
    "out_of_range",
    "saturated",
    "sensor_fault",
    "sensor_overrange",
    "sensor_flags",
    "array_size",
    "missing_accuracy",
    "missing_altitude",
    # time (drivers.mavlink.timebase)
    "time_backwards",
    "time_jump",
    # the decoder failed on a frame or a chunk of bytes (a bug: counted, never raised)
    "internal_error",
)
#: Every reason a valid message is not used (counted apart from the rejections).
IGNORE_REASONS = (
    "other_sender",
    "unconfigured_instance",
    "unsupported_message",
    "no_update",
    "partial_update",
    "no_fix",
    "unsigned_time",
)
#: Events counted in health: not refusals, but worth knowing.
EVENTS = (
    "sequence_gap",
    "second_counter",  # a second counter seen interleaved with a sender's own (its messages then refused)
    "sequence_restart",
    "clock_restart",
    "timesync_request",
    "timesync_round_trip",
    "timesync_slow",
)

#: Consecutive duplicates or late messages of one sender after which its counter is taken as restarted.
SEQUENCE_RESYNC_AFTER = 3
#: A message at most this many counts behind its sender's counter arrived late (``out_of_order``); further
#: behind, the step is a burst loss of up to 222 messages (a radio fade), counted as ``lost``. MAVLink links
#: (serial, radio, TCP, UDP on a LAN) reorder by a few messages at most, and a sensor message that really is old
#: is still refused by its stream's time (``time_backwards``) under either time policy.
SEQUENCE_MAX_BEHIND = 32
#: A step forward of at most this many counts continues a sender's counter; a larger one (a burst loss, a restart,
#: or another sender with the same id) is watched: if the old counter goes on, two senders share the id.
SEQUENCE_NEAR_AHEAD = 16
#: Late messages (behind the counter) that count on by one this many times in a row are a second sender's.
SEQUENCE_LATE_COUNTER = 3
#: TIMESYNC answers slower than this are not used, s.
MAX_ROUND_TRIP_S = 1.0

_INSTANCE_FIELDS = ("id", "gps_id")

#: Added to a sender key for the clock offsets of its unsigned messages (accepted by ``accept_unsigned``).
_UNSIGNED_KEY = 1 << 16

_MSG_SYSTEM_TIME = message_id("SYSTEM_TIME")
_MSG_TIMESYNC = message_id("TIMESYNC")


def sender_name(key: int) -> str:
    """``"system/component"`` of a sender key (``system << 8 | component``; ``" unsigned"`` for the offsets of its
    unsigned messages)."""
    name = f"{(key >> 8) & 0xFF}/{key & 0xFF}"
    return f"{name} unsigned" if key & _UNSIGNED_KEY else name


class _Binding:
    """A configured sensor: converter, source name, the sender it locked onto and that stream's clocks."""

    __slots__ = ("clock", "converter", "kind", "n_first", "n_second", "sender", "sender_clock", "source")

    def __init__(self, converter: Any, kind: str, source: str) -> None:
        self.converter = converter
        self.kind = kind  # "imu", "angular_acceleration", "gps", "accel_array"
        self.source = source
        self.sender: int | None = None
        self.clock: StreamClock | None = None  # the stream's sensor time, once locked
        self.sender_clock: SenderClock | None = None
        # samples produced: specific force and angular rate for an IMU, the one kind of the others
        self.n_first = 0
        self.n_second = 0


class _Route:
    """How one message id reaches its bindings: where its instance and time fields are."""

    __slots__ = ("bindings", "info", "instance_index", "time_boot_ms", "time_index")

    def __init__(self, info: MessageInfo) -> None:
        self.info = info
        self.instance_index = next((info.index[f] for f in _INSTANCE_FIELDS if f in info.index), None)
        tf = time_field(info.name)
        self.time_index, self.time_boot_ms = tf.position, tf.boot_ms
        self.bindings: dict[int, _Binding] = {}


def _near(seq: int, ref: int) -> bool:
    """``seq`` continues the counter that was at ``ref``: a few ahead, the same, or a few behind (late)."""
    step = (seq - ref) % 256
    return step <= SEQUENCE_NEAR_AHEAD or step >= 256 - SEQUENCE_MAX_BEHIND


class _Sender:
    """What is tracked per sender: its sequence counter, its message counts, and a second counter under its id.

    Two senders that use one system and component id (unsigned traffic that claims the sensor's id) show as two
    counters interleaved: a jump to another value, then the old counter going on. The counter heard first is
    followed; the other's messages are refused as ``conflicting_stream``.
    """

    __slots__ = (
        "conflicts",
        "gaps",
        "intruder",
        "intruder_idle",
        "last",
        "late",
        "late_run",
        "main_since_late",
        "messages",
        "previous",
        "previous_age",
        "refused_run",
        "seq",
        "tracker",
    )

    def __init__(self) -> None:
        self.tracker = SequenceTracker(256, max_behind=SEQUENCE_MAX_BEHIND)
        self.seq = 0  # unwrapped sequence number of the latest accepted message
        self.messages = 0
        self.gaps = 0
        self.refused_run = 0
        self.last: int | None = None  # the raw counter of the latest accepted message
        self.previous: int | None = None  # the counter followed before the latest far jump, for a while
        self.previous_age = 0
        self.intruder: int | None = None  # a second counter under this id, once seen interleaved
        self.intruder_idle = 0
        self.conflicts = 0
        self.late: int | None = None  # the latest message behind the counter, and how many counted on from it
        self.late_run = 0
        self.main_since_late = False

    def second_counter(self, seq: int) -> str | None:
        """``"conflicting_stream"`` for a message of a second counter; ``"restored"`` when the counter followed
        before a jump goes on (the jump was another sender's: follow the first again); None otherwise."""
        last = self.last
        if last is not None and (seq - last) % 256 >= 256 - SEQUENCE_MAX_BEHIND:  # behind the counter
            # counting on from the previous late one, with the sender's own counter in between (interleaved; a
            # restart onto a lower value has nothing in between and is followed after a few refusals)
            follows = self.late is not None and seq == (self.late + 1) % 256 and self.main_since_late
            self.late_run = self.late_run + 1 if follows else 1
            self.late, self.main_since_late = seq, False
            if self.intruder is not None and _near(seq, self.intruder):
                self.intruder, self.intruder_idle = seq, 0
                return "conflicting_stream"
            if self.late_run >= SEQUENCE_LATE_COUNTER:  # late messages that count on their own: a second sender
                self.intruder, self.intruder_idle = seq, 0
                self.conflicts += 1
                return "conflicting_stream"
            self._age()
            return None  # late (or a restart onto a lower value): the counter tracker decides
        if last is None or _near(seq, last):
            self.main_since_late = True
            self._age()
            return None
        if self.intruder is not None and _near(seq, self.intruder):
            self.intruder, self.intruder_idle = seq, 0
            return "conflicting_stream"
        if self.previous is not None and _near(seq, self.previous):
            self.intruder, self.intruder_idle = last, 0  # the jump was to another sender's counter
            self.previous = None
            self.conflicts += 1
            self.tracker.reset()
            return "restored"
        self._age()
        return None

    def _age(self) -> None:
        if self.previous is not None:
            self.previous_age += 1
            if self.previous_age > SEQUENCE_NEAR_AHEAD:  # the old counter did not go on: the counter jumped
                self.previous = None
        if self.intruder is not None:
            self.intruder_idle += 1
            if self.intruder_idle > 256:  # the second sender is gone
                self.intruder = None

    def accepted(self, seq: int, far_jump: bool) -> None:
        if far_jump and self.last is not None:
            self.previous, self.previous_age = self.last, 0
        self.last = seq


class MavlinkDecoder:
    """Turns the bytes of one MAVLink source into samples (see the module docstring).

    Parameters
    ----------
    config : MavlinkConfig
    replay : bool
        The bytes come from a log: signing does not compare timestamps with the wall clock.
    wall_clock : callable
        UNIX time in seconds, for the signing checks of live links.
    check_ignored_crc : bool
        Compute the CRC of datagrams of ignored messages too (the benchmark's baseline; see :attr:`unchecked_ids`).
    """

    def __init__(
        self,
        config: MavlinkConfig,
        *,
        replay: bool = False,
        wall_clock: Callable[[], float] = time.time,
        check_ignored_crc: bool = False,
    ):
        self.config = config
        self.rejected = RejectionCounter(config.name)
        self.ignored = RejectionCounter(config.name)
        self.ignored_types: Counter[str] = Counter()
        self.events: Counter[str] = Counter()
        self.verifier: SignatureVerifier | None = None
        if config.signing is not None:
            sc = config.signing
            self.verifier = SignatureVerifier(
                sc.secret_key(),
                accept_unsigned=frozenset(message_id(name) for name in sc.accept_unsigned),
                initial_timestamp=0 if replay else signing_timestamp(wall_clock()),
                max_future_ticks=None if replay or sc.max_future_s is None else int(sc.max_future_s * 100_000),
                wall_clock=wall_clock,
            )
        self.timesync = TimesyncRequests()
        #: Receive time of the latest message that passed the filters and signing (None before the first).
        self.last_message_time: float | None = None
        self.messages_accepted = 0
        self._filter_sys = config.system_id
        self._filter_comp = config.component_id
        self._filtering = config.system_id is not None or config.component_id is not None
        self._check_seq = config.check_sequence
        self._strict_time = config.time.policy == "sensor"
        self._fixed_offset = config.time.offset_s
        self._senders: dict[int, _Sender] = {}
        self._system_time_clocks: dict[int, StreamClock] = {}
        self._clocks: dict[int, SenderClock] = {}
        self._routes: dict[int, _Route] = {}
        for imu in config.imus:
            self._bind(ImuConverter(imu), "imu", imu.id, imu.source)
        for aa in config.angular_accels:
            self._bind(AngularAccelConverter(aa), "angular_acceleration", aa.id, aa.source)
        for gps in config.gps:
            self._bind(GpsConverter(gps), "gps", gps.id, gps.source)
        for arr in config.accel_arrays:
            self._bind(AccelArrayConverter(arr), "accel_array", arr.id, arr.source)
        if config.system_id is not None and config.component_id is not None:
            for route in self._routes.values():
                for binding in route.bindings.values():
                    self._lock(binding, route, config.system_id << 8 | config.component_id)
        #: The ids this configuration only counts as ignored (``unsupported_message``): a datagram of one of them
        #: is passed on without its CRC (framing's "unchecked ids"), unless the link is signed (then every frame's
        #: signature is checked, and its CRC with it) or ``check_ignored_crc`` asks for the CRC.
        self.unchecked_ids: frozenset[int] = frozenset()
        if self.verifier is None and not check_ignored_crc:
            used = {*self._routes, _MSG_SYSTEM_TIME, _MSG_TIMESYNC}
            self.unchecked_ids = frozenset(msgid for msgid in MESSAGES if msgid not in used)
        self.framer = Framer(self.rejected, accept_mavlink1=config.accept_mavlink1, unchecked=self.unchecked_ids)

    def _bind(self, converter: Any, kind: str, instance: int, source: str) -> None:
        route = self._routes.get(converter.msgid)
        if route is None:
            route = self._routes[converter.msgid] = _Route(MESSAGES[converter.msgid])
        route.bindings[instance] = _Binding(converter, kind, source or self.config.name)

    def _lock(self, binding: _Binding, route: _Route, key: int) -> None:
        """Bind a sensor to the sender ``key``: its stream clock and the sender's clock offsets."""
        binding.sender = key
        binding.clock = self._new_stream_clock(route.time_boot_ms)
        binding.sender_clock = self._sender_clock(key)

    # -- input -------------------------------------------------------------------------------------------

    def feed(self, data: bytes, time_receive: float, *, final: bool) -> list[Sample]:
        """Decode ``data`` received at ``time_receive`` (s); ``final`` for a whole datagram or tlog record."""
        out: list[Sample] = []
        try:
            frames = self.framer.feed(data, time_receive, final=final)
        except Exception as exc:  # no input may take the driver down: counted, not hidden
            self._internal_error(exc, f"{len(data)} bytes")
            return out
        for frame in frames:
            try:
                self._frame(frame, out)
            except Exception as exc:  # one frame failed: counted, and the next frames are decoded
                self._frame_failed(exc, frame)
        return out

    def finish(self, time_receive: float) -> list[Sample]:
        """The stream ended (EOF, end of log): decode what is left; an incomplete frame is ``truncated``."""
        out: list[Sample] = []
        try:
            frames = self.framer.finish(time_receive)
        except Exception as exc:  # as in feed
            self._internal_error(exc, "the end of the stream")
            return out
        for frame in frames:
            try:
                self._frame(frame, out)
            except Exception as exc:  # as in feed
                self._frame_failed(exc, frame)
        return out

    def _frame_failed(self, exc: Exception, frame: Frame) -> None:
        self._internal_error(exc, f"msgid {frame.msgid} from {frame.sysid}/{frame.compid}")

    def _internal_error(self, exc: Exception, where: str) -> None:
        self.rejected.reject("internal_error", f"{where}: {type(exc).__name__}: {exc}")

    def _frame(self, frame: Frame, out: list[Sample]) -> None:
        if self._filtering and (
            (self._filter_sys is not None and frame.sysid != self._filter_sys)
            or (self._filter_comp is not None and frame.compid != self._filter_comp)
        ):
            self.ignored.reject("other_sender", f"msgid {frame.msgid} from {frame.sysid}/{frame.compid}")
            return
        if self.verifier is not None:
            refusal = self.verifier.check(frame)
            if refusal is not None:
                self.rejected.reject(refusal, f"msgid {frame.msgid} from {frame.sysid}/{frame.compid}")
                return
            if not frame.signed:  # passed by accept_unsigned, with ids anyone can claim
                self._unsigned(frame, out)
                return
        key = frame.sysid << 8 | frame.compid
        sender = self._senders.get(key)
        if sender is None:
            sender = self._senders[key] = _Sender()
        if self._check_seq:
            seen = sender.conflicts
            second = sender.second_counter(frame.seq)
            if sender.conflicts > seen:  # a second counter found under this id, just now
                self.events["second_counter"] += 1
            if second == "conflicting_stream":
                self.rejected.reject(
                    "conflicting_stream",
                    f"seq {frame.seq} from {frame.sysid}/{frame.compid}: a second counter under this id (another "
                    "sender claims it; MAVLink signing prevents this)",
                )
                return
            verdict, step = sender.tracker.check(frame.seq)
            if second == "restored":
                verdict, step = SeqVerdict.NEXT, 1
            if verdict is SeqVerdict.NEXT:
                sender.seq += 1
                sender.refused_run = 0
            elif not self._sequence(frame, sender, verdict, step):
                return
            sender.accepted(frame.seq, verdict is SeqVerdict.GAP and step > SEQUENCE_NEAR_AHEAD)
        else:
            sender.seq += 1
        sender.messages += 1
        self.messages_accepted += 1
        self.last_message_time = frame.time_receive
        route = self._routes.get(frame.msgid)
        if route is not None:
            self._sensor(frame, key, sender.seq, route, out)
        elif frame.msgid == _MSG_SYSTEM_TIME:
            self._system_time(frame, key)
        elif frame.msgid == _MSG_TIMESYNC:
            self._timesync(frame, key)
        else:
            name = MESSAGES[frame.msgid].name
            self.ignored_types[name] += 1
            self.ignored.reject("unsupported_message", f"{name} from {sender_name(key)}")

    def _unsigned(self, frame: Frame, out: list[Sample]) -> None:
        """A message passed unsigned: used, but without touching its sender's sequence or clock offsets."""
        key = frame.sysid << 8 | frame.compid
        sender = self._senders.get(key)
        seq = 0 if sender is None else sender.seq
        self.messages_accepted += 1
        self.last_message_time = frame.time_receive
        route = self._routes.get(frame.msgid)
        if route is not None:
            self._sensor(frame, key, seq, route, out, trusted=False)
        elif frame.msgid in (_MSG_SYSTEM_TIME, _MSG_TIMESYNC):
            name = MESSAGES[frame.msgid].name
            self.ignored.reject("unsigned_time", f"{name} from {sender_name(key)}: unsigned, not used for time")
        else:
            name = MESSAGES[frame.msgid].name
            self.ignored_types[name] += 1
            self.ignored.reject("unsupported_message", f"{name} from {sender_name(key)}")

    def _sequence(self, frame: Frame, sender: _Sender, verdict: SeqVerdict, step: int) -> bool:
        """Anything but the next counter value: False when the frame is refused (duplicate, late)."""
        if verdict is SeqVerdict.DUPLICATE or verdict is SeqVerdict.OLD:
            sender.refused_run += 1
            if sender.refused_run < SEQUENCE_RESYNC_AFTER:
                reason = "duplicate" if verdict is SeqVerdict.DUPLICATE else "out_of_order"
                self.rejected.reject(reason, f"seq {frame.seq} from {frame.sysid}/{frame.compid}, step {step}")
                return False
            # the sender's counter restarted (or it does not count): follow it
            sender.tracker.reset()
            sender.tracker.check(frame.seq)
            self.events["sequence_restart"] += 1
            step = 1
        elif verdict is SeqVerdict.GAP:
            sender.gaps += 1
            self.events["sequence_gap"] += 1
        sender.refused_run = 0
        sender.seq += step  # 0 for the first message of a sender
        return True

    # -- sensors -----------------------------------------------------------------------------------------

    def _sensor(
        self, frame: Frame, key: int, seq: int, route: _Route, out: list[Sample], *, trusted: bool = True
    ) -> None:
        info = route.info
        v = info.unpack_from(frame.raw, frame.header_len, frame.payload_len)
        instance = v[route.instance_index] if route.instance_index is not None else 0
        binding = route.bindings.get(instance)
        if binding is None:
            self.ignored.reject("unconfigured_instance", f"{info.name} id {instance} from {sender_name(key)}")
            return
        if binding.sender != key:
            if binding.sender is not None:
                self.ignored.reject("other_sender", f"{info.name} id {instance} from {sender_name(key)}")
                return
            self._lock(binding, route, key)
        values = binding.converter.convert(v)
        if values.__class__ is Refusal:
            (self.rejected if values.rejected else self.ignored).reject(values.reason, values.detail)
            return
        # time: the stream's sensor time, then the policy's time
        raw_time = v[route.time_index]
        t_receive = frame.time_receive
        clock = binding.clock
        sender_clock = binding.sender_clock if trusted else self._sender_clock(key | _UNSIGNED_KEY)
        assert clock is not None and sender_clock is not None
        t_sensor = clock.accept(raw_time, t_receive, strict=self._strict_time)
        if isinstance(t_sensor, str):
            self.rejected.reject(t_sensor, f"{info.name} id {instance} from {sender_name(key)}: time {raw_time}")
            return
        if clock.was_reset and self._strict_time:
            self._clock_restarted(sender_clock)
        domain = sender_clock.unix if not route.time_boot_ms and raw_time >= UNIX_USEC_THRESHOLD else sender_clock.boot
        domain.observe_one_way(t_sensor, t_receive)
        if not self._strict_time:
            t = t_receive
        elif self._fixed_offset is not None:
            t = t_sensor + self._fixed_offset
        else:
            t = t_sensor + domain.applied(t_sensor)
        source = binding.source
        kind = binding.kind
        if kind == "imu":
            if values.f_ib_b is not None:
                out.append(SpecificForce(t, values.f_ib_b, t_sensor, t_receive, source, seq))
                binding.n_first += 1
            if values.omega_ib_b is not None:
                out.append(AngularRate(t, values.omega_ib_b, t_sensor, t_receive, source, seq))
                binding.n_second += 1
            return
        binding.n_first += 1
        if kind == "angular_acceleration":
            out.append(AngularAcceleration(t, values, t_sensor, t_receive, source, seq))
        elif kind == "accel_array":
            out.append(AccelArraySample(t, values, t_sensor, t_receive, source, seq))
        else:
            out.append(
                GpsFix(
                    time=t,
                    lat=values.lat,
                    lon=values.lon,
                    height=values.height,
                    pos_std_ne=values.pos_std_ne,
                    pos_std_d=values.pos_std_d,
                    v_eb_n=values.v_eb_n,
                    vel_std=values.vel_std,
                    fix_type=values.fix_type,
                    num_sats=values.num_sats,
                    lever_arm_b=binding.converter.cfg.lever_arm_b,
                    time_sensor=t_sensor,
                    time_receive=t_receive,
                    source=source,
                    seq=seq,
                )
            )

    # -- time --------------------------------------------------------------------------------------------

    def _sender_clock(self, key: int) -> SenderClock:
        clock = self._clocks.get(key)
        if clock is None:
            tc = self.config.time
            clock = self._clocks[key] = SenderClock(window_s=tc.sync_window_s, slew=tc.sync_slew, step_s=tc.sync_step_s)
        return clock

    def _new_stream_clock(self, boot_ms: bool) -> StreamClock:
        tc = self.config.time
        return StreamClock(
            tick=1e-3 if boot_ms else 1e-6, wraps=boot_ms, max_jump_s=tc.max_jump_s, confirm=tc.restart_confirm
        )

    def _clock_restarted(self, sender_clock: SenderClock) -> None:
        self.events["clock_restart"] += 1
        sender_clock.restarted()

    def _system_time(self, frame: Frame, key: int) -> None:
        unix_usec, boot_ms = MESSAGES[_MSG_SYSTEM_TIME].unpack(frame.payload)
        stream = self._system_time_clocks.get(key)
        if stream is None:
            stream = self._system_time_clocks[key] = self._new_stream_clock(True)
        boot_s = stream.accept(boot_ms, frame.time_receive, strict=self._strict_time)
        if isinstance(boot_s, str):
            self.rejected.reject(boot_s, f"SYSTEM_TIME from {sender_name(key)}: time_boot_ms {boot_ms}")
            return
        sender_clock = self._sender_clock(key)
        if stream.was_reset and self._strict_time:
            self._clock_restarted(sender_clock)
        sender_clock.system_time(unix_usec, boot_s, frame.time_receive)

    def _timesync(self, frame: Frame, key: int) -> None:
        tc1, ts1 = MESSAGES[_MSG_TIMESYNC].unpack(frame.payload)
        t4 = frame.time_receive
        clock = self._sender_clock(key)
        if tc1 == 0:  # the sender's own request: its clock read ts1 when it sent
            clock.domain(ts1 >= UNIX_USEC_THRESHOLD * 1000).observe_one_way(ts1 * 1e-9, t4)
            self.events["timesync_request"] += 1
            return
        t1 = self.timesync.answer(ts1)
        domain = clock.domain(tc1 >= UNIX_USEC_THRESHOLD * 1000)
        if t1 is None:  # an answer to someone else: the responder's clock read tc1 when it answered
            domain.observe_one_way(tc1 * 1e-9, t4)
            return
        round_trip = t4 - t1
        if not 0.0 <= round_trip <= MAX_ROUND_TRIP_S:
            self.events["timesync_slow"] += 1
            return
        domain.observe_round_trip((t1 + t4) * 0.5 - tc1 * 1e-9, round_trip, t4)
        self.events["timesync_round_trip"] += 1

    # -- status ------------------------------------------------------------------------------------------

    @property
    def samples(self) -> Counter[str]:
        """Samples produced, by kind (``specific_force``, ``angular_rate``, ``angular_acceleration``, ``gps``)."""
        counts: Counter[str] = Counter()
        for route in self._routes.values():
            for b in route.bindings.values():
                if b.kind == "imu":
                    counts["specific_force"] += b.n_first
                    counts["angular_rate"] += b.n_second
                else:
                    counts[b.kind] += b.n_first
        return +counts  # without the zero counts

    def health(self) -> dict[str, Any]:
        """Counters and states of the decoding, for status reports (plain types; keys stable)."""
        framer = self.framer
        return {
            "bytes": framer.bytes_in,
            "bytes_discarded": framer.bytes_discarded,
            "frames": framer.frames_out,
            "messages": self.messages_accepted,
            "samples": dict(sorted(self.samples.items())),
            "rejected": self.rejected.snapshot(),
            "rejected_total": self.rejected.total,
            "rejected_detail": dict(sorted(self.rejected.last_detail.items())),
            "ignored": self.ignored.snapshot(),
            "ignored_total": self.ignored.total,
            "ignored_messages": dict(sorted(self.ignored_types.items())),
            "events": dict(sorted(self.events.items())),
            "senders": {
                sender_name(k): {
                    "messages": s.messages,
                    "gaps": s.gaps,
                    "lost": s.tracker.lost,
                    "seq": s.seq,
                    "conflicting_stream": s.intruder is not None,
                }
                for k, s in sorted(self._senders.items())
            },
            #: A second sender under a followed sender's id now (its messages refused as conflicting_stream).
            "conflicting_stream": any(s.intruder is not None for s in self._senders.values()),
            "clocks": {sender_name(k): c.status() for k, c in sorted(self._clocks.items())},
            "signing": None if self.verifier is None else self.verifier.status(),
            "time_policy": self.config.time.policy,
        }
