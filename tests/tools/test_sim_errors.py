"""Each error model produces the statistics it claims, on seeded data, within sampling error.

Tolerances are a few standard errors of the estimate: the standard deviation of N white samples has a relative
standard error of 1/sqrt(2N); an Allan deviation at averaging time tau from a record of length T has about
1/sqrt(2 (T/tau - 1)).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from alphanav.tools.sim import (
    AccelErrors,
    AngularAccelErrors,
    GpsErrors,
    GyroErrors,
    ImuTiming,
    SensorErrors,
    simulate,
)
from alphanav.tools.sim.errors import G0, errors_with_overrides
from alphanav.tools.sim.imu_model import TriadSimulator
from alphanav.tools.sim.presets import GRADES, grade_errors

RATE = 1000.0


def _triad(model_errors: object, n: int, seed: int = 11, truth: np.ndarray | None = None):
    sim = TriadSimulator(model_errors.to_si(), "x", seed, RATE)  # type: ignore[attr-defined]
    return sim, sim.step(np.zeros((n, 3)) if truth is None else truth)


def _allan(x: np.ndarray, m: int) -> float:
    """Non-overlapping Allan deviation of samples x at averaging time m samples."""
    k = x.size // m
    means = x[: k * m].reshape(k, m).mean(axis=1)
    return float(np.sqrt(0.5 * np.mean(np.diff(means) ** 2)))


def _slope(x: np.ndarray, ms: list[int]) -> float:
    adev = [_allan(x, m) for m in ms]
    return float(np.polyfit(np.log(ms), np.log(adev), 1)[0])


def test_white_noise_std_is_density_times_sqrt_rate_and_allan_slope_is_minus_half() -> None:
    density = 1e-3  # rad/s^2/sqrt(Hz)
    n = 200_000
    _, out = _triad(AngularAccelErrors(noise_density_radps2_rthz=density), n)
    sigma = density * math.sqrt(RATE)
    std = out.measured.std(axis=0)
    np.testing.assert_allclose(std, sigma, rtol=4 / math.sqrt(2 * n))
    assert np.all(np.abs(out.measured.mean(axis=0)) < 4 * sigma / math.sqrt(n))
    slope = _slope(out.measured[:, 0], [10, 30, 100, 300, 1000])
    assert -0.6 < slope < -0.4, slope
    # the Allan deviation of white noise at tau is density / sqrt(tau)
    np.testing.assert_allclose(_allan(out.measured[:, 1], 100), density / math.sqrt(0.1), rtol=0.05)


def test_bias_random_walk_has_allan_slope_plus_half_and_its_density() -> None:
    k = 1e-4  # m/s^3/sqrt(Hz)
    n = 400_000
    _, out = _triad(AccelErrors(bias_random_walk_mps3_rthz=k), n)
    slopes = [_slope(out.measured[:, i], [1000, 3000, 10000, 30000]) for i in range(3)]
    assert all(0.3 < s < 0.7 for s in slopes), slopes
    # increments: the walk steps by k sqrt(dt) per sample
    steps = np.diff(out.measured, axis=0)
    np.testing.assert_allclose(steps.std(axis=0), k * math.sqrt(1 / RATE), rtol=4 / math.sqrt(2 * n))
    # the true bias is what the sensor reads here (no other error)
    np.testing.assert_array_equal(out.bias, out.measured)


def test_gauss_markov_bias_has_its_std_and_correlation_time() -> None:
    std_dph, tau = 10.0, 0.05
    n = 400_000  # 400 s = 8000 correlation times
    _, out = _triad(GyroErrors(bias_gauss_markov_std_dph=std_dph, bias_gauss_markov_tau_s=tau), n)
    sigma = math.radians(std_dph / 3600.0)
    x = out.measured
    # the estimate of the std of a correlated process has relative error about sqrt(tau / T)
    np.testing.assert_allclose(x.std(axis=0), sigma, rtol=4 * math.sqrt(tau / (n / RATE)))
    lag = round(tau * RATE)
    rho = [np.corrcoef(x[:-lag, i], x[lag:, i])[0, 1] for i in range(3)]
    np.testing.assert_allclose(rho, math.exp(-1.0), atol=0.05)


def test_constant_and_turn_on_biases() -> None:
    _, out = _triad(AccelErrors(bias_mg=(1.0, -2.0, 0.5)), 100)
    np.testing.assert_allclose(out.measured, np.tile(np.array([1.0, -2.0, 0.5]) * 1e-3 * G0, (100, 1)))
    draws = np.array(
        [TriadSimulator(GyroErrors(bias_turn_on_std_dph=36.0).to_si(), "g", s, RATE).turn_on_bias for s in range(300)]
    )
    sigma = math.radians(36.0 / 3600.0)
    np.testing.assert_allclose(draws.std(), sigma, rtol=4 / math.sqrt(2 * draws.size))
    # drawn once per run: constant over the run
    _, o = _triad(GyroErrors(bias_turn_on_std_dph=36.0), 50)
    assert np.all(o.measured == o.measured[0]) and np.any(o.measured[0] != 0)


def test_scale_factor_and_misalignment_apply_the_sensitivity_matrix() -> None:
    truth = np.random.default_rng(3).normal(size=(20, 3))
    err = AngularAccelErrors(scale_factor_ppm=(1000.0, -500.0, 0.0), misalignment_mrad=(1.0, 2.0, 3.0, 4.0, 5.0, 6.0))
    sim, out = _triad(err, 20, truth=truth)
    T = np.array([[1.001, 0.001, 0.002], [0.003, 0.9995, 0.004], [0.005, 0.006, 1.0]])
    np.testing.assert_allclose(sim.sensitivity, T, atol=1e-15)
    np.testing.assert_allclose(out.measured, truth @ T.T, atol=1e-15)
    drawn = np.array(
        [TriadSimulator(AccelErrors(misalignment_std_mrad=2.0).to_si(), "a", s, RATE).sensitivity for s in range(200)]
    )
    off = drawn[:, ~np.eye(3, dtype=bool)]
    np.testing.assert_allclose(off.std(), 2e-3, rtol=4 / math.sqrt(2 * off.size))


def test_quantization_and_saturation() -> None:
    truth = np.linspace(-3.0, 3.0, 601)[:, None] * np.ones(3)
    _, out = _triad(AccelErrors(quantization_mps2=0.01, range_mps2=2.0), 601, truth=truth)
    steps = out.measured / 0.01
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    inside = np.abs(truth[:, 0]) <= 2.0
    assert np.all(np.abs(out.measured[inside] - truth[inside]) <= 0.005 + 1e-12)
    np.testing.assert_array_equal(out.saturated, np.abs(truth[:, 0]) > 2.0 + 0.005)
    assert np.abs(out.measured).max() == pytest.approx(2.0)


def test_dropped_samples_fraction() -> None:
    n = 100_000
    _, out = _triad(GyroErrors(drop_probability=0.02), n)
    assert abs(out.dropped.mean() - 0.02) < 4 * math.sqrt(0.02 * 0.98 / n)


def test_streams_are_independent_of_other_errors() -> None:
    """Switching one error on or changing it leaves every other sensor's and error's numbers unchanged."""
    base = SensorErrors(gyro=GyroErrors(noise_density_dps_rthz=0.01), accel=AccelErrors(noise_density_ug_rthz=100.0))
    a = simulate("static", duration_s=1.0, seed=4, errors=base)
    more = replace(base, accel=replace(base.accel, noise_density_ug_rthz=300.0, bias_random_walk_mps3_rthz=1e-3))
    more = replace(more, angular_accel=AngularAccelErrors(noise_density_radps2_rthz=0.1, drop_probability=0.1))
    b = simulate("static", duration_s=1.0, seed=4, errors=more)
    np.testing.assert_array_equal(a.imu.gyro.measured, b.imu.gyro.measured)
    # the accelerometer's white noise is the same draws, scaled
    na = a.imu.accel.measured - a.truth.f_ib_b
    nb = b.imu.accel.measured - b.truth.f_ib_b - b.imu.accel.bias
    np.testing.assert_allclose(nb, 3.0 * na, rtol=1e-9, atol=1e-12)
    c = simulate("static", duration_s=1.0, seed=5, errors=base)
    assert not np.array_equal(a.imu.gyro.measured, c.imu.gyro.measured)


def test_timing_jitter_and_latency() -> None:
    errors = SensorErrors(timing=ImuTiming(jitter_std_us=20.0, latency_us=300.0, latency_jitter_us=50.0))
    r = simulate("car-figure8", duration_s=20.0, seed=2, errors=errors)
    imu = r.imu
    np.testing.assert_array_equal(imu.time_us, np.arange(imu.seq.size) * 1000)
    jitter = imu.time_true - imu.time_sensor
    np.testing.assert_allclose(jitter.std(), 20e-6, rtol=4 / math.sqrt(2 * jitter.size))
    lat = imu.time_transmit - imu.time_sensor
    assert lat.min() >= 300e-6 - 1e-12 and lat.max() <= 350e-6 + 1e-12
    np.testing.assert_allclose(lat.mean(), 325e-6, atol=1e-6)
    # the truth is at the true instants: ideal sensors measure the motion where it really was
    np.testing.assert_allclose(r.truth.time, imu.time_true)


def test_gps_noise_outages_glitches_lever_arm_and_latency() -> None:
    gps = GpsErrors(
        position_noise_ne_m=2.0,
        position_noise_d_m=4.0,
        velocity_noise_mps=0.1,
        latency_ms=80.0,
        outages=((20.0, 5.0),),
        glitches=((40.0, 2.0, 30.0, 0.0, 0.0),),
        lever_arm_b_m=(1.0, 0.0, -0.5),
    )
    r = simulate("car-figure8", duration_s=120.0, seed=8, errors=SensorErrors(gps=gps), gps_rate_hz=10.0)
    g, f = r.gps, r.gps.fixes
    assert g.time_sensor.size == 1200 - 50
    assert not np.any((g.time_sensor >= 20.0) & (g.time_sensor < 25.0))
    np.testing.assert_allclose(g.time_transmit - g.time_sensor, 0.08)
    from alphanav.estimator import earth

    r_m = np.array([earth.radii(x)[0] for x in f.true_lat])
    dn = (f.lat - f.true_lat) * (r_m + f.true_height)
    dd = -(f.height - f.true_height)
    glitch = (g.time_sensor >= 40.0) & (g.time_sensor < 42.0)
    clean = ~glitch
    np.testing.assert_allclose(dn[clean].std(), 2.0, rtol=0.12)
    np.testing.assert_allclose(dd[clean].std(), 4.0, rtol=0.12)
    assert abs(dn[glitch].mean() - 30.0) < 3 * 2.0
    np.testing.assert_allclose((f.v_eb_n - f.true_v_eb_n).std(), 0.1, rtol=0.1)
    # the antenna 1 m ahead and 0.5 m above the IMU
    k = np.searchsorted(r.imu.time_sensor, g.time_sensor)
    C = r.truth.C_nb[k]
    offset_n = np.einsum("kij,j->ki", C, [1.0, 0.0, -0.5])
    true_dn = (f.true_lat - r.truth.lat[k]) * (r_m + r.truth.h[k])
    np.testing.assert_allclose(true_dn, offset_n[:, 0], atol=1e-6)
    np.testing.assert_allclose(f.true_height - r.truth.h[k], -offset_n[:, 2], atol=1e-9)


def test_ideal_grade_measures_the_truth_exactly() -> None:
    r = simulate("drone-race", duration_s=3.0, seed=1, grade="ideal")
    np.testing.assert_array_equal(r.imu.accel.measured, r.truth.f_ib_b)
    np.testing.assert_array_equal(r.imu.gyro.measured, r.truth.omega_ib_b)
    np.testing.assert_array_equal(r.imu.angular_accel.measured, r.truth.alpha_ib_b)
    np.testing.assert_array_equal(r.imu.time_true, r.imu.time_sensor)
    samples = r.samples()
    assert len(samples) == 3 * 3000 + 30
    assert samples == r.samples(ideal=True)


def test_paper_fig14_biases_drive_the_north_channel() -> None:
    r = simulate("paper-fig14", duration_s=1.0, seed=0, scenario_params={"angular_accel_bias_mradps2": 0.5})
    assert r.config.grade == "paper-fig14" and r.config.gps_rate_hz == 0.0
    np.testing.assert_allclose(r.imu.accel.bias[0], [5e-3 * G0, 0, 0])
    np.testing.assert_allclose(r.imu.gyro.bias[0], [0, math.radians(10.0 / 3600.0), 0])
    np.testing.assert_allclose(r.imu.angular_accel.bias[0], [0, 0.5e-3, 0])
    np.testing.assert_allclose(r.imu.accel.measured - r.truth.f_ib_b, r.imu.accel.bias, atol=1e-15)
    np.testing.assert_array_equal(r.truth.euler, 0.0)


def test_chunked_run_equals_one_piece() -> None:
    from alphanav.tools.sim import Simulator

    whole = simulate("vibration", duration_s=7.0, seed=9, grade="consumer")
    sim = Simulator("vibration", duration_s=7.0, seed=9, grade="consumer")
    parts = list(sim.chunks(1.3))
    for name in ("accel", "gyro", "angular_accel"):
        joined = np.concatenate([getattr(p.imu, name).measured for p in parts])
        np.testing.assert_array_equal(joined, getattr(whole.imu, name).measured)
    np.testing.assert_array_equal(np.concatenate([p.gps.fixes.lat for p in parts]), whole.gps.fixes.lat)
    np.testing.assert_array_equal(np.concatenate([p.truth.q_nb for p in parts]), whole.truth.q_nb)


@pytest.mark.parametrize("grade", sorted(GRADES))
def test_presets_run_and_stay_within_the_dbc(grade: str) -> None:
    e = grade_errors(grade)
    assert e.angular_accel.range_radps2 <= 1677.0
    r = simulate("drone-race", duration_s=2.0, seed=3, grade=grade)
    assert np.all(np.isfinite(r.imu.gyro.measured))


def test_error_configuration_is_checked_and_overridable() -> None:
    with pytest.raises(ValueError, match="noise_density_ug_rthz"):
        AccelErrors(noise_density_ug_rthz=-1.0)
    with pytest.raises(ValueError, match="drop_probability"):
        GyroErrors(drop_probability=1.5)
    with pytest.raises(ValueError, match="needs 3 values"):
        GyroErrors(bias_dph=(1.0, 2.0))  # type: ignore[arg-type]
    e = errors_with_overrides(grade_errors("industrial"), {"gyro": {"bias_dph": [1, 2, 3]}, "gps": {"latency_ms": 5}})
    assert e.gyro.bias_dph == (1, 2, 3) and e.gps.latency_ms == 5
    assert e.accel == grade_errors("industrial").accel
    with pytest.raises(ValueError, match=r"\[gyro\] has no field bogus"):
        errors_with_overrides(SensorErrors(), {"gyro": {"bogus": 1}})
    with pytest.raises(ValueError, match="unknown section"):
        errors_with_overrides(SensorErrors(), {"magnetometer": {}})


def test_datasheet_units_convert_to_si() -> None:
    a = AccelErrors(
        bias_mg=(1.0, 0, 0), noise_density_ug_rthz=100.0, bias_gauss_markov_std_mg=2.0, bias_gauss_markov_tau_s=5.0
    ).to_si()
    assert a.bias[0] == pytest.approx(1e-3 * G0) and a.noise_density == pytest.approx(100e-6 * G0)
    assert a.bias_gm_std == pytest.approx(2e-3 * G0) and a.bias_gm_tau_s == 5.0
    g = GyroErrors(
        bias_dph=(3600.0, 0, 0), bias_random_walk_dph_rthr=60.0, noise_density_dps_rthz=1.0, range_dps=180.0
    ).to_si()
    assert g.bias[0] == pytest.approx(math.radians(1.0))
    # 60 deg/h/sqrt(h) = 1 deg/h per sqrt(s) ... = radians(1/3600) rad/s/sqrt(s)
    assert g.bias_random_walk == pytest.approx(math.radians(1.0 / 3600.0))
    assert g.noise_density == pytest.approx(math.radians(1.0)) and g.range == pytest.approx(math.pi)
    w = AngularAccelErrors(bias_mradps2=(5.0, 0, 0), scale_factor_ppm=(100.0, 0, 0), misalignment_std_mrad=2.0).to_si()
    assert w.bias[0] == pytest.approx(5e-3) and w.scale_factor[0] == pytest.approx(1e-4) and w.misalignment_std == 2e-3
    with pytest.raises(ValueError, match="Gauss-Markov"):
        AccelErrors(bias_gauss_markov_std_mg=1.0).to_si()
