"""Estimator settings that match a simulated sensor set: its noise densities and bias models in SI units.

What the simulator draws per run (turn-on biases, fixed biases) becomes the initial 1-sigma of the bias states;
a first-order Gauss-Markov bias of stationary std ``s`` and correlation time ``tau`` becomes a random walk of
density ``s sqrt(2 / tau)`` (the same short-term growth). Scale factors, misalignments, quantization and timing
errors have no state in the estimator; they are not mapped.
"""

from __future__ import annotations

import math
from dataclasses import replace

from alphanav.estimator.config import InitConfig, NoiseConfig

from .errors import SensorErrors, TriadModel


def _bias_walk(m: TriadModel) -> float:
    gm = m.bias_gm_std * math.sqrt(2.0 / m.bias_gm_tau_s) if m.bias_gm_tau_s > 0.0 else 0.0
    return math.hypot(m.bias_random_walk, gm)


def _bias_spread(m: TriadModel) -> float:
    fixed = max(abs(float(b)) for b in m.bias)
    return math.sqrt(m.bias_turn_on_std**2 + fixed**2 + m.bias_gm_std**2)


def noise_config(errors: SensorErrors, rate_hz: float, *, floor: float = 1e-9) -> NoiseConfig:
    """The estimator's noise model for ``errors`` sampled at ``rate_hz`` (every density at least ``floor``)."""
    a, g, al = errors.accel.to_si(), errors.gyro.to_si(), errors.angular_accel.to_si()
    return NoiseConfig(
        accel_noise_density=max(a.noise_density, floor),
        gyro_noise_density=max(g.noise_density, floor),
        angular_accel_noise_density=max(al.noise_density, floor),
        accel_bias_random_walk=max(_bias_walk(a), floor),
        gyro_bias_random_walk=max(_bias_walk(g), floor),
        angular_accel_bias_random_walk=max(_bias_walk(al), floor),
        gyro_rate_hz=rate_hz,
    )


def init_config(errors: SensorErrors, base: InitConfig | None = None, *, floor: float = 1e-6) -> InitConfig:
    """``base`` with the bias 1-sigma values that cover the simulated biases (each at least ``floor``)."""
    a, g, al = errors.accel.to_si(), errors.gyro.to_si(), errors.angular_accel.to_si()
    return replace(
        base or InitConfig(),
        accel_bias_std_mps2=max(_bias_spread(a), floor),
        gyro_bias_std_rps=max(_bias_spread(g), floor),
        angular_accel_bias_std_rps2=max(_bias_spread(al), floor),
    )
