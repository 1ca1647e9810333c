"""The batch tlog path (drivers/mavlink/tlog_batch.py) gives what the per-record path gives: every sample bit for
bit, and the same health (counts, reasons, latest details, senders, log counts), on a clean log and damaged ones;
the ignored messages counted in bulk on the clean stretches."""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from alphanav.drivers.mavlink import MavlinkConfig, MavlinkSource
from alphanav.drivers.mavlink.tlog import STAMP, _frame_length
from alphanav.drivers.mavlink.tlog_batch import BatchTlogLink
from alphanav.tools.daemon.config import sources
from alphanav.tools.replay import default_config
from alphanav.tools.sim.files import write_run
from tests.integration.daemon_helpers import simulator


@pytest.fixture(scope="module")
def tlog(tmp_path_factory: pytest.TempPathFactory) -> Iterator[bytes]:
    out = tmp_path_factory.mktemp("sim")
    write_run(simulator("car-figure8", 3.0, 5), out, formats=("tlog",))
    yield (out / "sim.tlog").read_bytes()


def _records(d: bytes) -> list[tuple[int, int]]:
    """(offset, length) of every record of an undamaged tlog."""
    out, at = [], 0
    while at + STAMP.size < len(d):
        n = STAMP.size + (_frame_length(d, at + STAMP.size) or 0)
        out.append((at, n))
        at += n
    return out


def _msgid(d: bytes, at: int) -> int:
    f = at + STAMP.size
    return d[f + 7] | d[f + 8] << 8 | d[f + 9] << 16


def _drop(k: int) -> Callable[[bytes], bytes]:
    def damage(d: bytes) -> bytes:
        at, n = _records(d)[k]
        return d[:at] + d[at + n :]

    return damage


def _duplicate(k: int) -> Callable[[bytes], bytes]:
    def damage(d: bytes) -> bytes:
        at, n = _records(d)[k]
        return d[: at + n] + d[at : at + n] + d[at + n :]

    return damage


def _swap(k: int) -> Callable[[bytes], bytes]:
    def damage(d: bytes) -> bytes:
        (a, n), (b, m) = _records(d)[k : k + 2]
        return d[:a] + d[b : b + m] + d[a : a + n] + d[b + m :]

    return damage


def _edit_frames(pick: Callable[[int, bytes, int], bool], edit: Callable[[bytearray, int, int], None]) -> Any:
    def damage(d: bytes) -> bytes:
        out = bytearray(d)
        for k, (at, _) in enumerate(_records(d)):
            if pick(k, d, at):
                edit(out, at + STAMP.size, k)
        return bytes(out)

    return damage


def _seq_plus(step: int) -> Callable[[bytearray, int, int], None]:
    def edit(out: bytearray, f: int, k: int) -> None:
        out[f + 4] = (out[f + 4] + step) % 256

    return edit


def _set_byte(offset: int, value: int) -> Callable[[bytearray, int, int], None]:
    def edit(out: bytearray, f: int, k: int) -> None:
        out[f + offset] = value

    return edit


def _flips(seed: int, count: int) -> Callable[[bytes], bytes]:
    def damage(d: bytes) -> bytes:
        rng = random.Random(seed)
        out = bytearray(d)
        for _ in range(count):
            k = rng.randrange(len(out))
            out[k] ^= 1 << rng.randrange(8)
        return bytes(out)

    return damage


def _stamps_ahead(k0: int, days: float) -> Callable[[bytes], bytes]:
    def damage(d: bytes) -> bytes:
        out = bytearray(d)
        for k, (at, _) in enumerate(_records(d)):
            if k >= k0:
                STAMP.pack_into(out, at, STAMP.unpack_from(d, at)[0] + int(days * 86400e6))
        return bytes(out)

    return damage


_GPS = 24  # GPS_RAW_INT


def _mavlink1(d: bytes) -> bytes:
    at, n = _records(d)[1500]
    v1 = bytes([0xFE, 9, 0, 1, 1, 0]) + bytes(9) + b"\x00\x00"  # a HEARTBEAT as MAVLink 1 (its CRC not checked here)
    return d[: at + n] + d[at : at + STAMP.size] + v1 + d[at + n :]


