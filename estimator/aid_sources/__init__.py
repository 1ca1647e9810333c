"""Aiding sources: one module per measurement the filter fuses (PX4 EKF2's ``aid_sources/`` shape).

Each source owns its measurement model's use, its innovation gate, its timeout and its reset policy, and keeps a
typed :class:`AidSourceStatus` (test ratio, innovation and its covariance, fused and rejected counts, time of the
last fusion) filled by the one shared routine :func:`update_aid_source_status`. The navigator
(:mod:`estimator.navigator`) keeps the epoch loop, the prediction and the correction, and calls the sources.

- :mod:`.gyro`: the AAINS gyro measurement of eq. 13, with its bias watch and rate reset.
- :mod:`.gps_position`: GPS position at the antenna, with the reset to GPS after persistent rejection.
- :mod:`.gps_velocity`: GPS velocity at the antenna.
- :mod:`.course`: the heading from the GPS course over ground (vehicles that head along their track), with its
  reset.
"""

from .base import AidSource, AidSourceStatus, FilterCore, update_aid_source_status
from .course import CourseHeadingAiding
from .gps_position import GpsPositionAiding
from .gps_velocity import GpsVelocityAiding
from .gyro import GyroAiding

__all__ = [
    "AidSource",
    "AidSourceStatus",
    "CourseHeadingAiding",
    "FilterCore",
    "GpsPositionAiding",
    "GpsVelocityAiding",
    "GyroAiding",
    "update_aid_source_status",
]
