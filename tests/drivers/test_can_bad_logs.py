"""Hostile CAN logs: every unreadable line or part is a counted rejection and the rest of the log is read.

One table of damaged text lines (inserted into the golden candump log and into its .asc copy) and one of damaged
BLF files; each case states what must be recovered against the undamaged log.
"""

from __future__ import annotations

import json
import random
from collections.abc import Callable
from pathlib import Path
from typing import Any

import can
import pytest

from alphanav.drivers.base import DriverError, SourceHealth
from alphanav.drivers.can import CanConfig, CanReplay
from alphanav.drivers.can.logfiles import read_candump
from tests.drivers.can_golden import EXPECTED, LOG, SOURCE, records

GOLDEN: dict[str, Any] = json.loads(EXPECTED.read_text())
LINES = LOG.read_bytes().splitlines(keepends=True)
AT = 300  # the bad line goes before the golden log's line AT + 1


def _replay(path: Path) -> tuple[list[dict[str, Any]], SourceHealth]:
    with CanReplay(path, CanConfig(source=SOURCE)) as replay:
        got = records(list(replay))
        health = replay.health()
    return got, health


# (name, the bad line's bytes, a word its rejection detail must contain)
BAD_CANDUMP_LINES = [
    ("garbage", b"garbage here\n", "fields"),
    ("comment", b"# a comment\n", "parentheses"),
    ("bad hex id", b"(1700000000.300000) vcan0 ZZZ#0011 R\n", "invalid literal"),
    ("only a time", b"(1700000000.300000)\n", "fields"),
    ("odd data digits", b"(1700000000.300000) vcan0 100#ABC R\n", "non-hexadecimal"),
    ("no parentheses", b"1700000000.3 vcan0 100#00 R\n", "parentheses"),
    ("time not finite", b"(nan) vcan0 100#00 R\n", "not finite"),
    ("no hash", b"(1700000000.300000) vcan0 10000 R\n", "id#data"),
    ("bad direction", b"(1700000000.300000) vcan0 100#00 X\n", "direction"),
    ("invalid UTF-8", b"(1700000000.3) vcan0 100#\xff\xfe\x80 R\n", "not ASCII"),
    ("nine data bytes", b"(1700000000.300000) vcan0 100#000102030405060708 R\n", "9 data bytes"),
]


@pytest.mark.parametrize(("name", "bad", "word"), BAD_CANDUMP_LINES, ids=[c[0] for c in BAD_CANDUMP_LINES])
def test_a_bad_candump_line_is_counted_and_reading_goes_on(tmp_path: Path, name: str, bad: bytes, word: str) -> None:
    path = tmp_path / "bad.log"
    path.write_bytes(b"".join([*LINES[:AT], bad, *LINES[AT:]]))
    got, health = _replay(path)
    assert got == GOLDEN["samples"]  # not a frame lost: the bad line held none
    assert health.rejected == {**GOLDEN["rejections"], "bad_line": 1}
    assert health.frames == GOLDEN["frames"]
    (detail,) = health.detail["replay"]["first_unreadable"]
    assert detail.startswith(f"line {AT + 1}: ") and word in detail


def test_a_frame_line_replaced_by_garbage_loses_only_its_epoch(tmp_path: Path) -> None:
    path = tmp_path / "bad.log"
    path.write_bytes(b"".join([*LINES[:AT], b"\x00\x01garbage\n", *LINES[AT + 1 :]]))
    got, health = _replay(path)
    missing = [r for r in GOLDEN["samples"] if r not in got]
    assert 1 <= len(missing) <= 3  # the frame's epoch: at most the three samples one IMU epoch gives
    assert health.rejected["bad_line"] == 1
    assert health.frames == GOLDEN["frames"] - 1


def test_many_bad_lines_all_counted_the_first_few_named(tmp_path: Path) -> None:
    path = tmp_path / "bad.log"
    body = [line for k, line in enumerate(LINES) for line in ((b"junk\n", line) if k % 100 == 0 else (line,))]
    path.write_bytes(b"".join(body))
    got, health = _replay(path)
    junk = (len(LINES) + 99) // 100
    assert got == GOLDEN["samples"]
    assert health.rejected["bad_line"] == junk > 5
    assert health.detail["replay"]["unreadable"] == junk
    named = health.detail["replay"]["first_unreadable"]
    assert [d.split(":")[0] for d in named] == [f"line {1 + 101 * k}" for k in range(5)]


def test_the_hand_reader_reads_what_python_can_reads() -> None:
    mine = list(read_candump(LOG, lambda reason, detail: pytest.fail(detail)))
    with can.LogReader(LOG) as reader:
        theirs = list(reader)
    assert len(mine) == len(theirs) == GOLDEN["frames"]
    for a, b in zip(mine, theirs, strict=True):
        assert a.equals(b, timestamp_delta=0.0), (a, b)
        assert (a.channel, a.is_rx) == (b.channel, b.is_rx)


