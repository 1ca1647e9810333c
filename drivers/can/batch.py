"""Batch replay of CAN logs: blocks of frames decoded and assembled as arrays, damage read frame by frame.

:class:`BatchCanReplay` is a :class:`~drivers.can.replay.CanReplay` that reads its log in blocks of about
``block_bytes``. A block is taken as a whole (:mod:`drivers.can.candump_block`) when it passes every check the
per-frame path makes, on all of its frames at once:

- every line a plain classic frame (no bad line, FD, remote or error frame fed to the decoder);
- every frame fed to the decoder has a mapped identifier, the DBC's length, and every value in its declared range;
- per epoch group: the frames come in whole epochs (each message once, one counter), each counter one after the
  previous one (the first after the group's last), each frame within ``epoch_timeout_s`` of its epoch's first, no
  bad status, and each epoch's sensor time advancing by no more than the receive time allows (the unwrap's usual
  case, ``time_backwards`` and ``time_jump`` checks as :mod:`drivers.can.assembly` makes them);
- the group's assembler idle at the start (nothing pending, a sequence and a clock already taken).

The block is cut at its last frame after which every group is idle; the rest is carried into the next block.
Such a block gives the per-frame path's samples (built with the same arithmetic, in the order their last frames
arrived) and leaves the decoder, its assemblers and the replay's counters as the per-frame path would. A block
that fails any check (damage, reordering, a gap, a counter jump, a value out of range, a clock step, the very
first epochs, a time policy ``host`` whose offset filter runs per epoch) goes to the per-frame path, line by line,
so every rejection reason and detail still applies. ``tests/drivers/test_can_batch.py`` checks both ways give
equal samples and health on clean and damaged logs.

:class:`BatchLogReplay` does the same for ``.asc`` and ``.blf`` logs on blocks of the frames their per-frame
readers give (a BLF's containers of plain frames parsed as arrays, :mod:`drivers.can.blf_block`).
docs/replay-batch.md describes both.
"""

from __future__ import annotations

import io
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from alphanav.drivers.base import DriverError
from alphanav.drivers.can.assembly import EpochAssembler, GpsAssembler, TriadAssembler
from alphanav.drivers.can.blf_block import ArrayParser, BlfRows, FrameBlock
from alphanav.drivers.can.candump_block import Frames, Template, parse_block
from alphanav.drivers.can.config import CanConfig
from alphanav.drivers.can.decoder import _EXTENDED_KEY, CanDecoder
from alphanav.drivers.can.logfiles import parse_candump_line, read_blf
from alphanav.drivers.can.replay import CanReplay
from alphanav.drivers.can.sample_layout import layout
from alphanav.estimator.samples import Sample

#: Bytes read per block (about 5,000 lines of a 1 kHz IMU log).
BLOCK_BYTES = 1 << 18
_MAX_GROUPS = 1 << 16  # above any assembler's index: one sort key for (completing frame, assembler)
#: Lines read frame by frame at a time where a block fails a check (see BatchCanReplay._take).
FALLBACK_LINES = 64


def _line_end(buf: bytes, lines: int) -> int:
    """The offset just past the ``lines``-th newline of ``buf`` (which has more than that many)."""
    at = -1
    for _ in range(lines):
        at = buf.index(b"\n", at + 1)
    return at + 1


class _NotCleanError(Exception):
    """A check failed: the block goes to the per-frame path."""


