"""DroneCAN frames of the simulated sensors: what a drone's CAN bus carries, serialized by the ``dronecan`` library.

Each IMU epoch is one ``uavcan.equipment.ahrs.RawIMU`` from the IMU node (gyro and accelerometer: the measured
values as ``*_latest``, the values times the epoch interval as ``*_integral`` over ``integration_interval``) and
one ``alphanav.ins.AngularAccelerationTriad`` (alphanav's vendor message), both stamped with the sensor time in
microseconds plus :data:`NODE_CLOCK_OFFSET_US`. A dropped or saturated triad leaves its message out (RawIMU has
no status field: a gyro or accelerometer that drops or saturates drops the RawIMU). Each GPS fix is one
``uavcan.equipment.gnss.Fix2`` from the GNSS node (3D fix, the receiver's standard deviations as the covariance's
diagonal), followed, with ``auxiliary``, by one ``uavcan.equipment.gnss.Auxiliary`` (the satellites; DOPs NaN,
"unknown" in its DSDL: the simulator models none), as GNSS modules send it. Every node sends a NodeStatus once a
second. ``include_imu=False`` leaves the IMU node out (the daemon's ``dronecan-gps`` demo: its IMU is on the bus
as alphanav.dbc frames). Frames are the library's (``Transfer.to_frames``),
timestamped ``epoch_s + time_transmit`` as the DBC frames of :mod:`.can_out`, extended identifiers, priority 16.

The library serializes through bit strings (a fraction of a millisecond per message): a minute at 1 kHz takes a
minute or more.
"""

from __future__ import annotations

from typing import Any

import can
import numpy as np

from .simulate import SimResult
from .timeline import EPOCH_S, Timed

#: Node ids of the simulated IMU and GNSS receiver.
IMU_NODE = 20
GNSS_NODE = 30
PRIORITY = 16
#: The nodes' clocks run this far ahead of the simulation's sensor time, us: they booted 1 s before the run (and
#: a uavcan.Timestamp of 0 means "unknown", which epoch 0 at sensor time 0 would otherwise send).
NODE_CLOCK_OFFSET_US = 1_000_000


def _library() -> Any:
    from alphanav.drivers.dronecan import load_types

    load_types()  # the library's DSDL with alphanav's vendor namespace
    import dronecan

    return dronecan


