"""The Gaussian-sum yaw estimator: heading from GPS velocity in motion, whatever the start, blind without motion.

The runs feed the bank from the simulator's sensor outputs (not the truth) of a run started mid-manoeuvre, the bank
stepped at 100 Hz with the mean rate and specific force of each step, and every GPS velocity fused once the bank
has reached the fix's time (as the estimator does).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from alphanav.estimator.yaw_gsf import YawGsf, YawGsfConfig
from alphanav.tools.sim import simulate

RATE_HZ = 200.0  # a cheap IMU rate: the bank runs at 100 Hz anyway


def _yaw(q: np.ndarray) -> float:
    w, x, y, z = q.tolist()
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def _wrap_deg(a: float) -> float:
    return math.degrees((a + math.pi) % (2.0 * math.pi) - math.pi)


def _run(scenario: str, grade: str, t0: float, duration: float, **params: float) -> tuple[YawGsf, list[tuple]]:
    r = simulate(scenario, duration_s=t0 + duration, seed=3, grade=grade, rate_hz=RATE_HZ, scenario_params=params)
    imu, gps, truth = r.imu, r.gps, r.truth
    t = imu.time_sensor
    gt, gv, vstd = gps.time_sensor, gps.fixes.v_eb_n, gps.fixes.vel_std
    gsf = YawGsf()
    i0 = int(np.searchsorted(t, t0))
    j = int(np.searchsorted(gt, t0))
    sw, sf, sdt = np.zeros(3), np.zeros(3), 0.0
    trace = []
    every = round(RATE_HZ / 100.0)
    for k in range(i0 + 1, t.size):
        dt = float(t[k] - t[k - 1])
        sw += imu.gyro.measured[k] * dt
        sf += imu.accel.measured[k] * dt
        sdt += dt
        fixes_due = j < gt.size and gt[j] <= t[k]
        if sdt > 0.0 and ((k - i0) % every == 0 or fixes_due):
            gsf.predict(sw / sdt, sf / sdt, sdt)
            sw, sf, sdt = np.zeros(3), np.zeros(3), 0.0
        while j < gt.size and gt[j] <= t[k]:
            gsf.fuse_velocity(float(gt[j]), tuple(gv[j].tolist()), vstd, delay_s=float(t[k] - gt[j]))
            j += 1
        trace.append((float(t[k] - t0), _wrap_deg(gsf.yaw - _yaw(truth.q_nb[k])), gsf.converged))
    return gsf, trace


def _first_converged_for_good(trace: list[tuple], tol_deg: float) -> float | None:
    """The time from which the bank stays converged with its yaw within ``tol_deg`` of the truth."""
    t_good = None
    for t, err, conv in trace:
        if conv and abs(err) < tol_deg:
            t_good = t if t_good is None else t_good
        else:
            t_good = None
    return t_good


@pytest.mark.parametrize("heading_deg", [0.0, 135.0, 250.0])
def test_car_started_mid_figure_eight_finds_its_heading(heading_deg: float) -> None:
    gsf, trace = _run("car-figure8", "industrial", 20.0, 30.0, heading_deg=heading_deg)
    t_good = _first_converged_for_good(trace, 6.0)
    assert t_good is not None and t_good < 20.0, trace[::500]
    errs = [abs(e) for t, e, _ in trace if t >= 20.0]
    assert max(errs) < 6.0 and float(np.median(errs)) < 4.0
    assert gsf.yaw_std < math.radians(10.0)


def test_racing_drone_with_flips_finds_its_heading() -> None:
    gsf, trace = _run("drone-race", "consumer", 5.0, 25.0)
    errs = [abs(e) for t, e, c in trace if t >= 15.0 and c]
    # the bank may collapse at a flip and start again (counted): most of the last 10 s it is converged, and near
    # enough for a reset that the estimator's own filter then refines (measured: 79 %, median 5.9 deg, 95th
    # percentile 18 deg; its AHRS tilt is 5-10 deg off in the 3 g banked turns, which limits it)
    assert len(errs) > 0.7 * sum(1 for t, _, _ in trace if t >= 15.0)
    assert float(np.median(errs)) < 8.0 and float(np.percentile(errs, 95)) < 25.0
    assert gsf.resets > 0


def test_without_acceleration_the_yaw_stays_unknown() -> None:
    # a vehicle at constant velocity: the specific force is gravity alone whatever the yaw, so no model can do
    # better than another and the composite variance stays that of yaws spread over the circle
    gsf = YawGsf()
    f = (0.0, 0.0, -9.80665)
    for k in range(3000):  # 30 s at 100 Hz, GPS at 10 Hz
        gsf.predict((0.0, 0.0, 0.0), f, 0.01)
        if k % 10 == 0:
            gsf.fuse_velocity(k * 0.01, (10.0, 0.0, 0.0), 0.1)
    assert not gsf.converged
    assert gsf.yaw_std > math.radians(60.0)
    np.testing.assert_allclose(gsf.weights, 1.0 / gsf.config.n_models, rtol=1e-6)


def test_inconsistent_velocities_collapse_the_bank_and_it_starts_again() -> None:
    gsf = YawGsf()
    f = (0.0, 0.0, -9.80665)
    for k in range(400):
        gsf.predict((0.0, 0.0, 0.0), f, 0.01)
        if k % 10 == 0:
            v = (10.0 if (k // 10) % 2 else -10.0, 0.0, 0.0)  # +-10 m/s in 0.1 s: no model can follow
            gsf.fuse_velocity(k * 0.01, v, 0.05)
    assert gsf.resets > 0
    assert np.isfinite(gsf.X).all() and np.isfinite(gsf.C_nb).all()
    assert not gsf.converged


def test_the_bank_needs_two_models() -> None:
    with pytest.raises(ValueError, match="n_models"):
        YawGsfConfig(n_models=1)
