"""Rotations, one function per operation: unit quaternions (scalar first, Hamilton), rotation matrices, rotation
vectors, Euler angles, cross products.

``q_ab`` and ``C_ab`` map frame b to frame a: ``qmul(q_ab, q_bc) = q_ac``, ``qrotate(q_ab, v_b) = v_a``.
Quaternions and 3-vectors are tuples of floats (:data:`Quat`, :data:`~estimator.samples.Vector3`); the
operations of the per-epoch path (:func:`cross`, :func:`qmul`, :func:`qexp`, :func:`qnormalize`,
:func:`qrotate`) are plain float arithmetic on them, several times faster than numpy on such small vectors
(``docs/design.md``, Estimator); they accept numpy arrays as well. Matrices are numpy arrays (:func:`skew`,
:func:`quat_to_dcm`, ...).
Functions that divide by an angle switch to their Taylor series below ``_SMALL_ANGLE`` (rad).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .samples import Vector3

Array = NDArray[np.float64]
#: A quaternion, scalar first (w, x, y, z).
Quat = tuple[float, float, float, float]

_SMALL_ANGLE = 1e-4


def cross(a: Vector3 | Array, b: Vector3 | Array) -> Vector3:
    """``a x b``."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def qmul(p: Quat | Array, q: Quat | Array) -> Quat:
    """Hamilton product ``p * q``."""
    pw, px, py, pz = p
    qw, qx, qy, qz = q
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


def qexp(phi: Vector3 | Array) -> Quat:
    """Quaternion of the rotation vector ``phi`` (rad), with the small-angle series below 1e-4 rad."""
    a2 = phi[0] * phi[0] + phi[1] * phi[1] + phi[2] * phi[2]
    if a2 < _SMALL_ANGLE * _SMALL_ANGLE:
        # cos(a/2) and sin(a/2)/a to fourth order in a: error below 1e-20 at the switch
        c = 1.0 - a2 / 8.0 + a2 * a2 / 384.0
        s = 0.5 - a2 / 48.0 + a2 * a2 / 3840.0
    else:
        a = math.sqrt(a2)
        c = math.cos(0.5 * a)
        s = math.sin(0.5 * a) / a
    return (c, s * phi[0], s * phi[1], s * phi[2])


def qnormalize(q: Quat | Array) -> Quat:
    """Unit quaternion with a non-negative scalar part."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[0] < 0.0:
        n = -n
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def qrotate(q: Quat | Array, v: Vector3 | Array) -> Vector3:
    """``C(q) @ v`` without forming the matrix: ``v + 2 w (u x v) + 2 u x (u x v)``."""
    w, x, y, z = q
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (
        v[0] + w * tx + (y * tz - z * ty),
        v[1] + w * ty + (z * tx - x * tz),
        v[2] + w * tz + (x * ty - y * tx),
    )


def skew(v: Vector3 | Array) -> Array:
    """The cross-product matrix ``[v x]``: ``skew(a) @ b == cross(a, b)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_to_dcm(q: Quat | Array) -> Array:
    """Rotation matrix ``C_ab`` of the unit quaternion ``q_ab``."""
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def dcm_to_quat(C: Array) -> Quat:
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
    return qnormalize((float(q[0]), float(q[1]), float(q[2]), float(q[3])))  # floats, not numpy scalars


def quat_to_rotvec(q: Quat | Array) -> Array:
    """Rotation vector (rad) of a unit quaternion, angle in [0, pi] (the inverse of :func:`qexp`)."""
    qn = np.array(qnormalize(q))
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


def euler_to_quat(roll: float, pitch: float, yaw: float) -> Quat:
    """``q_nb`` from roll, pitch, yaw (rad)."""
    return dcm_to_quat(euler_to_dcm(roll, pitch, yaw))
