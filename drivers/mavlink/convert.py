"""MAVLink message fields to SI values at the edge: units, mounting rotation, validity.

Each converter is built once from its sensor's configuration (field positions looked up in the dialect, scale
factors and the rotation precomputed) and turns the unpacked fields of one message (wire order, see
:meth:`drivers.mavlink.dialect.MessageInfo.unpack`) into body-frame SI triads or a GNSS fix, or into a
:class:`Refusal`. Timing is not done here (see :mod:`drivers.mavlink.decoder`).

Units
    HIGHRES_IMU, HIL_SENSOR: m/s^2 and rad/s floats. SCALED_IMU, SCALED_IMU2, SCALED_IMU3: mG and mrad/s int16
    (1 mG = 9.80665e-3 m/s^2, standard gravity, the scale ArduPilot and PX4 use). RAW_IMU: counts times the
    configured scales. ANGULAR_ACCELERATION: rad/s^2 floats. Latitude and longitude degE7 -> rad; altitudes
    mm (GPS_INPUT: m) -> m; velocities cm/s (GPS_INPUT: m/s) -> m/s.

GNSS accuracies (1 sigma, per axis, as PX4's EKF2 uses them)
    ``pos_std_ne``: GPS_RAW_INT ``h_acc`` (mm) or GPS_INPUT ``horiz_accuracy`` (m) when given; otherwise
    ``HDOP * uere_m``; otherwise the configured ``pos_std_ne_m``; otherwise refused as ``missing_accuracy``.
    ``pos_std_d`` likewise from ``v_acc``, ``vert_accuracy``, ``VDOP``, ``pos_std_d_m``. The horizontal
    accuracy of a receiver is a horizontal (2-D) figure; using it for each axis is deliberately conservative.
    ``vel_std``: GPS_RAW_INT ``vel_acc`` (mm/s), GPS_INPUT ``speed_accuracy`` (m/s), else ``vel_std_mps``.

GNSS velocity
    HIL_GPS (vn, ve, vd in cm/s), GPS_INPUT (vn, ve, vd in m/s, unless ``ignore_flags`` drops the horizontal
    or the vertical velocity: then none, since a fix carries all three) and GLOBAL_POSITION_INT (vx, vy, vz
    in cm/s) give NED velocity. GPS_RAW_INT gives ground speed and course only, no vertical speed: its fixes
    carry no velocity, unless ``course_velocity`` is configured (then ``v_n = speed cos(course)``,
    ``v_e = speed sin(course)``, ``v_d = 0``).

Heights
    ``GpsFix.height`` is above the WGS84 ellipsoid: GPS_RAW_INT ``alt_ellipsoid`` when non-zero (an extension
    field: zero when the sender does not fill it), otherwise mean-sea-level altitude plus the configured
    ``geoid_height_m``.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

from alphanav.drivers.mavlink.config import IDENTITY_3X3, AccelArrayConfig, AngularAccelConfig, GpsConfig, ImuConfig
from alphanav.drivers.mavlink.dialect import MESSAGES, mavlink, message_id
from alphanav.estimator.samples import Vector3

#: Standard gravity, m/s^2: MAVLink's mG.
G0 = 9.80665
MG_TO_MPS2 = G0 * 1e-3
MRAD_TO_RAD = 1e-3
DEG_E7_TO_RAD = math.pi / 180.0 * 1e-7
CDEG_TO_RAD = math.pi / 180.0 * 1e-2
UINT16_MAX = 0xFFFF
UINT8_MAX = 0xFF
INT16_LIMITS = (-32768, 32767)

#: Largest plausible ellipsoidal height magnitude of a fix, m.
MAX_ABS_HEIGHT_M = 1.0e5

_ACC_BITS = 0x07  # HIGHRES_IMU_UPDATED_XACC | YACC | ZACC (same bits in HIL_SENSOR_UPDATED_FLAGS)
_GYRO_BITS = 0x38  # XGYRO | YGYRO | ZGYRO


class Refusal(NamedTuple):
    """Why a message gives no sample: ``rejected`` bad data, or valid but ``not rejected`` (ignored)."""

    rejected: bool
    reason: str
    detail: str


class ImuTriads(NamedTuple):
    """Body-frame triads of one IMU message: specific force (m/s^2) and angular rate (rad/s), None if absent."""

    f_ib_b: Vector3 | None
    omega_ib_b: Vector3 | None


class GpsValues(NamedTuple):
    """The content of a fix, SI: see :class:`estimator.samples.GpsFix`."""

    lat: float
    lon: float
    height: float
    pos_std_ne: float
    pos_std_d: float
    v_eb_n: Vector3 | None
    vel_std: float | None
    fix_type: int
    num_sats: int


def rotate(rot: tuple[float, ...] | None, x: float, y: float, z: float) -> Vector3:
    """``rot @ (x, y, z)`` for a row-major 3x3 ``rot`` (a mounting ``C_bs``); None is the identity."""
    if rot is None:
        return (x, y, z)
    return (
        rot[0] * x + rot[1] * y + rot[2] * z,
        rot[3] * x + rot[4] * y + rot[5] * z,
        rot[6] * x + rot[7] * y + rot[8] * z,
    )


def _rotation(rot: tuple[float, ...]) -> tuple[float, ...] | None:
    return None if tuple(rot) == IDENTITY_3X3 else tuple(float(c) for c in rot)


def _bad_triad(x: float, y: float, z: float, limit: float, label: str, what: str) -> Refusal | None:
    """A refusal when an axis is not finite or exceeds ``limit`` in magnitude."""
    if -limit <= x <= limit and -limit <= y <= limit and -limit <= z <= limit:  # False for NaN too
        return None
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)):
        return Refusal(True, "not_finite", f"{label}: {what} ({x}, {y}, {z})")
    return Refusal(True, "out_of_range", f"{label}: {what} ({x:.6g}, {y:.6g}, {z:.6g}) beyond {limit:g}")


class TimeField(NamedTuple):
    """Where a message keeps its time: position in the unpacked fields, and whether it is ``time_boot_ms``."""

    position: int
    boot_ms: bool


def time_field(name: str) -> TimeField:
    """The time field of message ``name`` (``time_usec`` or ``time_boot_ms``)."""
    index = MESSAGES[message_id(name)].index
    if "time_usec" in index:
        return TimeField(index["time_usec"], False)
    return TimeField(index["time_boot_ms"], True)


class ImuConverter:
    """One configured IMU message -> :class:`ImuTriads` (or a :class:`Refusal`)."""

    def __init__(self, cfg: ImuConfig) -> None:
        self.cfg = cfg
        self.msgid = message_id(cfg.message)
        idx = MESSAGES[self.msgid].index
        self._acc = (idx["xacc"], idx["yacc"], idx["zacc"])
        self._gyro = (idx["xgyro"], idx["ygyro"], idx["zgyro"])
        self._updated = idx.get("fields_updated")  # HIGHRES_IMU, HIL_SENSOR
        self._integer = cfg.message not in ("HIGHRES_IMU", "HIL_SENSOR")
        if cfg.message == "RAW_IMU":
            assert cfg.accel_scale_mps2_per_count is not None and cfg.gyro_scale_rad_s_per_count is not None
            self._acc_scale, self._gyro_scale = cfg.accel_scale_mps2_per_count, cfg.gyro_scale_rad_s_per_count
        elif self._integer:
            self._acc_scale, self._gyro_scale = MG_TO_MPS2, MRAD_TO_RAD
        else:
            self._acc_scale = self._gyro_scale = 1.0
        self._C = _rotation(cfg.C_bs)
        self._label = f"{cfg.message} id {cfg.id}"

    def convert(self, v: tuple[Any, ...]) -> ImuTriads | Refusal:
        """The triads of the unpacked fields ``v``."""
        cfg = self.cfg
        want_f, want_w = cfg.specific_force, cfg.angular_rate
        if self._updated is not None:
            updated = v[self._updated]
            want_f = want_f and updated & _ACC_BITS == _ACC_BITS
            want_w = want_w and updated & _GYRO_BITS == _GYRO_BITS
            if not (want_f or want_w):
                partial = updated & _ACC_BITS not in (0, _ACC_BITS) or updated & _GYRO_BITS not in (0, _GYRO_BITS)
                reason = "partial_update" if partial else "no_update"
                return Refusal(False, reason, f"{self._label}: fields_updated 0x{updated:x}")
        f_b: Vector3 | None = None
        w_b: Vector3 | None = None
        if want_f:
            triad = self._triad(v, self._acc, self._acc_scale, cfg.max_specific_force_mps2, "acc", "m/s^2")
            if isinstance(triad, Refusal):
                return triad
            f_b = triad
        if want_w:
            triad = self._triad(v, self._gyro, self._gyro_scale, cfg.max_angular_rate_rad_s, "gyro", "rad/s")
            if isinstance(triad, Refusal):
                return triad
            w_b = triad
        return ImuTriads(f_b, w_b)

    def _triad(
        self, v: tuple[Any, ...], at: tuple[int, int, int], scale: float, limit: float, name: str, unit: str
    ) -> Vector3 | Refusal:
        """One triad of ``v``: saturation of integer counts, scale, finiteness, range, mounting."""
        x, y, z = v[at[0]], v[at[1]], v[at[2]]
        if self._integer and (x in INT16_LIMITS or y in INT16_LIMITS or z in INT16_LIMITS):
            return Refusal(True, "saturated", f"{self._label}: {name} counts ({x}, {y}, {z})")
        x, y, z = x * scale, y * scale, z * scale
        bad = _bad_triad(x, y, z, limit, self._label, f"{name} {unit}")
        return bad if bad is not None else rotate(self._C, x, y, z)


class AngularAccelConverter:
    """ANGULAR_ACCELERATION -> ``alpha_ib_b`` (rad/s^2, body frame), or a :class:`Refusal`."""

    FAULT = mavlink.ANGULAR_ACCELERATION_FLAGS_FAULT
    OVERRANGE = mavlink.ANGULAR_ACCELERATION_FLAGS_OVERRANGE

    def __init__(self, cfg: AngularAccelConfig) -> None:
        self.cfg = cfg
        self.msgid = message_id("ANGULAR_ACCELERATION")
        idx = MESSAGES[self.msgid].index
        self._axes = (idx["xacc"], idx["yacc"], idx["zacc"])
        self._flags = idx["flags"]
        self._C = _rotation(cfg.C_bs)
        self._label = f"ANGULAR_ACCELERATION id {cfg.id}"

    def convert(self, v: tuple[Any, ...]) -> Vector3 | Refusal:
        """The angular acceleration of the unpacked fields ``v``."""
        flags = v[self._flags]
        if flags:
            if flags & self.FAULT:
                reason = "sensor_fault"
            elif flags & self.OVERRANGE:
                reason = "sensor_overrange"
            else:
                reason = "sensor_flags"
            return Refusal(True, reason, f"{self._label}: flags 0x{flags:x}")
        x, y, z = v[self._axes[0]], v[self._axes[1]], v[self._axes[2]]
        bad = _bad_triad(x, y, z, self.cfg.max_angular_accel_rad_s2, self._label, "rad/s^2")
        if bad is not None:
            return bad
        return rotate(self._C, x, y, z)


class AccelArrayConverter:
    """ACCEL_ARRAY -> the array's ``f_k`` (m/s^2, each along its accelerometer's axis), or a :class:`Refusal`."""

    FAULT = mavlink.ACCEL_ARRAY_FLAGS_FAULT
    OVERRANGE = mavlink.ACCEL_ARRAY_FLAGS_OVERRANGE

    def __init__(self, cfg: AccelArrayConfig) -> None:
        self.cfg = cfg
        self.msgid = message_id("ACCEL_ARRAY")
        idx = MESSAGES[self.msgid].index
        self._f = idx["f"]
        self._count = idx["count"]
        self._flags = idx["flags"]
        self._n = cfg.channels
        self._label = f"ACCEL_ARRAY id {cfg.id}"

    def convert(self, v: tuple[Any, ...]) -> tuple[float, ...] | Refusal:
        """The accelerometers' values of the unpacked fields ``v``."""
        flags = v[self._flags]
        if flags:
            if flags & self.FAULT:
                reason = "sensor_fault"
            elif flags & self.OVERRANGE:
                reason = "sensor_overrange"
            else:
                reason = "sensor_flags"
            return Refusal(True, reason, f"{self._label}: flags 0x{flags:x}")
        if v[self._count] != self._n:
            return Refusal(True, "array_size", f"{self._label}: count {v[self._count]}, {self._n} configured")
        f_k = v[self._f : self._f + self._n]
        limit = self.cfg.max_accel_mps2
        for k, x in enumerate(f_k):
            if not -limit <= x <= limit:  # False for NaN too
                if not math.isfinite(x):
                    return Refusal(True, "not_finite", f"{self._label}: accelerometer {k + 1}: {x}")
                return Refusal(True, "out_of_range", f"{self._label}: accelerometer {k + 1}: {x:.6g} beyond {limit:g}")
        return tuple(f_k)


