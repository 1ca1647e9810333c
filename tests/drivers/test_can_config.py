"""Signal maps: checked against the DBC at start-up with clear errors; a user's DBC works through the map alone."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from alphanav.drivers.can import ALPHANAV_SIGNALS, CanConfig, CanDecoder, GpsMap, SignalMap, SignalRef, TriadMap
from alphanav.drivers.can.config import BusConfig
from alphanav.estimator.samples import AngularAcceleration, AngularRate, Sample, SpecificForce
from tests.drivers.can_user import (
    DEG,
    USER_DB,
    acc_frame,
    alpha_frame,
    rate_frame,
    user_config,
    user_decoder,
)

GYRO = ALPHANAV_SIGNALS.angular_rate
assert GYRO is not None


def _bind_error(signals: SignalMap, **kw: object) -> str:
    with pytest.raises(ValueError) as info:
        CanDecoder(CanConfig(signals=signals, **kw))  # type: ignore[arg-type]
    return str(info.value)


def test_unknown_message_and_signal_are_named_with_their_field_and_a_suggestion() -> None:
    bad = replace(
        GYRO,
        x=SignalRef(message="GYRO_YX", signal="AngRateX"),
        y=SignalRef(message="GYRO_XY", signal="AngRateQ"),
    )
    text = _bind_error(SignalMap(angular_rate=bad))
    assert "signals.angular_rate.x: unknown message 'GYRO_YX' (did you mean GYRO_XY" in text
    assert "signals.angular_rate.y: message GYRO_XY has no signal 'AngRateQ' (did you mean AngRateY" in text


def test_a_unit_of_the_wrong_dimension_is_refused() -> None:
    bad = replace(GYRO, z=SignalRef(message="ACCEL_Z", signal="SpecForceZ"))
    text = _bind_error(SignalMap(angular_rate=bad))
    assert "signals.angular_rate.z: unit 'm/s^2' is a unit of acceleration" in text


def test_an_unknown_unit_asks_for_one_in_the_map() -> None:
    bad = replace(GYRO, z=SignalRef(message="GYRO_Z", signal="AngRateZ", unit="furlong/fortnight"))
    assert "unknown unit 'furlong/fortnight'" in _bind_error(SignalMap(angular_rate=bad))


def test_counter_time_and_status_must_be_raw_integers_present_in_every_message() -> None:
    bad = replace(GYRO, counter_signal="Status", time_signal="AngRateZ", status_signal="AngRateX")
    text = _bind_error(SignalMap(angular_rate=bad))
    assert "signals.angular_rate.counter_signal: message GYRO_Z has no signal 'Status'" in text
    assert "signals.angular_rate.time_signal: GYRO_Z.AngRateZ is signed" in text
    assert "signals.angular_rate.status_signal: GYRO_XY.AngRateX is signed" not in text  # status may be signed
    assert "signals.angular_rate.status_signal: GYRO_XY.AngRateX has scale 5e-06" in text


def test_two_messages_without_a_counter_cannot_be_paired() -> None:
    text = _bind_error(SignalMap(angular_rate=replace(GYRO, counter_signal="")))
    assert "need a counter_signal to pair them" in text


def test_sensor_time_policy_needs_a_time_stamp() -> None:
    no_time = replace(GYRO, time_message="", time_signal="")
    assert "time_policy 'sensor' needs a time stamp signal for ['angular_rate']" in _bind_error(
        SignalMap(angular_rate=no_time)
    )
    assert CanDecoder(CanConfig(signals=SignalMap(angular_rate=no_time), time_policy="receive"))


def test_an_empty_map_and_a_missing_dbc_are_errors() -> None:
    assert "names no quantity" in _bind_error(SignalMap())
    with pytest.raises(ValueError, match="cannot load the CAN database"):
        CanDecoder(CanConfig(dbc_path="/nonexistent/x.dbc"))


def test_values_are_checked_without_the_dbc() -> None:
    with pytest.raises(ValueError, match="sign must be 1 or -1"):
        SignalRef(message="A", signal="B", sign=0)
    with pytest.raises(ValueError, match="reflection"):
        replace(GYRO, C_bs=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)))
    with pytest.raises(ValueError, match="not orthonormal"):
        replace(GYRO, C_bs=((1.0, 0.1, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)))
    with pytest.raises(ValueError, match="time_policy"):
        CanConfig(time_policy="wall")
    with pytest.raises(ValueError, match="error_frames"):
        BusConfig(error_frames="vendor")
    assert ALPHANAV_SIGNALS.gps is not None
    with pytest.raises(ValueError, match="GPS velocity needs all"):
        replace(ALPHANAV_SIGNALS.gps, vel_std=None)


def test_configuration_objects_are_frozen_plain_dataclasses() -> None:
    """What the daemon's TOML loader relies on: fields of plain types with defaults, immutable."""
    cfg = CanConfig()
    with pytest.raises(AttributeError):
        cfg.source = "x"  # type: ignore[misc]
    assert isinstance(cfg.signals.gps, GpsMap) and isinstance(cfg.signals.angular_rate, TriadMap)
    assert cfg.dbc.name == "alphanav.dbc" and cfg.bus.interface == "socketcan"


