"""Writes the CAN golden files: a candump log of known values and the samples they must decode to.

    /work/venv/bin/python -m tests.drivers.make_can_golden    (from the repository root)

The log is 2 s of alphanav's reference frames at 100 Hz (IMU) and 10 Hz (GPS), with the counter wrapping, plus
known faults: a lost epoch, a missing frame, a duplicate, a remote frame, an unknown id, a short frame, a bad
status, a GPS fix without velocity and one without a fix. The expected samples are computed here from the
values as cantools decodes the encoded frames, and the map's unit rules (deg -> rad), not by the driver: the
golden test then compares the driver's output with them exactly. Regenerate only when the wire format changes.
"""

from __future__ import annotations

import json
import math
from typing import Any

import can
import numpy as np

from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.can_frames import DB, gps_fix, imu_epoch
from tests.drivers.can_golden import DATA, EXPECTED, LOG, SOURCE, sample_record

T0 = 1_700_000_000.0  # log time of the first frame, s
FIRST_COUNTER = 200  # the 8-bit counter wraps after 56 epochs
N_EPOCHS = 200
LOST_EPOCH = 40  # never sent: one sequence gap per triad
MISSING_ACCEL_Z = 70  # ACCEL_Z not sent: specific force of this epoch incomplete
DUPLICATE_GYRO_Z = 90  # GYRO_Z sent twice
SHORT_ANG_ACCEL_Z = 110  # ANG_ACCEL_Z with 7 bytes: bad length, then the epoch is incomplete
BAD_STATUS_GYRO = 130  # GYRO_XY status 0x01 (over-range): the gyro epoch is rejected
NO_VEL_FIX = 4  # GPS fix without velocity
NO_FIX = 7  # GPS fix type 0: rejected
DEG = math.pi / 180.0


def _decoded(msg: can.Message) -> dict[str, Any]:
    return DB.decode_message(msg.arbitration_id, msg.data, decode_choices=False)


def _log_time(k_epoch: int, k_frame: int) -> float:
    """Epochs 10 ms apart, their frames 100 us apart; as the candump log reader will parse it."""
    return float(f"{T0 + 0.01 * k_epoch + 0.0001 * k_frame:.6f}")


