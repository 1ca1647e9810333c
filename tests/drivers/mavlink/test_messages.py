"""Each supported message becomes samples in SI units, body frame, with the mounting and lever arm applied."""

from __future__ import annotations

import math
import struct

import pytest

from alphanav.drivers.mavlink import AngularAccelConfig, GpsConfig, ImuConfig, MavlinkConfig, MavlinkDecoder
from alphanav.drivers.mavlink.convert import G0
from alphanav.drivers.mavlink.dialect import mavlink
from alphanav.estimator.samples import AngularAcceleration, AngularRate, GpsFix, Sample, SpecificForce
from tests.drivers.mavlink.mavsend import Sender

YAW_90 = (0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0)  # sensor x -> body y: C_bs of a sensor turned +90 deg


def f32(x: float) -> float:
    return struct.unpack("<f", struct.pack("<f", x))[0]


def _decode(cfg: MavlinkConfig, *frames: bytes) -> tuple[list[Sample], MavlinkDecoder]:
    dec = MavlinkDecoder(cfg)
    out: list[Sample] = []
    for k, frame in enumerate(frames):
        out += dec.feed(frame, 100.0 + 0.001 * k, final=True)
    return out, dec


def _cfg(**kw: object) -> MavlinkConfig:
    base: dict[str, object] = {"imus": (), "angular_accels": (), "gps": ()}
    base.update(kw)
    return MavlinkConfig(**base)  # type: ignore[arg-type]


# -- IMUs ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("message", ["HIGHRES_IMU", "HIL_SENSOR"])
def test_si_float_imus_give_specific_force_and_angular_rate(message: str) -> None:
    s = Sender()
    send = s.highres_imu if message == "HIGHRES_IMU" else s.hil_sensor
    out, dec = _decode(_cfg(imus=(ImuConfig(message=message),)), send(1_234_567, acc=(0.5, -1.25, -9.80665)))
    f, w = out
    assert isinstance(f, SpecificForce) and isinstance(w, AngularRate)
    assert f.f_ib_b == (0.5, -1.25, f32(-9.80665))
    assert w.omega_ib_b == (f32(0.01), f32(-0.02), f32(0.03))
    assert f.time_sensor == w.time_sensor == pytest.approx(1.234567, abs=1e-12)
    assert f.time_receive == 100.0 and f.source == "mavlink" and f.seq == w.seq == 0
    assert dec.samples == {"specific_force": 1, "angular_rate": 1}


def test_fields_updated_gives_only_the_updated_triads() -> None:
    s = Sender()
    cfg = _cfg(imus=(ImuConfig(),))
    out, _ = _decode(cfg, s.highres_imu(1000, fields_updated=0x07))
    assert [type(x) for x in out] == [SpecificForce]
    out, _ = _decode(cfg, s.highres_imu(2000, fields_updated=0x38 | 0x1C0))  # gyro and magnetometer
    assert [type(x) for x in out] == [AngularRate]


def test_no_or_partial_update_is_ignored_not_rejected() -> None:
    s = Sender()
    out, dec = _decode(
        _cfg(imus=(ImuConfig(),)), s.highres_imu(1000, fields_updated=0x1C0), s.highres_imu(2000, fields_updated=0x03)
    )
    assert out == []
    assert dec.ignored.snapshot() == {"no_update": 1, "partial_update": 1}
    assert dec.rejected.total == 0


@pytest.mark.parametrize("message", ["SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3"])
def test_scaled_imus_convert_milli_g_and_milliradians(message: str) -> None:
    s = Sender()
    frame = s.scaled_imu(message.lower(), 5000, (100, -200, -1000), (10, -20, 30))
    out, _ = _decode(_cfg(imus=(ImuConfig(message=message),)), frame)
    f, w = out
    assert f.f_ib_b == pytest.approx((0.1 * G0, -0.2 * G0, -G0), rel=1e-12)
    assert w.omega_ib_b == pytest.approx((0.010, -0.020, 0.030), rel=1e-12)
    assert f.time_sensor == 5.0


