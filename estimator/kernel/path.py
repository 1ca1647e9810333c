"""The estimator's epoch on the compiled kernel: what :class:`~alphanav.estimator.navigator.Estimator` runs instead
of its numpy mechanization, propagation and gyro update when the kernel is loaded.

The kernel's memory (:class:`.wrapper.KernelState`) holds the solution while it integrates. After every kernel call
the estimator's own objects (``nom``, the biases, ``kf.P``, which *is* the kernel's covariance) mirror it, so the
paths that stay in numpy (GPS updates and resets, time jumps, covariance repair, a numerical fault, the analysis
code reading ``est.nom``) work on current numbers; whatever they change is pushed back before the next kernel call
(``dirty``).
"""

from __future__ import annotations

import functools
import math
import struct
from typing import TYPE_CHECKING, Any

import numpy as np

from ..aid_sources import GpsPositionAiding, GpsVelocityAiding, GyroAiding, update_aid_source_status
from ..config import EstimatorConfig
from ..health import Health
from ..kalman import UpdateResult
from ..measurements import Measurement
from ..samples import GpsFix, Vector3
from ..state import NavState
from . import wrapper
from .gsf import KernelAttitudeRecovery
from .records import measurement, update_result
from .wrapper import KernelState

if TYPE_CHECKING:
    from ..navigator import Estimator, _Pending

_COVARIANCE_FAULT = Health.COVARIANCE_FAULT.value
_GYRO_RESET = Health.GYRO_RESET.value
_ANGULAR_ACCEL_BIAS_RELEARN = Health.ANGULAR_ACCEL_BIAS_RELEARN.value
_REPAIR, _NOT_FINITE = wrapper.REPAIR, wrapper.NOT_FINITE
_FUSED, _ACCEPTED, _WITH_S, _RESET = wrapper.GYRO_FUSED, wrapper.GYRO_ACCEPTED, wrapper.GYRO_S, wrapper.GYRO_RESET
_RELEARN, _RECOVERY_DUE = wrapper.RELEARN, wrapper.RECOVERY_DUE
_GYRO_EVENTS = _FUSED | _RESET | _RELEARN  # the bits KernelGyroAiding.took has bookkeeping for


