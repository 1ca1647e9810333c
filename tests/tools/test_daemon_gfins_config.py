"""A GFINS daemon configuration (issue 15): the shipped array layout by its channel count, a user's DBC mapping its
own array channels in TOML, and an array map that does not match the estimator's array refused with the numbers."""

from __future__ import annotations

from pathlib import Path

import pytest

from alphanav.drivers.can import alphanav_array_map
from alphanav.tools.daemon.config import parse_config, sources
from alphanav.tools.daemon.tomlmap import ConfigError
from tests.tools.test_daemon_config import GFINS_ARRAY

SHIPPED = (
    """\
[[can]]
source = "array"
array_channels = 6
read = ["accel_array", "gps"]

[can.bus]
interface = "virtual"
channel = "gfins"

[estimator]
mode = "GFINS"
"""
    + GFINS_ARRAY
)

USER_DBC = """VERSION "vendor"
BS_:
BU_: ARR
BO_ 1280 ARR_A: 8 ARR
 SG_ Seq : 0|4@1+ (1,0) [0|15] "" ARR
 SG_ A0 : 16|16@1- (0.001,0) [-32|32] "g" ARR
 SG_ A1 : 32|16@1- (0.001,0) [-32|32] "g" ARR
 SG_ A2 : 48|16@1- (0.001,0) [-32|32] "g" ARR
BO_ 1281 ARR_B: 8 ARR
 SG_ Seq : 0|4@1+ (1,0) [0|15] "" ARR
 SG_ A3 : 16|16@1- (0.001,0) [-32|32] "g" ARR
 SG_ A4 : 32|16@1- (0.001,0) [-32|32] "g" ARR
 SG_ A5 : 48|16@1- (0.001,0) [-32|32] "g" ARR
"""


def _user(tmp_path: Path, channels: str) -> str:
    (tmp_path / "vendor.dbc").write_text(USER_DBC)
    return (
        f"""\
[[can]]
source = "vendor"
dbc_path = "{tmp_path / "vendor.dbc"}"
time_policy = "receive"

[can.bus]
interface = "virtual"
channel = "gfins"

[can.signals.accel_array]
counter_signal = "Seq"
channels = [{channels}]

[estimator]
mode = "GFINS"
use_gps = false
"""
        + GFINS_ARRAY
    )


def test_the_shipped_layout_is_read_by_its_channel_count() -> None:
    cfg = parse_config(SHIPPED, "gfins.toml").config
    (info,) = sources(cfg)
    assert info.kinds == {"accel_array", "gps"}
    assert cfg.can[0].signals.accel_array == alphanav_array_map(6)  # type: ignore[union-attr]
    assert cfg.can[0].signals.specific_force is None  # read = [...] left the triads out


def test_a_users_dbc_maps_its_own_array_channels(tmp_path: Path) -> None:
    refs = ", ".join(
        f'{{ message = "ARR_{"A" if k < 3 else "B"}", signal = "A{k}"{", sign = -1" if k == 2 else ""} }}'
        for k in range(6)
    )
    cfg = parse_config(_user(tmp_path, refs), "gfins.toml").config
    amap = cfg.can[0].signals.accel_array  # type: ignore[union-attr]
    assert amap is not None and [r.signal for r in amap.channels] == [f"A{k}" for k in range(6)]
    assert amap.channels[2].sign == -1


def test_an_array_map_of_another_size_is_refused_with_both_numbers(tmp_path: Path) -> None:
    with pytest.raises(ConfigError) as err:
        parse_config(SHIPPED.replace("array_channels = 6", "array_channels = 12"), "gfins.toml")
    assert str(err.value) == (
        "gfins.toml:3: can[0].array_channels: array reads 12 accelerometer-array channels, but "
        "[estimator.accel_array] configures 6 accelerometers: they must be the same accelerometers, in the same order"
    )
    refs = ", ".join(f'{{ message = "ARR_A", signal = "A{k}" }}' for k in range(3))
    with pytest.raises(ConfigError, match="vendor reads 3 accelerometer-array channels, but"):
        parse_config(_user(tmp_path, refs), "gfins.toml")
    bad = ", ".join(
        ['{ message = "ARR_A", signal = "A9" }'] + [f'{{ message = "ARR_B", signal = "A{k}" }}' for k in range(5)]
    )
    with pytest.raises(ConfigError, match=r"signals\.accel_array\.channels\[0\]: message ARR_A has no signal 'A9'"):
        parse_config(_user(tmp_path, bad), "gfins.toml")


MAVLINK = (
    """\
[[mavlink]]
name = "hil"
imus = []
angular_accels = []
accel_arrays = [{ id = 0, channels = 6 }]

[mavlink.link]
url = "udpin:127.0.0.1:14551"

[estimator]
mode = "GFINS"
"""
    + GFINS_ARRAY
)


def test_a_mavlink_source_delivers_the_array_with_its_channel_count_checked() -> None:
    cfg = parse_config(MAVLINK, "gfins.toml").config
    (info,) = sources(cfg)
    assert info.kinds == {"accel_array", "gps"}
    with pytest.raises(ConfigError, match=r"mavlink\[0\]\.accel_arrays: hil reads 12 accelerometer-array channels"):
        parse_config(MAVLINK.replace("channels = 6", "channels = 12"), "gfins.toml")


def test_gfins_plus_gyro_is_aains_with_the_array_and_needs_the_gyro_not_the_triads() -> None:
    """AAINS with ``[estimator.accel_array]`` takes alpha and f from the array and the gyro as its measurement:
    the array and a gyro are what it needs (no angular accelerometers, no accelerometer triad)."""
    plus_gyro = SHIPPED.replace('read = ["accel_array", "gps"]', 'read = ["accel_array", "angular_rate", "gps"]')
    cfg = parse_config(plus_gyro.replace('mode = "GFINS"', 'mode = "AAINS"'), "gfins.toml").config
    (info,) = sources(cfg)
    assert info.kinds == {"accel_array", "angular_rate", "gps"}
    assert cfg.estimator.accel_array is not None
    with pytest.raises(ConfigError) as err:
        parse_config(SHIPPED.replace('mode = "GFINS"', 'mode = "AAINS"'), "gfins.toml")
    assert "estimator.mode: AAINS with [estimator.accel_array] needs the angular rate (gyros): no source" in str(
        err.value
    )
