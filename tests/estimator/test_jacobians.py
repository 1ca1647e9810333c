"""Every analytic Jacobian equals a finite-difference linearization of the nonlinear model.

F: the error dynamics of the estimator's :func:`dynamics_matrix` against the independent continuous model of
``nonlinear_model.py``: an error ``dx`` is put on a true state (``x (+) dx``), both are integrated over +-tau
with RK4, and ``d(dx)/dt`` is the central difference of ``(x_est (-) x_true)``, Richardson-extrapolated in tau;
columns are central differences in ``dx``. H: the residual of each measurement model at ``x (+) dx``.

Tolerance per entry: ``1e-4 |F_ij| + 1e-7 / scale_j``, where ``scale_j`` is the size of the perturbation of
state ``j``: the second term is the rounding of positions near 6.4e6 m (about 1e-9 m) carried through the
differences. Dropping any term of F, even the 1e-7 1/s ones of F_rr, fails it.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

sys.path.insert(0, str(Path(__file__).parent))
import nonlinear_model as nm

from alphanav.estimator import earth, measurements
from alphanav.estimator.config import NoiseConfig
from alphanav.estimator.error_model import discretize, discretize_fast, dynamics_matrix, process_noise_diagonal
from alphanav.estimator.mechanization import Nominal
from alphanav.estimator.rotation import dcm_to_quat, euler_to_dcm
from alphanav.estimator.samples import GpsFix
from alphanav.estimator.state import Mode

SCALES = np.array([100.0] * 3 + [1.0] * 3 + [1e-2] * 3 + [1e-2] * 3 + [0.1] * 3 + [0.1] * 3)


def _true_state(tins: bool) -> dict:
    return dict(
        lat=0.6,
        lon=0.3,
        h=500.0,
        v=np.array([30.0, -20.0, 2.0]),
        C=euler_to_dcm(0.2, -0.3, 1.0),
        w=np.array([1e-3, -2e-3, 3e-3]) if tins else np.array([0.2, -0.1, 0.15]),
        b_a=np.array([0.02, -0.01, 0.03]),
        b_al=np.array([0.01, 0.02, -0.01]),
    )


def _nominal(x: dict, omega: np.ndarray) -> Nominal:
    q = dcm_to_quat(x["C"])
    return Nominal(x["lat"], x["lon"], x["h"], tuple(x["v"]), tuple(q), tuple(omega))


def _check(analytic: np.ndarray, fd: np.ndarray, what: str, atol: float = 0.0) -> None:
    tol = 1e-4 * np.abs(analytic) + 1e-7 / SCALES[None, :] + atol
    bad = np.argwhere(np.abs(fd - analytic) > tol)
    detail = ", ".join(f"[{i},{j}] {analytic[i, j]:.6g} vs {fd[i, j]:.6g}" for i, j in bad[:8])
    assert bad.size == 0, f"{what}: {len(bad)} entries differ: {detail}"


@pytest.mark.parametrize("mode", [Mode.TINS, Mode.AINS])
def test_dynamics_matrix_matches_finite_differences(mode: Mode) -> None:
    tins = mode is Mode.TINS
    x = _true_state(tins)
    f_m = np.array([1.0, -2.0, -9.0])
    drive = np.array([0.5, -0.4, 0.3])  # angular acceleration (AINS) or gyro rate (TINS)
    omega = drive - x["w"] if tins else x["w"]
    F = dynamics_matrix(_nominal(x, omega), tuple(f_m - x["b_a"]), mode)
    tau = 0.02
    # the true state's own trajectory does not depend on dx: integrated once per step length and direction
    true_at = {t: nm.integrate(x, f_m, drive, tins, t) for t in (tau, -tau, tau / 2, -tau / 2)}

    def rate(dx: np.ndarray, t: float) -> np.ndarray:
        xe = nm.oplus(x, dx, tins)
        ep = nm.ominus(nm.integrate(xe, f_m, drive, tins, t), true_at[t], tins)
        em = nm.ominus(nm.integrate(xe, f_m, drive, tins, -t), true_at[-t], tins)
        return (ep - em) / (2 * t)

    def dxdot(dx: np.ndarray) -> np.ndarray:
        return (4 * rate(dx, tau / 2) - rate(dx, tau)) / 3

    fd = np.zeros((18, 18))
    for j in range(18):
        e = np.zeros(18)
        e[j] = SCALES[j]
        fd[:, j] = (dxdot(e) - dxdot(-e)) / (2 * SCALES[j])
    _check(F, fd, f"F ({mode})")


def _measurement_fd(x: dict, residual, tins: bool = False) -> np.ndarray:
    fd = np.zeros((3, 18))
    for j in range(18):
        e = np.zeros(18)
        e[j] = SCALES[j]
        fd[:, j] = (residual(nm.oplus(x, e, tins)) - residual(nm.oplus(x, -e, tins))) / (2 * SCALES[j])
    return fd


def test_gyro_H_matches_finite_differences() -> None:
    x = _true_state(False)
    y = tuple(x["w"])  # a perfect gyro reading

    def residual(xe: dict) -> np.ndarray:
        return measurements.gyro(_nominal(xe, xe["w"]), y, np.eye(3) * 1e-6).z

    H = measurements.gyro(_nominal(x, x["w"]), y, np.eye(3) * 1e-6).H
    _check(H, _measurement_fd(x, residual), "H gyro")


def _gps_fix_at_antenna(x: dict, lever_b: np.ndarray, with_velocity: bool) -> GpsFix:
    lat, lon, h = earth.displace(x["lat"], x["lon"], x["h"], x["C"] @ lever_b)
    w_in = earth.omega_ie_n(x["lat"]) + earth.omega_en_n(x["lat"], x["h"], x["v"])
    w_nb = x["w"] - x["C"].T @ w_in
    v_ant = x["v"] + x["C"] @ np.cross(w_nb, lever_b)
    return GpsFix(
        time=0.0,
        lat=lat,
        lon=lon,
        height=h,
        pos_std_ne=1.0,
        pos_std_d=2.0,
        v_eb_n=tuple(v_ant) if with_velocity else None,
        vel_std=0.1 if with_velocity else None,
        lever_arm_b=tuple(lever_b),
    )


def test_gps_position_H_matches_finite_differences() -> None:
    x = _true_state(False)
    fix = _gps_fix_at_antenna(x, np.array([0.5, -0.3, -1.2]), with_velocity=False)
    m0 = measurements.gps_position(_nominal(x, x["w"]), fix)
    assert np.abs(m0.z).max() < 1e-6  # the true state predicts the fix

    def residual(xe: dict) -> np.ndarray:
        return measurements.gps_position(_nominal(xe, xe["w"]), fix).z

    # the navigation frame turns by dp/R under a position error, which moves the lever arm by |l| dp / R: H
    # leaves out these terms of 2e-7 (1.3 m / 6.4e6 m)
    _check(m0.H, _measurement_fd(x, residual), "H GPS position", atol=3 * 1.3 / earth.A)


def test_gps_velocity_H_matches_finite_differences() -> None:
    x = _true_state(False)
    fix = _gps_fix_at_antenna(x, np.array([0.5, -0.3, -1.2]), with_velocity=True)
    m0 = measurements.gps_velocity(_nominal(x, x["w"]), fix)
    assert m0 is not None
    assert np.abs(m0.z).max() < 1e-9

    def residual(xe: dict) -> np.ndarray:
        m = measurements.gps_velocity(_nominal(xe, xe["w"]), fix)
        assert m is not None
        return m.z

    # as for position, the frame's turn under a position error moves the lever arm by |l| dp / R (left out)
    _check(m0.H, _measurement_fd(x, residual), "H GPS velocity", atol=3 * 1.3 / earth.A)


@pytest.mark.parametrize("mode", [Mode.TINS, Mode.AINS])
@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_discretization_error_is_within_its_stated_bound(mode: Mode, dt: float) -> None:
    x = _true_state(mode is Mode.TINS)
    F = dynamics_matrix(_nominal(x, np.array([3.0, -2.0, 5.0])), (5.0, -8.0, -12.0), mode)
    q = process_noise_diagonal(NoiseConfig(), mode)
    Phi, Qd = discretize(F, q, dt)
    a = np.linalg.norm(F, 2) * dt
    Phi_exact = expm(F * dt)
    assert np.linalg.norm(Phi - Phi_exact, 2) <= a**3 / 6
    # Van Loan: expm([[-F, Q], [0, F^T]] dt) gives Phi^-1 Q_d in its upper right block
    n = F.shape[0]
    M = np.zeros((2 * n, 2 * n))
    M[:n, :n] = -F
    M[:n, n:] = np.diag(q)
    M[n:, n:] = F.T
    E = expm(M * dt)
    Qd_exact = E[n:, n:].T @ E[:n, n:]
    assert np.linalg.norm(Qd - Qd_exact, 2) <= (a**2 / 3) * np.linalg.norm(Qd_exact, 2)
    assert np.allclose(Qd, Qd.T, rtol=0.0, atol=1e-12 * np.abs(Qd).max())

    # the per-epoch fast path: the same Phi, and a diagonal Q_d within |F| dt of the exact one
    Phi_f, qd = discretize_fast(F, q, dt)
    np.testing.assert_array_equal(Phi_f, Phi)
    assert np.linalg.norm(np.diag(qd) - Qd_exact, 2) <= a * np.linalg.norm(Qd_exact, 2)
