"""The navigation state: what the estimator hands to the bridge after every epoch."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from enum import StrEnum

from .health import health_names
from .indices import BLOCKS
from .samples import Vector3


class Mode(StrEnum):
    """Estimator architecture (DESIGN.md); a string enum, so it round-trips through configuration and JSON."""

    #: Accelerometers and gyros; the gyro rate drives the attitude (eq. 1).
    TINS = "TINS"
    #: Accelerometers and angular accelerometers; omega_ib_b is a state integrated from alpha (eq. 8, 9).
    AINS = "AINS"
    #: AINS mechanization with gyros as external measurements (eq. 13).
    AAINS = "AAINS"
    #: Gyro-free: an array of N >= 6 accelerometers gives alpha and f (eq. 4-6), then the AINS path (eq. 7).
    GFINS = "GFINS"


@dataclass(frozen=True, slots=True)
class TestRatios:
    """Innovation test ratios of the latest update of each kind: NIS divided by the gate threshold.

    A ratio above 1 means the update was rejected. None when that kind of update has not happened yet.
    """

    __test__ = False  # not a pytest test class, despite the name

    gyro: float | None = None
    gps_position: float | None = None
    gps_velocity: float | None = None


@dataclass(frozen=True, slots=True)
class NavState:
    """A navigation solution at one epoch.

    Attributes
    ----------
    time : float
        Estimator time of validity, s (the time base of the samples).
    seq : int
        Sequence number of this state, from 0, +1 per state emitted; a subscriber detects gaps with it.
    mode : Mode
    lat, lon : float
        Geodetic latitude and longitude of the IMU, rad.
    height : float
        Height above the WGS84 ellipsoid, m.
    v_eb_n : Vector3
        Velocity over the Earth, NED, m/s.
    q_nb : tuple of 4 floats
        Attitude, body to NED, scalar first (w, x, y, z).
    omega_ib_b : Vector3
        Angular rate, rad/s, body (bias-corrected estimate).
    alpha_ib_b : Vector3
        Angular acceleration, rad/s^2, body (bias-corrected measurement in AINS/AAINS; in TINS the
        difference quotient of successive gyro rates).
    accel_bias_b : Vector3
        Estimated accelerometer bias, m/s^2, body.
    angular_accel_bias_b : Vector3
        Estimated angular-accelerometer bias, rad/s^2, body (zero in TINS).
    gyro_bias_b : Vector3
        Estimated gyro bias, rad/s, body (TINS, and AAINS with the 21-state model; zero otherwise).
    std : tuple of 18 floats
        1-sigma of every error state, in the order and units of :mod:`estimator.indices`.
    covariance : tuple of 324 floats or None
        The full 18x18 error covariance, row major, when requested in the configuration (with the 21-state model:
        its leading 18x18 block).
    health : int
        Bit set of :class:`estimator.health.Health`.
    test_ratios : TestRatios
    gyro_bias_std_b : Vector3 or None
        AAINS with the 21-state model: the 1-sigma of the gyro bias estimate, rad/s, body (not in the wire
        schema v1, whose ``std`` carries the 18 states of eq. 10). None otherwise.
    """

    time: float
    seq: int
    mode: Mode
    lat: float
    lon: float
    height: float
    v_eb_n: Vector3
    q_nb: tuple[float, float, float, float]
    omega_ib_b: Vector3
    alpha_ib_b: Vector3
    accel_bias_b: Vector3
    angular_accel_bias_b: Vector3
    gyro_bias_b: Vector3
    std: tuple[float, ...]
    health: int
    test_ratios: TestRatios
    covariance: tuple[float, ...] | None = None
    gyro_bias_std_b: Vector3 | None = None

    def std_of(self, block: str) -> Vector3:
        """The three 1-sigma values of one error-state block by name (``"dp_n"``, ``"b_alpha"``, ...)."""
        s = BLOCKS[block]
        a, b, c = self.std[s]
        return (a, b, c)

    def euler(self) -> Vector3:
        """Roll, pitch, yaw in rad (aerospace z-y-x sequence), from ``q_nb``."""
        w, x, y, z = self.q_nb
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return (roll, pitch, yaw)

    def health_names(self) -> list[str]:
        """Names of the health flags set in this state."""
        return health_names(self.health)


# A frozen dataclass's __init__ sets each of NavState's 18 fields through object.__setattr__ (about 3 us per state
# here, a fifth of an epoch on the compiled kernel). nav_state builds the same object at a fifth of that: an instance
# of _NavStateLayout, a plain class with NavState's slots in the same order (so the same memory layout), is filled by
# ordinary slot stores and then becomes a NavState by __class__ assignment, which CPython allows between classes of
# one layout (it checks the slots, sizes and flags, and raises otherwise). The object is the same frozen NavState
# (tests/estimator/test_state.py). Where the assignment is refused, the slots' own setters do it (1.4 against 0.6 us).
_FIELDS = tuple(f.name for f in fields(NavState))
if NavState.__slots__ != _FIELDS:  # pragma: no cover - a field added without a slot, or in another order
    raise RuntimeError("NavState's fields and slots differ")


class _NavStateLayout:
    """NavState's slots, in its order, without the frozen dataclass's ``__setattr__`` (see above)."""

    __slots__ = NavState.__slots__

    def __init__(
        self,
        time: float,
        seq: int,
        mode: Mode,
        lat: float,
        lon: float,
        height: float,
        v_eb_n: Vector3,
        q_nb: tuple[float, float, float, float],
        omega_ib_b: Vector3,
        alpha_ib_b: Vector3,
        accel_bias_b: Vector3,
        angular_accel_bias_b: Vector3,
        gyro_bias_b: Vector3,
        std: tuple[float, ...],
        health: int,
        test_ratios: TestRatios,
        covariance: tuple[float, ...] | None,
        gyro_bias_std_b: Vector3 | None,
    ) -> None:
        self.time = time
        self.seq = seq
        self.mode = mode
        self.lat = lat
        self.lon = lon
        self.height = height
        self.v_eb_n = v_eb_n
        self.q_nb = q_nb
        self.omega_ib_b = omega_ib_b
        self.alpha_ib_b = alpha_ib_b
        self.accel_bias_b = accel_bias_b
        self.angular_accel_bias_b = angular_accel_bias_b
        self.gyro_bias_b = gyro_bias_b
        self.std = std
        self.health = health
        self.test_ratios = test_ratios
        self.covariance = covariance
        self.gyro_bias_std_b = gyro_bias_std_b


(
    _set_time, _set_seq, _set_mode, _set_lat, _set_lon, _set_height, _set_v, _set_q, _set_omega, _set_alpha,
    _set_b_a, _set_b_alpha, _set_b_g, _set_std, _set_health, _set_ratios, _set_cov, _set_bg_std,
) = (getattr(NavState, name).__set__ for name in _FIELDS)  # fmt: skip
_new = object.__new__


def _nav_state_by_setters(
    time: float,
    seq: int,
    mode: Mode,
    lat: float,
    lon: float,
    height: float,
    v_eb_n: Vector3,
    q_nb: tuple[float, float, float, float],
    omega_ib_b: Vector3,
    alpha_ib_b: Vector3,
    accel_bias_b: Vector3,
    angular_accel_bias_b: Vector3,
    gyro_bias_b: Vector3,
    std: tuple[float, ...],
    health: int,
    test_ratios: TestRatios,
    covariance: tuple[float, ...] | None,
    gyro_bias_std_b: Vector3 | None,
) -> NavState:
    """:func:`nav_state` where ``__class__`` assignment is refused: every slot through its own setter."""
    s = _new(NavState)
    _set_time(s, time)
    _set_seq(s, seq)
    _set_mode(s, mode)
    _set_lat(s, lat)
    _set_lon(s, lon)
    _set_height(s, height)
    _set_v(s, v_eb_n)
    _set_q(s, q_nb)
    _set_omega(s, omega_ib_b)
    _set_alpha(s, alpha_ib_b)
    _set_b_a(s, accel_bias_b)
    _set_b_alpha(s, angular_accel_bias_b)
    _set_b_g(s, gyro_bias_b)
    _set_std(s, std)
    _set_health(s, health)
    _set_ratios(s, test_ratios)
    _set_cov(s, covariance)
    _set_bg_std(s, gyro_bias_std_b)
    return s


def _nav_state_by_layout(
    time: float,
    seq: int,
    mode: Mode,
    lat: float,
    lon: float,
    height: float,
    v_eb_n: Vector3,
    q_nb: tuple[float, float, float, float],
    omega_ib_b: Vector3,
    alpha_ib_b: Vector3,
    accel_bias_b: Vector3,
    angular_accel_bias_b: Vector3,
    gyro_bias_b: Vector3,
    std: tuple[float, ...],
    health: int,
    test_ratios: TestRatios,
    covariance: tuple[float, ...] | None,
    gyro_bias_std_b: Vector3 | None,
) -> NavState:
    s = _NavStateLayout(
        time, seq, mode, lat, lon, height, v_eb_n, q_nb, omega_ib_b, alpha_ib_b, accel_bias_b,
        angular_accel_bias_b, gyro_bias_b, std, health, test_ratios, covariance, gyro_bias_std_b,
    )  # fmt: skip
    s.__class__ = NavState  # type: ignore[assignment]
    return s  # type: ignore[return-value]


def _layout_assignable() -> bool:
    probe = _NavStateLayout(*([None] * len(_FIELDS)))  # type: ignore[arg-type]
    try:
        probe.__class__ = NavState  # type: ignore[assignment]
    except TypeError:  # pragma: no cover - another interpreter, or a NavState with another layout
        return False
    return True


#: ``NavState(...)`` with every field given, in field order, at a fifth of the cost (the estimator's output at 1 kHz);
#: equal to the dataclass's own construction (``tests/estimator/test_state.py``).
nav_state = _nav_state_by_layout if _layout_assignable() else _nav_state_by_setters


class _TestRatiosLayout:
    """TestRatios's slots, in its order, without the frozen dataclass's ``__setattr__`` (as for NavState above)."""

    __slots__ = TestRatios.__slots__

    def __init__(self, gyro: float | None, gps_position: float | None, gps_velocity: float | None) -> None:
        self.gyro = gyro
        self.gps_position = gps_position
        self.gps_velocity = gps_velocity


def _test_ratios_by_layout(gyro: float | None, gps_position: float | None, gps_velocity: float | None) -> TestRatios:
    s = _TestRatiosLayout(gyro, gps_position, gps_velocity)
    s.__class__ = TestRatios  # type: ignore[assignment]
    return s  # type: ignore[return-value]


def _test_ratios_assignable() -> bool:
    if TestRatios.__slots__ != tuple(f.name for f in fields(TestRatios)):  # pragma: no cover - a field added
        return False
    probe = _TestRatiosLayout(None, None, None)
    try:
        probe.__class__ = TestRatios  # type: ignore[assignment]
    except TypeError:  # pragma: no cover - another interpreter, or another layout
        return False
    return True


#: ``TestRatios(gyro, gps_position, gps_velocity)`` at a fraction of the frozen dataclass's cost (a new one at every
#: AAINS gyro update, every other epoch); equal to the dataclass's own (``tests/estimator/test_state.py``).
test_ratios = _test_ratios_by_layout if _test_ratios_assignable() else TestRatios
