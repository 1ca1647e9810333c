"""The CAN FD variant: one 48-byte IMU_EPOCH_FD frame per IMU epoch, through ALPHANAV_FD_SIGNALS."""

from __future__ import annotations

import time
import uuid

import can

from alphanav.drivers.can import ALPHANAV_FD_SIGNALS, BusConfig, CanConfig, CanDecoder, CanSource, load_dbc
from alphanav.drivers.can.config import DEFAULT_DBC
from alphanav.estimator.samples import Sample
from tests.drivers.can_frames import imu_epoch, imu_epoch_fd

VALUES = {"alpha": (12.5, -0.75, 300.0), "f": (0.25, -9.80665, 1.5), "omega": (-1.0, 0.5, 0.004)}


def _decode(cfg: CanConfig, frames: list[can.Message]) -> tuple[CanDecoder, list[Sample]]:
    dec = CanDecoder(cfg)
    return dec, dec.decode((m, 3.0) for m in frames)


def test_one_fd_frame_gives_the_samples_of_the_six_classic_frames() -> None:
    _, classic = _decode(CanConfig(source="s"), imu_epoch(9, 77_000, **VALUES) + imu_epoch(10, 78_000, **VALUES))
    fd_frames = [imu_epoch_fd(9, 77_000, **VALUES), imu_epoch_fd(10, 78_000, **VALUES)]  # type: ignore[arg-type]
    dec, fd = _decode(CanConfig(source="s", signals=ALPHANAV_FD_SIGNALS), fd_frames)
    assert len(fd) == 6
    assert fd == classic  # same signals, scales and ranges: bit-identical samples
    assert dec.rejections.snapshot() == {}
    assert (dec.parts_received, dec.parts_used) == (6, 6)  # each frame feeds three groups


def test_a_triad_status_rejects_only_its_own_triad() -> None:
    frames = [imu_epoch_fd(1, 1000, status=(0, 0, 0x01))]
    dec, out = _decode(CanConfig(source="s", signals=ALPHANAV_FD_SIGNALS), frames)
    assert [type(s).__name__ for s in out] == ["AngularAcceleration", "SpecificForce"]
    assert dec.rejections.snapshot() == {"bad_status": 1}
    assert dec.rejections.last_detail["bad_status"] == "IMU_EPOCH_FD: status 0x01"


def test_fd_and_classic_flags_are_checked() -> None:
    fd = imu_epoch_fd(1, 1000)
    as_classic = can.Message(arbitration_id=fd.arbitration_id, is_extended_id=False, is_fd=False, data=fd.data,
                             check=False)  # fmt: skip
    dec, out = _decode(CanConfig(source="s", signals=ALPHANAV_FD_SIGNALS), [as_classic])
    assert out == [] and dec.rejections.snapshot() == {"fd_mismatch": 1}
    assert dec.parts_discarded == 3


def test_fd_frames_on_a_live_fd_bus() -> None:
    channel = f"fd-{uuid.uuid4().hex[:8]}"
    cfg = CanConfig(
        source="s", signals=ALPHANAV_FD_SIGNALS, bus=BusConfig(interface="virtual", channel=channel, fd=True)
    )
    with can.Bus(interface="virtual", channel=channel, ignore_config=True, fd=True) as sender, CanSource(cfg) as src:
        for k in range(5):
            sender.send(imu_epoch_fd(k, 1000 * k))
        got: list[Sample] = []
        end = time.monotonic() + 5.0
        while len(got) < 15 and time.monotonic() < end:
            got.extend(src.poll(0.05))
        assert [s.seq for s in got] == [k for k in range(5) for _ in range(3)]
        assert src.health().rejected == {}


def test_a_value_out_of_range_rejects_only_the_triad_it_belongs_to() -> None:
    db = load_dbc(DEFAULT_DBC)
    db.get_message_by_name("IMU_EPOCH_FD").get_signal_by_name("SpecForceX").maximum = 160.0  # a user's range
    dec = CanDecoder(CanConfig(source="s", signals=ALPHANAV_FD_SIGNALS), database=db)
    out = dec.decode([(imu_epoch_fd(1, 1000, f=(165.0, 0.0, -9.8)), 3.0)])
    assert [type(s).__name__ for s in out] == ["AngularAcceleration", "AngularRate"]
    assert dec.rejections.snapshot() == {"out_of_range": 1}
    assert dec.rejections.last_detail["out_of_range"].startswith("IMU_EPOCH_FD: SpecForceX = 165")
    assert (dec.parts_received, dec.parts_used, dec.parts_discarded) == (3, 2, 1)


def test_a_shared_signal_out_of_range_rejects_every_triad() -> None:
    db = load_dbc(DEFAULT_DBC)
    db.get_message_by_name("IMU_EPOCH_FD").get_signal_by_name("TimeStamp").maximum = 500.0  # us
    dec = CanDecoder(CanConfig(source="s", signals=ALPHANAV_FD_SIGNALS), database=db)
    assert dec.decode([(imu_epoch_fd(1, 1000), 3.0)]) == []
    assert dec.rejections.snapshot() == {"out_of_range": 3} and dec.parts_discarded == 3


def test_an_internal_error_on_an_fd_frame_discards_all_its_parts() -> None:
    dec = CanDecoder(CanConfig(source="s", signals=ALPHANAV_FD_SIGNALS))
    broken = imu_epoch_fd(1, 1000)
    broken.data = None  # type: ignore[assignment]  # not a frame any interface delivers
    assert dec.decode([(broken, 3.0)]) == []
    assert dec.rejections.snapshot() == {"internal_error": 1}
    assert (dec.parts_received, dec.parts_used, dec.parts_discarded, dec.parts_pending) == (3, 0, 3, 0)
