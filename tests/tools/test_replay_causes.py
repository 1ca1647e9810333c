"""The replay summary names the likely cause of persistent GPS velocity rejection and of an unmodelled gyro bias."""

from __future__ import annotations

from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.navigator import Estimator
from alphanav.estimator.state import Mode
from alphanav.tools.replay import _likely_causes


def test_causes_follow_the_counters() -> None:
    est = Estimator(EstimatorConfig(mode=Mode.AAINS))
    assert _likely_causes(est) == []
    est._counters["updates.gps_velocity.accepted"] = 28
    est._counters["updates.gps_velocity.rejected"] = 1163  # the TINS start in motion
    est._counters["gyro_bias_unmodelled"] = 1
    est.unmodelled_gyro_bias_b = (4.8e-3, -4.8e-3, 1e-5)
    causes = _likely_causes(est)
    assert causes[0].startswith("GPS velocity rejected in 98% of its updates: the attitude")
    assert "gyro bias of about 990 deg/h" in causes[1] and "gyro_bias_states = true" in causes[1]
