"""What every aiding source shares: its status record, the routine that fills it, and the filter it fuses into."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from ..kalman import CovarianceFilter, UpdateResult
from ..measurements import Measurement
from ..mechanization import Nominal
from ..samples import Vector3

Array = NDArray[np.float64]


@dataclass(slots=True)
class AidSourceStatus:
    """The latest fusion attempt of one aiding source and its totals (PX4 EKF2's ``estimator_aid_source``).

    Attributes
    ----------
    name : str
        The source's name in counters and test ratios (``"gyro"``, ``"gps_position"``, ``"gps_velocity"``).
    time_last_fuse : float
        Estimator time of the latest accepted update, or of the start or reset of the solution if later, s.
    test_ratio : float or None
        NIS of the latest attempt divided by the gate threshold (> 1: rejected); None before the first.
    innovation : ndarray, shape (m,) or None
        Residual ``z = h(x_est) - y`` of the latest attempt, in the measurement's units.
    innovation_covariance : ndarray, shape (m, m) or None
        ``S = H P H^T + R`` of the latest attempt (None when it was not positive definite).
    fused, rejected : int
        Updates accepted and rejected by the gate since the estimator was created.
    innovation_rejected : bool
        The latest attempt was rejected; stays set until an update is accepted or the source resets.
    """

    name: str
    time_last_fuse: float = -math.inf
    test_ratio: float | None = None
    innovation: Array | None = None
    innovation_covariance: Array | None = None
    fused: int = 0
    rejected: int = 0
    innovation_rejected: bool = False

    @property
    def innovation_variance(self) -> Array | None:
        """The diagonal of :attr:`innovation_covariance`, shape (m,)."""
        S = self.innovation_covariance
        return None if S is None else np.diagonal(S).copy()

    def mark_reset(self, t: float) -> None:
        """The source reset the state it measures at time ``t`` (s): its rejections are void."""
        self.time_last_fuse = t
        self.innovation_rejected = False


def update_aid_source_status(status: AidSourceStatus, m: Measurement, res: UpdateResult, t_fuse: float) -> None:
    """Record one fusion attempt of measurement ``m`` with outcome ``res`` (PX4's ``updateAidSourceStatus``).

    ``t_fuse`` is the source's time of the attempt, s; it becomes ``time_last_fuse`` when the update was accepted.
    """
    status.test_ratio = res.test_ratio
    status.innovation = m.z
    status.innovation_covariance = res.S
    if res.accepted:
        status.fused += 1
        status.time_last_fuse = t_fuse
        status.innovation_rejected = False
    else:
        status.rejected += 1
        status.innovation_rejected = True


class AidSource:
    """What every source does alike: a status record, a gate threshold, a latched rejection bit, a start.

    Parameters
    ----------
    core : FilterCore
        The navigator the source fuses into.
    name : str
        The status record's name.
    threshold : float
        Chi-square gate threshold of the source's NIS.
    rejected_bit : int
        The :class:`estimator.health.Health` bit that reports a latched rejection.
    """

    def __init__(self, core: FilterCore, name: str, threshold: float, rejected_bit: int) -> None:
        self._core = core
        self.status = AidSourceStatus(name)
        self._threshold = threshold
        self._rejected_bit = rejected_bit

    def health(self) -> int:
        """The source's health bits: the latched rejection."""
        return self._rejected_bit if self.status.innovation_rejected else 0

    def start(self, t: float) -> None:
        """A solution starts at ``t`` (s): the source's timeouts count from there."""
        self.status.time_last_fuse = t


class FilterCore(Protocol):
    """What a source needs of the navigator: the solution, the covariance, fusion, counters and event flags."""

    nom: Nominal | None
    kf: CovarianceFilter | None
    #: The gyro bias estimate, rad/s, body (TINS; AAINS with the 21-state model).
    b_g: Vector3

    def fuse(self, m: Measurement, threshold: float, t: float) -> UpdateResult:
        """Gate ``m`` against ``threshold``, update the covariance and correct the solution when accepted;
        ``t`` is the measurement's time, s (for the update hook)."""
        ...

    def count(self, key: str) -> None:
        """Add one to the estimator counter ``key``."""
        ...

    def raise_flags(self, bits: int) -> None:
        """Set health bits (:class:`estimator.health.Health` values) on the next navigation state only."""
        ...
