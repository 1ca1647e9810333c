"""Typed, immutable sensor samples: what drivers hand to the estimator.

Every sample carries

- ``time`` (s): time of validity on the estimator's common time base; the estimator steps by its differences;
- ``time_sensor`` (s or None): the sensor's own time stamp on its own clock, when the sensor sends one;
- ``time_receive`` (s): when the host received it, on the host's monotonic clock;
- ``source`` (str): the configured name of the source (a CAN bus, a MAVLink link, a log file, the simulator);
- ``seq`` (int): the source's sequence number of the epoch this sample belongs to (unwrapped, monotonic).

Vectors are tuples of floats, already in the body frame ``b`` (drivers apply the mounting rotation ``C_bs``),
in SI units. Tuples keep the samples immutable and cheap to build at tens of thousands per second.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypeAlias

Vector3: TypeAlias = tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class SpecificForce:
    """Accelerometer triad: specific force ``f_ib_b`` in m/s^2, body frame FRD."""

    time: float
    f_ib_b: Vector3
    time_sensor: float | None = None
    time_receive: float = 0.0
    source: str = ""
    seq: int = 0


@dataclass(frozen=True, slots=True)
class AngularRate:
    """Gyro triad: angular rate ``omega_ib_b`` in rad/s, body frame FRD."""

    time: float
    omega_ib_b: Vector3
    time_sensor: float | None = None
    time_receive: float = 0.0
    source: str = ""
    seq: int = 0


@dataclass(frozen=True, slots=True)
class AngularAcceleration:
    """Angular-accelerometer triad: angular acceleration ``alpha_ib_b`` in rad/s^2, body frame FRD."""

    time: float
    alpha_ib_b: Vector3
    time_sensor: float | None = None
    time_receive: float = 0.0
    source: str = ""
    seq: int = 0


@dataclass(frozen=True, slots=True)
class GpsFix:
    """A GNSS fix at the antenna.

    Attributes
    ----------
    lat, lon : float
        Geodetic latitude and longitude of the antenna, rad (WGS84).
    height : float
        Height of the antenna above the WGS84 ellipsoid, m.
    pos_std_ne, pos_std_d : float
        1-sigma horizontal (per axis) and vertical position uncertainty, m.
    v_eb_n : Vector3 or None
        Antenna velocity over the Earth in NED, m/s, when the receiver reports it.
    vel_std : float or None
        1-sigma velocity uncertainty per axis, m/s (required when ``v_eb_n`` is given).
    fix_type : int
        0 no fix, 1 dead reckoning only, 2 2D, 3 3D, 4 DGPS, 5 RTK float, 6 RTK fixed (MAVLink GPS_FIX_TYPE
        numbering up to 6).
    num_sats : int
        Satellites used.
    lever_arm_b : Vector3
        Antenna position relative to the IMU, body frame, m (from configuration; drivers fill it in).
    """

    time: float
    lat: float
    lon: float
    height: float
    pos_std_ne: float
    pos_std_d: float
    v_eb_n: Vector3 | None = None
    vel_std: float | None = None
    fix_type: int = 3
    num_sats: int = 0
    lever_arm_b: Vector3 = (0.0, 0.0, 0.0)
    time_sensor: float | None = None
    time_receive: float = 0.0
    source: str = ""
    seq: int = 0


@dataclass(frozen=True, slots=True)
class AccelArraySample:
    """One epoch of an accelerometer array (GFINS, eq. 3's ``Y``): ``f_k`` of every accelerometer along its own
    sensitivity axis, m/s^2, in the order of the configured array (:class:`estimator.accel_array.ArrayConfig`)."""

    time: float
    f_k: tuple[float, ...]
    time_sensor: float | None = None
    time_receive: float = 0.0
    source: str = ""
    seq: int = 0


Sample: TypeAlias = SpecificForce | AngularRate | AngularAcceleration | GpsFix | AccelArraySample

#: The sample classes by the short name used in counters, logs and configuration.
SAMPLE_KINDS: dict[str, type] = {
    "specific_force": SpecificForce,
    "angular_rate": AngularRate,
    "angular_acceleration": AngularAcceleration,
    "gps": GpsFix,
    "accel_array": AccelArraySample,
}


def sample_kind(sample: Sample) -> str:
    """The short name of a sample's kind (``"specific_force"``, ``"angular_rate"``, ...)."""
    return _KIND_OF[type(sample)]


_KIND_OF: dict[type, str] = {cls: name for name, cls in SAMPLE_KINDS.items()}


def is_finite_vector(v: Vector3) -> bool:
    """True when all three components are finite numbers."""
    return math.isfinite(v[0]) and math.isfinite(v[1]) and math.isfinite(v[2])
