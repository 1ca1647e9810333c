"""Batch replay of tlogs: runs of plain records scanned at once, the messages the configuration ignores counted
in bulk, everything else decoded record by record.

In a typical flight log most messages are ones the configuration does not use (60,000 of the 60,300 messages of
a 1 kHz IMU log are HIGHRES_IMU when the IMU comes from CAN). The per-record path frames each of them, follows
its sender's sequence counter and counts it as ``ignored.unsupported_message``. Here, a block of the file is cut
into records by their headers (:class:`BatchTlogReader`, the same records :class:`~drivers.mavlink.tlog.TlogReader`
gives wherever a record starts with a frame marker and a plausible stamp), and :class:`RunFeeder` takes a run of
records whose frames

- are each one unsigned MAVLink 2 frame of an id the decoder only counts as ignored (its ``unchecked_ids``: the
  per-record path does not compute their CRC either), with the length its header gives, within the message's
  size, from the configured sender (when one is configured),
- come from one sender whose counter is followed with nothing pending (no second counter, no jump watched) and
  go on from it by one each (the sequence tracker's ``NEXT``), the framer holding no bytes,

and moves the framer's, the sender's and the decoder's counters, the ignored counts by type and the latest
detail exactly as the per-record path would have moved them. Every other record (a used message, a signed or
MAVLink 1 frame, a sequence gap, a duplicate, a damaged or resynchronised stretch, a stamp that jumps) goes to
:meth:`~drivers.mavlink.decoder.MavlinkDecoder.feed` as without batch, in file order, so every rejection reason and
detail still applies. ``tests/drivers/mavlink/test_tlog_batch.py`` checks both ways give the same samples and health.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from alphanav.drivers.mavlink.config import LinkConfig
from alphanav.drivers.mavlink.decoder import MavlinkDecoder, _Sender, sender_name
from alphanav.drivers.mavlink.dialect import MESSAGES
from alphanav.drivers.mavlink.framing import HEADER_LEN_V1, HEADER_LEN_V2, IFLAG_SIGNED, SIGNATURE_LEN, STX_V1, STX_V2
from alphanav.drivers.mavlink.tlog import MAX_STAMP_STEP_US, STAMP, TlogReader, log_counts
from alphanav.estimator.samples import Sample

#: Bytes of the file scanned per block (about 4,000 records of a 1 kHz IMU log).
BLOCK_BYTES = 1 << 18
_STAMP_BYTES = np.arange(STAMP.size)


class RecordRun:
    """Consecutive plain records of one buffer: each frame's bytes ``buf[starts[k]:ends[k]]``, received at
    ``stamps_us[k] * 1e-6`` s (the reader's stamps, in us, uint64: times are made from them as Python ints, as
    the reader makes them)."""

    __slots__ = ("buf", "ends", "stamps_us", "starts")

    def __init__(self, buf: bytes, starts: np.ndarray, ends: np.ndarray, stamps_us: np.ndarray) -> None:
        self.buf = buf
        self.starts = starts
        self.ends = ends
        self.stamps_us = stamps_us

    def __len__(self) -> int:
        return len(self.starts)


class BatchTlogReader(TlogReader):
    """A :class:`TlogReader` that also gives runs of plain records (:meth:`read_block`)."""

    def read_block(self) -> RecordRun | tuple[bytes, float] | None:
        """The next run of records that each start with a frame marker, whole in the buffer, with stamps within
        :data:`~drivers.mavlink.tlog.MAX_STAMP_STEP_US` of the previous; where none starts here, the next record
        as :meth:`read` gives it (damage, a jump, the end of the file); None at the end."""
        while len(self._buf) < BLOCK_BYTES and not self._eof:
            self._fill()
        buf = self._buf
        n = len(buf)
        offsets: list[int] = []
        at = 0
        # a record's length is in its frame's header: a walk, one record at a time, on integers only
        while at + STAMP.size + 3 <= n:
            stx = buf[at + STAMP.size]
            if stx == STX_V2:
                end = at + STAMP.size + HEADER_LEN_V2 + buf[at + STAMP.size + 1] + 2
                if buf[at + STAMP.size + 2] & IFLAG_SIGNED:
                    end += SIGNATURE_LEN
            elif stx == STX_V1:
                end = at + STAMP.size + HEADER_LEN_V1 + buf[at + STAMP.size + 1] + 2
            else:
                break
            if end > n:
                break
            offsets.append(at)
            at = end
        if offsets:
            starts = np.array(offsets, dtype=np.int64)
            raw = np.frombuffer(buf, dtype=np.uint8)[starts[:, None] + _STAMP_BYTES]
            stamps = raw.copy().view(">u8").ravel().astype(np.uint64)
            previous = np.empty_like(stamps)
            previous[0] = stamps[0] if self._last_us is None else self._last_us
            previous[1:] = stamps[:-1]
            step = stamps - previous  # modulo 2**64: a step back is a wrapped large one; no overflow to mind
            jumps = np.flatnonzero((step > MAX_STAMP_STEP_US) & (-step > MAX_STAMP_STEP_US))
            k = int(jumps[0]) if len(jumps) else len(starts)
            if k:
                ends = np.empty(k, dtype=np.int64)
                ends[:-1] = starts[1:k]
                ends[-1] = starts[k] if k < len(starts) else at
                self._buf = buf[int(ends[-1]) :]
                self._last_us = int(stamps[k - 1])
                self.records += k
                return RecordRun(buf, starts[:k] + STAMP.size, ends, stamps[:k])
        return self._next()


class BatchTlogLink:
    """A ``.tlog`` replayed as fast as possible by runs of records (:meth:`read_block`); the source feeds them
    with :class:`RunFeeder`. The same counts as :class:`~drivers.mavlink.links.TlogLink`."""

    datagram = True
    replay = True

    def __init__(self, cfg: LinkConfig) -> None:
        self.url = cfg.url
        self._reader = BatchTlogReader(cfg.url)
        self._ended = False

    def read(self, timeout: float) -> list[tuple[bytes, float]]:
        """Records one at a time (what :meth:`read_block` does not take as a run)."""
        return self._reader.read(1)

    def read_block(self) -> list[RecordRun | tuple[bytes, float]]:
        """The next run of records, or the next record; empty at the end."""
        item = self._reader.read_block()
        return [] if item is None else [item]

    def write(self, data: bytes) -> None:
        pass  # a log is read-only

    def log_counts(self) -> dict[str, int]:
        """As :meth:`drivers.mavlink.links.TlogLink.log_counts`."""
        return log_counts(self._reader)

    @property
    def ended(self) -> bool:
        return self._reader.ended

    def close(self) -> None:
        self._reader.close()


class RunFeeder:
    """Feeds runs of records to one decoder (see the module docstring).

    Attributes
    ----------
    bulk : int
        Messages counted in bulk as ignored (the rest went through :meth:`MavlinkDecoder.feed`).
    fed : int
        Records fed one by one.
    """

    def __init__(self, decoder: MavlinkDecoder) -> None:
        self.decoder = decoder
        ids = sorted(decoder.unchecked_ids)
        self._ids = np.array(ids, dtype=np.int64)
        self._sizes = np.array([MESSAGES[i].size for i in ids], dtype=np.int64)
        self.bulk = 0
        self.fed = 0

    def feed(self, run: RecordRun) -> list[Sample]:
        """The samples of ``run``'s records, as :meth:`MavlinkDecoder.feed` of each record would give them, with
        the same counters after; the ignored messages among them counted in bulk."""
        decoder = self.decoder
        out: list[Sample] = []
        n = len(run)
        if n == 0:
            return out
        a = np.frombuffer(run.buf, dtype=np.uint8)
        s, e = run.starts, run.ends
        head = a[np.minimum(s[:, None] + np.arange(HEADER_LEN_V2), len(a) - 1)].astype(np.int64)
        plen, flags, seq, sysid, compid = head[:, 1], head[:, 2], head[:, 4], head[:, 5], head[:, 6]
        msgid = head[:, 7] | head[:, 8] << 8 | head[:, 9] << 16
        ok = (head[:, 0] == STX_V2) & (flags == 0) & (plen > 0) & (e - s == HEADER_LEN_V2 + plen + 2)
        if len(self._ids):
            at = np.searchsorted(self._ids, msgid).clip(0, len(self._ids) - 1)
            ok &= (self._ids[at] == msgid) & (plen <= self._sizes[at])
        else:
            ok[:] = False
        if decoder._filter_sys is not None:
            ok &= sysid == decoder._filter_sys
        if decoder._filter_comp is not None:
            ok &= compid == decoder._filter_comp
        key = sysid << 8 | compid
        # a skippable frame follows the previous one: the same sender, its counter one on
        follows = np.zeros(n, dtype=bool)
        follows[1:] = ok[1:] & ok[:-1] & (key[1:] == key[:-1]) & (seq[1:] == (seq[:-1] + 1) % 256)
        seg_start = np.flatnonzero(ok & ~follows)
        breaks = np.flatnonzero(~follows)  # each segment goes on up to the next frame that does not follow
        nxt = np.searchsorted(breaks, seg_start, side="right")
        seg_end = np.where(nxt < len(breaks), breaks[np.minimum(nxt, max(0, len(breaks) - 1))], n)
        starts_l, ends_l = s.tolist(), e.tolist()
        stamps_l = run.stamps_us.tolist()
        seq_l, key_l, msgid_l = seq.tolist(), key.tolist(), msgid.tolist()
        buf = run.buf
        feed = decoder.feed
        k = 0
        for first, stop in zip(seg_start.tolist(), seg_end.tolist(), strict=True):
            self.fed += first - k
            while k < first:  # what is not skippable, record by record
                out += feed(buf[starts_l[k] : ends_l[k]], stamps_l[k] * 1e-6, final=True)
                k += 1
            while k < stop:
                taken = _skip(decoder, k, stop, seq_l, key_l, msgid_l, stamps_l, run)
                if taken:
                    k += taken
                    self.bulk += taken
                else:  # the sender's state does not allow it: this one record by record, then try again
                    out += feed(buf[starts_l[k] : ends_l[k]], stamps_l[k] * 1e-6, final=True)
                    k += 1
                    self.fed += 1
        self.fed += n - k
        while k < n:
            out += feed(buf[starts_l[k] : ends_l[k]], stamps_l[k] * 1e-6, final=True)
            k += 1
        return out


def _skip(
    decoder: MavlinkDecoder,
    first: int,
    stop: int,
    seq: list[int],
    key: list[int],
    msgid: list[int],
    stamps_us: list[int],
    run: RecordRun,
) -> int:
    """Count the frames ``first:stop`` (skippable, one sender, the counter one on each) as the per-record path
    would, if the framer and the sender allow; how many were taken (0: none)."""
    framer = decoder.framer
    if framer._buf or framer._suspect is not None or framer._garbage_start is not None:
        return 0
    k = key[first]
    sender: _Sender | None = decoder._senders.get(k)
    if sender is None:  # the first message of a sender starts its counter: the per-record path does that
        return 0
    m = stop - first
    if decoder._check_seq:
        last = sender.last
        if (
            last is None
            or sender.previous is not None
            or sender.intruder is not None
            or sender.tracker._last != last
            or seq[first] != (last + 1) % 256
        ):
            return 0
        sender.refused_run = 0
        sender.main_since_late = True
        sender.last = sender.tracker._last = seq[stop - 1]
    sender.seq += m
    sender.messages += m
    # the records' frames only (their stamps are not fed to the framer)
    nbytes = int((run.ends[first:stop] - run.starts[first:stop]).sum())
    framer.bytes_in += nbytes
    framer._base += nbytes
    framer.frames_out += m
    decoder.messages_accepted += m
    decoder.last_message_time = stamps_us[stop - 1] * 1e-6
    ids, counts = np.unique(np.asarray(msgid[first:stop]), return_counts=True)
    types: Any = decoder.ignored_types
    for i, c in zip(ids.tolist(), counts.tolist(), strict=True):
        types[MESSAGES[i].name] += c
    decoder.ignored.counts["unsupported_message"] += m
    decoder.ignored.last_detail["unsupported_message"] = f"{MESSAGES[msgid[stop - 1]].name} from {sender_name(k)}"
    return m