class GpsConverter:
    """One configured GNSS message -> :class:`GpsValues`, or a :class:`Refusal`."""

    def __init__(self, cfg: GpsConfig) -> None:
        self.cfg = cfg
        self.msgid = message_id(cfg.message)
        self._i = MESSAGES[self.msgid].index
        self._convert = {
            "GPS_RAW_INT": self._gps_raw_int,
            "HIL_GPS": self._hil_gps,
            "GPS_INPUT": self._gps_input,
            "GLOBAL_POSITION_INT": self._global_position_int,
        }[cfg.message]

    def convert(self, v: tuple[Any, ...]) -> GpsValues | Refusal:
        """The fix of the unpacked fields ``v``."""
        return self._convert(v)

    # -- shared checks -----------------------------------------------------------------------------------

    def _where(self) -> str:
        return f"{self.cfg.message} id {self.cfg.id}"

    def _position(self, lat_e7: int, lon_e7: int, height: float) -> tuple[float, float, float] | Refusal:
        if not math.isfinite(height):
            return Refusal(True, "not_finite", f"{self._where()}: height {height}")
        if abs(lat_e7) > 900_000_000 or abs(lon_e7) > 1_800_000_000 or abs(height) > MAX_ABS_HEIGHT_M:
            return Refusal(True, "out_of_range", f"{self._where()}: lat {lat_e7} lon {lon_e7} degE7, h {height:.3f} m")
        return lat_e7 * DEG_E7_TO_RAD, lon_e7 * DEG_E7_TO_RAD, height

    def _std(self, accuracy_m: float | None, dop: float | None, fallback: float | None, axis: str) -> float | Refusal:
        """The first usable of an accuracy, a DOP times UERE, and the configured fallback."""
        if accuracy_m is not None and math.isfinite(accuracy_m) and accuracy_m > 0:
            return accuracy_m
        if dop is not None and math.isfinite(dop) and 0 < dop < UINT16_MAX:
            return dop * self.cfg.uere_m
        if fallback is not None:
            return fallback
        return Refusal(True, "missing_accuracy", f"{self._where()}: no {axis} accuracy, DOP or configured value")

    def _no_fix(self, fix_type: int) -> Refusal | None:
        if fix_type < self.cfg.min_fix_type:
            return Refusal(False, "no_fix", f"{self._where()}: fix_type {fix_type} < {self.cfg.min_fix_type}")
        return None

    def _values(
        self,
        pos: tuple[float, float, float],
        std_ne: float | Refusal,
        std_d: float | Refusal,
        v_eb_n: Vector3 | None,
        vel_std: float | None,
        fix_type: int,
        num_sats: int,
    ) -> GpsValues | Refusal:
        if isinstance(std_ne, Refusal):
            return std_ne
        if isinstance(std_d, Refusal):
            return std_d
        if v_eb_n is not None:
            if vel_std is None:
                v_eb_n = None
            elif not (math.isfinite(v_eb_n[0]) and math.isfinite(v_eb_n[1]) and math.isfinite(v_eb_n[2])):
                return Refusal(True, "not_finite", f"{self._where()}: velocity {v_eb_n}")
        return GpsValues(pos[0], pos[1], pos[2], std_ne, std_d, v_eb_n, vel_std if v_eb_n else None, fix_type, num_sats)

    # -- per message -------------------------------------------------------------------------------------

    def _gps_raw_int(self, v: tuple[Any, ...]) -> GpsValues | Refusal:
        i, cfg = self._i, self.cfg
        fix_type = v[i["fix_type"]]
        no_fix = self._no_fix(fix_type)
        if no_fix is not None:
            return no_fix
        alt_ellipsoid = v[i["alt_ellipsoid"]]
        height = alt_ellipsoid * 1e-3 if alt_ellipsoid else v[i["alt"]] * 1e-3 + cfg.geoid_height_m
        pos = self._position(v[i["lat"]], v[i["lon"]], height)
        if isinstance(pos, Refusal):
            return pos
        eph, epv = v[i["eph"]], v[i["epv"]]
        std_ne = self._std(
            v[i["h_acc"]] * 1e-3, eph * 1e-2 if eph != UINT16_MAX else None, cfg.pos_std_ne_m, "horizontal"
        )
        std_d = self._std(v[i["v_acc"]] * 1e-3, epv * 1e-2 if epv != UINT16_MAX else None, cfg.pos_std_d_m, "vertical")
        v_eb_n = None
        vel_std = None
        speed_cm, course_cdeg = v[i["vel"]], v[i["cog"]]
        if cfg.course_velocity and UINT16_MAX not in (speed_cm, course_cdeg):
            speed, course = speed_cm * 1e-2, course_cdeg * CDEG_TO_RAD
            v_eb_n = (speed * math.cos(course), speed * math.sin(course), 0.0)
            vel_acc = v[i["vel_acc"]]
            vel_std = vel_acc * 1e-3 if vel_acc else cfg.vel_std_mps
        sats = v[i["satellites_visible"]]
        return self._values(pos, std_ne, std_d, v_eb_n, vel_std, fix_type, 0 if sats == UINT8_MAX else sats)

    def _hil_gps(self, v: tuple[Any, ...]) -> GpsValues | Refusal:
        i, cfg = self._i, self.cfg
        fix_type = v[i["fix_type"]]
        no_fix = self._no_fix(fix_type)
        if no_fix is not None:
            return no_fix
        pos = self._position(v[i["lat"]], v[i["lon"]], v[i["alt"]] * 1e-3 + cfg.geoid_height_m)
        if isinstance(pos, Refusal):
            return pos
        eph, epv = v[i["eph"]], v[i["epv"]]
        std_ne = self._std(None, eph * 1e-2 if eph != UINT16_MAX else None, cfg.pos_std_ne_m, "horizontal")
        std_d = self._std(None, epv * 1e-2 if epv != UINT16_MAX else None, cfg.pos_std_d_m, "vertical")
        v_eb_n = (v[i["vn"]] * 1e-2, v[i["ve"]] * 1e-2, v[i["vd"]] * 1e-2)
        sats = v[i["satellites_visible"]]
        return self._values(pos, std_ne, std_d, v_eb_n, cfg.vel_std_mps, fix_type, 0 if sats == UINT8_MAX else sats)

    def _gps_input(self, v: tuple[Any, ...]) -> GpsValues | Refusal:
        i, cfg = self._i, self.cfg
        fix_type = v[i["fix_type"]]
        no_fix = self._no_fix(fix_type)
        if no_fix is not None:
            return no_fix
        ignore = v[i["ignore_flags"]]
        if ignore & mavlink.GPS_INPUT_IGNORE_FLAG_ALT:
            return Refusal(True, "missing_altitude", f"{self._where()}: ignore_flags 0x{ignore:x} drop the altitude")
        pos = self._position(v[i["lat"]], v[i["lon"]], v[i["alt"]] + cfg.geoid_height_m)
        if isinstance(pos, Refusal):
            return pos

        def unless(flag: int, name: str) -> float | None:
            return None if ignore & flag else v[i[name]]

        std_ne = self._std(
            unless(mavlink.GPS_INPUT_IGNORE_FLAG_HORIZONTAL_ACCURACY, "horiz_accuracy"),
            unless(mavlink.GPS_INPUT_IGNORE_FLAG_HDOP, "hdop"),
            cfg.pos_std_ne_m,
            "horizontal",
        )
        std_d = self._std(
            unless(mavlink.GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY, "vert_accuracy"),
            unless(mavlink.GPS_INPUT_IGNORE_FLAG_VDOP, "vdop"),
            cfg.pos_std_d_m,
            "vertical",
        )
        v_eb_n = None
        vel_std = None
        if not ignore & (mavlink.GPS_INPUT_IGNORE_FLAG_VEL_HORIZ | mavlink.GPS_INPUT_IGNORE_FLAG_VEL_VERT):
            v_eb_n = (v[i["vn"]], v[i["ve"]], v[i["vd"]])
            speed_acc = unless(mavlink.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY, "speed_accuracy")
            usable = speed_acc is not None and math.isfinite(speed_acc) and speed_acc > 0
            vel_std = speed_acc if usable else cfg.vel_std_mps
        return self._values(pos, std_ne, std_d, v_eb_n, vel_std, fix_type, v[i["satellites_visible"]])

    def _global_position_int(self, v: tuple[Any, ...]) -> GpsValues | Refusal:
        i, cfg = self._i, self.cfg
        pos = self._position(v[i["lat"]], v[i["lon"]], v[i["alt"]] * 1e-3 + cfg.geoid_height_m)
        if isinstance(pos, Refusal):
            return pos
        std_ne = self._std(None, None, cfg.pos_std_ne_m, "horizontal")
        std_d = self._std(None, None, cfg.pos_std_d_m, "vertical")
        v_eb_n = (v[i["vx"]] * 1e-2, v[i["vy"]] * 1e-2, v[i["vz"]] * 1e-2)
        # the autopilot's fused estimate has no fix type or satellite count: a 3-D fix of unknown satellites
        return self._values(pos, std_ne, std_d, v_eb_n, cfg.vel_std_mps, 3, 0)
