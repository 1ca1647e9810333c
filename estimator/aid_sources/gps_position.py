"""GPS position aiding: the antenna position in metres NED, moved back to the fix's time.

Policy: the gate is ``gates.gps_position_sigma``; a rejection is latched (``GPS_POSITION_REJECTED``) until an
update is accepted. After ``gates.gps_reset_after_s`` without an accepted position the filter, not the receiver,
is taken to be wrong (PX4 EKF2 does the same): position, and velocity when the fix has it, are reset to the fix
(``GPS_RESET``).
"""

from __future__ import annotations

import numpy as np

from .. import earth, measurements
from ..config import EstimatorConfig, chi2_threshold
from ..health import Health
from ..indices import DP, DV
from ..samples import GpsFix, Vector3
from .base import AidSource, FilterCore, update_aid_source_status

_GPS_POSITION_REJECTED = Health.GPS_POSITION_REJECTED.value
_GPS_RESET = Health.GPS_RESET.value


class GpsPositionAiding(AidSource):
    """GPS position fusion with its reset to GPS.

    Parameters
    ----------
    core : FilterCore
    config : EstimatorConfig
    """

    def __init__(self, core: FilterCore, config: EstimatorConfig) -> None:
        super().__init__(
            core, "gps_position", chi2_threshold(config.gates.gps_position_sigma, 3), _GPS_POSITION_REJECTED
        )
        self._reset_after_s = config.gates.gps_reset_after_s
        self._n_states = config.n_states

    def fuse(self, fix: GpsFix, t: float, delay_s: float, accel_n: Vector3) -> bool:
        """Fuse the position of ``fix`` at estimator time ``t`` (s), the fix ``delay_s`` older, with the current
        acceleration over the Earth ``accel_n`` (m/s^2 NED); True when accepted."""
        nom = self._core.nom
        assert nom is not None
        m = measurements.gps_position(nom, fix, delay_s, accel_n, self._n_states)
        res = self._core.fuse(m, self._threshold, fix.time)
        update_aid_source_status(self.status, m, res, t)
        return res.accepted

    def reset_if_stale(self, fix: GpsFix, t: float) -> None:
        """Reset to ``fix`` when no position was accepted for ``gates.gps_reset_after_s`` before ``t`` (s)."""
        if t - self.status.time_last_fuse > self._reset_after_s:
            self.reset_to(fix, t)

    def reset_to(self, fix: GpsFix, t: float, *, count: bool = True) -> None:
        """Position, and velocity when the fix has it, from ``fix`` at ``t`` (s), correlations dropped; counted as
        a GPS reset unless ``count`` is false (the attitude reset of :mod:`estimator.recovery` counts its own)."""
        core = self._core
        nom, kf = core.nom, core.kf
        assert nom is not None and kf is not None
        lever_n = measurements.antenna_offset_n(nom, fix.lever_arm_b)
        nom.set_position(*earth.displace(fix.lat, fix.lon, fix.height, -np.asarray(lever_n)))
        P = kf.P
        P[DP, :] = 0.0
        P[:, DP] = 0.0
        P[DP, DP] = np.diag([fix.pos_std_ne**2, fix.pos_std_ne**2, fix.pos_std_d**2])
        if fix.v_eb_n is not None and fix.vel_std is not None:
            nom.v_eb_n = fix.v_eb_n
            P[DV, :] = 0.0
            P[:, DV] = 0.0
            P[DV, DV] = np.eye(3) * fix.vel_std**2
        if count:
            core.count("gps_resets")
            core.raise_flags(_GPS_RESET)
        self.status.mark_reset(t)
