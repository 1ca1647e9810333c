"""An independent continuous-time model of the navigation equations (eq. 1, 8, 9) for Jacobian checks.

Written from the equations directly, with matrices and no shortcuts, so that it shares nothing with the
estimator's hand-optimized code except the earth model's constants. The state is a dict of whole values:
lat, lon, h, v (NED), C (C_nb), w (omega_ib_b, or in TINS the gyro bias b_g), b_a, b_al.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from alphanav.estimator import earth


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def derivative(x: dict, f_m: np.ndarray, drive_m: np.ndarray, tins: bool) -> dict:
    """Time derivative of every part of the state, with measured specific force ``f_m`` and measured
    angular acceleration (AINS) or gyro rate (TINS) ``drive_m``."""
    lat, h, v, C = x["lat"], x["h"], x["v"], x["C"]
    r_m, r_n = earth.radii(lat)
    w_ie = earth.omega_ie_n(lat)
    w_en = earth.omega_en_n(lat, h, v)
    g = earth.gravity_n(lat, h)
    f = f_m - x["b_a"]
    if tins:
        w_ib = drive_m - x["w"]  # here x["w"] is the gyro bias
        dw = np.zeros(3)
    else:
        w_ib = x["w"]
        dw = drive_m - x["b_al"]
    return {
        "lat": v[0] / (r_m + h),
        "lon": v[1] / ((r_n + h) * math.cos(lat)),
        "h": -v[2],
        "v": C @ f + g - np.cross(2 * w_ie + w_en, v),
        "C": C @ skew(w_ib) - skew(w_ie + w_en) @ C,
        "w": dw,
        "b_a": np.zeros(3),
        "b_al": np.zeros(3),
    }


def _axpy(x: dict, k: dict, a: float) -> dict:
    return {key: x[key] + a * k[key] for key in x}


def integrate(x: dict, f_m, drive_m, tins: bool, t: float, n: int = 8) -> dict:
    """RK4 over ``t`` (may be negative) in ``n`` steps."""
    dt = t / n
    for _ in range(n):
        k1 = derivative(x, f_m, drive_m, tins)
        k2 = derivative(_axpy(x, k1, dt / 2), f_m, drive_m, tins)
        k3 = derivative(_axpy(x, k2, dt / 2), f_m, drive_m, tins)
        k4 = derivative(_axpy(x, k3, dt), f_m, drive_m, tins)
        x = {key: x[key] + dt / 6 * (k1[key] + 2 * k2[key] + 2 * k3[key] + k4[key]) for key in x}
    return x


def oplus(x: dict, dx: np.ndarray, tins: bool) -> dict:
    """The estimate ``x (+) dx`` for an error ``dx`` (estimated minus true) of the 18-state vector."""
    r = earth.llh_to_ecef(x["lat"], x["lon"], x["h"]) + earth.C_en(x["lat"], x["lon"]) @ dx[0:3]
    lat, lon, h = earth.ecef_to_llh(r)
    # TINS: the rate-error block is omega_est - omega_true = -(b_g_est - b_g_true)
    w = x["w"] - dx[9:12] if tins else x["w"] + dx[9:12]
    return {
        "lat": lat,
        "lon": lon,
        "h": h,
        "v": x["v"] + dx[3:6],
        "C": expm(skew(dx[6:9])) @ x["C"],
        "w": w,
        "b_a": x["b_a"] + dx[12:15],
        "b_al": x["b_al"] + dx[15:18],
    }


def so3_log(R: np.ndarray) -> np.ndarray:
    """The rotation vector of the rotation matrix ``R`` (the vee of its matrix logarithm), in closed form.

    From the antisymmetric part, ``sin(theta) * axis``, and ``theta = atan2(sin, cos)``: exact to rounding
    (within 1e-15 of ``scipy.linalg.logm``, which takes ~0.1 s a call and was most of the Jacobian test's time)
    and precise for the tiny angles of an error, where ``arccos`` of the trace is not. Angles below pi.
    """
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    s = float(np.linalg.norm(v))
    theta = math.atan2(s, 0.5 * (float(np.trace(R)) - 1.0))
    return v * (theta / s) if s > 0.0 else v


def ominus(xe: dict, x: dict, tins: bool) -> np.ndarray:
    """The error ``xe (-) x`` (estimated minus true), 18 values."""
    dr = earth.llh_to_ecef(xe["lat"], xe["lon"], xe["h"]) - earth.llh_to_ecef(x["lat"], x["lon"], x["h"])
    dp = earth.C_en(x["lat"], x["lon"]).T @ dr
    eps = so3_log(xe["C"] @ x["C"].T)
    dw = -(xe["w"] - x["w"]) if tins else xe["w"] - x["w"]
    return np.concatenate([dp, xe["v"] - x["v"], eps, dw, xe["b_a"] - x["b_a"], xe["b_al"] - x["b_al"]])
