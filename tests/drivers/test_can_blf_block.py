"""BLF containers as arrays (drivers/can/blf_block.py): the frames and rejections python-can's parse gives, on
plain logs (taken as arrays), mixed ones (error, remote, FD frames, other channels: parsed object by object) and
damaged ones."""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path

import can
import pytest

from alphanav.drivers.can.blf_block import ArrayParser, BlfRows
from alphanav.drivers.can.logfiles import read_blf


def _fields(m: can.Message) -> tuple[object, ...]:
    return (
        m.timestamp,
        m.arbitration_id,
        m.is_extended_id,
        m.is_remote_frame,
        m.is_error_frame,
        m.is_fd,
        m.is_rx,
        m.dlc,
        bytes(m.data),
        m.channel,
        m.bitrate_switch,
        m.error_state_indicator,
    )


def _read(path: Path, parser: type | None) -> tuple[list[tuple[object, ...]], list[tuple[str, str]], int]:
    rejects: list[tuple[str, str]] = []
    frames, rows = [], 0
    for item in read_blf(path, lambda reason, detail: rejects.append((reason, detail)), parser):
        if isinstance(item, BlfRows):
            rows += 1
            frames += [_fields(item.message(k)) for k in range(len(item))]
        else:
            frames.append(_fields(item))
    return frames, rejects, rows


def _write(path: Path, messages: list[can.Message]) -> None:
    writer = can.BLFWriter(str(path))
    for m in messages:
        writer.on_message_received(m)
    writer.stop()


def _plain(n: int, seed: int) -> list[can.Message]:
    rng = random.Random(seed)
    t = 1_700_000_000.0
    out = []
    for k in range(n):
        t += rng.choice([0.0, 1e-4, 3.3e-4, 0.001])
        dlc = rng.choice([8, 8, 8, 0, 3, 5])
        out.append(
            can.Message(
                timestamp=t,
                arbitration_id=rng.choice([0x100, 0x101, 0x7FF, 0x1ABCDE]),
                is_extended_id=k % 17 == 0,
                dlc=dlc,
                data=rng.randbytes(dlc),
                channel=rng.choice([0, 1]),
                is_rx=k % 5 != 0,
            )
        )
    return out


def _mixed(n: int, seed: int) -> list[can.Message]:
    out = _plain(n, seed)
    for k in range(0, n, 97):
        out[k] = can.Message(timestamp=out[k].timestamp, arbitration_id=0x20, is_remote_frame=True, dlc=4)
    for k in range(50, n, 301):
        out[k] = can.Message(timestamp=out[k].timestamp, is_error_frame=True, arbitration_id=0x20000004, dlc=8)
    for k in range(70, n, 401):
        out[k] = can.Message(timestamp=out[k].timestamp, arbitration_id=0x10, is_fd=True, data=bytes(range(12)))
    return out


def _flips(seed: int, count: int) -> Callable[[bytes], bytes]:
    def damage(d: bytes) -> bytes:
        rng = random.Random(seed)
        out = bytearray(d)
        for _ in range(count):
            k = rng.randrange(200, len(out))
            out[k] ^= 1 << rng.randrange(8)
        return bytes(out)

    return damage


CASES: list[tuple[str, Callable[[int, int], list[can.Message]], Callable[[bytes], bytes]]] = [
    ("plain", _plain, lambda d: d),
    ("mixed", _mixed, lambda d: d),
    ("cut short", _plain, lambda d: d[: len(d) * 2 // 3]),
    *[(f"flips {seed}", _plain, _flips(seed, 3)) for seed in range(8)],
    ("mixed, flips", _mixed, _flips(11, 4)),
]


@pytest.mark.parametrize(("name", "make", "damage"), CASES, ids=[c[0] for c in CASES])
def test_arrays_give_python_cans_frames_and_rejections(
    tmp_path: Path, name: str, make: Callable[[int, int], list[can.Message]], damage: Callable[[bytes], bytes]
) -> None:
    path = tmp_path / "x.blf"
    _write(path, make(20000, 3))
    path.write_bytes(damage(path.read_bytes()))
    want, want_rejects, _ = _read(path, None)
    got, got_rejects, rows = _read(path, ArrayParser)
    assert got == want
    assert got_rejects == want_rejects
    if name == "plain":
        assert rows >= 5 and not want_rejects  # every container as arrays
    elif name == "mixed":
        assert rows == 0  # every container holds a frame of another kind
    if not name.startswith("mixed"):
        assert rows > 0
    assert len(want) > 5000
