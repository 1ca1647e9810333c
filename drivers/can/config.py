"""Configuration of a CAN source: the DBC, the signal map (which signals carry which quantity), the bus.

All frozen dataclasses of plain types with defaults, so the daemon's TOML loader can map TOML tables onto them by
field name. The default (:data:`ALPHANAV_SIGNALS` on :data:`DEFAULT_DBC`) describes alphanav's own reference
frames (:data:`ALPHANAV_FD_SIGNALS` the same sensor sending one CAN FD frame per IMU epoch); a user's DBC works
through a :class:`SignalMap` alone. Values are checked here where they can be checked
without the DBC; :mod:`drivers.can.binding` checks the map against the DBC at start-up.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from alphanav.estimator.domain import Domain, above, any_finite, at_least, check_domains, count, setting, within
from alphanav.estimator.samples import Vector3

#: The shipped DBC of alphanav's reference sensor frames.
DEFAULT_DBC = Path(__file__).with_name("alphanav.dbc")

#: How a sample's ``time`` is chosen: ``"sensor"``, the sensor's unwrapped time stamp plus ``time_offset_s`` (the
#: sensor's own clock); ``"host"``, the sensor time stamp mapped onto the host clock by an estimated offset
#: (:class:`drivers.clocksync.ClockOffset`, as the MAVLink driver does); ``"receive"``, the receive time.
TIME_POLICIES = ("sensor", "host", "receive")

#: How error frames are read: ``socketcan`` decodes the class bits of linux/can/error.h, ``generic`` only counts.
ERROR_FRAME_FORMATS = ("auto", "socketcan", "generic")

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]
IDENTITY: Matrix3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def check_rotation(C: Matrix3, name: str) -> None:  # noqa: N803 (a rotation matrix's name)
    """Raise ValueError unless ``C`` is a 3x3 proper rotation (orthonormal, determinant +1) to 1e-6."""
    if len(C) != 3 or any(len(row) != 3 for row in C):
        raise ValueError(f"{name} must be 3x3, not {C}")
    for i in range(3):
        for j in range(3):
            dot = sum(C[k][i] * C[k][j] for k in range(3))
            if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                raise ValueError(f"{name} is not orthonormal: {C}")
    (a, b, c), (d, e, f), (g, h, i_) = C
    det = a * (e * i_ - f * h) - b * (d * i_ - f * g) + c * (d * h - e * g)
    if abs(det - 1.0) > 1e-6:
        raise ValueError(f"{name} is a reflection (determinant {det:.6f}), not a rotation")


@dataclass(frozen=True, kw_only=True)
class SignalRef:
    """One DBC signal carrying one quantity.

    The SI value is ``sign * scale * unit_factor * (raw * dbc_scale + dbc_offset)``, where ``unit_factor``
    converts ``unit`` (or, when empty, the DBC signal's own unit string) to SI.
    """

    message: str
    signal: str
    unit: str = ""  # "" = the unit written in the DBC
    scale: float = setting(1.0, any_finite())  # any further factor, e.g. a calibration (nonzero)
    sign: int = setting(1, count(-1, 1, note="1 or -1"))  # -1 when the sensor's axis points the other way

    def __post_init__(self) -> None:
        check_domains(self)
        if self.sign not in (1, -1):
            raise ValueError(f"signal {self.message}.{self.signal}: sign must be 1 or -1, not {self.sign}")
        if self.scale == 0.0:
            raise ValueError(f"signal {self.message}.{self.signal}: scale must be nonzero")


@dataclass(frozen=True, kw_only=True)
class EpochMap:
    """What the frames of one epoch share: the sequence counter, the sensor time stamp and their checks.

    Every message of the epoch carries ``counter_signal``; frames with equal counters form one epoch. With no
    counter (``counter_signal = ""``) the epoch must be a single message and ``seq`` counts epochs.
    """

    counter_signal: str = "Counter"
    counter_modulus: int = setting(0, count(0, note="0: 2**(bit length of the counter signal)"))
    time_message: str = ""  # "" = no sensor time stamp (then time_policy must be "receive")
    time_signal: str = ""
    # seconds per raw count; 0: the DBC scale times the unit's factor (us -> 1e-6)
    time_tick_s: float = setting(0.0, at_least(0.0, "s", note="0: from the DBC"))
    time_modulus: int = setting(0, count(0, note="0: 2**(bit length of the time signal)"))
    # sensor time running ahead of the receive time elapsed since the last accepted epoch by more than this
    # rejects the epoch ("time_jump")
    max_time_jump_s: float = setting(0.25, above(0.0, "s"))
    # this many epochs in a row going backwards (a restart), or ahead on one new timeline (a clock that was set):
    # the sensor's new clock is taken
    time_resync_after: int = setting(8, count(1))
    # a pending epoch is rejected ("incomplete_epoch") when a frame arrives more than this after the epoch's first
    # frame (receive time): the frames of one epoch come back to back, and a counter that came round again after
    # an outage must not complete an epoch begun before it
    epoch_timeout_s: float = setting(0.05, above(0.0, "s"))

    def __post_init__(self) -> None:
        check_domains(self)
        if bool(self.time_message) != bool(self.time_signal):
            raise ValueError("time_message and time_signal are given together or not at all")


@dataclass(frozen=True, kw_only=True)
class TriadMap(EpochMap):
    """A three-axis sensor: its axes in the sensor frame ``s``, its status, its mounting rotation ``C_bs``."""

    x: SignalRef
    y: SignalRef
    z: SignalRef
    status_message: str = ""  # "" = no status signal
    status_signal: str = ""
    status_reject_mask: int = setting(0xFFFFFFFF, count(0, 2**64 - 1))  # status bits that reject the epoch
    C_bs: Matrix3 = setting(IDENTITY, within(-1.0, 1.0))  # sensor frame s to body frame b (a rotation)

    def __post_init__(self) -> None:
        super().__post_init__()
        if bool(self.status_message) != bool(self.status_signal):
            raise ValueError("status_message and status_signal are given together or not at all")
        check_rotation(self.C_bs, "C_bs")


@dataclass(frozen=True, kw_only=True)
class GpsMap(EpochMap):
    """A GNSS fix; velocity is optional (all of ``vel_n``, ``vel_e``, ``vel_d`` and ``vel_std``, or none)."""

    lat: SignalRef
    lon: SignalRef
    height: SignalRef
    pos_std_ne: SignalRef
    pos_std_d: SignalRef
    vel_n: SignalRef | None = None
    vel_e: SignalRef | None = None
    vel_d: SignalRef | None = None
    vel_std: SignalRef | None = None
    vel_valid: SignalRef | None = None  # raw nonzero: the velocity is valid
    fix_type: SignalRef | None = None  # raw value, MAVLink GPS_FIX_TYPE numbering; None: taken as 3 (3D)
    num_sats: SignalRef | None = None
    min_fix_type: int = setting(3, count(0, 8))  # a fix below this type is rejected ("no_fix")
    lever_arm_b: Vector3 = setting((0.0, 0.0, 0.0), within(-100.0, 100.0, "m"))  # antenna from the IMU, body frame
    max_time_jump_s: float = setting(10.0, above(0.0, "s"))
    epoch_timeout_s: float = setting(0.5, above(0.0, "s"))

    def __post_init__(self) -> None:
        super().__post_init__()
        vel = (self.vel_n, self.vel_e, self.vel_d, self.vel_std)
        if any(v is None for v in vel) and any(v is not None for v in vel):
            raise ValueError("GPS velocity needs all of vel_n, vel_e, vel_d and vel_std, or none of them")
        if len(self.lever_arm_b) != 3:
            raise ValueError(f"lever_arm_b must be three numbers, not {self.lever_arm_b}")


@dataclass(frozen=True, kw_only=True)
class ArrayMap(EpochMap):
    """An accelerometer array (GFINS): one signal per single-axis accelerometer, in the order of the estimator's
    configured array (``[estimator.accel_array]``), each the specific force along that accelerometer's own
    sensitivity axis (no mounting rotation: the array's axes are stated in the body frame by the estimator's
    configuration). ``version_message``/``version_signal``: a layout version read raw, whose declared DBC range
    says which versions are accepted (``out_of_range`` otherwise)."""

    channels: tuple[SignalRef, ...]
    status_message: str = ""  # "" = no status signal
    status_signal: str = ""
    status_reject_mask: int = setting(0xFFFFFFFF, count(0, 2**64 - 1))  # status bits that reject the epoch
    version_message: str = ""  # "" = no layout version signal
    version_signal: str = ""

    def __post_init__(self) -> None:
        super().__post_init__()
        if bool(self.status_message) != bool(self.status_signal):
            raise ValueError("status_message and status_signal are given together or not at all")
        if bool(self.version_message) != bool(self.version_signal):
            raise ValueError("version_message and version_signal are given together or not at all")
        if not self.channels:
            raise ValueError("an accelerometer array needs at least one channel")


@dataclass(frozen=True, kw_only=True)
class SignalMap:
    """Which messages carry which quantity; a quantity left None is not read from this source."""

    angular_acceleration: TriadMap | None = None
    specific_force: TriadMap | None = None
    angular_rate: TriadMap | None = None
    gps: GpsMap | None = None
    accel_array: ArrayMap | None = None

    def with_triads(self, **changes: Any) -> SignalMap:
        """This map with ``changes`` (:class:`TriadMap` fields, e.g. ``epoch_timeout_s``) made to each IMU triad."""
        triads = (self.angular_acceleration, self.specific_force, self.angular_rate)
        alpha, f, rate = (t and dataclasses.replace(t, **changes) for t in triads)
        return SignalMap(
            angular_acceleration=alpha, specific_force=f, angular_rate=rate, gps=self.gps, accel_array=self.accel_array
        )


@dataclass(frozen=True, kw_only=True)
class BusConfig:
    """How to open the python-can bus (always with ``ignore_config=True``: no ~/.canrc changes a run)."""

    interface: str = "socketcan"  # any python-can interface name: socketcan, virtual, pcan, kvaser, ...
    channel: str = "vcan0"
    # 0: leave the interface's bitrate alone (socketcan sets it with `ip link`)
    bitrate: int = setting(0, count(0, 10_000_000, note="0: as the interface is"))
    data_bitrate: int = setting(0, count(0, 20_000_000, note="0: as the interface is"))  # CAN FD data phase
    fd: bool = False
    receive_own_messages: bool = False
    kernel_filters: bool = True  # receive only the mapped ids (in the kernel where the interface can)
    error_frames: str = "auto"  # "auto": "socketcan" on the socketcan interface, else "generic"
    # first wait before reopening a failed bus; doubles up to reopen_max_s
    reopen_initial_s: float = setting(0.1, within(0.0, 3600.0, "s", lo_open=True))
    reopen_max_s: float = setting(5.0, within(0.0, 3600.0, "s", lo_open=True))
    # SocketCAN: the socket's receive buffer, bytes (the kernel doubles it for its bookkeeping); 0 keeps the
    # kernel's default (net.core.rmem_default). Above net.core.rmem_max only as root (SO_RCVBUFFORCE).
    receive_buffer_bytes: int = setting(0, count(0, 1 << 30, note="0: the kernel's default"))

    def __post_init__(self) -> None:
        check_domains(self)
        if self.error_frames not in ERROR_FRAME_FORMATS:
            raise ValueError(f"error_frames must be one of {ERROR_FRAME_FORMATS}, not {self.error_frames!r}")
        if not self.reopen_initial_s <= self.reopen_max_s:
            raise ValueError("need reopen_initial_s <= reopen_max_s")


def _alphanav_triad(xy: str, z: str, x: str, y: str, zs: str) -> TriadMap:
    return TriadMap(
        x=SignalRef(message=xy, signal=x),
        y=SignalRef(message=xy, signal=y),
        z=SignalRef(message=z, signal=zs),
        time_message=z,
        time_signal="TimeStamp",
        status_message=xy,
        status_signal="Status",
    )


#: The signal map of the shipped alphanav.dbc.
ALPHANAV_SIGNALS = SignalMap(
    angular_acceleration=_alphanav_triad("ANG_ACCEL_XY", "ANG_ACCEL_Z", "AngAccelX", "AngAccelY", "AngAccelZ"),
    specific_force=_alphanav_triad("ACCEL_XY", "ACCEL_Z", "SpecForceX", "SpecForceY", "SpecForceZ"),
    angular_rate=_alphanav_triad("GYRO_XY", "GYRO_Z", "AngRateX", "AngRateY", "AngRateZ"),
    gps=GpsMap(
        lat=SignalRef(message="GPS_LAT", signal="Latitude"),
        lon=SignalRef(message="GPS_LON", signal="Longitude"),
        height=SignalRef(message="GPS_ALT", signal="Height"),
        pos_std_ne=SignalRef(message="GPS_LAT", signal="HorizAcc"),
        pos_std_d=SignalRef(message="GPS_LON", signal="VertAcc"),
        vel_n=SignalRef(message="GPS_VEL", signal="VelN"),
        vel_e=SignalRef(message="GPS_VEL", signal="VelE"),
        vel_d=SignalRef(message="GPS_VEL", signal="VelD"),
        vel_std=SignalRef(message="GPS_ALT", signal="SpeedAcc"),
        vel_valid=SignalRef(message="GPS_VEL", signal="VelValid"),
        fix_type=SignalRef(message="GPS_TIME", signal="FixType"),
        num_sats=SignalRef(message="GPS_TIME", signal="NumSats"),
        time_message="GPS_TIME",
        time_signal="TimeStamp",
    ),
)


def _fd_triad(x: str, y: str, z: str, status: str) -> TriadMap:
    return TriadMap(
        x=SignalRef(message="IMU_EPOCH_FD", signal=x),
        y=SignalRef(message="IMU_EPOCH_FD", signal=y),
        z=SignalRef(message="IMU_EPOCH_FD", signal=z),
        time_message="IMU_EPOCH_FD",
        time_signal="TimeStamp",
        status_message="IMU_EPOCH_FD",
        status_signal=status,
    )


#: The signal map of a sensor that sends each IMU epoch as one CAN FD frame (IMU_EPOCH_FD of alphanav.dbc).
ALPHANAV_FD_SIGNALS = SignalMap(
    angular_acceleration=_fd_triad("AngAccelX", "AngAccelY", "AngAccelZ", "StatusAngAccel"),
    specific_force=_fd_triad("SpecForceX", "SpecForceY", "SpecForceZ", "StatusAccel"),
    angular_rate=_fd_triad("AngRateX", "AngRateY", "AngRateZ", "StatusGyro"),
    gps=ALPHANAV_SIGNALS.gps,
)


#: Channels of the shipped accelerometer-array layout (ACCEL_ARRAY_01_02 .. ACCEL_ARRAY_11_12).
ALPHANAV_ARRAY_MAX_CHANNELS = 12


def alphanav_array_map(n: int) -> ArrayMap:
    """The map of the shipped DBC's accelerometer-array layout (version 1) for a sensor sending ``n`` channels:
    ACCEL_ARRAY_HDR and the first ``ceil(n / 2)`` channel frames, all sharing one Counter."""
    if not 1 <= n <= ALPHANAV_ARRAY_MAX_CHANNELS:
        raise ValueError(
            f"the shipped accelerometer-array layout carries 1 to {ALPHANAV_ARRAY_MAX_CHANNELS} channels, not {n}"
        )
    channels = tuple(
        SignalRef(message=f"ACCEL_ARRAY_{2 * (k // 2) + 1:02d}_{2 * (k // 2) + 2:02d}", signal=f"AccelCh{k + 1:02d}")
        for k in range(n)
    )
    return ArrayMap(
        channels=channels,
        time_message="ACCEL_ARRAY_HDR",
        time_signal="TimeStamp",
        status_message="ACCEL_ARRAY_HDR",
        status_signal="Status",
        version_message="ACCEL_ARRAY_HDR",
        version_signal="LayoutVersion",
    )


@dataclass(frozen=True, kw_only=True)
class CanConfig:
    """One CAN source: its name, DBC, signal map, time policy and bus.

    Time policies (:data:`TIME_POLICIES`): ``"sensor"`` keeps the sensor's clock, ``time = time_sensor +
    time_offset_s``, right when every source of the estimator is on that clock (a sensor unit that stamps
    everything, a simulator); ``"host"`` maps the sensor's clock onto the host's receive clock, ``time =
    time_sensor + offset``, with the offset estimated as the minimum of ``time_receive - time_sensor`` over a
    sliding window of ``sync_window_s`` (the smallest latency is removed), slewed by at most ``sync_slew`` s/s and
    stepped when it moves by more than ``sync_step_s`` (the estimator of :mod:`drivers.clocksync`, shared with
    the MAVLink driver): right when other sources are timed on the host clock too. One offset serves all the
    source's groups (the GPS time stamp of the shipped DBC is on the IMU's clock), and it restarts when the
    sensor clock does. ``"receive"`` takes the receive time itself (its latency and jitter included).
    """

    source: str = "can"  # the samples' `source` and the health report's name
    dbc_path: str = ""  # "" = the shipped alphanav.dbc
    signals: SignalMap = ALPHANAV_SIGNALS
    time_policy: str = "sensor"  # "sensor", "host" or "receive" (see above)
    time_offset_s: float = setting(0.0, any_finite("s"))  # "sensor" only
    sync_window_s: float = setting(10.0, above(0.0, "s"))  # "host": sliding window of the offset estimate
    # "host": largest rate of change of the applied offset
    sync_slew: float = setting(1e-3, Domain(lo=0.0, hi=0.1, lo_open=True, hi_open=True, unit="s/s"))
    # "host": offset changes larger than this are applied at once
    sync_step_s: float = setting(0.5, above(0.0, "s"))
    bus: BusConfig = field(default_factory=BusConfig)
    # with the shipped DBC's layout: also read the first N channels of its accelerometer array (ACCEL_ARRAY_*) as
    # the ``accel_array`` quantity (0: none); a user's DBC maps its channels in [can.signals.accel_array] instead
    array_channels: int = setting(0, count(0, ALPHANAV_ARRAY_MAX_CHANNELS, note="0: no array"))

    def __post_init__(self) -> None:
        check_domains(self)
        if self.array_channels:
            shipped = alphanav_array_map(self.array_channels)
            if self.signals.accel_array is None:  # the shipped layout joins the map (frozen: set once, here)
                object.__setattr__(self, "signals", dataclasses.replace(self.signals, accel_array=shipped))
            elif self.signals.accel_array != shipped:
                raise ValueError(
                    "array_channels reads the shipped accelerometer-array layout; the signal map has its own"
                    " accel_array: set one of them"
                )
        if self.time_policy not in TIME_POLICIES:
            raise ValueError(f"time_policy must be one of {TIME_POLICIES}, not {self.time_policy!r}")
        if self.time_offset_s != 0.0 and self.time_policy != "sensor":
            raise ValueError(f"time_offset_s applies to time_policy 'sensor' only, not {self.time_policy!r}")

    @property
    def dbc(self) -> Path:
        """The DBC file to load."""
        return Path(self.dbc_path) if self.dbc_path else DEFAULT_DBC
