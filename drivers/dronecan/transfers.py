"""DroneCAN (UAVCAN v0) transfers from CAN frames: identifier fields, tail bytes, multi-frame reassembly, CRC.

The frame layout is the UAVCAN v0 specification's (section 4.2), as the ``dronecan`` library implements it in
``dronecan.transport``: a 29-bit identifier ``priority(5) | data type id(16) | service(1) | source node(7)`` for
message frames, and a tail byte closing every frame's payload ``start(1) | end(1) | toggle(1) | transfer id(5)``.
A transfer of more than 7 payload bytes spans frames; its first two bytes are a CRC-16-CCITT of the payload,
seeded with the data type's signature (the library's ``base_crc``).

DroneCAN over CAN FD (ArduPilot's and libcanard's ``canfd`` mode, the library's ``Transfer(canfd=True)``) is the
same with frames of up to 64 bytes: every frame but the last of a transfer carries 63 payload bytes and the tail
byte; a payload is zero-padded before its tail byte to the next CAN FD length (12, 16, 20, 24, 32, 48, 64), the
padding inside the CRC; the payload has no tail array optimization (the decoder's business: :attr:`Transfer.fd`).
A transfer is all CAN FD frames or all classic ones: a frame of the other kind inside it breaks it.

The library's own ``TransferManager`` times transfers out with ``time.monotonic()`` and drops a frame whose start
it did not see without a word. This reassembler is deterministic (it only uses the frame times it is given, so a
replay reassembles alike every time) and accounts for every frame: each one ends in exactly one of

- a complete transfer (handed on with its frame count),
- a counted rejection (:class:`Rejected`, with the number of frames it covers),
- a transfer still pending (:attr:`Reassembler.pending_frames`).

A frame lost inside a transfer breaks the toggle sequence, or (two lost in a row) the CRC; a lost last frame leaves
the transfer pending until the next start of that stream or ``timeout_s``: in every case the transfer is one
counted ``incomplete_transfer`` or ``crc_mismatch``, never a wrong sample.
"""

from __future__ import annotations

from dataclasses import dataclass

#: The byte size of a classic CAN frame's payload; a DroneCAN frame uses the last byte as the tail byte.
FRAME_BYTES = 8
#: The byte size of a CAN FD frame's payload (every frame of a transfer but its last has it).
FD_FRAME_BYTES = 64


def _crc_table() -> tuple[int, ...]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else (crc << 1)
        table.append(crc & 0xFFFF)
    return tuple(table)


_CRC_TABLE = _crc_table()


def crc16(data: bytes | bytearray | memoryview, initial: int) -> int:
    """CRC-16-CCITT (polynomial 0x1021, no reflection), as ``dronecan.dsdl.common.crc16_from_bytes``."""
    crc = initial
    table = _CRC_TABLE
    for b in data:
        crc = ((crc << 8) & 0xFFFF) ^ table[(crc >> 8) ^ b]
    return crc


@dataclass(frozen=True, slots=True)
class Transfer:
    """A complete message transfer: who sent what, its payload (CRC removed), how many frames, when."""

    data_type_id: int
    source_node: int
    transfer_id: int
    priority: int
    payload: bytes
    frames: int
    time_receive: float  # of the first frame (the transfer's start), s
    fd: bool = False  # sent in CAN FD frames: the payload has no tail array optimization (and may be padded)


@dataclass(frozen=True, slots=True)
class Rejected:
    """Frames that did not make a transfer: the reason, what and where, and how many frames it covers."""

    reason: str
    detail: str
    frames: int


class _Pending:
    __slots__ = ("broken", "crc", "data", "fd", "frames", "priority", "t_first", "t_last", "toggle", "transfer_id")

    def __init__(self, transfer_id: int, priority: int, data: bytes, t: float, fd: bool) -> None:
        self.transfer_id = transfer_id
        self.priority = priority
        self.crc = data[0] | (data[1] << 8)
        self.data = bytearray(data[2:])
        self.frames = 1
        self.toggle = 1  # the toggle bit the next frame must carry
        self.t_first = t
        self.t_last = t
        self.broken = ""  # a reason, once a frame was found missing: the rest of the transfer is absorbed
        self.fd = fd


