"""Readers of recorded CAN logs that keep reading past damage: candump ``.log``, Vector ``.asc``, ``.blf``.

python-can's readers stop at the first line or object they cannot parse (the exception ends their generator),
so one bad line in the middle of a log silently cut the replay there. These readers report every unreadable
part through ``reject(reason, detail)`` and go on:

- ``bad_line`` (text logs): a line that is not a frame (garbage, a bad hex id or data, a line with only a time,
  a non-finite time, invalid UTF-8); the detail names the line number and what was wrong. The frames before it
  and after it are read.
- ``damaged_log`` (BLF): an object or container that cannot be read (a bad signature, a zlib stream that does
  not inflate, a record cut off); the detail names the container's number and byte offset and the reason.
  Reading goes on at the next object signature found after the damage.

The candump reader is written by hand (``str.split`` and ``bytearray.fromhex``, about four times faster than
python-can's ``CanutilsLogReader``) and reads the same messages, with one difference: every error frame (an id
with ``CAN_ERR_FLAG``) is an error frame with its class bits and data, in the SocketCAN layout candump writes,
where python-can keeps only those with ``CAN_ERR_BUSERROR`` and drops their data.
"""

from __future__ import annotations

import math
import re
import struct
import zlib
from collections.abc import Callable, Generator, Iterator
from pathlib import Path
from typing import Any, TextIO

import can
from can.io import blf as _blf
from can.io.asc import ASC_MESSAGE_REGEX, ASC_TRIGGER_REGEX

#: ``reject(reason, detail)``: how a reader reports what it could not read.
Reject = Callable[[str, str], None]

_CAN_ERR_FLAG = 0x20000000
_CAN_EFF_FLAG = 0x80000000
_CANFD_BRS = 0x01
_CANFD_ESI = 0x02
_START = re.compile(r"^\d+\.\d+\s+Start of measurement")


def _describe(text: str) -> str:
    """A bad line as shown in a detail: at most 40 characters, undecodable bytes as ``\\xNN``."""
    shown = text.strip().encode("utf-8", "surrogateescape").decode("ascii", "backslashreplace")
    return shown if len(shown) <= 40 else shown[:37] + "..."


def _open_text(path: Path) -> TextIO:
    # surrogateescape: a line with invalid UTF-8 is read (and rejected) on its own, the lines around it are kept
    return path.open("r", encoding="utf-8", errors="surrogateescape", newline=None)


def read_candump(path: Path, reject: Reject) -> Iterator[can.Message]:
    """The frames of a ``candump -L`` log, ``(time) channel id#data [R|T]`` a line; bad lines rejected."""
    parse = parse_candump_line
    with _open_text(path) as f:
        for number, line in enumerate(f, 1):
            msg = parse(number, line, reject)
            if msg is not None:
                yield msg


def parse_candump_line(number: int, line: str, reject: Reject) -> can.Message | None:
    """One line of a candump log: its frame, or None (blank, or rejected as ``bad_line`` naming line ``number``).

    The one parser of candump text: :func:`read_candump` and the batch replay's fallback
    (:mod:`drivers.can.batch`) both call it, so a line gives the same frame or the same rejection either way.
    """
    parts = line.split()
    if not parts:
        return None
    try:
        if not line.isascii():
            raise ValueError("not ASCII (invalid UTF-8 or another encoding)")
        n = len(parts)
        if n == 4:
            direction = parts[3]
            if direction not in ("R", "T", "r", "t"):
                raise ValueError(f"direction {direction!r}, expected R or T")
            is_rx = direction in ("R", "r")
        elif n == 3:
            is_rx = True
        else:
            raise ValueError(f"{n} fields, expected (time) channel id#data")
        stamp = parts[0]
        if stamp[0] != "(" or stamp[-1] != ")":
            raise ValueError(f"time {stamp!r} not in parentheses")
        timestamp = float(stamp[1:-1])
        if not math.isfinite(timestamp):
            raise ValueError(f"time {stamp!r} not finite")
        id_text, sep, data = parts[2].partition("#")
        if not sep or not id_text:
            raise ValueError(f"frame {parts[2]!r}, expected id#data")
        can_id = int(id_text, 16)
        if can_id < 0 or len(id_text) > 8:
            raise ValueError(f"id {id_text!r} out of range")
        channel: str | int = parts[1]
        if channel.isdigit():  # type: ignore[union-attr]
            channel = int(channel)
        is_fd = brs = esi = is_remote = False
        if data[:1] == "#":
            is_fd = True
            fd_flags = int(data[1], 16)
            brs, esi = bool(fd_flags & _CANFD_BRS), bool(fd_flags & _CANFD_ESI)
            data = data[2:]
        if data[:1] in ("R", "r"):
            is_remote = True
            dlc = int(data[1:]) if len(data) > 1 else 0
            payload = None
        else:
            payload = bytearray.fromhex(data)
            dlc = len(payload)
            if dlc > (64 if is_fd else 8):
                raise ValueError(f"{dlc} data bytes")
    except (ValueError, IndexError) as exc:
        reject("bad_line", f"line {number}: {exc}: {_describe(line)}")
        return None
    msg: can.Message = object.__new__(can.Message)  # python-can's __init__ costs twice this parsing: slots set here
    msg.timestamp = timestamp
    msg.channel = channel
    msg.dlc = dlc
    msg.data = payload if payload is not None else bytearray()
    msg.is_rx = is_rx
    msg.is_fd = is_fd
    msg.bitrate_switch = brs
    msg.error_state_indicator = esi
    msg.is_remote_frame = is_remote
    msg.is_extended_id = len(id_text) > 3
    msg.is_error_frame = bool(can_id & _CAN_ERR_FLAG) and msg.is_extended_id
    msg.arbitration_id = can_id & 0x1FFFFFFF
    return msg


