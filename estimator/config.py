"""Estimator configuration: mode, sensor noise, initialization, gates, timing, covariance bounds.

Frozen dataclasses of plain types with units in the field names or documented per field, so that the daemon's
TOML loader maps configuration tables onto them by name. Non-SI inputs (degrees, mg, deg/h) are converted by
the ``from_*`` helpers or at the configuration edge, never inside the filter. Every numeric field declares its
domain (:mod:`estimator.domain`): finite, its sign or range, its unit; a value outside it is refused at
construction, with every such field named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from scipy.special import chdtri, ndtr

from .accel_array import AccelArray, ArrayConfig
from .domain import above, at_least, check_domains, count, setting, within
from .indices import N_STATES, N_STATES_GYRO_BIAS
from .state import Mode


@dataclass(frozen=True, slots=True)
class NoiseConfig:
    """Sensor noise and bias models (eq. 12): additive bias (a random walk) plus white noise.

    Defaults describe an industrial MEMS IMU (ADIS16505-class accelerometers and gyros) and an angular
    accelerometer of comparable grade; replace them with the figures of the sensors in use.
    """

    #: Accelerometer white noise density, m/s^2/sqrt(Hz) (ADIS16505-2: 23 ug/sqrt(Hz) = 2.3e-4).
    accel_noise_density: float = setting(2.3e-4, above(0.0, "m/s^2/sqrt(Hz)"))
    #: Gyro white noise density, rad/s/sqrt(Hz) (ADIS16505-2: 0.0063 deg/s/sqrt(Hz) = 1.1e-4).
    gyro_noise_density: float = setting(1.1e-4, above(0.0, "rad/s/sqrt(Hz)"))
    #: Angular-accelerometer white noise density, rad/s^2/sqrt(Hz).
    angular_accel_noise_density: float = setting(2.0e-3, above(0.0, "rad/s^2/sqrt(Hz)"))
    #: Accelerometer bias random walk, m/s^3/sqrt(Hz).
    accel_bias_random_walk: float = setting(1.0e-5, at_least(0.0, "m/s^3/sqrt(Hz)"))
    #: Gyro bias random walk, rad/s^2/sqrt(Hz) (used in TINS, where the rate-error block is the gyro bias, and in
    #: AAINS with ``EstimatorConfig.gyro_bias_states``, where it drives the ``b_g`` states).
    gyro_bias_random_walk: float = setting(1.0e-6, at_least(0.0, "rad/s^2/sqrt(Hz)"))
    #: Angular-accelerometer bias random walk, rad/s^3/sqrt(Hz).
    angular_accel_bias_random_walk: float = setting(1.0e-5, at_least(0.0, "rad/s^3/sqrt(Hz)"))
    #: Nominal gyro output rate, Hz: converts ``gyro_noise_density`` into the variance of one gyro sample used as
    #: a measurement in AAINS (sigma^2 = density^2 * rate). Propagation never uses it: steps follow time stamps.
    gyro_rate_hz: float = setting(1000.0, within(0.0, 1.0e6, "Hz", lo_open=True))
    #: Gyro scale-factor and cross-axis error, 1-sigma, dimensionless (consumer MEMS ~0.01, industrial ~0.001):
    #: AAINS adds ``(k |omega_gyro|)^2`` to the variance of every gyro measurement, an error that grows with the
    #: rate and that no state holds (0: off, the paper's model).
    gyro_scale_factor_std: float = setting(0.0, within(0.0, 1.0, "1"))
    #: AINS and AAINS: the rate state's integration error over each step, estimated from the second difference of
    #: the angular acceleration (``dt |a_k - 2 a_k-1 + a_k-2| / 12``, the trapezoid's error), times this gain, is
    #: added to the rate error's variance every epoch (0: off, the paper's model). Angular accelerations with
    #: content near the IMU rate (a racing drone's 10 Hz oscillations at 100 Hz) otherwise leave the rate state
    #: 10-40x the gyro noise off.
    rate_integration_error_gain: float = setting(0.0, within(0.0, 100.0, "1"))

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, slots=True)
class InitConfig:
    """Initial position, heading, levelling window and initial 1-sigma uncertainties."""

    #: Initial latitude and longitude, degrees, and height above the WGS84 ellipsoid, m. When
    #: ``position_from_gps`` is true these are replaced by the first GPS fix.
    lat_deg: float = setting(0.0, within(-90.0, 90.0, "deg"))
    lon_deg: float = setting(0.0, within(-180.0, 180.0, "deg"))
    height_m: float = setting(0.0, within(-1.0e4, 1.0e5, "m"))
    position_from_gps: bool = True
    #: Initial heading (yaw), degrees from north, clockwise seen from above.
    heading_deg: float = setting(0.0, within(-360.0, 360.0, "deg"))
    #: Static levelling: roll and pitch from the mean specific force over this window, s (0: start level).
    levelling_window_s: float = setting(1.0, within(0.0, 60.0, "s", note="0: start level"))
    #: Initial 1-sigma uncertainties.
    position_std_m: float = setting(5.0, within(0.0, 1.0e5, "m", lo_open=True))
    velocity_std_mps: float = setting(0.1, within(0.0, 1.0e3, "m/s", lo_open=True))
    level_std_deg: float = setting(0.5, within(0.0, 180.0, "deg", lo_open=True))
    heading_std_deg: float = setting(5.0, within(0.0, 180.0, "deg", lo_open=True))
    angular_rate_std_rps: float = setting(0.01, within(0.0, 100.0, "rad/s", lo_open=True))
    accel_bias_std_mps2: float = setting(0.05, within(0.0, 10.0, "m/s^2", lo_open=True))
    gyro_bias_std_rps: float = setting(1.0e-3, within(0.0, 10.0, "rad/s", lo_open=True))
    angular_accel_bias_std_rps2: float = setting(0.05, within(0.0, 100.0, "rad/s^2", lo_open=True))

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, slots=True)
class GateConfig:
    """Innovation gates. A gate of ``k`` sigma is the chi-square threshold with the tail probability of a
    one-dimensional ``k``-sigma test, for the measurement's dimension (PX4's EKF2 gates GPS at 5 sigma)."""

    gyro_sigma: float = setting(5.0, within(0.0, 100.0, "sigma", lo_open=True))
    gps_position_sigma: float = setting(5.0, within(0.0, 100.0, "sigma", lo_open=True))
    gps_velocity_sigma: float = setting(5.0, within(0.0, 100.0, "sigma", lo_open=True))
    #: Reset position and velocity to GPS when every GPS position update over this long was rejected, s.
    gps_reset_after_s: float = setting(5.0, above(0.0, "s"))
    #: AAINS: reset the angular rate (and its bias's correlations) to the gyro when every gyro update over
    #: this long was rejected, s. The gyro is then trusted over the integrated angular acceleration.
    gyro_reset_after_s: float = setting(0.2, above(0.0, "s"))
    #: AAINS: the normalized gyro innovations, averaged per axis over ``gyro_bias_watch_s`` (an exponential
    #: average), are zero-mean with a standard deviation of ``1 / sqrt(2 rate tau)`` (0.07 at 1 kHz and 0.1 s)
    #: for a consistent filter. A mean beyond ``gyro_bias_alarm`` means an angular-accelerometer bias changed:
    #: its 1-sigma is raised to ``angular_accel_bias_relearn_std_rps2`` so that the gyro updates learn the new
    #: bias, and the alarm rests for ``gyro_bias_watch_s`` (0: off).
    gyro_bias_watch_s: float = setting(0.1, at_least(0.0, "s", note="0: off"))
    gyro_bias_alarm: float = setting(0.5, above(0.0, "(normalized innovation mean)"))
    angular_accel_bias_relearn_std_rps2: float = setting(0.5, above(0.0, "rad/s^2"))
    #: AAINS with the 18-state model (no gyro bias state): the attitude corrections of the GPS updates, summed in
    #: body axes over ``unmodelled_gyro_bias_window_s``, estimate the gyro bias the rate state carries (it follows
    #: the biased gyro, so the attitude drifts by the bias). Beyond ``unmodelled_gyro_bias_alarm_dph`` on an axis
    #: ``Health.GYRO_BIAS_UNMODELLED`` is raised until a window stays below half of it (0: off).
    unmodelled_gyro_bias_window_s: float = setting(10.0, above(0.0, "s"))
    unmodelled_gyro_bias_alarm_dph: float = setting(300.0, at_least(0.0, "deg/h", note="0: off"))

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, slots=True)
class TimingConfig:
    """Time handling: epoch synchronization, refusal bounds, timeouts."""

    #: Samples whose times differ by less than this belong to the same epoch, s.
    sync_tolerance_s: float = setting(5.0e-5, within(0.0, 0.1, "s", lo_open=True))
    #: A step longer than this is a time jump: the sample is refused and counted, s.
    max_step_s: float = setting(0.1, within(0.0, 10.0, "s", lo_open=True))
    #: GPS fixes older than the current epoch by more than this are refused, s.
    max_gps_delay_s: float = setting(0.5, at_least(0.0, "s"))
    #: Flag dead reckoning after this long without position or velocity aiding, s.
    dead_reckoning_after_s: float = setting(1.0, above(0.0, "s"))
    #: AAINS: flag a gyro timeout after this long without a gyro sample, s.
    gyro_timeout_s: float = setting(0.1, above(0.0, "s"))
    #: A gap in the IMU data longer than this ends the solution: the estimator aligns again, s (coasting for
    #: longer would be a guess, not navigation).
    max_coast_s: float = setting(5.0, above(0.0, "s"))
    #: Across a gap in the IMU data (a time jump) the solution coasts at constant velocity and rate; the
    #: unknown motion during the gap is taken as an acceleration and an angular rate of these 1-sigma values
    #: (m/s^2, rad/s), so that the covariance after the gap covers what the vehicle may have done.
    gap_accel_std_mps2: float = setting(2.0, at_least(0.0, "m/s^2"))
    gap_angular_rate_std_rps: float = setting(0.2, at_least(0.0, "rad/s"))

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, slots=True)
class CovarianceConfig:
    """Covariance handling."""

    #: Propagate the covariance every N mechanization epochs (1: every epoch), with the transition over the
    #: N epochs taken at the latest solution.
    propagation_decimation: int = setting(2, count(1, 100000))
    #: AAINS: fuse the gyro every N epochs, with the mean of the N epochs' residuals (omega_AAINS - omega_gyro)
    #: and R / N: the same information as N updates while the rate error changes little over N epochs (the
    #: measured effect of the default: ``docs/design.md``, Estimator).
    gyro_update_decimation: int = setting(2, count(1, 100000))
    #: Upper bounds of the 1-sigma of each block; a larger variance is clipped and flagged.
    max_position_std_m: float = setting(1.0e5, above(0.0, "m"))
    max_velocity_std_mps: float = setting(1.0e3, above(0.0, "m/s"))
    max_attitude_std_rad: float = setting(math.pi, above(0.0, "rad"))
    max_angular_rate_std_rps: float = setting(100.0, above(0.0, "rad/s"))
    max_accel_bias_std_mps2: float = setting(10.0, above(0.0, "m/s^2"))
    max_angular_accel_bias_std_rps2: float = setting(100.0, above(0.0, "rad/s^2"))
    #: Publish the full 18x18 covariance in every state (large); the 1-sigma values are always published.
    publish_full: bool = False

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, slots=True)
class LimitsConfig:
    """Sensor measurement ranges, for clipping detection (0 disables the check), and the bounds of a plausible
    solution: beyond them the solution is a numerical fault and the estimator realigns."""

    accel_range_mps2: float = setting(0.0, at_least(0.0, "m/s^2", note="0: no clipping check"))
    gyro_range_rps: float = setting(0.0, at_least(0.0, "rad/s", note="0: no clipping check"))
    angular_accel_range_rps2: float = setting(0.0, at_least(0.0, "rad/s^2", note="0: no clipping check"))
    #: Speed over the Earth and height beyond which the solution has diverged (orbital speed is 7.8 km/s).
    max_speed_mps: float = setting(1.0e4, above(0.0, "m/s"))
    max_abs_height_m: float = setting(1.0e6, above(0.0, "m"))

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, slots=True)
class RecoveryConfig:
    """Alignment and recovery in motion (:mod:`estimator.recovery`): a Gaussian sum of yaw filters runs beside the
    estimator on the IMU and GPS velocity; when GPS velocity has been rejected persistently its attitude replaces
    the estimator's (``realigns.attitude``, ``Health.ATTITUDE_RESET``)."""

    #: Run the yaw filters and reset the attitude from them (false: position and velocity resets only).
    enabled: bool = True
    #: Reset the attitude when no GPS velocity was accepted for this long, s.
    attitude_reset_after_s: float = setting(2.0, above(0.0, "s"))
    #: ... and the yaw filters' attitude differs from the estimator's by more than this, deg (a smaller difference
    #: would not explain the rejections: the attitude is kept).
    min_attitude_difference_deg: float = setting(5.0, at_least(0.0, "deg"))
    #: ... or GPS velocity is accepted but the two headings disagree by more than this many combined sigmas (the
    #: yaw filters' 1-sigma taken as at least ``reset_heading_std_min_deg``) for ``attitude_reset_after_s`` (0: off,
    #: the default: the yaw filters' variance is optimistic, and on car-figure8 this reset a converging TINS and
    #: AAINS to a heading 20 deg off).
    heading_consistency_sigma: float = setting(0.0, at_least(0.0, "sigma", note="0: off"))
    #: ... provided the yaw filters' own 1-sigma is below this, deg (a bank still settling is often 20 deg off).
    heading_consistency_gsf_std_deg: float = setting(3.0, above(0.0, "deg"))
    #: 1-sigma of roll and pitch after a reset, deg (the yaw filters' tilt is a complementary filter's).
    reset_level_std_deg: float = setting(5.0, above(0.0, "deg"))
    #: Lower bound of the heading 1-sigma after a reset, deg (the yaw filters' own variance is optimistic).
    reset_heading_std_min_deg: float = setting(5.0, above(0.0, "deg"))
    #: Rate at which the yaw filters are stepped with the mean IMU inputs of each step, Hz (each step costs about
    #: 80 us of Python on this machine: at 50 Hz that is 0.4 % of a core; Rodrigues steps keep a racing drone's
    #: 28 rad/s flips exact).
    filter_rate_hz: float = setting(50.0, within(0.0, 1.0e4, "Hz", lo_open=True))
    #: A start is in motion when the first GPS fix is faster than this, m/s: levelling then sees the vehicle's
    #: acceleration as well as gravity, so the initial level and heading 1-sigma become the two below.
    moving_speed_mps: float = setting(1.0, at_least(0.0, "m/s"))
    moving_level_std_deg: float = setting(10.0, above(0.0, "deg"))
    moving_heading_std_deg: float = setting(30.0, above(0.0, "deg"))
    #: Heading from the GPS course over ground (:mod:`estimator.aid_sources.course`), 1-sigma, deg: the sideslip of
    #: a vehicle that heads along its track (a car: 2); every fix faster than ``course_min_speed_mps`` is a heading
    #: measurement, and when all of them were rejected for ``attitude_reset_after_s`` the heading is set to the
    #: course. 0 (the default): off, as it must be for a vehicle that moves sideways (a multirotor). What holds
    #: AINS's heading in motion (its rate, integrated from the angular accelerometer, walks off).
    course_heading_std_deg: float = setting(0.0, within(0.0, 90.0, "deg", note="0: off"))
    course_min_speed_mps: float = setting(3.0, above(0.0, "m/s"))

    def __post_init__(self) -> None:
        check_domains(self)


