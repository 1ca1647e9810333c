"""The GFINS mode's pieces beside the AINS path it shares (eq. 7): inputs from the array, noise, F coupling.

GFINS is AINS with derived inputs. Every epoch the array's ``Y`` gives ``(alpha_ib_b, f_ib_b)`` by eq. 4-6
(:meth:`~estimator.accel_array.AccelArray.solve`) and those drive :func:`~estimator.mechanization.step_ains`
exactly as an angular-accelerometer triad and an accelerometer triad would; the error state is the same 18-state
layout, with ``b_alpha`` and ``b_a`` the biases of the *derived* inputs (``H^+`` applied to the per-sensor
biases, see :mod:`estimator.accel_array`).

Three things differ from AINS, and live here:

- the centripetal term ``M(omega)`` needs the rate at the sample's time, which the solution has only at the
  previous epoch: :func:`derive` predicts it with the trapezoid of the previous and the new angular
  acceleration, solving twice (the second solve uses the first's alpha); on the simulator's ``drone-race`` the
  second pass takes the derived alpha from ``O(alpha_dot dt omega rho)`` off to rounding level;
- white noise and bias random walk of the N accelerometers map into the derived inputs with the noise
  amplification of the geometry (:func:`process_noise_diagonal`), and the initial bias covariance of the
  derived biases is the full ``sigma_b^2 (H^T H)^-1`` (:func:`initial_bias_block`): the derived alpha and f
  biases are correlated (0.4 on the paper's 12-accelerometer array), and it is kept where it is constant;
- an error of the rate estimate enters the derived inputs through ``M`` (:func:`set_coupling`):
  ``F[domega, domega] = -H_alpha^+ D`` and ``F[dv, domega] = -C_nb H_f^+ D``, with ``D = dM/domega``;
- and beyond that linear term: ``M`` is quadratic in the rate, so ``M(omega_est - domega) = M(omega_est) - D
  domega + M(domega)`` exactly, and the last term, ``|domega|^2 |rho|`` (0.04 rad/s^2 on the paper's 1 m arms at
  a 0.2 rad/s rate error, 2.5 times the derived angular-acceleration bias of 2 mg accelerometers), is what a
  linear error model misses once the rate error is large (a gyro-free rate error grows as ``b_alpha t``).
  :func:`quadratic_noise` adds its spread to the process noise (its mean is not taken out of the inputs: that
  moves every unaided solution, an ideal array's too; docs/gfins.md, "Consistency").
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .accel_array import AccelArray
from .config import InitConfig, NoiseConfig
from .indices import BA, BALPHA, DOMEGA, DV, N_STATES
from .mechanization import Nominal
from .samples import Vector3

Array = NDArray[np.float64]


def derive(
    arr: AccelArray, y: tuple[float, ...], omega0: Vector3, alpha0: Vector3, dt: float
) -> tuple[Vector3, Vector3]:
    """``(alpha_ib_b, f_ib_b)`` from ``y`` at ``dt`` after the solution's epoch (rate ``omega0``, bias-corrected
    angular acceleration ``alpha0`` there), the rate of the centripetal term predicted over ``dt``.

    The returned values include the derived biases (the navigator subtracts its ``b_alpha`` and ``b_a`` as for
    the triads); the rate prediction uses ``alpha0`` and the first solve's alpha, both bias-corrected through
    ``alpha0``'s correction (the first solve's bias is the derived one, of the order of the estimate's error).
    """
    w_pred = (omega0[0] + alpha0[0] * dt, omega0[1] + alpha0[1] * dt, omega0[2] + alpha0[2] * dt)
    a1, _ = arr.solve(y, w_pred)
    h = 0.5 * dt
    w_mid = (
        omega0[0] + (alpha0[0] + a1[0]) * h,
        omega0[1] + (alpha0[1] + a1[1]) * h,
        omega0[2] + (alpha0[2] + a1[2]) * h,
    )
    return arr.solve(y, w_mid)


def process_noise_diagonal(noise: NoiseConfig, arr: AccelArray) -> Array:
    """Diagonal of ``G Q G^T`` (18,) in GFINS: every accelerometer of the array has ``accel_noise_density`` and
    ``accel_bias_random_walk``; the derived alpha and f get them times the geometry's amplification per axis
    (the velocity error, in NED, the largest body axis's, as it turns with the attitude)."""
    q = np.zeros(N_STATES)
    q[DV] = (noise.accel_noise_density * float(np.max(arr.amp_f))) ** 2
    q[DOMEGA] = (noise.accel_noise_density * arr.amp_alpha) ** 2
    q[BA] = (noise.accel_bias_random_walk * arr.amp_f) ** 2
    q[BALPHA] = (noise.accel_bias_random_walk * arr.amp_alpha) ** 2
    return q


def initial_bias_block(P0: Array, init: InitConfig, arr: AccelArray) -> None:
    """Set the ``[b_alpha, b_a]`` block of ``P0`` in place to ``sigma_b^2 (H^T H)^-1`` (with its correlations),
    ``sigma_b = init.accel_bias_std_mps2`` for every accelerometer."""
    s2 = init.accel_bias_std_mps2**2
    idx = np.r_[np.arange(BALPHA.start, BALPHA.stop), np.arange(BA.start, BA.stop)]
    P0[np.ix_(idx, idx)] = s2 * arr.HtH_inv


def set_coupling(F: Array, nom: Nominal, arr: AccelArray) -> None:
    """Write the rate error's coupling through ``M`` into ``F`` (its ``[domega, domega]`` and ``[dv, domega]``
    blocks, which the AINS model leaves zero)."""
    ca, cf = arr.coupling(nom.omega_ib_b)
    w, x, y, z = nom.q_nb
    C = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    F[DOMEGA, DOMEGA] = -ca
    F[DV, DOMEGA] = -(C @ cf)


def quadratic_noise(q_c: Array, arr: AccelArray, P: Array) -> Array:
    """``q_c`` (the diagonal of ``G Q G^T``, not changed) plus the spread of the quadratic term, as a new array.

    The term's covariance ``V = 2 tr(Abar_i P_omega Abar_j P_omega)`` (:meth:`AccelArray.centripetal_error_cov`)
    is an error of the derived inputs that changes only as the rate error does: white noise of the same
    low-frequency power, ``2 V tau``, with ``tau = sqrt(tr P_omega / tr P_balpha)`` the time the angular-
    acceleration bias's uncertainty takes to move the rate error by its own (a first-order Gauss-Markov
    process of variance ``V`` and correlation time ``tau`` has that spectral density at low frequency). The
    alpha part enters ``domega`` per axis, the f part ``dv`` with its largest body axis (``dv`` is in NED), as
    :func:`process_noise_diagonal` does; the correlations of ``V`` are dropped with the rest of the diagonal
    model. With no bias uncertainty left there is no time scale and nothing is added."""
    P_w = P[DOMEGA, DOMEGA]
    tr_b = float(np.trace(P[BALPHA, BALPHA]))
    q = q_c.copy()
    if not tr_b > 0.0:
        return q
    tau = math.sqrt(max(float(np.trace(P_w)), 0.0) / tr_b)
    v = np.diagonal(arr.centripetal_error_cov(P_w)) * (2.0 * tau)
    q[DOMEGA] += v[:3]
    q[DV] += float(np.max(v[3:]))
    return q
