"""NED/FRD -> ENU/FLU: known attitudes, the quaternion against rotation matrices, covariances checked by sampling."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from alphanav.bridge.ros2 import frames
from alphanav.bridge.ros2.frames import D_FLU_FRD, T_ENU_NED, EnuOrigin
from alphanav.bridge.ros2.messages import Prepared
from alphanav.bridge.testing import distinct_nav_state
from alphanav.estimator.earth import displace
from alphanav.estimator.indices import BLOCKS, N_STATES
from alphanav.estimator.rotation import dcm_to_euler, euler_to_quat, qexp, quat_to_dcm


def _q(roll_deg: float, pitch_deg: float, yaw_deg: float) -> tuple[float, float, float, float]:
    w, x, y, z = euler_to_quat(math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg))
    return (float(w), float(x), float(y), float(z))


def test_ned_rpy_10_m5_120_is_enu_flu_rpy_10_5_m30() -> None:
    q = frames.q_enu_flu(_q(10.0, -5.0, 120.0))
    roll, pitch, yaw = (math.degrees(a) for a in dcm_to_euler(quat_to_dcm(np.array(q))))
    assert (roll, pitch, yaw) == pytest.approx((10.0, 5.0, -30.0), abs=1e-9)


@pytest.mark.parametrize(
    ("ned", "enu"),
    [
        ((0.0, 0.0, 0.0), (0.0, 0.0, 90.0)),
        ((0.0, 0.0, 90.0), (0.0, 0.0, 0.0)),
        ((30.0, 20.0, -45.0), (30.0, -20.0, 135.0)),
    ],
)
def test_known_attitudes(ned: tuple[float, float, float], enu: tuple[float, float, float]) -> None:
    q = frames.q_enu_flu(_q(*ned))
    got = [math.degrees(a) for a in dcm_to_euler(quat_to_dcm(np.array(q)))]
    assert got == pytest.approx(list(enu), abs=1e-9)


def test_quaternion_is_the_rotation_matrix_product() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q_nb = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
        expected = T_ENU_NED @ quat_to_dcm(np.array(q_nb)) @ D_FLU_FRD
        got = quat_to_dcm(np.array(frames.q_enu_flu(q_nb)))
        assert np.allclose(got, expected, atol=1e-12)
        assert frames.q_enu_flu(q_nb)[0] >= 0.0


def test_enu_offset_is_exact_through_ecef() -> None:
    lat0, lon0, h0 = math.radians(47.4), math.radians(8.5), 400.0
    origin = EnuOrigin(lat0, lon0, h0)
    lat, lon, h = displace(lat0, lon0, h0, np.array([1200.0, -300.0, -25.0]))  # 1.2 km north, 300 m west, up 25
    assert origin.enu_offset(lat, lon, h) == pytest.approx((-300.0, 1200.0, 25.0), abs=1e-6)
    assert np.allclose(origin.enu_offset(lat, lon, h), origin.enu_offset_reference(lat, lon, h), atol=1e-9)


def _random_covariance(rng: np.random.Generator) -> np.ndarray:
    A = rng.normal(size=(N_STATES, N_STATES)) * 0.05
    return A @ A.T + np.eye(N_STATES) * 1e-4


@pytest.mark.parametrize("full", [True, False])
def test_prepared_fast_path_equals_the_matrix_reference(full: bool) -> None:
    rng = np.random.default_rng(2)
    for seq in range(20):
        P = _random_covariance(rng)
        state = replace(
            distinct_nav_state(seq),
            covariance=tuple(P.ravel().tolist()) if full else None,
            std=tuple(np.sqrt(np.diag(P)).tolist()),
            v_eb_n=tuple(rng.normal(size=3) * 20.0),
        )
        ref_P = frames.error_covariance(state.std, state.covariance)
        origin = EnuOrigin(state.lat + 1e-4, state.lon - 1e-4, state.height - 10.0)
        p = Prepared(state, origin)
        assert np.allclose(np.reshape(p.pose_cov, (6, 6)), frames.pose_covariance(ref_P), rtol=1e-12, atol=1e-15)
        twist_ref = frames.twist_covariance(ref_P, state.q_nb, state.v_eb_n)
        assert np.allclose(np.reshape(p.twist_cov, (6, 6)), twist_ref, rtol=1e-10, atol=1e-14)
        acc = np.reshape(p.accel_cov, (6, 6))
        assert np.allclose(acc[3:, 3:], frames.body_block_flu(ref_P, "b_alpha"), rtol=1e-12, atol=1e-15)
        assert np.allclose(np.diag(acc)[:3], -1.0)
        w_ref = frames.omega_nb_b(state.omega_ib_b, state.q_nb, state.lat, state.height, state.v_eb_n)
        assert np.allclose(p.twist[3:], D_FLU_FRD @ w_ref, atol=1e-15)
        v_ref = D_FLU_FRD @ frames.dcm_bn(state.q_nb) @ np.array(state.v_eb_n)
        assert np.allclose(p.twist[:3], v_ref, atol=1e-12)


def _ros_quantities(
    C_nb: np.ndarray, r_enu: np.ndarray, v_n: np.ndarray, omega_b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ROS pose (position ENU, orientation matrix FLU->ENU) and twist (FLU) of a state, nonlinearly."""
    R = T_ENU_NED @ C_nb @ D_FLU_FRD
    twist = np.concatenate([D_FLU_FRD @ C_nb.T @ v_n, D_FLU_FRD @ omega_b])
    return r_enu, R, twist