def test_scaled_imu_at_the_int16_limit_is_saturated() -> None:
    out, dec = _decode(
        _cfg(imus=(ImuConfig(message="SCALED_IMU"),)), Sender().scaled_imu("scaled_imu", 1, (32767, 0, 0), (0, 0, 0))
    )
    assert out == [] and dec.rejected.snapshot() == {"saturated": 1}


def test_raw_imu_uses_the_configured_scales() -> None:
    imu = ImuConfig(message="RAW_IMU", accel_scale_mps2_per_count=0.002, gyro_scale_rad_s_per_count=0.0005)
    out, _ = _decode(_cfg(imus=(imu,)), Sender().raw_imu(10_000, (100, 200, -4900), (2, -4, 6)))
    f, w = out
    assert f.f_ib_b == pytest.approx((0.2, 0.4, -9.8), rel=1e-12)
    assert w.omega_ib_b == pytest.approx((0.001, -0.002, 0.003), rel=1e-12)


def test_the_id_field_selects_among_imus() -> None:
    s = Sender()
    cfg = _cfg(imus=(ImuConfig(id=0, source="imu0"), ImuConfig(id=2, source="imu2", angular_rate=False)))
    out, dec = _decode(cfg, s.highres_imu(1000, imu_id=0), s.highres_imu(1000, imu_id=1), s.highres_imu(1000, imu_id=2))
    assert [(type(x).__name__, x.source) for x in out] == [
        ("SpecificForce", "imu0"),
        ("AngularRate", "imu0"),
        ("SpecificForce", "imu2"),
    ]
    assert dec.ignored.snapshot() == {"unconfigured_instance": 1}


def test_mounting_rotation_is_applied_to_both_triads() -> None:
    cfg = _cfg(imus=(ImuConfig(C_bs=YAW_90),))
    out, _ = _decode(cfg, Sender().highres_imu(1000, acc=(1.0, 0.0, -9.5), gyro=(0.0, 0.5, 0.25)))
    f, w = out
    assert f.f_ib_b == (0.0, 1.0, -9.5)
    assert w.omega_ib_b == (-0.5, 0.0, 0.25)


@pytest.mark.parametrize(
    ("acc", "reason"),
    [((math.nan, 0.0, 0.0), "not_finite"), ((0.0, math.inf, 0.0), "not_finite"), ((0.0, 0.0, 2000.0), "out_of_range")],
)
def test_non_finite_and_out_of_range_imu_values_are_rejected(acc: tuple[float, float, float], reason: str) -> None:
    out, dec = _decode(_cfg(imus=(ImuConfig(),)), Sender().highres_imu(1000, acc=acc))
    assert out == [] and dec.rejected.snapshot() == {reason: 1}


# -- angular acceleration ------------------------------------------------------------------------------------


def test_angular_acceleration_message_gives_alpha_in_the_body_frame() -> None:
    cfg = _cfg(angular_accels=(AngularAccelConfig(id=1, source="aa", C_bs=YAW_90),))
    out, _ = _decode(cfg, Sender().angular_acceleration(2_000_000, alpha=(3.0, 0.5, -0.125), sensor_id=1))
    (a,) = out
    assert isinstance(a, AngularAcceleration)
    assert a.alpha_ib_b == (-0.5, 3.0, -0.125)
    assert a.time_sensor == 2.0 and a.source == "aa"


@pytest.mark.parametrize(
    ("flags", "reason"),
    [
        (mavlink.ANGULAR_ACCELERATION_FLAGS_FAULT, "sensor_fault"),
        (mavlink.ANGULAR_ACCELERATION_FLAGS_OVERRANGE, "sensor_overrange"),
        (0x80, "sensor_flags"),
    ],
)
def test_angular_acceleration_flags_drop_the_sample(flags: int, reason: str) -> None:
    out, dec = _decode(_cfg(angular_accels=(AngularAccelConfig(),)), Sender().angular_acceleration(1, flags=flags))
    assert out == [] and dec.rejected.snapshot() == {reason: 1}


# -- GNSS ---------------------------------------------------------------------------------------------------


