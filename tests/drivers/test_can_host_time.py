"""CAN time policy "host": the sensor's clock mapped onto the host receive clock by the shared offset estimator."""

from __future__ import annotations

import can
import pytest

from alphanav.drivers.can import CanConfig, CanDecoder
from alphanav.drivers.clocksync import ClockOffset
from alphanav.estimator.samples import GpsFix, Sample
from tests.drivers.can_frames import gps_fix, imu_epoch


def _decoder(**kwargs: object) -> CanDecoder:
    return CanDecoder(CanConfig(source="t", time_policy="host", **kwargs))  # type: ignore[arg-type]


def _feed(dec: CanDecoder, frames: list[can.Message], t_rx: float) -> list[Sample]:
    out: list[Sample] = []
    for m in frames:
        dec.feed(m, t_rx, out)
    return out


def test_sensor_time_is_moved_onto_the_host_clock_by_the_smallest_latency() -> None:
    dec = _decoder()
    sensor0, host0 = 5.0, 1000.0  # the sensor clock reads 5 s when the host clock reads 1000 s
    latencies_s = [0.004, 0.0012, 0.003, 0.0011, 0.006, 0.002]  # the minimum, 1.1 ms, is the estimate
    out: list[Sample] = []
    for k, lat in enumerate(latencies_s):
        t_us = round((sensor0 + k * 1e-3) * 1e6)
        out += _feed(dec, imu_epoch(k, t_us), t_rx=host0 + k * 1e-3 + lat)
    assert len(out) == 3 * len(latencies_s)
    first = out[0]
    assert first.time_sensor == pytest.approx(5.0)
    assert first.time == pytest.approx(1000.004)  # the first observation is the first estimate (a step)
    last = out[-1]
    # later, smaller minima are slewed in (at most 1 ms per second of sensor time), never stepped back
    times = [s.time for s in out]
    assert times == sorted(times)
    assert last.time - (last.time_sensor + (host0 - sensor0)) <= 0.004
    status = dec.health()["clock"]
    assert status["offset_s"] == pytest.approx(host0 - sensor0 + 0.0011)  # type: ignore[index]
    assert status["method"] == "one_way"  # type: ignore[index]
    assert dec.health()["time_policy"] == "host"


def test_a_large_offset_change_is_stepped_and_the_gps_shares_the_imu_clock_offset() -> None:
    dec = _decoder(sync_window_s=0.05, sync_step_s=0.5)
    out = _feed(dec, imu_epoch(0, 1_000_000), t_rx=50.001)
    # the host clock is stepped by 2 s (a suspend, say) and the old observations leave the window
    out += _feed(dec, imu_epoch(1, 1_001_000), t_rx=52.002)
    out += _feed(dec, imu_epoch(2, 1_002_000), t_rx=52.003)
    assert out[3].time == pytest.approx(1.001 + 51.001)  # 2 s > sync_step_s: applied at once
    # a GPS fix stamped on the sensor's clock, arriving 80 ms late, is timed at its validity on the host clock
    (fix,) = [s for s in _feed(dec, gps_fix(0, 1_002_000), t_rx=52.083) if isinstance(s, GpsFix)]
    assert fix.time == pytest.approx(out[-1].time)
    assert fix.time_receive == 52.083


def test_the_offset_restarts_with_the_sensor_clock() -> None:
    dec = _decoder()
    cfg_resync = dec.config.signals.angular_rate
    assert cfg_resync is not None
    out = []
    for k in range(3):
        out += _feed(dec, imu_epoch(k, 10_000_000 + k * 1000), t_rx=100.0 + k * 1e-3)
    # the sensor reboots: its clock restarts near zero; after time_resync_after epochs the new clock is taken
    k0 = 3
    for k in range(k0, k0 + cfg_resync.time_resync_after + 3):
        out += _feed(dec, imu_epoch(k, (k - k0) * 1000), t_rx=100.0 + k * 1e-3)
    assert dec.rejections.counts["time_backwards"] == 3 * cfg_resync.time_resync_after
    after = out[-1]
    assert after.time == pytest.approx(after.time_receive, abs=1e-9)  # a fresh estimate: no stale offset
    assert [s.time for s in out] == sorted(s.time for s in out)


def test_host_policy_is_checked_in_the_configuration() -> None:
    with pytest.raises(ValueError, match="time_offset_s applies to time_policy 'sensor' only"):
        CanConfig(time_policy="host", time_offset_s=1.0)
    with pytest.raises(ValueError, match="sync_slew"):
        CanConfig(time_policy="host", sync_slew=0.5)
    assert ClockOffset.__module__ == "alphanav.drivers.clocksync"