class _BlockReplay(CanReplay):
    """What the batch replays share: the checks and the assembly of a block of frames given as arrays."""

    def __init__(self, path: str | Path, config: CanConfig, **kwargs: Any) -> None:
        if kwargs.get("pace", "fast") != "fast":
            raise ValueError("the batch replay runs at pace 'fast' only")
        super().__init__(path, config, **kwargs)
        if not isinstance(self.decoder, CanDecoder):
            raise TypeError("the batch replay needs a CanDecoder")
        self._decoder: CanDecoder = self.decoder
        self.blocks = 0
        self.fallback_blocks = 0
        self.fallback_lines = 0
        #: why blocks went to the per-frame path (a block may be tried, cut and retried: counts of attempts)
        self.fallback_reasons: Counter[str] = Counter()
        dec = self._decoder
        keys = sorted(dec._routes)
        self._route_keys = np.array(keys, dtype=np.int64)
        self._routes = [dec._routes[k] for k in keys]
        self._asm_index = {id(a): i for i, a in enumerate(dec.assemblers)}
        mapped = self._mapped
        self._mapped_keys = (
            None if mapped is None else np.array(sorted(i | (_EXTENDED_KEY if e else 0) for i, e in mapped), np.int64)
        )

    # -- the checks and the assembly, on arrays ---------------------------------------------------------------

    def _assemble(self, b: Frames, skip: np.ndarray, out: list[Sample]) -> int:
        """Take the frames of ``b`` up to its last idle point; how many were taken (_NotCleanError: none)."""
        n = len(b.timestamp)
        key = b.arbitration_id | np.where(b.extended, _EXTENDED_KEY, 0)
        if self._mapped_keys is not None:
            unmapped = ~skip & ~np.isin(key, self._mapped_keys)
        else:
            unmapped = np.zeros(n, dtype=bool)
        fed = np.flatnonzero(~skip & ~unmapped)
        if b.is_error[fed].any():
            raise _NotCleanError("error_frame")
        at = np.searchsorted(self._route_keys, key[fed]).clip(0, max(0, len(self._routes) - 1))
        if len(fed) and (len(self._routes) == 0 or (self._route_keys[at] != key[fed]).any()):
            raise _NotCleanError("unknown_id")  # an unknown identifier (or one of the other type)
        dlc = b.dlc[fed]
        # per route: its frames (positions among the fed frames) and their raw values
        values: dict[int, np.ndarray] = {}
        positions: dict[int, np.ndarray] = {}
        for r in np.unique(at).tolist():
            route = self._routes[r]
            pos = np.flatnonzero(at == r)
            if route.is_fd or (dlc[pos] != route.length).any():
                raise _NotCleanError("length_or_fd")
            values[r] = _extract(route.codec.layouts, b.data_le[fed[pos]])
            positions[r] = pos
        recv = b.timestamp[fed]
        plans = self._plans(values, positions)
        if len(fed):
            idle = np.ones(len(fed), dtype=bool)
            for plan in plans:
                count = np.zeros(len(fed), dtype=np.int64)
                count[plan.pos] = 1
                idle &= np.cumsum(count) % plan.asm._size == 0
            last = np.flatnonzero(idle)
            if len(last) == 0:
                raise _NotCleanError("no_idle_point")
            cut_fed = int(last[-1]) + 1
            cut_line = int(fed[cut_fed - 1]) + 1
        else:
            cut_fed, cut_line = 0, n
        made: list[tuple[np.ndarray, list[Sample]]] = []  # per group: (frame completing each sample, the samples)
        updates = [self._group(plan, cut_fed, recv, made) for plan in plans]
        # every check passed: the states move on as the per-frame path would have moved them
        for update in updates:
            update()
        if made:  # in the order their last frames came, a frame's groups in the decoder's order
            samples = [x for _, group in made for x in group]
            order = np.argsort(np.concatenate([keys for keys, _ in made]), kind="stable")
            out.extend(map(samples.__getitem__, order.tolist()))
        dec = self._decoder
        dec.frames += cut_fed
        dec.parts_received += sum(
            len(self._routes[r].targets) * int(np.count_nonzero(p < cut_fed)) for r, p in positions.items()
        )
        self.skipped_frames += int(np.count_nonzero(skip[:cut_line]))
        filtered = np.flatnonzero(unmapped[:cut_line])
        if len(filtered):
            self.filtered_frames += len(filtered)
            err = b.is_error[filtered]
            ext = b.extended[filtered]
            for kind, which in (("error", err), ("extended", ext & ~err), ("standard", ~ext & ~err)):
                if which.any():
                    self.filtered_kinds[kind] += int(np.count_nonzero(which))
        self.blocks += 1
        return cut_line

    def _plans(self, values: dict[int, np.ndarray], positions: dict[int, np.ndarray]) -> list[_Plan]:
        """Per assembler with frames in the block: each slot's frames (fed positions) and raw values."""
        per: dict[int, _Plan] = {}
        for r, pos in positions.items():
            for asm, slot in self._routes[r].targets:
                plan = per.setdefault(id(asm), _Plan(asm, self._asm_index[id(asm)]))
                plan.slot_pos[slot] = pos
                plan.slot_vals[slot] = values[r]
        for plan in per.values():
            plan.pos = np.sort(np.concatenate(list(plan.slot_pos.values())))
        return list(per.values())

    def _group(self, plan: _Plan, cut: int, recv_fed: np.ndarray, made: list[tuple[np.ndarray, list[Sample]]]) -> Any:
        """Check one group's frames before ``cut``; its samples into ``made``; a function moving its state on."""
        asm = plan.asm
        size = asm._size
        k = int(np.count_nonzero(plan.pos < cut)) // size
        if k == 0:
            return lambda: None
        idx, seq, time_at = asm._counter_index, asm._seq, asm._time_at
        if (
            idx is None
            or seq is None
            or seq._last is None
            or asm._n
            or asm._prev_n
            or asm._pending is not None
            or asm._prev_pending is not None
            or asm._host_offset is not None
            or (time_at is not None and asm._last_time is None)
            or len(plan.slot_pos) != size
            or not isinstance(asm, (TriadAssembler, GpsAssembler))
        ):
            raise _NotCleanError("group_state")
        # whole epochs: with k frames of each slot before the cut, the j-th of each slot must make epoch j
        pos = np.empty((k, size), dtype=np.int64)
        vals: list[np.ndarray] = []
        for s in range(size):
            p = plan.slot_pos[s]
            if np.count_nonzero(p < cut) != k:
                raise _NotCleanError("incomplete_epochs")
            pos[:, s] = p[:k]
            vals.append(plan.slot_vals[s][:k])
        first, done = pos.min(axis=1), pos.max(axis=1)
        if len(first) > 1 and not (first[1:] > done[:-1]).all():
            raise _NotCleanError("interleaved_epochs")  # epochs interleaved: the per-frame path's two pending epochs
        counter = vals[0][:, idx[0]]
        for s in range(1, size):
            if not (vals[s][:, idx[s]] == counter).all():
                raise _NotCleanError("counter_mismatch")
        mod = seq._modulus
        previous = np.empty(k, dtype=np.int64)
        previous[0] = seq._last
        previous[1:] = counter[:-1]
        if not ((counter - previous) % mod == 1).all():
            raise _NotCleanError("sequence")  # a gap, a duplicate, a step back
        recv_first = recv_fed[first]
        if not (recv_fed[pos] - recv_first[:, None] <= asm._epoch_timeout).all():
            raise _NotCleanError("epoch_timeout")
        if asm._status_slot >= 0 and (vals[asm._status_slot][:, asm._status_index] & asm._status_mask).any():
            raise _NotCleanError("status")
        recv = recv_fed[done]
        time_sensor = None
        if time_at is not None:
            raw = vals[time_at[0]][:, time_at[1]]
            prev_recv = np.empty(k)
            prev_recv[0] = asm._last_receive
            prev_recv[1:] = recv[:-1]
            elapsed = recv - prev_recv
            x = np.where(elapsed > 0.0, elapsed * asm._per_tick, 0.0)
            m, half = asm._modulus, asm._half_modulus
            step = np.empty(k, dtype=np.int64)
            step[0] = (int(raw[0]) - asm._last_ticks) % m
            step[1:] = (raw[1:] - raw[:-1]) % m
            ticks = asm._last_ticks + np.cumsum(step)
            t = ticks * asm._tick
            prev_t = np.empty(k)
            prev_t[0] = asm._last_time
            prev_t[1:] = t[:-1]
            dt = t - prev_t
            ahead = np.where(elapsed > 0.0, dt - elapsed, dt)
            if not ((x < half) & (step <= x + half) & (dt > 0.0) & (ahead <= asm._max_jump_s)).all():
                raise _NotCleanError("sensor_time")  # a wrap the receive time does not explain, a step back, a jump
            time_sensor = t
        if asm._use_sensor_time:
            assert time_sensor is not None
            time = time_sensor + asm._time_shift_s + asm._time_offset_s
        else:
            time = recv
        seqs = asm._seq_unwrapped + 1 + np.arange(k)
        order = plan.order
        if isinstance(asm, TriadAssembler):
            xyz = []
            for sl, ix, sc, off, f in (asm._ax, asm._ay, asm._az):
                xyz.append((vals[sl][:, ix] * sc + off) * f)
            x_, y_, z_ = xyz
            rot = asm._C_bs
            if rot is not None:
                (a, b, c), (d, e, g), (h, i, j) = rot
                x_, y_, z_ = a * x_ + b * y_ + c * z_, d * x_ + e * y_ + g * z_, h * x_ + i * y_ + j * z_
            cls, source = asm._cls, asm._source
            ts = [None] * k if time_sensor is None else time_sensor.tolist()
            made.append((done * _MAX_GROUPS + order, triads := []))
            vecs = zip(x_.tolist(), y_.tolist(), z_.tolist(), strict=True)  # the (x, y, z) tuples themselves
            lay = layout(cls)
            if lay is None:
                for tm, v, tsn, tr, sq in zip(time.tolist(), vecs, ts, recv.tolist(), seqs.tolist(), strict=True):
                    triads.append(cls(tm, v, tsn, tr, source, sq))
            else:  # the same frozen samples, built through their layout class (sample_layout)
                append = triads.append
                for tm, v, tsn, tr, sq in zip(time.tolist(), vecs, ts, recv.tolist(), seqs.tolist(), strict=True):
                    smp = lay(tm, v, tsn, tr, source, sq)
                    smp.__class__ = cls
                    append(smp)

        def update() -> None:
            seq._last = int(counter[-1])
            asm._seq_unwrapped += k
            asm._epoch_seq = asm._seq_unwrapped
            asm._began = float(recv_first[-1])
            asm._old_run = 0
            if time_sensor is not None:
                asm._last_ticks, asm._last_time = int(ticks[-1]), float(time_sensor[-1])
                asm._last_receive = float(recv[-1])
                asm.last_time_sensor = asm._last_time
                asm._backwards_run = asm._jump_run = 0
            if isinstance(asm, TriadAssembler):
                asm.epochs += k
                asm.parts_used += k * size
                return
            # GPS (a few epochs a second): its own _build, which also rejects a fix without fix or accuracy
            rows = [v.tolist() for v in vals]
            ts = [None] * k if time_sensor is None else time_sensor.tolist()
            built: list[Sample] = []
            kept = []
            for r, (tm, tsn, tr, sq) in enumerate(zip(time.tolist(), ts, recv.tolist(), seqs.tolist(), strict=True)):
                asm._epoch_seq = sq
                before = len(built)
                asm._build([tuple(rows[s][r]) for s in range(size)], tm, tsn, tr, size, built)
                if len(built) > before:
                    kept.append(r)
            made.append((done[kept] * _MAX_GROUPS + order, built))

        return update


