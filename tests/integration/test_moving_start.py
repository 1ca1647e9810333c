"""Starts in motion at the default configuration: any point of a manoeuvre, any heading error, every mode that can.

The issue's target: horizontal error < 1 m and heading error < 2 deg within 30 s. Checked over the last 10 s of
the 30 s (horizontal, every second) and the last 3 s (heading, median: a racing drone's heading swings by a degree
or two in its flips). The default grade of each scenario (car-figure8: industrial, drone-race: consumer) has gyro
turn-on biases of 0.2 and 1 deg/s: AAINS runs with its 21-state model (``gyro_bias_states``), the one for real
gyros; the 18-state model's failure on those gyros is flagged (tests/integration/test_gyro_bias_states.py).
AINS meets it on car-figure8 with the course-over-ground heading (``recovery.course_heading_std_deg``, off by
default: a vehicle that heads along its track); without it its heading, integrated twice from the angular
accelerometer, wanders 20 deg even from a perfect start (docs/estimator-hardware.md), which the AINS rows here
also check, so that a change that makes AINS hold its heading by itself is noticed.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from moving_start import run

from alphanav.estimator.config import EstimatorConfig, NoiseConfig, RecoveryConfig
from alphanav.estimator.health import Health
from alphanav.estimator.state import Mode


def _check(r, what: str) -> None:
    late = r.times_s >= 20.0
    assert late.sum() >= 9, what
    assert r.horizontal_m[late].max() < 1.0, (what, r.horizontal_m.round(2).tolist())
    assert float(np.median(r.heading_deg[r.times_s >= 27.0])) < 2.0, (what, r.heading_deg.round(1).tolist())


@pytest.mark.parametrize("heading_error_deg", [0.0, 45.0, 180.0])
@pytest.mark.parametrize("mode", [Mode.TINS, Mode.AAINS])
def test_car_started_mid_figure_eight(mode: Mode, heading_error_deg: float) -> None:
    cfg = EstimatorConfig(mode=mode, gyro_bias_states=mode is Mode.AAINS)
    r = run(mode, "car-figure8", 20.0, heading_error_deg, config=cfg)
    _check(r, f"{mode} {heading_error_deg}")
    assert r.counters.get("moving_starts") == 1  # the start saw the motion and widened its attitude sigmas


@pytest.mark.parametrize("heading_error_deg", [0.0, 180.0])
def test_racing_drone_started_mid_lap(heading_error_deg: float) -> None:
    r = run(Mode.TINS, "drone-race", 5.0, heading_error_deg)
    _check(r, f"TINS drone {heading_error_deg}")
    # levelled in a 3 g banked turn, the start's tilt is far off: GPS velocity is rejected until the attitude
    # is reset from the yaw filters, which is counted and flagged
    assert r.counters.get("realigns.attitude", 0) >= 1
    assert r.health_seen & Health.ATTITUDE_RESET


@pytest.mark.parametrize("heading_error_deg", [0.0, 180.0])
def test_racing_drone_started_mid_lap_aains(heading_error_deg: float) -> None:
    # AAINS-21 on the consumer gyro at 100 Hz: the drone's 10 Hz angular accelerations leave the integrated rate
    # 0.03-0.14 rad/s off per step, and the gyro's 1 % scale factor is 0.3 rad/s at flip rates; both in the model
    # (noise.rate_integration_error_gain, noise.gyro_scale_factor_std), the gyro is accepted and the start converges
    # (without them: 1,398 of 1,450 gyro updates rejected, 126 rate resets, 7 m, heading 43 deg)
    noise = NoiseConfig(rate_integration_error_gain=1.0, gyro_scale_factor_std=0.01)
    cfg = EstimatorConfig(mode=Mode.AAINS, gyro_bias_states=True, noise=noise)
    r = run(Mode.AAINS, "drone-race", 5.0, heading_error_deg, config=cfg)
    _check(r, f"AAINS drone {heading_error_deg}")
    c = r.counters
    assert c.get("updates.gyro.rejected", 0) < 0.05 * c["updates.gyro.accepted"], c


@pytest.mark.parametrize("heading_error_deg", [0.0, 45.0, 180.0])
def test_car_started_mid_figure_eight_ains_course(heading_error_deg: float) -> None:
    # AINS with the course over ground as its heading (2 deg: a car's sideslip; the simulated car has none)
    cfg = EstimatorConfig(mode=Mode.AINS, recovery=RecoveryConfig(course_heading_std_deg=2.0))
    r = run(Mode.AINS, "car-figure8", 20.0, heading_error_deg, config=cfg)
    _check(r, f"AINS course {heading_error_deg}")
    c = r.counters
    assert c["updates.course_heading.accepted"] > 250, c  # every fix faster than 3 m/s, after any reset
    if heading_error_deg == 180.0:  # the EKF linearized 180 deg off rejects the course until the reset turns it
        assert c.get("realigns.attitude.course", 0) >= 1, c
        assert r.health_seen & Health.ATTITUDE_RESET


def test_car_started_mid_figure_eight_ains_without_course() -> None:
    # what the course fixes: at 45 deg AINS accepts every GPS update (no reset is due) and stays tens of degrees off
    r = run(Mode.AINS, "car-figure8", 20.0, 45.0, config=EstimatorConfig(mode=Mode.AINS))
    assert r.counters.get("updates.gps_velocity.rejected", 0) == 0, r.counters
    assert float(np.median(r.heading_deg[r.times_s >= 27.0])) > 10.0, r.heading_deg.round(1).tolist()
