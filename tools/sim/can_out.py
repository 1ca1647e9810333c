"""CAN frames of the simulated sensors, encoded through the project's DBC file, and their log files.

One IMU epoch is six frames (ANG_ACCEL_XY, ANG_ACCEL_Z, ACCEL_XY, ACCEL_Z, GYRO_XY, GYRO_Z) with the epoch
counter modulo 256 and the sensor time stamp in microseconds (modulo 2^32) in the Z frames; a dropped triad
loses its two frames. A GPS fix is five frames (GPS_TIME, GPS_LAT, GPS_LON, GPS_ALT, GPS_VEL) with its own
counter. With an accelerometer array (GFINS, ``array=``), each epoch also has the array's ACCEL_ARRAY_HDR frame
(counter, time stamp, status, layout version 1) and its channel frames ACCEL_ARRAY_01_02 ... (two accelerometers
each, in the array's order), on the IMU's counter and clock. Values beyond a signal's range are clipped to it
(what saturation looks like on the wire) and set Status bit 0 of the triad (of the array's header), as does a
triad that saturated in the sensor. Frame timestamps are ``EPOCH_S + time_transmit``.

The log writers are python-can's (candump ``.log``, Vector ``.asc``, ``.blf``). python-can's ``ASCWriter``
writes the wall-clock date into the file's first line and the start in local time; :class:`ReproducibleASCWriter`
writes the fixed epoch in UTC in both places instead. ``BLFWriter`` stores in its header only the first and
last message timestamps (python-can 4.6), which are fixed here, so ``.blf`` files are reproducible as they are.
"""

from __future__ import annotations

from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

import can
import cantools
import numpy as np

from .accel_array import ArraySimulator, ideal_measurements
from .simulate import SimResult
from .timeline import EPOCH_S, Timed

#: The DBC shipped with the CAN driver.
DBC_PATH = Path(str(resources.files("alphanav.drivers.can") / "alphanav.dbc"))

#: IMU frames per triad: (XY message, Z message, signal prefix), in transmit order.
_TRIADS = (
    ("angular_accel", "ANG_ACCEL_XY", "ANG_ACCEL_Z", "AngAccel"),
    ("accel", "ACCEL_XY", "ACCEL_Z", "SpecForce"),
    ("gyro", "GYRO_XY", "GYRO_Z", "AngRate"),
)
_STATUS_OVERRANGE = 0x01


