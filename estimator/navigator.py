"""The estimator's front object: samples in, navigation states out.

``Estimator(config).step(sample)`` takes one sample at a time, in time order, and returns a
:class:`~estimator.state.NavState` after every IMU epoch it integrates (None otherwise).

Epochs. The driving inputs of an epoch are the specific force plus the angular acceleration (AINS, AAINS) or the
angular rate (TINS); in AAINS the gyro rate of the same epoch is a measurement (eq. 13). Samples whose times agree
within ``timing.sync_tolerance_s`` belong to one epoch. An epoch is integrated as soon as its driving inputs (and,
in AAINS, its gyro while the gyro stream is alive) are in; when a sample of a later epoch arrives first, the
pending epoch is integrated with what it has, a missing driving input held from the previous epoch
(``INPUT_HELD``, counted).

Refusals. A sample older than the last integrated epoch (``out_of_order``), a second sample of the same kind for
one epoch (``duplicate``), a step longer than ``timing.max_step_s`` (``time_jump``), a non-finite value
(``not_finite``), a GPS fix without a 3D fix (``no_3d_fix``) or too old (``gps_too_old``) is refused, counted and
flagged, never integrated. After a time jump the estimator continues from the new time: the state is not
propagated across the gap, but its covariance grows by the process noise of the gap.

Aiding. The AAINS gyro, GPS position and GPS velocity are aiding sources (:mod:`estimator.aid_sources`): each
decides what to fuse, gates, times out and resets, and keeps its status record; the estimator assembles the
epochs, predicts, and corrects the solution with every accepted update (:meth:`Estimator.fuse`).

Deterministic: the same samples in the same order give bit-identical states.

Compiled kernel. When :mod:`estimator.kernel` loads (``config.kernel``, ``ALPHANAV_KERNEL``), each epoch's
mechanization, covariance propagation, gyro update and sigmas, and the GPS updates' models, update and correction,
run in C (:class:`~estimator.kernel.path.KernelPath`); the code here stays the reference, which the kernel matches
to rounding (docs/estimator-kernel.md). ``kernel_status`` says which path runs and why. On the kernel path,
``nom``, the biases and ``kf.P`` mirror the kernel after every step: read them freely, but changes made to them
from outside the estimator are not seen by the kernel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from math import isfinite

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from . import earth, error_model, gfins, kernel, measurements
from .accel_array import AccelArray
from .aid_sources import CourseHeadingAiding, GpsPositionAiding, GpsVelocityAiding, GyroAiding
from .config import EstimatorConfig
from .health import Health
from .indices import BA, BALPHA, BG, DOMEGA, DP, DV, EPS, N_STATES
from .initialization import initial_covariance, initial_std, level_attitude
from .kalman import CovarianceFilter, UpdateResult
from .kernel.block import BlockRunner
from .kernel.path import KernelPath
from .mechanization import Nominal, frame_rates, step_ains, step_tins
from .recovery import AttitudeRecovery, reset_attitude
from .rotation import cross, qexp, qmul, qnormalize, qrotate
from .samples import (
    AccelArraySample,
    AngularAcceleration,
    AngularRate,
    GpsFix,
    Sample,
    SpecificForce,
    Vector3,
    is_finite_vector,
)
from .state import Mode, NavState, TestRatios, nav_state, test_ratios

Array = NDArray[np.float64]
ZERO3: Vector3 = (0.0, 0.0, 0.0)

# health bits as plain ints: IntFlag arithmetic costs microseconds per operation
_COVARIANCE_FAULT = Health.COVARIANCE_FAULT.value
_DEAD_RECKONING = Health.DEAD_RECKONING.value
_IMU_CLIPPING = Health.IMU_CLIPPING.value
_INPUT_HELD = Health.INPUT_HELD.value
_NUMERICAL_FAULT = Health.NUMERICAL_FAULT.value
_SAMPLE_REFUSED = Health.SAMPLE_REFUSED.value
_ATTITUDE_RESET = Health.ATTITUDE_RESET.value
_GYRO_BIAS_UNMODELLED = Health.GYRO_BIAS_UNMODELLED.value
_DPH = math.pi / 180.0 / 3600.0  # rad/s per deg/h

#: Called after every measurement update: (name, time, residual z, innovation covariance S, result).
UpdateHook = Callable[[str, float, Array, Array | None, UpdateResult], None]


@dataclass(frozen=True, slots=True)
class InitialState:
    """An explicit initial state, instead of levelling (simulation, analysis, a warm restart).

    ``std`` gives the initial 1-sigma of every error state (18 values in the order of :mod:`estimator.indices`, 21
    with ``gyro_bias_states``); None takes them from ``config.init``. ``f_ib_b``, ``alpha_ib_b`` and
    ``omega_gyro_b`` are the true (bias-free) sensor inputs at ``time`` when they are known (a simulation): the
    first step then starts from them; otherwise it takes its own end inputs as constant over the step.
    """

    time: float
    lat: float
    lon: float
    height: float
    v_eb_n: Vector3 = ZERO3
    q_nb: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    omega_ib_b: Vector3 = ZERO3
    accel_bias_b: Vector3 = ZERO3
    angular_accel_bias_b: Vector3 = ZERO3
    gyro_bias_b: Vector3 = ZERO3
    std: tuple[float, ...] | None = None
    f_ib_b: Vector3 | None = None
    alpha_ib_b: Vector3 | None = None
    omega_gyro_b: Vector3 | None = None


@dataclass(slots=True)
class _Pending:
    """The epoch being assembled."""

    time: float
    f: Vector3 | None = None
    drive: Vector3 | None = None  # alpha (AINS, AAINS) or omega (TINS), raw
    gyro: Vector3 | None = None  # AAINS measurement, raw


@dataclass(slots=True)
class _Alignment:
    """Samples collected for static levelling."""

    start: float | None = None
    f_sum: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    f_n: int = 0
    w_sum: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    w_n: int = 0
    fix: GpsFix | None = None


_SAMPLE_CLASSES = (SpecificForce, AngularAcceleration, AngularRate, GpsFix, AccelArraySample)


def _sub(a: Vector3, b: Vector3) -> Vector3:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _add(a: Vector3, b: Vector3) -> Vector3:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


class Estimator:
    """TINS, AINS or AAINS navigation from samples, with optional GPS aiding.

    Parameters
    ----------
    config : EstimatorConfig
    initial : InitialState, optional
        Start from this state instead of aligning (static levelling) first.
    on_update : callable, optional
        Called after every measurement update with ``(name, time, z, S, result)``, for consistency analysis.

    Attributes
    ----------
    gyro, gps_position, gps_velocity
        The aiding sources (:mod:`estimator.aid_sources`): each decides what to fuse, gates, times out and
        resets, and keeps its :class:`~estimator.aid_sources.AidSourceStatus` in ``.status``. The estimator
        keeps the epoch loop, the prediction and the correction (:meth:`fuse`).
    """

    def __init__(
        self, config: EstimatorConfig, *, initial: InitialState | None = None, on_update: UpdateHook | None = None
    ) -> None:
        self.config = config
        self.mode = config.mode
        self._on_update = on_update
        #: 18 error states, or 21 with the gyro bias (AAINS, ``config.gyro_bias_states``)
        self._gbs = config.gyro_bias_states
        self._n = n = config.n_states
        #: GFINS: the accelerometer array (H and its pseudo-inverse, built once; the geometry checked at load).
        #: AAINS with an array is "GFINS + gyro": the derived alpha and f, the gyro as its measurement (eq. 13).
        self.array: AccelArray | None = None
        if config.accel_array is not None and config.mode in (Mode.GFINS, Mode.AAINS):
            self.array = AccelArray(config.accel_array)
            self._q_c = gfins.process_noise_diagonal(config.noise, self.array)
        else:
            self._q_c = error_model.process_noise_diagonal(config.noise, config.mode, self._gbs)
        cv = config.covariance
        self._max_var = np.empty(n)
        for sl, sd in (
            (DP, cv.max_position_std_m),
            (DV, cv.max_velocity_std_mps),
            (EPS, cv.max_attitude_std_rad),
            (DOMEGA, cv.max_angular_rate_std_rps),
            (BA, cv.max_accel_bias_std_mps2),
            (BALPHA, cv.max_angular_accel_bias_std_rps2),
        ):
            self._max_var[sl] = sd * sd
        if self._gbs:
            self._max_var[BG] = cv.max_angular_rate_std_rps**2  # a gyro bias is bounded as a rate error is
        self._rie_gain = config.noise.rate_integration_error_gain if config.mode is not Mode.TINS else 0.0
        self._F = np.zeros((n, n))
        self._Fdt = np.zeros((n, n))
        self._counters: dict[str, int] = {
            "epochs": 0,
            "held_inputs": 0,
            "gps_resets": 0,
            "gyro_resets": 0,
            "angular_accel_bias_relearns": 0,
            "covariance_repairs": 0,
        }
        self._seq = 0
        self._flags_pending = 0  # flags raised between two states
        self._pending: _Pending | None = None
        self._gps_queue: list[GpsFix] = []
        self._align = _Alignment()
        # integration state, set by _start
        self.nom: Nominal | None = None
        self.kf: CovarianceFilter | None = None
        self._t = 0.0
        self._f_prev: Vector3 = ZERO3
        self._drive_prev: Vector3 = ZERO3
        self._alpha_out: Vector3 = ZERO3
        self.b_a: Vector3 = ZERO3
        self.b_alpha: Vector3 = ZERO3
        self.b_g: Vector3 = ZERO3
        # the aiding sources, in the order of TestRatios
        self.gyro = GyroAiding(self, config)
        self.gps_position = GpsPositionAiding(self, config)
        self.gps_velocity = GpsVelocityAiding(self, config)
        #: the heading from the GPS course over ground (None: ``recovery.course_heading_std_deg`` is 0, or no GPS)
        self.course: CourseHeadingAiding | None = None
        if config.use_gps and config.recovery.course_heading_std_deg > 0.0:
            self.course = CourseHeadingAiding(self, config)
        self._first_step = True
        self._jumped_to = -math.inf  # the time the last time jump went to
        self._max_speed2 = config.limits.max_speed_mps**2  # (m/s)^2, the bound of a plausible solution
        # the epoch the solution starts at, and the kinds of its samples already seen (the alignment's last
        # sample among them): its other samples add nothing to the start, and are no duplicates
        self._start_epoch: tuple[float, set[str]] = (-math.inf, set())
        self._start_inputs: InitialState | None = None
        self._drive_prev2: Vector3 | None = None  # the angular acceleration before _drive_prev (AINS)
        self._dt_prev = 0.0
        self._decim = 0
        self._dt_acc = 0.0
        # AAINS-18: the attitude corrections summed in body axes (rad), and the window's start (s)
        g = config.gates
        self._watch_ub = g.unmodelled_gyro_bias_alarm_dph > 0.0 and self.mode is Mode.AAINS and not self._gbs
        self._eps_sum_b = [0.0, 0.0, 0.0]
        self._eps_t0 = -math.inf
        self._ub_latched = False
        #: AAINS-18: the latest window's estimate of the gyro bias the model cannot hold, rad/s, body (or None)
        self.unmodelled_gyro_bias_b: Vector3 | None = None
        #: the in-motion yaw filters and the attitude-reset policy (None: recovery disabled or no GPS)
        self.recovery = AttitudeRecovery(config.recovery) if config.recovery.enabled and config.use_gps else None
        lim = config.limits
        self._tol = config.timing.sync_tolerance_s
        self._max_step_s = config.timing.max_step_s
        self._clip_ranges = lim.accel_range_mps2 > 0.0 or lim.gyro_range_rps > 0.0 or lim.angular_accel_range_rps2 > 0.0
        self._ratios = TestRatios()  # the latest TestRatios handed out
        # settings the per-sample and per-state code reads, as plain attributes (enum and nested config lookups
        # cost tens of nanoseconds each, at three samples and one state per millisecond)
        self._tins = config.mode is Mode.TINS
        self._aains = config.mode is Mode.AAINS
        self._rate_unused = config.mode in (Mode.AINS, Mode.GFINS)  # pure inertial: no gyro input
        self._use_gps = config.use_gps
        self._dead_reckoning_after_s = config.timing.dead_reckoning_after_s
        self._publish_full = config.covariance.publish_full
        # the compiled kernel runs the epochs when it loads (estimator.kernel); the numpy code below is the reference
        # (not for the 21-state model, which it does not implement: then numpy, with that reason)
        if self.array is None:
            mod, self.kernel_status = kernel.load(config.kernel, kernel.unsupported(config))
        elif config.kernel == "c":  # the kernel has no array input nor the rate error's coupling through M
            raise ValueError("estimator.kernel = c: the compiled kernel has no accelerometer-array (GFINS) path")
        else:
            mod, self.kernel_status = None, kernel.KernelStatus("numpy", "the accelerometer array runs on numpy")
        self._kernel: KernelPath | None = KernelPath(self, *mod) if mod is not None else None
        # AAINS on the kernel: runs of whole epochs in one C call (step_run; a module built before it has none)
        self._block: BlockRunner | None = None
        if self._kernel is not None and self._aains and hasattr(self._kernel._lib, "an_epochs"):
            self._block = BlockRunner(self, self._kernel)
        if initial is not None:
            self._start_from(initial)

    # ------------------------------------------------------------------ public
    @property
    def aligned(self) -> bool:
        """True once the estimator has an initial state and integrates."""
        return self.nom is not None

    @property
    def counters(self) -> dict[str, int]:
        """Epochs, held inputs, refusals by reason, updates accepted and rejected by kind, resets, repairs."""
        return dict(self._counters)

    def dynamics_matrix(self) -> Array:
        """The error dynamics ``F`` (18x18) at the current solution and the latest specific force."""
        if self.nom is None:
            raise RuntimeError("the estimator is not aligned yet")
        F = error_model.dynamics_matrix(self.nom, _sub(self._f_prev, self.b_a), self.mode)
        if self.array is not None:
            gfins.set_coupling(F, self.nom, self.array)
        return F

    def step(self, sample: Sample) -> NavState | None:
        """Feed one sample; returns the navigation state when an IMU epoch was integrated."""
        cls = type(sample)  # dispatch on the class itself: at 1 kHz isinstance chains cost a microsecond per epoch
        if cls not in _SAMPLE_CLASSES:  # a subclass, or not a sample at all
            cls = next((c for c in _SAMPLE_CLASSES if isinstance(sample, c)), None)  # type: ignore[assignment]
            if cls is None:
                raise TypeError(f"not a sample: {type(sample).__name__}")
        if cls is SpecificForce:
            kind, value = "f", sample.f_ib_b  # type: ignore[union-attr]
        elif cls is AngularAcceleration:
            if self._tins:
                self.count("unused.angular_acceleration")
                return None
            kind, value = "alpha", sample.alpha_ib_b  # type: ignore[union-attr]
        elif cls is AngularRate:
            kind, value = "omega", sample.omega_ib_b  # type: ignore[union-attr]
        elif cls is AccelArraySample:
            return self._array_epoch(sample)  # type: ignore[arg-type]
        else:
            self._gps(sample)  # type: ignore[arg-type]
            return None
        if not (isfinite(value[0]) and isfinite(value[1]) and isfinite(value[2])):
            self._refuse("not_finite")
            return None
        if self.nom is None:
            return self._align_with(kind, value, sample.time)
        return self._imu(kind, value, sample.time)

    def step_run(self, samples: Sequence[Sample]) -> list[tuple[int, NavState]]:
        """:meth:`step` of each of ``samples`` in turn; returns ``(index, state)`` for each sample that gave a state.
        The same states, counters and flags; AAINS on the kernel runs whole epochs by blocks (kernel/block.py)."""
        if self._block is not None:
            return self._block.run(samples)
        out = []
        for i, sample in enumerate(samples):
            state = self.step(sample)
            if state is not None:
                out.append((i, state))
        return out

    def _array_epoch(self, sample: AccelArraySample) -> NavState | None:
        """GFINS: eq. 4-6 turn the array's ``Y`` into the epoch's angular acceleration and specific force."""
        arr = self.array
        if arr is None:
            self.count("unused.accel_array")
            return None
        y = sample.f_k
        if len(y) != arr.n:
            self._refuse("array_size")
            return None
        if not all(math.isfinite(v) for v in y):
            self._refuse("not_finite")
            return None
        nom, t = self.nom, sample.time
        if nom is None:
            _, f = arr.solve(y, ZERO3)  # levelling at rest: no centripetal term
            return self._align_with("f", f, t)
        dt = t - self._t
        dt = dt if 0.0 < dt <= self.config.timing.max_step_s else 0.0  # refusals are _imu's
        a0 = _sub(self._drive_prev, self.b_alpha)
        if self._first_step:  # no earlier epoch: the known angular acceleration at the start, if any
            s0 = self._start_inputs
            a0 = s0.alpha_ib_b if s0 is not None and s0.alpha_ib_b is not None else ZERO3
        alpha, f = gfins.derive(arr, y, nom.omega_ib_b, a0, dt)
        out = self._imu("f", f, t)
        return self._imu("alpha", alpha, t) or out

    # ------------------------------------------------------------------ bookkeeping (FilterCore)
    def count(self, key: str) -> None:
        """Add one to the counter ``key`` (see :attr:`counters`)."""
        self._counters[key] = self._counters.get(key, 0) + 1

    def raise_flags(self, bits: int) -> None:
        """Set health bits on the next navigation state only."""
        self._flags_pending |= bits

    def _refuse(self, reason: str) -> None:
        self.count(f"refused.{reason}")
        self._flags_pending |= _SAMPLE_REFUSED

    # ------------------------------------------------------------------ alignment
    def _align_with(self, kind: str, value: Vector3, t: float) -> NavState | None:
        a = self._align
        if a.start is None:
            a.start = t
        if kind == "f":
            for i in range(3):
                a.f_sum[i] += value[i]
            a.f_n += 1
        elif kind == "omega":
            for i in range(3):
                a.w_sum[i] += value[i]
            a.w_n += 1
        cfg = self.config.init
        need_fix = self.config.use_gps and cfg.position_from_gps
        if t - a.start < cfg.levelling_window_s or a.f_n == 0 or (need_fix and a.fix is None):
            return None
        f_mean = (a.f_sum[0] / a.f_n, a.f_sum[1] / a.f_n, a.f_sum[2] / a.f_n)
        if cfg.levelling_window_s > 0.0:
            q = level_attitude(f_mean, math.radians(cfg.heading_deg))
        else:
            q = level_attitude((0.0, 0.0, -1.0), math.radians(cfg.heading_deg))
        omega = ZERO3
        if self.mode is not Mode.TINS and a.w_n:
            omega = (a.w_sum[0] / a.w_n, a.w_sum[1] / a.w_n, a.w_sum[2] / a.w_n)
        std = None
        if need_fix and a.fix is not None:
            lat, lon, h = a.fix.lat, a.fix.lon, a.fix.height
            v = a.fix.v_eb_n if a.fix.v_eb_n is not None else ZERO3
            rc = self.config.recovery
            if rc.enabled and math.hypot(v[0], v[1]) > rc.moving_speed_mps:
                # a start in motion: the levelling saw the vehicle's acceleration too, and the configured
                # heading is likely stale (a restart): wider attitude sigmas, as the recovery configuration says
                sd = initial_std(cfg, self.mode, self._gbs)
                sd[EPS] = np.radians([rc.moving_level_std_deg, rc.moving_level_std_deg, rc.moving_heading_std_deg])
                std = tuple(sd.tolist())
                self.count("moving_starts")
        else:
            lat, lon, h = math.radians(cfg.lat_deg), math.radians(cfg.lon_deg), cfg.height_m
            v = ZERO3
        self._start_from(InitialState(time=t, lat=lat, lon=lon, height=h, v_eb_n=v, q_nb=q, omega_ib_b=omega, std=std))
        self._start_epoch[1].add(kind)
        return None

    def _start_from(self, s: InitialState) -> None:
        self.nom = Nominal(s.lat, s.lon, s.height, s.v_eb_n, s.q_nb, s.omega_ib_b)
        self.b_a, self.b_alpha, self.b_g = s.accel_bias_b, s.angular_accel_bias_b, s.gyro_bias_b
        if self.mode is Mode.TINS:
            self.b_alpha = ZERO3
        P0 = initial_covariance(self.config.init, self.mode, s.std, self._gbs)
        if self.array is not None and s.std is None:
            gfins.initial_bias_block(P0, self.config.init, self.array)
        self.kf = CovarianceFilter(P0, self._max_var)
        self._t = s.time
        self.gyro.start(s.time)
        self.gps_position.start(s.time)
        self.gps_velocity.start(s.time)
        if self.course is not None:
            self.course.start(s.time)
        if self.recovery is not None:
            self.recovery.start(s.time)
        self._pending = None
        # the first step has no earlier sample: it starts from the known inputs at the start, or else takes its
        # own inputs as constant over the step
        self._start_inputs = s
        self._first_step = True
        self._start_epoch = (s.time, set())
        if self._kernel is not None:
            self._kernel.start()

    # ------------------------------------------------------------------ IMU epochs
    def _imu(self, kind: str, value: Vector3, t: float) -> NavState | None:
        if kind == "omega" and self._rate_unused:
            self.count("unused.angular_rate")  # AINS is pure inertial without gyros
            return None
        tol = self._tol
        if t < self._t - tol:
            self._refuse("out_of_order")
            return None
        if t <= self._t + tol:
            if kind == "omega" and self._aains and not self.gyro.seen_at(t):
                self.gyro.fuse(value, t)  # the gyro of an epoch already integrated: still a measurement
                return None
            t_start, kinds = self._start_epoch
            if abs(t - t_start) <= tol and kind not in kinds:
                kinds.add(kind)
                self.count("unused.start_epoch")  # the epoch the solution starts at: nothing to integrate
                return None
            # the rest of the epoch whose first sample jumped is refused with it, not taken for a duplicate
            self._refuse("time_jump" if abs(t - self._jumped_to) <= tol else "duplicate")
            return None
        out: NavState | None = None
        p = self._pending
        if p is not None and t > p.time + tol:
            out = self._integrate(p)
            p = self._pending = None
        if p is None:
            if t - self._t > self._max_step_s:
                self._refuse("time_jump")
                if t - self._t > self.config.timing.max_coast_s:
                    self._realign("long_gaps")
                    return out
                self._time_jump(t)
                self._jumped_to = t
                return out
            p = self._pending = _Pending(t)
        if kind == "f":
            if p.f is not None:
                self._refuse("duplicate")
                return out
            p.f = value
        elif kind == "omega" and self._aains:
            if p.gyro is not None:
                self._refuse("duplicate")
                return out
            p.gyro = value
        else:
            if p.drive is not None:
                self._refuse("duplicate")
                return out
            p.drive = value
        # complete: the driving inputs, and in AAINS the gyro unless its stream timed out (GyroAiding.expected_at)
        if (
            p.f is not None
            and p.drive is not None
            and (p.gyro is not None or not self._aains or not self.gyro.expected_at(p.time))
        ):
            state = self._integrate(p)
            self._pending = None
            return state
        return out

    def _time_jump(self, t: float) -> None:
        """A gap in the IMU data: coast across it and grow the covariance by what the gap may have hidden.

        The solution moves on at its current velocity and angular rate (nothing is integrated from the refused
        sample); the covariance goes through the gap's transition matrix (the matrix exponential: ``|F| T`` is
        not small) plus the process noise, and the unknown acceleration and rate of ``timing.gap_*``.
        """
        nom, kf = self.nom, self.kf
        assert nom is not None and kf is not None
        T = t - self._t
        F = error_model.dynamics_matrix(nom, _sub(self._f_prev, self.b_a), self.mode)
        if self.array is not None:
            gfins.set_coupling(F, nom, self.array)
        Phi = expm(F * T)
        tm = self.config.timing
        q = self._q_c * T
        sa, sw = tm.gap_accel_std_mps2, tm.gap_angular_rate_std_rps
        q[DP] += (0.5 * sa * T * T) ** 2
        q[DV] += (sa * T) ** 2
        q[EPS] += (sw * T) ** 2
        q[DOMEGA] += sw * sw if self.mode is not Mode.TINS else 0.0
        kf.predict_diagonal_noise(Phi, q)
        kf.check()
        # coast: position along the velocity, attitude at the current rate
        v = nom.v_eb_n
        r_m, r_n = earth.radii(nom.lat)
        nom.move(v[0] * T / (r_m + nom.h), v[1] * T / ((r_n + nom.h) * math.cos(nom.lat)), -v[2] * T)
        w_ie, w_en, _, _ = frame_rates(nom.lat, nom.h, nom.v_eb_n)
        w = nom.omega_ib_b
        zeta = (-(w_ie[0] + w_en[0]) * T, -(w_ie[1] + w_en[1]) * T, -(w_ie[2] + w_en[2]) * T)
        nom.q_nb = qnormalize(qmul(qexp(zeta), qmul(nom.q_nb, qexp((w[0] * T, w[1] * T, w[2] * T)))))
        self._t = t
        self._pending = None
        self._drive_prev2 = None  # the samples before the gap do not describe the motion after it
        self._first_step = True  # nor are they the inputs at the start of the next step
        self.gyro.clear()
        if self._kernel is not None:
            self._kernel.after_time_jump()

    def _integrate(self, p: _Pending) -> NavState:
        nom, kf = self.nom, self.kf
        assert nom is not None and kf is not None
        held = False
        f_raw = p.f
        if f_raw is None:
            f_raw, held = self._f_prev, True
        drive_raw = p.drive
        if drive_raw is None:
            drive_raw, held = self._drive_prev, True
        if held:
            self._counters["held_inputs"] += 1
            self._flags_pending |= _INPUT_HELD
        if self._clip_ranges:
            self._check_clipping(f_raw, drive_raw)
        first = self._first_step
        if first:
            self._f_prev, self._drive_prev = f_raw, drive_raw
            s0 = self._start_inputs
            if s0 is not None:
                if s0.f_ib_b is not None:
                    self._f_prev = _add(s0.f_ib_b, self.b_a)
                start_drive = s0.omega_gyro_b if self.mode is Mode.TINS else s0.alpha_ib_b
                if start_drive is not None:
                    self._drive_prev = _add(start_drive, self.b_g if self.mode is Mode.TINS else self.b_alpha)
            self._drive_prev2 = None
            self._first_step = False
        if self._kernel is not None:
            return self._kernel.integrate(p, f_raw, drive_raw, held, first)
        dt = p.time - self._t
        f0, f1 = _sub(self._f_prev, self.b_a), _sub(f_raw, self.b_a)
        if self.mode is Mode.TINS:
            w0, w1 = _sub(self._drive_prev, self.b_g), _sub(drive_raw, self.b_g)
            step_tins(nom, f0, f1, w0, w1, dt)
            self._alpha_out = ((w1[0] - w0[0]) / dt, (w1[1] - w0[1]) / dt, (w1[2] - w0[2]) / dt)
        else:
            a0, a1 = _sub(self._drive_prev, self.b_alpha), _sub(drive_raw, self.b_alpha)
            am = _sub(self._drive_prev2, self.b_alpha) if self._drive_prev2 is not None else None
            step_ains(nom, f0, f1, a0, a1, dt, am, self._dt_prev)
            self._alpha_out = a1
            if self._rie_gain > 0.0 and am is not None:
                self._rate_integration_error(kf.P, a1, a0, am, dt)
        self._t = p.time
        self._drive_prev2 = None if held else self._drive_prev
        self._dt_prev = dt
        self._f_prev, self._drive_prev = f_raw, drive_raw
        self._counters["epochs"] += 1
        if self.recovery is not None:
            self._recovery_imu(p.gyro, drive_raw, f_raw, self.b_a, self.b_g, dt)
        self._propagate_covariance(f1, dt)
        if not self._solution_finite():
            return self._numerical_fault()
        if p.gyro is not None:
            self.gyro.fuse(p.gyro, p.time)
        self._run_due_gps()
        return self._emit()

    def _rate_integration_error(self, P: Array, a1: Vector3, a0: Vector3, am: Vector3, dt: float) -> None:
        """The trapezoid's error on the rate over this step, ``dt |a1 - 2 a0 + am| / 12`` per axis (rad/s, the
        second difference of the angular acceleration standing for its second derivative times ``dt^2``), times
        ``noise.rate_integration_error_gain``, into the rate error's variance: a rate state integrated from an
        angular acceleration with content near the IMU rate is that far off, and the gyro then has to correct it
        instead of being rejected."""
        g = self._rie_gain * dt / 12.0
        i0 = DOMEGA.start
        for i in range(3):
            e = g * (a1[i] - 2.0 * a0[i] + am[i])
            P[i0 + i, i0 + i] += e * e

    def _recovery_imu(
        self, gyro_raw: Vector3 | None, drive_raw: Vector3, f_raw: Vector3, b_a: Vector3, b_g: Vector3, dt: float
    ) -> None:
        """One epoch into the recovery's yaw filters, after the mechanization and before any update of the epoch
        (both paths call it): the rate is the bias-corrected gyro (TINS's driving input, AAINS's measurement), or
        the rate state (AINS, and AAINS without the epoch's gyro); ``b_a``, ``b_g`` are the biases the epoch was
        integrated with."""
        rec = self.recovery
        assert rec is not None
        if self.mode is Mode.TINS:
            w = _sub(drive_raw, b_g)
        elif self.mode is Mode.AAINS and gyro_raw is not None:
            w = _sub(gyro_raw, b_g) if self._gbs else gyro_raw
        else:  # AINS: its own angular-rate state
            nom = self.nom
            assert nom is not None
            w = nom.omega_ib_b
        rec.imu(w, _sub(f_raw, b_a), dt)

    def _propagate_covariance(self, f1: Vector3, dt: float) -> None:
        assert self.nom is not None and self.kf is not None
        self._dt_acc += dt
        self._decim += 1
        if self._decim < self.config.covariance.propagation_decimation:
            return
        F = error_model.dynamics_matrix(self.nom, f1, self.mode, out=self._F)
        if self.array is not None:
            gfins.set_coupling(F, self.nom, self.array)
        q_c = self._q_c
        if self.array is not None:  # the centripetal term's second-order spread (gfins.quadratic_noise)
            q_c = gfins.quadratic_noise(q_c, self.array, self.kf.P)
        Phi, qd = error_model.discretize_fast(F, q_c, self._dt_acc, out=self._Fdt)
        self.kf.predict_diagonal_noise(Phi, qd)
        self._decim, self._dt_acc = 0, 0.0
        if self.kf.check():
            self._counters["covariance_repairs"] += 1
            self._flags_pending |= _COVARIANCE_FAULT

    def _acceleration_n(self) -> Vector3:
        """Current acceleration over the Earth, NED, m/s^2, for moving a delayed GPS fix to the current time."""
        if self._kernel is not None:
            return self._kernel.acceleration_n()
        nom = self.nom
        assert nom is not None
        f_n = qrotate(nom.q_nb, _sub(self._f_prev, self.b_a))
        w_ie, w_en, _, _ = frame_rates(nom.lat, nom.h, nom.v_eb_n)
        wc = (2.0 * w_ie[0] + w_en[0], 2.0 * w_ie[1] + w_en[1], 2.0 * w_ie[2] + w_en[2])
        cor = cross(wc, nom.v_eb_n)
        g = earth.gravity_magnitude(nom.lat, nom.h)
        return (f_n[0] - cor[0], f_n[1] - cor[1], f_n[2] + g - cor[2])

    def _check_clipping(self, f: Vector3, drive: Vector3) -> None:
        if not self._clip_ranges:
            return
        lim = self.config.limits
        drive_range = lim.gyro_range_rps if self.mode is Mode.TINS else lim.angular_accel_range_rps2
        for vec, rng in ((f, lim.accel_range_mps2), (drive, drive_range)):
            if rng > 0.0 and max(abs(vec[0]), abs(vec[1]), abs(vec[2])) >= rng:
                self.count("clipped_epochs")
                self._flags_pending |= _IMU_CLIPPING
                return

    def _solution_finite(self) -> bool:
        """Finite, and within the plausible bounds of ``limits`` (a diverged solution is a fault too)."""
        n = self.nom
        assert n is not None
        v = n.v_eb_n
        return (
            math.isfinite(n.lat + n.lon + n.h)
            and is_finite_vector(v)
            and is_finite_vector(n.omega_ib_b)
            and all(math.isfinite(x) for x in n.q_nb)
            and v[0] * v[0] + v[1] * v[1] + v[2] * v[2] <= self._max_speed2
            and abs(n.h) <= self.config.limits.max_abs_height_m
        )

    def _numerical_fault(self) -> NavState:
        """A non-finite or implausible solution: report it once and realign from scratch."""
        self.count("numerical_faults")
        self._flags_pending |= _NUMERICAL_FAULT
        state = self._emit()
        self._realign(None)
        return state

    def _realign(self, reason: str | None) -> None:
        """Drop the solution and align again from the next samples (counted under ``realigns.<reason>``)."""
        if reason is not None:
            self.count(f"realigns.{reason}")
        self.nom, self.kf = None, None
        self._align = _Alignment()
        self._pending = None
        self._gps_queue.clear()
        self.gyro.clear()

    # ------------------------------------------------------------------ updates
    def fuse(self, m: measurements.Measurement, threshold: float, t: float) -> UpdateResult:
        """Gated update with ``m`` (its time ``t``, s), counted by name; an accepted one corrects the solution."""
        assert self.kf is not None
        kern = self._kernel
        if kern is not None and kern.can_update(m):
            res = kern.update(m, threshold)  # the update and the correction, in the kernel
            corrected = True
        else:
            res = self.kf.update(m, threshold)
            if kern is not None:
                kern.dirty = True  # the covariance (and, below, the solution) changed in numpy
            corrected = False
        return self.after_update(m, res, t, corrected=corrected)

    def after_update(
        self, m: measurements.Measurement, res: UpdateResult, t: float, *, corrected: bool
    ) -> UpdateResult:
        """The rest of :meth:`fuse` after the update: counted by name, the update hook, and the correction unless the
        kernel made it already (``corrected``; its share of the AAINS-18 watch's sum too, whose window ends here)."""
        self.count(f"updates.{m.name}.{'accepted' if res.accepted else 'rejected'}")
        if self._on_update is not None:
            self._on_update(m.name, t, m.z, res.S, res)
        if res.accepted and res.dx is not None:
            if not corrected:
                self._correct(res.dx)
            elif self._watch_ub:
                self._watch_window()
        return res

    def _gps(self, fix: GpsFix) -> None:
        if not (math.isfinite(fix.lat + fix.lon + fix.height + fix.pos_std_ne + fix.pos_std_d)) or (
            fix.v_eb_n is not None and not is_finite_vector(fix.v_eb_n)
        ):
            self._refuse("not_finite")
            return None
        if fix.fix_type < 3:
            self._refuse("no_3d_fix")
            return None
        if fix.pos_std_ne <= 0.0 or fix.pos_std_d <= 0.0:
            self._refuse("bad_accuracy")
            return None
        if not self.config.use_gps:
            self.count("unused.gps")
            return None
        if self.nom is None:
            self._align.fix = fix
            return None
        if fix.time < self._t - self.config.timing.max_gps_delay_s:
            self._refuse("gps_too_old")
            return None
        self._gps_queue.append(fix)
        self._run_due_gps()
        return None

    def _run_due_gps(self) -> None:
        tol = self.config.timing.sync_tolerance_s
        oldest = self._t - self.config.timing.max_gps_delay_s
        while self._gps_queue and self._gps_queue[0].time <= self._t + tol:
            fix = self._gps_queue.pop(0)
            if fix.time < oldest:  # queued ahead of the IMU, which then jumped across a gap: too old by now
                self._refuse("gps_too_old")
                continue
            self._gps_update(fix)

    def _gps_update(self, fix: GpsFix) -> None:
        """Position, then velocity, then the position's reset policy (PX4's ``gps_control`` order)."""
        t = self._t
        delay = t - fix.time
        accel_n = self._acceleration_n()
        accepted = self.gps_position.fuse(fix, t, delay, accel_n)
        rec = self.recovery
        if rec is not None:
            rec.gps_velocity(fix, delay)  # on the kernel path, its yaw filters take the kernel's input sums first
        vel = self.gps_velocity.fuse(fix, t, delay, accel_n)
        if rec is not None and vel is not None:
            nom, kf = self.nom, self.kf
            assert nom is not None and kf is not None
            heading_std = math.sqrt(max(float(kf.P[EPS.stop - 1, EPS.stop - 1]), 0.0))
            if rec.velocity_result(t, vel, nom.q_nb, heading_std):
                self._reset_attitude(fix)
                return
        course = self.course
        if course is not None and course.fuse(fix, t, delay) is False and course.reset_due(t):
            self._reset_heading(fix)
            return
        if not accepted:
            self.gps_position.reset_if_stale(fix, t)
            if self._kernel is not None:
                self._kernel.dirty = True  # a reset may have changed the solution in numpy

    def _reset_attitude(self, fix: GpsFix) -> None:
        """GPS velocity rejected persistently: attitude from the in-motion yaw filters, then velocity and position
        from the fix (:mod:`estimator.recovery`); counted as ``realigns.attitude`` and by reason."""
        rec, nom, kf = self.recovery, self.nom, self.kf
        assert rec is not None and nom is not None and kf is not None
        level = math.radians(rec.config.reset_level_std_deg)
        reset_attitude(nom, kf.P, rec.gsf.attitude(), level, rec.heading_std())
        self.count("realigns.attitude")
        self.count(f"realigns.attitude.{rec.reason}")
        self._flags_pending |= _ATTITUDE_RESET
        rec.reset_done(self._t)
        self.gps_position.reset_to(fix, self._t, count=False)
        self.gps_velocity.status.mark_reset(self._t)
        if self._kernel is not None:
            self._kernel.dirty = True  # the attitude, velocity and position changed in numpy

    def _reset_heading(self, fix: GpsFix) -> None:
        """Every course heading was rejected for ``recovery.attitude_reset_after_s``: the heading is turned onto
        the course (about the down axis, the tilt kept), its variance set to the course's with its correlations
        dropped, and velocity and position reset to the fix (integrated with the wrong heading); counted as
        ``realigns.attitude`` and ``realigns.attitude.course``."""
        course, nom, kf = self.course, self.nom, self.kf
        assert course is not None and nom is not None and kf is not None
        nom.q_nb = qnormalize(qmul(qexp((0.0, 0.0, -course.residual)), nom.q_nb))
        i = EPS.stop - 1
        kf.P[i, :] = 0.0
        kf.P[:, i] = 0.0
        kf.P[i, i] = course.reset_std() ** 2
        self.count("realigns.attitude")
        self.count("realigns.attitude.course")
        self._flags_pending |= _ATTITUDE_RESET
        course.status.mark_reset(self._t)
        if self.recovery is not None:
            self.recovery.reset_done(self._t)
        self.gps_position.reset_to(fix, self._t, count=False)
        self.gps_velocity.status.mark_reset(self._t)
        if self._kernel is not None:
            self._kernel.dirty = True  # the attitude, velocity and position changed in numpy

    def _correct(self, dx: Array) -> None:
        """Feed the estimated error back into the solution and reset it to zero (closed loop)."""
        nom, kf = self.nom, self.kf
        assert nom is not None and kf is not None
        d = dx.tolist()
        r_m, r_n = earth.radii(nom.lat)
        nom.move(-d[0] / (r_m + nom.h), -d[1] / ((r_n + nom.h) * math.cos(nom.lat)), d[2])
        v = nom.v_eb_n
        nom.v_eb_n = (v[0] - d[3], v[1] - d[4], v[2] - d[5])
        eps = (d[6], d[7], d[8])
        nom.q_nb = qnormalize(qmul(qexp((-eps[0], -eps[1], -eps[2])), nom.q_nb))
        w = nom.omega_ib_b
        nom.omega_ib_b = (w[0] - d[9], w[1] - d[10], w[2] - d[11])
        if self.mode is Mode.TINS:
            self.b_g = (self.b_g[0] + d[9], self.b_g[1] + d[10], self.b_g[2] + d[11])
        else:
            b = self.b_alpha
            self.b_alpha = (b[0] - d[15], b[1] - d[16], b[2] - d[17])
        b = self.b_a
        self.b_a = (b[0] - d[12], b[1] - d[13], b[2] - d[14])
        if self._gbs:
            b = self.b_g
            self.b_g = (b[0] - d[18], b[1] - d[19], b[2] - d[20])
        if self._watch_ub:
            self._watch_unmodelled_gyro_bias(eps)
        # reset Jacobian of the attitude error: eps_new = eps - eps_hat - (eps_hat x eps) / 2. It rotates the
        # attitude rows of P by eps_hat / 2: below 1e-6 rad that is a change of P by less than 5e-7 of itself,
        # far below what the noise model can tell, so the products are skipped then.
        if max(abs(eps[0]), abs(eps[1]), abs(eps[2])) < 1e-6:
            return
        e0, e1, e2 = 0.5 * eps[0], 0.5 * eps[1], 0.5 * eps[2]
        G = np.array([[1.0, e2, -e1], [-e2, 1.0, e0], [e1, -e0, 1.0]])  # I - [eps_hat x] / 2
        P = kf.P
        P[EPS, :] = G @ P[EPS, :]
        P[:, EPS] = P[:, EPS] @ G.T

    def _watch_unmodelled_gyro_bias(self, eps_n: Vector3) -> None:
        """AAINS-18: sum the attitude corrections in body axes; per window, their rate is the gyro bias that the
        rate state follows (``gates.unmodelled_gyro_bias_*``). Only corrections count: the sum is what the
        aiding had to take out of an attitude drifting at ``C_nb b_g``."""
        nom = self.nom
        assert nom is not None
        q = nom.q_nb
        e_b = qrotate((q[0], -q[1], -q[2], -q[3]), eps_n)
        s = self._eps_sum_b
        s[0] += e_b[0]
        s[1] += e_b[1]
        s[2] += e_b[2]
        self._watch_window()

    def _watch_window(self) -> None:
        """A correction was added to the watch's sum (here, or by the kernel for its gyro updates): start the
        first window, or end the current one when it spans ``gates.unmodelled_gyro_bias_window_s``."""
        s = self._eps_sum_b
        t = self._t
        if self._eps_t0 == -math.inf:
            self._eps_t0 = t
            return
        g = self.config.gates
        span = t - self._eps_t0
        if span < g.unmodelled_gyro_bias_window_s:
            return
        rate = (s[0] / span, s[1] / span, s[2] / span)
        self.unmodelled_gyro_bias_b = rate
        worst = max(abs(rate[0]), abs(rate[1]), abs(rate[2])) / _DPH
        if worst > g.unmodelled_gyro_bias_alarm_dph:
            if not self._ub_latched:
                self.count("gyro_bias_unmodelled")
            self._ub_latched = True
        elif worst < 0.5 * g.unmodelled_gyro_bias_alarm_dph:
            self._ub_latched = False
        s[0] = s[1] = s[2] = 0.0  # in place: on the kernel path the sum is the kernel's memory
        self._eps_t0 = t

    # ------------------------------------------------------------------ output
    def _emit(self, std: tuple[float, ...] | None = None) -> NavState:
        """The state of the current epoch; ``std`` when the kernel computed the sigmas already."""
        nom, kf = self.nom, self.kf
        assert nom is not None and kf is not None
        t = self._t
        gyro, pos, vel = self.gyro, self.gps_position, self.gps_velocity
        flags = self._flags_pending | gyro.health_at(t) | pos.health() | vel.health()
        if self._ub_latched:
            flags |= _GYRO_BIAS_UNMODELLED
        if self._use_gps:
            t_pos, t_vel = pos.status.time_last_fuse, vel.status.time_last_fuse
            if t - (t_vel if t_vel > t_pos else t_pos) > self._dead_reckoning_after_s:  # max(), without the call
                flags |= _DEAD_RECKONING
        self._flags_pending = 0
        P = kf.P
        if std is None:
            sd = np.sqrt(np.maximum(np.diagonal(P), 0.0))
            # the 18 states of the published schema; the gyro bias's own sigma beside them (21-state model)
            std = tuple(sd[:N_STATES].tolist())
            bg_std = (float(sd[18]), float(sd[19]), float(sd[20])) if self._gbs else None
        else:
            bg_std = None  # the kernel runs the 18-state model only
        if self._publish_full:
            cov = tuple((P[:N_STATES, :N_STATES] if self._gbs else P).ravel().tolist())
        else:
            cov = None
        # a new TestRatios only when a source's ratio changed (an unchanged one is the same float object)
        ratios, g, rp, rv = self._ratios, gyro.status.test_ratio, pos.status.test_ratio, vel.status.test_ratio
        if ratios.gyro is not g or ratios.gps_position is not rp or ratios.gps_velocity is not rv:
            ratios = self._ratios = test_ratios(g, rp, rv)
        # every field, in NavState's field order, through its slots (state.nav_state: 1.5 us less than NavState())
        state = nav_state(
            t,
            self._seq,
            self.mode,
            nom.lat,
            nom.lon,
            nom.h,
            nom.v_eb_n,
            nom.q_nb,
            nom.omega_ib_b,
            self._alpha_out,
            self.b_a,
            self.b_alpha,
            self.b_g,
            std,
            int(flags),
            ratios,
            cov,
            bg_std,
        )
        self._seq += 1
        return state
