"""Replay: the golden candump log decodes to its committed samples exactly; .asc and .blf copies and the live
path give the same samples."""

from __future__ import annotations

import json
import time
import uuid
from dataclasses import replace
from pathlib import Path
from typing import Any

import can
import pytest

from alphanav.drivers.base import DriverError
from alphanav.drivers.can import ALPHANAV_SIGNALS, BusConfig, CanConfig, CanReplay, CanSource
from alphanav.estimator.samples import Sample
from tests.drivers.can_frames import ScheduledSender, imu_epoch
from tests.drivers.can_golden import EXPECTED, LOG, SOURCE, records, without_receive_time

GOLDEN: dict[str, Any] = json.loads(EXPECTED.read_text())


def test_golden_log_decodes_to_the_committed_samples_exactly() -> None:
    with CanReplay(LOG, CanConfig(source=SOURCE)) as replay:
        got = records(list(replay))
        health = replay.health()
    assert len(got) == len(GOLDEN["samples"]) > 600
    assert got == GOLDEN["samples"]
    assert health.frames == GOLDEN["frames"]
    assert health.rejected == GOLDEN["rejections"]
    lost = {kind: g["lost_epochs"] for kind, g in health.detail["groups"].items()}  # type: ignore[attr-defined]
    assert lost == GOLDEN["lost_epochs"]
    assert health.finished


def _convert(tmp_path: Path, suffix: str) -> Path:
    target = tmp_path / f"golden{suffix}"
    with can.LogReader(LOG) as reader, can.Logger(target) as writer:
        for msg in reader:
            writer.on_message_received(msg)
    return target


@pytest.mark.parametrize("suffix", [".asc", ".blf"])
def test_asc_and_blf_copies_replay_to_the_same_samples(tmp_path: Path, suffix: str) -> None:
    path = _convert(tmp_path, suffix)
    with CanReplay(path, CanConfig(source=SOURCE)) as replay:
        got = records(list(replay))
        health = replay.health()
    assert got == GOLDEN["samples"]  # receive times too: the golden times survive both formats exactly
    assert health.rejected == GOLDEN["rejections"]


def test_the_live_path_gives_the_same_samples_as_the_replay() -> None:
    channel = f"golden-{uuid.uuid4().hex[:8]}"
    cfg = CanConfig(source=SOURCE, bus=BusConfig(interface="virtual", channel=channel, kernel_filters=False))
    got: list[Sample] = []
    # the log's own spacing, not the sending thread's: a preempted sender cannot split an epoch
    with ScheduledSender(channel) as sender, CanSource(cfg) as src, can.LogReader(LOG) as reader:
        sender.send_log(list(reader))
        end = time.monotonic() + 10.0
        while len(got) < len(GOLDEN["samples"]) and time.monotonic() < end:
            got.extend(src.poll(0.05))
        src.close()
        health = src.health()
    assert without_receive_time(records(got)) == without_receive_time(GOLDEN["samples"])
    assert health.rejected == GOLDEN["rejections"]


def test_recorded_pace_keeps_the_recorded_intervals(tmp_path: Path) -> None:
    lines = LOG.read_text().splitlines()
    short = tmp_path / "short.log"
    short.write_text("\n".join(lines[:60]) + "\n")  # 10 epochs: 90 ms of log time
    fast = list(CanReplay(short, CanConfig(source=SOURCE)))
    t0 = time.monotonic()
    with CanReplay(short, CanConfig(source=SOURCE), pace="recorded") as paced:
        first = paced.poll(0.03)  # only what is due within 30 ms
        rest: list[Sample] = []
        while not paced.finished:
            rest.extend(paced.poll(1.0))
    elapsed = time.monotonic() - t0
    assert first + rest == fast
    assert 0 < len(first) < len(fast)
    assert elapsed >= 0.09


def test_channel_selection_skips_other_channels(tmp_path: Path) -> None:
    mixed = tmp_path / "mixed.log"
    text = LOG.read_text()
    mixed.write_text(text + text.replace(" vcan0 ", " can1 "))
    with CanReplay(mixed, CanConfig(source=SOURCE), channel="vcan0") as replay:
        got = records(list(replay))
        assert replay.health().detail["replay"]["skipped_frames"] == GOLDEN["frames"]  # type: ignore[index]
    assert got == GOLDEN["samples"]


def test_unreadable_logs(tmp_path: Path) -> None:
    with pytest.raises(DriverError, match="not a CAN log"):
        CanReplay(tmp_path / "x.csv", CanConfig())
    with pytest.raises(DriverError, match="cannot open CAN log"):
        CanReplay(tmp_path / "missing.log", CanConfig())
    with pytest.raises(DriverError, match="not a BLF file"):
        (tmp_path / "empty.blf").write_bytes(b"")
        CanReplay(tmp_path / "empty.blf", CanConfig())


def test_bad_pace_is_a_configuration_error() -> None:
    with pytest.raises(ValueError, match="pace"):
        CanReplay(LOG, replace(CanConfig()), pace="slow")


def test_mapped_only_skips_what_kernel_filters_would_drop(tmp_path: Path) -> None:
    from alphanav.drivers.can import SignalMap

    path = tmp_path / "mixed.log"
    gyro_only = CanConfig(source="t", signals=SignalMap(angular_rate=ALPHANAV_SIGNALS.angular_rate))
    with can.CanutilsLogWriter(path, channel="can0") as w:
        for m in imu_epoch(1, 1000, timestamp=1.0):
            w.on_message_received(m)
    plain = CanReplay(path, gyro_only)
    assert len(list(plain)) == 1 and plain.health().rejected == {"unknown_id": 4}
    filtered = CanReplay(path, gyro_only, mapped_only=True)
    assert len(list(filtered)) == 1
    assert filtered.health().rejected == {}
    assert filtered.health().counts["filtered_frames"] == 4
