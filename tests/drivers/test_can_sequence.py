"""The CAN epoch counter: no epoch mixes frames of two fixes, and no counter stays locked out after an outage.

Reproduces review findings: after a 15 s GPS outage the 8-bit counter stood more than half its range "behind",
106 fixes were refused as out_of_order, and then a fix was built from the latitude and time of the fix before
the outage and the longitude, height and velocity of one after it.
"""

from __future__ import annotations

import math

import can
import pytest

from alphanav.drivers.can import CanConfig, CanDecoder
from alphanav.estimator.samples import GpsFix, Sample
from tests.drivers.can_frames import frame, gps_fix


def _gyro(counter: int, t_us: int) -> list[can.Message]:
    return [
        frame("GYRO_XY", {"Counter": counter % 256, "AngRateX": 0, "AngRateY": 0, "Status": 0}),
        frame("GYRO_Z", {"Counter": counter % 256, "AngRateZ": 0, "TimeStamp": t_us % 2**32}),
    ]


def _outage(policy: str) -> tuple[CanDecoder, list[Sample]]:
    """Fixes 1..10 at 10 Hz; fix 11 only half received; 15 s later fixes 161..280, 1 km east and 100 m up."""
    dec = CanDecoder(CanConfig(source="t", time_policy=policy))
    out: list[Sample] = []
    for k in range(1, 11):
        for m in gps_fix(k, 100_000 * k):
            dec.feed(m, 100.0 + 0.1 * k, out)
    for m in gps_fix(11, 1_100_000)[:2]:  # GPS_TIME and GPS_LAT, then the bus drops frames
        dec.feed(m, 101.1, out)
    for k in range(161, 281):
        for m in gps_fix(k, 100_000 * k, lon_deg=34.81, height=150.0, lat_deg=32.109):
            dec.feed(m, 101.1 + 0.1 * (k - 11), out)
    return dec, out


@pytest.mark.parametrize("policy", ["sensor", "receive"])
def test_no_fix_mixes_frames_from_before_and_after_an_outage(policy: str) -> None:
    dec, out = _outage(policy)
    fixes = [s for s in out if isinstance(s, GpsFix)]
    after = fixes[10:]
    assert len(fixes[:10]) == 10 and all(round(math.degrees(s.lon), 4) == 34.8 for s in fixes[:10])
    for s in after:  # every fix after the outage is one fix: position and time from the same counter
        assert (round(math.degrees(s.lat), 4), round(math.degrees(s.lon), 4), s.height) == (32.109, 34.81, 150.0)
        assert s.time_sensor is not None and s.time_sensor > 16.0
    counts = dec.rejections.snapshot()
    assert counts["incomplete_epoch"] == 1  # fix 11: its two frames counted
    assert counts.get("out_of_order", 0) <= 10  # the counter is taken anew after two fixes "behind" it
    assert len(after) >= 117
    assert dec.health()["groups"]["gps"]["sequence_resyncs"] == 1  # type: ignore[index]


def test_a_pending_epoch_older_than_epoch_timeout_s_is_not_completed_by_frames_with_its_counter() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    out: list[Sample] = []
    for m in gps_fix(11, 1_100_000)[:2]:
        dec.feed(m, 101.1, out)
    for m in gps_fix(11, 26_700_000, lon_deg=34.81)[2:]:  # 256 fixes later the counter is 11 again
        dec.feed(m, 126.7, out)
    assert out == []
    assert dec.rejections.snapshot() == {"incomplete_epoch": 1}  # the two old frames
    assert dec.parts_pending == 3  # the new fix's frames start an epoch of their own
    for m in gps_fix(12, 26_800_000, lon_deg=34.81):
        dec.feed(m, 126.8, out)
    assert [round(math.degrees(s.lon), 4) for s in out if isinstance(s, GpsFix)] == [34.81]
    assert dec.rejections.snapshot() == {"incomplete_epoch": 2}


