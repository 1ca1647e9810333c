"""DroneCAN frames -> samples: reassembly, the library's DSDL decode, checks, node health, time.

:class:`DroneCanDecoder` has the frame-decoder interface of the DBC driver's :class:`~drivers.can.decoder.CanDecoder`
(``feed``, ``flush``, ``reset_sequences``, ``receive_filters``, ``health``, ``bus_errors``), so the DBC driver's
live bus (:class:`~drivers.can.source.CanSource`: reopen with backoff, receive-time mapping) and log replay
(:class:`~drivers.can.replay.CanReplay`: candump, ASC, BLF) run it unchanged.

Every frame is accounted for: ``frames == frames_consumed + frames_discarded + frames_ignored + frames_pending``,
where *consumed* frames made a transfer that was used (a sample or a NodeStatus), *discarded* ones are counted
under a rejection reason (bad data: ``rejections``), *ignored* ones under an ignore reason (traffic this source does
not read: other message types, services, anonymous transfers, filtered nodes), and *pending* ones are in
multi-frame transfers not finished yet.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import can

from alphanav.drivers.base import LinkState, RejectionCounter, SequenceTracker, SeqVerdict, SourceHealth
from alphanav.drivers.can.errors import BusErrorState
from alphanav.drivers.clocksync import ClockOffset
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce, Vector3

from . import convert
from .config import DroneCanConfig
from .nodes import NodeTable
from .timing import StreamTime
from .transfers import Reassembler, Rejected, Transfer
from .types import ANGULAR_ACCELERATION, FIX2, NODE_STATUS, RAW_IMU, MessageType, message_type

#: The layout version of alphanav.ins.AngularAccelerationTriad this receiver reads.
TRIAD_VERSION = 1

#: Fix2's ``gnss_time_standard`` values.
GNSS_TIME_STANDARDS = ("none", "TAI", "UTC", "GPS")

#: What a library decode raises for a payload that does not fit its type.
_PAYLOAD_ERRORS = (ValueError, IndexError, KeyError, TypeError, OverflowError, AttributeError)

_SERVICE_BIT = 0x80
_EXPIRE_PERIOD_S = 0.1


@dataclass
class _Stream:
    """One message type from one node: transfer ids, time."""

    tids: SequenceTracker
    time: StreamTime
    seq: int = 0


@dataclass
class _Input:
    kind: str
    message: str
    node_id: int  # configured (0: the first node heard)
    locked: int = 0  # the node it is read from (0 until one is heard)
    samples: int = 0
    last_time_sensor: float | None = None
    others: set[int] = field(default_factory=set)
    #: Fix2 only: the latest fix's GNSS time (``gnss_timestamp``, its standard, the leap seconds), reported only.
    gnss_time: dict[str, object] | None = None


class DroneCanDecoder:
    """Frames of one DroneCAN bus -> samples; see the module docstring.

    Parameters
    ----------
    config : DroneCanConfig
    decode_error_frames : bool
        Read SocketCAN error frames' classes (as the DBC driver).
    clock : callable, optional
        The "now" of the silence checks in :meth:`health` (``time.monotonic`` on a live bus); by default the
        time of the latest frame (a replay then reports silence deterministically).
    """

    def __init__(
        self,
        config: DroneCanConfig,
        *,
        decode_error_frames: bool = False,
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.config = config
        self.source = config.source
        self._clock = clock
        self.types: dict[str, MessageType] = {
            name: message_type(name) for name in {NODE_STATUS, *(m.message for m in config.inputs().values())}
        }
        self._by_id = {t.data_type_id: t for t in self.types.values()}
        self._status_id = self.types[NODE_STATUS].data_type_id
        self.reassembler = Reassembler(
            {t.data_type_id: t.base_crc for t in self.types.values()}, timeout_s=config.transfer_timeout_s
        )
        self.inputs = {k: _Input(k, m.message, m.node_id) for k, m in config.inputs().items()}
        self._inputs_of: dict[str, list[_Input]] = {}
        for inp in self.inputs.values():
            self._inputs_of.setdefault(inp.message, []).append(inp)
        self._nodes_allowed = frozenset(config.nodes)
        self.nodes = NodeTable(silent_after_s=config.silent_after_s)
        self._streams: dict[tuple[int, int], _Stream] = {}
        self.clocks: dict[int, ClockOffset] = {}
        self.rejections = RejectionCounter(config.source)
        self.ignored = RejectionCounter(config.source)
        self.events: Counter[str] = Counter()
        self.event_detail: dict[str, str] = {}
        self.bus_errors = BusErrorState(decode=decode_error_frames)
        rot = config.C_bs
        self._rotate = None if rot == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)) else rot
        self._integral = config.imu_value == "integral"
        self.frames = 0
        self.frames_consumed = 0
        self.frames_discarded = 0
        self.frames_ignored = 0
        self.transfers = 0
        self.transfers_fd = 0  # of them, sent in CAN FD frames
        self._last_t = 0.0
        self._next_expire = 0.0
        self._rejected: list[Rejected] = []

    # -- frames -------------------------------------------------------------------------------------------------

    def feed(self, msg: can.Message, time_receive: float, out: list[Sample]) -> None:
        """Decode one frame received at ``time_receive`` (s, host monotonic); append finished samples to ``out``."""
        self.frames += 1
        t = time_receive
        self._last_t = max(self._last_t, t)
        if t >= self._next_expire:
            self._next_expire = t + _EXPIRE_PERIOD_S
            self._housekeeping(t)
        if msg.is_error_frame:
            self.bus_errors.update(msg.arbitration_id, msg.data, t)
            self._reject("error_frame", self.bus_errors.last, 1)
            return
        if msg.is_remote_frame:
            self._reject("remote_frame", f"id 0x{msg.arbitration_id:x}", 1)
            return
        can_id = msg.arbitration_id
        if not msg.is_extended_id:
            self._ignore("standard_id", f"id 0x{can_id:x}: DroneCAN uses 29-bit identifiers", 1)
            return
        if can_id & _SERVICE_BIT:
            self._ignore("service_transfer", f"id 0x{can_id:08x}", 1)
            return
        node = can_id & 0x7F
        if node == 0:
            self._ignore("anonymous_transfer", f"id 0x{can_id:08x}", 1)
            return
        dtid = (can_id >> 8) & 0xFFFF
        if dtid not in self._by_id:
            self._ignore("unmapped_type", f"data type {dtid} from node {node}", 1)
            return
        if self._nodes_allowed and node not in self._nodes_allowed:
            self._ignore("filtered_node", f"node {node} is not in nodes", 1)
            return
        rejected = self._rejected
        try:
            transfer = self.reassembler.push(can_id, msg.data, t, rejected, msg.is_fd)
            for r in rejected:
                self._reject(r.reason, r.detail, r.frames)
            rejected.clear()
            if transfer is not None:
                self._transfer(transfer, t, out)
        except Exception as exc:  # a frame must never take the driver down: counted, not hidden
            rejected.clear()
            lost = self.frames - self.frames_consumed - self.frames_discarded - self.frames_ignored
            self._reject("internal_error", f"{type(exc).__name__}: {exc}", lost - self.reassembler.pending_frames)

    def decode(self, messages: Iterable[tuple[can.Message, float]]) -> list[Sample]:
        """Feed ``(message, time_receive)`` pairs; return the samples they completed."""
        out: list[Sample] = []
        for msg, t in messages:
            self.feed(msg, t, out)
        return out

    def _reject(self, reason: str, detail: str, frames: int) -> None:
        self.rejections.reject(reason, detail)
        self.frames_discarded += frames

    def _ignore(self, reason: str, detail: str, frames: int) -> None:
        self.ignored.reject(reason, detail)
        self.frames_ignored += frames

    def _housekeeping(self, now: float) -> None:
        for r in self.reassembler.expire(now):
            self._reject(r.reason, r.detail, r.frames)
        self._housekeeping_silence(now)

    def _housekeeping_silence(self, now: float) -> None:
        for node in self.nodes.check_silence(now):
            self.events["node_silent"] += 1
            self.event_detail["node_silent"] = f"node {node.node_id}: nothing since {node.last_seen:.3f} s"

    # -- transfers ----------------------------------------------------------------------------------------------

    def _transfer(self, tr: Transfer, t: float, out: list[Sample]) -> None:
        self.transfers += 1
        if tr.fd:
            self.transfers_fd += 1
        mtype = self._by_id[tr.data_type_id]
        node = self.nodes.heard(tr.source_node, t)
        where = f"{mtype.name} from node {tr.source_node}"
        key = (tr.source_node, tr.data_type_id)
        stream = self._streams.get(key)
        if stream is None:
            stream = self._streams[key] = _Stream(
                SequenceTracker(32), StreamTime(max_jump_s=self.config.max_jump_s, confirm=self.config.restart_confirm)
            )
        verdict, step = stream.tids.check(tr.transfer_id)
        if verdict is SeqVerdict.DUPLICATE:
            self._reject("duplicate_transfer", f"{where}: transfer id {tr.transfer_id} again", tr.frames)
            return
        if verdict is SeqVerdict.OLD:
            self._reject("out_of_order", f"{where}: transfer id {tr.transfer_id} is {-step} behind", tr.frames)
            return
        stream.seq += max(step, 1)
        if verdict is SeqVerdict.GAP:
            self.events["lost_transfers"] += step - 1
        try:
            value = (mtype.decode_fd if tr.fd else mtype.decode)(tr.payload)
        except _PAYLOAD_ERRORS as exc:
            self._reject("bad_payload", f"{where}: {exc}", tr.frames)
            return
        if tr.data_type_id == self._status_id:
            event = self.nodes.status(
                node,
                int(value.health),
                int(value.mode),
                int(value.uptime_sec),
                int(value.vendor_specific_status_code),
                t,
            )
            if event is not None:
                self.events[f"node_{event}"] += 1
                self.event_detail[f"node_{event}"] = f"node {tr.source_node}: uptime {int(value.uptime_sec)} s, " + (
                    "back again soon after the last step back: two devices share this node id"
                    if event == "conflict"
                    else "went back: the node restarted"
                )
            self.frames_consumed += tr.frames
            if mtype.name not in self._inputs_of:
                return
        readers = [i for i in self._inputs_of.get(mtype.name, ()) if self._reads_from(i, tr.source_node)]
        if not readers:
            self._reject("other_node", f"{where}: this input is read from another node", tr.frames)
            return
        if node.health is not None and node.health > self.config.max_node_health:
            self._reject("node_unhealthy", f"{where}: NodeStatus health {node.health}", tr.frames)
            return
        name = mtype.name
        if name == FIX2:
            fix = convert.fix2(value, min_status=self.config.min_fix_status)
            if isinstance(fix[0], str):
                self._reject(fix[0], f"{where}: {fix[1]}", tr.frames)
                return
        elif name == RAW_IMU:
            imu = convert.raw_imu(value, integral=self._integral)
            if isinstance(imu[0], str):
                self._reject(imu[0], f"{where}: {imu[1]}", tr.frames)
                return
        else:
            assert name == ANGULAR_ACCELERATION
            alpha = convert.angular_acceleration(value, version=TRIAD_VERSION)
            if isinstance(alpha[0], str):
                self._reject(str(alpha[0]), f"{where}: {alpha[1]}", tr.frames)
                return
        timed = self._time(tr, stream, int(value.timestamp.usec), t, where)
        if timed is None:
            return
        time_s, time_sensor = timed
        src, seq = self.source, stream.seq
        self.frames_consumed += tr.frames
        for inp in readers:
            inp.samples += 1
            inp.last_time_sensor = time_sensor
            kind = inp.kind
            if kind == "gps":
                std = int(value.gnss_time_standard)
                inp.gnss_time = {
                    "usec": int(value.gnss_timestamp.usec),
                    "standard": GNSS_TIME_STANDARDS[std] if std < len(GNSS_TIME_STANDARDS) else str(std),
                    "leap_seconds": int(value.num_leap_seconds),
                }
                lat, lon, h, v_n, s_ne, s_d, s_v, fix_type, sats = fix  # type: ignore[misc]
                out.append(
                    GpsFix(
                        time_s,
                        lat,
                        lon,
                        h,
                        s_ne,
                        s_d,
                        v_n,
                        s_v,
                        fix_type,
                        sats,
                        self.config.lever_arm_b,
                        time_sensor,
                        t,
                        src,
                        seq,
                    )
                )
            elif kind == "angular_rate":
                out.append(AngularRate(time_s, self._body(imu[0]), time_sensor, t, src, seq))  # type: ignore[arg-type]
            elif kind == "specific_force":
                out.append(SpecificForce(time_s, self._body(imu[1]), time_sensor, t, src, seq))  # type: ignore[arg-type]
            else:
                out.append(AngularAcceleration(time_s, self._body(alpha), time_sensor, t, src, seq))  # type: ignore[arg-type]

    def _reads_from(self, inp: _Input, node: int) -> bool:
        if inp.locked == 0:
            if inp.node_id not in (0, node):
                inp.others.add(node)
                return False
            inp.locked = node
        if inp.locked != node:
            inp.others.add(node)
            return False
        return True

    def _time(
        self, tr: Transfer, stream: _Stream, usec: int, t: float, where: str
    ) -> tuple[float, float | None] | None:
        """``(time, time_sensor)`` of a transfer, or None when it is refused (counted)."""
        policy = self.config.time_policy
        if usec == 0:
            if policy == "sensor":
                self._reject("no_timestamp", f"{where}: timestamp 0 (unknown) under the sensor time policy", tr.frames)
                return None
            self.events["no_timestamp"] += 1
            return t, None
        accepted = stream.time.accept(usec, tr.time_receive)
        if isinstance(accepted, str):
            if policy == "receive":  # the timestamp is only reported: a repeated or stepped one is no reason
                return t, usec * 1e-6
            self._reject(accepted, f"{where}: timestamp {usec} us", tr.frames)
            return None
        t_sensor, restarted = accepted
        if policy == "receive":
            return t, t_sensor
        if policy == "sensor":
            return t_sensor + self.config.time_offset_s, t_sensor
        clock = self.clocks.get(tr.source_node)
        if clock is None:
            cfg = self.config
            clock = self.clocks[tr.source_node] = ClockOffset(
                window_s=cfg.sync_window_s, slew=cfg.sync_slew, step_s=cfg.sync_step_s
            )
        elif restarted:
            clock.reset()
        clock.observe_one_way(t_sensor, tr.time_receive)
        return t_sensor + clock.applied(t_sensor), t_sensor

    def _body(self, v: Vector3) -> Vector3:
        rot = self._rotate
        if rot is None:
            return v
        x, y, z = v
        return (
            rot[0][0] * x + rot[0][1] * y + rot[0][2] * z,
            rot[1][0] * x + rot[1][1] * y + rot[1][2] * z,
            rot[2][0] * x + rot[2][1] * y + rot[2][2] * z,
        )

    # -- end of input, health -----------------------------------------------------------------------------------

    @property
    def frames_pending(self) -> int:
        """Frames held in multi-frame transfers not finished yet."""
        return self.reassembler.pending_frames

    def flush(self) -> None:
        """Reject every pending (incomplete) transfer: call when the source ends, so nothing stays uncounted."""
        for r in self.reassembler.flush():
            self._reject(r.reason, r.detail, r.frames)

    def reset_sequences(self) -> None:
        """The bus was reopened: the pending transfers are rejected and the transfer-id trackers start over."""
        self.flush()
        for s in self._streams.values():
            s.tids.reset()

    def receive_filters(self) -> list[dict[str, int | bool]]:
        """python-can filters passing the message frames of the read data types (any node, any priority)."""
        return [
            {"can_id": dtid << 8, "can_mask": 0xFFFF80, "extended": True}  # data type id and the service bit
            for dtid in sorted(self._by_id)
        ]

    def health(self) -> dict[str, object]:
        """Counts, inputs, nodes and clocks for the health and status reports (plain types)."""
        now = self._clock() if self._clock is not None else self._last_t
        self._housekeeping_silence(now)
        return {
            "source": self.source,
            "protocol": "dronecan",
            "frames": self.frames,
            "rejections": self.rejections.snapshot(),
            "rejected": self.rejections.total,
            "last_rejection": dict(sorted(self.rejections.last_detail.items())),
            "ignored": self.ignored.snapshot(),
            "ignored_total": self.ignored.total,
            "frames_consumed": self.frames_consumed,
            "frames_discarded": self.frames_discarded,
            "frames_ignored": self.frames_ignored,
            "frames_pending": self.frames_pending,
            "transfers": self.transfers,
            "transfers_fd": self.transfers_fd,
            "events": dict(sorted(self.events.items())),
            "event_detail": dict(sorted(self.event_detail.items())),
            "inputs": {
                i.kind: {
                    "message": i.message,
                    "node_id": i.locked or None,
                    "samples": i.samples,
                    "last_time_sensor": i.last_time_sensor,
                    "other_nodes": sorted(i.others),
                    **({"gnss_time": i.gnss_time} if i.gnss_time is not None else {}),
                }
                for i in self.inputs.values()
            },
            "nodes": self.nodes.snapshot(now),
            "bus_errors": self.bus_errors.snapshot(),
            "time_policy": self.config.time_policy,
            "clock": {str(n): c.status() for n, c in sorted(self.clocks.items())},
        }

    def source_health(self, link: LinkState) -> SourceHealth:
        """The decoder's part of its driver's :class:`~drivers.base.SourceHealth` (the bus source adds the bus's).

        ``counts`` carries the frames pending in transfers and the node events (``node_silent``,
        ``node_restart``, ``node_conflict``, ``lost_transfers``, ``no_timestamp``); ``detail`` the full report of
        :meth:`health` (inputs, nodes, clocks).
        """
        detail = self.health()
        counts = {"frames_pending": self.frames_pending, **{k: int(v) for k, v in sorted(self.events.items())}}
        return SourceHealth(
            source=self.source,
            link=link,
            frames=self.frames,
            rejected=self.rejections.snapshot(),
            rejected_total=self.rejections.total,
            rejected_detail=dict(sorted(self.rejections.last_detail.items())),
            ignored=self.ignored.snapshot(),
            counts=counts,
            detail=detail,
        )
