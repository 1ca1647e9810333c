"""MAVLink packets of the simulated sensors (the project dialect, pinned by import) and the tlog writer.

Per IMU epoch: HIGHRES_IMU (or HIL_SENSOR) with ``fields_updated`` naming the accelerometer (bits 0-2) and gyro
(bits 3-5) axes present, and ANGULAR_ACCELERATION (dialect id 52600, ``flags`` bit 0 over-range), both with
``time_usec`` = the sensor time stamp in us and sensor ``id`` 0. Per GPS fix: GPS_RAW_INT (lat/lon degE7, alt and
alt_ellipsoid mm, vel cm/s, cog cdeg, h_acc/v_acc mm, vel_acc mm/s) or HIL_GPS (vn/ve/vd cm/s). No geoid model is
applied: ``alt`` (MSL in MAVLink) carries the ellipsoidal height, as ``alt_ellipsoid`` does; GPS_RAW_INT has no
vertical velocity (HIL_GPS has one but no accuracies). HIGHRES_IMU and HIL_SENSOR carry no saturation flag: their
values are the sensor's clipped outputs. A dropped triad clears its ``fields_updated`` bits (values 0); an epoch
with both accelerometer and gyro dropped sends no IMU message. With an accelerometer array (GFINS, ``array=``),
each epoch also has an ACCEL_ARRAY (dialect id 52601: the array's values as float32, ``count`` = N, ``id`` 0) from
the IMU component, after the IMU's own messages.

A tlog is, per packet, an 8-byte big-endian time in microseconds (Unix time ``EPOCH_S + time_transmit``) and the
packet's bytes.
"""

from __future__ import annotations

import math
import struct
from pathlib import Path
from typing import BinaryIO, Literal

import numpy as np

from alphanav.drivers.mavlink.generated import alphanav as mavlink

from .accel_array import ArraySimulator, ideal_measurements
from .simulate import SimResult
from .timeline import EPOCH_S, Timed

#: Component ids of the simulated units (MAVLink's MAV_COMP_ID_IMU and MAV_COMP_ID_GPS).
IMU_COMPONENT = mavlink.MAV_COMP_ID_IMU
GPS_COMPONENT = mavlink.MAV_COMP_ID_GPS
_ACCEL_BITS = 0b000111
_GYRO_BITS = 0b111000
_UINT16_UNKNOWN = 65535


class _Capture:
    """The file object pymavlink's MAVLink writes to: keeps the last packet."""

    def __init__(self) -> None:
        self.last = b""

    def write(self, buf: bytes) -> None:
        self.last = bytes(buf)