class KernelPath:
    """The kernel behind one :class:`Estimator` (``est``)."""

    def __init__(self, est: Estimator, ffi: Any, lib: Any) -> None:
        self.est = est
        cfg = est.config
        k = self.k = KernelState(ffi, lib, est.mode, est._q_c, est._max_var)
        st = k.st
        cv, g = cfg.covariance, cfg.gates
        st.propagation_decimation = cv.propagation_decimation
        st.gyro_update_decimation = cv.gyro_update_decimation
        gyro = est.gyro
        st.thr_gyro = gyro._threshold
        st.r_gyro = float(gyro.R[0, 0])
        st.watch_gain = gyro._watch_gain
        st.gyro_bias_watch_s = g.gyro_bias_watch_s
        st.gyro_bias_alarm = g.gyro_bias_alarm
        sd = g.angular_accel_bias_relearn_std_rps2
        st.relearn_var = sd * sd
        st.gyro_reset_after_s = g.gyro_reset_after_s
        st.max_speed2 = est._max_speed2
        st.rie_gain = est._rie_gain
        st.k_sf2 = gyro._k_sf2
        st.max_abs_height = cfg.limits.max_abs_height_m
        st.t_gyro = st.t_gyro_accepted = st.watch_rest_until = -np.inf
        self._lib, self._null, self._st = lib, ffi.NULL, st
        # the 46 doubles of KernelState.out as one tuple of floats (a struct unpack of the kernel's memory: its slices
        # are the tuples the solution and the state hold, without a list between)
        out = ffi.buffer(ffi.cast("char *", st.nom), wrapper.OUT_LEN * 8)
        self._unpack = functools.partial(struct.Struct(f"{wrapper.OUT_LEN}d").unpack_from, out)
        self._z = np.frombuffer(ffi.buffer(st.z), dtype=np.float64)
        self._S = np.frombuffer(ffi.buffer(st.S), dtype=np.float64).reshape(3, 3)
        self._dx = np.frombuffer(ffi.buffer(st.dx), dtype=np.float64)
        #: The estimator's objects changed since the last kernel call: push them before the next.
        self.dirty = True
        # the gyro source whose numbers (residual sums, bias watch, reset) live in the kernel
        self.gyro_source = est.gyro = KernelGyroAiding(est, cfg, self)
        # the GPS sources, whose measurement models are the kernel's (the updates go through Estimator.fuse)
        est.gps_position = KernelGpsPositionAiding(est, cfg, self)
        est.gps_velocity = KernelGpsVelocityAiding(est, cfg, self)
        self._mz, self._mH, self._mR = np.zeros(3), np.zeros((3, 18)), np.zeros((3, 3))
        self._cz = ffi.from_buffer("double[]", self._mz)
        self._cH = ffi.from_buffer("double[]", self._mH)
        self._cR = ffi.from_buffer("double[]", self._mR)
        self._acc = ffi.new("double[3]")
        self._correct = lib.an_correct_watched
        # issue 14's per-epoch hooks, in the kernel: the recovery's input sums and the gyro updates' share of the
        # unmodelled-gyro-bias watch (whose sum is the kernel's memory from now on)
        rec = est.recovery
        st.rec_on = rec is not None
        st.rec_period = rec._period if rec is not None else math.inf
        st.watch_on = est._watch_ub
        est._eps_sum_b = st.eps_sum_b
        # the recovery's yaw filters in C too (kernel/yaw_gsf.c), fed from those sums; its policy stays in Python
        self._rec_flush = None
        if rec is not None:
            krec = est.recovery = KernelAttitudeRecovery(rec.config, ffi, lib, st)
            self._rec_flush = krec.flush

    # ------------------------------------------------------------------ mirroring
    def push(self) -> None:
        """The estimator's solution, biases, covariance and previous inputs into the kernel."""
        est, k, st = self.est, self.k, self._st
        assert est.nom is not None and est.kf is not None
        k.set_nominal(est.nom)
        k.set_biases(est.b_a, est.b_alpha, est.b_g)
        kf = est.kf
        if kf.P is not k.P:  # numpy replaced the covariance (an update, a gap, a repair): the kernel's is the one
            k.P[...] = kf.P
            kf.P = k.P
        st.t = est._t
        st.f_prev = list(est._f_prev)
        st.drive_prev = list(est._drive_prev)
        prev2 = est._drive_prev2
        st.has_prev2 = prev2 is not None
        if prev2 is not None:
            st.drive_prev2 = list(prev2)
        st.dt_prev = est._dt_prev
        self.dirty = False

    def start(self) -> None:
        """A solution starts (after ``Estimator._start_from``): push all of it."""
        self._st.t_gyro_accepted = self.est.gyro.status.time_last_fuse
        self.dirty = True

    def after_time_jump(self) -> None:
        """The estimator coasted across a gap in numpy."""
        self.dirty = True

    def clear_gyro(self) -> None:
        """The gyro residuals not yet fused are void (``GyroAiding.clear``)."""
        st = self._st
        st.gyro_sum = [0.0, 0.0, 0.0]
        st.gyro_n = 0
        st.gyro_w2 = 0.0

    def _pull(self) -> tuple[float, ...]:
        """The kernel's solution into the estimator's objects; returns the 46 doubles of ``KernelState.out``."""
        est = self.est
        o: tuple[float, ...] = self._unpack()
        nom = est.nom
        assert nom is not None
        nom.lat, nom.lon, nom.h, nom.lat_c, nom.lon_c, nom.h_c = o[:6]
        nom.v_eb_n = o[6:9]  # type: ignore[assignment]
        nom.q_nb = o[9:13]  # type: ignore[assignment]
        nom.omega_ib_b = o[13:16]  # type: ignore[assignment]
        est.b_a = o[16:19]  # type: ignore[assignment]
        est.b_alpha = o[19:22]  # type: ignore[assignment]
        est.b_g = o[22:25]  # type: ignore[assignment]
        est._alpha_out = o[25:28]  # type: ignore[assignment]
        return o

    # ------------------------------------------------------------------ the epoch
    def integrate(self, p: _Pending, f_raw: Vector3, drive_raw: Vector3, held: bool, first: bool) -> NavState:
        """``Estimator._integrate`` from the mechanization on (held inputs and the first step are settled; on
        the ``first`` step the estimator set the previous inputs)."""
        est = self.est
        if self.dirty or first:
            self.push()
        t, gyro = p.time, p.gyro
        dt = t - est._t
        g_arg = self._null if gyro is None else gyro
        status = self._lib.an_epoch(self._st, t, f_raw, drive_raw, g_arg, held)
        est._dt_prev = dt
        est._t = t
        est._drive_prev2 = None if held else est._drive_prev
        est._f_prev, est._drive_prev = f_raw, drive_raw
        est._counters["epochs"] += 1
        if status & _REPAIR:
            self._repair()
            status |= self._lib.an_epoch_finish(self._st, t, g_arg)
        # _pull, inlined (the hot path): the kernel's solution into the estimator's objects
        o: tuple[float, ...] = self._unpack()
        nom = est.nom
        assert nom is not None
        nom.lat, nom.lon, nom.h, nom.lat_c, nom.lon_c, nom.h_c = o[:6]
        nom.v_eb_n = o[6:9]  # type: ignore[assignment]
        nom.q_nb = o[9:13]  # type: ignore[assignment]
        nom.omega_ib_b = o[13:16]  # type: ignore[assignment]
        est.b_a = o[16:19]  # type: ignore[assignment]
        est.b_alpha = o[19:22]  # type: ignore[assignment]
        est.b_g = o[22:25]  # type: ignore[assignment]
        est._alpha_out = o[25:28]  # type: ignore[assignment]
        if status & _RECOVERY_DUE:
            # the kernel summed the epochs' inputs of the yaw filters (Estimator._recovery_imu's, after the
            # mechanization and before any update): they span the filters' period, so the bank steps (in C), before
            # the numerical check as in numpy
            self._rec_flush()  # type: ignore[misc]
        if status & _NOT_FINITE:
            return est._numerical_fault()
        if gyro is not None:
            if status & _GYRO_EVENTS:
                self.gyro_source.took(status, t)
            else:  # the epochs between two fused ones (decimation): took's first line only
                self.gyro_source.t_sample = t
        if est._gps_queue:
            est._run_due_gps()
            return est._emit()  # updates may have changed the covariance since the kernel's sigmas
        return est._emit(None if self.dirty else o[28:46])

    # ------------------------------------------------------------------ GPS
    def acceleration_n(self) -> Vector3:
        """``Estimator._acceleration_n`` in the kernel."""
        if self.dirty:
            self.push()
        a = self._acc
        self._lib.an_accel_n(self._st, a)
        return (a[0], a[1], a[2])

    def fuse_gps_position(
        self, fix: GpsFix, delay_s: float, accel_n: Vector3, threshold: float
    ) -> tuple[Measurement, UpdateResult]:
        """``measurements.gps_position``, ``CovarianceFilter.update`` and, accepted, ``Estimator._correct`` in one
        kernel call; the measurement and the result for the caller's records (``Estimator.after_update``)."""
        if self.dirty:
            self.push()
        status = self._lib.an_fuse_gps_position(
            self._st, (fix.lat, fix.lon, fix.height, fix.pos_std_ne, fix.pos_std_d), fix.lever_arm_b, delay_s,
            accel_n, threshold, self._cz, self._cH, self._cR,
        )  # fmt: skip
        return self._fused("gps_position", status)

    def fuse_gps_velocity(
        self, fix: GpsFix, delay_s: float, accel_n: Vector3, threshold: float
    ) -> tuple[Measurement, UpdateResult] | None:
        """:meth:`fuse_gps_position` for ``measurements.gps_velocity`` (None: the fix has no velocity)."""
        if fix.v_eb_n is None or fix.vel_std is None:
            return None
        if self.dirty:
            self.push()
        status = self._lib.an_fuse_gps_velocity(
            self._st, fix.lever_arm_b, fix.v_eb_n, fix.vel_std, delay_s, accel_n, threshold, self._cz, self._cH,
            self._cR,
        )  # fmt: skip
        return self._fused("gps_velocity", status)

    def _fused(self, name: str, status: int) -> tuple[Measurement, UpdateResult]:
        """The model and outcome of the update the kernel just made (``status``: its bits): ``z``, ``S`` and ``dx``
        copied (records keep them); ``H`` and ``R`` are the kernel's buffers (nothing keeps them: the next model
        overwrites them)."""
        st = self._st
        accepted = bool(status & _ACCEPTED)
        if accepted:
            self._pull()
        S = self._S.copy() if status & _WITH_S else None
        res = update_result(accepted, st.ratio, st.nis, self._dx.copy() if accepted else None, S)
        return measurement(name, self._mz.copy(), self._mH, self._mR), res

    # ------------------------------------------------------------------ measurement updates
    @staticmethod
    def can_update(m: Measurement) -> bool:
        """The kernel's general update takes three rows with a full ``H`` (the GPS position and velocity)."""
        return m.select is None and m.z.shape == (3,)

    def update(self, m: Measurement, threshold: float) -> UpdateResult:
        """``CovarianceFilter.update`` and, when accepted, ``Estimator._correct``, in the kernel."""
        if self.dirty:
            self.push()
        ffi, st = self.k.ffi, self._st
        cH = ffi.from_buffer("double[]", np.ascontiguousarray(m.H, dtype=np.float64))
        cz = ffi.from_buffer("double[]", np.ascontiguousarray(m.z, dtype=np.float64))
        cR = ffi.from_buffer("double[]", np.ascontiguousarray(m.R, dtype=np.float64))
        status = self._lib.an_update3(st, cH, cz, cR, threshold, st.dx)
        accepted = bool(status & _ACCEPTED)
        if accepted:
            # the correction, and its share of the AAINS-18 watch's sum (Estimator.fuse ends the watch's window)
            self._correct(st, st.dx)
            self._pull()
        S = self._S.copy() if status & _WITH_S else None
        return UpdateResult(accepted, st.ratio, st.nis, self._dx.copy() if accepted else None, S)

    def _repair(self) -> None:
        """The covariance failed its check in the kernel: numpy's repair (an eigen-decomposition), counted."""
        est, k = self.est, self.k
        kf = est.kf
        assert kf is not None
        kf.check()
        if kf.P is not k.P:
            k.P[...] = kf.P
            kf.P = k.P
        est._counters["covariance_repairs"] += 1
        est._flags_pending |= _COVARIANCE_FAULT

    def gyro(self, omega_raw: Vector3, t: float) -> None:
        """A gyro sample of an epoch already integrated (``GyroAiding.fuse`` outside the epoch)."""
        if self.dirty:
            self.push()
        status = self._lib.an_gyro(self._st, omega_raw, t)
        self._pull()
        self.gyro_source.took(status, t)