def test_an_error_frame_keeps_its_class_and_data(tmp_path: Path) -> None:
    path = tmp_path / "err.log"
    path.write_text("(1.0) can0 20000004#0004000000000000\n")
    (msg,) = read_candump(path, lambda reason, detail: pytest.fail(detail))
    assert msg.is_error_frame and msg.arbitration_id == 0x4 and bytes(msg.data) == bytes([0, 4, 0, 0, 0, 0, 0, 0])


def _asc(tmp_path: Path) -> Path:
    path = tmp_path / "golden.asc"
    with can.LogReader(LOG) as reader, can.Logger(path) as writer:
        for msg in reader:
            writer.on_message_received(msg)
    return path


BAD_ASC_LINES = [
    ("id ZZZ", b"0.300000 1  ZZZ             Rx   d 2 00 11\n", "invalid literal"),
    ("invalid UTF-8", b"0.300000 1  100 Rx d 1 \xff\n", "not ASCII"),
    ("no data", b"0.300000 1  100             Rx   d 8\n", "0 data bytes for a length of 8"),
]


@pytest.mark.parametrize(("name", "bad", "word"), BAD_ASC_LINES, ids=[c[0] for c in BAD_ASC_LINES])
def test_a_bad_asc_line_is_counted_and_reading_goes_on(tmp_path: Path, name: str, bad: bytes, word: str) -> None:
    lines = _asc(tmp_path).read_bytes().splitlines(keepends=True)
    at = len(lines) // 2
    path = tmp_path / "bad.asc"
    path.write_bytes(b"".join([*lines[:at], bad, *lines[at:]]))
    got, health = _replay(path)
    assert got == GOLDEN["samples"]
    assert health.rejected == {**GOLDEN["rejections"], "bad_line": 1}
    (detail,) = health.detail["replay"]["first_unreadable"]
    assert detail.startswith(f"line {at + 1}: ") and word in detail


def _blf(tmp_path: Path) -> bytes:
    """The golden log as a BLF of many small compressed containers."""
    path = tmp_path / "golden.blf"
    with can.LogReader(LOG) as reader, can.BLFWriter(path, max_container_size=4096) as writer:
        for msg in reader:
            writer.on_message_received(msg)
    return path.read_bytes()


def _flip(at: float) -> Callable[[bytes], bytes]:
    def damage(data: bytes) -> bytes:
        k = int(len(data) * at)
        return data[:k] + bytes([data[k] ^ 0xFF]) + data[k + 1 :]

    return damage


# (name, damage, the smallest share of the golden samples that must be recovered)
BAD_BLF = [
    ("cut at 60 %", lambda d: d[: int(len(d) * 0.6)], 0.5),
    ("cut inside the last container", lambda d: d[:-20], 0.9),
    ("a byte flipped at 30 %", _flip(0.3), 0.75),
    ("a byte flipped at 70 %", _flip(0.7), 0.75),
    (
        "16 random bytes at 50 %",
        lambda d: d[: len(d) // 2] + random.Random(1).randbytes(16) + d[len(d) // 2 + 16 :],
        0.75,
    ),
]


@pytest.mark.parametrize(("name", "damage", "share"), BAD_BLF, ids=[c[0] for c in BAD_BLF])
def test_a_damaged_blf_replays_its_readable_part(
    tmp_path: Path, name: str, damage: Callable[[bytes], bytes], share: float
) -> None:
    path = tmp_path / "bad.blf"
    path.write_bytes(damage(_blf(tmp_path)))
    got, health = _replay(path)
    recovered = sum(r in GOLDEN["samples"] for r in got)
    assert recovered >= share * len(GOLDEN["samples"])
    assert health.rejected["damaged_log"] >= 1
    assert all("byte" in d or "end of file" in d for d in health.detail["replay"]["first_unreadable"])


@pytest.mark.parametrize("content", [b"", b"LOGG" + bytes(96), random.Random(2).randbytes(100)])
def test_a_blf_without_a_header_cannot_be_opened(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "bad.blf"
    path.write_bytes(content)
    if content.startswith(b"LOGG"):  # a header with nothing after it: opened, no frame, nothing unreadable
        got, health = _replay(path)
        assert got == [] and health.frames == 0
        return
    with pytest.raises(DriverError, match="not a BLF file"):
        CanReplay(path, CanConfig(source=SOURCE))


@pytest.mark.parametrize("suffix", [".log", ".asc"])
def test_random_bytes_as_a_text_log_are_all_bad_lines(tmp_path: Path, suffix: str) -> None:
    path = tmp_path / f"random{suffix}"
    path.write_bytes(random.Random(3).randbytes(4000))
    got, health = _replay(path)
    assert got == [] and health.frames == 0
    if suffix == ".log":  # the ASC reader skips what does not look like a frame line, as python-can does
        assert health.rejected["bad_line"] >= 10
