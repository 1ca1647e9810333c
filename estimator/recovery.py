"""Recovery in motion: when GPS velocity is rejected persistently, the attitude is taken to be wrong and reset.

A start in motion (a daemon restarted in flight) levels with the vehicle's acceleration mixed into gravity and with
a configured heading that may be anything; a filter that trusts that attitude rejects every GPS velocity, and
resetting position and velocity alone leaves the wrong attitude, so the rejections go on. PX4 EKF2 resets its yaw
from its emergency yaw estimator (``EKFGSF_yaw``) when its velocity innovations fail; this module does the same
with :class:`estimator.yaw_gsf.YawGsf`, and resets the tilt as well (a level start in a turn is off by the turn's
lateral acceleration over g, 10 deg and more).

:class:`AttitudeRecovery` owns the bank: the estimator feeds it every epoch's angular rate and specific force
(:meth:`AttitudeRecovery.imu`), every GPS velocity (:meth:`AttitudeRecovery.gps_velocity`) and the outcome of its
own GPS velocity update (:meth:`AttitudeRecovery.velocity_result`), which says when a reset is due.
:func:`reset_attitude` then replaces the attitude and its covariance; the estimator resets velocity and position to
the fix as its GPS reset does.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .config import RecoveryConfig
from .indices import BG, DOMEGA, EPS
from .mechanization import Nominal
from .rotation import qmul
from .samples import GpsFix, Vector3
from .yaw_gsf import YawGsf

Array = NDArray[np.float64]


def _yaw(q: tuple[float, ...]) -> float:
    w, x, y, z = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def attitude_difference_rad(q_a: tuple[float, ...], q_b: tuple[float, ...]) -> float:
    """Angle (rad) of the rotation between two attitudes ``q_nb``."""
    w, x, y, z = qmul(q_a, (q_b[0], -q_b[1], -q_b[2], -q_b[3]))  # type: ignore[arg-type]
    return 2.0 * math.atan2(math.sqrt(x * x + y * y + z * z), abs(w))


class AttitudeRecovery:
    """The yaw filters beside the estimator and the policy that decides an attitude reset.

    Parameters
    ----------
    config : RecoveryConfig
    """

    def __init__(self, config: RecoveryConfig) -> None:
        self.config = config
        self.gsf = YawGsf()
        self._period = 1.0 / config.filter_rate_hz
        self._sw = [0.0, 0.0, 0.0]
        self._sf = [0.0, 0.0, 0.0]
        self._sdt = 0.0
        self._t_vel_accepted = -math.inf
        self._t_heading_agrees = -math.inf
        #: why the latest reset was due: "gps_velocity_rejected" or "heading_inconsistent"
        self.reason = ""

    def start(self, t: float) -> None:
        """A solution starts (or restarts) at ``t`` (s): rejections count from there; the bank keeps running."""
        self._t_vel_accepted = self._t_heading_agrees = t

    def imu(self, omega_ib_b: Vector3, f_ib_b: Vector3, dt: float) -> None:
        """One epoch's angular rate (rad/s) and specific force (m/s^2), body, bias-corrected, over ``dt`` (s)."""
        sw, sf = self._sw, self._sf  # unrolled: this runs every epoch, on the kernel path too
        sw[0] += omega_ib_b[0] * dt
        sw[1] += omega_ib_b[1] * dt
        sw[2] += omega_ib_b[2] * dt
        sf[0] += f_ib_b[0] * dt
        sf[1] += f_ib_b[1] * dt
        sf[2] += f_ib_b[2] * dt
        self._sdt += dt
        if self._sdt >= self._period:
            self._flush()

    def _flush(self) -> None:
        d = self._sdt
        if d > 0.0:
            w, f = self._sw, self._sf
            self.gsf.predict((w[0] / d, w[1] / d, w[2] / d), (f[0] / d, f[1] / d, f[2] / d), d)
        self._sw, self._sf, self._sdt = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], 0.0

    def gps_velocity(self, fix: GpsFix, delay_s: float) -> None:
        """Fuse a fix's velocity into the bank, ``delay_s`` (s) older than the latest epoch."""
        if fix.v_eb_n is None or fix.vel_std is None:
            return
        self._flush()  # the bank at the epoch the estimator is at, so that the delay is the fix's own
        self.gsf.fuse_velocity(fix.time, fix.v_eb_n, fix.vel_std, delay_s)

    def velocity_result(
        self, t: float, accepted: bool, q_nb: tuple[float, float, float, float], heading_std: float
    ) -> bool:
        """The estimator's GPS velocity update at ``t`` (s) was ``accepted`` or not; True when an attitude reset
        is due. Two reasons, each with the bank converged and its attitude at least ``min_attitude_difference_deg``
        away from the estimator's ``q_nb``:

        - no GPS velocity accepted for ``attitude_reset_after_s`` (the estimator cannot follow GPS);
        - the bank is sharp (its yaw 1-sigma below ``heading_consistency_gsf_std_deg``) and the headings disagree by
          more than ``heading_consistency_sigma`` times their combined 1-sigma (the bank's at least
          ``reset_heading_std_min_deg``, the estimator's ``heading_std``, rad) for as long: the estimator accepts
          GPS but has converged to a wrong heading (a linearization far from the truth can)."""
        cfg = self.config
        gsf = self.gsf
        if accepted:
            self._t_vel_accepted = t
        if not gsf.converged:
            self._t_heading_agrees = t
            return False
        # in the order of the cheapest test first (every GPS velocity runs this; the check is off by default)
        sigma = cfg.heading_consistency_sigma
        if (
            sigma <= 0.0
            or not gsf.yaw_std < math.radians(cfg.heading_consistency_gsf_std_deg)  # not sharp
            or abs(math.remainder(gsf.yaw - _yaw(q_nb), 2.0 * math.pi))
            <= sigma * math.hypot(self.heading_std(), heading_std)
        ):
            self._t_heading_agrees = t
        rejected_long = t - self._t_vel_accepted > cfg.attitude_reset_after_s
        disagree_long = t - self._t_heading_agrees > cfg.attitude_reset_after_s
        if not (rejected_long or disagree_long):
            return False
        if attitude_difference_rad(gsf.attitude(), q_nb) <= math.radians(cfg.min_attitude_difference_deg):
            return False
        self.reason = "gps_velocity_rejected" if rejected_long else "heading_inconsistent"
        return True

    def reset_done(self, t: float) -> None:
        """An attitude reset was applied at ``t`` (s): the rejection timer starts again."""
        self._t_vel_accepted = self._t_heading_agrees = t

    def heading_std(self) -> float:
        """1-sigma of the heading after a reset, rad: the bank's, at least ``reset_heading_std_min_deg``."""
        return max(self.gsf.yaw_std, math.radians(self.config.reset_heading_std_min_deg))


def reset_attitude(
    nom: Nominal, P: Array, q_nb: tuple[float, float, float, float], level_std: float, heading_std: float
) -> None:
    """Replace the attitude of ``nom`` by ``q_nb`` and the attitude block of ``P`` by ``diag(level, level,
    heading)^2`` (rad), with its correlations dropped. The rate error (and, with 21 states, the gyro bias) keep
    their variances but lose their correlations with the attitude: those were learned with the wrong one."""
    nom.q_nb = q_nb
    P[EPS, :] = 0.0
    P[:, EPS] = 0.0
    P[EPS, EPS] = np.diag([level_std**2, level_std**2, heading_std**2])
    for block in (DOMEGA, BG) if P.shape[0] > BG.start else (DOMEGA,):
        d = np.diagonal(P[block, block]).copy()
        P[block, :] = 0.0
        P[:, block] = 0.0
        P[block, block] = np.diag(d)
