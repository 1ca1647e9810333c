"""GPS-aided AAINS on a moving trajectory with noisy sensors stays consistent with its own covariance."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig, InitConfig
from alphanav.estimator.indices import DP, DV
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate
from alphanav.tools.sim.errors import AccelErrors, AngularAccelErrors, GpsErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.tuning import init_config, noise_config

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


def test_gps_aided_aains_errors_stay_within_3_sigma() -> None:
    errors = SensorErrors(
        accel=AccelErrors(bias_turn_on_std_mg=2.0, noise_density_ug_rthz=60.0),
        gyro=GyroErrors(noise_density_dps_rthz=0.005),
        angular_accel=AngularAccelErrors(bias_turn_on_std_mradps2=5.0, noise_density_radps2_rthz=0.003),
        gps=GpsErrors(position_noise_ne_m=1.0, position_noise_d_m=2.0, velocity_noise_mps=0.05, latency_ms=50.0),
    )
    res = simulate("car-figure8", duration_s=60.0, seed=4, errors=errors, rate_hz=1000.0)
    tr = res.truth
    init = init_config(
        errors,
        InitConfig(
            position_std_m=3.0, velocity_std_mps=0.2, level_std_deg=0.2, heading_std_deg=1.0, angular_rate_std_rps=0.01
        ),
    )
    cfg = EstimatorConfig(mode=Mode.AAINS, noise=noise_config(errors, 1000.0), init=init)
    est = Estimator(
        cfg,
        initial=res.initial_state(),
    )
    truth_index = {round(t * 1e6): i for i, t in enumerate(tr.time.tolist())}
    inside_p = inside_v = n = 0
    z2: list[float] = []
    for s in res.samples():
        if s.time <= tr.time[0]:
            continue
        st = est.step(s)
        if st is None or st.time < 5.0:  # judge after the filter has settled
            continue
        i = truth_index[round(st.time * 1e6)]
        dp = earth.ned_offset(float(tr.lat[i]), float(tr.lon[i]), float(tr.h[i]), st.lat, st.lon, st.height)
        dv = np.array(st.v_eb_n) - tr.v_eb_n[i]
        z2.append(float(np.sum((dp / np.array(st.std[DP])) ** 2)) / 3)
        inside_p += bool(np.all(np.abs(dp) <= 3 * np.array(st.std[DP])))
        inside_v += bool(np.all(np.abs(dv) <= 3 * np.array(st.std[DV])))
        n += 1
    assert n > 50_000
    c = est.counters
    assert c.get("updates.gps_position.accepted", 0) > 500
    assert inside_p / n >= 0.95, f"position within 3 sigma at {inside_p / n:.3f} of epochs"
    assert inside_v / n >= 0.95, f"velocity within 3 sigma at {inside_v / n:.3f} of epochs"
    # and not by an inflated covariance: one run's mean normalized position error is near 1 (0.4 seen, seed 4)
    assert 0.1 < np.mean(z2) < 2.0
