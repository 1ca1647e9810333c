"""Sample makers shared by the estimator tests: a vehicle at rest on the rotating Earth."""

from __future__ import annotations

import math

import numpy as np

from alphanav.estimator import earth
from alphanav.estimator.rotation import qrotate
from alphanav.estimator.samples import AngularAcceleration, AngularRate, SpecificForce

LAT, LON, H = math.radians(32.7), math.radians(35.0), 150.0


def at_rest_inputs(q_nb: tuple[float, float, float, float], lat: float = LAT, h: float = H):
    """Perfect specific force and gyro rate (body) of a vehicle at rest with attitude ``q_nb``."""
    q_bn = (q_nb[0], -q_nb[1], -q_nb[2], -q_nb[3])
    g = earth.gravity_magnitude(lat, h)
    f_b = qrotate(q_bn, (0.0, 0.0, -g))
    w_b = qrotate(q_bn, tuple(earth.omega_ie_n(lat).tolist()))
    return f_b, w_b


def epoch(t: float, f_b, alpha_b=None, omega_b=None, source: str = "test") -> list:
    """The samples of one IMU epoch in the order a CAN bus delivers them."""
    out: list = []
    if alpha_b is not None:
        out.append(AngularAcceleration(t, tuple(alpha_b), source=source))
    out.append(SpecificForce(t, tuple(f_b), source=source))
    if omega_b is not None:
        out.append(AngularRate(t, tuple(omega_b), source=source))
    return out


def noisy(v, sigma: float, rng: np.random.Generator) -> tuple[float, float, float]:
    n = rng.normal(0.0, sigma, 3)
    return (v[0] + n[0], v[1] + n[1], v[2] + n[2])
