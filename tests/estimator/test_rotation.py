"""Quaternion, rotation matrix, rotation vector and Euler conversions, against scipy as the reference."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from alphanav.estimator import rotation as rot

angles = st.floats(-3.0, 3.0)


@given(st.tuples(angles, angles, angles), st.sampled_from([1.0, 1e-3, 1e-5, 1e-8]))
def test_rotvec_round_trip_and_against_scipy(v: tuple[float, float, float], scale: float) -> None:
    phi = np.array(v) * scale
    q = rot.qexp(phi)
    ref = Rotation.from_rotvec(phi).as_quat(scalar_first=True)
    if ref[0] * q[0] < 0:  # q and -q are the same rotation
        ref = -ref
    np.testing.assert_allclose(q, ref, atol=1e-15)
    if np.linalg.norm(phi) < 3.1:
        np.testing.assert_allclose(rot.quat_to_rotvec(q), phi, atol=1e-12)


@given(angles, st.floats(-1.5, 1.5), angles)
def test_euler_dcm_quat(roll: float, pitch: float, yaw: float) -> None:
    C = rot.euler_to_dcm(roll, pitch, yaw)
    np.testing.assert_allclose(C, Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(rot.dcm_to_euler(C), [roll, pitch, yaw], atol=1e-9)
    q = rot.dcm_to_quat(C)
    np.testing.assert_allclose(rot.quat_to_dcm(q), C, atol=1e-14)


def test_product_composes_like_matrices() -> None:
    rng = np.random.default_rng(7)
    q1 = rot.qexp(rng.normal(size=3))
    q2 = rot.qexp(rng.normal(size=3))
    np.testing.assert_allclose(rot.quat_to_dcm(rot.qmul(q1, q2)), rot.quat_to_dcm(q1) @ rot.quat_to_dcm(q2), atol=1e-14)
    v = rng.normal(size=3)
    np.testing.assert_allclose(rot.skew(v) @ q1[1:], np.cross(v, q1[1:]))
    np.testing.assert_allclose(rot.skew(tuple(v)), rot.skew(v))  # the tuple and the array form alike
    np.testing.assert_allclose(rot.cross(v, q1[1:]), np.cross(v, q1[1:]), atol=1e-15)
    np.testing.assert_allclose(rot.qrotate(q1, v), rot.quat_to_dcm(q1) @ v, atol=1e-14)
    q = rot.qnormalize(tuple(-3.0 * x for x in q1))  # scaled and of the other sign: the same rotation
    np.testing.assert_allclose(q, q1, atol=1e-15)
