"""Measurement models: the gyro residual of eq. 13 (AAINS), GPS position and GPS velocity with lever arm.

Every model builds ``H`` for the 18-state layout of eq. 10 or, with ``n_states=21``, for the AAINS layout with the
gyro bias (:data:`estimator.indices.BG`): there the gyro reads ``omega_true + b_g + noise``, so its residual
``omega_AAINS + b_g_est - omega_gyro`` has ``H = [0 0 0 I 0 0 I]``; GPS does not see ``b_g`` (zero columns).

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
from .indices import BG, DOMEGA, DP, DV, EPS, N_STATES, N_STATES_GYRO_BIAS
from .mechanization import Nominal, frame_rates
from .rotation import cross, qrotate, quat_to_dcm, skew
from .samples import GpsFix, Vector3

Array = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Measurement:
    """One linearized measurement: residual ``z`` (m,), Jacobian ``H`` (m, n), noise covariance ``R`` (m, m),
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

#: The gyro with its bias in the state (21 states): ``z = omega_AAINS + b_g - omega_gyro``, H = [0 0 0 I 0 0 I].
H_GYRO_BIAS = np.zeros((3, N_STATES_GYRO_BIAS))
H_GYRO_BIAS[:, DOMEGA] = np.eye(3)
H_GYRO_BIAS[:, BG] = np.eye(3)
H_GYRO_BIAS.setflags(write=False)


def gyro(nom: Nominal, omega_gyro_b: Vector3, R: Array, gyro_bias_b: Vector3 | None = None) -> Measurement:
    """Eq. 13: ``dz = omega_AAINS - omega_gyro``, ``H = [0 0 0 I 0 0]``; with the gyro bias estimate
    ``gyro_bias_b`` (21 states) ``dz = omega_AAINS + b_g - omega_gyro``, ``H = [0 0 0 I 0 0 I]``.

    Parameters
    ----------
    nom : Nominal
        Its ``omega_ib_b`` is the AINS angular-rate state.
    omega_gyro_b : Vector3
        Gyro rate, rad/s, body.
    R : ndarray, shape (3, 3)
        Noise covariance of one gyro sample, (rad/s)^2 (built once by the caller: it does not change).
    gyro_bias_b : Vector3, optional
        The estimated gyro bias, rad/s, body: given, the measurement is the 21-state one.
    """
    w = nom.omega_ib_b
    z = np.array([w[0] - omega_gyro_b[0], w[1] - omega_gyro_b[1], w[2] - omega_gyro_b[2]])
    if gyro_bias_b is None:
        return Measurement("gyro", z, H_GYRO, R, DOMEGA)
    z += gyro_bias_b
    return Measurement("gyro", z, H_GYRO_BIAS, R)


def gyro_residual(z: Array, R: Array, gyro_bias_states: bool = False) -> Measurement:
    """Eq. 13 for a residual ``z = omega_AAINS - omega_gyro`` (or ``+ b_g`` with ``gyro_bias_states``; rad/s,
    shape (3,)) already formed, e.g. the mean of several epochs' residuals, with its noise covariance ``R``."""
    if gyro_bias_states:
        return Measurement("gyro", z, H_GYRO_BIAS, R)
    return Measurement("gyro", z, H_GYRO, R, DOMEGA)


def antenna_offset_n(nom: Nominal, lever_arm_b: Vector3) -> Vector3:
    """The antenna's offset from the IMU in NED, m: ``C_nb @ lever_arm_b``."""
    return qrotate(nom.q_nb, lever_arm_b)


def gps_position(
    nom: Nominal,
    fix: GpsFix,
    delay_s: float = 0.0,
    accel_n: Vector3 = (0.0, 0.0, 0.0),
    n_states: int = N_STATES,
) -> Measurement:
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
    n_states : int
        Columns of ``H``: 18, or 21 with the gyro bias (zero columns: GPS does not see it).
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
    H = np.zeros((3, n_states))
    H[:, DP] = np.eye(3)
    H[:, EPS] = -skew(lever_n)
    var_ne = fix.pos_std_ne * fix.pos_std_ne
    R = np.diag([var_ne, var_ne, fix.pos_std_d * fix.pos_std_d])
    return Measurement("gps_position", np.array([dn, de, dd]), H, R)


def gps_velocity(
    nom: Nominal,
    fix: GpsFix,
    delay_s: float = 0.0,
    accel_n: Vector3 = (0.0, 0.0, 0.0),
    n_states: int = N_STATES,
) -> Measurement | None:
    """GPS velocity residual at the antenna, m/s NED; None when the fix has no velocity.

    The antenna moves with ``v + C_nb (omega_nb_b x l_b) = v + C_nb (omega_ib_b x l_b) - omega_in_n x l_n``
    (``l_n = C_nb l_b``), so ``H = [0  I + [l_n x] J_v  -[(C_nb (omega_ib_b x l_b)) x] + [omega_in_n x][l_n x]
    -C_nb [l_b x]  0  0]``, with ``J_v`` the transport rate's Jacobian by velocity. A fix ``delay_s`` older
    than ``nom`` is compared with ``v - a d`` (``accel_n`` the current acceleration over the Earth, NED, m/s^2).
    ``n_states`` (18 or 21) is the width of ``H``, as for :func:`gps_position`.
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
    H = np.zeros((3, n_states))
    H[:, DV] = np.eye(3) + L @ J_v
    H[:, EPS] = -skew(rel_ib) + skew(w_in_n) @ L
    H[:, DOMEGA] = -C_nb @ skew(lever)
    return Measurement("gps_velocity", z, H, np.eye(3) * (fix.vel_std * fix.vel_std))