def test_the_counter_is_taken_anew_after_out_of_order_frames_of_more_than_two_epochs() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    out: list[Sample] = []
    counters = [*range(1, 11), *range(200, 220)]  # the counter steps 190 back (a sensor restart, an outage)
    for k, c in enumerate(counters):
        for m in _gyro(c, 1000 * (k + 1)):
            dec.feed(m, 10.0 + 0.001 * k, out)
    assert dec.rejections.snapshot() == {"out_of_order": 4}  # epochs 200 and 201; 202 restarts the counter
    assert [s.seq for s in out] == [*range(1, 11), *range(11, 29)]  # seq stays increasing across the restart
    assert dec.health()["groups"]["angular_rate"]["sequence_resyncs"] == 1  # type: ignore[index]


def test_a_single_late_frame_is_out_of_order_and_the_counter_stays() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    frames = _gyro(5, 5000) + _gyro(6, 6000) + _gyro(5, 5000)[:1] + _gyro(7, 7000)
    out: list[Sample] = []
    for m in frames:
        dec.feed(m, 10.0, out)
    assert [s.seq for s in out] == [5, 6, 7]
    assert dec.rejections.snapshot() == {"out_of_order": 1}


def test_reset_sequences_flushes_pending_epochs_and_forgets_the_counters() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    out: list[Sample] = []
    for m in _gyro(1, 1000) + _gyro(2, 2000)[:1]:
        dec.feed(m, 10.0, out)
    dec.reset_sequences()  # the bus was reopened: what was pending cannot be completed
    assert dec.rejections.snapshot() == {"incomplete_epoch": 1} and dec.parts_pending == 0
    for m in _gyro(130, 3000):  # more than half the counter's range "behind": no out_of_order lockout
        dec.feed(m, 10.5, out)
    assert [s.seq for s in out] == [1, 3]  # seq goes on from the last epoch begun (2, dropped)
    assert dec.rejections.snapshot() == {"incomplete_epoch": 1}


def test_a_frame_of_the_next_epoch_before_the_last_of_this_one_costs_no_epoch() -> None:
    """A sensor with several transmit mailboxes sends by identifier priority: the next epoch's GYRO_XY (0x104)
    can pass this epoch's GYRO_Z (0x105). Two epochs may be pending, so both complete, in order."""
    dec = CanDecoder(CanConfig(source="t"))
    e1, e2, e3 = _gyro(1, 1000), _gyro(2, 2000), _gyro(3, 3000)
    out: list[Sample] = []
    for m in [e1[0], e2[0], e1[1], e3[0], e2[1], e3[1]]:
        dec.feed(m, 10.0, out)
    assert [s.seq for s in out] == [1, 2, 3]
    assert dec.rejections.snapshot() == {}
    assert (dec.parts_used, dec.parts_pending) == (6, 0)


def test_the_older_pending_epoch_is_rejected_when_the_newer_completes_first() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    e1, e2 = _gyro(1, 1000), _gyro(2, 2000)
    out: list[Sample] = []
    for m in [e1[0], e2[0], e2[1], e1[1]]:  # epoch 2 completes while epoch 1 still lacks GYRO_Z
        dec.feed(m, 10.0, out)
    assert [s.seq for s in out] == [2]  # a sample of epoch 1 now would go back in time
    assert dec.rejections.snapshot() == {"incomplete_epoch": 1, "out_of_order": 1}
    assert dec.rejections.last_detail["incomplete_epoch"] == "angular_rate: counter 1 lacks GYRO_Z"
    assert dec.parts_used + dec.parts_discarded + dec.parts_pending == dec.parts_received == 4


def test_a_third_epoch_rejects_the_oldest_pending_one() -> None:
    dec = CanDecoder(CanConfig(source="t"))
    out: list[Sample] = []
    for m in [_gyro(1, 1000)[0], _gyro(2, 2000)[0], _gyro(3, 3000)[0], *_gyro(4, 4000)]:
        dec.feed(m, 10.0, out)
    assert [s.seq for s in out] == [4]
    assert dec.rejections.snapshot() == {"incomplete_epoch": 3}  # 1 when 3 began, 2 and 3 when 4 completed
    dec.flush()
    assert dec.parts_pending == 0