# name, damage (each leaves most IMU messages to be counted in bulk)
CASES: list[tuple[str, Callable[[bytes], bytes]]] = [
    ("clean", lambda d: d),
    ("a record dropped", _drop(2000)),
    (
        "a GPS record dropped",
        lambda d: _drop(next(k for k, (a, _) in enumerate(_records(d)) if _msgid(d, a) == _GPS and k > 900))(d),
    ),
    ("a record twice", _duplicate(2500)),
    ("two records swapped", _swap(3000)),
    ("garbage between records", lambda d: d[:100000] + b"\x00" * 300 + d[100000:]),
    ("garbage with a marker", lambda d: d[:150000] + b"\x00" * 20 + b"\xfd\x05" + b"\x01" * 30 + d[150000:]),
    ("stamps ten days ahead", _stamps_ahead(4000, 10.0)),
    ("the first stamp wrong", lambda d: b"\x00" * 8 + d[8:]),
    (
        "a GPS CRC broken",
        _edit_frames(lambda k, d, a: _msgid(d, a) == _GPS and k in range(2000, 2300), _set_byte(-1, 0)),
    ),
    ("counters of a second sender", _edit_frames(lambda k, d, a: 1000 <= k < 1100 and k % 2 == 0, _seq_plus(100))),
    ("a counter jump", _edit_frames(lambda k, d, a: k >= 3500, _seq_plus(40))),
    ("another system id", _edit_frames(lambda k, d, a: 1200 <= k < 1210, _set_byte(5, 77))),
    ("a signed flag", _edit_frames(lambda k, d, a: k == 1700, _set_byte(2, 1))),
    ("a MAVLink 1 record", _mavlink1),
    ("cut in a record", lambda d: d[: len(d) - 30]),
    ("cut in a stamp", lambda d: d[: _records(d)[-1][0] + 5]),
    *[(f"random flips {seed}", _flips(seed, 6)) for seed in range(6)],
]


def _read(path: Path, cfg: MavlinkConfig, *, batch: bool) -> tuple[list[str], str, MavlinkSource]:
    src = MavlinkSource(cfg, link_opener=BatchTlogLink) if batch else MavlinkSource(cfg)
    samples = []
    while not src.ended:
        samples += src.poll(0.0)
    health = repr(src.health())
    src.close()
    return [repr(s) for s in samples], health, src


def _config(path: Path, *, gps_only: bool, system_id: int | None = None) -> MavlinkConfig:
    loaded = default_config(can=gps_only, mavlink=True)
    cfg = next(i.config for i in sources(loaded) if i.type == "mavlink")
    assert isinstance(cfg, MavlinkConfig)
    link = dataclasses.replace(cfg.link, url=str(path), replay_speed=0.0)
    return dataclasses.replace(cfg, link=link, system_id=system_id)


@pytest.mark.parametrize(("name", "damage"), CASES, ids=[c[0] for c in CASES])
def test_batch_gives_the_per_record_samples_and_health(
    tlog: bytes, tmp_path: Path, name: str, damage: Callable[[bytes], bytes]
) -> None:
    path = tmp_path / "sim.tlog"
    path.write_bytes(damage(tlog))
    cfg = _config(path, gps_only=True)
    samples, health, _ = _read(path, cfg, batch=False)
    b_samples, b_health, src = _read(path, cfg, batch=True)
    assert b_samples == samples
    assert b_health == health
    assert len(samples) >= 10  # the GPS fixes (3 s at 10 Hz), but for what the damage took
    feeder = src.run_feeder
    assert feeder is not None and feeder.bulk > 5000  # most of the IMU messages counted in bulk
    if name == "clean":
        assert "'unsupported_message': 6000" in health
        assert (feeder.bulk, feeder.fed) == (5999, 31)  # a sender's first message starts its counter


@pytest.mark.parametrize("name", ["clean", "counters of a second sender", "random flips 1"])
@pytest.mark.parametrize(("gps_only", "system_id"), [(False, None), (True, 1), (True, 9)])
def test_other_configurations(tlog: bytes, tmp_path: Path, name: str, gps_only: bool, system_id: int | None) -> None:
    """The IMU decoded from the tlog (nothing of it skipped), and a configured sender (another one ignored)."""
    path = tmp_path / "sim.tlog"
    path.write_bytes(dict(CASES)[name](tlog))
    cfg = _config(path, gps_only=gps_only, system_id=system_id)
    samples, health, _ = _read(path, cfg, batch=False)
    assert _read(path, cfg, batch=True)[:2] == (samples, health)
