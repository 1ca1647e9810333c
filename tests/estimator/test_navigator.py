"""The estimator's front object: refusals, determinism, gating, bias estimation, alignment."""

from __future__ import annotations

import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from helpers import LAT, LON, H, at_rest_inputs, epoch, noisy

from alphanav.estimator import earth
from alphanav.estimator.config import EstimatorConfig, InitConfig, NoiseConfig
from alphanav.estimator.health import Health
from alphanav.estimator.indices import BALPHA
from alphanav.estimator.navigator import Estimator, InitialState
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, SpecificForce
from alphanav.estimator.state import Mode

Q0 = (1.0, 0.0, 0.0, 0.0)


def _at_rest(mode: Mode = Mode.AAINS, **cfg) -> tuple[Estimator, tuple, tuple]:
    f_b, w_b = at_rest_inputs(Q0)
    est = Estimator(
        EstimatorConfig(mode=mode, **cfg),
        initial=InitialState(time=0.0, lat=LAT, lon=LON, height=H, q_nb=Q0, omega_ib_b=w_b),
    )
    return est, f_b, w_b


def _fix(t: float, d_n=(0.0, 0.0, 0.0), std: float = 2.0) -> GpsFix:
    lat, lon, h = earth.displace(LAT, LON, H, np.asarray(d_n, dtype=float))
    return GpsFix(t, lat, lon, h, std, 2 * std, v_eb_n=(0.0, 0.0, 0.0), vel_std=0.1)


def test_refusals_are_counted_and_flagged_never_integrated() -> None:
    est, f_b, w_b = _at_rest()
    zero = (0.0, 0.0, 0.0)
    for s in epoch(0.001, f_b, zero, w_b):
        est.step(s)
    assert est.counters["epochs"] == 1
    assert est.step(SpecificForce(0.0005, f_b)) is None  # older than the last epoch
    assert est.step(SpecificForce(0.001, f_b)) is None  # a second specific force for epoch 0.001
    assert est.step(AngularAcceleration(0.002, (math.nan, 0.0, 0.0))) is None
    est.step(AngularAcceleration(0.5, zero))  # a 0.5 s jump: beyond max_step_s = 0.1
    c = est.counters
    assert c["refused.out_of_order"] == 1
    assert c["refused.duplicate"] == 1
    assert c["refused.not_finite"] == 1
    assert c["refused.time_jump"] == 1
    assert c["epochs"] == 1
    # after the jump the estimator continues from the new time, and the next state says what happened
    state = None
    for s in epoch(0.501, f_b, zero, w_b):
        state = est.step(s) or state
    assert state is not None and state.time == pytest.approx(0.501)
    assert state.health & Health.SAMPLE_REFUSED


def test_a_missing_driving_input_is_held_and_flagged() -> None:
    est, f_b, w_b = _at_rest()
    zero = (0.0, 0.0, 0.0)
    for s in epoch(0.001, f_b, zero, w_b):
        est.step(s)
    est.step(AngularAcceleration(0.002, zero))  # no specific force for 0.002
    state = est.step(AngularAcceleration(0.003, zero))  # the next epoch begins: 0.002 runs with a held f
    assert state is not None and state.time == pytest.approx(0.002)
    assert state.health & Health.INPUT_HELD
    assert est.counters["held_inputs"] == 1


def _run(seed: int, n: int = 3000, gps_every: int = 200, bad_fix_at: int | None = None):
    rng = np.random.default_rng(seed)
    est, f_b, w_b = _at_rest()
    states = []
    for k in range(1, n + 1):
        t = k * 1e-3
        samples = epoch(t, noisy(f_b, 0.01, rng), noisy((0, 0, 0), 0.05, rng), noisy(w_b, 0.003, rng))
        if k % gps_every == 0:
            samples.append(_fix(t, rng.normal(0.0, 2.0, 3)))
        if k == bad_fix_at:  # a position-only fix 50 m north of the truth
            samples.append(replace(_fix(t + 0.0001, (50.0, 0.0, 0.0)), v_eb_n=None, vel_std=None))
        for s in samples:
            out = est.step(s)
            if out is not None:
                states.append(out)
    return est, states


@pytest.mark.slow
def test_same_samples_give_bit_identical_states() -> None:
    _, a = _run(11)
    _, b = _run(11)
    assert a == b
    _, c = _run(12)
    assert a != c