class KernelGyroAiding(GyroAiding):
    """The AAINS gyro source whose numbers live in the kernel: the kernel sums the residuals, fuses, watches the
    bias and resets the rate (``an_gyro``, the same steps as :meth:`GyroAiding.fuse`); this object keeps the status
    record, the counters, the flags and the update hook exactly as :class:`GyroAiding` does."""

    def __init__(self, core: Estimator, config: EstimatorConfig, path: KernelPath) -> None:
        super().__init__(core, config)
        self._est = core
        self._path = path
        self._watch_window_s = config.gates.unmodelled_gyro_bias_window_s

    def fuse(self, omega_raw: Vector3, t: float) -> None:
        self._path.gyro(omega_raw, t)

    def clear(self) -> None:
        super().clear()
        self._path.clear_gyro()

    def took(self, status: int, t: float) -> None:
        """The bookkeeping of a gyro sample of epoch ``t`` (s) the kernel took (``status``: its bits)."""
        self.t_sample = t
        if not status & _GYRO_EVENTS:  # the epochs between two fused ones (decimation)
            return
        est, path = self._est, self._path
        st = path._st
        if status & _FUSED:
            counters = est._counters  # Estimator.count, without the call: every fused epoch
            rec = self.status
            ratio = st.ratio
            z = path._z.copy()
            S = path._S.copy() if status & _WITH_S else None
            if status & _ACCEPTED:
                counters["updates.gyro.accepted"] = counters.get("updates.gyro.accepted", 0) + 1
                if est._on_update is not None:
                    est._on_update("gyro", t, z, S, update_result(True, ratio, st.nis, path._dx.copy(), S))
                rec.test_ratio = ratio
                rec.innovation = z
                rec.innovation_covariance = S
                rec.fused += 1
                rec.time_last_fuse = t
                rec.innovation_rejected = False
                # the kernel corrected the attitude and added it to the watch's sum: Estimator._watch_window, called
                # when it has something to do (the first window to start, or the current one to end)
                if est._watch_ub and not (est._t - est._eps_t0 < self._watch_window_s):
                    est._watch_window()
            else:
                counters["updates.gyro.rejected"] = counters.get("updates.gyro.rejected", 0) + 1
                if est._on_update is not None:
                    est._on_update("gyro", t, z, S, update_result(False, ratio, st.nis, None, S))
                rec.test_ratio = ratio
                rec.innovation = z
                rec.innovation_covariance = S
                rec.rejected += 1
                rec.innovation_rejected = True
        if status & _RELEARN:
            for _ in range(st.relearns):
                est.count("angular_accel_bias_relearns")
                est.raise_flags(_ANGULAR_ACCEL_BIAS_RELEARN)
        if status & _RESET:
            est.count("gyro_resets")
            est.raise_flags(_GYRO_RESET)
            self.status.mark_reset(t)


