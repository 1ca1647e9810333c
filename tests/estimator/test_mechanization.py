"""Mechanization: a vehicle at rest stays put; attitude increments integrate rate and angular acceleration exactly."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from helpers import LAT, LON, H, at_rest_inputs, epoch

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.rotation import euler_to_quat, qexp, qmul, qrotate, quat_to_rotvec
from alphanav.estimator.state import Mode


def _angle_between(q1, q2) -> float:
    w, x, y, z = q1
    d = qmul((w, -x, -y, -z), tuple(q2))
    return float(np.linalg.norm(quat_to_rotvec(np.array(d))))


# GFINS takes array epochs, not triads: its at-rest run is the next test
@pytest.mark.slow
@pytest.mark.parametrize("mode", [m for m in Mode if m is not Mode.GFINS])
def test_at_rest_on_the_rotating_earth_stays_put_for_60_s(mode: Mode) -> None:
    q = euler_to_quat(0.05, -0.03, 1.2)
    f_b, w_b = at_rest_inputs(q)
    omega0 = w_b if mode is not Mode.TINS else (0.0, 0.0, 0.0)
    est = Estimator(
        EstimatorConfig(mode=mode, use_gps=False),
        initial=InitialState(time=0.0, lat=LAT, lon=LON, height=H, q_nb=q, omega_ib_b=omega0),
    )
    last = None
    for k in range(1, 60_001):
        alpha = (0.0, 0.0, 0.0) if mode is not Mode.TINS else None
        omega = w_b if mode is not Mode.AINS else None
        for s in epoch(k * 1e-3, f_b, alpha, omega):
            last = est.step(s) or last
    assert last is not None and last.seq == 59_999
    drift = np.linalg.norm(earth.ned_offset(LAT, LON, H, last.lat, last.lon, last.height))
    assert drift < 1e-3, f"{mode}: drifted {drift:.3g} m"
    assert _angle_between(q, last.q_nb) < 1e-9


def _rotation_run(omega0_b, alpha_b, mode: Mode, n: int = 10_000, dt: float = 1e-3):
    """At rest on the Earth while turning in inertial space about a fixed body axis; returns the final
    estimated and analytic attitudes. The specific force follows the true attitude, so the velocity stays 0."""
    q0 = euler_to_quat(0.1, 0.2, -0.4)
    w_ie_n = earth.omega_ie_n(LAT)
    g = earth.gravity_magnitude(LAT, H)
    omega0_b, alpha_b = np.asarray(omega0_b, float), np.asarray(alpha_b, float)

    def true_q(t: float):
        body = qexp(omega0_b * t + 0.5 * alpha_b * t * t)  # fixed axis: the angle is analytic
        return qmul(qexp(-w_ie_n * t), qmul(q0, body))

    est = Estimator(
        EstimatorConfig(mode=mode, use_gps=False),
        initial=InitialState(time=0.0, lat=LAT, lon=LON, height=H, q_nb=q0, omega_ib_b=tuple(omega0_b)),
    )
    state = None
    for k in range(1, n + 1):
        t = k * dt
        qt = true_q(t)
        f_b = qrotate((qt[0], -qt[1], -qt[2], -qt[3]), (0.0, 0.0, -g))
        w = omega0_b + alpha_b * t
        if mode is Mode.TINS:
            samples = epoch(t, f_b, None, w)
        else:
            samples = epoch(t, f_b, alpha_b, None)
        for s in samples:
            state = est.step(s) or state
    assert state is not None
    return state, true_q(n * dt)


@pytest.mark.slow
def test_constant_rate_rotation_integrates_to_the_analytic_attitude() -> None:
    for mode in (Mode.TINS, Mode.AINS):
        state, q_true = _rotation_run((0.6, -0.3, 0.9), (0.0, 0.0, 0.0), mode)
        assert _angle_between(q_true, state.q_nb) < 1e-9, mode


@pytest.mark.slow
def test_constant_angular_acceleration_integrates_to_the_analytic_attitude() -> None:
    """Over 10 s at 1 kHz from rest about a fixed axis. Using omega * dt alone would be off by
    alpha dt T / 2 = 5e-3 rad here: the attitude increment must use the angular acceleration."""
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    state, q_true = _rotation_run((0.0, 0.0, 0.0), tuple(1.0 * axis), Mode.AINS)
    assert _angle_between(q_true, state.q_nb) < 1e-9
    # and with an initial rate along the same axis
    state, q_true = _rotation_run(tuple(0.4 * axis), tuple(-0.3 * axis), Mode.AINS)
    assert _angle_between(q_true, state.q_nb) < 1e-9


def test_steps_follow_time_stamps_not_a_nominal_rate() -> None:
    """Jittered sample times integrate the same constant rotation as regular ones."""
    q0 = (1.0, 0.0, 0.0, 0.0)
    w = np.array([0.2, 0.1, -0.3])
    g = earth.gravity_magnitude(LAT, H)
    rng = np.random.default_rng(3)
    times = np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 2000))
    est = Estimator(
        EstimatorConfig(mode=Mode.TINS, use_gps=False),
        initial=InitialState(time=0.0, lat=LAT, lon=LON, height=H, q_nb=q0),
    )
    w_ie_n = earth.omega_ie_n(LAT)
    state = None
    for t in times:
        qt = qmul(qexp(-w_ie_n * t), qexp(w * t))
        f_b = qrotate((qt[0], -qt[1], -qt[2], -qt[3]), (0.0, 0.0, -g))
        for s in epoch(float(t), f_b, None, w):
            state = est.step(s) or state
    assert state is not None
    q_true = qmul(qexp(-w_ie_n * times[-1]), qexp(w * times[-1]))
    assert _angle_between(q_true, state.q_nb) < 1e-10


@pytest.mark.slow
def test_gfins_at_rest_on_the_rotating_earth_stays_put_for_60_s() -> None:
    """The GFINS mode with the ideal paper array at rest: eq. 4-6 give the Earth-rate specific force (the
    centripetal term of the Earth rate is 5e-9 m/s^2 at 1 m) and the mechanization holds still like AINS's."""
    from alphanav.estimator.accel_array import AccelArray, paper_12
    from alphanav.estimator.samples import AccelArraySample

    q = euler_to_quat(0.05, -0.03, 1.2)
    f_b, w_b = at_rest_inputs(q)
    cfg = paper_12(1.0)
    arr = AccelArray(cfg)
    y = tuple(arr.measure(np.zeros((1, 3)), np.array([f_b]), np.array([w_b]))[0].tolist())
    est = Estimator(
        EstimatorConfig(mode=Mode.GFINS, use_gps=False, accel_array=cfg),
        initial=InitialState(time=0.0, lat=LAT, lon=LON, height=H, q_nb=q, omega_ib_b=w_b),
    )
    last = None
    for k in range(1, 60_001):
        last = est.step(AccelArraySample(k * 1e-3, y)) or last
    assert last is not None and last.seq == 59_999
    drift = np.linalg.norm(earth.ned_offset(LAT, LON, H, last.lat, last.lon, last.height))
    assert drift < 1e-3, f"GFINS: drifted {drift:.3g} m"
    assert _angle_between(q, last.q_nb) < 1e-9