@pytest.mark.slow
def test_a_gps_position_50_m_off_is_rejected_counted_and_changes_nothing() -> None:
    est_ref, ref = _run(5, bad_fix_at=None)
    est_bad, bad = _run(5, bad_fix_at=1500)
    assert est_bad.counters["updates.gps_position.rejected"] == 1
    assert est_ref.counters.get("updates.gps_position.rejected", 0) == 0
    i = next(i for i, s in enumerate(bad) if s.health & Health.GPS_POSITION_REJECTED)
    assert bad[i].test_ratios.gps_position > 1.0
    # every state equals the run without the bad fix, but for the flags and test ratios it raised
    for s_ref, s_bad in zip(ref, bad, strict=True):
        assert replace(s_bad, health=s_ref.health, test_ratios=s_ref.test_ratios) == s_ref


def test_each_aiding_source_keeps_its_status_record() -> None:
    est, states = _run(5, bad_fix_at=1500)
    c = est.counters
    for source in (est.gyro, est.gps_position, est.gps_velocity):
        st = source.status
        assert st.fused == c[f"updates.{st.name}.accepted"], st.name
        assert st.rejected == c.get(f"updates.{st.name}.rejected", 0), st.name
        assert st.innovation is not None and st.innovation.shape == (3,)
        var = st.innovation_variance
        assert var is not None and (var > 0.0).all()
    assert est.gps_position.status.rejected == 1 and est.gps_velocity.status.rejected == 0
    last = states[-1]
    assert last.test_ratios.gyro == est.gyro.status.test_ratio  # a state reports its sources' latest ratios
    # the last fix (t = 3.0 s, after the last state) was fused: its time of last fusion is the estimator time then
    assert est.gps_position.status.time_last_fuse == pytest.approx(3.0, abs=1e-9)
    assert not est.gps_position.status.innovation_rejected


@pytest.mark.slow
def test_aains_estimates_the_angular_accelerometer_bias_at_rest() -> None:
    """Eq. 17-19 and section 5.3: with gyro updates the angular-accelerometer bias is observable."""
    rng = np.random.default_rng(2)
    bias = np.array([4e-3, -2.5e-3, 6e-3])  # rad/s^2
    noise = NoiseConfig(angular_accel_noise_density=5e-4, gyro_noise_density=1e-4, accel_noise_density=2e-4)
    est, f_b, w_b = _at_rest(use_gps=False, noise=noise)
    sd_alpha = noise.angular_accel_noise_density * math.sqrt(1000.0)
    sd_gyro = noise.gyro_noise_density * math.sqrt(1000.0)
    sd_f = noise.accel_noise_density * math.sqrt(1000.0)
    first = last = None
    for k in range(1, 20_001):
        alpha = noisy(bias, sd_alpha, rng)
        for s in epoch(k * 1e-3, noisy(f_b, sd_f, rng), alpha, noisy(w_b, sd_gyro, rng)):
            out = est.step(s)
            if out is not None:
                first = first or out
                last = out
    assert first is not None and last is not None
    sigma = np.array(last.std[BALPHA])
    err = np.array(last.angular_accel_bias_b) - bias
    assert np.all(np.abs(err) < 3 * sigma), (err, sigma)
    assert np.all(sigma < np.array(first.std[BALPHA]) / 20)
    assert np.all(np.abs(err) < 0.1 * np.abs(bias))


def test_static_levelling_finds_roll_and_pitch_and_waits_for_gps() -> None:
    from alphanav.estimator.rotation import euler_to_quat

    q = tuple(euler_to_quat(0.1, -0.2, 0.0).tolist())
    f_b, w_b = at_rest_inputs(q)
    cfg = EstimatorConfig(mode=Mode.AAINS, init=InitConfig(levelling_window_s=0.5, heading_deg=0.0))
    est = Estimator(cfg)
    out = None
    for k in range(1, 1000):
        t = k * 1e-3
        samples = epoch(t, f_b, (0.0, 0.0, 0.0), w_b)
        if k == 700:
            samples.append(_fix(t))
        for s in samples:
            out = est.step(s) or out
        if k < 700:
            assert not est.aligned  # the window is over at 0.5 s, but the position comes from GPS
    assert est.aligned and out is not None
    roll, pitch, _ = out.euler()
    assert roll == pytest.approx(0.1, abs=1e-9)
    assert pitch == pytest.approx(-0.2, abs=1e-9)
    assert out.lat == pytest.approx(LAT, abs=1e-9)
    assert np.allclose(out.omega_ib_b, w_b, atol=1e-12)
    # the solution started at 0.701 s, on that epoch's angular acceleration: its specific force added nothing and
    # was no duplicate (its gyro was a measurement)
    c = est.counters
    assert c["unused.start_epoch"] == 1
    assert "refused.duplicate" not in c


