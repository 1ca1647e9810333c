"""Replay of recorded CAN logs (candump ``.log``, Vector ``.asc``, ``.blf``) read by :mod:`drivers.can.logfiles`.

The frames go through the same :class:`~drivers.can.decoder.CanDecoder` as on a live bus, so a replay produces
exactly the samples, rejections and health the live path would. The receive time of each frame is the log's
recorded time stamp, as it is, which keeps a replay deterministic; the live path uses the host's receive time.
A line or part of the log that is no frame is a counted rejection (``bad_line``, ``damaged_log``, with the line
or byte position of the first few in ``health()["replay"]``) and reading goes on after it.
``pace="fast"`` replays as fast as the decoder goes, ``pace="recorded"`` sleeps to keep the recorded intervals.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

import can

from alphanav.drivers.base import DriverError, LinkState, SourceHealth
from alphanav.drivers.can.config import CanConfig
from alphanav.drivers.can.decoder import CanDecoder
from alphanav.drivers.can.logfiles import read_log
from alphanav.drivers.can.source import BusSourceConfig, FrameDecoder
from alphanav.estimator.samples import Sample

PACES = ("fast", "recorded")
#: The details of this many bad lines or damaged parts are kept (all are counted).
FIRST_BAD = 5
LOG_SUFFIXES = (".log", ".asc", ".blf")


class CanReplay:
    """A recorded CAN log as a source: iterate it for samples, or ``poll`` it like a :class:`CanSource`.

    Parameters
    ----------
    path : str or Path
        A ``.log`` (candump -L), ``.asc`` or ``.blf`` file.
    config : CanConfig
        Decoder configuration (``config.bus`` is not used); another protocol's configuration with its ``decoder``.
    pace : {"fast", "recorded"}
        As fast as possible, or sleeping to the recorded intervals between frames.
    channel : str, optional
        Only frames recorded on this channel (``can0``, ...); frames of other channels are counted as skipped.
    decoder : CanDecoder or FrameDecoder, optional
        The decoder to feed; by default a CanDecoder built from ``config``.
    mapped_only : bool
        Skip frames whose identifier the signal map does not use (counted as ``filtered_frames``), as a live
        bus with ``kernel_filters`` never delivers them; by default they are decoded, as ``unknown_id``.

    Raises
    ------
    DriverError
        When the file cannot be opened or is not a CAN log python-can reads.
    """

    def __init__(
        self,
        path: str | Path,
        config: CanConfig | BusSourceConfig,
        *,
        pace: str = "fast",
        channel: str | None = None,
        decoder: FrameDecoder | None = None,
        mapped_only: bool = False,
    ) -> None:
        if pace not in PACES:
            raise ValueError(f"pace must be one of {PACES}, not {pace!r}")
        self.path = Path(path)
        if self.path.suffix.lower() not in LOG_SUFFIXES:
            raise DriverError(f"{self.path}: not a CAN log this driver replays (expected one of {LOG_SUFFIXES})")
        self.config = config
        if decoder is None:
            if not isinstance(config, CanConfig):
                raise TypeError("a configuration other than CanConfig needs its decoder")
            decoder = CanDecoder(config)
        self.decoder: FrameDecoder = decoder
        self._pace = pace
        self._channel = channel
        self.bad_lines: list[str] = []  # the details of the first bad lines or damaged parts
        self.damaged = 0
        try:
            self._frames: Iterator[Any] = self._open_log()
        except (OSError, ValueError) as exc:
            raise DriverError(f"cannot open CAN log {self.path}: {exc}") from exc
        self._lock = threading.Lock()
        self._t0: tuple[float, float] | None = None  # (host monotonic, log time) of the first frame
        self._held: can.Message | None = None  # read, but not yet due at recorded pace
        self.finished = False
        self.skipped_frames = 0
        self.filtered_frames = 0
        self.filtered_kinds: Counter[str] = Counter()  # "standard", "extended", "error" frames filtered
        self._mapped: frozenset[tuple[int, bool]] | None = None
        if mapped_only:
            filters = self.decoder.receive_filters()  # exact identifiers (full masks)
            self._mapped = frozenset((int(f["can_id"]), bool(f["extended"])) for f in filters)

    def _unreadable(self, reason: str, detail: str) -> None:
        """A part of the log that is no frame: counted as a rejection (``bad_line``, ``damaged_log``)."""
        self.decoder.rejections.reject(reason, detail)
        self.damaged += 1
        if len(self.bad_lines) < FIRST_BAD:
            self.bad_lines.append(detail)

    def _next_frame(self) -> can.Message | None:
        """The next frame of this source's channel, or None at the end (or at an unreadable part)."""
        while True:
            try:
                msg = next(self._frames)
            except StopIteration:
                return None
            except OSError as exc:  # the file itself failed (the content's damage is rejected by the reader)
                self._unreadable("damaged_log", f"read failed: {type(exc).__name__}: {exc}")
                return None
            if self._admit(msg):
                return msg

    def _open_log(self) -> Iterator[Any]:
        """The frames of the log (``can.Message``; the batch replay's reader also gives blocks of them)."""
        return read_log(self.path, self._unreadable)

    def _admit(self, msg: can.Message) -> bool:
        """Whether ``msg`` goes to the decoder: frames of other channels and unmapped ids are counted instead."""
        if self._channel is not None and msg.channel is not None and str(msg.channel) != self._channel:
            self.skipped_frames += 1
            return False
        if self._mapped is not None and (msg.arbitration_id, msg.is_extended_id) not in self._mapped:
            self.filtered_frames += 1  # what the kernel filters of a live bus would have dropped
            kind = "error" if msg.is_error_frame else "extended" if msg.is_extended_id else "standard"
            self.filtered_kinds[kind] += 1
            return False
        return True

    def _wait_for(self, msg: can.Message, deadline: float | None) -> bool:
        """Recorded pace: sleep until the frame's time; False when that is after ``deadline``."""
        if self._t0 is None:
            self._t0 = (time.monotonic(), msg.timestamp)
            return True
        due = self._t0[0] + (msg.timestamp - self._t0[1])
        now = time.monotonic()
        if deadline is not None and due > deadline:
            time.sleep(max(0.0, deadline - now))
            return False
        if due > now:
            time.sleep(due - now)
        return True

    def _end(self) -> None:
        if not self.finished:
            self.finished = True
            self.decoder.flush()
            close = getattr(self._frames, "close", None)
            if close is not None:
                close()

    def __iter__(self) -> Iterator[Sample]:
        """Every sample of the log in order; at the end the pending epochs are counted as rejected."""
        out: list[Sample] = []
        while not self.finished:
            out.extend(self.poll(None))
            yield from out
            out.clear()

    def poll(self, timeout: float | None, *, max_frames: int = 2000) -> list[Sample]:
        """The samples of the next frames: up to ``max_frames``, and at recorded pace up to ``timeout`` s.

        Returns an empty list once :attr:`finished`.
        """
        out: list[Sample] = []
        deadline = None if timeout is None else time.monotonic() + timeout
        with self._lock:
            for _ in range(max_frames):
                if self.finished:
                    break
                msg, self._held = (self._held, None) if self._held is not None else (self._next_frame(), None)
                if msg is None:
                    self._end()
                    break
                if self._pace == "recorded" and not self._wait_for(msg, deadline):
                    self._held = msg  # not yet due: the next poll feeds it
                    break
                self.decoder.feed(msg, msg.timestamp, out)
        return out

    def health(self) -> SourceHealth:
        """The decoder's counts plus the replay's progress (``REPLAY``, then ``ENDED``)."""
        with self._lock:
            report = self.decoder.source_health(LinkState.ENDED if self.finished else LinkState.REPLAY)
        detail = dict(report.detail)
        detail["replay"] = {
            "path": str(self.path),
            "pace": self._pace,
            "skipped_frames": self.skipped_frames,
            "filtered_frames": self.filtered_frames,
            "filtered_kinds": dict(sorted(self.filtered_kinds.items())),
            "unreadable": self.damaged,
            "first_unreadable": list(self.bad_lines),
        }
        counts = {**report.counts, "filtered_frames": self.filtered_frames, "unreadable": self.damaged}
        last_error = self.bad_lines[-1] if self.bad_lines else ""  # the latest unreadable part we kept
        return dataclasses.replace(report, opens=1, last_error=last_error, counts=counts, detail=detail)

    def close(self) -> None:
        """Stop reading; the pending epochs are counted as rejected."""
        with self._lock:
            self._end()

    def __enter__(self) -> CanReplay:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
