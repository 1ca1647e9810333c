"""Hostile tlogs: stamps that jump are a clock step (frames kept, ``record_time_jumps``), damage is resynchronised."""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path

import pytest

from alphanav.drivers.mavlink import LinkConfig, MavlinkConfig, MavlinkSource, TlogReader, TlogWriter
from tests.drivers.mavlink.mavsend import Sender

T0 = 1_700_000_000.0
N = 200
DAYS = 24 * 3600.0


def _write(path: Path, stamp: Callable[[int], float]) -> list[bytes]:
    s = Sender()
    frames = [s.angular_acceleration(1_000_000 + 10_000 * k) for k in range(N)]
    with TlogWriter(path) as w:
        for k, f in enumerate(frames):
            w.write(f, stamp(k))
    return frames


# (name, record k's stamp, the jumps expected)
STAMPS = [
    ("steady", lambda k: T0 + 0.01 * k, 0),
    ("a step of ten days forward", lambda k: T0 + 0.01 * k + (10 * DAYS if k >= 100 else 0.0), 1),
    ("a step of ten days back", lambda k: T0 + 0.01 * k - (10 * DAYS if k >= 100 else 0.0), 1),
    ("two steps", lambda k: T0 + 0.01 * k + 10 * DAYS * (k >= 50) + 40 * DAYS * (k >= 150), 2),
    ("the first record's stamp wrong", lambda k: T0 + 0.01 * k if k else 5.0, 1),
]


@pytest.mark.parametrize(("name", "stamp", "jumps"), STAMPS, ids=[c[0] for c in STAMPS])
def test_a_stamp_jump_keeps_every_frame(tmp_path: Path, name: str, stamp: Callable[[int], float], jumps: int) -> None:
    path = tmp_path / "jump.tlog"
    frames = _write(path, stamp)
    with TlogReader(path) as r:
        records = r.read(10 * N)
        assert (r.records, r.resyncs, r.record_time_jumps) == (N, 0, jumps)
    assert [f for f, _ in records] == frames
    assert [t for _, t in records] == pytest.approx([stamp(k) for k in range(N)], abs=1e-6)


def test_a_jump_is_not_rejected_by_the_source(tmp_path: Path) -> None:
    path = tmp_path / "jump.tlog"
    _write(path, STAMPS[1][1])
    cfg = MavlinkConfig(link=LinkConfig(url=str(path)), imus=(), gps=())
    with MavlinkSource(cfg) as src:
        samples = []
        while not src.ended:
            samples += src.poll(0.0)
        health = src.health()
    assert len(samples) == N
    assert health.rejected_total == 0
    assert health.detail["log"] == {"records": N, "resyncs": 0, "skipped_bytes": 0, "record_time_jumps": 1}


def _garbage_stamp(data: bytes, record_len: int) -> bytes:
    """Record 60's stamp replaced by random bytes: a lone bad stamp (the next record follows the old time)."""
    at = 60 * record_len
    return data[:at] + random.Random(4).randbytes(8) + data[at + 8 :]


def test_a_lone_bad_stamp_is_damage_not_a_jump(tmp_path: Path) -> None:
    path = tmp_path / "bad.tlog"
    frames = _write(path, lambda k: T0 + 0.01 * k)
    path.write_bytes(_garbage_stamp(path.read_bytes(), 8 + len(frames[0])))
    with TlogReader(path) as r:
        records = r.read(10 * N)
        assert r.record_time_jumps == 0 and r.resyncs == 1
    assert [f for f, _ in records if f in frames] == frames[:60] + frames[61:]