def build() -> tuple[list[can.Message], list[Sample], dict[str, int]]:
    """The frames of the log, the samples they decode to, the rejections they cause."""
    rng = np.random.default_rng(20260512)
    frames: list[can.Message] = []
    samples: list[Sample] = []

    in_epoch = [0, 0]  # epoch, frames so far in it

    def emit(msgs: list[can.Message]) -> float:
        for m in msgs:
            m.timestamp = _log_time(in_epoch[0], in_epoch[1])
            in_epoch[1] += 1
            frames.append(m)
        return frames[-1].timestamp

    for k in range(N_EPOCHS):
        in_epoch[:] = [k, 0]
        counter = (FIRST_COUNTER + k) % 256
        seq = FIRST_COUNTER + k
        t_us = 5_000_000 + 10_000 * k
        alpha = tuple(float(v) for v in rng.uniform(-50.0, 50.0, 3))
        f = tuple(float(v) for v in rng.uniform(-20.0, 20.0, 3))
        omega = tuple(float(v) for v in rng.uniform(-3.0, 3.0, 3))
        if k == LOST_EPOCH:
            continue
        msgs = imu_epoch(counter, t_us, alpha=alpha, f=f, omega=omega)  # type: ignore[arg-type]
        by = {DB.get_message_by_frame_id(m.arbitration_id).name: m for m in msgs}
        if k == BAD_STATUS_GYRO:
            by["GYRO_XY"] = imu_epoch(counter, t_us, alpha=alpha, f=f, omega=omega, status=1)[4]  # type: ignore[arg-type]
        order = list(by.values())
        if k == MISSING_ACCEL_Z:
            order.remove(by["ACCEL_Z"])
        if k == DUPLICATE_GYRO_Z:
            order.append(imu_epoch(counter, t_us, alpha=alpha, f=f, omega=omega)[5])  # type: ignore[arg-type]
        if k == SHORT_ANG_ACCEL_Z:
            short = by["ANG_ACCEL_Z"]
            order[order.index(short)] = can.Message(
                arbitration_id=short.arbitration_id, is_extended_id=False, data=short.data[:7]
            )
        t_rx = emit(order)
        t_s = t_us * 1e-6
        t_first: dict[str, float] = {}  # the first frame of each message completes its half of the epoch
        for m in order:
            t_first.setdefault(DB.get_message_by_frame_id(m.arbitration_id).name, m.timestamp)
        for cls, xy, z, sx, sy, sz, ok in (
            (AngularAcceleration, "ANG_ACCEL_XY", "ANG_ACCEL_Z", "AngAccelX", "AngAccelY", "AngAccelZ",
             k != SHORT_ANG_ACCEL_Z),
            (SpecificForce, "ACCEL_XY", "ACCEL_Z", "SpecForceX", "SpecForceY", "SpecForceZ", k != MISSING_ACCEL_Z),
            (AngularRate, "GYRO_XY", "GYRO_Z", "AngRateX", "AngRateY", "AngRateZ", k != BAD_STATUS_GYRO),
        ):  # fmt: skip
            if not ok:
                continue
            vxy, vz = _decoded(by[xy]), _decoded(by[z])
            t_done = max(t_first[xy], t_first[z])  # the epoch completes on its later half
            samples.append(cls(t_s, (vxy[sx], vxy[sy], vz[sz]), t_s, t_done, SOURCE, seq))
        if k % 10 == 5:  # a GPS fix at 10 Hz, after the IMU epoch of the same time
            n = k // 10
            lat, lon = 32.0 + 0.001 * n, 34.75 + 0.002 * n
            vel_valid = 0 if n == NO_VEL_FIX else 1
            fix_type = 0 if n == NO_FIX else 3 + n % 4
            msgs = gps_fix(
                n + 250,
                t_us,
                lat_deg=lat,
                lon_deg=lon,
                height=80.0 + n,
                hacc=1.2,
                vacc=2.5,
                sacc=0.15,
                vel=(5.0, -1.5 + 0.1 * n, 0.25),
                vel_valid=vel_valid,
                fix_type=fix_type,
                num_sats=9 + n % 5,
            )
            t_rx = emit(msgs)
            if fix_type < 3:
                continue
            d = {}
            for m in msgs:
                d.update(_decoded(m))
            samples.append(GpsFix(
                time=t_s, lat=d["Latitude"] * DEG, lon=d["Longitude"] * DEG, height=d["Height"],
                pos_std_ne=d["HorizAcc"], pos_std_d=d["VertAcc"],
                v_eb_n=(d["VelN"], d["VelE"], d["VelD"]) if vel_valid else None,
                vel_std=d["SpeedAcc"] if vel_valid else None,
                fix_type=d["FixType"], num_sats=d["NumSats"], lever_arm_b=(0.0, 0.0, 0.0),
                time_sensor=t_s, time_receive=t_rx, source=SOURCE, seq=n + 250,
            ))  # fmt: skip
        if k == 20:
            emit([can.Message(arbitration_id=0x104, is_extended_id=False, is_remote_frame=True, dlc=8)])
        if k == 30:
            emit([can.Message(arbitration_id=0x555, is_extended_id=False, data=b"\x01\x02")])
    rejections = {
        "sequence_gap": 3,
        "incomplete_epoch": 2,
        "duplicate": 1,
        "remote_frame": 1,
        "unknown_id": 1,
        "bad_length": 1,
        "bad_status": 1,
        "no_fix": 1,
    }
    return frames, samples, rejections


def main() -> None:
    frames, samples, rejections = build()
    DATA.mkdir(exist_ok=True)
    with can.CanutilsLogWriter(LOG, channel="vcan0") as writer:
        for m in frames:
            writer.on_message_received(m)
    EXPECTED.write_text(
        json.dumps(
            {
                "log": LOG.name,
                "source": SOURCE,
                "frames": len(frames),
                "rejections": dict(sorted(rejections.items())),
                "lost_epochs": {"angular_acceleration": 1, "specific_force": 1, "angular_rate": 1, "gps": 0},
                "samples": [sample_record(s) for s in samples],
            },
            indent=1,
        )
        + "\n"
    )
    print(f"wrote {LOG} ({len(frames)} frames) and {EXPECTED} ({len(samples)} samples)")


if __name__ == "__main__":
    main()
