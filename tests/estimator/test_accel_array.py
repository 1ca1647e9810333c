"""The accelerometer array's model: H against eq. 2 written directly, the centripetal Jacobian and the GFINS
coupling in F against finite differences, the derived noise and bias covariances (issue 15)."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.estimator import gfins
from alphanav.estimator.accel_array import AccelArray, cube_6, paper_12
from alphanav.estimator.config import InitConfig, NoiseConfig
from alphanav.estimator.indices import BA, BALPHA, DOMEGA, DV, N_STATES
from alphanav.estimator.mechanization import Nominal, qrotate

RNG = np.random.default_rng(7)


@pytest.mark.parametrize("geom", [paper_12(1.0), paper_12(0.1), cube_6(0.05)], ids=lambda g: g.name)
def test_h_and_m_reproduce_eq2(geom) -> None:
    arr = AccelArray(geom)
    alpha, f, w = 3.0 * RNG.normal(size=(3, 5, 3))
    y = arr.measure(alpha, f, w)
    for k in range(5):
        m = np.array(arr.centripetal(tuple(w[k])))
        np.testing.assert_allclose(y[k], arr.H @ np.r_[alpha[k], f[k]] + m, atol=1e-12)


@pytest.mark.parametrize("geom", [paper_12(1.0), cube_6(0.05)], ids=lambda g: g.name)
def test_the_centripetal_jacobian_and_the_coupling_match_finite_differences(geom) -> None:
    arr = AccelArray(geom)
    w = (1.3, -0.7, 2.1)
    D = arr.centripetal_jacobian(w)
    h = 1e-6
    for j in range(3):
        dw = np.zeros(3)
        dw[j] = h
        num = (np.array(arr.centripetal(tuple(w + dw))) - np.array(arr.centripetal(tuple(w - dw)))) / (2 * h)
        np.testing.assert_allclose(D[:, j], num, atol=1e-8)
    # a rate error domega moves the derived inputs by -H^+ D domega
    y = tuple(RNG.normal(size=arr.n).tolist())
    ca, cf = arr.coupling(w)
    a0, f0 = arr.solve(y, w)
    dw = np.array([1e-5, -2e-5, 3e-5])
    a1, f1 = arr.solve(y, tuple(w + dw))
    np.testing.assert_allclose(np.subtract(a1, a0), -ca @ dw, rtol=0, atol=1e-9)  # second order: |dw|^2 rho
    np.testing.assert_allclose(np.subtract(f1, f0), -cf @ dw, rtol=0, atol=1e-9)  # second order: |dw|^2 rho


def test_set_coupling_writes_the_rate_error_blocks_in_body_and_ned() -> None:
    arr = AccelArray(paper_12(1.0))
    q = (0.9, 0.1, -0.3, 0.2)
    n = float(np.linalg.norm(q))
    nom = Nominal(0.5, 0.1, 10.0, (1.0, 2.0, 0.0), tuple(x / n for x in q), (0.5, -1.0, 2.0))  # type: ignore[arg-type]
    F = np.zeros((N_STATES, N_STATES))
    gfins.set_coupling(F, nom, arr)
    ca, cf = arr.coupling(nom.omega_ib_b)
    np.testing.assert_allclose(F[DOMEGA, DOMEGA], -ca)
    for j in range(3):
        e = np.zeros(3)
        e[j] = 1.0
        np.testing.assert_allclose(F[DV, DOMEGA][:, j], -np.array(qrotate(nom.q_nb, tuple(cf @ e))), atol=1e-14)


def test_noise_and_bias_covariances_of_the_derived_inputs() -> None:
    arr = AccelArray(paper_12(1.0))
    noise, init = NoiseConfig(), InitConfig()
    q = gfins.process_noise_diagonal(noise, arr)
    np.testing.assert_allclose(q[DOMEGA], (noise.accel_noise_density * arr.amp_alpha) ** 2)
    np.testing.assert_allclose(q[BA], (noise.accel_bias_random_walk * arr.amp_f) ** 2)
    # Monte Carlo of the derived biases of independent accelerometer biases: sigma^2 (H^T H)^-1
    b = init.accel_bias_std_mps2 * RNG.standard_normal((20000, arr.n))
    d = b @ arr.H_pinv.T
    P0 = np.zeros((N_STATES, N_STATES))
    gfins.initial_bias_block(P0, init, arr)
    idx = np.r_[np.arange(BALPHA.start, BALPHA.stop), np.arange(BA.start, BA.stop)]
    np.testing.assert_allclose(np.cov(d.T), P0[np.ix_(idx, idx)], atol=0.05 * init.accel_bias_std_mps2**2)


@pytest.mark.parametrize("geom", [paper_12(1.0), cube_6(0.05)], ids=lambda g: g.name)
def test_the_centripetal_term_is_exactly_linear_plus_the_quadratic_form_of_the_rate_error(geom) -> None:
    """``M(w - d) = M(w) - D(w) d + M(d)``: the derived inputs' error beyond the linear model is ``H^+ M(d)``,
    the quadratic forms ``d^T Abar_i d``."""
    arr = AccelArray(geom)
    w, d = np.array([1.3, -0.7, 2.1]), np.array([0.2, -0.3, 0.25])
    lhs = np.array(arr.centripetal(tuple(w - d)))
    rhs = np.array(arr.centripetal(tuple(w))) - arr.centripetal_jacobian(tuple(w)) @ d + arr.centripetal(tuple(d))
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)
    forms = np.einsum("a,iab,b->i", d, arr.quadratic_forms, d)
    np.testing.assert_allclose(forms, arr.H_pinv @ np.array(arr.centripetal(tuple(d))), atol=1e-12)


@pytest.mark.parametrize("geom", [paper_12(1.0), cube_6(0.05)], ids=lambda g: g.name)
def test_the_moments_of_the_quadratic_error_match_a_monte_carlo(geom) -> None:
    """Covariance ``2 tr(Abar_i P Abar_j P)`` (and mean ``tr(Abar_i P)``) of ``H^+ M(d)``, ``d ~ N(0, P)``."""
    arr = AccelArray(geom)
    L = 0.1 * RNG.normal(size=(3, 3))
    P = L @ L.T
    d = RNG.multivariate_normal(np.zeros(3), P, size=40000)
    q = np.einsum("ka,iab,kb->ki", d, arr.quadratic_forms, d)  # checked against H^+ M(d) above
    mean, cov = np.einsum("iab,ba->i", arr.quadratic_forms, P), arr.centripetal_error_cov(P)
    scale = float(np.sqrt(np.max(np.diagonal(cov))))
    np.testing.assert_allclose(q.mean(axis=0), mean, atol=0.03 * scale)  # 6 sampling sigmas of 0.005 scale
    np.testing.assert_allclose(np.cov(q.T), cov, atol=0.08 * scale**2)
    assert np.max(np.abs(np.diagonal(cov))) > 0.0


def test_the_gfins_second_order_terms_use_the_rate_and_bias_covariance() -> None:
    arr = AccelArray(paper_12(1.0))
    P = np.zeros((N_STATES, N_STATES))
    P[DOMEGA, DOMEGA] = np.diag([0.05, 0.08, 0.1]) ** 2
    P[BALPHA, BALPHA] = np.eye(3) * 0.016**2
    q_c = gfins.process_noise_diagonal(NoiseConfig(), arr)
    q = gfins.quadratic_noise(q_c, arr, P)
    tau = np.sqrt(np.trace(P[DOMEGA, DOMEGA]) / np.trace(P[BALPHA, BALPHA]))
    v = np.diagonal(arr.centripetal_error_cov(P[DOMEGA, DOMEGA])) * 2.0 * tau
    np.testing.assert_allclose(q[DOMEGA] - q_c[DOMEGA], v[:3], rtol=1e-12)
    np.testing.assert_allclose(q[DV] - q_c[DV], np.max(v[3:]), rtol=1e-12)
    assert np.all(q[: DV.start] == q_c[: DV.start]) and np.all(q[BA] == q_c[BA])  # the rest unchanged
    P[BALPHA, BALPHA] = 0.0  # no bias uncertainty: no time scale, nothing added
    np.testing.assert_array_equal(gfins.quadratic_noise(q_c, arr, P), q_c)