def test_gps_raw_int_units_accuracies_and_lever_arm() -> None:
    gps = GpsConfig(lever_arm_b=(0.1, -0.2, -0.3))
    out, _ = _decode(_cfg(gps=(gps,)), Sender().gps_raw_int(3_000_000))
    (fix,) = out
    assert isinstance(fix, GpsFix)
    assert fix.lat == pytest.approx(math.radians(47.397742), abs=1e-12)
    assert fix.lon == pytest.approx(math.radians(8.545594), abs=1e-12)
    assert fix.height == pytest.approx(535.5)  # alt_ellipsoid, not the MSL alt
    assert (fix.pos_std_ne, fix.pos_std_d) == pytest.approx((1.5, 2.5))  # h_acc, v_acc in mm
    assert fix.v_eb_n is None and fix.vel_std is None  # ground speed and course only: no NED velocity
    assert fix.fix_type == 3 and fix.num_sats == 12
    assert fix.lever_arm_b == (0.1, -0.2, -0.3)
    assert fix.time_sensor == 3.0


def test_gps_raw_int_without_extensions_uses_msl_plus_geoid_and_dop() -> None:
    gps = GpsConfig(geoid_height_m=47.5, uere_m=4.0)
    frame = Sender().gps_raw_int(1, alt_ellipsoid=0, h_acc=0, v_acc=0, vel_acc=0, satellites_visible=255)
    (fix,), _ = _decode(_cfg(gps=(gps,)), frame)
    assert fix.height == pytest.approx(488.0 + 47.5)
    assert (fix.pos_std_ne, fix.pos_std_d) == pytest.approx((1.2 * 4.0, 2.0 * 4.0))
    assert fix.num_sats == 0


def test_gps_raw_int_course_velocity_when_configured() -> None:
    gps = GpsConfig(course_velocity=True)
    (fix,), _ = _decode(_cfg(gps=(gps,)), Sender().gps_raw_int(1, vel=250, cog=9000, vel_acc=300))
    assert fix.v_eb_n == pytest.approx((0.0, 2.5, 0.0), abs=1e-12)  # 2.5 m/s due east
    assert fix.vel_std == pytest.approx(0.3)


def test_gps_raw_int_without_accuracy_or_dop_is_refused() -> None:
    frame = Sender().gps_raw_int(1, h_acc=0, eph=0xFFFF)
    out, dec = _decode(_cfg(gps=(GpsConfig(),)), frame)
    assert out == [] and dec.rejected.snapshot() == {"missing_accuracy": 1}


def test_no_fix_is_ignored() -> None:
    out, dec = _decode(_cfg(gps=(GpsConfig(),)), Sender().gps_raw_int(1, fix_type=1))
    assert out == [] and dec.ignored.snapshot() == {"no_fix": 1}


def test_gps_position_out_of_range_is_rejected() -> None:
    out, dec = _decode(_cfg(gps=(GpsConfig(),)), Sender().gps_raw_int(1, lat=910_000_000))
    assert out == [] and dec.rejected.snapshot() == {"out_of_range": 1}


def test_hil_gps_has_ned_velocity_in_cm_per_s() -> None:
    gps = GpsConfig(message="HIL_GPS", id=1, vel_std_mps=0.2)
    s = Sender()
    out, dec = _decode(_cfg(gps=(gps,)), s.hil_gps(7_000_000, id=1), s.hil_gps(7_000_000, id=0))
    (fix,) = out
    assert fix.v_eb_n == pytest.approx((1.5, -2.0, 0.3))
    assert fix.vel_std == 0.2
    assert fix.height == pytest.approx(488.0)
    assert (fix.pos_std_ne, fix.pos_std_d) == pytest.approx((1.2 * 5.0, 2.0 * 5.0))
    assert dec.ignored.snapshot() == {"unconfigured_instance": 1}


def test_gps_input_uses_its_accuracies() -> None:
    (fix,), _ = _decode(_cfg(gps=(GpsConfig(message="GPS_INPUT"),)), Sender().gps_input(1))
    assert fix.height == pytest.approx(488.0)
    assert (fix.pos_std_ne, fix.pos_std_d) == pytest.approx((1.5, 2.5))
    assert fix.v_eb_n == pytest.approx((1.5, -2.0, 0.3))
    assert fix.vel_std == pytest.approx(0.3)
    assert fix.num_sats == 11


