"""Sensor time, receive time and the policy's time; time_boot_ms unwrapping; jumps and restarts; clock offsets
from one-way observations, SYSTEM_TIME and TIMESYNC round trips."""

from __future__ import annotations

import numpy as np
import pytest

from alphanav.drivers.mavlink import AngularAccelConfig, ImuConfig, MavlinkConfig, MavlinkDecoder, TimeConfig
from alphanav.drivers.mavlink.clocksync import ClockOffset
from alphanav.drivers.mavlink.timebase import StreamClock
from tests.drivers.mavlink.mavsend import Sender


def _cfg(**time: object) -> MavlinkConfig:
    return MavlinkConfig(
        imus=(ImuConfig(message="SCALED_IMU", angular_rate=False),),
        angular_accels=(AngularAccelConfig(),),
        gps=(),
        time=TimeConfig(**time),  # type: ignore[arg-type]
    )


# -- stream clocks ------------------------------------------------------------------------------------------


def test_time_boot_ms_is_unwrapped_across_its_wrap() -> None:
    c = StreamClock(tick=1e-3, wraps=True, max_jump_s=1.0, confirm=3)
    assert c.accept(2**32 - 10, 0.0) == pytest.approx((2**32 - 10) * 1e-3)
    assert c.accept(5, 0.015) == pytest.approx((2**32 + 5) * 1e-3)  # 15 ms later, after the wrap
    assert c.resets == 0


def test_a_step_back_is_refused_and_does_not_move_the_stream() -> None:
    c = StreamClock(tick=1e-6, wraps=False, max_jump_s=1.0, confirm=3)
    assert c.accept(1_000_000, 0.0) == 1.0
    assert c.accept(999_000, 0.001) == "time_backwards"
    assert c.accept(1_000_000, 0.001) == "time_backwards"  # not later is not accepted either
    assert c.accept(1_001_000, 0.001) == 1.001


def test_a_single_jump_is_refused_and_a_confirmed_one_is_a_restart() -> None:
    c = StreamClock(tick=1e-6, wraps=False, max_jump_s=1.0, confirm=3)
    assert c.accept(10_000_000, 0.0) == 10.0
    assert c.accept(99_000_000, 0.001) == "time_jump"  # one corrupt-looking stamp far ahead
    assert c.accept(10_002_000, 0.002) == pytest.approx(10.002)  # the stream goes on
    # the sender reboots: its clock restarts near zero, three messages agree
    assert c.accept(1_000, 0.003) == "time_jump"
    assert c.accept(2_000, 0.004) == "time_jump"
    assert c.accept(3_000, 0.005) == pytest.approx(0.003)
    assert c.was_reset and c.resets == 1
    assert c.accept(4_000, 0.006) == pytest.approx(0.004) and not c.was_reset


def test_not_strict_restarts_at_once_but_refuses_a_time_that_is_not_newer() -> None:
    c = StreamClock(tick=1e-6, wraps=False, max_jump_s=1.0, confirm=3)
    c.accept(5_000_000, 0.0)
    assert c.accept(5_000_000, 0.1, strict=False) == "time_backwards"  # the same measurement again
    assert c.accept(4_999_000, 0.1, strict=False) == "time_backwards"
    assert c.accept(90_000_000, 0.2, strict=False) == 90.0  # a jump: restarted at once, not refused
    assert c.was_reset
    assert c.accept(1_000, 0.3, strict=False) == 0.001  # a step back beyond max_jump_s: a reboot
    assert c.was_reset and c.resets == 2


def test_receive_policy_refuses_a_repeated_frame_that_the_sequence_resync_let_through() -> None:
    for policy in ("sensor", "receive"):
        dec = MavlinkDecoder(_cfg(policy=policy))
        frame = Sender().angular_acceleration(1_000_000)
        n = [len(dec.feed(frame, 1.0 + 0.001 * k, final=True)) for k in range(4)]  # one frame, three copies
        assert n == [1, 0, 0, 0], policy
        assert dec.rejected.snapshot() == {"duplicate": 2, "time_backwards": 1}
        assert dec.events["sequence_restart"] == 1


# -- clock offsets ------------------------------------------------------------------------------------------


