"""GNSS fixes of the antenna: lever arm, position and velocity noise, glitches, outages, latency.

Noise is drawn for every epoch, outages included, from the streams ``gps.position_noise`` and
``gps.velocity_noise``, so an outage or a glitch changes nothing else. The reported accuracies are the
configured 1-sigma values with a floor of 1 cm and 1 cm/s (no receiver reports a perfect fix, and a filter
cannot use a zero variance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from alphanav.estimator import earth

from .errors import GpsErrors
from .imu_model import stream
from .jet import Array
from .kinematics import Truth

#: Smallest accuracy a fix reports, m and m/s.
REPORTED_FLOOR = 0.01


@dataclass(frozen=True)
class GpsOutput:
    """One chunk of fixes (outages removed). Positions of the antenna; arrays of M fixes.

    Attributes
    ----------
    index : ndarray of int, shape (M,)
        Epoch number from 0 (counts the epochs lost to outages too).
    lat, lon, height : ndarray, shape (M,)
        Reported position, rad, rad, m.
    v_eb_n : ndarray, shape (M, 3)
        Reported velocity, NED, m/s.
    true_lat, true_lon, true_height, true_v_eb_n
        The antenna's true position and velocity.
    pos_std_ne, pos_std_d, vel_std : float
        Reported 1-sigma accuracies, m and m/s.
    """

    index: np.ndarray
    lat: Array
    lon: Array
    height: Array
    v_eb_n: Array
    true_lat: Array
    true_lon: Array
    true_height: Array
    true_v_eb_n: Array
    pos_std_ne: float
    pos_std_d: float
    vel_std: float


class GpsSimulator:
    """Receiver error state across chunks (the correlated position error).

    Parameters
    ----------
    errors : GpsErrors
    seed : int
    rate_hz : float
    """

    def __init__(self, errors: GpsErrors, seed: int, rate_hz: float) -> None:
        self.errors = errors
        self.dt_s = 1.0 / rate_hz
        self._pos = stream(seed, "gps.position_noise")
        self._vel = stream(seed, "gps.velocity_noise")
        self._sigma = np.array([errors.position_noise_ne_m, errors.position_noise_ne_m, errors.position_noise_d_m])
        self._phi = math.exp(-self.dt_s / errors.position_noise_tau_s) if errors.position_noise_tau_s > 0 else 0.0
        self._state = self._sigma * self._pos.standard_normal(3)  # stationary start of the correlated error

    def step(self, index: np.ndarray, truth: Truth) -> GpsOutput:
        """Fixes for epochs ``index`` whose truth (of the IMU) is ``truth``."""
        e = self.errors
        m = truth.time.size
        lever_b = np.asarray(e.lever_arm_b_m, dtype=float)
        d_n = truth.C_nb @ lever_b  # (M, 3)
        omega_ie_b = np.einsum("kji,kj->ki", truth.C_nb, _omega_ie_n(truth.lat))
        v_ant = truth.v_eb_n + np.einsum("kij,kj->ki", truth.C_nb, np.cross(truth.omega_ib_b - omega_ie_b, lever_b))
        r_m, r_n = _radii(truth.lat)
        true_lat = truth.lat + d_n[:, 0] / (r_m + truth.h)
        true_lon = truth.lon + d_n[:, 1] / ((r_n + truth.h) * np.cos(truth.lat))
        true_h = truth.h - d_n[:, 2]

        # position error: first-order Gauss-Markov per axis (white when phi = 0), then glitches
        drive = self._pos.standard_normal((m, 3))
        err = np.empty((m, 3))
        state = self._state
        q = math.sqrt(1.0 - self._phi**2)
        for k in range(m):
            state = self._phi * state + q * self._sigma * drive[k]
            err[k] = state
        self._state = state
        for start_s, dur_s, dn, de, dd in e.glitches:
            on = (truth.time >= start_s) & (truth.time < start_s + dur_s)
            err[on] += (dn, de, dd)
        v_err = e.velocity_noise_mps * self._vel.standard_normal((m, 3))

        keep = np.ones(m, dtype=bool)
        for start_s, dur_s in e.outages:
            keep &= ~((truth.time >= start_s) & (truth.time < start_s + dur_s))
        lat = true_lat + err[:, 0] / (r_m + true_h)
        lon = true_lon + err[:, 1] / ((r_n + true_h) * np.cos(true_lat))
        height = true_h - err[:, 2]
        return GpsOutput(
            index=index[keep],
            lat=lat[keep],
            lon=lon[keep],
            height=height[keep],
            v_eb_n=(v_ant + v_err)[keep],
            true_lat=true_lat[keep],
            true_lon=true_lon[keep],
            true_height=true_h[keep],
            true_v_eb_n=v_ant[keep],
            pos_std_ne=max(e.position_noise_ne_m, REPORTED_FLOOR),
            pos_std_d=max(e.position_noise_d_m, REPORTED_FLOOR),
            vel_std=max(e.velocity_noise_mps, REPORTED_FLOOR),
        )


def _radii(lat: Array) -> tuple[Array, Array]:
    pairs = np.array([earth.radii(float(x)) for x in lat]).reshape(-1, 2)
    return pairs[:, 0], pairs[:, 1]


def _omega_ie_n(lat: Array) -> Array:
    return np.array([earth.omega_ie_n(float(x)) for x in lat]).reshape(-1, 3)
