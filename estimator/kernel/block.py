"""Runs of whole epochs through the kernel in one C call (issue 18's batch replay): :meth:`Estimator.step_run`.

A replay hands the estimator a source's samples as a list. Where they are whole epochs the per-sample path would
integrate one after the other (each epoch's specific force, angular acceleration and gyro rate at one time, in any
order, nothing pending, nothing to fuse from a GPS queue), :class:`BlockRunner` checks them on arrays and runs the
kernel over all of them with ``an_epochs`` (block.c): ``an_epoch`` per epoch as the per-sample path calls it, each
epoch's 46 doubles, status and gyro update recorded. The Python side then does per epoch what
:meth:`KernelPath.integrate` does after its ``an_epoch`` call, from the recorded rows: the solution's mirror, the
gyro source's status record and counters, the state (``Estimator._emit``). The last epoch of a call, and every
epoch whose status needs more than that (a covariance repair, a numerical fault, the recovery's flush, a relearn,
a gyro reset, the unmodelled-gyro-bias watch's window end, a flush of the recovery's yaw filters that asks for
numpy; the other flushes run in the C loop), is finished by the kernel path's own code on the
kernel's memory, which the C loop leaves at that epoch. Anything else (a sample before alignment, an incomplete,
duplicated or out-of-order epoch, a time jump, a clipped or non-finite input, a GPS fix, a fix waiting in the
queue, an update hook) goes to :meth:`Estimator.step`, sample by sample, so the states, counters and health bits
are the per-sample path's, bit for bit (tests/estimator/test_step_run.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from ..health import Health
from ..samples import AngularAcceleration, AngularRate, Sample, SpecificForce
from ..state import NavState, TestRatios, nav_state
from . import wrapper
from .gsf import KernelAttitudeRecovery, KernelYawGsf

if TYPE_CHECKING:
    from ..navigator import Estimator
    from .path import KernelPath

_FUSED, _ACCEPTED, _WITH_S = wrapper.GYRO_FUSED, wrapper.GYRO_ACCEPTED, wrapper.GYRO_S
_REPAIR, _NOT_FINITE = wrapper.REPAIR, wrapper.NOT_FINITE
#: statuses finished by the kernel path's code on the kernel's memory (the C loop stops after such an epoch)
_STOP = wrapper.REPAIR | wrapper.NOT_FINITE | wrapper.RECOVERY_DUE | wrapper.RELEARN | wrapper.GYRO_RESET
#: fewest whole epochs worth a block (below, the per-sample path)
MIN_EPOCHS = 4
_CLASSES = {SpecificForce, AngularAcceleration, AngularRate}
_GYRO_REJECTED, _GYRO_TIMEOUT = Health.GYRO_REJECTED.value, Health.GYRO_TIMEOUT.value
_DEAD_RECKONING, _GYRO_BIAS_UNMODELLED = Health.DEAD_RECKONING.value, Health.GYRO_BIAS_UNMODELLED.value


class BlockRunner:
    """The block path of one AAINS :class:`Estimator` on the kernel (``path``, whose ``lib`` has ``an_epochs``)."""

    def __init__(self, est: Estimator, path: KernelPath) -> None:
        self.est = est
        self.path = path
        self._ffi = path.k.ffi
        self._lib = path._lib
        self._window_s = est.config.gates.unmodelled_gyro_bias_window_s
        lim = est.config.limits
        self._ranges = (lim.accel_range_mps2, lim.angular_accel_range_rps2)
        # the recovery's bank in C, which an_epochs flushes itself (KernelAttitudeRecovery.flush's call)
        rec = est.recovery
        self._gsf: KernelYawGsf | None = rec._kgsf if isinstance(rec, KernelAttitudeRecovery) else None
        self._null = self._ffi.NULL
        self._gsf_status = self._ffi.new("int[1]")
        #: epochs run by blocks, and C calls (what went which way)
        self.epochs = 0
        self.calls = 0

    # ------------------------------------------------------------------ public
    def run(self, samples: Sequence[Sample]) -> list[tuple[int, NavState]]:
        """``Estimator.step`` of each sample in turn; returns ``(index, state)`` of each sample that gave a state."""
        step = self.est.step
        out: list[tuple[int, NavState]] = []
        i, n = 0, len(samples)
        while i < n:
            if n - i >= 3 * MIN_EPOCHS and self._ready():
                done = self._block(samples, i, out)
                if done:
                    i += done
                    continue
            state = step(samples[i])
            if state is not None:
                out.append((i, state))
            i += 1
        return out

    # ------------------------------------------------------------------ checks
    def _ready(self) -> bool:
        """The estimator is between epochs as the block path takes it up."""
        est = self.est
        return (
            est.nom is not None
            and est._pending is None
            and not est._first_step
            and not est._gps_queue
            and est._on_update is None
            and not est._publish_full  # a state's covariance is the kernel's at the end of the block
            and est._kernel is self.path
        )

    def _epochs(self, samples: Sequence[Sample], i: int) -> tuple[list[float], list[Any], list[Any], list[Any]]:
        """The whole epochs from ``samples[i]`` on in the order of the first: three samples of one time, one of
        each kind, the kinds in the same order in every epoch (a driver's usual output); the first epoch in
        another order ends them (the next call starts from it). Returns the times and the f, alpha, omega values."""
        k = (len(samples) - i) // 3
        pa, pb, pc = type(samples[i]), type(samples[i + 1]), type(samples[i + 2])
        if k == 0 or {pa, pb, pc} != _CLASSES:
            return [], [], [], []
        run = samples[i : i + 3 * k]
        sa, sb, sc = run[0::3], run[1::3], run[2::3]
        ta = [s.time for s in sa]
        t = np.array(ta)
        ok = np.array([type(s) is pa for s in sa])
        ok &= np.array([type(s) is pb for s in sb])
        ok &= np.array([type(s) is pc for s in sc])
        ok &= (t == np.array([s.time for s in sb])) & (t == np.array([s.time for s in sc]))
        bad = np.flatnonzero(~ok)
        m = int(bad[0]) if len(bad) else k
        by: dict[type, Any] = {pa: sa, pb: sb, pc: sc}
        fl = [s.f_ib_b for s in by[SpecificForce][:m]]
        al = [s.alpha_ib_b for s in by[AngularAcceleration][:m]]
        wl = [s.omega_ib_b for s in by[AngularRate][:m]]
        return ta[:m], fl, al, wl

    def _usable(self, t: np.ndarray, f: np.ndarray, alpha: np.ndarray, omega: np.ndarray) -> int:
        """How many of the epochs from the first one on the per-sample path integrates as one whole epoch each, at
        its last sample, with nothing refused, clipped or held (the checks of ``Estimator.step`` and ``_imu``)."""
        est = self.est
        gyro = est.gyro
        prev = np.empty(len(t))
        prev[0] = est._t
        prev[1:] = t[:-1]
        dt = t - prev
        prev_sample = np.empty(len(t))
        prev_sample[0] = gyro.t_sample
        prev_sample[1:] = t[:-1]
        ok = (
            np.isfinite(f).all(axis=1)
            & np.isfinite(alpha).all(axis=1)
            & np.isfinite(omega).all(axis=1)
            & (t > prev + est._tol)  # not a duplicate of the epoch before (nor out of order)
            & (dt <= est._max_step_s)  # not a time jump
            # the epoch waits for its gyro sample (GyroAiding.expected_at), wherever it comes in the three
            & (t - prev_sample <= gyro._timeout_s)
        )
        if not gyro.enabled:
            return 0
        if est._clip_ranges:  # Estimator._check_clipping: a clipped epoch goes the per-sample way
            for vec, rng in ((f, self._ranges[0]), (alpha, self._ranges[1])):
                if rng > 0.0:
                    ok &= np.abs(vec).max(axis=1) < rng
        bad = np.flatnonzero(~ok)
        return int(bad[0]) if len(bad) else len(t)

    # ------------------------------------------------------------------ the block
    def _block(self, samples: Sequence[Sample], i: int, out: list[tuple[int, NavState]]) -> int:
        """Run the whole epochs from ``samples[i]`` on; returns the samples taken (0: none, go per sample)."""
        times, fl, al, wl = self._epochs(samples, i)
        if len(times) < MIN_EPOCHS:
            return 0
        t = np.array(times)
        f, alpha, omega = np.array(fl), np.array(al), np.array(wl)
        m = self._usable(t, f, alpha, omega)
        if m < MIN_EPOCHS:
            return 0
        est, path, ffi = self.est, self.path, self._ffi
        if path.dirty:
            path.push()
        t, f, alpha, omega = t[:m], np.ascontiguousarray(f[:m]), np.ascontiguousarray(alpha[:m]), omega[:m].copy()
        status = np.empty(m, dtype=np.intc)
        rows = np.empty((m, wrapper.OUT_LEN))
        ratio = np.empty(m)
        z = np.empty((m, 3))
        S = np.empty((m, 3, 3))
        buf = ffi.from_buffer
        gsf = self._gsf
        ran = self._lib.an_epochs(
            path._st, gsf.g if gsf is not None else self._null, m, buf("double[]", t), buf("double[]", f),
            buf("double[]", alpha), buf("double[]", omega), _STOP, est._eps_t0, self._window_s, buf("int[]", status),
            buf("double[]", rows), buf("double[]", ratio), buf("double[]", z), buf("double[]", S), self._gsf_status,
        )  # fmt: skip
        self.calls += 1
        self.epochs += ran
        self._finish(ran, samples, i, t, status, rows, ratio, z, S, fl, al, wl, out)
        return 3 * ran

    def _finish(
        self,
        ran: int,
        samples: Sequence[Sample],
        i: int,
        t: np.ndarray,
        status: np.ndarray,
        rows: np.ndarray,
        ratio: np.ndarray,
        z: np.ndarray,
        S: np.ndarray,
        fl: list[Any],
        al: list[Any],
        wl: list[Any],
        out: list[tuple[int, NavState]],
    ) -> None:
        """Per epoch run, what ``KernelPath.integrate`` does after its ``an_epoch`` call; the last one on the
        kernel's memory with that very code."""
        est, path = self.est, self.path
        gyro = path.gyro_source
        rec = gyro.status
        counters = est._counters
        watch = est._watch_window if est._watch_ub else None
        ts = t[:ran].tolist()
        sts = status[:ran].tolist()
        ratios = ratio[:ran].tolist()
        olist = rows[: ran - 1].tolist()
        # Estimator._emit for these epochs, from their rows (the solution's mirror, est.nom and the biases, is
        # only read by it: the last epoch sets it from the kernel). What it reads that an epoch of the loop
        # cannot change: the GPS sources' latched rejections and last fusions, the watch's latch (its window ends
        # stop the loop); the pending flags go on the first state.
        pos, vel = est.gps_position, est.gps_velocity
        fixed = pos.health() | vel.health() | (_GYRO_BIAS_UNMODELLED if est._ub_latched else 0)
        t_pos, t_vel = pos.status.time_last_fuse, vel.status.time_last_fuse
        t_gps = t_vel if t_vel > t_pos else t_pos
        dr_after = est._dead_reckoning_after_s if est._use_gps else math.inf
        timeout = gyro._timeout_s
        flags = est._flags_pending
        seq, mode, tr = est._seq, est.mode, est._ratios
        rp, rv = pos.status.test_ratio, vel.status.test_ratio
        for j in range(ran - 1):
            tj, stj, o = ts[j], sts[j], olist[j]
            est._t = tj
            # KernelGyroAiding.took for an epoch without relearn or reset (those stop the C loop)
            gyro.t_sample = tj
            if stj & _FUSED:
                accepted = bool(stj & _ACCEPTED)
                key = "updates.gyro.accepted" if accepted else "updates.gyro.rejected"
                counters[key] = counters.get(key, 0) + 1
                rec.test_ratio = ratios[j]
                rec.innovation = z[j]
                rec.innovation_covariance = S[j] if stj & _WITH_S else None
                if accepted:
                    rec.fused += 1
                    rec.time_last_fuse = tj
                    rec.innovation_rejected = False
                    if watch is not None:
                        watch()
                else:
                    rec.rejected += 1
                    rec.innovation_rejected = True
            # Estimator._emit (GyroAiding.health_at of an enabled source inline)
            flags |= fixed | (_GYRO_REJECTED if rec.innovation_rejected else 0)
            if tj - gyro.t_sample > timeout:
                flags |= _GYRO_TIMEOUT
            if tj - t_gps > dr_after:
                flags |= _DEAD_RECKONING
            g = rec.test_ratio
            if tr.gyro is not g or tr.gps_position is not rp or tr.gps_velocity is not rv:
                tr = TestRatios(g, rp, rv)
            state = nav_state(
                tj, seq, mode, o[0], o[1], o[2], (o[6], o[7], o[8]), (o[9], o[10], o[11], o[12]),
                (o[13], o[14], o[15]), (o[25], o[26], o[27]), (o[16], o[17], o[18]), (o[19], o[20], o[21]),
                (o[22], o[23], o[24]), tuple(o[28:46]), int(flags), tr, None, None,
            )  # fmt: skip
            seq += 1
            flags = 0
            out.append((i + 3 * j + 2, state))
        if ran > 1:
            est._seq, est._flags_pending, est._ratios = seq, 0, tr
        # the previous inputs, as integrate leaves them after the last epoch run (never held here)
        last = ran - 1
        est._dt_prev = ts[last] - est._t  # est._t: the epoch before the last (set in the loop above)
        est._t = ts[last]
        est._drive_prev2 = al[last - 1] if last else est._drive_prev
        est._f_prev, est._drive_prev = fl[last], al[last]
        counters["epochs"] += ran
        out.append((i + 3 * last + 2, self._last(sts[last], ts[last], wl[last])))

    def _last(self, status: int, t: float, gyro: Any) -> NavState:
        """The rest of ``KernelPath.integrate`` after ``an_epoch``, for the epoch the kernel's memory holds."""
        est, path = self.est, self.path
        if status & _REPAIR:
            path._repair()
            status |= self._lib.an_epoch_finish(path._st, t, gyro)
        o = path._pull()
        if status & wrapper.RECOVERY_DUE:
            flushed = self._gsf_status[0]
            if flushed < 0:
                path._rec_flush()  # type: ignore[misc]
            else:  # an_epochs flushed the sums: what KernelAttitudeRecovery.flush does with a status
                assert self._gsf is not None
                self._gsf.finish(flushed)
        if status & _NOT_FINITE:
            return est._numerical_fault()
        path.gyro_source.took(status, t)
        return est._emit(None if path.dirty else tuple(o[28:46]))
