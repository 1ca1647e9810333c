"""The CAN decoder on alphanav.dbc: samples from epochs, and one test per rejection reason producing exactly it."""

from __future__ import annotations

import math
from dataclasses import replace

import can
import pytest

from alphanav.drivers.can import ALPHANAV_SIGNALS, REASONS, CanConfig, CanDecoder, SignalMap
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.can_frames import DB, frame, gps_fix, imu_epoch
from tests.drivers.can_user import acc_frame, user_decoder


def _decoder(**kwargs: object) -> CanDecoder:
    return CanDecoder(CanConfig(source="t", **kwargs))  # type: ignore[arg-type]


def _feed(dec: CanDecoder, frames: list[can.Message], t_rx: float = 10.0) -> list[Sample]:
    out: list[Sample] = []
    for m in frames:
        dec.feed(m, t_rx, out)
    return out


def _half(name: str, counter: int, time_us: int = 0, **kw: object) -> can.Message:
    """One frame of a triad (XY with status 0, or Z with the time stamp), values zero unless given."""
    msg = DB.get_message_by_name(name)
    values: dict[str, float] = {s.name: 0 for s in msg.signals}
    values.update({"Counter": counter, **kw})  # type: ignore[dict-item]
    if "TimeStamp" in values:
        values["TimeStamp"] = time_us
    return frame(name, values)


def _gyro(counter: int, time_us: int = 0, status: int = 0) -> list[can.Message]:
    return [_half("GYRO_XY", counter, Status=status), _half("GYRO_Z", counter, time_us)]


def _only(dec: CanDecoder) -> dict[str, int]:
    return dec.rejections.snapshot()


# -- samples ---------------------------------------------------------------------------------------------------


def test_one_epoch_gives_three_triads_with_cantools_values_and_times() -> None:
    dec = _decoder()
    frames = imu_epoch(7, 123_456, alpha=(10.5, -0.3, 999.9), f=(0.1, -9.81, 150.0), omega=(-35.0, 0.001, 2.5))
    out = _feed(dec, frames, t_rx=42.0)
    assert [type(s) for s in out] == [AngularAcceleration, SpecificForce, AngularRate]
    decoded = [DB.decode_message(m.arbitration_id, m.data) for m in frames]
    a, f, w = out
    assert a.alpha_ib_b == (decoded[0]["AngAccelX"], decoded[0]["AngAccelY"], decoded[1]["AngAccelZ"])
    assert f.f_ib_b == (decoded[2]["SpecForceX"], decoded[2]["SpecForceY"], decoded[3]["SpecForceZ"])
    assert w.omega_ib_b == (decoded[4]["AngRateX"], decoded[4]["AngRateY"], decoded[5]["AngRateZ"])
    assert abs(w.omega_ib_b[1] - 0.001) <= 2.5e-6  # within half a resolution step of 5e-6 rad/s
    for s in out:
        assert (s.time, s.time_sensor, s.time_receive, s.source, s.seq) == (0.123456, 0.123456, 42.0, "t", 7)
    assert _only(dec) == {}
    assert dec.parts_used == 6


def test_time_policies_sensor_with_offset_and_receive() -> None:
    (s,) = _feed(_decoder(time_offset_s=100.0), _gyro(1, 2_000_000), t_rx=5.0)
    assert (s.time, s.time_sensor, s.time_receive) == (102.0, 2.0, 5.0)
    (s,) = _feed(_decoder(time_policy="receive"), _gyro(1, 2_000_000), t_rx=5.0)
    assert (s.time, s.time_sensor, s.time_receive) == (5.0, 2.0, 5.0)


def test_counter_and_clock_wrap_into_monotonic_seq_and_time() -> None:
    dec = _decoder()
    out = _feed(dec, _gyro(255, 2**32 - 500) + _gyro(0, 500) + _gyro(1, 1500))
    assert [s.seq for s in out] == [255, 256, 257]
    assert [round(s.time_sensor, 9) for s in out] == [
        round((2**32 - 500) * 1e-6, 9),
        round((2**32 + 500) * 1e-6, 9),
        round((2**32 + 1500) * 1e-6, 9),
    ]
    assert _only(dec) == {}


