"""What a replay could not read, and what that means for its exit code.

Every source's log is checked after the replay: the lines or parts that were no record (``bad_line`` and
``damaged_log`` of a CAN log, the resynchronisations of a tlog), the frames the signal map filtered, the tlog's
record time jumps (kept, but shown), and a log from which nothing at all could be read. The exit code of
``alphanav replay``:

- ``0`` (:data:`EXIT_OK`): every record of every log was read, and states were produced;
- ``3`` (:data:`EXIT_DAMAGED`): a log was damaged or truncated (some line or part unreadable), but states were
  produced from the rest;
- ``2`` (:data:`EXIT_UNUSABLE`): nothing usable: a log from which no frame could be read, or no state at all
  (the estimator never aligned); also a usage or configuration error.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from alphanav.drivers.base import SourceHealth

EXIT_OK = 0
EXIT_UNUSABLE = 2
EXIT_DAMAGED = 3


@dataclass
class LogCheck:
    """What one source's log held besides its frames."""

    name: str
    kind: str  # "can" or "mavlink"
    path: Path
    frames: int
    #: Unreadable parts by reason: ``bad_line``, ``damaged_log`` (CAN); ``resyncs`` (tlog stretches skipped).
    unreadable: dict[str, int] = field(default_factory=dict)
    #: The details of the first few unreadable parts (line numbers, byte offsets).
    first: list[str] = field(default_factory=list)
    #: Frames dropped by the signal map's filters (by kind) or for another channel.
    filtered: dict[str, int] = field(default_factory=dict)
    record_time_jumps: int = 0
    skipped_bytes: int = 0
    ignored_messages: dict[str, int] = field(default_factory=dict)

    @property
    def damaged(self) -> bool:
        return any(self.unreadable.values())

    @property
    def empty(self) -> bool:
        """Nothing could be read from this log."""
        return self.frames == 0

    def why_empty(self) -> str:
        """One line naming the file and why nothing could be read from it."""
        if not self.path.exists() or self.path.stat().st_size == 0:
            why = "the file is empty"
        elif self.damaged:
            parts = ", ".join(f"{r} {n}" for r, n in sorted(self.unreadable.items()) if n)
            why = f"no frame could be read ({parts}" + (f"; first: {self.first[0]}" if self.first else "") + ")"
        elif self.kind == "mavlink":
            why = f"no MAVLink frame found ({self.skipped_bytes} bytes of no frame)"
        else:
            why = "no CAN frame in the file"
        return f"{self.path}: {why}"


def check_log(name: str, kind: str, path: Path, health: SourceHealth) -> LogCheck:
    """The :class:`LogCheck` of a replayed source from its driver's ``health()``."""
    check = LogCheck(name=name, kind=kind, path=path, frames=health.frames)
    detail: Mapping[str, Any] = health.detail
    if kind == "can":
        rejections = health.rejected
        check.unreadable = {r: int(rejections[r]) for r in ("bad_line", "damaged_log") if rejections.get(r)}
        replay = detail.get("replay", {})
        check.first = list(replay.get("first_unreadable", []))
        check.filtered = {f"{k} id": int(n) for k, n in replay.get("filtered_kinds", {}).items() if n}
        if replay.get("skipped_frames"):
            check.filtered["other channel"] = int(replay["skipped_frames"])
    else:
        log = detail.get("log", {})
        check.record_time_jumps = int(log.get("record_time_jumps", 0))
        check.skipped_bytes = int(log.get("skipped_bytes", 0))
        if log.get("resyncs"):
            check.unreadable = {"resyncs": int(log["resyncs"])}
        check.ignored_messages = {str(k): int(v) for k, v in detail.get("ignored_messages", {}).items()}
    return check


def source_lines(check: LogCheck) -> list[str]:
    """The summary lines of one log's checks (none when it was read whole with nothing filtered)."""
    lines = []
    if check.damaged:
        parts = ", ".join(f"{r} {n}" for r, n in sorted(check.unreadable.items()))
        if check.skipped_bytes:
            parts += f" ({check.skipped_bytes} bytes skipped)"
        lines.append(f"    unreadable: {parts}" + (f"; first: {'; '.join(check.first)}" if check.first else ""))
    if check.filtered:
        parts = ", ".join(f"{k} {n}" for k, n in sorted(check.filtered.items()))
        lines.append(f"    filtered (not in the signal map or not this channel, not decoded): {parts}")
    if check.record_time_jumps:
        lines.append(
            f"    record_time_jump {check.record_time_jumps}: the log's record time stamps stepped by more than "
            "three days (a clock set while logging); the frames were kept"
        )
    return lines


def no_state_lines(checks: list[LogCheck], *, configured: bool) -> list[str]:
    """Why no state came out: which messages were ignored, and the option that would read them."""
    from alphanav.drivers.mavlink.config import GPS_MESSAGES, IMU_MESSAGES

    lines = ["  no state: the estimator never aligned, because no usable IMU and GPS samples arrived"]
    for check in checks:
        if not check.ignored_messages:
            continue
        named = ", ".join(f"{m} {n}" for m, n in sorted(check.ignored_messages.items(), key=lambda kv: -kv[1]))
        lines.append(f"    {check.name} ignored these message types: {named}")
        for message in sorted(check.ignored_messages):
            where = "gps" if message in GPS_MESSAGES else "imus" if message in IMU_MESSAGES else None
            if where is not None:
                how = "in the configuration's" if configured else "with a --config whose"
                lines.append(f'    {message} is read {how} [[mavlink]] source: {where} = [{{ message = "{message}" }}]')
    return lines


def exit_code(checks: list[LogCheck], states: int) -> int:
    """:data:`EXIT_OK`, :data:`EXIT_DAMAGED` or :data:`EXIT_UNUSABLE` (see the module docstring)."""
    if states == 0 or any(c.empty for c in checks):
        return EXIT_UNUSABLE
    return EXIT_DAMAGED if any(c.damaged for c in checks) else EXIT_OK


def as_json(check: LogCheck) -> dict[str, Any]:
    """The checks of one log for ``--json``."""
    return {
        "path": str(check.path),
        "frames": check.frames,
        "unreadable": check.unreadable,
        "first_unreadable": check.first,
        "filtered": check.filtered,
        "record_time_jumps": check.record_time_jumps,
        "skipped_bytes": check.skipped_bytes,
        "ignored_messages": check.ignored_messages,
    }
