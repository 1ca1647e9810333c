"""``alphanav sim --formats dronecan,dronecan-blf``: the simulated IMU and GNSS as DroneCAN nodes in a candump and a
BLF log, which the DroneCAN driver replays into the simulated values (within the messages' float32 and 1e-8 deg / mm
quantization), the same from either file."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from alphanav.drivers.dronecan import DroneCanConfig, open_replay
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, SpecificForce
from alphanav.tools.sim.errors import AngularAccelErrors, GyroErrors, SensorErrors
from alphanav.tools.sim.files import write_run
from alphanav.tools.sim.simulate import Simulator, simulate

ERRORS = SensorErrors(
    gyro=GyroErrors(noise_density_dps_rthz=0.014, drop_probability=0.02, range_dps=1000.0),
    angular_accel=AngularAccelErrors(noise_density_radps2_rthz=0.02, drop_probability=0.02),
)
RUN = {"duration_s": 0.6, "seed": 4, "errors": ERRORS, "rate_hz": 200.0, "gps_rate_hz": 10.0}


def test_dronecan_log_replays_to_the_simulated_values(tmp_path: Path) -> None:
    formats = ["dronecan", "dronecan-blf"]
    paths = write_run(Simulator("drone-race", **RUN), tmp_path, formats=formats, chunk_s=0.25)  # type: ignore[arg-type]
    log, blf = tmp_path / "sim_dronecan.log", tmp_path / "sim_dronecan.blf"
    assert log in paths and blf in paths
    # the simulated nodes' clocks run 1 s ahead of the sensor time (NODE_CLOCK_OFFSET_US)
    cfg = DroneCanConfig(source="sim", time_policy="sensor", time_offset_s=-1.0)
    with open_replay(log, cfg) as replay:
        got = list(replay)
        health = replay.health()
    with open_replay(blf, cfg) as replay:
        from_blf = list(replay)
    # the same samples from the BLF (its receive times are the same frame times, to BLF's nanoseconds)
    assert [dataclasses.replace(s, time_receive=0.0) for s in from_blf] == [
        dataclasses.replace(s, time_receive=0.0) for s in got
    ]
    assert np.allclose([s.time_receive for s in from_blf], [s.time_receive for s in got], rtol=0, atol=1e-5)
    r = simulate("drone-race", **RUN)  # type: ignore[arg-type]
    imu = r.imu
    assert health.rejected_total == 0, health.rejected
    assert health.frames == health.detail["frames_consumed"]
    assert set(health.detail["nodes"]) == {"20", "30"}  # type: ignore[call-overload]
    ok_imu = ~(imu.gyro.dropped | imu.gyro.saturated | imu.accel.dropped | imu.accel.saturated)
    ok_alpha = ~(imu.angular_accel.dropped | imu.angular_accel.saturated)
    assert (~ok_imu).any() and (~ok_alpha).any()  # the drops are there, and left out
    rates = [s for s in got if isinstance(s, AngularRate)]
    forces = [s for s in got if isinstance(s, SpecificForce)]
    alphas = [s for s in got if isinstance(s, AngularAcceleration)]
    fixes = [s for s in got if isinstance(s, GpsFix)]
    assert len(rates) == len(forces) == int(ok_imu.sum()) and len(alphas) == int(ok_alpha.sum())
    np.testing.assert_allclose([s.omega_ib_b for s in rates], imu.gyro.measured[ok_imu], rtol=2e-7, atol=1e-12)
    np.testing.assert_allclose([s.f_ib_b for s in forces], imu.accel.measured[ok_imu], rtol=2e-7, atol=1e-12)
    np.testing.assert_allclose([s.alpha_ib_b for s in alphas], imu.angular_accel.measured[ok_alpha], rtol=1e-7)
    np.testing.assert_allclose([s.time for s in rates], imu.time_us[ok_imu] * 1e-6, rtol=0, atol=1e-9)
    fx = r.gps.fixes
    assert len(fixes) == r.gps.time_us.size == 6
    np.testing.assert_allclose([s.lat for s in fixes], fx.lat, rtol=0, atol=np.radians(0.5e-8) + 1e-15)
    np.testing.assert_allclose([s.height for s in fixes], fx.height, rtol=0, atol=0.5e-3 + 1e-9)
    np.testing.assert_allclose([s.v_eb_n for s in fixes], fx.v_eb_n, rtol=1e-7)
    assert all(s.pos_std_ne == pytest.approx(fx.pos_std_ne, rel=1e-3) for s in fixes)  # float16 variances
