"""Configuration of a MAVLink source: frozen dataclasses of plain types, units in the field names.

The daemon's TOML loader maps tables onto these by field name and type, for example::

    [[mavlink]]
    name = "px4"
    system_id = 1
    link = { url = "udpin:0.0.0.0:14550" }
    imus = [{ message = "HIGHRES_IMU", id = 0 }]
    angular_accels = [{ id = 0 }]
    gps = [{ message = "GPS_RAW_INT", lever_arm_b = [0.10, 0.0, -0.25] }]
    time = { policy = "sensor" }

Every check runs at construction (``__post_init__``), so a bad configuration fails at start-up with a message
naming the field, never later on a message.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path

from alphanav.drivers.mavlink.dialect import message_id
from alphanav.estimator.domain import Domain, above, any_finite, at_least, check_domains, count, setting, within

IDENTITY_3X3: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)

#: IMU messages and whether they carry an ``id`` instance field.
IMU_MESSAGES: dict[str, bool] = {
    "HIGHRES_IMU": True,
    "HIL_SENSOR": True,
    "SCALED_IMU": False,
    "SCALED_IMU2": False,
    "SCALED_IMU3": False,
    "RAW_IMU": True,
}
#: GPS messages and whether they carry an instance field (HIL_GPS ``id``, GPS_INPUT ``gps_id``).
GPS_MESSAGES: dict[str, bool] = {
    "GPS_RAW_INT": False,
    "HIL_GPS": True,
    "GPS_INPUT": True,
    "GLOBAL_POSITION_INT": False,
}
TIME_POLICIES = ("sensor", "receive")
#: Bytes of a MAVLink 2 signing key.
KEY_LEN = 32


def _check_rotation(rot: tuple[float, ...], where: str) -> None:
    """``rot`` (9 floats, row major) must be a proper rotation: orthonormal rows, determinant +1."""
    if len(rot) != 9 or not all(math.isfinite(c) for c in rot):
        raise ValueError(f"{where}: C_bs needs 9 finite numbers (a 3x3 matrix, row major), got {rot!r}")
    rows = (rot[0:3], rot[3:6], rot[6:9])
    for i in range(3):
        for j in range(3):
            dot = sum(a * b for a, b in zip(rows[i], rows[j], strict=True))
            if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                raise ValueError(f"{where}: C_bs is not orthonormal (row {i} . row {j} = {dot:.9f})")
    a, b, c, d, e, f, g, h, k = rot
    det = a * (e * k - f * h) - b * (d * k - f * g) + c * (d * h - e * g)
    if det < 0:
        raise ValueError(f"{where}: C_bs is a reflection (determinant {det:.6f}), not a rotation")


def _check_instance(message: str, instance: int, has_instance: bool, where: str) -> None:
    if not 0 <= instance <= 255:
        raise ValueError(f"{where}: id {instance} is not in 0..255")
    if instance and not has_instance:
        raise ValueError(f"{where}: {message} has no instance field; id must be 0")


@dataclass(frozen=True, slots=True)
class LinkConfig:
    """Where the bytes come from, and how the link is kept alive.

    Attributes
    ----------
    url : str
        ``udpin:HOST:PORT`` (listen), ``udpout:HOST:PORT`` (send to a listener; the heartbeats tell it where
        to answer), ``tcp:HOST:PORT`` (connect), ``tcpin:HOST:PORT`` (accept one client), a serial device
        (``/dev/ttyUSB0`` or ``serial:/dev/ttyUSB0``, baud rate in ``baud``), or a ``.tlog`` file to replay.
    baud : int
        Serial baud rate.
    replay_speed : float
        tlog replay pace: 0 as fast as possible, 1 the recorded pace, 2 twice as fast.
    own_system_id, own_component_id : int
        Ids of the messages this driver sends (191 is MAV_COMP_ID_ONBOARD_COMPUTER).
    heartbeat_interval_s : float or None
        Send a HEARTBEAT this often on live links (an ``udpout`` peer needs one to learn where to send);
        None sends none.
    timesync_interval_s : float or None
        Send a TIMESYNC request this often on live links, for round-trip clock offsets; None sends none.
    stall_timeout_s : float
        A live link with no accepted message for this long is reported as stalled.
    reopen_initial_s, reopen_max_s : float
        After a link failure, wait this long before reopening, doubling up to the maximum.
    """

    url: str = "udpin:0.0.0.0:14550"
    baud: int = setting(115200, count(1, 100_000_000))
    replay_speed: float = setting(0.0, at_least(0.0, note="0: as fast as possible"))
    own_system_id: int = setting(255, count(0, 255))
    own_component_id: int = setting(191, count(0, 255))
    heartbeat_interval_s: float | None = setting(1.0, above(0.0, "s", note="unset: none sent"))
    timesync_interval_s: float | None = setting(1.0, above(0.0, "s", note="unset: none sent"))
    stall_timeout_s: float = setting(1.0, above(0.0, "s"))
    reopen_initial_s: float = setting(0.1, within(0.0, 3600.0, "s", lo_open=True))
    reopen_max_s: float = setting(5.0, within(0.0, 3600.0, "s", lo_open=True))

    def __post_init__(self) -> None:
        check_domains(self)
        if not self.url:
            raise ValueError("link: url is empty")
        if not self.reopen_initial_s <= self.reopen_max_s:
            raise ValueError("link: need reopen_initial_s <= reopen_max_s")

    @property
    def is_tlog(self) -> bool:
        """The url names a tlog file to replay."""
        return self.url.lower().endswith(".tlog")


@dataclass(frozen=True, slots=True)
class ImuConfig:
    """One IMU: which message and instance, its mounting, and the limits of plausible values.

    Attributes
    ----------
    message : str
        HIGHRES_IMU, HIL_SENSOR (SI floats), SCALED_IMU, SCALED_IMU2, SCALED_IMU3 (mG, mrad/s) or RAW_IMU (counts).
    id : int
        The message's ``id`` field (HIGHRES_IMU, HIL_SENSOR, RAW_IMU); 0 for the SCALED_IMU messages, whose
        instance is the message type itself.
    source : str
        ``source`` of the samples; empty: the MAVLink source's name.
    C_bs : tuple of 9 float
        Rotation from the sensor frame to the body frame FRD, row major (``v_b = C_bs @ v_s``).
    specific_force, angular_rate : bool
        Which triads become samples.
    accel_scale_mps2_per_count, gyro_scale_rad_s_per_count : float or None
        RAW_IMU only (required there): m/s^2 and rad/s per count.
    max_specific_force_mps2, max_angular_rate_rad_s : float
        Larger magnitudes on any axis are refused as ``out_of_range``.
    """

    message: str = "HIGHRES_IMU"
    id: int = setting(0, count(0, 255))
    source: str = ""
    C_bs: tuple[float, ...] = setting(IDENTITY_3X3, within(-1.0, 1.0))
    specific_force: bool = True
    angular_rate: bool = True
    accel_scale_mps2_per_count: float | None = setting(None, above(0.0, "m/s^2"))
    gyro_scale_rad_s_per_count: float | None = setting(None, above(0.0, "rad/s"))
    max_specific_force_mps2: float = setting(1000.0, above(0.0, "m/s^2"))
    max_angular_rate_rad_s: float = setting(70.0, above(0.0, "rad/s"))

    def __post_init__(self) -> None:
        check_domains(self)
        where = f"imu {self.message} id {self.id}"
        if self.message not in IMU_MESSAGES:
            raise ValueError(f"{where}: message must be one of {sorted(IMU_MESSAGES)}")
        _check_instance(self.message, self.id, IMU_MESSAGES[self.message], where)
        _check_rotation(self.C_bs, where)
        scales = (self.accel_scale_mps2_per_count, self.gyro_scale_rad_s_per_count)
        if self.message == "RAW_IMU":
            if any(s is None or not (math.isfinite(s) and s > 0) for s in scales):
                raise ValueError(
                    f"{where}: RAW_IMU needs positive accel_scale_mps2_per_count, gyro_scale_rad_s_per_count"
                )
        elif any(s is not None for s in scales):
            raise ValueError(f"{where}: count scales apply to RAW_IMU only")
        if not (self.specific_force or self.angular_rate):
            raise ValueError(f"{where}: neither specific_force nor angular_rate is wanted")
        message_id(self.message)


@dataclass(frozen=True, slots=True)
class AngularAccelConfig:
    """One angular-accelerometer triad sending ANGULAR_ACCELERATION (the project dialect, id 52600).

    Attributes
    ----------
    id : int
        The message's ``id`` field.
    source : str
        ``source`` of the samples; empty: the MAVLink source's name.
    C_bs : tuple of 9 float
        Rotation from the sensor frame to the body frame FRD, row major.
    max_angular_accel_rad_s2 : float
        Larger magnitudes on any axis are refused as ``out_of_range``.
    """

    id: int = setting(0, count(0, 255))
    source: str = ""
    C_bs: tuple[float, ...] = setting(IDENTITY_3X3, within(-1.0, 1.0))
    max_angular_accel_rad_s2: float = setting(1.0e4, above(0.0, "rad/s^2"))

    def __post_init__(self) -> None:
        check_domains(self)
        where = f"angular_accel id {self.id}"
        _check_instance("ANGULAR_ACCELERATION", self.id, True, where)
        _check_rotation(self.C_bs, where)


@dataclass(frozen=True, slots=True)
class AccelArrayConfig:
    """An accelerometer array (GFINS) sending ACCEL_ARRAY (the project dialect, id 52601).

    Attributes
    ----------
    id : int
        The message's ``id`` field.
    channels : int
        The accelerometers of the array (the estimator's ``[estimator.accel_array]``, in its order); an epoch
        whose ``count`` differs is refused as ``array_size``.
    source : str
        ``source`` of the samples; empty: the MAVLink source's name.
    max_accel_mps2 : float
        Larger magnitudes on any accelerometer are refused as ``out_of_range``.
    """

    id: int = setting(0, count(0, 255))
    channels: int = setting(12, count(1, 16))
    source: str = ""
    max_accel_mps2: float = setting(2000.0, above(0.0, "m/s^2"))

    def __post_init__(self) -> None:
        check_domains(self)
        _check_instance("ACCEL_ARRAY", self.id, True, f"accel_array id {self.id}")


@dataclass(frozen=True, slots=True)
class GpsConfig:
    """One GNSS receiver: message and instance, antenna lever arm, and how accuracies are derived.

    Attributes
    ----------
    message : str
        GPS_RAW_INT, HIL_GPS, GPS_INPUT, or GLOBAL_POSITION_INT (the autopilot's fused position: only when
        listed here).
    id : int
        HIL_GPS ``id`` or GPS_INPUT ``gps_id``; 0 for messages without an instance field.
    source : str
        ``source`` of the samples; empty: the MAVLink source's name.
    lever_arm_b : tuple of 3 float
        Antenna position relative to the IMU, body frame FRD, m (copied into ``GpsFix.lever_arm_b``).
    min_fix_type : int
        Fixes below this GPS_FIX_TYPE (3 = 3D) are ignored as ``no_fix``.
    geoid_height_m : float
        Height of the geoid above the WGS84 ellipsoid here, m (``h = H_msl + N``), for messages that give mean
        sea level altitude only (all but GPS_RAW_INT with ``alt_ellipsoid``). 0 treats MSL as ellipsoidal
        height, which is what simulators that model no geoid mean.
    uere_m : float
        1-sigma user equivalent range error, m: the position standard deviations are ``HDOP * uere_m`` and
        ``VDOP * uere_m`` when a message gives dilutions of precision but no accuracy.
    pos_std_ne_m, pos_std_d_m : float or None
        Position standard deviations for messages that carry neither accuracy nor DOP (GLOBAL_POSITION_INT);
        None refuses such fixes as ``missing_accuracy``.
    vel_std_mps : float or None
        Velocity standard deviation per axis for messages with a velocity but no accuracy for it (HIL_GPS,
        GLOBAL_POSITION_INT, GPS_INPUT with speed accuracy ignored); None reports no velocity then.
    course_velocity : bool
        GPS_RAW_INT only: report the velocity from ground speed and course with a zero down component (the
        message has no vertical speed). Only right for ground vehicles and level flight; off by default, so
        GPS_RAW_INT gives position fixes without velocity.
    """

    message: str = "GPS_RAW_INT"
    id: int = setting(0, count(0, 255))
    source: str = ""
    lever_arm_b: tuple[float, float, float] = setting((0.0, 0.0, 0.0), within(-100.0, 100.0, "m"))
    min_fix_type: int = setting(3, count(0, 6))
    geoid_height_m: float = setting(0.0, Domain(lo=-200.0, hi=200.0, lo_open=True, hi_open=True, unit="m"))
    uere_m: float = setting(5.0, above(0.0, "m"))
    pos_std_ne_m: float | None = setting(None, above(0.0, "m"))
    pos_std_d_m: float | None = setting(None, above(0.0, "m"))
    vel_std_mps: float | None = setting(0.5, above(0.0, "m/s"))
    course_velocity: bool = False

    def __post_init__(self) -> None:
        check_domains(self)
        where = f"gps {self.message} id {self.id}"
        if self.message not in GPS_MESSAGES:
            raise ValueError(f"{where}: message must be one of {sorted(GPS_MESSAGES)}")
        _check_instance(self.message, self.id, GPS_MESSAGES[self.message], where)
        if (self.pos_std_ne_m is None) != (self.pos_std_d_m is None):
            raise ValueError(f"{where}: give both pos_std_ne_m and pos_std_d_m, or neither")
        if self.course_velocity and self.message != "GPS_RAW_INT":
            raise ValueError(f"{where}: course_velocity applies to GPS_RAW_INT only")


@dataclass(frozen=True, slots=True)
class TimeConfig:
    """How samples are timed.

    Attributes
    ----------
    policy : str
        ``"sensor"``: ``time = time_sensor + offset`` (the message's own time, mapped onto the host clock);
        ``"receive"``: ``time = time_receive``.
    offset_s : float or None
        ``sensor`` policy: a fixed offset, s (0 keeps the sender's clock as the time base, right when the
        sender is the only source or shares the host clock); None uses the estimated offset of the sender's
        clock to the host clock (:mod:`drivers.mavlink.clocksync`).
    max_jump_s : float
        A sensor time that runs ahead of the receive clock (or falls back) by more than this is a jump, s.
    restart_confirm : int
        Messages in a row on a new timeline that make it a sender restart.
    sync_window_s : float
        Sliding window of the clock-offset estimator, s.
    sync_slew : float
        Largest rate of change of the applied offset, s per s (1e-3 = 1 ms/s).
    sync_step_s : float
        Offset changes larger than this are applied at once, s.
    """

    policy: str = "sensor"
    offset_s: float | None = setting(None, any_finite("s"))
    max_jump_s: float = setting(1.0, above(0.0, "s"))
    restart_confirm: int = setting(3, count(1))
    sync_window_s: float = setting(10.0, above(0.0, "s"))
    sync_slew: float = setting(1e-3, Domain(lo=0.0, hi=0.1, lo_open=True, hi_open=True, unit="s/s"))
    sync_step_s: float = setting(0.5, above(0.0, "s"))

    def __post_init__(self) -> None:
        check_domains(self)
        if self.policy not in TIME_POLICIES:
            raise ValueError(f"time: policy {self.policy!r} is not one of {TIME_POLICIES}")


@dataclass(frozen=True, slots=True)
class SigningConfig:
    """MAVLink 2 signing of a link. Give the secret key one way: ``key_hex``, ``key_file`` or ``passphrase``.

    Attributes
    ----------
    key_hex : str
        The 32-byte secret key as 64 hexadecimal digits.
    key_file : str
        Path of a file holding the key: 32 raw bytes, or 64 hexadecimal digits (surrounding whitespace ignored).
    passphrase : str
        A passphrase; the key is its SHA-256 (what MAVProxy's ``signing setup`` and Mission Planner do).
    link_id : int
        Link id (0-255) of the messages this driver sends (heartbeats, TIMESYNC requests).
    accept_unsigned : tuple of str
        Message names accepted without a signature (for example ``("RADIO_STATUS",)`` for telemetry radios);
        empty by default: everything must be signed.
    max_future_s : float or None
        Refuse signed timestamps more than this far ahead of the host's wall clock, s (live links only);
        None (default) disables the check.
    """

    key_hex: str = ""
    key_file: str = ""
    passphrase: str = ""
    link_id: int = setting(0, count(0, 255))
    accept_unsigned: tuple[str, ...] = ()
    max_future_s: float | None = setting(None, above(0.0, "s"))

    def __post_init__(self) -> None:
        check_domains(self)
        given = [name for name in ("key_hex", "key_file", "passphrase") if getattr(self, name)]
        if len(given) != 1:
            raise ValueError(f"signing: give exactly one of key_hex, key_file, passphrase (got {given or 'none'})")
        for name in self.accept_unsigned:
            message_id(name)
        if self.key_hex:
            _parse_hex_key(self.key_hex, "key_hex")

    def secret_key(self) -> bytes:
        """The 32-byte secret key (reads ``key_file``); ValueError naming the problem when it is malformed."""
        if self.key_hex:
            return _parse_hex_key(self.key_hex, "key_hex")
        if self.passphrase:
            return hashlib.sha256(self.passphrase.encode("utf-8")).digest()
        try:
            data = Path(self.key_file).read_bytes()
        except OSError as exc:
            raise ValueError(f"signing: cannot read key_file {self.key_file!r}: {exc}") from exc
        if len(data) == KEY_LEN:
            return data
        return _parse_hex_key(data.decode("ascii", errors="replace").strip(), f"key_file {self.key_file!r}")


def _parse_hex_key(text: str, where: str) -> bytes:
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"signing: {where} is not hexadecimal") from None
    if len(key) != KEY_LEN:
        raise ValueError(f"signing: {where} holds {len(key)} bytes, a MAVLink key has {KEY_LEN}")
    return key


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """A MAVLink source: a link, the sensors on it, timing, signing and filtering.

    Attributes
    ----------
    name : str
        The source's name (the samples' ``source`` unless a sensor names its own; health reports).
    link : LinkConfig
    system_id, component_id : int or None
        Accept messages only from this system / component id; None accepts any. Without a filter, each sensor
        locks onto the first sender it hears and ignores the same message from others (``other_sender``).
    imus, angular_accels, gps, accel_arrays : tuples of sensor configurations
        The sensors to turn into samples; any other message is ignored (counted by type). ``accel_arrays`` is
        empty by default (a GFINS source lists its array).
    time : TimeConfig
    signing : SigningConfig or None
        With a key, MAVLink 2 signing is enforced (:mod:`drivers.mavlink.signing`).
    accept_mavlink1 : bool
        Accept MAVLink 1 frames (never on signed links: MAVLink 1 cannot be signed).
    check_sequence : bool
        Track each sender's sequence counter: refuse duplicates and late messages, count gaps. Turn off for
        senders that do not count.
    """

    name: str = "mavlink"
    link: LinkConfig = field(default_factory=LinkConfig)
    system_id: int | None = setting(None, count(0, 255, note="unset: the first sender heard"))
    component_id: int | None = setting(None, count(0, 255, note="unset: the first sender heard"))
    imus: tuple[ImuConfig, ...] = (ImuConfig(),)
    angular_accels: tuple[AngularAccelConfig, ...] = (AngularAccelConfig(),)
    gps: tuple[GpsConfig, ...] = (GpsConfig(),)
    accel_arrays: tuple[AccelArrayConfig, ...] = ()
    time: TimeConfig = field(default_factory=TimeConfig)
    signing: SigningConfig | None = None
    accept_mavlink1: bool = False
    check_sequence: bool = True

    def __post_init__(self) -> None:
        check_domains(self)
        if not self.name:
            raise ValueError("mavlink: name is empty")
        if self.accept_mavlink1 and self.signing is not None:
            raise ValueError(f"mavlink {self.name}: accept_mavlink1 and signing exclude each other")
        keys = [(c.message, c.id) for c in self.imus] + [(c.message, c.id) for c in self.gps]
        keys += [("ANGULAR_ACCELERATION", c.id) for c in self.angular_accels]
        keys += [("ACCEL_ARRAY", c.id) for c in self.accel_arrays]
        duplicates = sorted({k for k in keys if keys.count(k) > 1})
        if duplicates:
            raise ValueError(f"mavlink {self.name}: sensors configured twice: {duplicates}")
