"""Configuration is checked at construction, with messages that name the field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from alphanav.drivers.mavlink import (
    AngularAccelConfig,
    GpsConfig,
    ImuConfig,
    LinkConfig,
    MavlinkConfig,
    MavlinkSource,
    SigningConfig,
    TimeConfig,
)
from alphanav.drivers.mavlink.links import link_kind


def test_defaults_are_a_usable_configuration() -> None:
    cfg = MavlinkConfig()
    assert cfg.link.url == "udpin:0.0.0.0:14550" and cfg.time.policy == "sensor"
    assert [i.message for i in cfg.imus] == ["HIGHRES_IMU"] and [g.message for g in cfg.gps] == ["GPS_RAW_INT"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.name = "x"  # type: ignore[misc]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: ImuConfig(message="ATTITUDE"), "message must be one of"),
        (lambda: ImuConfig(message="SCALED_IMU2", id=1), "no instance field"),
        (lambda: ImuConfig(id=300), "id: expected an integer within 0..255, got 300"),
        (lambda: ImuConfig(C_bs=(1.0, 0.0, 0.0)), "9 finite numbers"),
        (lambda: ImuConfig(C_bs=(0.9, 0, 0, 0, 1.0, 0, 0, 0, 1.0)), "not orthonormal"),
        (lambda: ImuConfig(C_bs=(1.0, 0, 0, 0, 1.0, 0, 0, 0, -1.0)), "reflection"),
        (lambda: ImuConfig(C_bs=(math.nan, 0, 0, 0, 1.0, 0, 0, 0, 1.0)), "finite"),
        (lambda: ImuConfig(message="RAW_IMU"), "RAW_IMU needs"),
        (lambda: ImuConfig(accel_scale_mps2_per_count=0.01), "RAW_IMU only"),
        (lambda: ImuConfig(specific_force=False, angular_rate=False), "neither"),
        (lambda: ImuConfig(max_angular_rate_rad_s=0.0), "max_angular_rate_rad_s: expected a finite number > 0"),
        (
            lambda: AngularAccelConfig(max_angular_accel_rad_s2=-1.0),
            "max_angular_accel_rad_s2: expected a finite number > 0",
        ),
        (lambda: GpsConfig(message="GPS2_RAW"), "message must be one of"),
        (lambda: GpsConfig(id=1), "no instance field"),
        (lambda: GpsConfig(lever_arm_b=(0.0, math.inf, 0.0)), "lever_arm_b"),
        (lambda: GpsConfig(geoid_height_m=500.0), "geoid"),
        (lambda: GpsConfig(pos_std_ne_m=1.0), "both"),
        (lambda: GpsConfig(uere_m=0.0), "uere_m"),
        (lambda: GpsConfig(message="HIL_GPS", course_velocity=True), "GPS_RAW_INT only"),
        (lambda: TimeConfig(policy="wall"), "policy"),
        (lambda: TimeConfig(sync_slew=0.5), "sync_slew"),
        (lambda: LinkConfig(url=""), "empty"),
        (lambda: LinkConfig(replay_speed=-1.0), "replay_speed"),
        (lambda: LinkConfig(heartbeat_interval_s=0.0), "heartbeat_interval_s"),
        (lambda: LinkConfig(reopen_initial_s=10.0, reopen_max_s=1.0), "reopen"),
        (lambda: MavlinkConfig(system_id=256), "system_id"),
        (lambda: MavlinkConfig(imus=(ImuConfig(), ImuConfig())), "configured twice"),
        (
            lambda: MavlinkConfig(accept_mavlink1=True, signing=SigningConfig(passphrase="p")),
            "exclude each other",
        ),
    ],
)
def test_bad_configuration_is_refused_naming_the_field(make: object, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        make()  # type: ignore[operator]


def test_raw_imu_with_scales_is_accepted() -> None:
    imu = ImuConfig(message="RAW_IMU", id=1, accel_scale_mps2_per_count=9.80665e-3, gyro_scale_rad_s_per_count=1e-3)
    assert imu.id == 1


@pytest.mark.parametrize(
    ("url", "kind"),
    [
        ("udpin:0.0.0.0:14550", "udpin"),
        ("udpout:10.0.0.2:14550", "udpout"),
        ("tcp:127.0.0.1:5760", "tcp"),
        ("tcpin:0.0.0.0:5760", "tcpin"),
        ("/dev/ttyACM0", "serial"),
        ("serial:/dev/ttyAMA0", "serial"),
        ("logs/flight.tlog", "tlog"),
        ("logs/FLIGHT.TLOG", "tlog"),
    ],
)
def test_link_kinds(url: str, kind: str) -> None:
    assert link_kind(url) == kind


@pytest.mark.parametrize("url", ["udpin:14550", "tcp:host:port", "udpout::14550", "tcp:h:70000", "ws://x:1"])
def test_malformed_urls_fail_at_start_up(url: str) -> None:
    with pytest.raises(ValueError, match="link url"):
        MavlinkSource(MavlinkConfig(link=LinkConfig(url=url)))
