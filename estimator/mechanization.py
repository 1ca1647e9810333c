"""Strapdown mechanization in NED on the WGS84 Earth: TINS (eq. 1) and AINS/AAINS (eq. 8, 9).

One step integrates the navigation solution from the time of the previous IMU epoch to the current one, with
the step length taken from the time stamps. Inputs are instantaneous, bias-corrected sensor values at both ends
of the step; within the step they are taken to vary linearly (the angular acceleration quadratically, below).
The scheme is second order in the step length or better:

- angular rate: in AINS ``omega_ib_b`` is a state integrated from the angular acceleration (eq. 8), taken as
  the quadratic through the last three samples (see :func:`step_ains`);
- attitude: the body rotation vector over the step uses both omega and alpha, ``phi_b = integral of omega +
  (omega_0 x omega_1) dt^2 / 12``: with a linearly varying rate ``omega_0 dt + alpha dt^2 / 2 +
  (omega_0 x alpha) dt^3 / 12``, exact to third order (the last term is the coning correction of Bortz's
  equation); the navigation frame turns by ``omega_in_n dt``; ``q_nb <- q(-omega_in_n dt) * q_nb * q(phi_b)``;
- velocity: trapezoidal specific force in n (which carries the rotation correction to second order), gravity
  and the Coriolis and transport terms at mid-step velocity;
- position: trapezoidal velocity through the curvilinear rates of eq. 1.

Everything here is plain float arithmetic on tuples: for 3-vectors it is several times faster than numpy (the
tuple rotation operations are in :mod:`estimator.rotation`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from . import earth
from .rotation import Quat, cross, qexp, qmul, qnormalize, qrotate
from .samples import Vector3


@dataclass(slots=True)
class Nominal:
    """The whole-value navigation solution that the error state corrects.

    Attributes
    ----------
    lat, lon, h : float
        Geodetic latitude and longitude (rad) and ellipsoidal height (m) of the IMU.
    v_eb_n : Vector3
        Velocity over the Earth, NED, m/s.
    q_nb : Quat
        Attitude, body to NED, scalar first.
    omega_ib_b : Vector3
        Angular rate, rad/s: a state in AINS/AAINS; in TINS the latest bias-corrected gyro rate.
    lat_c, lon_c, h_c : float
        Compensation terms of the position sums: the position is ``lat + lat_c`` etc. A latitude near 0.6 rad
        has a resolution of 7e-10 m, so at 1 kHz a velocity below 3.5e-7 m/s would not move it at all;
        compensated (Neumaier) summation keeps every increment (see :meth:`move`).
    """

    lat: float
    lon: float
    h: float
    v_eb_n: Vector3
    q_nb: Quat
    omega_ib_b: Vector3
    lat_c: float = 0.0
    lon_c: float = 0.0
    h_c: float = 0.0

    def move(self, d_lat: float, d_lon: float, d_h: float) -> None:
        """Add position increments (rad, rad, m) with compensated summation."""
        self.lat, self.lat_c = _sum2(self.lat, self.lat_c, d_lat)
        self.lon, self.lon_c = _sum2(self.lon, self.lon_c, d_lon)
        self.h, self.h_c = _sum2(self.h, self.h_c, d_h)

    def set_position(self, lat: float, lon: float, h: float) -> None:
        """Replace the position (a reset); the compensation terms restart at zero."""
        self.lat, self.lon, self.h = lat, lon, h
        self.lat_c = self.lon_c = self.h_c = 0.0


def _sum2(x: float, c: float, inc: float) -> tuple[float, float]:
    """Neumaier's compensated sum: ``x + inc`` with the lost low-order part accumulated in ``c``.

    ``c`` is folded back into ``x`` once it is no longer negligible, so that ``x`` alone stays the nearest
    double of the true sum to within one rounding.
    """
    t = x + inc
    if abs(x) >= abs(inc):
        c += (x - t) + inc
    else:
        c += (inc - t) + x
    u = t + c
    return u, c - (u - t)


def frame_rates(lat: float, h: float, v: Vector3) -> tuple[Vector3, Vector3, float, float]:
    """Earth rate and transport rate in NED (rad/s), and the radii ``R_M, R_N`` (m)."""
    s, c = math.sin(lat), math.cos(lat)
    w2 = 1.0 - earth.E2 * s * s
    wr = math.sqrt(w2)
    r_n = earth.A / wr
    r_m = earth.A * (1.0 - earth.E2) / (w2 * wr)
    w_ie = (earth.OMEGA_IE * c, 0.0, -earth.OMEGA_IE * s)
    w_en = (v[1] / (r_n + h), -v[0] / (r_m + h), -v[1] * (s / c) / (r_n + h))
    return w_ie, w_en, r_m, r_n


def _velocity_and_position(
    nom: Nominal, q0: Quat, q1: Quat, f0_b: Vector3, f1_b: Vector3, dt: float, w_ie: Vector3, w_en: Vector3
) -> None:
    """Advance velocity and position over the step (shared by every mode)."""
    fn0 = qrotate(q0, f0_b)
    fn1 = qrotate(q1, f1_b)
    g = earth.gravity_magnitude(nom.lat, nom.h)
    v0 = nom.v_eb_n
    wc = (2.0 * w_ie[0] + w_en[0], 2.0 * w_ie[1] + w_en[1], 2.0 * w_ie[2] + w_en[2])
    # acceleration without Coriolis, then Coriolis at the mid-step velocity (one predictor pass)
    a0 = 0.5 * (fn0[0] + fn1[0])
    a1 = 0.5 * (fn0[1] + fn1[1])
    a2 = 0.5 * (fn0[2] + fn1[2]) + g
    c0 = cross(wc, v0)
    half = 0.5 * dt
    vm = (v0[0] + (a0 - c0[0]) * half, v0[1] + (a1 - c0[1]) * half, v0[2] + (a2 - c0[2]) * half)
    cm = cross(wc, vm)
    v1 = (v0[0] + (a0 - cm[0]) * dt, v0[1] + (a1 - cm[1]) * dt, v0[2] + (a2 - cm[2]) * dt)
    # position: trapezoidal velocity, radii at mid-step
    vbn, vbe, vbd = 0.5 * (v0[0] + v1[0]), 0.5 * (v0[1] + v1[1]), 0.5 * (v0[2] + v1[2])
    d_h = -vbd * dt
    hm = nom.h + 0.5 * d_h
    r_m, _ = earth.radii(nom.lat)  # R_M changes by < 1e-9 of itself over one step
    d_lat = vbn * dt / (r_m + hm)
    latm = nom.lat + 0.5 * d_lat
    _, r_n = earth.radii(latm)
    d_lon = vbe * dt / ((r_n + hm) * math.cos(latm))
    nom.move(d_lat, d_lon, d_h)
    nom.v_eb_n = v1


def _turn(nom: Nominal, phi_b: Vector3, w_in: Vector3, dt: float) -> tuple[Quat, Quat]:
    """Rotate the attitude by ``phi_b`` in the body and by ``w_in dt`` of the navigation frame."""
    q0 = nom.q_nb
    zeta = (-w_in[0] * dt, -w_in[1] * dt, -w_in[2] * dt)
    q1 = qnormalize(qmul(qexp(zeta), qmul(q0, qexp(phi_b))))
    nom.q_nb = q1
    return q0, q1


def step_tins(nom: Nominal, f0_b: Vector3, f1_b: Vector3, w0_b: Vector3, w1_b: Vector3, dt: float) -> None:
    """TINS (eq. 1): the gyro rates at the start and end of the step drive the attitude.

    Parameters
    ----------
    nom : Nominal
        Solution at the start of the step; updated in place to the end of the step.
    f0_b, f1_b : Vector3
        Bias-corrected specific force at the start and end of the step, m/s^2, body.
    w0_b, w1_b : Vector3
        Bias-corrected angular rate ``omega_ib_b`` at the start and end of the step, rad/s.
    dt : float
        Step length, s (> 0).
    """
    w_ie, w_en, _, _ = frame_rates(nom.lat, nom.h, nom.v_eb_n)
    cn = cross(w0_b, w1_b)
    k = dt * dt / 12.0
    phi = (
        0.5 * (w0_b[0] + w1_b[0]) * dt + cn[0] * k,
        0.5 * (w0_b[1] + w1_b[1]) * dt + cn[1] * k,
        0.5 * (w0_b[2] + w1_b[2]) * dt + cn[2] * k,
    )
    w_in = (w_ie[0] + w_en[0], w_ie[1] + w_en[1], w_ie[2] + w_en[2])
    q0, q1 = _turn(nom, phi, w_in, dt)
    _velocity_and_position(nom, q0, q1, f0_b, f1_b, dt, w_ie, w_en)
    nom.omega_ib_b = w1_b


def step_ains(
    nom: Nominal,
    f0_b: Vector3,
    f1_b: Vector3,
    a0_b: Vector3,
    a1_b: Vector3,
    dt: float,
    am_b: Vector3 | None = None,
    dt_m: float = 0.0,
) -> None:
    """AINS and AAINS (eq. 8, 9): the angular rate is integrated from the angular acceleration.

    The angular acceleration over the step is the quadratic through the previous sample ``am_b`` (``dt_m``
    before ``a0_b``), ``a0_b`` and ``a1_b``, or the line through the last two when there is no previous sample.
    Integrated once it gives the rate, twice the rate's part of the attitude increment; the local error is
    fourth order in the step (third order with the line). On the simulator's ``drone-race`` at 1 kHz (ideal
    sensors) the position is 0.011 m off after 4 s, against 0.27 m with the trapezoid for the rate.

    Parameters
    ----------
    nom : Nominal
        Solution at the start of the step (its ``omega_ib_b`` is the state); updated in place.
    f0_b, f1_b : Vector3
        Bias-corrected specific force at the start and end of the step, m/s^2, body.
    a0_b, a1_b : Vector3
        Bias-corrected angular acceleration ``alpha_ib_b`` at the start and end of the step, rad/s^2.
    dt : float
        Step length, s (> 0).
    am_b : Vector3, optional
        Bias-corrected angular acceleration one step before ``a0_b``.
    dt_m : float
        Length of that earlier step, s.
    """
    w_ie, w_en, _, _ = frame_rates(nom.lat, nom.h, nom.v_eb_n)
    w0 = nom.omega_ib_b
    h = dt
    # alpha(tau) = a0 + b tau + c tau^2 on [0, h]
    d1 = ((a1_b[0] - a0_b[0]) / h, (a1_b[1] - a0_b[1]) / h, (a1_b[2] - a0_b[2]) / h)
    if am_b is not None and dt_m > 0.0:
        k = 1.0 / (h + dt_m)
        c = (
            (d1[0] - (a0_b[0] - am_b[0]) / dt_m) * k,
            (d1[1] - (a0_b[1] - am_b[1]) / dt_m) * k,
            (d1[2] - (a0_b[2] - am_b[2]) / dt_m) * k,
        )
    else:
        c = (0.0, 0.0, 0.0)
    b = (d1[0] - c[0] * h, d1[1] - c[1] * h, d1[2] - c[2] * h)
    h2, h3 = h * h, h * h * h
    w1 = (
        w0[0] + a0_b[0] * h + b[0] * h2 / 2.0 + c[0] * h3 / 3.0,
        w0[1] + a0_b[1] * h + b[1] * h2 / 2.0 + c[1] * h3 / 3.0,
        w0[2] + a0_b[2] * h + b[2] * h2 / 2.0 + c[2] * h3 / 3.0,
    )
    cn = cross(w0, w1)
    k12 = h2 / 12.0
    h4 = h3 * h
    phi = (
        w0[0] * h + a0_b[0] * h2 / 2.0 + b[0] * h3 / 6.0 + c[0] * h4 / 12.0 + cn[0] * k12,
        w0[1] * h + a0_b[1] * h2 / 2.0 + b[1] * h3 / 6.0 + c[1] * h4 / 12.0 + cn[1] * k12,
        w0[2] * h + a0_b[2] * h2 / 2.0 + b[2] * h3 / 6.0 + c[2] * h4 / 12.0 + cn[2] * k12,
    )
    w_in = (w_ie[0] + w_en[0], w_ie[1] + w_en[1], w_ie[2] + w_en[2])
    q0, q1 = _turn(nom, phi, w_in, dt)
    _velocity_and_position(nom, q0, q1, f0_b, f1_b, dt, w_ie, w_en)
    nom.omega_ib_b = w1