class _Lines:
    """A text file's lines with their count, for python-can's ASC reader (which iterates its ``file``)."""

    def __init__(self, f: TextIO) -> None:
        self._f = f
        self.number = 0

    def __iter__(self) -> _Lines:
        return self

    def __next__(self) -> str:
        line = next(self._f)
        self.number += 1
        return line

    def close(self) -> None:
        self._f.close()


class _AscReader(can.ASCReader):
    """python-can's ASC reader with its loop made to reject a bad line and go on (its own stops at one)."""

    def __init__(self, path: Path, reject: Reject) -> None:
        self._lines = _Lines(_open_text(path))
        super().__init__(self._lines, relative_timestamp=False)  # type: ignore[arg-type]
        self._reject = reject

    def __iter__(self) -> Generator[can.Message, None, None]:
        self._extract_header()
        for raw in self.file:
            line = raw.strip()
            try:
                if not line.isascii():
                    raise ValueError("not ASCII (invalid UTF-8 or another encoding)")
                if trigger := ASC_TRIGGER_REGEX.match(line):
                    text = trigger.group("datetime_string")
                    self.start_time = 0.0 if self.relative_timestamp else self._datetime_to_timestamp(text)
                    continue
                if _START.match(line) or not ASC_MESSAGE_REGEX.match(line):
                    continue  # a comment, a chip status or another event: not a frame, as python-can reads it
                stamp, channel, rest = line.split(None, 2)
                kwargs: dict[str, Any] = {"timestamp": float(stamp) + self.start_time}
                if not math.isfinite(kwargs["timestamp"]):
                    raise ValueError(f"time {stamp!r} not finite")
                if channel == "CANFD":
                    kwargs["is_fd"] = True
                    msg = self._process_fd_can_frame(rest, kwargs)
                elif channel.isdigit():
                    kwargs["channel"] = int(channel) - 1
                    msg = self._process_classic_can_frame(rest, kwargs)
                else:
                    continue  # "statistic", J1939TP and other non-frame events
                if not (msg.is_error_frame or msg.is_remote_frame) and len(msg.data) != msg.dlc:
                    raise ValueError(f"{len(msg.data)} data bytes for a length of {msg.dlc}")
            except (ValueError, IndexError, KeyError, TypeError) as exc:
                self._reject("bad_line", f"line {self._lines.number}: {exc}: {_describe(line)}")
                continue
            if msg is not None:
                yield msg
        self.stop()


def read_asc(path: Path, reject: Reject) -> Iterator[can.Message]:
    """The frames of a Vector ``.asc`` log (absolute times); bad lines rejected."""
    return iter(_AscReader(path, reject))


def read_log(path: Path, reject: Reject) -> Iterator[can.Message]:
    """The frames of a ``.log``, ``.asc`` or ``.blf`` file, by its suffix.

    Raises
    ------
    OSError
        The file cannot be opened.
    ValueError
        A ``.blf`` without a BLF header, or another suffix.
    """
    suffix = path.suffix.lower()
    if suffix == ".log":
        path.open("rb").close()  # the error of a missing file now, not at the first frame
        return read_candump(path, reject)
    if suffix == ".asc":
        return read_asc(path, reject)
    if suffix == ".blf":
        return read_blf(path, reject)
    raise ValueError(f"{path}: not a .log, .asc or .blf file")


def read_blf(path: Path, reject: Reject, parser: type[_BlfParser] | None = None) -> Iterator[Any]:
    """The frames of a ``.blf`` log; a damaged container or object is rejected and reading resumes after it.

    ``parser``: the class that parses the containers (:class:`_BlfParser`, or one that also yields frames as
    arrays: :mod:`drivers.can.blf_block`).

    Raises
    ------
    ValueError
        When the file does not start with a BLF header (empty, too short, another format).
    """
    f = path.open("rb")
    head = f.read(_blf.FILE_HEADER_STRUCT.size)
    size = _blf.FILE_HEADER_STRUCT.size
    if len(head) < size or not head.startswith(b"LOGG"):
        f.close()
        why = f"{len(head)} bytes, shorter than its {size}-byte header" if len(head) < size else "no LOGG signature"
        raise ValueError(f"not a BLF file: {why}")
    header = _blf.FILE_HEADER_STRUCT.unpack(head)
    total = f.seek(0, 2)
    if total < header[1]:
        f.close()
        raise ValueError(f"not a BLF file: {total} bytes, shorter than its {header[1]}-byte header")
    return _blf_frames(f, header, reject, parser or _BlfParser)