class DroneCanEncoder:
    """Encodes simulation chunks into timed DroneCAN frames; keeps the transfer ids across chunks."""

    def __init__(
        self,
        *,
        channel: str = "can0",
        epoch_s: float = EPOCH_S,
        rate_hz: float = 1000.0,
        include_imu: bool = True,
        auxiliary: bool = False,
    ) -> None:
        self.lib = _library()
        self.channel = channel
        self.epoch_s = epoch_s
        self.include_imu = include_imu
        self.auxiliary = auxiliary
        self._tids: dict[tuple[int, str], int] = {}
        self._next_status = {IMU_NODE: 0.0, GNSS_NODE: 0.0}
        self._triad = self.lib.TYPENAMES["alphanav.ins.AngularAccelerationTriad"]

    def _frames(self, msg: Any, node: int, t: float, rank: tuple[int, ...]) -> list[Timed[can.Message]]:
        key = (node, msg._type.full_name)
        tid = self._tids.get(key, 0)
        self._tids[key] = (tid + 1) % 32
        transfer = self.lib.transport.Transfer(
            transfer_id=tid, source_node_id=node, payload=msg, transfer_priority=PRIORITY
        )
        return [
            Timed(
                t,
                (*rank, k),
                can.Message(
                    timestamp=self.epoch_s + t,
                    arbitration_id=f.message_id,
                    is_extended_id=True,
                    data=bytes(f.bytes),
                    channel=self.channel,
                ),
            )
            for k, f in enumerate(transfer.to_frames())
        ]

    def _status(self, node: int, t: float, out: list[Timed[can.Message]]) -> None:
        while self._next_status[node] <= t:
            ts = self._next_status[node]
            msg = self.lib.uavcan.protocol.NodeStatus(uptime_sec=int(ts), health=0, mode=0)
            out += self._frames(msg, node, ts, (2, node, int(ts)))
            self._next_status[node] = ts + 1.0

    def encode(self, result: SimResult) -> list[Timed[can.Message]]:
        """All frames of a chunk, each with its transmit time and a rank for equal times."""
        lib = self.lib
        out: list[Timed[can.Message]] = []
        if not self.include_imu:
            return self._gps(result)
        imu = result.imu
        dt = 1.0 / result.config.rate_hz
        gyro, accel, alpha = imu.gyro, imu.accel, imu.angular_accel
        bad_imu = (gyro.dropped | gyro.saturated | accel.dropped | accel.saturated).tolist()
        bad_alpha = (alpha.dropped | alpha.saturated).tolist()
        w, f, a = gyro.measured.tolist(), accel.measured.tolist(), alpha.measured.tolist()
        for i, (seq, usec, t) in enumerate(
            zip(imu.seq.tolist(), imu.time_us.tolist(), imu.time_transmit.tolist(), strict=True)
        ):
            self._status(IMU_NODE, t, out)
            if not bad_imu[i]:
                raw = lib.uavcan.equipment.ahrs.RawIMU(
                    integration_interval=dt,
                    rate_gyro_latest=w[i],
                    rate_gyro_integral=[v * dt for v in w[i]],
                    accelerometer_latest=f[i],
                    accelerometer_integral=[v * dt for v in f[i]],
                )
                raw.timestamp.usec = usec + NODE_CLOCK_OFFSET_US
                out += self._frames(raw, IMU_NODE, t, (0, seq, 0))
            if not bad_alpha[i]:
                tri = self._triad(version=1, angular_acceleration=a[i])
                tri.timestamp.usec = usec + NODE_CLOCK_OFFSET_US
                out += self._frames(tri, IMU_NODE, t, (0, seq, 1))
        out += self._gps(result)
        return out

    def _gps(self, result: SimResult) -> list[Timed[can.Message]]:
        g, fx = result.gps, result.gps.fixes
        out: list[Timed[can.Message]] = []
        if not g.time_us.size:
            return out
        pos_ne, pos_d, vel = float(fx.pos_std_ne), float(fx.pos_std_d), float(fx.vel_std)
        cov = [pos_ne**2, pos_ne**2, pos_d**2, vel**2, vel**2, vel**2]
        lon = np.angle(np.exp(1j * fx.lon))
        rows = zip(
            g.seq.tolist(), g.time_us.tolist(), g.time_transmit.tolist(), fx.lat.tolist(), lon.tolist(),
            fx.height.tolist(), fx.v_eb_n.tolist(), strict=True,
        )  # fmt: skip
        for seq, usec, t, lat, lo, h, v in rows:
            self._status(GNSS_NODE, t, out)
            msg = self.lib.uavcan.equipment.gnss.Fix2(
                latitude_deg_1e8=round(np.degrees(lat) * 1e8),
                longitude_deg_1e8=round(np.degrees(lo) * 1e8),
                height_ellipsoid_mm=round(h * 1000.0),
                height_msl_mm=round(h * 1000.0),
                ned_velocity=v,
                sats_used=g.num_sats,
                status=3,
                mode=0,
                covariance=cov,
            )
            msg.timestamp.usec = usec + NODE_CLOCK_OFFSET_US
            out += self._frames(msg, GNSS_NODE, t, (1, seq, 0))
            if self.auxiliary:
                nan = float("nan")
                aux = self.lib.uavcan.equipment.gnss.Auxiliary(
                    gdop=nan, pdop=nan, hdop=nan, vdop=nan, tdop=nan, ndop=nan, edop=nan,
                    sats_visible=g.num_sats, sats_used=g.num_sats,
                )  # fmt: skip
                out += self._frames(aux, GNSS_NODE, t, (1, seq, 1))
        return out
