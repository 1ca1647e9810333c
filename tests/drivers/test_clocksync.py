"""The shared clock-offset estimator (drivers/clocksync.py): round trips leave the window like one-way ones."""

from __future__ import annotations

import pytest

from alphanav.drivers.clocksync import ClockOffset


def test_a_round_trip_leaves_the_window_and_one_way_observations_take_over() -> None:
    o = ClockOffset(window_s=10.0, slew=1e-3, step_s=0.5)
    o.observe_round_trip(offset_s=100.0, round_trip_s=0.002, host_s=100.0)  # then the answers stop
    drift = 50e-6  # the sender's clock runs 50 ppm slow
    applied = host = sender = 0.0
    for k in range(3600 * 100):  # one-way observations at 100 Hz for an hour, 0.2 ms latency
        host = 100.0 + k * 0.01
        sender = (host - 100.0) * (1 - drift)
        o.observe_one_way(sender, host + 0.0002)
        applied = o.applied(sender)
    assert o.method == "one_way" and o.round_trip_s is None
    assert o.estimate == pytest.approx(host - sender, abs=1e-3)  # the window minimum lags 10 s of drift: 0.5 ms
    assert applied == pytest.approx(host - sender, abs=1e-3)


def test_a_recent_round_trip_is_still_preferred() -> None:
    o = ClockOffset(window_s=10.0, slew=1e-3, step_s=0.5)
    o.observe_round_trip(offset_s=5.001, round_trip_s=0.002, host_s=100.0)
    o.observe_one_way(0.0, 105.0)  # 5 s later, inside the window
    o.observe_one_way(0.0, 109.9)
    assert (o.estimate, o.method) == (5.001, "timesync")
    o.observe_one_way(10.0, 110.5)  # 10.5 s after the round trip: it is gone
    assert (o.method, o.estimate) == ("one_way", 100.5)