class Reassembler:
    """Frames of message transfers (already known to be extended, data, not anonymous) -> :class:`Transfer`.

    Parameters
    ----------
    base_crc : dict of int to int
        The CRC seed of each data type id that may come in multi-frame transfers (``dtype.base_crc``).
    timeout_s : float
        A multi-frame transfer with no frame for this long (frame time) is given up as incomplete.
    """

    def __init__(self, base_crc: dict[int, int], *, timeout_s: float = 1.0) -> None:
        self._base_crc = base_crc
        self._timeout = timeout_s
        self._pending: dict[tuple[int, int], _Pending] = {}

    @property
    def pending_frames(self) -> int:
        """Frames held in transfers not yet complete."""
        return sum(p.frames for p in self._pending.values())

    def push(
        self, can_id: int, data: bytes | bytearray, t: float, rejected: list[Rejected], fd: bool = False
    ) -> Transfer | None:
        """One frame received at ``t`` (s): the transfer it completes, or None; rejections go to ``rejected``.
        ``fd``: a CAN FD frame.

        A frame can give up a pending transfer and be rejected itself, or complete a single-frame transfer: so
        ``rejected`` may gain a rejection even when a transfer is returned. Call :meth:`expire` now and then to
        give up transfers that went silent.
        """
        n = len(data)
        if n == 0:
            rejected.append(Rejected("empty_frame", f"id 0x{can_id:08x}: no tail byte", 1))
            return None
        tail = data[n - 1]
        tid = tail & 0x1F
        dtid = (can_id >> 8) & 0xFFFF
        node = can_id & 0x7F
        key = (dtid, node)
        pending = self._pending.get(key)
        if pending is not None and (tail & 0x80 or tid != pending.transfer_id):
            del self._pending[key]
            why = "a new transfer started" if tail & 0x80 else f"interrupted by a frame of transfer {tid}"
            rejected.append(
                Rejected(
                    "incomplete_transfer",
                    f"type {dtid} from node {node}: transfer {pending.transfer_id} ({pending.frames} frames): {why}",
                    pending.frames,
                )
            )
            pending = None
        if tail & 0x80:
            return self._start(can_id, data, t, tid, tail, key, rejected, fd)
        if pending is None:
            rejected.append(
                Rejected("orphan_frame", f"type {dtid} from node {node}: transfer {tid} without its first frame", 1)
            )
            return None
        end = tail & 0x40
        pending.frames += 1
        pending.t_last = t
        if not pending.broken:
            if (tail >> 5) & 1 != pending.toggle:
                pending.broken = f"wrong toggle bit on frame {pending.frames}: a frame is missing"
            elif fd != pending.fd:
                pending.broken = f"frame {pending.frames} is {'CAN FD' if fd else 'classic CAN'}, the transfer not"
            elif not end and n != (FD_FRAME_BYTES if fd else FRAME_BYTES):
                pending.broken = f"frame {pending.frames} has {n} bytes before the last frame"
            else:
                pending.data += data[: n - 1]
                pending.toggle ^= 1
        if not end:
            return None
        del self._pending[key]
        if pending.broken:
            rejected.append(
                Rejected(
                    "incomplete_transfer",
                    f"type {dtid} from node {node}, transfer {tid}: {pending.broken}",
                    pending.frames,
                )
            )
            return None
        crc = crc16(pending.data, self._base_crc.get(dtid, 0xFFFF))
        if crc != pending.crc:
            rejected.append(
                Rejected(
                    "crc_mismatch",
                    f"type {dtid} from node {node}, transfer {tid}: CRC 0x{pending.crc:04x}, computed 0x{crc:04x}",
                    pending.frames,
                )
            )
            return None
        return Transfer(dtid, node, tid, can_id >> 24, bytes(pending.data), pending.frames, pending.t_first, pending.fd)

    def _start(
        self,
        can_id: int,
        data: bytes | bytearray,
        t: float,
        tid: int,
        tail: int,
        key: tuple[int, int],
        rejected: list[Rejected],
        fd: bool,
    ) -> Transfer | None:
        n = len(data)
        if tail & 0x20:
            rejected.append(
                Rejected("bad_toggle", f"type {key[0]} from node {key[1]}: first frame with the toggle bit set", 1)
            )
            return None
        if tail & 0x40:
            return Transfer(key[0], key[1], tid, can_id >> 24, bytes(data[: n - 1]), 1, t, fd)
        if n != (FD_FRAME_BYTES if fd else FRAME_BYTES):
            rejected.append(
                Rejected(
                    "bad_frame_length", f"type {key[0]} from node {key[1]}: first of several frames has {n} bytes", 1
                )
            )
            return None
        self._pending[key] = _Pending(tid, can_id >> 24, bytes(data[: n - 1]), t, fd)
        return None

    def expire(self, now: float) -> list[Rejected]:
        """Give up the transfers with no frame since ``now - timeout_s``."""
        stale = [k for k, p in self._pending.items() if now - p.t_last > self._timeout]
        return [self._give_up(k, f"no frame for {now - self._pending[k].t_last:.3g} s") for k in stale]

    def flush(self) -> list[Rejected]:
        """Give up every pending transfer (the source ended or the bus was reopened)."""
        return [self._give_up(k, "the source ended or was reopened") for k in list(self._pending)]

    def _give_up(self, key: tuple[int, int], why: str) -> Rejected:
        p = self._pending.pop(key)
        return Rejected(
            "incomplete_transfer",
            f"type {key[0]} from node {key[1]}: transfer {p.transfer_id} ({p.frames} frames): {why}",
            p.frames,
        )
