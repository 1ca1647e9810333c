"""The CAN sensor-time checks: a bad time stamp is rejected alone, jumps are confirmed, wraps follow receive time.

Each test here reproduces a failure found in review (a single bad stamp shifting a group's ``time`` for good, a
short clock unwrapped one period short after an outage, a saturation ending in a wrong ``time_jump``).
"""

from __future__ import annotations

import can

from alphanav.drivers.can import CanConfig, CanDecoder
from alphanav.estimator.samples import Sample
from tests.drivers.can_frames import frame
from tests.drivers.can_user import rate_frame, user_config


def _gyro(counter: int, t_us: int, status: int = 0) -> list[can.Message]:
    return [
        frame("GYRO_XY", {"Counter": counter % 256, "AngRateX": 0, "AngRateY": 0, "Status": status}),
        frame("GYRO_Z", {"Counter": counter % 256, "AngRateZ": 0, "TimeStamp": t_us % 2**32}),
    ]


def _run(dec: CanDecoder, stamps_us: dict[int, int], *, status: dict[int, int] | None = None) -> list[Sample]:
    """Gyro epochs ``k -> time stamp`` received 1 ms apart (at 100 s + 1 ms k)."""
    out: list[Sample] = []
    for k, t_us in stamps_us.items():
        for m in _gyro(k, t_us, (status or {}).get(k, 0)):
            dec.feed(m, 100.0 + 0.001 * k, out)
    return out


def _true_us(k: int) -> int:
    return 1_000_000 + 1000 * k  # the sensor's clock: 1 s at k = 0, 1 kHz


def test_one_stamp_far_ahead_is_rejected_alone_and_time_stays_on_the_sensor_clock() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    stamps = {k: _true_us(k) for k in range(1, 30)}
    stamps[5] += 1_000_000_000  # one epoch stamped 1000 s ahead
    out = _run(dec, stamps)
    assert dec.rejections.snapshot() == {"time_jump": 1}
    assert [s.seq for s in out] == [k for k in range(1, 30) if k != 5]
    assert [round(s.time, 9) for s in out] == [round(_true_us(k) * 1e-6, 9) for k in range(1, 30) if k != 5]
    assert dec.health()["groups"]["angular_rate"]["clock_resyncs"] == 0  # type: ignore[index]


def test_one_stamp_more_than_half_the_wrap_ahead_is_a_step_back_not_a_wrap() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    stamps = {k: _true_us(k) for k in range(1, 30)}
    stamps[5] = (stamps[5] + 2**31 + 5000) % 2**32  # bit 31 flipped: as far ahead as behind
    out = _run(dec, stamps)
    assert dec.rejections.snapshot() == {"time_backwards": 1}
    assert [round(s.time, 9) for s in out] == [round(_true_us(k) * 1e-6, 9) for k in range(1, 30) if k != 5]


def test_a_clock_set_forward_is_taken_after_time_resync_after_epochs_and_time_stays_continuous() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    stamps = {k: _true_us(k) + (100_000_000 if k >= 10 else 0) for k in range(1, 30)}  # +100 s from k = 10 on
    out = _run(dec, stamps)
    assert dec.rejections.snapshot() == {"time_jump": 8}  # time_resync_after = 8: the 8th takes the new clock
    assert [s.seq for s in out] == list(range(1, 10)) + list(range(18, 30))
    # time continues from the last accepted epoch (k = 9) by the receive time elapsed: 1 ms per epoch
    assert [round(s.time, 9) for s in out] == [round(_true_us(k) * 1e-6, 9) for k in [*range(1, 10), *range(18, 30)]]
    assert out[-1].time_sensor is not None and round(out[-1].time_sensor, 9) == round(_true_us(29) * 1e-6 + 100, 9)
    assert dec.health()["groups"]["angular_rate"]["clock_resyncs"] == 1  # type: ignore[index]


def test_an_outage_on_a_short_clock_is_unwrapped_by_the_receive_time_elapsed() -> None:
    dec = CanDecoder(user_config())  # IMU_RATE: a 12-bit millisecond clock, wraps every 4.096 s
    out: list[Sample] = []
    for k_ms in [*range(0, 1000, 10), *range(6000, 7000, 10)]:  # 1 s, a 5 s outage, 1 s more
        for m in rate_frame(k_ms // 10, k_ms, (0.0, 0.0, 0.0)):
            dec.feed(m, 100.0 + k_ms / 1000, out)
    assert "time_jump" not in dec.rejections.counts and "time_backwards" not in dec.rejections.counts
    assert [round(s.time, 6) for s in out[-3:]] == [6.97, 6.98, 6.99]


def test_epochs_rejected_for_their_values_still_advance_the_time_checks() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    stamps = {k: _true_us(k) for k in range(1, 2000)}
    saturated = dict.fromkeys(range(100, 1900), 0x01)  # 1.8 s of over-range (a flip)
    out = _run(dec, stamps, status=saturated)
    assert dec.rejections.snapshot() == {"bad_status": 1800}
    assert [s.seq for s in out] == [*range(1, 100), *range(1900, 2000)]


def test_epochs_rejected_for_their_values_advance_the_jump_reference_even_without_receive_times() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    out: list[Sample] = []
    for k in range(1, 600):  # a log whose frames all carry one receive time: only the sensor clock moves
        for m in _gyro(k, _true_us(k), 0x01 if 10 <= k < 590 else 0):
            dec.feed(m, 5.0, out)
    assert dec.rejections.snapshot() == {"bad_status": 580}
    assert [s.seq for s in out] == [*range(1, 10), *range(590, 600)]