def _rotvec_of(R: np.ndarray) -> np.ndarray:
    angle = math.acos(max(-1.0, min(1.0, (np.trace(R) - 1.0) / 2.0)))
    if angle < 1e-12:
        return np.zeros(3)
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2.0 * math.sin(angle))
    return axis * angle


def test_covariances_match_samples_of_the_error_state() -> None:
    """Draw error states from P, build perturbed true states, compute the ROS quantities exactly (no linearization)
    and compare their sample covariance with what the messages carry."""
    rng = np.random.default_rng(3)
    P = _random_covariance(rng) * 0.01  # small errors: the linearization holds to well under the sampling error
    state = replace(
        distinct_nav_state(4),
        q_nb=_q(10.0, -5.0, 120.0),
        v_eb_n=(12.0, -7.0, 1.5),
        covariance=tuple(P.ravel().tolist()),
        std=tuple(np.sqrt(np.diag(P)).tolist()),
    )
    p = Prepared(state, EnuOrigin(state.lat, state.lon, state.height))
    C_est = quat_to_dcm(np.array(state.q_nb))
    v_est, w_est = np.array(state.v_eb_n), np.array(state.omega_ib_b)
    _, R_est, twist_est = _ros_quantities(C_est, np.zeros(3), v_est, w_est)
    n = 40_000
    dx = rng.multivariate_normal(np.zeros(N_STATES), P, size=n)
    pose_err = np.empty((n, 6))
    twist_err = np.empty((n, 6))
    dp, dv, eps, dw = (BLOCKS[k] for k in ("dp_n", "dv_n", "eps_n", "domega_b"))
    for k in range(n):
        e = dx[k]
        # errors are "estimated minus true": the true state is the estimate minus the error
        C_true = quat_to_dcm(qexp(-e[eps])) @ C_est  # C_est = (I + [eps x]) C_true to first order
        r_true = -T_ENU_NED @ e[dp]
        _, R_true, twist_true = _ros_quantities(C_true, r_true, v_est - e[dv], w_est - e[dw])
        pose_err[k, :3] = -r_true  # estimated (origin) minus true
        pose_err[k, 3:] = _rotvec_of(R_est @ R_true.T)  # world-frame rotation from true to estimated
        twist_err[k] = twist_est - twist_true
    pose_cov = np.cov(pose_err.T)
    twist_cov = np.cov(twist_err.T)
    for got, sampled in ((np.reshape(p.pose_cov, (6, 6)), pose_cov), (np.reshape(p.twist_cov, (6, 6)), twist_cov)):
        scale = np.sqrt(np.outer(np.diag(sampled), np.diag(sampled)))
        # sampling error of a covariance entry is about sqrt(2/n) of the scale: 0.7 %; allow 4 %
        assert np.max(np.abs(got - sampled) / scale) < 0.04
