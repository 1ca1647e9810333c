"""Initialization: static levelling from the mean specific force, and the initial covariance."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from .config import InitConfig
from .indices import BA, BALPHA, BG, DOMEGA, DP, DV, EPS, N_STATES, N_STATES_GYRO_BIAS
from .rotation import Quat, euler_to_quat
from .samples import Vector3
from .state import Mode

Array = NDArray[np.float64]


def level_attitude(f_mean_b: Vector3, heading: float) -> Quat:
    """``q_nb`` from the mean specific force at rest (m/s^2, body FRD) and a heading (rad).

    At rest ``f_b = (g sin(pitch), -g sin(roll) cos(pitch), -g cos(roll) cos(pitch))``, so
    ``roll = atan2(-f_y, -f_z)`` and ``pitch = atan2(f_x, sqrt(f_y^2 + f_z^2))``.
    """
    fx, fy, fz = f_mean_b
    roll = math.atan2(-fy, -fz)
    pitch = math.atan2(fx, math.hypot(fy, fz))
    w, x, y, z = euler_to_quat(roll, pitch, heading)
    return (w, x, y, z)


def initial_std(cfg: InitConfig, mode: Mode, gyro_bias_states: bool = False) -> Array:
    """The initial 1-sigma of every error state from the configuration (18,), or (21,) with the gyro bias, SI.

    In TINS the rate-error block is the gyro bias (``gyro_bias_std_rps``) and ``b_alpha`` is inactive (zero). With
    ``gyro_bias_states`` (AAINS) the gyro bias block ``b_g`` starts at ``gyro_bias_std_rps``.
    """
    s = np.zeros(N_STATES_GYRO_BIAS if gyro_bias_states else N_STATES)
    if gyro_bias_states:
        s[BG] = cfg.gyro_bias_std_rps
    s[DP] = cfg.position_std_m
    s[DV] = cfg.velocity_std_mps
    s[EPS] = (math.radians(cfg.level_std_deg), math.radians(cfg.level_std_deg), math.radians(cfg.heading_std_deg))
    s[BA] = cfg.accel_bias_std_mps2
    if mode is Mode.TINS:
        s[DOMEGA] = cfg.gyro_bias_std_rps
    else:
        s[DOMEGA] = cfg.angular_rate_std_rps
        s[BALPHA] = cfg.angular_accel_bias_std_rps2
    return s


def initial_covariance(
    cfg: InitConfig, mode: Mode, std: tuple[float, ...] | None = None, gyro_bias_states: bool = False
) -> Array:
    """Diagonal initial covariance (n, n) from ``std`` (n values) or from the configuration; n is 18, or 21 with
    ``gyro_bias_states``."""
    s = initial_std(cfg, mode, gyro_bias_states) if std is None else np.asarray(std, dtype=float)
    n = N_STATES_GYRO_BIAS if gyro_bias_states else N_STATES
    if s.shape != (n,):
        raise ValueError(f"initial std needs {n} values, got {s.shape}")
    return np.diag(s * s)
