"""DroneCAN over CAN FD: the ``dronecan`` library's CAN FD frames (``Transfer(canfd=True)``: up to 64 bytes, padding,
no tail array optimization) decode to the samples the classic frames give, as the library's own receive path
decodes them; a lost or foreign frame is one counted incomplete transfer. (The payload decoders without tail array
optimization are checked against the library's in test_dronecan_compiled.py.)"""

from __future__ import annotations

import dataclasses
import time
import uuid
from typing import Any

import can
import dronecan

from alphanav.drivers.dronecan import DroneCanConfig, DroneCanDecoder
from alphanav.estimator.samples import Sample
from tests.drivers.dronecan.peer import fix2, frames_of, node_status, raw_imu, triad


def _fd_frames(msg: Any, *, node_id: int, transfer_id: int) -> list[can.Message]:
    transfer = dronecan.transport.Transfer(
        transfer_id=transfer_id % 32, source_node_id=node_id, payload=msg, transfer_priority=16, canfd=True
    )
    return [
        can.Message(arbitration_id=f.message_id, data=bytes(f.bytes), is_extended_id=True, is_fd=True)
        for f in transfer.to_frames()
    ]


def _messages() -> list[Any]:
    cov36 = [0.01 * (i + 1) if i % 7 == 0 else 0.0 for i in range(36)]  # the full 6x6, its diagonal positive
    return [
        node_status(uptime_sec=5, health=0, mode=0),
        fix2(
            timestamp_usec=2_000_000,
            latitude_deg_1e8=3_277_670_000,
            longitude_deg_1e8=3_502_310_000,
            height_ellipsoid_mm=200_000,
            ned_velocity=[3.0, -1.5, 0.25],
            status=3,
            sats_used=14,
            covariance=cov36,
        ),
        fix2(
            timestamp_usec=2_100_000,
            latitude_deg_1e8=3_277_670_100,
            longitude_deg_1e8=3_502_310_050,
            height_ellipsoid_mm=200_010,
            ned_velocity=[3.0, -1.5, 0.25],
            status=3,
            sats_used=14,
            covariance=[1.0, 1.0, 4.0, 0.25, 0.25, 0.25],
        ),
        raw_imu(
            timestamp_usec=2_001_000,
            integration_interval=0.001,
            rate_gyro_latest=[0.1, -0.2, 0.3],
            rate_gyro_integral=[1e-4, -2e-4, 3e-4],
            accelerometer_latest=[0.5, 0.0, -9.8],
            accelerometer_integral=[5e-4, 0.0, -9.8e-3],
            covariance=[1e-4] * 6,
        ),
        triad(timestamp_usec=2_001_000, angular_acceleration=[12.0, -3.5, 0.25], covariance=[0.01, 0.02, 0.03]),
    ]


def _decode(frames: list[can.Message]) -> tuple[DroneCanDecoder, list[Sample]]:
    dec = DroneCanDecoder(DroneCanConfig(source="t", time_policy="sensor"))
    out: list[Sample] = []
    for i, f in enumerate(frames):
        dec.feed(f, 0.001 * i, out)
    return dec, out


def test_fd_frames_decode_to_the_classic_samples_and_the_library_agrees() -> None:
    classic: list[can.Message] = []
    fd: list[can.Message] = []
    for k, msg in enumerate(_messages()):
        classic += frames_of(msg, node_id=30, transfer_id=k)
        fd += _fd_frames(msg, node_id=30, transfer_id=k)
    assert len(fd) < len(classic) and {len(f.data) for f in fd} - {8} and max(len(f.data) for f in fd) == 64
    dec_c, from_classic = _decode(classic)
    dec_fd, from_fd = _decode(fd)
    assert len(from_fd) == 5  # two fixes, a rate and a specific force, an angular acceleration

    def key(s: Sample) -> Any:
        return dataclasses.replace(s, time_receive=0.0)  # type: ignore[type-var]

    assert [key(s) for s in from_fd] == [key(s) for s in from_classic]
    health = dec_fd.health()
    assert health["rejected"] == 0 and health["transfers"] == health["transfers_fd"] == 5
    assert health["frames_consumed"] == len(fd) and dec_c.health()["transfers_fd"] == 0
    # the library's own receive path on the CAN FD frames: the same values
    manager = dronecan.transport.TransferManager()
    lib = []
    for f in fd:
        done = manager.receive_frame(dronecan.transport.Frame(f.arbitration_id, bytes(f.data), canfd=True))
        if done is not None:
            t = dronecan.transport.Transfer()
            t.from_frames(done)
            lib.append(t.payload)
    assert [round(float(p.latitude_deg_1e8)) for p in lib if hasattr(p, "latitude_deg_1e8")] == [
        3_277_670_000,
        3_277_670_100,
    ]
    assert len(lib[1].covariance) == 36  # no tail array optimization: the length field came through


def test_a_lost_or_classic_frame_inside_an_fd_transfer_is_one_incomplete_transfer() -> None:
    big = _messages()[1]  # the Fix2 with 36 covariance elements: more than one CAN FD frame
    frames = _fd_frames(big, node_id=30, transfer_id=3)
    assert len(frames) >= 2
    dec, out = _decode([frames[0], *frames[2:]] if len(frames) > 2 else [frames[0]])
    dec.flush()
    assert out == [] and dec.rejections.counts["incomplete_transfer"] == 1
    classic_last = can.Message(arbitration_id=frames[-1].arbitration_id, data=frames[-1].data[-8:], is_extended_id=True)
    dec, out = _decode([*frames[:-1], classic_last])
    dec.flush()
    assert out == [] and dec.rejections.counts["incomplete_transfer"] == 1
    assert dec.frames == dec.frames_consumed + dec.frames_discarded + dec.frames_ignored + dec.frames_pending


def test_a_live_fd_bus_reads_the_library_fd_frames() -> None:
    from alphanav.drivers.can.config import BusConfig
    from alphanav.drivers.dronecan import open_source

    channel = f"dronecan-fd-{uuid.uuid4().hex[:8]}"
    cfg = DroneCanConfig(
        source="fd", bus=BusConfig(interface="virtual", channel=channel, fd=True), time_policy="sensor"
    )
    frames = [f for k, m in enumerate(_messages()) for f in _fd_frames(m, node_id=30, transfer_id=k)]
    tx = can.Bus(interface="virtual", channel=channel, ignore_config=True, fd=True)
    try:
        with open_source(cfg) as src:  # open: a virtual bus delivers only to the buses open when a frame is sent
            for f in frames:
                tx.send(f)
            out: list[Sample] = []
            end = time.monotonic() + 20.0  # only a hang guard
            while src.health().frames < len(frames) and time.monotonic() < end:
                out.extend(src.poll(0.05))
            health = src.health()
    finally:
        tx.shutdown()
    assert health.frames == len(frames) and health.rejected_total == 0
    assert len(out) == 5 and health.detail["transfers_fd"] == 5
