"""AAINS with the 21-state model on a gyro with a consumer-grade bias (1,000 deg/h): as accurate as without it.

The issue's independent-data case: the 18-state AAINS failed at this bias (its rate state follows the biased gyro),
while TINS estimated the bias and stayed within 1.5x of its zero-bias accuracy. The 21-state AAINS must do the same.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from gyro_bias_runs import run

from alphanav.estimator.state import Mode

BIAS_DPH = 1000.0


def test_21_state_aains_absorbs_a_1000_dph_gyro_bias() -> None:
    clean = run(Mode.AAINS, 0.0, gyro_bias_states=True)
    biased = run(Mode.AAINS, BIAS_DPH, gyro_bias_states=True)
    tins = run(Mode.TINS, BIAS_DPH)
    assert biased.horizontal_rms_m <= 1.5 * clean.horizontal_rms_m, (biased, clean)
    # the attitude: no worse than TINS on the same data (both learn the bias over the first seconds)
    assert biased.attitude_rms_deg <= 1.1 * tins.attitude_rms_deg, (biased, tins)
    # the bias estimate is within 3 sigma of the truth on every axis
    truth = np.radians([BIAS_DPH, -BIAS_DPH, -BIAS_DPH]) / 3600.0
    assert biased.gyro_bias_std_b is not None
    err = np.array(biased.gyro_bias_b) - truth
    assert np.all(np.abs(err) <= 3.0 * np.array(biased.gyro_bias_std_b)), (err, biased.gyro_bias_std_b)
    assert max(biased.gyro_bias_std_b) < math.radians(100.0) / 3600.0  # learned to better than 100 deg/h
    assert biased.counters.get("gps_resets", 0) == 0
    assert biased.counters.get("updates.gps_velocity.rejected", 0) == 0


def test_18_state_aains_flags_a_gyro_bias_it_cannot_hold() -> None:
    from alphanav.estimator.health import Health

    biased = run(Mode.AAINS, BIAS_DPH)
    assert biased.health_seen & Health.GYRO_BIAS_UNMODELLED
    assert biased.counters.get("gyro_bias_unmodelled", 0) >= 1
    # flagged before any GPS gate had to: the monitor reads the accepted corrections
    clean = run(Mode.AAINS, 0.0)
    assert not clean.health_seen & Health.GYRO_BIAS_UNMODELLED
    assert "gyro_bias_unmodelled" not in clean.counters


def test_21_state_aains_through_a_gps_outage_with_a_1000_dph_gyro_bias() -> None:
    # the outage figure, shortened (10 s of GPS, 10 s without, 100 Hz): the 21-state AAINS drifts no more
    # than TINS on the same data and its sigma covers the drift; the 18-state AAINS is over-confident by far
    kw = {"duration_s": 21.0, "rate_hz": 100.0, "settle_s": 5.0, "outage": (10.0, 10.0)}
    a21 = run(Mode.AAINS, BIAS_DPH, gyro_bias_states=True, **kw)  # type: ignore[arg-type]
    tins = run(Mode.TINS, BIAS_DPH, **kw)  # type: ignore[arg-type]
    a18 = run(Mode.AAINS, BIAS_DPH, **kw)  # type: ignore[arg-type]
    for r in (a21, tins, a18):
        assert r.outage_horizontal_m is not None and r.outage_horizontal_std_m is not None
    assert a21.outage_horizontal_m <= 1.1 * tins.outage_horizontal_m, (a21, tins)  # type: ignore[operator]
    assert a21.outage_horizontal_m <= 3.0 * a21.outage_horizontal_std_m, a21  # type: ignore[operator]
    assert a18.outage_horizontal_m > 3.0 * a18.outage_horizontal_std_m, a18  # type: ignore[operator]
