"""Rotations: unit quaternions (scalar first, Hamilton), rotation matrices, rotation vectors, Euler angles.

``q_ab`` and ``C_ab`` map frame b to frame a. ``quat_multiply(q_ab, q_bc) = q_ac``.
Functions that divide by an angle switch to their Taylor series below ``_SMALL_ANGLE`` (rad).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

_SMALL_ANGLE = 1e-4


def skew(v: Array) -> Array:
    """The cross-product matrix ``[v x]``: ``skew(a) @ b == cross(a, b)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_multiply(p: Array, q: Array) -> Array:
    """Hamilton product ``p * q`` of two scalar-first quaternions."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return np.array(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ]
    )


def quat_normalize(q: Array) -> Array:
    """Unit quaternion with non-negative scalar part (one of the two equivalent signs, chosen for stability)."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[0] < 0.0:
        n = -n
    return np.asarray(q, dtype=float) / n


def quat_to_dcm(q: Array) -> Array:
    """Rotation matrix ``C_ab`` of the unit quaternion ``q_ab``."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def dcm_to_quat(C: Array) -> Array:
    """Unit quaternion (scalar part >= 0) of a rotation matrix, by Shepperd's method (stable everywhere)."""
    tr = C[0, 0] + C[1, 1] + C[2, 2]
    cands = (tr, C[0, 0], C[1, 1], C[2, 2])
    i = max(range(4), key=lambda k: cands[k])
    if i == 0:
        w = 0.5 * math.sqrt(1.0 + tr)
        q = [w, (C[2, 1] - C[1, 2]) / (4 * w), (C[0, 2] - C[2, 0]) / (4 * w), (C[1, 0] - C[0, 1]) / (4 * w)]
    elif i == 1:
        x = 0.5 * math.sqrt(1.0 + 2 * C[0, 0] - tr)
        q = [(C[2, 1] - C[1, 2]) / (4 * x), x, (C[0, 1] + C[1, 0]) / (4 * x), (C[0, 2] + C[2, 0]) / (4 * x)]
    elif i == 2:
        y = 0.5 * math.sqrt(1.0 + 2 * C[1, 1] - tr)
        q = [(C[0, 2] - C[2, 0]) / (4 * y), (C[0, 1] + C[1, 0]) / (4 * y), y, (C[1, 2] + C[2, 1]) / (4 * y)]
    else:
        z = 0.5 * math.sqrt(1.0 + 2 * C[2, 2] - tr)
        q = [(C[1, 0] - C[0, 1]) / (4 * z), (C[0, 2] + C[2, 0]) / (4 * z), (C[1, 2] + C[2, 1]) / (4 * z), z]
    return quat_normalize(np.array(q))


def rotvec_to_quat(phi: Array) -> Array:
    """Quaternion of the rotation vector ``phi`` (axis times angle, rad)."""
    a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if a2 < _SMALL_ANGLE * _SMALL_ANGLE:
        # cos(a/2) and sin(a/2)/a to fourth order in a: error below 1e-20 at the switch
        c = 1.0 - a2 / 8.0 + a2 * a2 / 384.0
        s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    else:
        a = math.sqrt(a2)
        c = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    return np.array([c, s * phi[0], s * phi[1], s * phi[2]])


def quat_to_rotvec(q: Array) -> Array:
    """Rotation vector (rad) of a unit quaternion, angle in [0, pi]."""
    qn = quat_normalize(q)
    v = qn[1:]
    s = math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
    if s < _SMALL_ANGLE:
        # 2 atan2(s, w) / s = (2 / w) (1 - s^2 / (3 w^2) + ...), with s = |sin(angle/2)|, w = cos(angle/2)
        w = qn[0]
        return np.asarray(v * (2.0 / w) * (1.0 - s * s / (3.0 * w * w)), dtype=float)
    return np.asarray(v * (2.0 * math.atan2(s, qn[0]) / s), dtype=float)


def euler_to_dcm(roll: float, pitch: float, yaw: float) -> Array:
    """``C_nb`` from roll, pitch, yaw (rad), aerospace z-y-x sequence."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cp * cy, sr * sp * cy - cr * sy, cr * sp * cy + sr * sy],
            [cp * sy, sr * sp * sy + cr * cy, cr * sp * sy - sr * cy],
            [-sp, sr * cp, cr * cp],
        ]
    )


def dcm_to_euler(C: Array) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad) of ``C_nb``, aerospace z-y-x sequence."""
    roll = math.atan2(C[2, 1], C[2, 2])
    pitch = -math.asin(max(-1.0, min(1.0, C[2, 0])))
    yaw = math.atan2(C[1, 0], C[0, 0])
    return roll, pitch, yaw


def euler_to_quat(roll: float, pitch: float, yaw: float) -> Array:
    """``q_nb`` from roll, pitch, yaw (rad)."""
    return dcm_to_quat(euler_to_dcm(roll, pitch, yaw))
