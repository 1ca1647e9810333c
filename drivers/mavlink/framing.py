"""Robust MAVLink framing: bytes in, CRC-checked frames out, and no valid frame lost to garbage before it.

pymavlink's parser, with ``robust_parsing`` on, takes a start marker (0xFD, 0xFE) followed by a length as a frame
and, when its CRC fails, drops all of those bytes: a stray marker byte in line noise swallows up to 280 bytes and
the valid messages in them. This framer never skips a span it has not verified. At a start marker it reads the
header; a complete frame of a known message with a matching CRC (the CRC includes the message's CRC_EXTRA) is
accepted and skipped whole. Anything else at a marker (a CRC mismatch, an unknown message id, whose CRC cannot
be checked, a frame cut off at the end of a datagram) is a *suspect*: the scan goes on one byte later, and the
suspect's reason is counted only if no verified frame starts inside its span. If one does, the suspect was line
noise and its bytes count as ``bad_prefix``.

Datagram links (UDP, tlog records) carry whole frames, so each datagram is framed on its own (``final=True``);
stream links (TCP, serial) keep an incomplete frame for the next read, unless a verified frame already follows
inside its span (then it was noise and the frame after it is not held back).

Unchecked ids (``unchecked``: the ids the decoder ignores, issue 18). A datagram that is exactly one MAVLink 2
frame of such an id (its length the header's, known flags, a payload within the message's size) is passed on
without its CRC computed: the decoder only counts it (and tracks its sender's sequence), so the CRC, the costliest
part of framing it, buys nothing but the distinction between ``bad_crc`` and an ignored message. A corrupted one is
then counted as ignored instead of ``bad_crc``. Only whole datagrams are taken so: in a stream (or a datagram with
more than one frame) a frame is never skipped unverified, since that could hide a real frame inside it.

Rejection reasons (counted in the :class:`~drivers.base.RejectionCounter` given):

``bad_prefix``
    A stretch of bytes that belongs to no frame (counted once per stretch).
``bad_crc``
    A complete frame of a known message whose checksum does not match (bit errors, a foreign CRC_EXTRA).
``unknown_message``
    A frame with a message id this dialect does not define (its CRC cannot be checked).
``truncated``
    A frame cut off by the end of a datagram or of the stream.
``bad_length``
    A CRC-valid frame whose payload is longer than its message defines, or empty (MAVLink 2 never truncates the
    first payload byte).
``mavlink1``
    A valid MAVLink 1 frame on a link configured for MAVLink 2 only.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

from alphanav.drivers.base import RejectionCounter
from alphanav.drivers.mavlink.dialect import MESSAGES, MessageInfo

_mcrf4xx: Callable[[Any, int], int] | None
try:  # the C implementation pymavlink itself prefers (a dependency of pymavlink)
    from fastcrc.crc16 import mcrf4xx as _mcrf4xx
except ImportError:  # pragma: no cover - fastcrc is installed with pymavlink
    _mcrf4xx = None

STX_V2 = 0xFD
STX_V1 = 0xFE
HEADER_LEN_V2 = 10
HEADER_LEN_V1 = 6
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01

_MARKER = re.compile(b"[\xfd\xfe]")


def x25_crc(data: bytes | bytearray | memoryview, crc: int = 0xFFFF) -> int:
    """CRC-16/MCRF4XX (MAVLink's X.25 checksum) of ``data``, continuing from ``crc``."""
    if _mcrf4xx is not None:
        return int(_mcrf4xx(data, crc))
    for b in bytes(data):  # pragma: no cover - the fallback of pymavlink's mavcrc, byte by byte
        tmp = b ^ (crc & 0xFF)
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


class Frame:
    """One CRC-checked MAVLink frame.

    Attributes
    ----------
    raw : bytes
        The whole frame, start marker to signature.
    msgid, sysid, compid, seq : int
        Header fields: message id, sender system and component id, the sender's 8-bit sequence counter.
    header_len, payload_len : int
        Offsets into ``raw``: the payload is ``raw[header_len:header_len + payload_len]``.
    signed : bool
        MAVLink 2 frame with a signature block (not yet verified: see :mod:`drivers.mavlink.signing`).
    mavlink1 : bool
        A MAVLink 1 frame.
    time_receive : float
        Receive time of the read that completed the frame, s.
    """

    __slots__ = (
        "compid",
        "header_len",
        "mavlink1",
        "msgid",
        "payload_len",
        "raw",
        "seq",
        "signed",
        "sysid",
        "time_receive",
    )

    def __init__(
        self,
        raw: bytes,
        msgid: int,
        sysid: int,
        compid: int,
        seq: int,
        header_len: int,
        payload_len: int,
        signed: bool,
        mavlink1: bool,
        time_receive: float,
    ) -> None:
        self.raw = raw
        self.msgid = msgid
        self.sysid = sysid
        self.compid = compid
        self.seq = seq
        self.header_len = header_len
        self.payload_len = payload_len
        self.signed = signed
        self.mavlink1 = mavlink1
        self.time_receive = time_receive

    @property
    def payload(self) -> bytes:
        """The payload as sent (MAVLink 2 senders truncate trailing zero bytes)."""
        return self.raw[self.header_len : self.header_len + self.payload_len]

    def __repr__(self) -> str:
        return (
            f"Frame(msgid={self.msgid}, sysid={self.sysid}, compid={self.compid}, seq={self.seq}, len={len(self.raw)})"
        )


class _Suspect:
    """A marker whose frame could not be verified; its reason counts unless a verified frame starts inside it."""

    __slots__ = ("detail", "end", "garbage_before", "reason", "start")

    def __init__(self, reason: str, start: int, end: int, detail: str, garbage_before: int | None) -> None:
        self.reason = reason
        self.start = start  # absolute stream offsets
        self.end = end
        self.detail = detail
        self.garbage_before = garbage_before


class Framer:
    """Splits a byte stream into CRC-checked frames; bad bytes become counted rejections, never exceptions.

    Parameters
    ----------
    rejections : RejectionCounter
        Where framing rejections are counted (reasons in the module docstring).
    accept_mavlink1 : bool
        Pass valid MAVLink 1 frames on; otherwise they are counted as ``mavlink1``.
    messages : dict[int, MessageInfo]
        The dialect's messages by id (CRC_EXTRA and payload size).
    unchecked : frozenset of int
        Message ids whose CRC is not computed when a datagram is exactly one frame of them (module docstring).
    """

    def __init__(
        self,
        rejections: RejectionCounter,
        *,
        accept_mavlink1: bool = False,
        messages: dict[int, MessageInfo] = MESSAGES,
        unchecked: frozenset[int] = frozenset(),
    ) -> None:
        self._rejections = rejections
        self._accept_v1 = accept_mavlink1
        self._messages = messages
        self._unchecked = unchecked
        self._extra = {msgid: bytes((info.crc_extra,)) for msgid, info in messages.items()}
        self._buf: bytes | bytearray = b""
        self._base = 0  # absolute stream offset of _buf[0]
        self._garbage_start: int | None = None  # absolute offset where the current stretch of garbage began
        self._suspect: _Suspect | None = None
        #: Bytes fed, frames passed on, bytes that ended up in no passed-on frame.
        self.bytes_in = 0
        self.frames_out = 0
        self.bytes_discarded = 0

    def feed(self, data: bytes | bytearray, time_receive: float, *, final: bool) -> list[Frame]:
        """Frame ``data``; ``final`` when nothing can follow it (a whole datagram, the end of a stream).

        Returns the frames completed, in stream order, each stamped with ``time_receive``.
        """
        self.bytes_in += len(data)
        if final and not self._buf and self._suspect is None and self._garbage_start is None:
            frame = self._single_frame(data, time_receive)
            if frame is not None:
                self.frames_out += 1
                self._base += len(data)
                return [frame]
        buf = self._buf + data if self._buf else data
        out: list[Frame] = []
        self._scan(buf, time_receive, final, out)
        self.frames_out += len(out)
        return out

    def _single_frame(self, data: bytes | bytearray, t: float) -> Frame | None:
        """The common datagram, one valid MAVLink 2 frame and nothing else; None for anything else."""
        n = len(data)
        if n < HEADER_LEN_V2 + 3 or data[0] != STX_V2:
            return None
        flags = data[2]
        plen = data[1]
        if flags & ~IFLAG_SIGNED or n != HEADER_LEN_V2 + plen + 2 + (SIGNATURE_LEN if flags else 0):
            return None
        msgid = data[7] | (data[8] << 8) | (data[9] << 16)
        info = self._messages.get(msgid)
        if info is None or plen == 0 or plen > info.size:
            return None
        crc_at = HEADER_LEN_V2 + plen
        if msgid not in self._unchecked and x25_crc(self._extra[msgid], x25_crc(data[1:crc_at])) != data[crc_at] | (
            data[crc_at + 1] << 8
        ):
            return None
        raw = data if type(data) is bytes else bytes(data)
        return Frame(raw, msgid, data[5], data[6], data[4], HEADER_LEN_V2, plen, flags != 0, False, t)

    def finish(self, time_receive: float) -> list[Frame]:
        """The stream ended: frame what is left, counting an incomplete frame as ``truncated``."""
        return self.feed(b"", time_receive, final=True)

    @property
    def buffered(self) -> int:
        """Bytes waiting for the rest of a frame."""
        return len(self._buf)

    # -- the scanner -------------------------------------------------------------------------------------

    def _garbage_from(self, at: int) -> None:
        if self._garbage_start is None:
            self._garbage_start = at

    def _flush_garbage(self, end: int) -> None:
        start = self._garbage_start
        if start is not None:
            self._garbage_start = None
            if end > start:
                self.bytes_discarded += end - start
                self._rejections.reject(
                    "bad_prefix", f"{end - start} bytes that are no MAVLink frame at offset {start}"
                )

    def _suspect_at(self, reason: str, start: int, end: int, detail: str) -> None:
        if self._suspect is None:  # a suspect inside a suspect is silent: only one of them can be a frame
            self._suspect = _Suspect(reason, start, end, detail, self._garbage_start)
            self._garbage_start = None

    def _confirm_suspect(self) -> None:
        s = self._suspect
        assert s is not None
        self._suspect = None
        if s.garbage_before is not None and s.start > s.garbage_before:
            self.bytes_discarded += s.start - s.garbage_before
            self._rejections.reject("bad_prefix", f"{s.start - s.garbage_before} bytes before offset {s.start}")
        self.bytes_discarded += s.end - s.start
        self._rejections.reject(s.reason, s.detail)

    def _dismiss_suspect(self) -> None:
        """A verified frame starts inside the suspect: the suspect's marker was noise."""
        s = self._suspect
        assert s is not None
        self._suspect = None
        self._garbage_start = s.start if s.garbage_before is None else s.garbage_before

    def _scan(self, buf: bytes | bytearray, t: float, final: bool, out: list[Frame]) -> None:
        n = len(buf)
        base = self._base
        pos = 0
        messages = self._messages
        search = _MARKER.search
        while True:
            if pos < n and (buf[pos] == STX_V2 or buf[pos] == STX_V1):
                i = pos
            else:
                m = search(buf, pos)
                i = m.start() if m is not None else n
            suspect = self._suspect
            if suspect is not None and base + i >= suspect.end:
                end = suspect.end - base
                self._confirm_suspect()
                if i > end:
                    self._garbage_from(base + end)
            elif i > pos and suspect is None:
                self._garbage_from(base + pos)
            if i >= n:
                pos = n
                break
            # a candidate frame starts at i
            v2 = buf[i] == STX_V2
            if n - i < (HEADER_LEN_V2 if v2 else HEADER_LEN_V1):
                if final:
                    self._suspect_at("truncated", base + i, base + n, f"{n - i} bytes of a MAVLink header")
                    pos = i + 1
                    continue
                pos = i
                break
            if v2:
                flags = buf[i + 2]
                if flags & ~IFLAG_SIGNED:  # no MAVLink 2 header: an unknown incompatibility flag
                    if self._suspect is None:
                        self._garbage_from(base + i)
                    pos = i + 1
                    continue
                hlen = HEADER_LEN_V2
                plen = buf[i + 1]
                sysid = buf[i + 5]
                msgid = buf[i + 7] | (buf[i + 8] << 8) | (buf[i + 9] << 16)
                total = HEADER_LEN_V2 + plen + 2 + (SIGNATURE_LEN if flags else 0)
            else:
                flags = 0
                hlen = HEADER_LEN_V1
                plen = buf[i + 1]
                sysid = buf[i + 3]
                msgid = buf[i + 5]
                total = HEADER_LEN_V1 + plen + 2
            if n - i < total:
                if final:
                    self._suspect_at("truncated", base + i, base + n, f"msgid {msgid}: {n - i} of {total} bytes")
                    pos = i + 1
                    continue
                if self._verified_frame_in(buf, i + 1, n):  # noise: do not hold the frames after it back
                    if self._suspect is None:
                        self._garbage_from(base + i)
                    pos = i + 1
                    continue
                pos = i
                break
            info = messages.get(msgid)
            if info is None:
                self._suspect_at("unknown_message", base + i, base + i + total, f"msgid {msgid} from system {sysid}")
                pos = i + 1
                continue
            crc_at = i + hlen + plen
            crc = x25_crc(self._extra[msgid], x25_crc(buf[i + 1 : crc_at]))
            if crc != buf[crc_at] | (buf[crc_at + 1] << 8):
                self._suspect_at("bad_crc", base + i, base + i + total, f"{info.name} (msgid {msgid})")
                pos = i + 1
                continue
            # a verified frame at i
            if self._suspect is not None:
                self._dismiss_suspect()
            self._flush_garbage(base + i)
            pos = i + total
            if plen > info.size or (plen == 0 and hlen == HEADER_LEN_V2):
                self.bytes_discarded += total
                self._rejections.reject("bad_length", f"{info.name}: payload of {plen} bytes, defined {info.size}")
                continue
            if hlen == HEADER_LEN_V1:
                if not self._accept_v1:
                    self.bytes_discarded += total
                    self._rejections.reject("mavlink1", f"{info.name} from system {sysid} in MAVLink 1")
                    continue
                out.append(Frame(bytes(buf[i:pos]), msgid, sysid, buf[i + 4], buf[i + 2], hlen, plen, False, True, t))
                continue
            out.append(Frame(bytes(buf[i:pos]), msgid, sysid, buf[i + 6], buf[i + 4], hlen, plen, flags != 0, False, t))
        # end of the bytes at hand
        if final:
            if self._suspect is not None:  # cannot happen (a final scan reaches every span's end), kept for safety
                self._confirm_suspect()
            self._flush_garbage(base + n)
        elif self._suspect is None:
            self._flush_garbage(base + pos)
        self._buf = bytes(buf[pos:]) if pos < n else b""
        self._base = base + pos

    def _verified_frame_in(self, buf: bytes | bytearray, start: int, n: int) -> bool:
        """True when a complete, CRC-valid frame of a known message starts in ``buf[start:n]``."""
        messages = self._messages
        for m in _MARKER.finditer(buf, start, n):
            j = m.start()
            if buf[j] == STX_V2:
                if n - j < HEADER_LEN_V2 or buf[j + 2] & ~IFLAG_SIGNED:
                    continue
                hlen, plen = HEADER_LEN_V2, buf[j + 1]
                msgid = buf[j + 7] | (buf[j + 8] << 8) | (buf[j + 9] << 16)
                total = HEADER_LEN_V2 + plen + 2 + (SIGNATURE_LEN if buf[j + 2] else 0)
            else:
                if n - j < HEADER_LEN_V1:
                    continue
                hlen, plen, msgid = HEADER_LEN_V1, buf[j + 1], buf[j + 5]
                total = HEADER_LEN_V1 + plen + 2
            if n - j < total or msgid not in messages:
                continue
            crc_at = j + hlen + plen
            if x25_crc(self._extra[msgid], x25_crc(buf[j + 1 : crc_at])) == buf[crc_at] | (buf[crc_at + 1] << 8):
                return True
        return False
