"""The shared clock-offset estimator (drivers/clocksync.py): round trips leave the window like one-way ones."""

from __future__ import annotations

import pytest

from alphanav.drivers.clocksync import ClockOffset, WallToMonotonic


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


class _Clocks:
    """A monotonic and a wall clock that advance by scripted steps at each read (s)."""

    def __init__(self, wall_minus_mono: float, holdups: dict[int, float] | None = None) -> None:
        self.mono, self.offset = 100.0, wall_minus_mono
        self.reads = 0
        self._holdups = holdups or {}  # read number -> how long the thread is held up just before it

    def monotonic(self) -> float:
        self.reads += 1
        self.mono += 1e-6 + self._holdups.get(self.reads, 0.0)
        return self.mono

    def wall(self) -> float:
        self.reads += 1
        self.mono += 1e-6 + self._holdups.get(self.reads, 0.0)
        return self.mono + self.offset


# (what happens, wall - monotonic at each call, hold-ups by read number, offsets expected, discarded, steps)
WALL_OFFSET_CASES = [
    ("clean reads: one offset, held", [5.0, 5.0, 5.0], {}, [-5.0, -5.0, -5.0], 0, 0),
    ("a hold-up between the reads of a call: discarded, the next try used", [5.0, 5.0], {5: 0.05}, [-5.0, -5.0], 1, 0),
    ("every try held up: the held offset stays", [5.0, 5.0], {5: 0.05, 8: 0.05, 11: 0.05}, [-5.0, -5.0], 3, 0),
    ("NTP slew below the step: held", [5.0, 5.0004, 5.0008], {}, [-5.0, -5.0, -5.0], 0, 0),
    ("the wall clock set 2 s ahead: one step", [5.0, 7.0, 7.0], {}, [-5.0, -7.0, -7.0], 0, 1),
    ("a first reading held up: provisional, the next clean one replaces it", [5.0, 5.0], {2: 0.05, 5: 0.05, 8: 0.05},
     [-5.025, -5.0], 3, 0),
]  # fmt: skip


@pytest.mark.parametrize(("what", "offsets", "holdups", "expected", "discarded", "steps"), WALL_OFFSET_CASES)
def test_the_wall_clock_offset_ignores_a_thread_held_up_between_the_reads(  # type: ignore[no-untyped-def]
    what, offsets, holdups, expected, discarded, steps
) -> None:
    clocks = _Clocks(offsets[0], holdups)
    reader = WallToMonotonic(monotonic=clocks.monotonic, wall=clocks.wall)
    got = []
    for wall_minus_mono in offsets:
        clocks.offset = wall_minus_mono
        got.append(reader.offset())
    assert got == pytest.approx(expected, abs=1e-5), what
    assert (reader.discarded, reader.steps) == (discarded, steps), what
