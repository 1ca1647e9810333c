"""From the filter's frames (NED navigation frame, FRD body) to ROS's (REP-103/105: ENU world, FLU body).

Rotations:

- ``T_ENU_NED`` swaps north and east and negates down; it is a proper rotation (180 deg about (1, 1, 0)/sqrt 2),
  scalar-first quaternion ``(0, s, s, 0)`` with ``s = 1/sqrt 2``.
- ``D_FLU_FRD = diag(1, -1, -1)``, 180 deg about x: ``(0, 1, 0, 0)``.
- ``q_enu_flu = q_enu_ned * q_nb * q_frd_flu``; multiplied out (Hamilton, scalar first) it is
  ``(s (w + z), s (x + y), s (x - y), s (w - z))`` for ``q_nb = (w, x, y, z)`` (:func:`q_enu_flu`).

Covariances (the estimator's errors are "estimated minus true", :mod:`estimator`): every output block is a linear
map ``J`` of the 18-state error covariance ``P``, published as ``J P J^T``:

- pose (world ENU): position ``T dp_n``, attitude ``T eps_n``. ``eps_n`` is a small rotation of the navigation
  frame (``C_nb_est = (I + [eps_n x]) C_nb_true``), which is what ROS's "rotation about the fixed axes" of the
  pose covariance is; the same ``T`` expresses it in ENU.
- twist (child FLU): ``v_b = C_bn v_n`` gives ``d(v_b) = C_bn dv_n + C_bn [v_n x] eps_n``; the rate error is
  ``domega_b``; both then FRD to FLU with ``D``.

Position in the world frame is the ENU offset from an origin (the first fix by default), computed exactly
through ECEF (:func:`enu_offset`), so it is right at any distance from the origin (the frame is the tangent
plane at the origin, which is what a fixed ``map`` frame is).
"""

from __future__ import annotations

import math
from typing import Final

import numpy as np
from numpy.typing import NDArray

from alphanav.estimator.earth import E2, OMEGA_IE, A, C_en, llh_to_ecef
from alphanav.estimator.indices import BLOCKS, N_STATES

Array = NDArray[np.float64]

_S: Final = math.sqrt(0.5)
T_ENU_NED: Final = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
D_FLU_FRD: Final = np.diag([1.0, -1.0, -1.0])

_A: Final = A
_E2: Final = E2

_DP, _DV, _EPS, _DW = (BLOCKS[k] for k in ("dp_n", "dv_n", "eps_n", "domega_b"))
#: Error-state indices of the pose block in ROS order (x=E, y=N, z=U; rotations about E, N, U) and their signs.
POSE_INDEX: Final = np.array([_DP.start + 1, _DP.start, _DP.start + 2, _EPS.start + 1, _EPS.start, _EPS.start + 2])
POSE_SIGN: Final = np.array([1.0, 1.0, -1.0, 1.0, 1.0, -1.0])
_POSE_SIGNS: Final = np.outer(POSE_SIGN, POSE_SIGN)
_TWIST_BLOCK: Final = slice(_DV.start, _DW.stop)  # dv_n, eps_n, domega_b: 9 contiguous states