class BatchCanReplay(_BlockReplay):
    """A candump ``.log`` replayed in blocks (see the module doc); ``pace="fast"`` only.

    Parameters are those of :class:`CanReplay` (the decoder must be a :class:`CanDecoder`), plus ``block_bytes``.
    ``blocks`` counts the blocks taken as arrays, ``fallback_blocks`` the parts read frame by frame (their lines
    ``fallback_lines``) and ``fallback_reasons`` the first check each try failed.
    """

    def __init__(self, path: str | Path, config: CanConfig, *, block_bytes: int = BLOCK_BYTES, **kwargs: Any) -> None:
        if Path(path).suffix.lower() != ".log":
            raise DriverError(f"{path}: the batch replay reads candump .log files")
        super().__init__(path, config, **kwargs)
        self._file = self.path.open("rb")
        self._block_bytes = block_bytes
        self._carry = b""
        self._line = 0  # lines before the carried bytes
        self._templates: dict[int, Template] = {}

    # -- reading ------------------------------------------------------------------------------------------------

    def _read(self) -> tuple[bytes, bool]:
        """The carried bytes plus the next whole lines, and whether the file has ended."""
        buf = self._carry
        while True:
            try:
                chunk = self._file.read(self._block_bytes)
            except OSError as exc:
                self._unreadable("damaged_log", f"read failed: {type(exc).__name__}: {exc}")
                return buf, True
            if not chunk:
                self._carry = b""
                return buf, True
            buf += chunk
            cut = buf.rfind(b"\n")
            if cut >= 0:
                self._carry = buf[cut + 1 :]
                return buf[: cut + 1], False

    def poll(self, timeout: float | None, *, max_frames: int = 2000) -> list[Sample]:
        """The samples of the next block (``timeout`` and ``max_frames`` do not apply: the pace is fast)."""
        out: list[Sample] = []
        with self._lock:
            if self.finished:
                return out
            buf, ended = self._read()
            done = self._take(buf, out) if buf else 0
            while ended and done < len(buf):
                done += self._take(buf[done:], out)
            self._carry = buf[done:] + self._carry
            if ended and not self._carry:
                self._end()
        return out

    def _take(self, buf: bytes, out: list[Sample]) -> int:
        """Bytes of ``buf`` consumed (at least one line): a block's prefix as arrays, or lines frame by frame.

        A block that fails a check is halved until its first part passes or is at most :data:`FALLBACK_LINES`
        lines, which are then read frame by frame: the damage costs about that many lines of the per-frame path,
        not a whole block.
        """
        done = self._batch(buf, out)
        if done:
            return done
        half = len(buf) // 2
        mid = buf.find(b"\n", half) + 1 or buf.rfind(b"\n", 0, half) + 1
        if mid in (0, len(buf)) or buf.count(b"\n", 0, mid) < FALLBACK_LINES:
            mid = len(buf) if buf.count(b"\n") <= 2 * FALLBACK_LINES else _line_end(buf, FALLBACK_LINES)
            self._frame_by_frame(buf[:mid], out)
            return mid
        return self._take(buf[:mid], out)

    def _end(self) -> None:
        if not self.finished:
            self._file.close()
        super()._end()

    def _frame_by_frame(self, buf: bytes, out: list[Sample]) -> None:
        """The per-frame path on whole lines, numbered as a text reader numbers them."""
        self.fallback_blocks += 1
        self.fallback_lines += buf.count(b"\n")
        text = io.TextIOWrapper(io.BytesIO(buf), encoding="utf-8", errors="surrogateescape", newline=None)
        feed = self.decoder.feed
        for line in text:
            self._line += 1
            msg = parse_candump_line(self._line, line, self._unreadable)
            if msg is not None and self._admit(msg):
                feed(msg, msg.timestamp, out)

    # -- the batch path -----------------------------------------------------------------------------------------

    def _batch(self, buf: bytes, out: list[Sample]) -> int:
        """Take the block up to its last idle point as arrays; the bytes taken (0: fall back)."""
        block = parse_block(buf, self._templates)
        if block is None:
            self.fallback_reasons["line_format"] += 1
            return 0
        skip = np.zeros(len(block.ends), dtype=bool)
        if self._channel is not None:
            other = [str(t.channel) != self._channel for t in block.templates]
            skip = np.array(other, dtype=bool)[block.template_of]
        try:
            taken = self._assemble(block, skip, out)
        except _NotCleanError as exc:
            self.fallback_reasons[str(exc)] += 1
            return 0
        self._line += taken
        return int(block.ends[taken - 1]) if taken else 0