def test_gps_fix_in_radians_with_accuracies_and_velocity_only_when_valid() -> None:
    assert ALPHANAV_SIGNALS.gps is not None
    gps_only = SignalMap(gps=replace(ALPHANAV_SIGNALS.gps, lever_arm_b=(0.5, 0.0, -0.2)))
    dec = CanDecoder(CanConfig(source="t", signals=gps_only))
    out = _feed(dec, gps_fix(3, 1_000_000, lat_deg=-33.5, lon_deg=151.25, height=12.5, hacc=0.8, vacc=1.6, sacc=0.1))
    out += _feed(dec, gps_fix(4, 1_100_000, vel_valid=0, fix_type=6, num_sats=20))
    assert len(out) == 2
    g, h = out
    assert isinstance(g, GpsFix) and isinstance(h, GpsFix)
    assert g.lat == math.radians(DB.decode_message(0x121, gps_fix(3, 0, lat_deg=-33.5)[1].data)["Latitude"])
    assert abs(g.lat - math.radians(-33.5)) < 1e-9 and abs(g.lon - math.radians(151.25)) < 1e-9
    assert (g.height, g.pos_std_ne, g.pos_std_d, g.vel_std) == (12.5, 0.8, 1.6, 0.1)
    assert g.v_eb_n == (1.0, -2.0, 0.1)
    assert (g.fix_type, g.num_sats, g.lever_arm_b, g.seq, g.time_sensor) == (3, 12, (0.5, 0.0, -0.2), 3, 1.0)
    assert (h.v_eb_n, h.vel_std, h.fix_type, h.num_sats) == (None, None, 6, 20)


def test_frame_order_within_an_epoch_does_not_matter() -> None:
    dec = _decoder()
    frames = imu_epoch(1, 1000)
    out = _feed(dec, frames[::-1])
    assert sorted(type(s).__name__ for s in out) == ["AngularAcceleration", "AngularRate", "SpecificForce"]
    assert _only(dec) == {}


# -- one test per rejection reason ------------------------------------------------------------------------------


def test_error_frame_is_counted_and_decoded_into_bus_health() -> None:
    dec = CanDecoder(CanConfig(source="t"), decode_error_frames=True)
    passive = can.Message(is_error_frame=True, arbitration_id=0x204, data=bytes([0, 0x10, 0, 0, 0, 0, 12, 130]))
    _feed(dec, [passive])
    assert _only(dec) == {"error_frame": 1}
    bus = dec.health()["bus_errors"]
    assert bus["state"] == "error_passive"  # type: ignore[index]
    assert (bus["tx_errors"], bus["rx_errors"]) == (12, 130)  # type: ignore[index]
    _feed(dec, [can.Message(is_error_frame=True, arbitration_id=0x040, data=bytes(8))])
    assert dec.bus_errors.state == "bus_off" and dec.bus_errors.bus_off_events == 1
    _feed(dec, [can.Message(is_error_frame=True, arbitration_id=0x100, data=bytes(8))])
    assert dec.bus_errors.state == "error_active"  # restarted
    assert dec.bus_errors.snapshot()["classes"] == {"bus_off": 1, "controller": 1, "error_counters": 1, "restarted": 1}


def test_error_frame_of_another_interface_is_only_counted() -> None:
    dec = _decoder()
    _feed(dec, [can.Message(is_error_frame=True, arbitration_id=0x040, data=bytes(8))])
    assert _only(dec) == {"error_frame": 1}
    assert dec.bus_errors.state == "error_active"  # not read as SocketCAN's layout


def test_remote_frame() -> None:
    dec = _decoder()
    _feed(dec, [can.Message(arbitration_id=0x104, is_extended_id=False, is_remote_frame=True, dlc=8)])
    assert _only(dec) == {"remote_frame": 1}


def test_unknown_id() -> None:
    dec = _decoder()
    _feed(dec, [can.Message(arbitration_id=0x7FF, is_extended_id=False, data=bytes(8))])
    assert _only(dec) == {"unknown_id": 1}