def q_enu_flu(q_nb: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
    """Body FLU to ENU, scalar first, from ``q_nb`` (body FRD to NED, scalar first); scalar part >= 0."""
    w, x, y, z = q_nb
    q = (_S * (w + z), _S * (x + y), _S * (x - y), _S * (w - z))
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def frd_to_flu(v: tuple[float, float, float]) -> tuple[float, float, float]:
    """A body vector from FRD to FLU."""
    return (v[0], -v[1], -v[2])


def dcm_bn(q_nb: tuple[float, float, float, float]) -> Array:
    """``C_bn`` (NED to body FRD) of ``q_nb``."""
    w, x, y, z = q_nb
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)],
            [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)],
            [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


class EnuOrigin:
    """The world frame's origin: a geodetic point; ENU offsets from it through ECEF (exact).

    Parameters
    ----------
    lat, lon : float
        rad.
    height : float
        m above the WGS84 ellipsoid.
    """

    def __init__(self, lat: float, lon: float, height: float) -> None:
        self.lat, self.lon, self.height = lat, lon, height
        self._r0 = llh_to_ecef(lat, lon, height)
        self._C_ne = T_ENU_NED @ C_en(lat, lon).T  # ECEF -> ENU at the origin

        self._rows = self._C_ne.tolist()
        self._x0, self._y0, self._z0 = (float(v) for v in self._r0)

    def enu_offset(self, lat: float, lon: float, height: float) -> tuple[float, float, float]:
        """East, north, up of the point from the origin, m (scalar arithmetic: a few us, no numpy call)."""
        sl, cl = math.sin(lat), math.cos(lat)
        r_n = _A / math.sqrt(1.0 - _E2 * sl * sl)
        dx = (r_n + height) * cl * math.cos(lon) - self._x0
        dy = (r_n + height) * cl * math.sin(lon) - self._y0
        dz = (r_n * (1.0 - _E2) + height) * sl - self._z0
        (a, b, c), (d, e, f), (g, h, i) = self._rows
        return (a * dx + b * dy + c * dz, d * dx + e * dy + f * dz, g * dx + h * dy + i * dz)

    def enu_offset_reference(self, lat: float, lon: float, height: float) -> Array:
        """The same through :mod:`estimator.earth` (numpy), the oracle of :meth:`enu_offset` in the tests."""
        out: Array = self._C_ne @ (llh_to_ecef(lat, lon, height) - self._r0)
        return out


def error_covariance(std: tuple[float, ...], covariance: tuple[float, ...] | None) -> Array:
    """The 18x18 error covariance of a state: the full matrix when it is published, else ``diag(std^2)``."""
    if covariance is not None:
        return np.array(covariance, dtype=float).reshape(N_STATES, N_STATES)
    return np.diag(np.square(np.array(std, dtype=float)))


def pose_covariance(P: Array) -> Array:
    """6x6 pose covariance in the world ENU frame: (E, N, U, rotation about E, N, U)."""
    return P[np.ix_(POSE_INDEX, POSE_INDEX)] * _POSE_SIGNS


def twist_jacobian(q_nb: tuple[float, float, float, float], v_eb_n: tuple[float, float, float]) -> Array:
    """6x9 Jacobian of (linear velocity FLU, angular rate FLU) over (dv_n, eps_n, domega_b)."""
    DC = D_FLU_FRD @ dcm_bn(q_nb)
    vn, ve, vd = v_eb_n
    skew_v = np.array([[0.0, -vd, ve], [vd, 0.0, -vn], [-ve, vn, 0.0]])
    J = np.zeros((6, 9))
    J[:3, :3] = DC
    J[:3, 3:6] = DC @ skew_v
    J[3:, 6:] = D_FLU_FRD
    return J


def twist_covariance(P: Array, q_nb: tuple[float, float, float, float], v_eb_n: tuple[float, float, float]) -> Array:
    """6x6 twist covariance in the child FLU frame: (vx, vy, vz, wx, wy, wz)."""
    J = twist_jacobian(q_nb, v_eb_n)
    block = P[_TWIST_BLOCK, _TWIST_BLOCK]
    out: Array = J @ block @ J.T
    return out


def body_block_flu(P: Array, block: str) -> Array:
    """3x3 covariance of one body-frame error block (``domega_b``, ``b_alpha``, ...) in FLU."""
    s = BLOCKS[block]
    out: Array = P[s, s] * np.outer([1.0, -1.0, -1.0], [1.0, -1.0, -1.0])
    return out


def omega_nb_b(
    omega_ib_b: tuple[float, float, float],
    q_nb: tuple[float, float, float, float],
    lat: float,
    height: float,
    v_eb_n: tuple[float, float, float],
) -> Array:
    """Body rate relative to the navigation frame, FRD: ``omega_ib_b - C_bn (omega_ie_n + omega_en_n)``.

    What ROS's twist means (the rate relative to the world frame); it differs from the IMU's inertial rate by the
    Earth's rotation (7.3e-5 rad/s) and the transport rate (speed over Earth radius).
    """
    out: Array = np.asarray(omega_ib_b, dtype=float) - dcm_bn(q_nb) @ np.array(_omega_in_n(lat, height, v_eb_n))
    return out


def _omega_in_n(lat: float, height: float, v_eb_n: tuple[float, float, float]) -> tuple[float, float, float]:
    """Earth rate plus transport rate, NED, rad/s."""
    sl, cl = math.sin(lat), math.cos(lat)
    den = math.sqrt(1.0 - _E2 * sl * sl)
    r_n, r_m = _A / den, _A * (1.0 - _E2) / den**3
    vn, ve, _ = v_eb_n
    return (
        OMEGA_IE * cl + ve / (r_n + height),
        -vn / (r_m + height),
        -OMEGA_IE * sl - ve * sl / cl / (r_n + height),
    )


def omega_nb_b_frd(
    omega_ib_b: tuple[float, float, float],
    q_nb: tuple[float, float, float, float],
    lat: float,
    height: float,
    v_eb_n: tuple[float, float, float],
) -> tuple[float, float, float]:
    """:func:`omega_nb_b` in scalar arithmetic (the publishing path)."""
    a, b, c = _omega_in_n(lat, height, v_eb_n)
    w, x, y, z = q_nb
    return (
        omega_ib_b[0] - ((1 - 2 * (y * y + z * z)) * a + 2 * (x * y + w * z) * b + 2 * (x * z - w * y) * c),
        omega_ib_b[1] - (2 * (x * y - w * z) * a + (1 - 2 * (x * x + z * z)) * b + 2 * (y * z + w * x) * c),
        omega_ib_b[2] - (2 * (x * z + w * y) * a + 2 * (y * z - w * x) * b + (1 - 2 * (x * x + y * y)) * c),
    )