def test_one_way_offset_is_the_minimum_latency_in_the_window() -> None:
    rng = np.random.default_rng(4)
    o = ClockOffset(window_s=10.0, slew=1e-3, step_s=0.5)
    for k in range(2000):
        t_sender = 0.001 * k
        o.observe_one_way(t_sender, t_sender + 5.0 + 0.002 + float(rng.exponential(0.003)))
    assert o.estimate == pytest.approx(5.002, abs=2e-5)
    assert o.method == "one_way"


def test_round_trips_beat_one_way_and_the_shortest_round_trip_wins() -> None:
    o = ClockOffset(window_s=10.0, slew=1e-3, step_s=0.5)
    o.observe_one_way(0.0, 7.0)
    o.observe_round_trip(offset_s=5.010, round_trip_s=0.040, host_s=1.0)
    o.observe_round_trip(offset_s=5.001, round_trip_s=0.002, host_s=2.0)
    o.observe_round_trip(offset_s=4.990, round_trip_s=0.030, host_s=3.0)
    assert o.estimate == 5.001 and o.method == "timesync" and o.round_trip_s == 0.002


def test_the_applied_offset_steps_first_then_slews() -> None:
    o = ClockOffset(window_s=100.0, slew=1e-3, step_s=0.5)
    o.observe_one_way(0.0, 5.010)
    assert o.applied(0.0) == pytest.approx(5.010)
    o.observe_one_way(1.0, 6.000)  # a better minimum: 5.000
    assert o.applied(1.0) == pytest.approx(5.009)  # 1 ms per second of sender time
    assert o.applied(1.0) == pytest.approx(5.009)  # no sender time passed: no change
    assert o.applied(6.0) == pytest.approx(5.004)
    assert o.applied(20.0) == pytest.approx(5.000)
    o.observe_one_way(21.0, 23.0)  # the sender's clock was set: 2 s, beyond step_s
    assert o.applied(21.0) == pytest.approx(2.0) and o.steps == 1


# -- the policies, end to end through the decoder ----------------------------------------------------------


def test_receive_policy_times_samples_by_arrival() -> None:
    dec = MavlinkDecoder(_cfg(policy="receive"))
    (a,) = dec.feed(Sender().angular_acceleration(3_000_000), 42.5, final=True)
    assert a.time == 42.5 and a.time_receive == 42.5 and a.time_sensor == 3.0


def test_sensor_policy_with_a_fixed_offset() -> None:
    dec = MavlinkDecoder(_cfg(offset_s=0.0))
    s = Sender()
    out = dec.feed(s.angular_acceleration(3_000_000), 42.5, final=True)
    out += dec.feed(s.angular_acceleration(3_001_000), 42.9, final=True)  # late: the time does not care
    assert [a.time for a in out] == [3.0, 3.001]


def test_sensor_policy_maps_sender_time_onto_the_host_clock() -> None:
    rng = np.random.default_rng(9)
    dec = MavlinkDecoder(_cfg())
    s = Sender()
    times = []
    for k in range(3000):  # 30 s at 100 Hz: long enough to slew off the first message's latency
        t_s = 20.0 + 0.01 * k
        latency = 0.0005 + float(rng.exponential(0.002))
        (a,) = dec.feed(s.angular_acceleration(round(t_s * 1e6)), t_s + 100.0 + latency, final=True)
        times.append(a.time - a.time_sensor)
    offsets = np.array(times)
    assert np.all(np.diff([20.0 + 0.01 * k + o for k, o in enumerate(offsets)]) > 0)  # monotonic
    assert offsets[-1] == pytest.approx(100.0005, abs=3e-4)  # converged to the smallest latency
    clock = dec.health()["clocks"]["1/1"]["boot"]
    assert clock["method"] == "one_way" and clock["offset_s"] == pytest.approx(100.0005, abs=1e-4)


def test_boot_ms_streams_are_unwrapped_in_samples() -> None:
    dec = MavlinkDecoder(_cfg(offset_s=0.0))
    s = Sender()
    out = dec.feed(s.scaled_imu("scaled_imu", 2**32 - 1, (0, 0, -1000), (0, 0, 0)), 1.0, final=True)
    out += dec.feed(s.scaled_imu("scaled_imu", 1, (0, 0, -1000), (0, 0, 0)), 1.002, final=True)
    assert [x.time_sensor for x in out] == pytest.approx([(2**32 - 1) * 1e-3, (2**32 + 1) * 1e-3])


