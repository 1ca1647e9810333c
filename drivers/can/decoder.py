"""The CAN decoder: python-can messages in, estimator samples out, every bad frame a counted rejection.

One :class:`CanDecoder` serves a live bus and a log replay alike (same object, same checks), so a replay produces
exactly the samples the live path would. Per frame: error and remote frames, the identifier (unknown, standard vs
extended), the FD flag and the length are checked against the DBC; the mapped signals are extracted by the
precompiled codec of :mod:`drivers.can.codec` with their declared ranges; the epoch assemblers of
:mod:`drivers.can.assembly` pair frames by counter, check sequence and time, and build the samples.

Nothing raised by a frame leaves :meth:`CanDecoder.feed`: a frame is a sample's part, a rejection with a reason,
or part of one of the (at most two) pending epochs of a group.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import can
import cantools
import cantools.database.can as cdb

from alphanav.drivers.base import LinkState, RejectionCounter, SourceHealth
from alphanav.drivers.can.assembly import EpochAssembler, make_assembler
from alphanav.drivers.can.binding import Binding, bind
from alphanav.drivers.can.codec import MessageCodec, RawValues, explain, first_fault
from alphanav.drivers.can.config import CanConfig
from alphanav.drivers.can.errors import BusErrorState
from alphanav.drivers.can.reasons import NON_DISCARDING
from alphanav.drivers.clocksync import ClockOffset
from alphanav.estimator.samples import Sample

_EXTENDED_KEY = 1 << 29  # above every 29-bit identifier: one int key for (id, is_extended)


def load_dbc(path: str | Any) -> cdb.Database:
    """Load a DBC (or any format cantools reads) strictly: overlapping signals are an error, at start-up."""
    try:
        db = cantools.database.load_file(str(path), strict=True)
    except (OSError, cantools.database.UnsupportedDatabaseFormatError, ValueError) as exc:
        raise ValueError(f"cannot load the CAN database {path}: {exc}") from exc
    if not isinstance(db, cdb.Database):
        raise ValueError(f"{path} is not a CAN database")
    return db


class _Route:
    """What one identifier needs on the hot path."""

    __slots__ = ("codec", "extract", "is_fd", "length", "name", "own_signals", "targets", "unchecked")

    def __init__(
        self,
        codec: MessageCodec,
        targets: tuple[tuple[EpochAssembler, int], ...],
        own_signals: tuple[tuple[int, ...], ...],
    ) -> None:
        self.codec = codec
        self.own_signals = own_signals  # per target: the positions of the signals its group reads
        self.name = codec.name
        self.length = codec.length
        self.is_fd = codec.is_fd
        self.extract = codec.extract
        self.unchecked = codec.extract_unchecked
        self.targets = targets


class CanDecoder:
    """Decode and validate the frames of one CAN source.

    Parameters
    ----------
    config : CanConfig
        The source's name, DBC, signal map and time policy (its ``bus`` is not used here).
    database : cantools Database, optional
        An already loaded database; by default ``config.dbc`` is loaded.
    decode_error_frames : bool
        Read error frames in the SocketCAN layout (``linux/can/error.h``); otherwise only count them.

    Raises
    ------
    ValueError
        When the DBC cannot be loaded or the signal map does not fit it (every problem listed).
    """

    def __init__(
        self, config: CanConfig, *, database: cdb.Database | None = None, decode_error_frames: bool = False
    ) -> None:
        self.config = config
        self.source = config.source
        self.binding: Binding = bind(config.signals, database if database is not None else load_dbc(config.dbc))
        if config.time_policy != "receive":
            no_clock = [g.kind for g in self.binding.groups if g.time is None]
            if no_clock:
                raise ValueError(
                    f"time_policy {config.time_policy!r} needs a time stamp signal for {no_clock} (or use 'receive')"
                )
        #: The sensor clock's offset to the host clock (time policy "host"), shared by the groups.
        self.clock_offset = (
            ClockOffset(window_s=config.sync_window_s, slew=config.sync_slew, step_s=config.sync_step_s)
            if config.time_policy == "host"
            else None
        )
        self.rejections = RejectionCounter(config.source)
        self.bus_errors = BusErrorState(decode=decode_error_frames)
        self.assemblers = tuple(
            make_assembler(
                g,
                source=config.source,
                time_policy=config.time_policy,
                time_offset_s=config.time_offset_s,
                clock_offset=self.clock_offset,
                reject=self._reject,
            )
            for g in self.binding.groups
        )
        targets: dict[str, list[tuple[EpochAssembler, int]]] = {}
        own: dict[str, list[tuple[int, ...]]] = {}
        for asm, group in zip(self.assemblers, self.binding.groups, strict=True):
            for slot, name in enumerate(group.messages):
                targets.setdefault(name, []).append((asm, slot))
                own.setdefault(name, []).append(group.indices(slot))
        self._routes: dict[int, _Route] = {}
        for name, codec in self.binding.codecs.items():
            key = codec.frame_id | (_EXTENDED_KEY if codec.is_extended else 0)
            self._routes[key] = _Route(codec, tuple(targets[name]), tuple(own[name]))
        # frame accounting (in frame parts: a frame feeding two groups is two parts)
        self.frames = 0
        self.parts_received = 0
        self.parts_discarded = 0

    # -- the hot path -------------------------------------------------------------------------------------------

    def feed(self, msg: can.Message, time_receive: float, out: list[Sample]) -> None:
        """Decode one frame received at ``time_receive`` (s, host monotonic); append finished samples to ``out``."""
        self.frames += 1
        try:
            if msg.is_error_frame:
                self.parts_received += 1
                self.bus_errors.update(msg.arbitration_id, msg.data, time_receive)
                self._reject("error_frame", self.bus_errors.last, 1)
                return
            if msg.is_remote_frame:
                self.parts_received += 1
                self._reject("remote_frame", f"id 0x{msg.arbitration_id:x}", 1)
                return
            route = self._routes.get(msg.arbitration_id | (_EXTENDED_KEY if msg.is_extended_id else 0))
            if route is None:
                self.parts_received += 1
                self._unknown(msg)
                return
            self.parts_received += len(route.targets)
            data = msg.data
            if len(data) != route.length:
                self._reject_frame(route, "bad_length", f"{route.name}: {len(data)} bytes, expected {route.length}")
                return
            if msg.is_fd != route.is_fd:
                kind = "CAN FD" if msg.is_fd else "classic"
                self._reject_frame(route, "fd_mismatch", f"{route.name}: a {kind} frame")
                return
            values = route.extract(data)
            if values is None:  # a value out of range or not finite: it marks only the groups that read it
                self._faulty(route, route.unchecked(data), time_receive, out)
                return
            for asm, slot in route.targets:
                asm.add(slot, values, None, time_receive, out)
        except Exception as exc:  # a frame must never take the driver down: counted, not hidden
            # every part that is now neither in a sample, nor counted, nor pending was lost with the failure:
            # this frame's parts not yet handed on, and an epoch that had left its pending slot
            lost = self.parts_received - self.parts_used - self.parts_discarded - self.parts_pending
            self._reject("internal_error", f"{type(exc).__name__}: {exc}", lost)

    def _faulty(self, route: _Route, values: RawValues, time_receive: float, out: list[Sample]) -> None:
        layouts = route.codec.layouts
        faults = [first_fault(layouts, values, own) for own in route.own_signals]
        if all(f is None for f in faults):  # cannot happen: the checked extraction failed on some value
            faults = [explain(layouts, values)] * len(faults)
        for (asm, slot), fault in zip(route.targets, faults, strict=True):
            asm.add(slot, values, fault, time_receive, out)

    def decode(self, messages: Iterable[tuple[can.Message, float]]) -> list[Sample]:
        """Feed ``(message, time_receive)`` pairs; return the samples they completed."""
        out: list[Sample] = []
        for msg, t in messages:
            self.feed(msg, t, out)
        return out

    # -- rejections ---------------------------------------------------------------------------------------------

    def _reject(self, reason: str, detail: str, frames: int) -> None:
        self.rejections.reject(reason, detail)
        if reason not in NON_DISCARDING:
            self.parts_discarded += frames

    def _reject_frame(self, route: _Route, reason: str, detail: str) -> None:
        self._reject(reason, detail, len(route.targets))

    def _unknown(self, msg: can.Message) -> None:
        other = msg.arbitration_id | (0 if msg.is_extended_id else _EXTENDED_KEY)
        kind = "extended" if msg.is_extended_id else "standard"
        if other in self._routes:
            self._reject("id_type_mismatch", f"id 0x{msg.arbitration_id:x} as {kind}: the DBC says otherwise", 1)
        else:
            self._reject("unknown_id", f"{kind} id 0x{msg.arbitration_id:x}", 1)

    # -- end of input, health -----------------------------------------------------------------------------------

    def flush(self) -> None:
        """Reject every pending (incomplete) epoch: call when the source ends, so nothing stays uncounted."""
        for asm in self.assemblers:
            asm.flush()

    def reset_sequences(self) -> None:
        """The bus was reopened: reject every pending epoch (counted) and forget the counters.

        Nothing received before the outage can complete an epoch after it, and the counters' step across an
        outage of unknown length says nothing. Sensor clocks are kept: their checks use the receive time elapsed.
        """
        for asm in self.assemblers:
            asm.reset_sequence()

    @property
    def parts_pending(self) -> int:
        """Frame parts held in pending epochs."""
        return sum(a.pending_frames for a in self.assemblers)

    @property
    def parts_used(self) -> int:
        """Frame parts that went into samples, counted as they do: ``received == used + discarded + pending``."""
        return sum(a.parts_used for a in self.assemblers)

    def receive_filters(self) -> list[dict[str, int | bool]]:
        """python-can filters that pass exactly the mapped identifiers (for kernel filtering)."""
        filters: list[dict[str, int | bool]] = []
        for codec in (r.codec for r in self._routes.values()):
            mask = 0x1FFFFFFF if codec.is_extended else 0x7FF
            filters.append({"can_id": codec.frame_id, "can_mask": mask, "extended": codec.is_extended})
        return filters

    def source_health(self, link: LinkState) -> SourceHealth:
        """The decoder's part of its driver's :class:`~drivers.base.SourceHealth` (the driver adds the bus's)."""
        counts = self.rejections.counts
        return SourceHealth(
            source=self.source,
            link=link,
            frames=self.frames,
            rejected=self.rejections.snapshot(),
            rejected_total=sum(n for r, n in counts.items() if r not in NON_DISCARDING),
            rejected_detail=dict(sorted(self.rejections.last_detail.items())),
            counts={"lost_epochs": sum(a.lost_epochs for a in self.assemblers)},
            detail=self.health(),
        )

    def health(self) -> dict[str, object]:
        """Counts for the health and status reports (plain types, safe to serialize)."""
        return {
            "source": self.source,
            "frames": self.frames,
            "rejections": self.rejections.snapshot(),
            "rejected": sum(n for r, n in self.rejections.counts.items() if r not in NON_DISCARDING),
            "last_rejection": dict(sorted(self.rejections.last_detail.items())),
            "groups": {
                a.kind: {
                    "samples": a.epochs,
                    "lost_epochs": a.lost_epochs,
                    "pending_frames": a.pending_frames,
                    "clock_resyncs": a.clock_resyncs,
                    "sequence_resyncs": a.sequence_resyncs,
                    "last_time_sensor": a.last_time_sensor,
                }
                for a in self.assemblers
            },
            "bus_errors": self.bus_errors.snapshot(),
            "time_policy": self.config.time_policy,
            "clock": None if self.clock_offset is None else self.clock_offset.status(),
        }