class _Plan:
    """One assembler's frames in a block: per slot, their fed positions and raw values."""

    def __init__(self, asm: EpochAssembler, order: int) -> None:
        self.asm = asm
        self.order = order  # the assembler's place among the decoder's (a frame's targets go in that order)
        self.slot_pos: dict[int, np.ndarray] = {}
        self.slot_vals: dict[int, np.ndarray] = {}
        self.pos = np.empty(0, dtype=np.int64)


def _extract(layouts: Any, data_le: np.ndarray) -> np.ndarray:
    """The raw values of ``layouts`` from frames read as little-endian integers (_NotCleanError: one out of range).

    Little-endian integer signals of up to 62 bits only (the others fall back), with the codec's checked
    extraction's bounds.
    """
    out = np.empty((len(data_le), len(layouts)), dtype=np.int64)
    for c, s in enumerate(layouts):
        if s.big_endian or s.is_float or s.length > 62:
            raise _NotCleanError("signal_layout")
        r = ((data_le >> np.uint64(s.shift)) & np.uint64((1 << s.length) - 1)).astype(np.int64)
        if s.signed:
            r -= (r > (1 << (s.length - 1)) - 1) * (1 << s.length)
        if (s.raw_lo is not None and (r < s.raw_lo).any()) or (s.raw_hi is not None and (r > s.raw_hi).any()):
            raise _NotCleanError("out_of_range")
        out[:, c] = r
    return out


