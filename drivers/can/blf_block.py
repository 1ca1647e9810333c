"""BLF containers parsed as arrays, for the batch replay (:class:`drivers.can.batch.BatchLogReplay`).

A BLF log is a sequence of (usually zlib-compressed) containers of objects. :func:`drivers.can.logfiles.read_blf`
reads the containers and rejects the damaged ones; its parser gives each object as a ``can.Message`` (python-can's
``_parse_data``, a few microseconds per frame). :class:`ArrayParser` is that parser with one shortcut: a container
whose objects are all classic CAN frames in the common layout (``CAN_MESSAGE``, object header version 1, 48 bytes,
one after the other, a stamp below 2**53), with nothing after them but the start of an object that the next
container completes, is given as one :class:`BlfRows` of arrays. Any other container (error frames, CAN FD,
another object, padding, damage) is parsed by python-can's code as before, so its rejections, details and
messages are those of the per-frame path.

The arrays hold what python-can's message would: the time ``float(Decimal(stamp) * factor) + start`` is
``stamp / 10**5`` or ``stamp / 10**9`` plus the start, the same double (both divisions of exact values correctly
rounded); :meth:`BlfRows.message` makes the very message python-can makes, for the frames the batch replay feeds
frame by frame.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import can
import numpy as np
from can.io import blf as _blf

from alphanav.drivers.can.candump_block import Frames
from alphanav.drivers.can.logfiles import Reject, _BlfParser

_OBJECT = np.dtype(
    [
        ("signature", "S4"),
        ("header_size", "<u2"),
        ("header_version", "<u2"),
        ("object_size", "<u4"),
        ("object_type", "<u4"),
        ("flags", "<u4"),
        ("client_index", "<u2"),
        ("object_version", "<u2"),
        ("stamp", "<u8"),
        ("channel", "<u2"),
        ("message_flags", "u1"),
        ("dlc", "u1"),
        ("can_id", "<u4"),
        ("data", "u1", (8,)),
    ]
)
assert _OBJECT.itemsize == 48
_SIZE = 48
_BASE = _blf.OBJ_HEADER_BASE_STRUCT


class BlfRows:
    """Classic CAN frames of BLF containers as arrays (one entry per frame)."""

    __slots__ = ("can_id", "channel", "data", "dlc", "flags", "timestamp")

    def __init__(
        self,
        timestamp: np.ndarray,
        can_id: np.ndarray,
        flags: np.ndarray,
        dlc: np.ndarray,
        data: np.ndarray,
        channel: np.ndarray,
    ) -> None:
        self.timestamp = timestamp  # float64, s
        self.can_id = can_id  # uint32 as in the object: identifier and the extended flag
        self.flags = flags  # uint8: the message flags (direction, remote)
        self.dlc = dlc  # uint8 as in the object
        self.data = data  # (n, 8) uint8
        self.channel = channel  # int64: python-can's channel (the object's minus one)

    def __len__(self) -> int:
        return len(self.timestamp)

    def message(self, k: int) -> can.Message:
        """Frame ``k`` as python-can's BLF reader gives it."""
        can_id = int(self.can_id[k])
        flags = int(self.flags[k])
        dlc = int(self.dlc[k])
        return can.Message(
            timestamp=float(self.timestamp[k]),
            arbitration_id=can_id & 0x1FFFFFFF,
            is_extended_id=bool(can_id & _blf.CAN_MSG_EXT),
            is_remote_frame=bool(flags & _blf.REMOTE_FLAG),
            is_rx=not bool(flags & _blf.DIR),
            dlc=dlc,
            data=self.data[k].tobytes()[:dlc],
            channel=int(self.channel[k]),
        )


class ArrayParser(_BlfParser):
    """:class:`~drivers.can.logfiles._BlfParser` that gives a container of plain frames as one :class:`BlfRows`."""

    def _objects(self, data: bytes, where: str, reject: Reject) -> Iterator[Any]:
        rows = self._rows(data)
        if rows is None:
            yield from super()._objects(data, where, reject)
        else:
            yield rows

    def _rows(self, data: bytes) -> BlfRows | None:
        """The frames of ``data`` as arrays, the tail kept; None (nothing changed) where python-can's parse is
        needed."""
        n = len(data) // _SIZE
        rest = len(data) - n * _SIZE
        if rest >= 8:
            # python-can goes on at an object start here only; past it, a header that says the object is cut
            at = n * _SIZE
            if data[at : at + 4] != b"LOBJ" or (rest >= _BASE.size and _BASE.unpack_from(data, at)[3] <= rest):
                return None
        if n == 0:
            return None
        obj = np.frombuffer(data, dtype=_OBJECT, count=n)
        if not (
            (obj["signature"] == b"LOBJ").all()
            and (obj["header_version"] == 1).all()
            and (obj["object_size"] == _SIZE).all()
            and (obj["object_type"] == _blf.CAN_MESSAGE).all()
            and (obj["stamp"] < 1 << 53).all()
        ):
            return None
        stamp = obj["stamp"].astype(np.float64)  # exact below 2**53
        # python-can: float(Decimal(stamp) * factor), factor 1e-5 where the flags say 10 us, else 1e-9
        seconds = np.where(obj["flags"] == 1, stamp / 1e5, stamp / 1e9)
        self._tail = data[n * _SIZE :]
        self._pos = n * _SIZE
        return BlfRows(
            seconds + self.start_timestamp,
            obj["can_id"].copy(),
            obj["message_flags"].copy(),
            obj["dlc"].copy(),
            obj["data"].copy(),
            obj["channel"].astype(np.int64) - 1,
        )


