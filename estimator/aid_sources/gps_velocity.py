"""GPS velocity aiding: the antenna velocity in m/s NED, moved back to the fix's time.

Policy: fused whenever the fix carries a velocity and its accuracy; the gate is ``gates.gps_velocity_sigma``; a
rejection is latched (``GPS_VELOCITY_REJECTED``) until an update is accepted. Its reset is the position
source's (:mod:`.gps_position` resets the velocity with the position).
"""

from __future__ import annotations

from .. import measurements
from ..config import EstimatorConfig, chi2_threshold
from ..health import Health
from ..samples import GpsFix, Vector3
from .base import AidSource, FilterCore, update_aid_source_status

_GPS_VELOCITY_REJECTED = Health.GPS_VELOCITY_REJECTED.value


class GpsVelocityAiding(AidSource):
    """GPS velocity fusion.

    Parameters
    ----------
    core : FilterCore
    config : EstimatorConfig
    """

    def __init__(self, core: FilterCore, config: EstimatorConfig) -> None:
        super().__init__(
            core, "gps_velocity", chi2_threshold(config.gates.gps_velocity_sigma, 3), _GPS_VELOCITY_REJECTED
        )
        self._n_states = config.n_states

    def fuse(self, fix: GpsFix, t: float, delay_s: float, accel_n: Vector3) -> bool | None:
        """Fuse the velocity of ``fix`` at estimator time ``t`` (s) (see :meth:`GpsPositionAiding.fuse`); True
        when accepted, None when the fix has no velocity."""
        nom = self._core.nom
        assert nom is not None
        m = measurements.gps_velocity(nom, fix, delay_s, accel_n, self._n_states)
        if m is None:
            return None
        res = self._core.fuse(m, self._threshold, fix.time)
        update_aid_source_status(self.status, m, res, t)
        return res.accepted
