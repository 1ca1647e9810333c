"""The simulator's accelerometer array on the wire (issue 15): CAN frames (alphanav.dbc's ACCEL_ARRAY_*) and MAVLink
ACCEL_ARRAY packets decode, through the drivers, to the values the array simulator drew (to the wire's resolution)."""

from __future__ import annotations

import numpy as np

from alphanav.drivers.can import CanConfig, CanDecoder, SignalMap
from alphanav.drivers.mavlink import AccelArrayConfig, MavlinkConfig, MavlinkDecoder
from alphanav.estimator.accel_array import AccelArray, cube_6, paper_12
from alphanav.estimator.samples import AccelArraySample, GpsFix
from alphanav.tools.sim import simulate
from alphanav.tools.sim.accel_array import ArraySimulator, ideal_measurements
from alphanav.tools.sim.can_out import CanEncoder
from alphanav.tools.sim.mavlink_out import MavlinkEncoder


def _truth_and_sim(geometry, seed: int = 5):  # type: ignore[no-untyped-def]
    res = simulate("drone-race", duration_s=0.3, seed=seed, grade="industrial", rate_hz=1000.0)
    arr = AccelArray(geometry)
    model = res.config.errors.accel.to_si()
    expected, _ = ArraySimulator(arr, model, seed, 1000.0).step(ideal_measurements(res, arr))
    return res, arr, model, expected


def test_can_frames_of_the_array_decode_to_the_simulated_values() -> None:
    res, arr, model, expected = _truth_and_sim(cube_6(0.1))
    enc = CanEncoder(array=ArraySimulator(arr, model, 5, 1000.0), include_triads=False, include_gps=False)
    dec = CanDecoder(CanConfig(source="sim", signals=SignalMap(gps=None), array_channels=6))
    out: list = []
    for t in sorted(enc.encode(res), key=lambda t: t.key()):
        dec.feed(t.item, t.time_s, out)
    arrays = [s for s in out if isinstance(s, AccelArraySample)]
    assert len(arrays) == 300 and dec.rejections.snapshot() == {}
    assert np.max(np.abs(np.array([s.f_k for s in arrays]) - expected)) <= 1e-5 + 1e-12  # half of 2e-5 m/s^2
    assert [s.time_sensor for s in arrays] == [round(t * 1e6) * 1e-6 for t in res.imu.time_sensor.tolist()]


def test_mavlink_accel_array_packets_decode_to_the_simulated_values() -> None:
    res, arr, model, expected = _truth_and_sim(paper_12(1.0))
    enc = MavlinkEncoder(array=ArraySimulator(arr, model, 5, 1000.0))
    cfg = MavlinkConfig(imus=(), angular_accels=(), accel_arrays=(AccelArrayConfig(channels=12),))
    dec = MavlinkDecoder(cfg)
    out: list = []
    for t in sorted(enc.encode(res), key=lambda t: t.key()):
        out += dec.feed(t.item, 100.0 + t.time_s, final=True)
    arrays = [s for s in out if isinstance(s, AccelArraySample)]
    assert len(arrays) == 300 and dec.rejected.snapshot() == {}
    assert any(isinstance(s, GpsFix) for s in out)
    assert np.array_equal(np.array([s.f_k for s in arrays]), expected.astype(np.float32).astype(np.float64))
