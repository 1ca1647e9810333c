"""Test helpers: a pymavlink sender of the project dialect, and hand-made frames for the malformed cases."""

from __future__ import annotations

import struct
from typing import Any

from alphanav.drivers.mavlink.dialect import MESSAGES, mavlink, new_mavlink
from alphanav.drivers.mavlink.framing import x25_crc

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


class Sender:
    """Packs messages with pymavlink's own MAVLink object (sequence counting, MAVLink 2, optional signing).

    ``send(name, *fields)`` returns the frame bytes and keeps them in :attr:`frames`; ``sink`` (a callable)
    gets every frame too (a socket's ``send``, a tlog writer).
    """

    def __init__(
        self,
        system_id: int = 1,
        component_id: int = 1,
        *,
        key: bytes | None = None,
        link_id: int = 0,
        sign_timestamp: int | None = None,
        sink: Any = None,
    ) -> None:
        self.frames: list[bytes] = []
        self.sink = sink
        self.mav = new_mavlink(self, system_id=system_id, component_id=component_id)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.link_id = link_id
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = sign_timestamp if sign_timestamp is not None else 1_000_000_000_000

    def write(self, data: bytes) -> None:
        frame = bytes(data)
        self.frames.append(frame)
        if self.sink is not None:
            self.sink(frame)

    def send(self, name: str, *fields: Any, **kw: Any) -> bytes:
        """Send message ``name`` (e.g. ``"highres_imu"``) with its fields in declaration order."""
        getattr(self.mav, f"{name}_send")(*fields, **kw)
        return self.frames[-1]

    # the messages the driver decodes, with plausible defaults --------------------------------------

    def highres_imu(
        self,
        time_usec: int,
        acc: tuple[float, float, float] = (0.1, -0.2, -9.81),
        gyro: tuple[float, float, float] = (0.01, -0.02, 0.03),
        fields_updated: int = 0x3F,
        imu_id: int = 0,
        message: str = "highres_imu",
    ) -> bytes:
        """HIGHRES_IMU (or, with ``message="hil_sensor"``, HIL_SENSOR: the same fields)."""
        return self.send(
            message, time_usec, *acc, *gyro, 0.2, 0.0, 0.4, 1013.0, 0.0, 10.0, 25.0, fields_updated, imu_id
        )

    def hil_sensor(self, time_usec: int, **kw: Any) -> bytes:
        return self.highres_imu(time_usec, message="hil_sensor", **kw)

    def scaled_imu(self, which: str, time_boot_ms: int, acc_mg: tuple[int, ...], gyro_mrad: tuple[int, ...]) -> bytes:
        return self.send(which, time_boot_ms, *acc_mg, *gyro_mrad, 0, 0, 0, 2500)

    def raw_imu(self, time_usec: int, acc: tuple[int, ...], gyro: tuple[int, ...], imu_id: int = 0) -> bytes:
        return self.send("raw_imu", time_usec, *acc, *gyro, 0, 0, 0, imu_id, 2500)

    def angular_acceleration(
        self, time_usec: int, alpha: tuple[float, float, float] = (1.5, -2.5, 0.25), sensor_id: int = 0, flags: int = 0
    ) -> bytes:
        return self.send("angular_acceleration", time_usec, *alpha, sensor_id, flags)

    def gps_raw_int(self, time_usec: int, **kw: Any) -> bytes:
        f = dict(
            fix_type=3,
            lat=473977420,
            lon=85455940,
            alt=488_000,
            eph=120,
            epv=200,
            vel=250,
            cog=9000,
            satellites_visible=12,
            alt_ellipsoid=535_500,
            h_acc=1500,
            v_acc=2500,
            vel_acc=300,
            hdg_acc=0,
            yaw=0,
        )
        f.update(kw)
        return self.send("gps_raw_int", time_usec, *f.values())

    def hil_gps(self, time_usec: int, **kw: Any) -> bytes:
        f = dict(
            fix_type=3,
            lat=473977420,
            lon=85455940,
            alt=488_000,
            eph=120,
            epv=200,
            vel=250,
            vn=150,
            ve=-200,
            vd=30,
            cog=9000,
            satellites_visible=10,
            id=0,
            yaw=0,
        )
        f.update(kw)
        return self.send("hil_gps", time_usec, *f.values())

    def gps_input(self, time_usec: int, **kw: Any) -> bytes:
        f = dict(
            gps_id=0,
            ignore_flags=0,
            time_week_ms=0,
            time_week=0,
            fix_type=3,
            lat=473977420,
            lon=85455940,
            alt=488.0,
            hdop=1.2,
            vdop=2.0,
            vn=1.5,
            ve=-2.0,
            vd=0.3,
            speed_accuracy=0.3,
            horiz_accuracy=1.5,
            vert_accuracy=2.5,
            satellites_visible=11,
            yaw=0,
        )
        f.update(kw)
        return self.send("gps_input", time_usec, *f.values())

    def global_position_int(self, time_boot_ms: int, **kw: Any) -> bytes:
        f = dict(lat=473977420, lon=85455940, alt=488_000, relative_alt=10_000, vx=150, vy=-200, vz=30, hdg=9000)
        f.update(kw)
        return self.send("global_position_int", time_boot_ms, *f.values())

    def heartbeat(self) -> bytes:
        return self.send("heartbeat", mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0, 0, 4)


def frame_v2(
    msgid: int, payload: bytes, *, seq: int = 0, sysid: int = 1, compid: int = 1, crc_extra: int | None = None
) -> bytes:
    """A MAVLink 2 frame with any message id and payload, with a correct CRC for ``crc_extra``.

    ``crc_extra`` defaults to the dialect's for ``msgid`` (0 for an id the dialect lacks).
    """
    if crc_extra is None:
        crc_extra = MESSAGES[msgid].crc_extra if msgid in MESSAGES else 0
    header = struct.pack("<BBBBBBB", 0xFD, len(payload), 0, 0, seq, sysid, compid) + msgid.to_bytes(3, "little")
    crc = x25_crc(bytes((crc_extra,)), x25_crc(header[1:] + payload))
    return header + payload + struct.pack("<H", crc)


def packed_payload(name: str, **fields: Any) -> bytes:
    """The full (untruncated) payload of message ``name`` with the given fields, others zero."""
    info = MESSAGES[next(i for i, m in MESSAGES.items() if m.name == name)]
    values = [0] * len(info.index)
    for field, value in fields.items():
        values[info.index[field]] = value
    return info.unpacker.pack(*values)
