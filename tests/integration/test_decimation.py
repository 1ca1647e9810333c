"""Propagating the covariance and fusing the gyro every second epoch (the defaults) instead of every epoch: the
error of doing so."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.estimator import earth
from alphanav.estimator.config import CovarianceConfig, EstimatorConfig, InitConfig
from alphanav.estimator.indices import BALPHA, DP
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GpsErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.tuning import init_config, noise_config

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


def test_covariance_decimation_changes_states_and_sigmas_negligibly() -> None:
    errors = SensorErrors(
        accel=AccelErrors(bias_turn_on_std_mg=2.0, noise_density_ug_rthz=60.0),
        gyro=GyroErrors(noise_density_dps_rthz=0.005),
        angular_accel=AngularAccelErrors(bias_turn_on_std_mradps2=5.0, noise_density_radps2_rthz=0.003),
        gps=GpsErrors(position_noise_ne_m=1.0, position_noise_d_m=2.0, velocity_noise_mps=0.05, latency_ms=50.0),
    )
    res = simulate("car-figure8", duration_s=15.0, seed=4, errors=errors, rate_hz=1000.0)
    tr = res.truth
    samples = [s for s in res.samples() if s.time > tr.time[0]]
    init = init_config(errors, InitConfig(position_std_m=3.0, velocity_std_mps=0.2, level_std_deg=0.2))
    start = res.initial_state()
    runs = {}
    for n in (1, 2):
        cfg = EstimatorConfig(
            mode=Mode.AAINS,
            noise=noise_config(errors, 1000.0),
            init=init,
            covariance=CovarianceConfig(propagation_decimation=n, gyro_update_decimation=n),
        )
        est = Estimator(cfg, initial=start)
        runs[n] = [st for s in samples if (st := est.step(s)) is not None]
    assert len(runs[1]) == len(runs[2]) > 14_000
    pos, bias = 0.0, 0.0
    sig = np.zeros(6)
    for a, b in zip(runs[1], runs[2], strict=True):
        d = earth.ned_offset(a.lat, a.lon, a.height, b.lat, b.lon, b.height)
        pos = max(pos, float(np.max(np.abs(d) / np.array(a.std[DP]))))
        rel = np.abs(np.array(b.std) / np.array(a.std) - 1.0)
        sig = np.maximum(sig, [float(np.max(rel[i : i + 3])) for i in range(0, 18, 3)])
        db = np.array(b.angular_accel_bias_b) - np.array(a.angular_accel_bias_b)
        bias = max(bias, float(np.max(np.abs(db) / np.array(a.std[BALPHA]))))
    # measured (seed 4, 15 s): position 3e-5 sigma; sigmas of [dp, dv, eps, domega, b_a, b_alpha] differ by
    # [0, 0.002, 0.001, 0.22, 0.001, 0.001] relative (the rate's sigma is that of the prediction on the epochs
    # between two gyro updates); b_alpha estimates 0.13 sigma apart
    assert pos < 1e-3
    assert np.all(sig[[0, 1, 2, 4, 5]] < 0.02), sig
    assert sig[3] < 0.35, sig
    assert bias < 0.3