class MavlinkEncoder:
    """Packs simulation chunks into timed MAVLink 2 packets.

    Parameters
    ----------
    system_id : int
    imu_message : "HIGHRES_IMU" or "HIL_SENSOR"
    gps_message : "GPS_RAW_INT" or "HIL_GPS"
    include_imu : bool
        False: no triad messages (a link that carries the GNSS receiver while the IMU is on CAN; the array's
        ACCEL_ARRAY, when there is one, is still sent).
    array : ArraySimulator, optional
        Also an ACCEL_ARRAY per epoch, measured through this simulator (its error state runs on with each chunk
        encoded: encode the chunks once each, in order).
    """

    def __init__(
        self,
        *,
        system_id: int = 1,
        imu_message: Literal["HIGHRES_IMU", "HIL_SENSOR"] = "HIGHRES_IMU",
        gps_message: Literal["GPS_RAW_INT", "HIL_GPS"] = "GPS_RAW_INT",
        include_imu: bool = True,
        array: ArraySimulator | None = None,
    ) -> None:
        if array is not None and array.array.n > 16:
            raise ValueError(f"ACCEL_ARRAY carries at most 16 accelerometers, not {array.array.n}")
        if imu_message not in ("HIGHRES_IMU", "HIL_SENSOR"):
            raise ValueError(f"imu_message must be HIGHRES_IMU or HIL_SENSOR, got {imu_message!r}")
        if gps_message not in ("GPS_RAW_INT", "HIL_GPS"):
            raise ValueError(f"gps_message must be GPS_RAW_INT or HIL_GPS, got {gps_message!r}")
        self._imu_out = _Capture()
        self._gps_out = _Capture()
        # one sender per component: MAVLink sequence numbers count per sending component
        self._imu = mavlink.MAVLink(self._imu_out, srcSystem=system_id, srcComponent=IMU_COMPONENT)
        self._gps = mavlink.MAVLink(self._gps_out, srcSystem=system_id, srcComponent=GPS_COMPONENT)
        self.imu_message = imu_message
        self.gps_message = gps_message
        self.include_imu = include_imu
        self.array = array

    def _pack(self, sender: mavlink.MAVLink, capture: _Capture, msg: mavlink.MAVLink_message) -> bytes:
        sender.send(msg)
        return capture.last

    def _array_values(self, result: SimResult) -> list[list[float]]:
        """The array's 16 ACCEL_ARRAY values of every epoch (zero-padded), or none without an array."""
        if self.array is None:
            return []
        y, _ = self.array.step(ideal_measurements(result, self.array.array))
        pad = [0.0] * (16 - y.shape[1])
        return [row + pad for row in y.tolist()]

    def _array_packet(self, t_us: int, tx: float, seq: int, f16: list[float]) -> Timed[bytes]:
        """One ACCEL_ARRAY, packed in transmit order (the IMU component's sequence numbers count in it)."""
        assert self.array is not None
        msg = self._imu.accel_array_encode(t_us, f16, self.array.array.n, 0, 0)
        return Timed(tx, (0, seq, 2), self._pack(self._imu, self._imu_out, msg))

    def _array_packets(self, result: SimResult) -> list[Timed[bytes]]:
        """ACCEL_ARRAY of every epoch, alone (no triad messages)."""
        if self.array is None:
            return []
        imu = result.imu
        values = self._array_values(result)
        rows = zip(imu.seq.tolist(), imu.time_us.tolist(), imu.time_transmit.tolist(), values, strict=True)
        return [self._array_packet(t_us, tx, seq, f16) for seq, t_us, tx, f16 in rows]

    def encode(self, result: SimResult) -> list[Timed[bytes]]:
        """All packets of a chunk with their transmit times and ranks."""
        out: list[Timed[bytes]] = []
        if not self.include_imu:
            return self._array_packets(result) + self._gps_packets(result)
        imu = result.imu
        acc, gyr, ang = imu.accel, imu.gyro, imu.angular_accel
        imu_encode = self._imu.highres_imu_encode if self.imu_message == "HIGHRES_IMU" else self._imu.hil_sensor_encode
        array = self._array_values(result)
        rows = zip(
            imu.seq.tolist(),
            imu.time_us.tolist(),
            imu.time_transmit.tolist(),
            acc.measured.tolist(),
            gyr.measured.tolist(),
            ang.measured.tolist(),
            acc.dropped.tolist(),
            gyr.dropped.tolist(),
            ang.dropped.tolist(),
            ang.saturated.tolist(),
            strict=True,
        )
        for i, (seq, t_us, tx, a, w, al, a_drop, w_drop, al_drop, al_sat) in enumerate(rows):
            fields = (0 if a_drop else _ACCEL_BITS) | (0 if w_drop else _GYRO_BITS)
            if fields:
                acc_v = (0.0, 0.0, 0.0) if a_drop else a
                gyr_v = (0.0, 0.0, 0.0) if w_drop else w
                msg: mavlink.MAVLink_message = imu_encode(
                    t_us, acc_v[0], acc_v[1], acc_v[2], gyr_v[0], gyr_v[1], gyr_v[2],
                    0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, fields, 0,
                )  # fmt: skip
                out.append(Timed(tx, (0, seq, 0), self._pack(self._imu, self._imu_out, msg)))
            if not al_drop:
                flags = mavlink.ANGULAR_ACCELERATION_FLAGS_OVERRANGE if al_sat else 0
                msg = self._imu.angular_acceleration_encode(t_us, al[0], al[1], al[2], 0, flags)
                out.append(Timed(tx, (0, seq, 1), self._pack(self._imu, self._imu_out, msg)))
            if array:
                out.append(self._array_packet(t_us, tx, seq, array[i]))
        out.extend(self._gps_packets(result))
        return out

    def _gps_packets(self, result: SimResult) -> list[Timed[bytes]]:
        g, f = result.gps, result.gps.fixes
        out: list[Timed[bytes]] = []
        if not g.time_us.size:
            return out
        lat_e7 = np.rint(np.degrees(f.lat) * 1e7).astype(np.int64).tolist()
        lon_e7 = np.rint(np.degrees(np.angle(np.exp(1j * f.lon))) * 1e7).astype(np.int64).tolist()
        alt_mm = np.rint(f.height * 1e3).astype(np.int64).tolist()
        v_cm = np.rint(f.v_eb_n * 100.0).astype(np.int64).tolist()
        speed = np.hypot(f.v_eb_n[:, 0], f.v_eb_n[:, 1])
        vel_cm = np.minimum(np.rint(speed * 100.0), _UINT16_UNKNOWN - 1).astype(np.int64).tolist()
        course = np.degrees(np.arctan2(f.v_eb_n[:, 1], f.v_eb_n[:, 0])) % 360.0
        cog = np.where(speed > 0.1, np.rint(course * 100.0) % 36000, _UINT16_UNKNOWN).astype(np.int64).tolist()
        h_acc, v_acc, vel_acc = (math.floor(x * 1e3 + 0.5) for x in (f.pos_std_ne, f.pos_std_d, f.vel_std))
        rows = zip(g.seq.tolist(), g.time_us.tolist(), g.time_transmit.tolist(), lat_e7, lon_e7, alt_mm, strict=True)
        for i, (seq, t_us, tx, la, lo, alt) in enumerate(rows):
            msg: mavlink.MAVLink_message
            if self.gps_message == "GPS_RAW_INT":
                msg = self._gps.gps_raw_int_encode(
                    t_us, 3, la, lo, alt, _UINT16_UNKNOWN, _UINT16_UNKNOWN, vel_cm[i], cog[i], g.num_sats,
                    alt, h_acc, v_acc, vel_acc, 0, 0,
                )  # fmt: skip
            else:
                msg = self._gps.hil_gps_encode(
                    t_us,
                    3,
                    la,
                    lo,
                    alt,
                    _UINT16_UNKNOWN,
                    _UINT16_UNKNOWN,
                    vel_cm[i],
                    v_cm[i][0],
                    v_cm[i][1],
                    v_cm[i][2],
                    cog[i],
                    g.num_sats,
                    0,
                    0,
                )
            out.append(Timed(tx, (1, seq, 0), self._pack(self._gps, self._gps_out, msg)))
        return out


class TlogWriter:
    """Writes timed packets as a tlog: ``>Q`` microseconds of Unix time, then the packet."""

    def __init__(self, path: Path, *, epoch_s: float = EPOCH_S) -> None:
        self._file: BinaryIO = open(path, "wb")  # noqa: SIM115 (closed in close())
        self._epoch_us = round(epoch_s * 1e6)

    def write(self, item: Timed[bytes]) -> None:
        self._file.write(struct.pack(">Q", self._epoch_us + round(item.time_s * 1e6)))
        self._file.write(item.item)

    def close(self) -> None:
        self._file.close()