# -- the user's DBC -------------------------------------------------------------------------------------------


def _feed(dec: CanDecoder, frames: list) -> list[Sample]:
    out: list[Sample] = []
    for m in frames:
        dec.feed(m, 1.0, out)
    return out


def test_user_dbc_gyro_in_deg_per_s_with_sign_and_mounting_rotation() -> None:
    dec = user_decoder()
    (w,) = _feed(dec, rate_frame(3, 250, (10.0, 20.0, -30.0)))
    assert isinstance(w, AngularRate)
    s = (10.0 * DEG, -20.0 * DEG, -30.0 * DEG)  # sensor frame, y reversed by the map's sign
    expected = (-s[1], s[0], s[2])  # C_bs = yaw 90 deg
    assert w.omega_ib_b == pytest.approx(expected, abs=1e-15)
    assert (w.time_sensor, w.seq, w.source) == (0.25, 3, "user")


def test_user_dbc_float_accelerometer_in_an_fd_frame_and_its_status() -> None:
    dec = user_decoder()
    (f,) = _feed(dec, acc_frame(1, 10, (0.5, -1.25, -9.80665)))
    assert isinstance(f, SpecificForce)
    assert f.f_ib_b == (0.5, -1.25, float(np.float32(-9.80665)))  # IEEE single precision on the wire
    assert _feed(dec, acc_frame(2, 20, (0.0, 0.0, 0.0), health=4)) == []
    assert dec.rejections.snapshot() == {"bad_status": 1}


def test_user_dbc_angular_acceleration_in_mrad_with_offset() -> None:
    dec = user_decoder()
    (a,) = _feed(dec, alpha_frame(1, 5, (1000.0, -2500.5, 0.0)))
    assert isinstance(a, AngularAcceleration)
    assert a.alpha_ib_b == pytest.approx((1.0, -2.5005, 0.0), abs=1e-12)
    raw = USER_DB.decode_message("ALPHA", alpha_frame(1, 5, (1000.0, -2500.5, 0.0))[0].data)
    assert a.alpha_ib_b[1] == raw["AlphaY"] * 1e-3  # the DBC's offset applied as cantools applies it


def test_user_dbc_4_bit_counter_and_12_bit_ms_clock_wrap() -> None:
    dec = user_decoder()
    frames = []
    for k in range(40):  # 4.0 s: the 4-bit counter wraps twice, the 12-bit ms clock (4.096 s) wraps once
        frames += rate_frame(k, 3000 + 100 * k, (1.0, 0.0, 0.0))
    out = _feed(dec, frames)
    assert [s.seq for s in out] == list(range(40))
    assert [round(s.time_sensor or 0.0, 9) for s in out] == [round(3.0 + 0.1 * k, 9) for k in range(40)]
    assert dec.rejections.snapshot() == {}


def test_user_dbc_kernel_filters_cover_extended_and_standard_ids() -> None:
    dec = CanDecoder(user_config())
    filters = sorted(dec.receive_filters(), key=lambda f: int(f["can_id"]))
    assert filters == [
        {"can_id": 0x200, "can_mask": 0x7FF, "extended": False},
        {"can_id": 0x18FF0100, "can_mask": 0x1FFFFFFF, "extended": True},
        {"can_id": 0x18FF0101, "can_mask": 0x1FFFFFFF, "extended": True},
    ]
    assert math.isfinite(dec.config.time_offset_s)
