"""AAINS gyro aiding (eq. 13): the residual ``omega_AAINS - omega_gyro`` with ``H = [0 0 0 I 0 0]``; with the
21-state model (``gyro_bias_states``) ``omega_AAINS + b_g - omega_gyro`` with ``H = [0 0 0 I 0 0 I]``.

Policy: with ``covariance.gyro_update_decimation`` N > 1 the residuals of N epochs are summed and fused once, as
their mean with ``R / N``. The gate is ``gates.gyro_sigma``. The stream times out after ``timing.gyro_timeout_s``
without a sample (``GYRO_TIMEOUT``; the epoch loop then stops waiting for gyro samples). After
``gates.gyro_reset_after_s`` of rejections the angular rate is reset to the gyro (``GYRO_RESET``). A persistent
mean of the normalized innovations (``gates.gyro_bias_alarm``) means the angular-accelerometer bias moved: its
uncertainty is raised so that the filter learns it again (``ANGULAR_ACCEL_BIAS_RELEARN``).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .. import measurements
from ..config import EstimatorConfig, chi2_threshold
from ..health import Health
from ..indices import BALPHA, BG, DOMEGA
from ..samples import Vector3
from ..state import Mode
from .base import AidSource, FilterCore, update_aid_source_status

Array = NDArray[np.float64]

# health bits as plain ints: IntFlag arithmetic costs microseconds per operation
_GYRO_REJECTED = Health.GYRO_REJECTED.value
_GYRO_TIMEOUT = Health.GYRO_TIMEOUT.value
_GYRO_RESET = Health.GYRO_RESET.value
_ANGULAR_ACCEL_BIAS_RELEARN = Health.ANGULAR_ACCEL_BIAS_RELEARN.value


class GyroAiding(AidSource):
    """The gyro as a measurement of the AINS angular-rate state (AAINS only; inactive in TINS and AINS).

    Parameters
    ----------
    core : FilterCore
        The navigator it fuses into.
    config : EstimatorConfig
    """

    def __init__(self, core: FilterCore, config: EstimatorConfig) -> None:
        g, cv, tm = config.gates, config.covariance, config.timing
        super().__init__(core, "gyro", chi2_threshold(g.gyro_sigma, 3), _GYRO_REJECTED)
        self.enabled = config.mode is Mode.AAINS
        self._gbs = config.gyro_bias_states
        #: Noise covariance of one gyro sample, (rad/s)^2.
        self.R = np.eye(3) * (config.noise.gyro_noise_density**2 * config.noise.gyro_rate_hz)
        self.R.setflags(write=False)
        # R of the mean of n residuals, n = 1 .. gyro_update_decimation
        self._R_by_n = [self.R / n for n in range(1, cv.gyro_update_decimation + 1)]
        self._k_sf2 = config.noise.gyro_scale_factor_std**2
        self._sum_w2 = 0.0  # sum of |omega_gyro|^2 of the epochs not yet fused, (rad/s)^2
        self._decimation = cv.gyro_update_decimation
        self._sum = [0.0, 0.0, 0.0]  # residuals of the epochs not yet fused, rad/s
        self._n = 0
        self._timeout_s = tm.gyro_timeout_s
        self._sync_tolerance_s = tm.sync_tolerance_s
        self._reset_after_s = g.gyro_reset_after_s
        self._alarm = g.gyro_bias_alarm
        self._watch_s = g.gyro_bias_watch_s
        sd = g.angular_accel_bias_relearn_std_rps2
        self._relearn_var = sd * sd
        #: Time of the latest gyro sample, fused or not, s.
        self.t_sample = -math.inf
        self._innov_mean = [0.0, 0.0, 0.0]  # exponential mean of the normalized innovations, per axis
        self._watch_rest_until = -math.inf
        rate = config.noise.gyro_rate_hz * g.gyro_bias_watch_s / cv.gyro_update_decimation
        self._watch_gain = 1.0 / rate if rate > 1.0 else 1.0

    # ------------------------------------------------------------------ epoch loop queries
    def seen_at(self, t: float) -> bool:
        """True when the gyro sample of epoch ``t`` (s) was already taken."""
        return abs(self.t_sample - t) <= self._sync_tolerance_s

    def expected_at(self, t: float) -> bool:
        """True when an epoch at ``t`` (s) should wait for its gyro sample: AAINS, and the stream is alive."""
        return self.enabled and t - self.t_sample <= self._timeout_s

    def health_at(self, t: float) -> int:
        """The source's health bits for a state at ``t`` (s): latched rejection, timeout."""
        if not self.enabled:
            return 0
        bits = _GYRO_REJECTED if self.status.innovation_rejected else 0
        if t - self.t_sample > self._timeout_s:
            bits |= _GYRO_TIMEOUT
        return bits

    # ------------------------------------------------------------------ solution events
    def clear(self) -> None:
        """Drop the residuals not yet fused (a gap, a realignment, a reset: they describe another rate)."""
        self._sum, self._n = [0.0, 0.0, 0.0], 0
        self._sum_w2 = 0.0

    # ------------------------------------------------------------------ fusion
    def fuse(self, omega_raw: Vector3, t: float) -> None:
        """Take the gyro sample of epoch ``t`` (s), ``omega_raw`` in rad/s body; fuse when N residuals are in."""
        core = self._core
        nom = core.nom
        assert nom is not None
        self.t_sample = t
        w = nom.omega_ib_b
        if self._gbs:  # the gyro reads omega + b_g
            bg = core.b_g
            w = (w[0] + bg[0], w[1] + bg[1], w[2] + bg[2])
        acc = self._sum
        acc[0] += w[0] - omega_raw[0]
        acc[1] += w[1] - omega_raw[1]
        acc[2] += w[2] - omega_raw[2]
        self._n += 1
        n = self._n
        k2 = self._k_sf2
        if k2 > 0.0:
            self._sum_w2 += omega_raw[0] ** 2 + omega_raw[1] ** 2 + omega_raw[2] ** 2
        if n < self._decimation:
            return
        z = np.array(acc) / n
        R = self._R_by_n[n - 1]
        if k2 > 0.0:
            # the scale-factor error is the same in every sample of the mean: not divided by n
            R = R + np.eye(3) * (k2 * self._sum_w2 / n)
        self.clear()
        m = measurements.gyro_residual(z, R, self._gbs)
        res = core.fuse(m, self._threshold, t)
        update_aid_source_status(self.status, m, res, t)
        if res.S is not None:
            self._watch_bias(m.z, res.S)
        if not res.accepted and t - self.status.time_last_fuse > self._reset_after_s:
            self._reset_rate(omega_raw, t)

    def _watch_bias(self, z: Array, S: Array) -> None:
        """Exponential average of the per-axis normalized gyro innovations; a persistent mean means the
        angular-accelerometer bias moved (see ``gates.gyro_bias_alarm``)."""
        if self._alarm <= 0.0:
            return
        zl = z.tolist()
        a = self._watch_gain
        mean = self._innov_mean
        for i in range(3):
            mean[i] += a * (zl[i] / math.sqrt(S[i, i]) - mean[i])
        if self.t_sample < self._watch_rest_until:
            return
        if max(abs(mean[0]), abs(mean[1]), abs(mean[2])) > self._alarm:
            self._relearn_bias()

    def _relearn_bias(self) -> None:
        """Raise the angular-accelerometer bias uncertainty to ``gates.angular_accel_bias_relearn_std_rps2``."""
        kf = self._core.kf
        assert kf is not None
        P = kf.P
        P[BALPHA, :] = 0.0
        P[:, BALPHA] = 0.0
        P[BALPHA, BALPHA] = np.eye(3) * self._relearn_var
        self._innov_mean = [0.0, 0.0, 0.0]
        self._watch_rest_until = self.t_sample + self._watch_s
        self._core.count("angular_accel_bias_relearns")
        self._core.raise_flags(_ANGULAR_ACCEL_BIAS_RELEARN)

    def _reset_rate(self, omega_raw: Vector3, t: float) -> None:
        """Persistent gyro rejection (a wrong angular-rate state, e.g. after an angular-accelerometer fault):
        take the rate from the gyro and forget the rate's correlations."""
        core = self._core
        nom, kf = core.nom, core.kf
        assert nom is not None and kf is not None
        self.clear()  # residuals against the old rate are void
        P = kf.P
        P[DOMEGA, :] = 0.0
        P[:, DOMEGA] = 0.0
        P[DOMEGA, DOMEGA] = self.R
        if self._gbs:  # omega = gyro - b_g: the rate error is the gyro noise minus the bias error
            bg = core.b_g
            omega_raw = (omega_raw[0] - bg[0], omega_raw[1] - bg[1], omega_raw[2] - bg[2])
            P[DOMEGA, :] = -P[BG, :]
            P[:, DOMEGA] = -P[:, BG]
            P[DOMEGA, DOMEGA] = self.R + P[BG, BG]
        nom.omega_ib_b = omega_raw
        core.count("gyro_resets")
        core.raise_flags(_GYRO_RESET)
        self._relearn_bias()  # a rate that ran away is most likely a changed bias
        self.status.mark_reset(t)