def test_gps_input_respects_ignore_flags() -> None:
    cfg = _cfg(gps=(GpsConfig(message="GPS_INPUT", vel_std_mps=0.7),))
    flags = (
        mavlink.GPS_INPUT_IGNORE_FLAG_HORIZONTAL_ACCURACY
        | mavlink.GPS_INPUT_IGNORE_FLAG_VERTICAL_ACCURACY
        | mavlink.GPS_INPUT_IGNORE_FLAG_SPEED_ACCURACY
    )
    (fix,), _ = _decode(cfg, Sender().gps_input(1, ignore_flags=flags))
    assert (fix.pos_std_ne, fix.pos_std_d) == pytest.approx((1.2 * 5.0, 2.0 * 5.0))  # HDOP, VDOP instead
    assert fix.vel_std == 0.7
    (fix,), _ = _decode(cfg, Sender().gps_input(1, ignore_flags=mavlink.GPS_INPUT_IGNORE_FLAG_VEL_VERT))
    assert fix.v_eb_n is None and fix.vel_std is None  # a fix carries all three components or none
    out, dec = _decode(cfg, Sender().gps_input(1, ignore_flags=mavlink.GPS_INPUT_IGNORE_FLAG_ALT))
    assert out == [] and dec.rejected.snapshot() == {"missing_altitude": 1}


def test_gps_input_non_finite_velocity_is_rejected() -> None:
    out, dec = _decode(_cfg(gps=(GpsConfig(message="GPS_INPUT"),)), Sender().gps_input(1, vd=math.nan))
    assert out == [] and dec.rejected.snapshot() == {"not_finite": 1}


def test_global_position_int_only_when_configured() -> None:
    s = Sender()
    frame = s.global_position_int(4000)
    out, dec = _decode(_cfg(gps=(GpsConfig(),)), frame)
    assert out == [] and dec.ignored_types == {"GLOBAL_POSITION_INT": 1}
    gps = GpsConfig(message="GLOBAL_POSITION_INT", pos_std_ne_m=3.0, pos_std_d_m=5.0, vel_std_mps=0.4)
    (fix,), _ = _decode(_cfg(gps=(gps,)), frame)
    assert fix.v_eb_n == pytest.approx((1.5, -2.0, 0.3))
    assert (fix.pos_std_ne, fix.pos_std_d, fix.vel_std) == (3.0, 5.0, 0.4)
    assert fix.time_sensor == 4.0
    out, dec = _decode(_cfg(gps=(GpsConfig(message="GLOBAL_POSITION_INT"),)), frame)
    assert out == [] and dec.rejected.snapshot() == {"missing_accuracy": 1}


# -- what is not used ---------------------------------------------------------------------------------------


def test_other_messages_are_ignored_by_type() -> None:
    s = Sender()
    out, dec = _decode(_cfg(), s.heartbeat(), s.heartbeat(), s.highres_imu(1))
    assert out == []
    assert dec.ignored_types == {"HEARTBEAT": 2, "HIGHRES_IMU": 1}
    assert dec.ignored.snapshot() == {"unsupported_message": 3}
    assert dec.rejected.total == 0


def test_system_and_component_filter() -> None:
    cfg = _cfg(imus=(ImuConfig(),), system_id=1, component_id=1)
    out, dec = _decode(cfg, Sender(2, 1).highres_imu(1), Sender(1, 5).highres_imu(1), Sender(1, 1).highres_imu(1))
    assert len(out) == 2 and {x.seq for x in out} == {0}
    assert dec.ignored.snapshot() == {"other_sender": 2}


def test_without_a_filter_a_sensor_locks_onto_its_first_sender() -> None:
    out, dec = _decode(_cfg(imus=(ImuConfig(),)), Sender(1, 1).highres_imu(1000), Sender(7, 1).highres_imu(1000))
    assert len(out) == 2
    assert dec.ignored.snapshot() == {"other_sender": 1}
    assert "from 7/1" in dec.ignored.last_detail["other_sender"]