class CanEncoder:
    """Encodes simulation chunks into timed ``can.Message`` objects through a DBC.

    Parameters
    ----------
    dbc_path : Path
        The DBC (the project's by default).
    channel : str
        Channel name put on every frame (``.asc``/``.blf`` number it from its trailing digits + 1).
    epoch_s : float
        Unix time of the simulation's t = 0 in the frame timestamps.
    include_gps : bool
        Also the GPS frames (False: the IMU only, for a bus whose GPS goes over MAVLink, as the demo's).
    array : ArraySimulator, optional
        Also the accelerometer array's frames, measured through this simulator (its error state runs on with
        each chunk encoded, so encode the chunks once each, in order).
    include_triads : bool
        The triads' frames (False: a gyro-free unit that sends only its array).
    """

    def __init__(
        self,
        dbc_path: Path = DBC_PATH,
        *,
        channel: str = "can0",
        epoch_s: float = EPOCH_S,
        include_gps: bool = True,
        array: ArraySimulator | None = None,
        include_triads: bool = True,
    ) -> None:
        db = cantools.database.load_file(str(dbc_path))
        if not isinstance(db, cantools.database.can.Database):
            raise ValueError(f"{dbc_path} is not a CAN database")
        self.db = db
        self.channel = channel
        self.epoch_s = epoch_s
        self.include_gps = include_gps
        self.array = array
        self.include_triads = include_triads
        if array is not None and array.array.n > 12:
            raise ValueError(f"the shipped array layout carries at most 12 channels, not {array.array.n}")
        self._msgs = {m.name: m for m in self.db.messages}
        # signal ranges, for clipping before encoding
        self._limits = {
            (m.name, s.name): (float(s.minimum), float(s.maximum))
            for m in self.db.messages
            for s in m.signals
            if s.minimum is not None and s.maximum is not None
        }

    def _clip(self, message: str, signal: str, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values clipped to the signal's range, and whether each was clipped."""
        lo, hi = self._limits[(message, signal)]
        clipped = np.clip(values, lo, hi)
        return clipped, clipped != values

    def _frame(self, name: str, signals: dict[str, Any], time_s: float) -> can.Message:
        return can.Message(
            timestamp=self.epoch_s + time_s,
            arbitration_id=self._msgs[name].frame_id,
            is_extended_id=False,
            dlc=8,
            data=self._msgs[name].encode(signals, strict=False),
            channel=self.channel,
        )

    def encode(self, result: SimResult) -> list[Timed[can.Message]]:
        """All frames of a chunk (IMU and GPS), each with its transmit time and a rank for equal times."""
        out: list[Timed[can.Message]] = []
        imu = result.imu
        counters = (imu.seq % 256).tolist()
        stamps = (imu.time_us % 2**32).tolist()
        tx = imu.time_transmit.tolist()
        seqs = imu.seq.tolist()
        for ti, (key, xy_name, z_name, prefix) in enumerate(_TRIADS if self.include_triads else ()):
            triad = getattr(imu, key)
            x, cx = self._clip(xy_name, prefix + "X", triad.measured[:, 0])
            y, cy = self._clip(xy_name, prefix + "Y", triad.measured[:, 1])
            z, cz = self._clip(z_name, prefix + "Z", triad.measured[:, 2])
            status = np.where(triad.saturated | cx | cy | cz, _STATUS_OVERRANGE, 0).tolist()
            keep = (~triad.dropped).tolist()
            for i, (xi, yi, zi) in enumerate(zip(x.tolist(), y.tolist(), z.tolist(), strict=True)):
                if not keep[i]:
                    continue
                c = counters[i]
                xy = {"Counter": c, prefix + "X": xi, prefix + "Y": yi, "Status": status[i]}
                zz = {"Counter": c, prefix + "Z": zi, "TimeStamp": stamps[i]}
                out.append(Timed(tx[i], (0, seqs[i], 2 * ti), self._frame(xy_name, xy, tx[i])))
                out.append(Timed(tx[i], (0, seqs[i], 2 * ti + 1), self._frame(z_name, zz, tx[i])))
        if self.array is not None:
            out.extend(self._array(result, self.array, counters, stamps, tx, seqs))
        if self.include_gps:
            out.extend(self._gps(result))
        return out

    def _array(
        self, result: SimResult, asim: ArraySimulator, counters: list, stamps: list, tx: list, seqs: list
    ) -> list[Timed[can.Message]]:
        """The array's header and channel frames of every epoch (ranks after the triads' six)."""
        y, _ = asim.step(ideal_measurements(result, asim.array))
        n = y.shape[1]
        names = [f"ACCEL_ARRAY_{2 * j + 1:02d}_{2 * j + 2:02d}" for j in range((n + 1) // 2)]
        cols, clipped = [], np.zeros(y.shape[0], dtype=bool)
        for k in range(n):
            v, c = self._clip(names[k // 2], f"AccelCh{k + 1:02d}", y[:, k])
            cols.append(v.tolist())
            clipped |= c
        status = np.where(clipped, _STATUS_OVERRANGE, 0).tolist()
        out: list[Timed[can.Message]] = []
        for i in range(y.shape[0]):
            c, t, q = counters[i], tx[i], seqs[i]
            hdr = {"Counter": c, "TimeStamp": stamps[i], "Status": status[i], "LayoutVersion": 1}
            out.append(Timed(t, (0, q, 6), self._frame("ACCEL_ARRAY_HDR", hdr, t)))
            for j, name in enumerate(names):
                a, b = 2 * j, 2 * j + 1
                sig = {
                    "Counter": c,
                    f"AccelCh{a + 1:02d}": cols[a][i],
                    f"AccelCh{b + 1:02d}": cols[b][i] if b < n else 0.0,
                }
                out.append(Timed(t, (0, q, 7 + j), self._frame(name, sig, t)))
        return out

    def _gps(self, result: SimResult) -> list[Timed[can.Message]]:
        g, f = result.gps, result.gps.fixes
        if not g.time_us.size:
            return []
        lat, _ = self._clip("GPS_LAT", "Latitude", np.degrees(f.lat))
        lon, _ = self._clip("GPS_LON", "Longitude", np.degrees(np.angle(np.exp(1j * f.lon))))
        hgt, _ = self._clip("GPS_ALT", "Height", f.height)
        vn, _ = self._clip("GPS_VEL", "VelN", f.v_eb_n[:, 0])
        ve, _ = self._clip("GPS_VEL", "VelE", f.v_eb_n[:, 1])
        vd, _ = self._clip("GPS_VEL", "VelD", f.v_eb_n[:, 2])
        hacc = float(np.clip(f.pos_std_ne, *self._limits[("GPS_LAT", "HorizAcc")]))
        vacc = float(np.clip(f.pos_std_d, *self._limits[("GPS_LON", "VertAcc")]))
        sacc = float(np.clip(f.vel_std, *self._limits[("GPS_ALT", "SpeedAcc")]))
        out: list[Timed[can.Message]] = []
        rows = zip(
            g.seq.tolist(),
            (g.time_us % 2**32).tolist(),
            g.time_transmit.tolist(),
            lat.tolist(),
            lon.tolist(),
            hgt.tolist(),
            vn.tolist(),
            ve.tolist(),
            vd.tolist(),
            strict=True,
        )
        for seq, stamp, t, la, lo, h, n, e, d in rows:
            c = seq % 256
            frames = (
                ("GPS_TIME", {"Counter": c, "TimeStamp": stamp, "FixType": 3, "NumSats": g.num_sats}),
                ("GPS_LAT", {"Counter": c, "Latitude": la, "HorizAcc": hacc}),
                ("GPS_LON", {"Counter": c, "Longitude": lo, "VertAcc": vacc}),
                ("GPS_ALT", {"Counter": c, "Height": h, "SpeedAcc": sacc}),
                ("GPS_VEL", {"Counter": c, "VelN": n, "VelE": e, "VelD": d, "VelValid": 1}),
            )
            for k, (name, sig) in enumerate(frames):
                out.append(Timed(t, (1, seq, k), self._frame(name, sig, t)))
        return out


class ReproducibleASCWriter(can.ASCWriter):
    """python-can's ASC writer with the file's dates taken from a fixed epoch (UTC), not the wall clock."""

    def __init__(self, file: str | Path, *, epoch_s: float = EPOCH_S, channel: int = 1) -> None:
        self._epoch_s = epoch_s
        super().__init__(file, channel=channel)

    def _format_header_datetime(self, dt: datetime) -> str:
        # python-can formats the "date" line from the wall clock (in __init__, before `header_written` exists)
        # and "Begin Triggerblock" from the first message's timestamp in local time: use UTC from fixed times
        when = self.started if hasattr(self, "header_written") else self._epoch_s
        return super()._format_header_datetime(datetime.fromtimestamp(when, tz=UTC).replace(tzinfo=None))


#: Log file suffix -> writer factory.
CAN_LOG_FORMATS = ("log", "asc", "blf")


def open_can_log(path: Path, *, epoch_s: float = EPOCH_S, channel: str = "can0") -> can.io.generic.MessageWriter:
    """A python-can writer for ``path`` by its suffix (``.log`` candump, ``.asc``, ``.blf``)."""
    suffix = path.suffix.lstrip(".")
    if suffix == "log":
        return can.CanutilsLogWriter(path, channel=channel)
    if suffix == "asc":
        return ReproducibleASCWriter(path, epoch_s=epoch_s)
    if suffix == "blf":
        return can.BLFWriter(path)
    raise ValueError(f"unknown CAN log format {path.suffix!r} of {path}; known: .log, .asc, .blf")