def _blf_frames(f: Any, header: tuple[Any, ...], reject: Reject, parser_class: type[_BlfParser]) -> Iterator[Any]:
    with f:
        f.seek(header[1])
        parser = parser_class(header)
        container = 0
        obj_head = _blf.OBJ_HEADER_BASE_STRUCT
        while True:
            offset = f.tell()
            data = f.read(obj_head.size)
            if not data:
                break
            container += 1
            where = f"container {container} at byte {offset}"
            if len(data) < obj_head.size:
                reject("damaged_log", f"{where}: truncated ({len(data)} bytes of an object header)")
                break
            signature, _, _, obj_size, obj_type = obj_head.unpack(data)
            if signature != b"LOBJ" or obj_size < obj_head.size:
                reject("damaged_log", f"{where}: no object signature; skipped to the next one")
                if not _seek_signature(f, offset + 1):
                    break
                continue
            body = f.read(obj_size - obj_head.size)
            if len(body) < obj_size - obj_head.size:
                reason = f"truncated ({len(body) + obj_head.size} of {obj_size} bytes)"
                if obj_type == _blf.LOG_CONTAINER and len(body) > _blf.LOG_CONTAINER_STRUCT.size:
                    yield from parser.container(body, where, reject, cut=True)
                reject("damaged_log", f"{where}: {reason}")
                return  # the object cut off at the end is this one, reported
            f.read(obj_size % 4)  # padding
            if obj_type == _blf.LOG_CONTAINER:
                yield from parser.container(body, where, reject, cut=False)
        if parser.tail:
            reject("damaged_log", f"end of file: {len(parser.tail)} bytes of a last object cut off")


def _seek_signature(f: Any, start: int) -> bool:
    """Move ``f`` to the next ``LOBJ`` at or after ``start``; False when there is none."""
    f.seek(start)
    carry = b""
    while chunk := f.read(1 << 16):
        buf = carry + chunk
        at = buf.find(b"LOBJ")
        if at >= 0:
            f.seek(f.tell() - len(buf) + at)
            return True
        carry = buf[-3:]
    return False


class _BlfParser(can.BLFReader):
    """python-can's BLF object parser (``_parse_data``) on containers read by :func:`read_blf`."""

    def __init__(self, header: tuple[Any, ...]) -> None:  # no file: read_blf reads it
        self.start_timestamp = _blf.systemtime_to_timestamp(header[14:22])
        self._tail = b""
        self._pos = 0

    @property
    def tail(self) -> bytes:
        return self._tail

    def container(self, body: bytes, where: str, reject: Reject, *, cut: bool) -> Iterator[Any]:
        """The frames of one container (with the object the previous one left cut), damage rejected."""
        data = self._inflate(body, where, reject, cut=cut)
        if data is not None:
            yield from self._objects(data, where, reject)

    def _inflate(self, body: bytes, where: str, reject: Reject, *, cut: bool) -> bytes | None:
        """The container's objects' bytes, after the tail of the previous container; None when unreadable."""
        method, _ = _blf.LOG_CONTAINER_STRUCT.unpack_from(body)
        packed = body[_blf.LOG_CONTAINER_STRUCT.size :]
        if method == _blf.NO_COMPRESSION:
            data = packed
        elif method == _blf.ZLIB_DEFLATE:
            inflate = zlib.decompressobj()
            try:
                data = inflate.decompress(packed)
            except zlib.error as exc:
                reject("damaged_log", f"{where}: zlib: {exc}")
                self._tail = b""  # the object cut at this container's end cannot be completed
                return None
            if not inflate.eof and not cut:
                reject("damaged_log", f"{where}: zlib stream incomplete")
        else:
            reject("damaged_log", f"{where}: unknown compression method {method}")
            self._tail = b""
            return None
        return self._tail + data if self._tail else data

    def _objects(self, data: bytes, where: str, reject: Reject) -> Iterator[can.Message]:
        """python-can's parse of the objects; the last one, when cut, kept as the tail for the next container."""
        while True:
            self._pos = 0
            try:
                yield from self._parse_data(data)
            except struct.error:
                pass  # the last object continues in the next container
            except _blf.BLFParseError as exc:
                reason = str(exc) or "bad object signature"
                reject("damaged_log", f"{where}: object at byte {self._pos} of the container: {reason}")
                resume = data.find(b"LOBJ", self._pos + 1)  # the next object of this container, if any
                if resume < 0:
                    self._tail = b""
                    return
                data = data[resume:]
                continue
            break
        self._tail = data[self._pos :]