def test_id_type_mismatch() -> None:
    dec = _decoder()
    _feed(dec, [can.Message(arbitration_id=0x104, is_extended_id=True, data=_gyro(1)[0].data)])
    assert _only(dec) == {"id_type_mismatch": 1}


def test_fd_mismatch() -> None:
    dec = _decoder()
    m = _gyro(1)[0]
    _feed(dec, [can.Message(arbitration_id=m.arbitration_id, is_extended_id=False, is_fd=True, data=m.data)])
    assert _only(dec) == {"fd_mismatch": 1}


@pytest.mark.parametrize("length", [0, 7, 9])
def test_bad_length(length: int) -> None:
    dec = _decoder()
    _feed(dec, [can.Message(arbitration_id=0x104, is_extended_id=False, data=bytes(length))])
    assert _only(dec) == {"bad_length": 1}
    assert dec.rejections.last_detail["bad_length"] == f"GYRO_XY: {length} bytes, expected 8"


def test_out_of_range_rejects_the_whole_epoch_once() -> None:
    dec = _decoder()
    frames = gps_fix(1, 1000)
    frames[1] = can.Message(
        arbitration_id=0x121,
        is_extended_id=False,
        data=DB.encode_message("GPS_LAT", {"Counter": 1, "Latitude": 95.0, "HorizAcc": 1.0}, strict=False),
    )
    assert _feed(dec, frames) == []
    assert _only(dec) == {"out_of_range": 1}
    assert dec.rejections.last_detail["out_of_range"].startswith("GPS_LAT: Latitude = 95")
    assert dec.parts_discarded == 5


def test_not_finite() -> None:
    dec = user_decoder()  # the float signals of a user's DBC
    assert _feed(dec, acc_frame(1, 10, (1.0, float("nan"), 2.0))) == []
    assert _only(dec) == {"not_finite": 1}


def test_bad_status() -> None:
    dec = _decoder()
    assert _feed(dec, _gyro(1, 1000, status=0x02)) == []
    assert _only(dec) == {"bad_status": 1}
    assert dec.rejections.last_detail["bad_status"] == "GYRO_XY: status 0x02"


def test_duplicate_within_an_epoch_and_after_it() -> None:
    dec = _decoder()
    xy, z = _gyro(1, 1000)
    out = _feed(dec, [xy, xy, z])
    assert len(out) == 1 and _only(dec) == {"duplicate": 1}
    _feed(dec, [z])
    assert _only(dec) == {"duplicate": 2}


def test_out_of_order() -> None:
    dec = _decoder()
    out = _feed(dec, _gyro(5, 5000) + _gyro(6, 6000) + _gyro(5, 5000)[:1])
    assert len(out) == 2
    assert _only(dec) == {"out_of_order": 1}


def test_sequence_gap_counts_lost_epochs_and_keeps_the_data() -> None:
    dec = _decoder()
    out = _feed(dec, _gyro(250, 0) + _gyro(3, 9000))  # 251..255, 0, 1, 2 lost: 8 epochs
    assert [s.seq for s in out] == [250, 259]
    assert _only(dec) == {"sequence_gap": 1}
    assert dec.health()["groups"]["angular_rate"]["lost_epochs"] == 8  # type: ignore[index]
    assert dec.health()["rejected"] == 0  # a gap discards nothing


def test_incomplete_epoch_when_the_next_begins_and_at_flush() -> None:
    dec = _decoder()
    out = _feed(dec, [_gyro(1, 1000)[0], *_gyro(2, 2000), _gyro(3, 3000)[1]])
    assert [s.seq for s in out] == [2]
    assert _only(dec) == {"incomplete_epoch": 1}
    assert dec.parts_pending == 1
    dec.flush()
    assert _only(dec) == {"incomplete_epoch": 2}
    assert dec.parts_pending == 0
    assert dec.rejections.last_detail["incomplete_epoch"] == "angular_rate: counter 3 lacks GYRO_XY"


def test_time_backwards_and_not_advancing() -> None:
    dec = _decoder()
    out = _feed(dec, _gyro(1, 5000) + _gyro(2, 4000) + _gyro(3, 5000) + _gyro(4, 6000))
    assert [s.seq for s in out] == [1, 4]
    assert _only(dec) == {"time_backwards": 2}


