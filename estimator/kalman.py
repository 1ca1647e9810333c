"""Error-state Kalman filter core: covariance propagation, gated Joseph-form updates, covariance health.

The filter holds only the covariance ``P`` of the error state; the error itself is fed back into the nominal
solution after every accepted update and reset to zero (closed loop), so the a-priori error estimate is always
zero. With this package's residual ``z = h(x_est) - y ~ H dx``, the estimated error (estimated minus true) is
``dx = K z``, and the correction subtracts it from the nominal solution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .measurements import Measurement

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class UpdateResult:
    """The outcome of one measurement update.

    Attributes
    ----------
    accepted : bool
    test_ratio : float
        Normalized innovation squared divided by the gate threshold (> 1: rejected).
    nis : float
        Normalized innovation squared ``z^T S^-1 z``.
    dx : ndarray, shape (n,) or None
        Estimated error state (estimated minus true) when accepted.
    S : ndarray, shape (m, m) or None
        Innovation covariance ``H P H^T + R`` of the prior (None when it was not positive definite).
    """

    accepted: bool
    test_ratio: float
    nis: float
    dx: Array | None
    S: Array | None = None


def spd_inverse(S: Array) -> Array | None:
    """Inverse of a symmetric positive-definite matrix through its Cholesky factor; None if not positive definite.

    The 1x1, 2x2 and 3x3 cases (every measurement here) are written out in floats: ``numpy.linalg`` costs
    several microseconds per call on such small matrices.
    """
    n = S.shape[0]
    if n == 3:
        (a00, _, _), (a10, a11, _), (a20, a21, a22) = S.tolist()  # the lower triangle of a symmetric S
        if not a00 > 0.0:
            return None
        l00 = math.sqrt(a00)
        l10, l20 = a10 / l00, a20 / l00
        d11 = a11 - l10 * l10
        if not d11 > 0.0:
            return None
        l11 = math.sqrt(d11)
        l21 = (a21 - l20 * l10) / l11
        d22 = a22 - l20 * l20 - l21 * l21
        if not d22 > 0.0:
            return None
        l22 = math.sqrt(d22)
        # M = L^-1 (lower triangular), S^-1 = M^T M
        m00, m11, m22 = 1.0 / l00, 1.0 / l11, 1.0 / l22
        m10 = -l10 * m00 * m11
        m21 = -l21 * m11 * m22
        m20 = -(l20 * m00 + l21 * m10) * m22
        s00 = m00 * m00 + m10 * m10 + m20 * m20
        s01 = m10 * m11 + m20 * m21
        s02 = m20 * m22
        s11 = m11 * m11 + m21 * m21
        s12 = m21 * m22
        s22 = m22 * m22
        return np.array([[s00, s01, s02], [s01, s11, s12], [s02, s12, s22]])
    if n == 1:
        v = float(S[0, 0])
        return np.array([[1.0 / v]]) if v > 0.0 else None
    try:
        L = np.linalg.cholesky(S)
    except np.linalg.LinAlgError:
        return None
    Linv = np.linalg.solve(L, np.eye(n))
    return np.asarray(Linv.T @ Linv)


class CovarianceFilter:
    """The error covariance (18x18, or 21x21 with the gyro bias) with its propagation, update and repair.

    Parameters
    ----------
    P0 : ndarray, shape (n, n)
        Initial covariance.
    max_variance : ndarray, shape (n,)
        Upper bound of each variance; a larger one is clipped (with its correlations scaled) and flagged.
    """

    def __init__(self, P0: Array, max_variance: Array) -> None:
        self.P = np.array(P0, dtype=float)
        self._max_var = np.asarray(max_variance, dtype=float)

    def predict_diagonal_noise(self, Phi: Array, qd_diag: Array) -> None:
        """``P <- Phi P Phi^T + diag(qd)``: the per-epoch fast path (see :func:`error_model.discretize_fast`).

        Not symmetrized here: :meth:`update` and :meth:`check` do that, once per epoch.
        """
        P = Phi @ self.P @ Phi.T
        P.flat[:: P.shape[0] + 1] += qd_diag
        self.P = P

    def update(self, m: Measurement, threshold: float) -> UpdateResult:
        """Gated update with the Joseph form ``(I - K H) P (I - K H)^T + K R K^T``.

        The Joseph form is evaluated as ``P - K B^T - B K^T + K S K^T`` with ``B = P H^T`` and
        ``S = H P H^T + R``: the same expression multiplied out, costing only products with the (18, m) matrices
        ``K`` and ``B``; the result is symmetric up to rounding (:meth:`check` symmetrizes it). ``S`` is inverted
        through its Cholesky factor; a non-positive-definite ``S`` rejects the update. The residual is always
        tested; a rejected update leaves ``P`` unchanged.
        """
        P = self.P
        if m.select is not None:  # H selects states: B and S are slices of P, no product needed
            B = P[:, m.select]
            S = P[m.select, m.select] + m.R
        else:
            B = P @ m.H.T
            S = m.H @ B + m.R
        Sinv = spd_inverse(S)
        if Sinv is None:
            return UpdateResult(False, float("inf"), float("inf"), None, None)
        w = Sinv @ m.z
        nis = float(m.z @ w)
        ratio = nis / threshold
        if not ratio <= 1.0:  # also rejects NaN
            return UpdateResult(False, ratio, nis, None, S)
        K = B @ Sinv
        KBt = K @ B.T
        P_new = P - KBt
        P_new -= KBt.T
        P_new += (K @ S) @ K.T
        self.P = P_new
        return UpdateResult(True, ratio, nis, B @ w, S)

    def check(self) -> bool:
        """Symmetrize the covariance, and repair it if it went bad; True when a repair was needed.

        Every variance must be finite, non-negative (zero is the variance of an inactive state) and within its
        bound. A non-finite or negative one rebuilds the covariance from its symmetric part with eigenvalues
        clipped at zero; variances above their bound are scaled down to it with their correlations kept.
        """
        P = self.P
        P += P.T
        P *= 0.5
        d = np.diagonal(P)
        if d.min() >= 0.0 and (d <= self._max_var).all():  # False for NaN as well
            return False
        finite = bool(np.isfinite(d).all())
        if not finite or d.min() < 0.0:
            P = np.nan_to_num(self.P, nan=0.0, posinf=0.0, neginf=0.0)
            vals, vecs = np.linalg.eigh(0.5 * (P + P.T))
            self.P = (vecs * np.clip(vals, 0.0, None)) @ vecs.T
            d = np.diagonal(self.P)
        scale = np.sqrt(np.minimum(1.0, self._max_var / np.maximum(d, 1e-300)))
        P = self.P * np.outer(scale, scale)
        self.P = 0.5 * (P + P.T)
        return True
