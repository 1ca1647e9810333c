"""Heading from the GPS course over ground, for vehicles that head along their track (a car, a boat, a plane).

AINS has no gyro: its heading is the double integral of the angular accelerometer, observed only through GPS
velocity while the vehicle accelerates. On car-figure8 (industrial grade) the angular accelerometer's white noise
alone (its bias removed exactly) walks the integrated rate by 0.03 rad/s in 45 s, and AINS's heading wanders
-20..+7 deg even from a perfect start (docs/estimator-hardware.md): no reset of its attitude holds it below 2 deg.
This source measures the heading directly: ``z = yaw_est - course``, the course taken from the fix's horizontal
velocity and moved to the estimator's epoch by the heading rate times the fix's delay, ``H`` selecting
``eps_D`` (a rotation about the down axis changes the heading of the body x axis by exactly its angle). Its
1-sigma is ``recovery.course_heading_std_deg`` (the vehicle's sideslip; 0, the default, turns it off) plus the
fix's velocity 1-sigma over its speed; fused above ``recovery.course_min_speed_mps`` only.

ArduPilot EKF3 uses the course once, to align the yaw in flight (``realignYawGPS``); here it is a measurement
every fix, and the alignment is its reset: when every course update over ``recovery.attitude_reset_after_s`` was
rejected (a heading 45-180 deg off, which the EKF linearized there never corrects), the heading is set to the
course (``realigns.attitude.course``, ``Health.ATTITUDE_RESET``). Wrong for a vehicle that slips or moves
sideways (a multirotor: 6-10 deg on drone-race): off by default.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import EstimatorConfig, chi2_threshold
from ..indices import EPS
from ..measurements import Measurement
from ..mechanization import Nominal
from ..samples import GpsFix
from .base import AidSource, FilterCore, update_aid_source_status


def heading_of(nom: Nominal) -> float:
    """Heading (rad) of the body x axis in the navigation frame, ``atan2(C_nb[1, 0], C_nb[0, 0])``."""
    w, x, y, z = nom.q_nb
    return math.atan2(2.0 * (x * y + w * z), 1.0 - 2.0 * (y * y + z * z))


def heading_rate(nom: Nominal) -> float:
    """Rate of the heading (rad/s): the down component of ``C_nb omega_ib_b`` (the Earth's rate neglected)."""
    w, x, y, z = nom.q_nb
    o = nom.omega_ib_b
    return 2.0 * (x * z - w * y) * o[0] + 2.0 * (y * z + w * x) * o[1] + (1.0 - 2.0 * (x * x + y * y)) * o[2]


class CourseHeadingAiding(AidSource):
    """The course-over-ground heading measurement and its reset.

    Parameters
    ----------
    core : FilterCore
    config : EstimatorConfig
    """

    def __init__(self, core: FilterCore, config: EstimatorConfig) -> None:
        super().__init__(core, "course_heading", chi2_threshold(config.gates.gps_velocity_sigma, 1), 0)
        rc = config.recovery
        self._std = math.radians(rc.course_heading_std_deg)
        self._min_speed = rc.course_min_speed_mps
        self._reset_after = rc.attitude_reset_after_s
        self._n = config.n_states
        #: the residual (rad) of the latest attempt, for the reset
        self.residual = 0.0

    def measurement(self, fix: GpsFix, delay_s: float) -> Measurement | None:
        """The heading measurement of ``fix``, ``delay_s`` (s) older than the estimator's epoch; None when the fix
        has no velocity or is slower than ``course_min_speed_mps``."""
        nom = self._core.nom
        assert nom is not None
        v = fix.v_eb_n
        if v is None:
            return None
        speed = math.hypot(v[0], v[1])
        if speed < self._min_speed:
            return None
        course = math.atan2(v[1], v[0]) + heading_rate(nom) * delay_s
        sd_v = fix.vel_std / speed if fix.vel_std is not None else 0.0
        H = np.zeros((1, self._n))
        H[0, EPS.start + 2] = 1.0
        z = np.array([math.remainder(heading_of(nom) - course, 2.0 * math.pi)])
        return Measurement(self.status.name, z, H, np.array([[self._std**2 + sd_v**2]]))

    def fuse(self, fix: GpsFix, t: float, delay_s: float) -> bool | None:
        """Fuse the course of ``fix`` at estimator time ``t`` (s); True when accepted, None when not measured.
        After a rejection, :meth:`reset_due` says whether the heading should be set to the course."""
        m = self.measurement(fix, delay_s)
        if m is None:
            return None
        self.residual = float(m.z[0])
        res = self._core.fuse(m, self._threshold, fix.time)
        update_aid_source_status(self.status, m, res, t)
        return res.accepted

    def reset_due(self, t: float) -> bool:
        """No course update accepted for ``attitude_reset_after_s`` up to ``t`` (s)."""
        return t - self.status.time_last_fuse > self._reset_after

    def reset_std(self) -> float:
        """1-sigma of the heading after a reset to the course, rad."""
        return self._std
