"""tlog records: read back what was written, resynchronise after damage, replay at the recorded pace."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from alphanav.drivers.base import DriverError, LinkState
from alphanav.drivers.mavlink import LinkConfig, MavlinkConfig, MavlinkSource, TlogReader, TlogWriter
from alphanav.drivers.mavlink.links import TlogLink
from tests.drivers.mavlink.mavsend import Sender

T0 = 1_700_000_000.0


def _record(path: Path, n: int, *, dt: float = 0.01) -> list[bytes]:
    s = Sender()
    frames = [s.angular_acceleration(1_000_000 + 10_000 * k) for k in range(n)]
    with TlogWriter(path) as w:
        for k, f in enumerate(frames):
            w.write(f, T0 + dt * k)
    return frames


def test_records_read_back_with_their_time_stamps(tmp_path: Path) -> None:
    path = tmp_path / "a.tlog"
    frames = _record(path, 50)
    with TlogReader(path) as r:
        records = r.read(1000)
        assert r.ended and r.records == 50 and r.resyncs == 0
    assert [f for f, _ in records] == frames
    assert [t for _, t in records] == pytest.approx([T0 + 0.01 * k for k in range(50)], abs=1e-6)


def test_a_file_larger_than_the_read_buffer_streams(tmp_path: Path) -> None:
    path = tmp_path / "big.tlog"
    frames = _record(path, 5000)  # 5000 * 38 bytes > the 64 KiB read size
    with TlogReader(path) as r:
        got = []
        while not r.ended:
            got += [f for f, _ in r.read(333)]
    assert got == frames


def test_damage_is_handed_on_as_garbage_and_the_rest_recovered(tmp_path: Path) -> None:
    path = tmp_path / "damaged.tlog"
    frames = _record(path, 20)
    data = bytearray(path.read_bytes())
    record_len = 8 + len(frames[0])
    data[5 * record_len + 8] = 0x00  # record 5 no longer starts with a frame
    del data[12 * record_len + 3 : 12 * record_len + 20]  # record 12 loses part of its stamp and frame
    path.write_bytes(bytes(data) + b"\x01\x02\x03")  # and a cut-off tail
    cfg = MavlinkConfig(link=LinkConfig(url=str(path)), imus=(), gps=())
    with MavlinkSource(cfg) as src:
        samples = []
        while not src.ended:
            samples += src.poll(0.0)
        health = src.health()
    got = {round(s.time_sensor, 6) for s in samples}
    expected = {round(1.0 + 0.01 * k, 6) for k in range(20)} - {1.05, 1.12}
    assert got == expected
    assert health.rejected_total >= 2
    assert health.link is LinkState.ENDED


def test_replay_at_the_recorded_pace_waits_for_each_record(tmp_path: Path) -> None:
    path = tmp_path / "paced.tlog"
    _record(path, 5, dt=0.5)
    now = [100.0]
    sleeps: list[float] = []

    def sleep(dt: float) -> None:
        sleeps.append(dt)
        now[0] += dt

    link = TlogLink(LinkConfig(url=str(path), replay_speed=2.0), clock=lambda: now[0], sleep=sleep)
    got = []
    while not link.ended:
        got += link.read(10.0)
    link.close()
    assert len(got) == 5
    assert now[0] == pytest.approx(101.0)  # 2 s of recording at twice the pace
    assert sum(sleeps) == pytest.approx(1.0)


def test_replay_at_pace_returns_when_the_timeout_passes_first(tmp_path: Path) -> None:
    path = tmp_path / "slow.tlog"
    _record(path, 2, dt=10.0)
    now = [0.0]

    def sleep(dt: float) -> None:
        now[0] += dt

    link = TlogLink(LinkConfig(url=str(path), replay_speed=1.0), clock=lambda: now[0], sleep=sleep)
    assert len(link.read(0.1)) == 1
    assert link.read(0.1) == [] and now[0] == pytest.approx(0.1)
    link.close()


def test_missing_file_is_a_driver_error(tmp_path: Path) -> None:
    with pytest.raises(DriverError, match="cannot open tlog"):
        TlogReader(tmp_path / "none.tlog")


def test_writer_uses_pymavlinks_big_endian_microsecond_stamp(tmp_path: Path) -> None:
    path = tmp_path / "w.tlog"
    with TlogWriter(path) as w:
        w.write(b"\xfd\x00", 1.5)
    assert path.read_bytes() == struct.pack(">Q", 1_500_000) + b"\xfd\x00"
