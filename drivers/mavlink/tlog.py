"""tlog files: pymavlink's telemetry log format, read as timed records for replay, and written.

A tlog (what MAVProxy, QGroundControl and ``mavutil``'s ``setup_logfile`` write) is a sequence of records, each
an 8-byte big-endian time stamp in microseconds since the UNIX epoch followed by one MAVLink frame as received.
(MAVProxy keeps a link number in the two lowest bits of the stamp; at 1 us they do not matter here.)

The reader splits records by the length in each frame's header. Where a record does not start with a frame
(a damaged file), it scans forward to the next position that has a start marker after a plausible time stamp
(within three days of the previous one, pymavlink's rule) and hands the skipped bytes on as a record of their
own, so that the framer counts them (or finds frames in them) like any other garbage. A record that starts with
a frame but whose stamp jumps by more than that is a clock step, not damage, when the next record's stamp follows
the new one: it is kept and counted (``record_time_jumps``). The time stamps are the
replay's receive times: replaying a file twice gives the same samples.
"""

from __future__ import annotations

import struct
from pathlib import Path
from types import TracebackType
from typing import Any, BinaryIO

from alphanav.drivers.base import DriverError
from alphanav.drivers.mavlink.framing import HEADER_LEN_V1, HEADER_LEN_V2, IFLAG_SIGNED, SIGNATURE_LEN, STX_V1, STX_V2

STAMP = struct.Struct(">Q")
#: Largest step between two plausible time stamps when resynchronising, us (pymavlink's three days).
MAX_STAMP_STEP_US = 3 * 24 * 3600 * 10**6
_READ_SIZE = 1 << 16


def _frame_length(buf: bytes | bytearray, at: int) -> int | None:
    """Length of the frame starting at ``buf[at]``, None when no start marker is there; 0 when the header is cut."""
    stx = buf[at]
    if stx == STX_V2:
        if len(buf) - at < 3:
            return 0
        return HEADER_LEN_V2 + buf[at + 1] + 2 + (SIGNATURE_LEN if buf[at + 2] & IFLAG_SIGNED else 0)
    if stx == STX_V1:
        if len(buf) - at < 2:
            return 0
        return HEADER_LEN_V1 + buf[at + 1] + 2
    return None


class TlogReader:
    """Reads ``(frame bytes, time stamp in s)`` records from a tlog, a buffer at a time (memory stays flat).

    Parameters
    ----------
    path : str or Path
        The tlog file.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = str(path)
        try:
            self._f: BinaryIO = open(path, "rb")  # noqa: SIM115 - closed by close()
        except OSError as exc:
            raise DriverError(f"cannot open tlog {self.path}: {exc}") from exc
        self._buf = b""
        self._eof = False
        self._last_us: int | None = None
        #: Records read; stretches of bytes skipped while resynchronising (and their bytes); records whose stamp
        #: jumped by more than :data:`MAX_STAMP_STEP_US` from the previous one, confirmed by the next record's.
        self.records = 0
        self.resyncs = 0
        self.skipped_bytes = 0
        self.record_time_jumps = 0

    @property
    def ended(self) -> bool:
        """Every record has been read."""
        return self._eof and not self._buf

    def _fill(self) -> None:
        if self._eof:
            return
        try:
            data = self._f.read(_READ_SIZE)
        except OSError as exc:
            raise DriverError(f"cannot read tlog {self.path}: {exc}") from exc
        if data:
            self._buf += data
        else:
            self._eof = True

    def read(self, max_records: int) -> list[tuple[bytes, float]]:
        """Up to ``max_records`` records, in file order; fewer (or none) at the end of the file."""
        out: list[tuple[bytes, float]] = []
        while len(out) < max_records:
            record = self._next()
            if record is None:
                break
            out.append(record)
        return out

    def _next(self) -> tuple[bytes, float] | None:
        while True:
            buf = self._buf
            if len(buf) < STAMP.size + 3 and not self._eof:
                self._fill()
                continue
            if not buf:
                return None
            if len(buf) <= STAMP.size:  # a cut-off stamp at the end: nothing of a frame
                self._buf = b""
                return buf, self._seconds(self._last_us)
            length = _frame_length(buf, STAMP.size)
            stamp = STAMP.unpack_from(buf)[0]
            if length is not None:
                end = STAMP.size + max(length, 3)
                plausible = self._plausible(stamp)
                # a jump: wait for the next record's stamp, which must follow this one for the jump to be taken
                need = end if plausible else end + STAMP.size + 1
                if len(buf) < need and not self._eof:
                    self._fill()
                    continue
                if plausible or self._jump_confirmed(buf, end, stamp):
                    if not plausible:
                        self.record_time_jumps += 1
                    self._buf = buf[end:]
                    self._last_us = stamp
                    self.records += 1
                    return buf[STAMP.size : end], stamp * 1e-6
            skip = self._resync_offset(buf)
            if skip is None and not self._eof and len(buf) < _READ_SIZE:
                self._fill()
                continue
            if skip is None:  # no record start in the buffer: hand on all but a tail that may begin one
                skip = len(buf) if self._eof else max(1, len(buf) - STAMP.size - 1)
            self._buf = buf[skip:]
            self.resyncs += 1
            self.skipped_bytes += skip
            return buf[:skip], self._seconds(self._last_us)

    def _jump_confirmed(self, buf: bytes, end: int, stamp_us: int) -> bool:
        """A record whose stamp jumps is a record (the clock stepped), not damage, when the next record starts
        right after its frame with a stamp that follows the new one (or the file ends there)."""
        if len(buf) == end and self._eof:
            return True
        if len(buf) < end + STAMP.size + 1 or buf[end + STAMP.size] not in (STX_V1, STX_V2):
            return False
        return abs(STAMP.unpack_from(buf, end)[0] - stamp_us) <= MAX_STAMP_STEP_US

    def _plausible(self, stamp_us: int) -> bool:
        return self._last_us is None or abs(stamp_us - self._last_us) <= MAX_STAMP_STEP_US

    def _resync_offset(self, buf: bytes) -> int | None:
        """Offset of the next plausible record after the start of ``buf``, None if none is in the buffer yet."""
        for at in range(1, len(buf) - STAMP.size):
            if buf[at + STAMP.size] in (STX_V1, STX_V2) and self._plausible(STAMP.unpack_from(buf, at)[0]):
                return at
        return None

    @staticmethod
    def _seconds(stamp_us: int | None) -> float:
        return 0.0 if stamp_us is None else stamp_us * 1e-6

    def close(self) -> None:
        """Close the file."""
        self._f.close()

    def __enter__(self) -> TlogReader:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()


def log_counts(reader: Any) -> dict[str, int]:
    """What a tlog reader met (a :class:`TlogReader` or the batch path's block reader, which count alike):
    records, resynchronisations (and bytes skipped), record time jumps."""
    return {
        "records": reader.records,
        "resyncs": reader.resyncs,
        "skipped_bytes": reader.skipped_bytes,
        "record_time_jumps": reader.record_time_jumps,
    }


class TlogWriter:
    """Writes tlog records: ``writer.write(frame_bytes, time_s)``; a context manager."""

    def __init__(self, path: str | Path) -> None:
        self._f: BinaryIO = open(path, "wb")  # noqa: SIM115 - closed by close()

    def write(self, frame: bytes, time_s: float) -> None:
        """Append one frame received (or sent) at UNIX time ``time_s`` (s)."""
        self._f.write(STAMP.pack(round(time_s * 1e6)) + frame)

    def close(self) -> None:
        """Flush and close the file."""
        self._f.close()

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
