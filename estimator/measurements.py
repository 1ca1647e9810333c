"""Measurement models: the gyro residual of eq. 13 (AAINS), GPS position and GPS velocity with lever arm.

Every model returns the residual ``z = h(x_est) - y`` (predicted minus measured), its Jacobian ``H`` by the
error state (so that ``z ~ H dx + noise`` to first order, with ``dx`` "estimated minus true"), and the
measurement noise covariance ``R``. The residual is expressed in metres (position) or SI rates, never in radians
of latitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from . import earth
from .indices import DOMEGA, DP, DV, EPS, N_STATES
from .mechanization import Nominal, frame_rates
from .rotation import cross, qrotate, quat_to_dcm, skew
from .samples import GpsFix, Vector3

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Measurement:
    """One linearized measurement: residual ``z`` (m,), Jacobian ``H`` (m, 18), noise covariance ``R`` (m, m),
    and the name used in counters and test ratios. ``select`` is set when ``H`` only selects a block of states
    (``H = [0 .. I .. 0]``), so that the filter can slice instead of multiply."""

    name: str
    z: Array
    H: Array
    R: Array
    select: slice | None = None


#: Eq. 13: H_gyro = [0 0 0 I 0 0].
H_GYRO = np.zeros((3, N_STATES))
H_GYRO[:, DOMEGA] = np.eye(3)
H_GYRO.setflags(write=False)


def gyro(nom: Nominal, omega_gyro_b: Vector3, R: Array) -> Measurement:
    """Eq. 13: ``dz = omega_AAINS - omega_gyro``, ``H = [0 0 0 I 0 0]``.

    Parameters
    ----------
    nom : Nominal
        Its ``omega_ib_b`` is the AINS angular-rate state.
    omega_gyro_b : Vector3
        Gyro rate, rad/s, body.
    R : ndarray, shape (3, 3)
        Noise covariance of one gyro sample, (rad/s)^2 (built once by the caller: it does not change).
    """
    w = nom.omega_ib_b
    z = np.array([w[0] - omega_gyro_b[0], w[1] - omega_gyro_b[1], w[2] - omega_gyro_b[2]])
    return Measurement("gyro", z, H_GYRO, R, DOMEGA)


def gyro_residual(z: Array, R: Array) -> Measurement:
    """Eq. 13 for a residual ``z = omega_AAINS - omega_gyro`` (rad/s, shape (3,)) already formed, e.g. the mean
    of several epochs' residuals, with its noise covariance ``R``."""
    return Measurement("gyro", z, H_GYRO, R, DOMEGA)


def antenna_offset_n(nom: Nominal, lever_arm_b: Vector3) -> Vector3:
    """The antenna's offset from the IMU in NED, m: ``C_nb @ lever_arm_b``."""
    return qrotate(nom.q_nb, lever_arm_b)


def gps_position(nom: Nominal, fix: GpsFix, delay_s: float = 0.0, accel_n: Vector3 = (0.0, 0.0, 0.0)) -> Measurement:
    """GPS position residual in metres NED at the antenna, ``H = [I 0 -[(C_nb l_b) x] 0 0 0]``.

    Parameters
    ----------
    nom : Nominal
    fix : GpsFix
    delay_s : float
        How much older the fix is than ``nom``, s: the prediction is moved back to the fix's time with the
        current velocity and acceleration, ``p - v d + a d^2 / 2``.
    accel_n : Vector3
        Current acceleration over the Earth, NED, m/s^2.
    """
    r_m, r_n = earth.radii(nom.lat)
    lever_n = antenna_offset_n(nom, fix.lever_arm_b)
    v = nom.v_eb_n
    hd2 = 0.5 * delay_s * delay_s
    back = (
        -v[0] * delay_s + accel_n[0] * hd2,
        -v[1] * delay_s + accel_n[1] * hd2,
        -v[2] * delay_s + accel_n[2] * hd2,
    )
    # predicted antenna position minus measured, in metres along north, east, down at the IMU
    dn = (nom.lat - fix.lat) * (r_m + nom.h) + lever_n[0] + back[0]
    de = math.remainder(nom.lon - fix.lon, 2.0 * math.pi) * (r_n + nom.h) * math.cos(nom.lat)
    de += lever_n[1] + back[1]
    dd = -(nom.h - fix.height) + lever_n[2] + back[2]
    H = np.zeros((3, N_STATES))
    H[:, DP] = np.eye(3)
    H[:, EPS] = -skew(lever_n)
    var_ne = fix.pos_std_ne * fix.pos_std_ne
    R = np.diag([var_ne, var_ne, fix.pos_std_d * fix.pos_std_d])
    return Measurement("gps_position", np.array([dn, de, dd]), H, R)


def gps_velocity(
    nom: Nominal, fix: GpsFix, delay_s: float = 0.0, accel_n: Vector3 = (0.0, 0.0, 0.0)
) -> Measurement | None:
    """GPS velocity residual at the antenna, m/s NED; None when the fix has no velocity.

    The antenna moves with ``v + C_nb (omega_nb_b x l_b) = v + C_nb (omega_ib_b x l_b) - omega_in_n x l_n``
    (``l_n = C_nb l_b``), so ``H = [0  I + [l_n x] J_v  -[(C_nb (omega_ib_b x l_b)) x] + [omega_in_n x][l_n x]
    -C_nb [l_b x]  0  0]``, with ``J_v`` the transport rate's Jacobian by velocity. A fix ``delay_s`` older
    than ``nom`` is compared with ``v - a d`` (``accel_n`` the current acceleration over the Earth, NED, m/s^2).
    """
    if fix.v_eb_n is None or fix.vel_std is None:
        return None
    lever = fix.lever_arm_b
    w_ie, w_en, r_m, r_n = frame_rates(nom.lat, nom.h, nom.v_eb_n)
    w_in_n = (w_ie[0] + w_en[0], w_ie[1] + w_en[1], w_ie[2] + w_en[2])
    q = nom.q_nb
    lever_n = qrotate(q, lever)
    rel_ib = qrotate(q, cross(nom.omega_ib_b, lever))
    rel_in = cross(w_in_n, lever_n)
    v = nom.v_eb_n
    vf = fix.v_eb_n
    z = np.array(
        [
            v[0] + rel_ib[0] - rel_in[0] - accel_n[0] * delay_s - vf[0],
            v[1] + rel_ib[1] - rel_in[1] - accel_n[1] * delay_s - vf[1],
            v[2] + rel_ib[2] - rel_in[2] - accel_n[2] * delay_s - vf[2],
        ]
    )
    C_nb = quat_to_dcm(np.asarray(q))
    irm, irn = 1.0 / (r_m + nom.h), 1.0 / (r_n + nom.h)
    J_v = np.array([[0.0, irn, 0.0], [-irm, 0.0, 0.0], [0.0, -math.tan(nom.lat) * irn, 0.0]])
    L = skew(lever_n)
    H = np.zeros((3, N_STATES))
    H[:, DV] = np.eye(3) + L @ J_v
    H[:, EPS] = -skew(rel_ib) + skew(w_in_n) @ L
    H[:, DOMEGA] = -C_nb @ skew(lever)
    return Measurement("gps_velocity", z, H, np.eye(3) * (fix.vel_std * fix.vel_std))
