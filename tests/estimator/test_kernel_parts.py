"""The compiled kernel against its numpy reference, function by function.

The scalar parts (mechanization, dynamics matrix, correction of the solution, sigmas, the GPS residuals, the
acceleration over the Earth) follow the reference operation by operation and must give the same bits. The matrix
products (covariance propagation, the Joseph update, the attitude-reset rotation of P, the GPS velocity's H) sum in
another order than numpy's BLAS: they must agree to a few rounding steps, 1e-13 relative to the matrix's size.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alphanav.estimator import error_model, measurements
from alphanav.estimator.config import EstimatorConfig, chi2_threshold
from alphanav.estimator.kalman import CovarianceFilter
from alphanav.estimator.kernel import load
from alphanav.estimator.kernel.wrapper import GYRO_ACCEPTED, GYRO_S, MODE_NUMBER, KernelState
from alphanav.estimator.mechanization import Nominal, step_ains, step_tins
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.rotation import qnormalize
from alphanav.estimator.samples import GpsFix
from alphanav.estimator.state import Mode

#: The modes the compiled kernel runs (GFINS, the accelerometer array, stays on the numpy path).
KERNEL_MODES = [m for m in Mode if m is not Mode.GFINS]

MOD, STATUS = load("auto")
pytestmark = pytest.mark.skipif(MOD is None, reason=STATUS.reason)

RTOL = 1e-13


def _kernel(mode: Mode = Mode.AAINS) -> KernelState:
    assert MOD is not None
    cfg = EstimatorConfig(mode=mode)
    return KernelState(*MOD, mode, error_model.process_noise_diagonal(cfg.noise, mode), np.full(18, 1e12))


def _vec(rng: np.random.Generator, scale: float) -> tuple[float, float, float]:
    a, b, c = (rng.normal(0.0, scale, 3)).tolist()
    return (a, b, c)


def _nominal(rng: np.random.Generator) -> Nominal:
    q = qnormalize(tuple(rng.normal(0.0, 1.0, 4).tolist()))  # type: ignore[arg-type]
    return Nominal(
        rng.uniform(-1.4, 1.4),
        rng.uniform(-3.1, 3.1),
        rng.uniform(-100.0, 5000.0),
        _vec(rng, 30.0),
        q,
        _vec(rng, 2.0),
        rng.normal(0.0, 1e-17),
        rng.normal(0.0, 1e-17),
        rng.normal(0.0, 1e-13),
    )


def _spd(rng: np.random.Generator) -> np.ndarray:
    A = rng.normal(0.0, 1.0, (18, 18)) * np.logspace(-4, 1, 18)
    return A @ A.T + np.eye(18) * 1e-6


def _as_array(n: Nominal) -> list[float]:
    return [n.lat, n.lon, n.h, n.lat_c, n.lon_c, n.h_c, *n.v_eb_n, *n.q_nb, *n.omega_ib_b]


def test_mechanization_steps_are_the_references_bits() -> None:
    for seed in range(40):
        _check_mechanization_steps_are_the_references_bits(seed)


def _check_mechanization_steps_are_the_references_bits(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = _kernel()
    ffi, lib = MOD  # type: ignore[misc]
    dt = rng.choice([1e-3, 2.5e-4, 0.01, 0.05])
    f0, f1, a0, a1, am = (_vec(rng, 20.0) for _ in range(5))
    for variant in ("tins", "ains", "ains-line"):
        ref = _nominal(rng)
        k.set_nominal(ref)
        buf = ffi.new("double[16]", _as_array(ref))
        if variant == "tins":
            step_tins(ref, f0, f1, a0, a1, dt)
            lib.an_step_tins(k.st, buf, f0, f1, a0, a1, dt)
        elif variant == "ains":
            step_ains(ref, f0, f1, a0, a1, dt, am, 1.3 * dt)
            lib.an_step_ains(k.st, buf, f0, f1, a0, a1, dt, am, 1.3 * dt)
        else:
            step_ains(ref, f0, f1, a0, a1, dt)
            lib.an_step_ains(k.st, buf, f0, f1, a0, a1, dt, ffi.NULL, 0.0)
        assert list(buf) == _as_array(ref), variant


@pytest.mark.parametrize("mode", KERNEL_MODES)
def test_dynamics_matrix_is_the_references_bits(mode: Mode) -> None:
    for seed in range(10):
        _check_dynamics_matrix_is_the_references_bits(mode, seed)


def _check_dynamics_matrix_is_the_references_bits(mode: Mode, seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = _kernel(mode)
    ffi, lib = MOD  # type: ignore[misc]
    n = _nominal(rng)
    f = _vec(rng, 15.0)
    F_ref = error_model.dynamics_matrix(n, f, mode)
    F = np.zeros(324)
    lib.an_dynamics(k.st, _as_array(n), f, MODE_NUMBER[mode], ffi.from_buffer("double[]", F))
    assert F.tobytes() == F_ref.ravel().tobytes()


@pytest.mark.parametrize("mode", KERNEL_MODES)
def test_covariance_propagation_agrees_to_rounding(mode: Mode) -> None:
    for seed in range(10):
        _check_covariance_propagation_agrees_to_rounding(mode, seed)


def _check_covariance_propagation_agrees_to_rounding(mode: Mode, seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = _kernel(mode)
    _ffi, lib = MOD  # type: ignore[misc]
    n = _nominal(rng)
    f = _vec(rng, 15.0)
    dt = float(rng.choice([1e-3, 2e-3, 0.02]))
    P0 = _spd(rng)
    F = error_model.dynamics_matrix(n, f, mode)
    kf = CovarianceFilter(P0, np.full(18, 1e12))
    Phi, qd = error_model.discretize_fast(F, np.asarray(list(k.st.q_c)), dt)
    kf.predict_diagonal_noise(Phi, qd)
    assert not kf.check()
    k.set_P(P0)
    lib.an_dynamics(k.st, _as_array(n), f, MODE_NUMBER[mode], k.st.F_)
    lib.an_predict(k.st, dt)
    assert lib.an_check(k.st) == 0
    assert np.array_equal(k.P, k.P.T)  # formed symmetric
    scale = np.sqrt(np.outer(np.diag(kf.P), np.diag(kf.P)))  # the size of each entry's row and column
    assert np.max(np.abs(k.P - kf.P) / scale) < RTOL


def test_gyro_update_agrees_to_rounding() -> None:
    for seed in range(20):
        _check_gyro_update_agrees_to_rounding(seed)


def _check_gyro_update_agrees_to_rounding(seed: int) -> None:
    rng = np.random.default_rng(seed)
    k = _kernel()
    _ffi, lib = MOD  # type: ignore[misc]
    P0 = _spd(rng)
    P0[9:12, 9:12] += np.eye(3) * 1e-4
    r = 1.2e-5
    z = _vec(rng, 0.01)
    thr = chi2_threshold(5.0, 3) * (1.0 if seed % 4 else 1e-9)  # every 4th is rejected
    kf = CovarianceFilter(P0, np.full(18, 1e12))
    res = kf.update(measurements.gyro_residual(np.array(z), np.eye(3) * r), thr)
    k.set_P(P0)
    dx = np.zeros(18)
    st = lib.an_update_rate(k.st, z, r, thr, _ffi.from_buffer("double[]", dx))
    assert bool(st & GYRO_ACCEPTED) == res.accepted
    assert st & GYRO_S
    assert math.isclose(k.st.ratio, res.test_ratio, rel_tol=RTOL)
    assert res.S is not None and np.array_equal(np.asarray(list(k.st.S)).reshape(3, 3), res.S)
    if res.accepted:
        assert res.dx is not None
        np.testing.assert_allclose(dx, res.dx, rtol=RTOL, atol=RTOL * np.abs(res.dx).max())
    scale = np.sqrt(np.outer(np.diag(P0), np.diag(P0)))
    assert np.max(np.abs(k.P - kf.P) / scale) < RTOL


def test_gyro_update_refuses_a_non_positive_definite_S() -> None:
    k = _kernel()
    _ffi, lib = MOD  # type: ignore[misc]
    P0 = np.eye(18)
    P0[9, 9] = -2.0
    k.set_P(P0)
    st = lib.an_update_rate(k.st, (0.0, 0.0, 0.0), 1.0, 10.0, _ffi.new("double[18]"))
    assert st == 0 and math.isinf(k.st.ratio)
    assert np.array_equal(k.P, P0)


@pytest.mark.parametrize("mode", KERNEL_MODES)
def test_correction_agrees_with_the_estimators(mode: Mode) -> None:
    for seed in range(10):
        _check_correction_agrees_with_the_estimators(mode, seed)


def _check_correction_agrees_with_the_estimators(mode: Mode, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = _nominal(rng)
    est = Estimator(
        EstimatorConfig(mode=mode),
        initial=InitialState(time=0.0, lat=n.lat, lon=n.lon, height=n.h, v_eb_n=n.v_eb_n, q_nb=n.q_nb),
    )
    assert est.nom is not None and est.kf is not None
    est.nom = n
    est.b_a, est.b_alpha, est.b_g = _vec(rng, 0.1), _vec(rng, 0.1), _vec(rng, 0.01)
    if mode is Mode.TINS:
        est.b_alpha = (0.0, 0.0, 0.0)
    est.kf.P = _spd(rng)
    k = _kernel(mode)
    k.set_nominal(n)
    k.set_biases(est.b_a, est.b_alpha, est.b_g)
    k.set_P(est.kf.P)
    dx = rng.normal(0.0, 1.0, 18) * np.array([1, 1, 1, 0.1, 0.1, 0.1] + [1e-3] * 12)
    if seed % 3 == 0:
        dx[6:9] *= 1e-6  # below the threshold of the attitude reset's rotation of P
    est._correct(dx)
    _ffi, lib = MOD  # type: ignore[misc]
    lib.an_correct(k.st, dx.tolist())
    assert _as_array(k.nominal()) == _as_array(est.nom)
    assert k.biases() == (est.b_a, est.b_alpha, est.b_g)
    scale = np.sqrt(np.outer(np.diag(est.kf.P), np.diag(est.kf.P)))
    assert np.max(np.abs(k.P - est.kf.P) / scale) < RTOL


def test_sigmas_are_the_references_bits() -> None:
    k = _kernel()
    _ffi, lib = MOD  # type: ignore[misc]
    P = _spd(np.random.default_rng(3))
    P[4, 4], P[7, 7], P[8, 8] = -1e-30, float("nan"), 0.0
    k.set_P(P)
    lib.an_sigmas(k.st)
    ref = np.sqrt(np.maximum(np.diagonal(P), 0.0))
    assert np.asarray(list(k.st.std)).tobytes() == ref.tobytes()


def test_gps_models_agree_with_the_references() -> None:
    """z (scalar arithmetic) to the bit; H and R to rounding (H's 3x3 products are numpy's matmul there)."""
    ffi, lib = MOD  # type: ignore[misc]
    for seed in range(20):
        rng = np.random.default_rng(seed)
        k = _kernel()
        n = _nominal(rng)
        k.set_nominal(n)
        fix_lat, fix_lon = (
            n.lat + rng.normal(0.0, 1e-6),
            n.lon + rng.normal(0.0, 1e-6) + (2 * math.pi if seed % 2 else 0),
        )
        fix = (fix_lat, fix_lon, n.h + rng.normal(0.0, 3.0), rng.uniform(0.5, 3.0), rng.uniform(1.0, 5.0))
        lever, accel, v_fix = _vec(rng, 0.5), _vec(rng, 3.0), _vec(rng, 20.0)
        delay = float(rng.uniform(0.0, 0.2))
        gf = GpsFix(0.0, *fix, v_eb_n=v_fix, vel_std=0.1, lever_arm_b=lever)
        z, H, R = np.zeros(3), np.zeros(54), np.zeros(9)
        cz, cH, cR = (ffi.from_buffer("double[]", a) for a in (z, H, R))
        lib.an_gps_position(k.st, fix, lever, delay, accel, cz, cH, cR)
        ref = measurements.gps_position(n, gf, delay, accel)
        assert z.tolist() == ref.z.tolist()
        assert np.array_equal(H.reshape(3, 18), ref.H) and np.array_equal(R.reshape(3, 3), ref.R)
        lib.an_gps_velocity(k.st, lever, v_fix, 0.1, delay, accel, cz, cH, cR)
        ref_v = measurements.gps_velocity(n, gf, delay, accel)
        assert ref_v is not None
        assert z.tolist() == ref_v.z.tolist()
        np.testing.assert_allclose(H.reshape(3, 18), ref_v.H, rtol=1e-14, atol=1e-14 * np.abs(ref_v.H).max())
        assert np.array_equal(R.reshape(3, 3), ref_v.R)


def test_acceleration_over_the_earth_is_the_estimators_bits() -> None:
    ffi, lib = MOD  # type: ignore[misc]
    rng = np.random.default_rng(5)
    n = _nominal(rng)
    est = Estimator(
        EstimatorConfig(kernel="numpy"),
        initial=InitialState(time=0.0, lat=n.lat, lon=n.lon, height=n.h, v_eb_n=n.v_eb_n, q_nb=n.q_nb),
    )
    est.nom = n
    est._f_prev, est.b_a = _vec(rng, 10.0), _vec(rng, 0.1)
    k = _kernel()
    k.set_nominal(n)
    k.st.f_prev, k.st.b_a = list(est._f_prev), list(est.b_a)
    out = ffi.new("double[3]")
    lib.an_accel_n(k.st, out)
    assert list(out) == list(est._acceleration_n())