def test_a_second_sample_of_the_start_epoch_is_a_duplicate() -> None:
    f_b, w_b = at_rest_inputs(Q0)
    est = Estimator(EstimatorConfig(mode=Mode.AAINS, use_gps=False, init=InitConfig(levelling_window_s=0.1)))
    states = []
    for k in range(1, 300):
        t = k * 1e-3
        for s in epoch(t, f_b, (0.0, 0.0, 0.0), w_b):
            states.append(est.step(s))
        if est.aligned and "refused.duplicate" not in est.counters:
            est.step(SpecificForce(t, f_b))  # once, in the epoch the solution started at
    c = est.counters
    assert c["unused.start_epoch"] == 1 and c["refused.duplicate"] == 1
    first = next(s for s in states if s is not None)
    assert first.health & Health.SAMPLE_REFUSED  # the duplicate, flagged in the next state


def test_dead_reckoning_is_flagged_after_a_second_without_aiding() -> None:
    est, f_b, w_b = _at_rest()
    zero = (0.0, 0.0, 0.0)
    flags = []
    for k in range(1, 2500):
        t = k * 1e-3
        samples = epoch(t, f_b, zero, w_b)
        if k == 200:
            samples.append(_fix(t))
        for s in samples:
            out = est.step(s)
            if out is not None:
                flags.append((t, bool(out.health & Health.DEAD_RECKONING)))
    first_dr = next(t for t, dr in flags if dr)
    assert first_dr == pytest.approx(1.2, abs=2e-3)  # 1 s after the fix at 0.2 s


def test_unused_inputs_are_counted() -> None:
    est, _f_b, w_b = _at_rest(Mode.AINS)
    est.step(AngularRate(0.001, w_b))
    assert est.counters["unused.angular_rate"] == 1
    est_t, *_ = _at_rest(Mode.TINS)
    est_t.step(AngularAcceleration(0.001, (0.0, 0.0, 0.0)))
    assert est_t.counters["unused.angular_acceleration"] == 1


def test_fixes_queued_during_an_imu_gap_are_refused_as_too_old_after_the_jump() -> None:
    """GPS fixes that arrive while the IMU is silent wait for it; once it jumps across the gap, the fixes older
    than max_gps_delay_s are refused (their delay compensation would span the gap), the recent ones fused."""
    est, f_b, w_b = _at_rest()
    zero = (0.0, 0.0, 0.0)
    for s in epoch(0.001, f_b, zero, w_b):
        est.step(s)
    for t in (0.2, 0.4, 0.6, 0.8, 1.0):  # during a 1 s gap of the IMU
        est.step(_fix(t))
    for k in (1001, 1002):
        for s in epoch(k * 1e-3, f_b, zero, w_b):
            est.step(s)
    c = est.counters
    assert c["refused.time_jump"] == 2  # the epoch at 1.001 s that jumped: its two samples
    assert c["refused.gps_too_old"] == 2  # 0.2 and 0.4: more than 0.5 s before 1.001
    assert c["updates.gps_position.accepted"] == 3


def test_a_gap_longer_than_max_coast_ends_the_solution_and_aligns_again() -> None:
    est, f_b, w_b = _at_rest()
    zero = (0.0, 0.0, 0.0)
    for s in epoch(0.001, f_b, zero, w_b):
        est.step(s)
    for s in epoch(10.0, f_b, zero, w_b):  # 10 s of silence: beyond timing.max_coast_s = 5 s
        est.step(s)
    c = est.counters
    assert c["realigns.long_gaps"] == 1
    assert not est.aligned
    # the remaining samples of an epoch that jumped within the coasting bound are refused with it
    est2, *_ = _at_rest()
    for s in epoch(0.001, f_b, zero, w_b):
        est2.step(s)
    for s in epoch(0.5, f_b, zero, w_b):
        est2.step(s)
    c2 = est2.counters
    assert c2["refused.time_jump"] == 2  # the angular acceleration that jumped, and the specific force with it
    assert "refused.duplicate" not in c2


def test_a_diverged_solution_is_a_numerical_fault() -> None:
    est, f_b, w_b = _at_rest(use_gps=False)
    zero = (0.0, 0.0, 0.0)
    state = None
    # an absurd specific force (a broken sensor within its range) drives the speed past limits.max_speed_mps
    for k in range(1, 2000):
        for s in epoch(k * 1e-3, (f_b[0] + 5e4, f_b[1], f_b[2]), zero, w_b):
            state = est.step(s) or state
        if not est.aligned:
            break
    assert est.counters.get("numerical_faults") == 1
    assert state is not None and state.health & Health.NUMERICAL_FAULT