#: Frames read per block from ASC and BLF logs.
BLOCK_FRAMES = 4096


class BatchLogReplay(_BlockReplay):
    """A Vector ``.asc`` or ``.blf`` log replayed in blocks; ``pace="fast"`` only.

    The frames are read by the per-frame replay's readers (:mod:`drivers.can.logfiles`, which reject and count
    the damaged parts of the file as they read), ``block_frames`` at a time; the blocks are then checked,
    decoded and assembled as arrays, or fed frame by frame, as :class:`BatchCanReplay` does. A block with a
    CAN FD or remote frame goes frame by frame. A BLF's containers of plain frames come as arrays
    (:mod:`drivers.can.blf_block`), cut into blocks of ``block_frames``. The reader runs ahead of the decoder by
    up to a block (and a BLF container), which changes only when (not whether, nor with which detail) an
    unreadable part is counted.
    """

    def __init__(self, path: str | Path, config: CanConfig, *, block_frames: int = BLOCK_FRAMES, **kwargs: Any) -> None:
        if Path(path).suffix.lower() not in (".asc", ".blf"):
            raise DriverError(f"{path}: this batch replay reads .asc and .blf files")
        super().__init__(path, config, **kwargs)
        self._block_frames = block_frames
        self._pending = FrameBlock.of([])
        self._read_all = False

    def _open_log(self) -> Iterator[Any]:
        """A BLF's containers of plain frames as arrays (:mod:`drivers.can.blf_block`), others as messages."""
        if self.path.suffix.lower() == ".blf":
            return read_blf(self.path, self._unreadable, ArrayParser)
        return super()._open_log()

    def _read(self) -> FrameBlock:
        parts: list[Any] = []
        count = len(self._pending)
        while count < self._block_frames and not self._read_all:
            try:
                part = next(self._frames)
            except StopIteration:
                self._read_all = True
                break
            except OSError as exc:  # the file itself failed (the content's damage is rejected by the reader)
                self._unreadable("damaged_log", f"read failed: {type(exc).__name__}: {exc}")
                self._read_all = True
                break
            parts.append(part)
            count += len(part) if isinstance(part, BlfRows) else 1
        if not parts:
            return self._pending
        block = FrameBlock.of(parts)
        return self._pending.join(block) if len(self._pending) else block

    def poll(self, timeout: float | None, *, max_frames: int = 2000) -> list[Sample]:
        """The samples of the next block (``timeout`` and ``max_frames`` do not apply: the pace is fast)."""
        out: list[Sample] = []
        with self._lock:
            if self.finished:
                return out
            read = self._read()  # a BLF's container comes whole: a block of block_frames of it at a time
            block = read if self._read_all else read.cut(0, self._block_frames)
            done = self._take(block, out) if len(block) else 0
            while self._read_all and done < len(block):
                done += self._take(block.cut(done), out)
            self._pending = read.cut(done)
            if self._read_all and not len(self._pending):
                self._end()
        return out

    def _take(self, block: FrameBlock, out: list[Sample]) -> int:
        """Frames of ``block`` consumed (at least one): a prefix as arrays, or frames one by one (as the .log's)."""
        done = self._batch(block, out)
        if done:
            return done
        if len(block) <= 2 * FALLBACK_LINES:
            self._frame_by_frame(block, out)
            return len(block)
        return self._take(block.cut(0, len(block) // 2), out)

    def _frame_by_frame(self, block: FrameBlock, out: list[Sample]) -> None:
        self.fallback_blocks += 1
        self.fallback_lines += len(block)
        feed = self.decoder.feed
        for msg in block.messages():
            if self._admit(msg):
                feed(msg, msg.timestamp, out)

    def _batch(self, block: FrameBlock, out: list[Sample]) -> int:
        n = len(block)
        if block.special.any():
            self.fallback_reasons["fd_or_remote"] += 1
            return 0
        skip = np.zeros(n, dtype=bool) if self._channel is None else block.other_channel(self._channel)
        try:
            return self._assemble(block.frames, skip, out)
        except _NotCleanError as exc:
            self.fallback_reasons[str(exc)] += 1
            return 0
