"""The 18-state error model of eq. 10-12 (and its 21-state AAINS extension with the gyro bias ``b_g``): dynamics
matrix F, process noise, and their discretization.

Blocks follow Farrell (Aided Navigation, 2008, ch. 11) with the position error in metres NED,
``dp_n = C_ne (r_e_est - r_e_true)``, and this package's sign conventions (see the package docstring). With
``dtheta_n = M_theta dp_n`` the small rotation of the navigation frame caused by a position error, and
``J_v``, ``J_p`` the Jacobians of the transport rate by velocity and position:

=========  ==========================================================================
F_rr       ``-[omega_en x] - [v x] M_theta``
F_rv       ``I``
F_vr       ``[v x] (2 dOmega_ie/dp + J_p) + dg/dp``
F_vv       ``-[(2 omega_ie + omega_en) x] + [v x] J_v``
F_ve       ``-[f_n x]``
F_v,ba     ``-C_nb``
F_er       ``-(dOmega_ie/dp + J_p)``
F_ev       ``-J_v``
F_ee       ``-[omega_in x]``
F_e,dw     ``C_nb``
F_dw,bal   ``-I`` (AINS, AAINS; in TINS the rate-error block is a gyro bias: zero)
=========  ==========================================================================

With ``gyro_bias_states`` (AAINS only) the error state has 21 entries, the last three the gyro bias error ``b_g``
(:data:`estimator.indices.BG`). The gyro is a measurement there, not a driving input, so ``b_g`` enters no
dynamics: its rows and columns of ``F`` are zero and it is a random walk driven by ``gyro_bias_random_walk``.

Biases are random walks (eq. 12). White sensor noise enters ``dv_n`` (accelerometer, through ``C_nb``) and
``domega_b`` (angular accelerometer) or ``eps_n`` (gyro, in TINS). With isotropic noise densities the
continuous process noise ``G Q G^T`` is diagonal in every mode, whatever the attitude.

Discretization over a step ``dt``: ``Phi = I + F dt + (F dt)^2 / 2`` and
``Q_d = (Qc + (F Qc + Qc F^T) dt / 2) dt`` with ``Qc = G Q G^T``, both the series of the exact results
(matrix exponential, Van Loan's integral) cut after their second-order terms. Their errors are below
``(|F| dt)^3 / 6`` (absolute) and ``(|F| dt)^2 / 3`` (relative to ``|Q_d|``), which ``tests/estimator`` checks
(at 1 kHz ``|F| dt`` is about 1e-2 on a vehicle turning at 10 rad/s).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from . import earth
from .config import NoiseConfig
from .indices import BA, BALPHA, BG, DOMEGA, DP, DV, EPS, N_STATES, N_STATES_GYRO_BIAS
from .mechanization import Nominal
from .samples import Vector3
from .state import Mode

Array = NDArray[np.float64]


def _block_index(r: slice, c: slice, n: int = N_STATES) -> list[int]:
    """Flat indices (row major, ``n`` columns) of the 3x3 block ``[r, c]``."""
    return [(r.start + i) * n + c.start + j for i in range(3) for j in range(3)]


# The flat positions of every block F can fill, in the order dynamics_matrix lists their values.
_BLOCKS_ALL = (
    (DP, DP),
    (DP, DV),
    (DV, DP),
    (DV, DV),
    (DV, EPS),
    (DV, BA),
    (EPS, DP),
    (EPS, DV),
    (EPS, EPS),
    (EPS, DOMEGA),
    (DOMEGA, BALPHA),
)
_INDEX_AINS = np.array([k for r, c in _BLOCKS_ALL for k in _block_index(r, c)])
_INDEX_TINS = np.array([k for r, c in _BLOCKS_ALL[:-1] for k in _block_index(r, c)])
# the same blocks in a 21-column matrix (AAINS with the gyro bias; b_g's rows and columns stay zero)
_INDEX_AINS_21 = np.array([k for r, c in _BLOCKS_ALL for k in _block_index(r, c, N_STATES_GYRO_BIAS)])
_MINUS_I = [-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0]


def dynamics_matrix(nom: Nominal, f_ib_b: Vector3, mode: Mode, out: Array | None = None) -> Array:
    """The continuous error dynamics ``F`` (18x18) at the nominal solution ``nom`` with specific force
    ``f_ib_b`` (bias-corrected, m/s^2, body).

    Parameters
    ----------
    nom : Nominal
    f_ib_b : Vector3
    mode : Mode
    out : ndarray, shape (18, 18) or (21, 21), optional
        Filled in place (and returned) to avoid an allocation per epoch; entries outside the blocks of the
        table above must be zero (as left by an earlier call). A (21, 21) matrix is the AAINS model with the gyro
        bias (only in AINS and AAINS modes): the 18-state blocks in place, ``b_g``'s rows and columns zero.

    Notes
    -----
    Computed in plain floats and written with one indexed assignment: about 5 times faster than assembling
    3x3 numpy blocks, which matters at 1 kHz.
    """
    F = np.zeros((N_STATES, N_STATES)) if out is None else out
    lat, h = nom.lat, nom.h
    vn, ve, vd = nom.v_eb_n
    s, c = math.sin(lat), math.cos(lat)
    t = s / c
    w2 = 1.0 - earth.E2 * s * s
    wr = math.sqrt(w2)
    r_n = earth.A / wr
    r_m = earth.A * (1.0 - earth.E2) / (w2 * wr)
    rmh, rnh = r_m + h, r_n + h
    irm, irn = 1.0 / rmh, 1.0 / rnh
    d_rm, d_rn = earth.radii_derivatives(lat)
    dg_dlat, dg_dh = earth.gravity_gradient(lat, h)
    om = earth.OMEGA_IE
    wie = (om * c, 0.0, -om * s)
    wen = (ve * irn, -vn * irm, -ve * t * irn)
    win = (wie[0] + wen[0], wie[1] + wen[1], wie[2] + wen[2])
    wc = (2.0 * wie[0] + wen[0], 2.0 * wie[1] + wen[1], 2.0 * wie[2] + wen[2])

    # M = M_theta = J_v = [[0, irn, 0], [-irm, 0, 0], [0, -t irn, 0]]
    # Jp: columns N (through dlat = dp_N / rmh) and D (dh = -dp_D)
    jp_n0 = -ve * d_rn * irn * irn * irm
    jp_n1 = vn * d_rm * irm * irm * irm
    jp_n2 = -ve * (irn / (c * c) - t * d_rn * irn * irn) * irm
    jp_d0 = ve * irn * irn
    jp_d1 = -vn * irm * irm
    jp_d2 = -ve * t * irn * irn
    # Wp (Earth rate by position): column N only
    wp_n0 = -om * s * irm
    wp_n2 = -om * c * irm

    # rows of [v x] M computed explicitly: ([v x] M)_ij = sum_k vx_ik M_kj
    # M_k0 = (0, -irm, 0), M_k1 = (irn, 0, -t irn), M_k2 = 0
    vm = (
        (vd * irm, -ve * t * irn, 0.0),
        (0.0, vd * irn + vn * t * irn, 0.0),
        (vn * -irm, -ve * irn, 0.0),
    )
    # the north columns of 2 Wp + Jp (for F_vr) and of Wp + Jp (for F_er); their east columns are zero and
    # their down column is Jp's alone
    a2 = (2.0 * wp_n0 + jp_n0, jp_n1, 2.0 * wp_n2 + jp_n2)
    a1 = (wp_n0 + jp_n0, jp_n1, wp_n2 + jp_n2)
    d = (jp_d0, jp_d1, jp_d2)

    def vx_col(col: tuple[float, float, float]) -> tuple[float, float, float]:
        return (-vd * col[1] + ve * col[2], vd * col[0] - vn * col[2], -ve * col[0] + vn * col[1])

    vxa_n = vx_col(a2)
    vxa_d = vx_col(d)

    qw, qx, qy, qz = nom.q_nb
    c00 = 1.0 - 2.0 * (qy * qy + qz * qz)
    c01 = 2.0 * (qx * qy - qw * qz)
    c02 = 2.0 * (qx * qz + qw * qy)
    c10 = 2.0 * (qx * qy + qw * qz)
    c11 = 1.0 - 2.0 * (qx * qx + qz * qz)
    c12 = 2.0 * (qy * qz - qw * qx)
    c20 = 2.0 * (qx * qz - qw * qy)
    c21 = 2.0 * (qy * qz + qw * qx)
    c22 = 1.0 - 2.0 * (qx * qx + qy * qy)
    fb0, fb1, fb2 = f_ib_b
    fn0 = c00 * fb0 + c01 * fb1 + c02 * fb2
    fn1 = c10 * fb0 + c11 * fb1 + c12 * fb2
    fn2 = c20 * fb0 + c21 * fb1 + c22 * fb2

    # fmt: off
    vals = [
        # F_rr = -[w_en x] - [v x] M
        -vm[0][0], wen[2] - vm[0][1], -wen[1] - vm[0][2],
        -wen[2] - vm[1][0], -vm[1][1], wen[0] - vm[1][2],
        wen[1] - vm[2][0], -wen[0] - vm[2][1], -vm[2][2],
        # F_rv = I
        1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0,
        # F_vr = [v x](2 Wp + Jp) + dg/dp
        vxa_n[0], 0.0, vxa_d[0],
        vxa_n[1], 0.0, vxa_d[1],
        vxa_n[2] + dg_dlat * irm, 0.0, vxa_d[2] - dg_dh,
        # F_vv = -[(2 w_ie + w_en) x] + [v x] J_v
        vm[0][0], wc[2] + vm[0][1], -wc[1] + vm[0][2],
        -wc[2] + vm[1][0], vm[1][1], wc[0] + vm[1][2],
        wc[1] + vm[2][0], -wc[0] + vm[2][1], vm[2][2],
        # F_ve = -[f_n x]
        0.0, fn2, -fn1, -fn2, 0.0, fn0, fn1, -fn0, 0.0,
        # F_v,ba = -C_nb
        -c00, -c01, -c02, -c10, -c11, -c12, -c20, -c21, -c22,
        # F_er = -(Wp + Jp)
        -a1[0], 0.0, -jp_d0, -a1[1], 0.0, -jp_d1, -a1[2], 0.0, -jp_d2,
        # F_ev = -J_v
        0.0, -irn, 0.0, irm, 0.0, 0.0, 0.0, t * irn, 0.0,
        # F_ee = -[w_in x]
        0.0, win[2], -win[1], -win[2], 0.0, win[0], win[1], -win[0], 0.0,
        # F_e,dw = C_nb
        c00, c01, c02, c10, c11, c12, c20, c21, c22,
    ]
    # fmt: on
    if mode is Mode.TINS:
        if F.shape[0] != N_STATES:
            raise ValueError("TINS has 18 error states: its gyro bias is the rate-error block")
        F.flat[_INDEX_TINS] = vals
    else:
        vals += _MINUS_I  # F_dw,b_alpha = -I
        F.flat[_INDEX_AINS if F.shape[0] == N_STATES else _INDEX_AINS_21] = vals
    return F


def process_noise_diagonal(noise: NoiseConfig, mode: Mode, gyro_bias_states: bool = False) -> Array:
    """Diagonal of the continuous process noise ``G Q G^T`` (18,) or (21,), in the units of the error states per
    second.

    In AINS and AAINS the angular accelerometer's white noise drives ``domega_b``; in TINS the gyro's white
    noise drives ``eps_n`` and its bias random walk drives ``domega_b`` (the gyro bias), and ``b_alpha`` is
    inactive (zero noise). With ``gyro_bias_states`` (AAINS) the gyro bias random walk drives ``b_g``.
    """
    if gyro_bias_states and mode is not Mode.AAINS:
        raise ValueError(f"gyro_bias_states needs mode AAINS, not {mode}")
    q = np.zeros(N_STATES_GYRO_BIAS if gyro_bias_states else N_STATES)
    if gyro_bias_states:
        q[BG] = noise.gyro_bias_random_walk**2
    q[DV] = noise.accel_noise_density**2
    q[BA] = noise.accel_bias_random_walk**2
    if mode is Mode.TINS:
        q[EPS] = noise.gyro_noise_density**2
        q[DOMEGA] = noise.gyro_bias_random_walk**2
    else:
        q[DOMEGA] = noise.angular_accel_noise_density**2
        q[BALPHA] = noise.angular_accel_bias_random_walk**2
    return q


def discretize(F: Array, q_c: Array, dt: float) -> tuple[Array, Array]:
    """Transition matrix and discrete process noise over ``dt`` (s).

    Parameters
    ----------
    F : ndarray, shape (n, n)
        Continuous dynamics (n = 18 or 21).
    q_c : ndarray, shape (n,)
        Diagonal of the continuous process noise ``G Q G^T``.
    dt : float

    Returns
    -------
    Phi : ndarray, shape (n, n)
        ``I + F dt + (F dt)^2 / 2``.
    Q_d : ndarray, shape (n, n)
        ``(Qc + (F Qc + Qc F^T) dt / 2) dt``, symmetric.
    """
    n = F.shape[0]
    Fdt = F * dt
    Phi = Fdt @ Fdt
    Phi *= 0.5
    Phi += Fdt
    Phi.flat[:: n + 1] += 1.0
    FQ = Fdt * q_c  # F diag(q_c) dt
    Qd = FQ + FQ.T
    Qd *= 0.5
    Qd.flat[:: n + 1] += q_c
    Qd *= dt
    return Phi, Qd


def discretize_fast(F: Array, q_c: Array, dt: float, out: Array | None = None) -> tuple[Array, Array]:
    """The per-epoch discretization: ``Phi = I + F dt + (F dt)^2 / 2`` and a diagonal ``Q_d = diag(q_c) dt``.

    Dropping the ``(F Qc + Qc F^T) dt^2 / 2`` term of :func:`discretize` changes ``Q_d`` by at most
    ``|F| dt`` relative (1e-2 at 1 kHz on a vehicle turning at 10 rad/s), small beside how well sensor noise
    figures are known, and saves a third of the propagation's cost. Returns ``(Phi, qd_diag)``.
    """
    Fdt = np.multiply(F, dt, out=out)
    Phi = Fdt @ Fdt
    Phi *= 0.5
    Phi += Fdt
    Phi.flat[:: F.shape[0] + 1] += 1.0
    return Phi, q_c * dt
