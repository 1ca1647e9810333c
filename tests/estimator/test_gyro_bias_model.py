"""The 21-state AAINS error model with the gyro bias ``b_g``: F, Q, H and the configuration that selects it.

F: the 18-state blocks of the 21-state F are exactly the 18-state F (which ``test_jacobians.py`` checks against
finite differences of the nonlinear model), and ``b_g`` enters no dynamics (the AAINS mechanization integrates the
angular acceleration and never reads the gyro, which is only a measurement): its rows and columns are zero.
H: the gyro residual ``omega_AAINS + b_g - omega_gyro`` and the GPS residuals at ``x (+) dx`` for all 21 states,
against their analytic H.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import nonlinear_model as nm
from test_jacobians import SCALES, _gps_fix_at_antenna, _nominal, _true_state

from alphanav.estimator import measurements
from alphanav.estimator.config import EstimatorConfig, InitConfig, NoiseConfig
from alphanav.estimator.error_model import discretize, dynamics_matrix, process_noise_diagonal
from alphanav.estimator.indices import BG, DOMEGA, N_STATES, N_STATES_GYRO_BIAS
from alphanav.estimator.initialization import initial_covariance, initial_std
from alphanav.estimator.state import Mode

SCALES_21 = np.concatenate([SCALES, [1e-3] * 3])
B_G_TRUE = np.array([2e-3, -1e-3, 4e-3])  # rad/s, a consumer-grade gyro's bias


def _oplus21(x: dict, dx: np.ndarray) -> dict:
    xe = nm.oplus(x, dx[:N_STATES], False)
    xe["b_g"] = x["b_g"] + dx[BG]
    return xe


def _check21(analytic: np.ndarray, fd: np.ndarray, what: str, atol: float = 0.0) -> None:
    tol = 1e-4 * np.abs(analytic) + 1e-7 / SCALES_21[None, :] + atol
    bad = np.argwhere(np.abs(fd - analytic) > tol)
    detail = ", ".join(f"[{i},{j}] {analytic[i, j]:.6g} vs {fd[i, j]:.6g}" for i, j in bad[:8])
    assert bad.size == 0, f"{what}: {len(bad)} entries differ: {detail}"


def _fd21(x: dict, residual) -> np.ndarray:
    fd = np.zeros((3, N_STATES_GYRO_BIAS))
    for j in range(N_STATES_GYRO_BIAS):
        e = np.zeros(N_STATES_GYRO_BIAS)
        e[j] = SCALES_21[j]
        fd[:, j] = (residual(_oplus21(x, e)) - residual(_oplus21(x, -e))) / (2 * SCALES_21[j])
    return fd


def _state21() -> dict:
    x = _true_state(False)
    x["b_g"] = B_G_TRUE.copy()
    return x


def test_21_state_dynamics_extend_the_18_state_ones_and_b_g_drives_nothing() -> None:
    x = _true_state(False)
    nom = _nominal(x, x["w"])
    f = (1.0, -2.0, -9.0)
    F18 = dynamics_matrix(nom, f, Mode.AAINS)
    F21 = dynamics_matrix(nom, f, Mode.AAINS, out=np.zeros((N_STATES_GYRO_BIAS, N_STATES_GYRO_BIAS)))
    np.testing.assert_array_equal(F21[:N_STATES, :N_STATES], F18)
    assert not F21[BG, :].any() and not F21[:, BG].any()


def test_tins_has_no_21_state_form() -> None:
    x = _true_state(True)
    with pytest.raises(ValueError, match="TINS has 18"):
        dynamics_matrix(_nominal(x, x["w"]), (0.0, 0.0, -9.8), Mode.TINS, out=np.zeros((21, 21)))
    with pytest.raises(ValueError, match="AAINS"):
        process_noise_diagonal(NoiseConfig(), Mode.TINS, gyro_bias_states=True)


def test_gyro_H_with_bias_matches_finite_differences() -> None:
    x = _state21()
    y = tuple(x["w"] + x["b_g"])  # a perfect but biased gyro reading

    def residual(xe: dict) -> np.ndarray:
        return measurements.gyro(_nominal(xe, xe["w"]), y, np.eye(3) * 1e-6, tuple(xe["b_g"])).z

    m0 = measurements.gyro(_nominal(x, x["w"]), y, np.eye(3) * 1e-6, tuple(x["b_g"]))
    assert np.abs(m0.z).max() < 1e-15  # the true state and bias predict the reading
    assert m0.H.shape == (3, 21) and m0.select is None
    _check21(m0.H, _fd21(x, residual), "H gyro (21 states)")
    # the residual form the navigator fuses (a mean of residuals formed outside) carries the same H
    np.testing.assert_array_equal(measurements.gyro_residual(m0.z, m0.R, gyro_bias_states=True).H, m0.H)
    # without the bias state the 18-state H: the rate error absorbs the bias
    np.testing.assert_array_equal(measurements.gyro_residual(m0.z, m0.R).H, measurements.H_GYRO)


@pytest.mark.parametrize("kind", ["position", "velocity"])
def test_gps_H_of_21_states_matches_finite_differences(kind: str) -> None:
    x = _state21()
    fix = _gps_fix_at_antenna(x, np.array([0.5, -0.3, -1.2]), with_velocity=kind == "velocity")

    def model(xe: dict):
        nom = _nominal(xe, xe["w"])
        if kind == "position":
            return measurements.gps_position(nom, fix, n_states=21)
        m = measurements.gps_velocity(nom, fix, n_states=21)
        assert m is not None
        return m

    m0 = model(x)
    assert m0.H.shape == (3, 21) and not m0.H[:, BG].any()
    _check21(m0.H, _fd21(x, lambda xe: model(xe).z), f"H GPS {kind} (21 states)", atol=3 * 1.3 / 6.378e6)
    nom = _nominal(x, x["w"])
    m18 = measurements.gps_position(nom, fix) if kind == "position" else measurements.gps_velocity(nom, fix)
    assert m18 is not None
    np.testing.assert_array_equal(m0.H[:, :N_STATES], m18.H)


def test_21_state_noise_initial_covariance_and_discretization() -> None:
    noise = NoiseConfig(gyro_bias_random_walk=3e-6)
    q18 = process_noise_diagonal(noise, Mode.AAINS)
    q21 = process_noise_diagonal(noise, Mode.AAINS, gyro_bias_states=True)
    np.testing.assert_array_equal(q21[:N_STATES], q18)
    np.testing.assert_array_equal(q21[BG], [noise.gyro_bias_random_walk**2] * 3)
    init = InitConfig(gyro_bias_std_rps=5e-3)
    s21 = initial_std(init, Mode.AAINS, gyro_bias_states=True)
    np.testing.assert_array_equal(s21[:N_STATES], initial_std(init, Mode.AAINS))
    np.testing.assert_array_equal(s21[BG], [5e-3] * 3)
    assert s21[DOMEGA][0] == init.angular_rate_std_rps  # the rate error keeps its own sigma
    assert initial_covariance(init, Mode.AAINS, gyro_bias_states=True).shape == (21, 21)
    with pytest.raises(ValueError, match="needs 21 values"):
        initial_covariance(init, Mode.AAINS, tuple(s21[:N_STATES]), gyro_bias_states=True)
    x = _true_state(False)
    F = dynamics_matrix(_nominal(x, x["w"]), (5.0, -8.0, -12.0), Mode.AAINS, out=np.zeros((21, 21)))
    Phi, Qd = discretize(F, q21, 1e-2)
    Phi18, Qd18 = discretize(F[:N_STATES, :N_STATES], q18, 1e-2)
    np.testing.assert_allclose(Phi[:N_STATES, :N_STATES], Phi18, rtol=0, atol=1e-15)
    np.testing.assert_allclose(Qd[:N_STATES, :N_STATES], Qd18, rtol=0, atol=1e-20)
    np.testing.assert_array_equal(Phi[BG, BG], np.eye(3))
    np.testing.assert_allclose(np.diag(Qd[BG, BG]), 9e-14, rtol=1e-12)


def test_configuration_selects_the_model_and_refuses_it_where_it_means_nothing() -> None:
    assert EstimatorConfig().n_states == 18  # the paper's model stays the default
    assert EstimatorConfig(gyro_bias_states=True).n_states == 21
    for mode in ("TINS", "AINS"):
        with pytest.raises(ValueError, match="gyro_bias_states applies to mode AAINS only"):
            EstimatorConfig(mode=Mode(mode), gyro_bias_states=True)