class FrameBlock:
    """Frames read from a log for the batch replay: as arrays (:class:`~drivers.can.candump_block.Frames`, and
    whether each is CAN FD, remote or longer than 8 bytes), and as the parts they came in (messages, or
    :class:`BlfRows` whose messages are made on demand, for the frames fed frame by frame)."""

    __slots__ = ("frames", "segments", "special")

    def __init__(self, frames: Frames, special: np.ndarray, segments: list[tuple[Any, int, int]]) -> None:
        self.frames = frames
        self.special = special
        self.segments = segments  # (a list of messages or a BlfRows, start, stop): the frames, in order

    @classmethod
    def of(cls, parts: list[Any]) -> FrameBlock:
        """A block of ``parts``: messages and :class:`BlfRows`, in order."""
        cols: list[tuple[np.ndarray, ...]] = []
        segments: list[tuple[Any, int, int]] = []
        msgs: list[can.Message] = []

        def messages() -> None:
            n = len(msgs)
            if not n:
                return
            cols.append(
                (
                    np.fromiter((m.timestamp for m in msgs), np.float64, n),
                    np.fromiter((m.arbitration_id for m in msgs), np.int64, n),
                    np.fromiter((m.is_extended_id for m in msgs), bool, n),
                    np.fromiter((m.is_error_frame for m in msgs), bool, n),
                    np.fromiter((len(m.data) for m in msgs), np.int64, n),
                    np.fromiter((int.from_bytes(m.data, "little") for m in msgs), np.uint64, n),
                    np.fromiter((m.is_fd or m.is_remote_frame or len(m.data) > 8 for m in msgs), bool, n),
                )
            )
            segments.append((list(msgs), 0, n))
            msgs.clear()

        for part in parts:
            if not isinstance(part, BlfRows):
                msgs.append(part)
                continue
            messages()
            n = len(part)
            length = np.minimum(part.dlc, 8).astype(np.int64)  # python-can's data: the first dlc of 8 bytes
            data = np.where(np.arange(8) < length[:, None], part.data, 0).astype(np.uint8)
            cols.append(
                (
                    part.timestamp,
                    (part.can_id & 0x1FFFFFFF).astype(np.int64),
                    (part.can_id & _blf.CAN_MSG_EXT) != 0,
                    np.zeros(n, dtype=bool),
                    length,
                    np.ascontiguousarray(data).view("<u8").ravel(),
                    (part.flags & _blf.REMOTE_FLAG) != 0,
                )
            )
            segments.append((part, 0, n))
        messages()
        if not cols:
            empty = Frames(*(np.empty(0, dtype=t) for t in (np.float64, np.int64, bool, bool, np.int64, np.uint64)))
            return cls(empty, np.empty(0, dtype=bool), [])
        ts, ids, ext, err, dlc, data_le, special = (np.concatenate(c) for c in zip(*cols, strict=True))
        return cls(Frames(ts, ids, ext, err, dlc, data_le), special, segments)

    def __len__(self) -> int:
        return len(self.special)

    def join(self, other: FrameBlock) -> FrameBlock:
        """This block's frames, then ``other``'s."""
        a, b = self.frames, other.frames
        frames = Frames(
            *(
                np.concatenate((x, y))
                for x, y in (
                    (a.timestamp, b.timestamp),
                    (a.arbitration_id, b.arbitration_id),
                    (a.extended, b.extended),
                    (a.is_error, b.is_error),
                    (a.dlc, b.dlc),
                    (a.data_le, b.data_le),
                )
            )
        )
        return FrameBlock(frames, np.concatenate((self.special, other.special)), self.segments + other.segments)

    def cut(self, start: int, stop: int | None = None) -> FrameBlock:
        """Frames ``start:stop``."""
        stop = len(self) if stop is None else stop
        f = self.frames
        sl = slice(start, stop)
        frames = Frames(f.timestamp[sl], f.arbitration_id[sl], f.extended[sl], f.is_error[sl], f.dlc[sl], f.data_le[sl])
        segments = []
        at = 0
        for part, lo, hi in self.segments:
            a, b = max(lo, lo + start - at), min(hi, lo + stop - at)
            if a < b:
                segments.append((part, a, b))
            at += hi - lo
        return FrameBlock(frames, self.special[sl], segments)

    def other_channel(self, channel: str) -> np.ndarray:
        """Per frame: its channel is known and is not ``channel`` (as ``str(msg.channel) != channel``)."""
        out = []
        for part, lo, hi in self.segments:
            if isinstance(part, BlfRows):
                c = part.channel[lo:hi]
                mine = (
                    c == int(channel) if channel.isdigit() and str(int(channel)) == channel else np.zeros(len(c), bool)
                )
                out.append(~mine)
            else:
                msgs = part[lo:hi]
                out.append(
                    np.fromiter((m.channel is not None and str(m.channel) != channel for m in msgs), bool, len(msgs))
                )
        return np.concatenate(out) if out else np.zeros(0, dtype=bool)

    def messages(self) -> Iterator[can.Message]:
        """Every frame as a message, in order."""
        for part, lo, hi in self.segments:
            if isinstance(part, BlfRows):
                for k in range(lo, hi):
                    yield part.message(k)
            else:
                yield from part[lo:hi]