@dataclass(frozen=True, slots=True)
class EstimatorConfig:
    """Everything the estimator needs. ``mode`` selects TINS, AINS, AAINS or GFINS; GPS is fused in every mode when
    ``use_gps`` is true. GFINS needs ``accel_array`` (its geometry is checked here, at load: rank and conditioning
    of H, :class:`~estimator.accel_array.AccelArray`); each accelerometer of the array has the ``noise``
    accelerometer figures and the ``init`` accelerometer bias 1-sigma. ``gyro_bias_states`` (AAINS only) selects
    the 21-state error model with the gyro bias ``b_g`` (a random walk of ``noise.gyro_bias_random_walk``, initial
    1-sigma ``init.gyro_bias_std_rps``; the gyro reads ``omega + b_g + noise``); false keeps the paper's 18 states
    (eq. 10), which assume a bias-free gyro.
    """

    mode: Mode = Mode.AAINS
    use_gps: bool = True
    gyro_bias_states: bool = False
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    init: InitConfig = field(default_factory=InitConfig)
    gates: GateConfig = field(default_factory=GateConfig)
    timing: TimingConfig = field(default_factory=TimingConfig)
    covariance: CovarianceConfig = field(default_factory=CovarianceConfig)
    limits: LimitsConfig = field(default_factory=LimitsConfig)
    #: Which implementation runs each IMU epoch's hot path (:mod:`estimator.kernel`): ``"auto"`` the compiled
    #: kernel when it loads, else the numpy reference (the reason is in ``Estimator.kernel_status``); ``"numpy"``
    #: the reference; ``"c"`` the kernel or an error. The environment variable ``ALPHANAV_KERNEL`` overrides it.
    kernel: str = "auto"
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    #: GFINS: the accelerometer array (positions and sensitivity axes); in AAINS it replaces the triads ("GFINS +
    #: gyro", the gyro aiding the derived angular acceleration); ignored by TINS and AINS.
    accel_array: ArrayConfig | None = None

    def __post_init__(self) -> None:
        # accept "AAINS" from configuration files as well as Mode.AAINS
        object.__setattr__(self, "mode", Mode(self.mode))
        if self.mode is Mode.GFINS and self.accel_array is None:
            raise ValueError("mode GFINS needs accel_array (the accelerometers' positions and axes)")
        if self.accel_array is not None:
            AccelArray(self.accel_array)  # refuses a rank-deficient or badly conditioned geometry, with numbers
        if self.kernel not in ("auto", "numpy", "c"):
            raise ValueError(f"kernel must be auto, numpy or c, not {self.kernel!r}")
        if self.gyro_bias_states and self.accel_array is not None:
            raise ValueError("gyro_bias_states with an accel_array is not implemented (GFINS + gyro has 18 states)")
        if self.gyro_bias_states and self.mode is not Mode.AAINS:
            what = "its rate-error block is the gyro bias" if self.mode is Mode.TINS else "it uses no gyro"
            raise ValueError(
                f"gyro_bias_states applies to mode AAINS only; {self.mode.value} estimates no b_g ({what})"
            )

    @property
    def n_states(self) -> int:
        """The size of the error state: 18 (eq. 10), or 21 with ``gyro_bias_states``."""
        return N_STATES_GYRO_BIAS if self.gyro_bias_states else N_STATES


def chi2_threshold(sigma: float, dof: int) -> float:
    """Chi-square threshold with the two-sided tail probability of a ``sigma``-sigma normal test.

    ``scipy.special``'s functions are what ``scipy.stats.norm.sf`` and ``chi2.isf`` evaluate (the same numbers);
    importing them alone costs half as long as ``scipy.stats``, which every process that starts an estimator pays.
    """
    tail = 2.0 * float(ndtr(-sigma))
    return float(chdtri(dof, tail))