class KernelGpsPositionAiding(GpsPositionAiding):
    """:class:`GpsPositionAiding` with the kernel's measurement model (the same policy, gate and reset)."""

    def __init__(self, core: Estimator, config: EstimatorConfig, path: KernelPath) -> None:
        super().__init__(core, config)
        self._est = core
        self._path = path

    def fuse(self, fix: GpsFix, t: float, delay_s: float, accel_n: Vector3) -> bool:
        m, res = self._path.fuse_gps_position(fix, delay_s, accel_n, self._threshold)
        self._est.after_update(m, res, fix.time, corrected=True)
        update_aid_source_status(self.status, m, res, t)
        return res.accepted


class KernelGpsVelocityAiding(GpsVelocityAiding):
    """:class:`GpsVelocityAiding` with the kernel's measurement model."""

    def __init__(self, core: Estimator, config: EstimatorConfig, path: KernelPath) -> None:
        super().__init__(core, config)
        self._est = core
        self._path = path

    def fuse(self, fix: GpsFix, t: float, delay_s: float, accel_n: Vector3) -> bool | None:
        fused = self._path.fuse_gps_velocity(fix, delay_s, accel_n, self._threshold)
        if fused is None:
            return None
        m, res = fused
        self._est.after_update(m, res, fix.time, corrected=True)
        update_aid_source_status(self.status, m, res, t)
        return res.accepted
