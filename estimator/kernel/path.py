"""The estimator's epoch on the compiled kernel: what :class:`~alphanav.estimator.navigator.Estimator` runs instead
of its numpy mechanization, propagation and gyro update when the kernel is loaded.

The kernel's memory (:class:`.wrapper.KernelState`) holds the solution while it integrates. After every kernel call
the estimator's own objects (``nom``, the biases, ``kf.P``, which *is* the kernel's covariance) mirror it, so the
paths that stay in numpy (GPS updates and resets, time jumps, covariance repair, a numerical fault, the analysis
code reading ``est.nom``) work on current numbers; whatever they change is pushed back before the next kernel call
(``dirty``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..aid_sources import GyroAiding
from ..config import EstimatorConfig
from ..health import Health
from ..kalman import UpdateResult
from ..samples import Vector3
from ..state import NavState
from . import wrapper
from .wrapper import KernelState

if TYPE_CHECKING:
    from ..navigator import Estimator, _Pending

_COVARIANCE_FAULT = Health.COVARIANCE_FAULT.value
_GYRO_RESET = Health.GYRO_RESET.value
_ANGULAR_ACCEL_BIAS_RELEARN = Health.ANGULAR_ACCEL_BIAS_RELEARN.value
_REPAIR, _NOT_FINITE = wrapper.REPAIR, wrapper.NOT_FINITE
_FUSED, _ACCEPTED, _WITH_S, _RESET = wrapper.GYRO_FUSED, wrapper.GYRO_ACCEPTED, wrapper.GYRO_S, wrapper.GYRO_RESET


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
        st.max_abs_height = cfg.limits.max_abs_height_m
        st.t_gyro = st.t_gyro_accepted = st.watch_rest_until = -np.inf
        self._lib, self._null, self._st = lib, ffi.NULL, st
        self._z = np.frombuffer(ffi.buffer(st.z), dtype=np.float64)
        self._S = np.frombuffer(ffi.buffer(st.S), dtype=np.float64).reshape(3, 3)
        self._dx = np.frombuffer(ffi.buffer(st.dx), dtype=np.float64)
        #: The estimator's objects changed since the last kernel call: push them before the next.
        self.dirty = True
        # the gyro source whose numbers (residual sums, bias watch, reset) live in the kernel
        self.gyro_source = est.gyro = KernelGyroAiding(est, cfg, self)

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

    def _pull(self) -> list[float]:
        """The kernel's solution into the estimator's objects; returns the 46 doubles of ``KernelState.out``."""
        est = self.est
        o = self.k.out()
        nom = est.nom
        assert nom is not None
        nom.lat, nom.lon, nom.h, nom.lat_c, nom.lon_c, nom.h_c = o[0], o[1], o[2], o[3], o[4], o[5]
        nom.v_eb_n = (o[6], o[7], o[8])
        nom.q_nb = (o[9], o[10], o[11], o[12])
        nom.omega_ib_b = (o[13], o[14], o[15])
        est.b_a = (o[16], o[17], o[18])
        est.b_alpha = (o[19], o[20], o[21])
        est.b_g = (o[22], o[23], o[24])
        est._alpha_out = (o[25], o[26], o[27])
        return o

    # ------------------------------------------------------------------ the epoch
    def integrate(self, p: _Pending, f_raw: Vector3, drive_raw: Vector3, held: bool, first: bool) -> NavState:
        """``Estimator._integrate`` from the mechanization on (held inputs and the first step are settled; on
        the ``first`` step the estimator set the previous inputs)."""
        est = self.est
        if self.dirty or first:
            self.push()
        t, gyro = p.time, p.gyro
        status = self._lib.an_epoch(self._st, t, f_raw, drive_raw, self._null if gyro is None else gyro, held)
        est._dt_prev = t - est._t
        est._t = t
        est._drive_prev2 = None if held else est._drive_prev
        est._f_prev, est._drive_prev = f_raw, drive_raw
        est._counters["epochs"] += 1
        if status & _REPAIR:
            self._repair()
            status |= self._lib.an_epoch_finish(self._st, t, self._null if gyro is None else gyro)
        o = self._pull()
        if status & _NOT_FINITE:
            return est._numerical_fault()
        if gyro is not None:
            self.gyro_source.took(status, t)
        if est._gps_queue:
            est._run_due_gps()
        return est._emit(None if self.dirty else tuple(o[28:46]))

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

    def fuse(self, omega_raw: Vector3, t: float) -> None:
        self._path.gyro(omega_raw, t)

    def clear(self) -> None:
        super().clear()
        self._path.clear_gyro()

    def took(self, status: int, t: float) -> None:
        """The bookkeeping of a gyro sample of epoch ``t`` (s) the kernel took (``status``: its bits)."""
        est, path = self._est, self._path
        st = path._st
        self.t_sample = t
        if status & _FUSED:
            accepted = bool(status & _ACCEPTED)
            est.count("updates.gyro.accepted" if accepted else "updates.gyro.rejected")
            ratio = st.ratio
            z = path._z.copy()
            S = path._S.copy() if status & _WITH_S else None
            if est._on_update is not None:
                dx = path._dx.copy() if accepted else None
                est._on_update("gyro", t, z, S, UpdateResult(accepted, ratio, st.nis, dx, S))
            rec = self.status
            rec.test_ratio = ratio
            rec.innovation = z
            rec.innovation_covariance = S
            if accepted:
                rec.fused += 1
                rec.time_last_fuse = t
                rec.innovation_rejected = False
            else:
                rec.rejected += 1
                rec.innovation_rejected = True
        for _ in range(st.relearns):
            est.count("angular_accel_bias_relearns")
            est.raise_flags(_ANGULAR_ACCEL_BIAS_RELEARN)
        if status & _RESET:
            est.count("gyro_resets")
            est.raise_flags(_GYRO_RESET)
            self.status.mark_reset(t)
