"""Frames for the CAN driver tests, encoded through cantools from known values (independent of the decoder)."""

from __future__ import annotations

import time
from collections.abc import Mapping

import can
import cantools.database.can as cdb

from alphanav.drivers.can.config import DEFAULT_DBC
from alphanav.drivers.can.decoder import load_dbc

DB: cdb.Database = load_dbc(DEFAULT_DBC)

#: The six IMU messages of one epoch in the order the reference sensor sends them, with their value signals.
IMU_MESSAGES = (
    ("ANG_ACCEL_XY", ("AngAccelX", "AngAccelY")),
    ("ANG_ACCEL_Z", ("AngAccelZ",)),
    ("ACCEL_XY", ("SpecForceX", "SpecForceY")),
    ("ACCEL_Z", ("SpecForceZ",)),
    ("GYRO_XY", ("AngRateX", "AngRateY")),
    ("GYRO_Z", ("AngRateZ",)),
)


def frame(name: str, values: Mapping[str, float], *, timestamp: float = 0.0, db: cdb.Database = DB) -> can.Message:
    """One frame of message ``name`` with ``values`` (physical), encoded by cantools (strict: in range)."""
    m = db.get_message_by_name(name)
    return can.Message(
        timestamp=timestamp,
        arbitration_id=m.frame_id,
        is_extended_id=m.is_extended_frame,
        is_fd=m.is_fd,
        data=m.encode(dict(values)),
    )


def imu_epoch(
    counter: int,
    time_us: int,
    *,
    alpha: tuple[float, float, float] = (0.1, -0.2, 0.3),
    f: tuple[float, float, float] = (0.05, -0.1, -9.8),
    omega: tuple[float, float, float] = (0.01, 0.02, -0.03),
    status: int = 0,
    timestamp: float = 0.0,
) -> list[can.Message]:
    """The six frames of one IMU epoch."""
    triads = {"AngAccel": alpha, "SpecForce": f, "AngRate": omega}
    out = []
    for name, signals in IMU_MESSAGES:
        values: dict[str, float] = {"Counter": counter % 256}
        for s in signals:
            values[s] = triads[s[:-1]]["XYZ".index(s[-1])]
        if name.endswith("_XY"):
            values["Status"] = status
        else:
            values["TimeStamp"] = time_us % 2**32
        out.append(frame(name, values, timestamp=timestamp))
    return out


def gps_fix(
    counter: int,
    time_us: int,
    *,
    lat_deg: float = 32.1,
    lon_deg: float = 34.8,
    height: float = 50.0,
    hacc: float = 1.5,
    vacc: float = 3.0,
    sacc: float = 0.2,
    vel: tuple[float, float, float] = (1.0, -2.0, 0.1),
    vel_valid: int = 1,
    fix_type: int = 3,
    num_sats: int = 12,
    timestamp: float = 0.0,
) -> list[can.Message]:
    """The five frames of one GPS fix."""
    c = counter % 256
    return [
        frame(
            "GPS_TIME",
            {"Counter": c, "TimeStamp": time_us % 2**32, "FixType": fix_type, "NumSats": num_sats},
            timestamp=timestamp,
        ),
        frame("GPS_LAT", {"Counter": c, "Latitude": lat_deg, "HorizAcc": hacc}, timestamp=timestamp),
        frame("GPS_LON", {"Counter": c, "Longitude": lon_deg, "VertAcc": vacc}, timestamp=timestamp),
        frame("GPS_ALT", {"Counter": c, "Height": height, "SpeedAcc": sacc}, timestamp=timestamp),
        frame(
            "GPS_VEL",
            {"Counter": c, "VelN": vel[0], "VelE": vel[1], "VelD": vel[2], "VelValid": vel_valid},
            timestamp=timestamp,
        ),
    ]


def imu_epoch_fd(
    counter: int,
    time_us: int,
    *,
    alpha: tuple[float, float, float] = (0.1, -0.2, 0.3),
    f: tuple[float, float, float] = (0.05, -0.1, -9.8),
    omega: tuple[float, float, float] = (0.01, 0.02, -0.03),
    status: tuple[int, int, int] = (0, 0, 0),
    timestamp: float = 0.0,
) -> can.Message:
    """One IMU epoch as the single CAN FD frame IMU_EPOCH_FD."""
    values: dict[str, float] = {"Counter": counter % 256, "TimeStamp": time_us % 2**32}
    for prefix, v in (("AngAccel", alpha), ("SpecForce", f), ("AngRate", omega)):
        values.update({f"{prefix}{axis}": v[i] for i, axis in enumerate("XYZ")})
    values.update(zip(("StatusAngAccel", "StatusAccel", "StatusGyro"), status, strict=True))
    return frame("IMU_EPOCH_FD", values, timestamp=timestamp)


class ScheduledSender:
    """A sender on python-can's virtual bus that stamps frames on a schedule, not when its thread gets to send them.

    The virtual bus normally stamps a frame with the wall clock at ``send()``; a sending thread preempted for more
    than ``epoch_timeout_s`` (50 ms) between two frames of one epoch (a loaded machine) then makes the decoder
    rightly reject the epoch as incomplete, and the test's outcome depends on scheduling. Here frame k is stamped
    ``min(wall0 + k * spacing_s, now)``, ``wall0`` the wall clock at the first send: never in the future, and any
    two frames of a test's few hundred within ``k * spacing_s`` (tens of milliseconds at most) of each other
    whatever the thread did, so no epoch is split (a real bus's stamps are the hardware's, as these).
    ``send_log`` replays recorded frames at their recorded spacing, ending at the wall clock of the call (within
    the source's plausibility window).
    """

    def __init__(self, channel: str, spacing_s: float = 1e-4) -> None:
        self.bus = can.Bus(interface="virtual", channel=channel, ignore_config=True, preserve_timestamps=True)
        self._spacing_s = spacing_s
        self._next: float | None = None

    def send(self, msg: can.Message) -> None:
        now = time.time()
        if self._next is None:
            self._next = now
        msg.timestamp = min(self._next, now)
        self._next += self._spacing_s
        self.bus.send(msg)

    def send_log(self, frames: list[can.Message]) -> None:
        last = frames[-1].timestamp
        now = time.time()
        for msg in frames:
            msg.timestamp = now - (last - msg.timestamp)
            self.bus.send(msg)

    def shutdown(self) -> None:
        self.bus.shutdown()

    def __enter__(self) -> ScheduledSender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()