@pytest.mark.parametrize(
    ("stamps", "reason"), [((2_000_000, 1_999_000), "time_backwards"), ((2_000_000, 90_000_000), "time_jump")]
)
def test_time_refusals_are_counted(stamps: tuple[int, int], reason: str) -> None:
    dec = MavlinkDecoder(_cfg())
    s = Sender()
    dec.feed(s.angular_acceleration(stamps[0]), 1.0, final=True)
    assert dec.feed(s.angular_acceleration(stamps[1]), 1.001, final=True) == []
    assert dec.rejected.snapshot() == {reason: 1}


def test_a_sender_restart_resets_its_clock_offset() -> None:
    dec = MavlinkDecoder(_cfg())
    s = Sender()
    for k in range(10):
        dec.feed(s.angular_acceleration(500_000_000 + 1000 * k), 10.0 + 0.001 * k, final=True)
    out = []
    for k in range(5):  # rebooted: its time starts again near zero
        out += dec.feed(s.angular_acceleration(200_000 + 1000 * k), 11.0 + 0.001 * k, final=True)
    assert dec.events["clock_restart"] == 1
    assert dec.rejected.snapshot() == {"time_jump": 2}
    assert [round(a.time, 6) for a in out] == [11.002, 11.003, 11.004]  # continuous on the host clock


def test_system_time_relates_unix_and_boot_time() -> None:
    dec = MavlinkDecoder(_cfg())
    s = Sender()
    dec.feed(s.send("system_time", 1_700_000_000_000_000, 60_000), 5.0, final=True)
    clock = dec.health()["clocks"]["1/1"]
    assert clock["unix_minus_boot_s"] == pytest.approx(1_700_000_000 - 60.0)
    assert clock["boot"]["offset_s"] == pytest.approx(5.0 - 60.0)
    assert clock["unix"]["offset_s"] == pytest.approx(5.0 - 1_700_000_000)


def test_unix_stamped_messages_use_the_unix_domain() -> None:
    dec = MavlinkDecoder(_cfg())
    (a,) = dec.feed(Sender().angular_acceleration(1_700_000_000_000_000), 5.0, final=True)
    assert a.time == pytest.approx(5.0)
    clocks = dec.health()["clocks"]["1/1"]
    assert clocks["unix"]["observations"] == 1 and clocks["boot"]["observations"] == 0


def test_timesync_round_trip_to_our_request() -> None:
    dec = MavlinkDecoder(_cfg())
    ts1 = 50_000_000_000  # our request left at host time 50 s
    dec.timesync.sent(ts1)
    # the sender's boot clock is 30 s behind ours; the request takes 2 ms out and 2 ms back
    dec.feed(Sender().send("timesync", int((50.002 - 30.0) * 1e9), ts1), 50.004, final=True)
    clock = dec.health()["clocks"]["1/1"]["boot"]
    assert clock["method"] == "timesync"
    assert clock["offset_s"] == pytest.approx(30.0, abs=1e-9)
    assert clock["round_trip_s"] == pytest.approx(0.004)
    assert dec.events["timesync_round_trip"] == 1


def test_a_timesync_request_of_the_sender_is_a_one_way_observation() -> None:
    dec = MavlinkDecoder(_cfg())
    dec.feed(Sender().send("timesync", 0, 7_000_000_000), 9.5, final=True)
    clock = dec.health()["clocks"]["1/1"]["boot"]
    assert clock["method"] == "one_way" and clock["offset_s"] == pytest.approx(2.5)
    assert dec.events["timesync_request"] == 1


def test_a_slow_timesync_answer_is_not_used() -> None:
    dec = MavlinkDecoder(_cfg())
    dec.timesync.sent(1_000_000_000)
    dec.feed(Sender().send("timesync", 5_000_000_000, 1_000_000_000), 3.0, final=True)
    assert dec.events["timesync_slow"] == 1
    assert dec.health()["clocks"]["1/1"]["boot"]["method"] is None