def test_clock_restart_is_resynchronized_after_repeated_backwards_epochs() -> None:
    dec = _decoder()
    frames = _gyro(1, 900_000_000)
    for k in range(2, 12):  # the sensor restarted: its clock is near zero again
        frames += _gyro(k, 1000 * k)
    out: list[Sample] = []
    for k, m in enumerate(frames):  # one epoch per 1 ms of receive time
        dec.feed(m, 50.0 + 0.001 * (k // 2), out)
    assert _only(dec) == {"time_backwards": 8}  # time_resync_after = 8: then the new clock is taken
    assert [s.seq for s in out] == [1, 10, 11]
    # time_sensor follows the new clock; time stays continuous: the resync epoch (sensor 9 ms) came 8 ms after
    # the last accepted one (sensor 900 s), so it maps to 900.008 s
    assert [s.time_sensor for s in out] == [900.0, 0.010, 0.011]
    assert [round(s.time, 9) for s in out] == [900.0, 900.009, 900.010]
    assert dec.health()["groups"]["angular_rate"]["clock_resyncs"] == 1  # type: ignore[index]


def test_time_jump_rejects_the_epoch_and_keeps_the_reference() -> None:
    dec = _decoder()
    out = _feed(dec, _gyro(1, 1000) + _gyro(2, 2_001_000) + _gyro(3, 2000))  # 2 s ahead, received at once
    assert [s.seq for s in out] == [1, 3]  # the next epoch is checked against epoch 1, not the jump
    assert _only(dec) == {"time_jump": 1}


def test_no_fix() -> None:
    dec = _decoder()
    assert _feed(dec, gps_fix(1, 1000, fix_type=2)) == []
    assert _only(dec) == {"no_fix": 1}


@pytest.mark.parametrize("field", ["hacc", "vacc", "sacc"])
def test_bad_accuracy(field: str) -> None:
    dec = _decoder()
    assert _feed(dec, gps_fix(1, 1000, **{field: 0.0})) == []  # type: ignore[arg-type]
    assert _only(dec) == {"bad_accuracy": 1}


def test_internal_error_is_counted_not_raised() -> None:
    dec = _decoder()
    broken = _gyro(1)[0]
    broken.data = None  # type: ignore[assignment]  # not a frame any interface delivers
    _feed(dec, [broken])
    assert _only(dec) == {"internal_error": 1}


def test_every_reason_has_its_test() -> None:
    tests = [name for name in globals() if name.startswith("test_")]
    assert [r for r in REASONS if not any(r in t for t in tests)] == []


def test_accounting_received_equals_used_plus_discarded_plus_pending() -> None:
    dec = _decoder()
    frames = imu_epoch(1, 1000) + imu_epoch(2, 2000)[:3] + imu_epoch(3, 3000) + gps_fix(1, 1000)[:2]
    _feed(dec, frames)
    assert dec.parts_received == len(frames)
    # epoch 2 lacks its gyro (a gap) and ACCEL_Z (ACCEL_XY discarded); the GPS fix is pending
    assert (dec.parts_used, dec.parts_discarded, dec.parts_pending) == (14, 1, 2)
    assert dec.parts_used + dec.parts_discarded + dec.parts_pending == dec.parts_received


def test_an_internal_error_while_building_a_sample_counts_the_epochs_parts_as_discarded(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    dec = _decoder()
    gyro = next(a for a in dec.assemblers if a.kind == "angular_rate")

    def broken_build(*args: object) -> None:  # stands for a bug in the sample construction
        raise ZeroDivisionError("injected")

    monkeypatch.setattr(gyro, "_build", broken_build)
    frames = imu_epoch(1, 1000) + imu_epoch(2, 2000)[:1]
    _feed(dec, frames)
    assert _only(dec) == {"internal_error": 1}
    # the gyro epoch had left the pending slot when the build failed: both its frames are counted discarded
    assert (dec.parts_received, dec.parts_used, dec.parts_discarded, dec.parts_pending) == (7, 4, 2, 1)
