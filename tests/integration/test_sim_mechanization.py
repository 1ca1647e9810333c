"""The simulator and the estimator agree: the ideal simulated IMU, integrated by the project's own
mechanization, reproduces the simulated truth (issue 3's consistency test)."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.samples import GpsFix
from alphanav.estimator.state import Mode
from alphanav.tools.sim import simulate

pytestmark = pytest.mark.slow  # docs/testing.md: left out of --quick


@pytest.mark.parametrize(
    ("mode", "scenario", "duration", "limit_m"),
    [
        (Mode.TINS, "car-figure8", 60.0, 1.0),
        (Mode.AINS, "car-figure8", 60.0, 1.0),
        (Mode.AINS, "drone-race", 20.0, 1.0),
    ],
)
def test_ideal_imu_integrates_to_the_truth(mode: Mode, scenario: str, duration: float, limit_m: float) -> None:
    res = simulate(scenario, duration_s=duration, seed=1, grade="ideal", rate_hz=1000.0)
    samples = [s for s in res.samples(ideal=True) if not isinstance(s, GpsFix)]
    # the truth's epoch 0 is the initial state; integration starts with epoch 1
    t0 = float(res.truth.time[0])
    est = Estimator(EstimatorConfig(mode=mode, use_gps=False), initial=res.initial_state(with_inputs=True))
    last = None
    for s in samples:
        if s.time <= t0:
            continue
        last = est.step(s) or last
    assert last is not None
    tr = res.truth
    err = earth.ned_offset(float(tr.lat[-1]), float(tr.lon[-1]), float(tr.h[-1]), last.lat, last.lon, last.height)
    assert last.time == pytest.approx(float(tr.time[-1]))
    assert np.linalg.norm(err) < limit_m, f"{mode} {scenario}: {np.linalg.norm(err):.3f} m after {duration} s"
