"""``[[can]]`` tables with ``protocol = "dronecan"``: mapped onto DroneCanConfig beside DBC sources, checked as a
whole with the others, mistakes named by file, line and key."""

from __future__ import annotations

import pytest

from alphanav.drivers.can.config import CanConfig
from alphanav.drivers.dronecan import DroneCanConfig
from alphanav.tools.daemon.config import parse_config, sources
from alphanav.tools.daemon.tomlmap import ConfigError

BASE = """\
[[can]]
source = "imu"
read = ["specific_force", "angular_acceleration", "angular_rate"]
time_policy = "host"

[can.bus]
interface = "virtual"
channel = "a"

[[can]]
protocol = "dronecan"
source = "gnss"
read = ["gps"]
gps = { message = "uavcan.equipment.gnss.Fix2", node_id = 12 }
lever_arm_b = [0.1, 0.0, -0.2]
time_policy = "host"

[can.bus]
interface = "virtual"
channel = "b"

[pipeline]
publish = false
"""


def test_a_dronecan_gnss_beside_a_dbc_imu() -> None:
    cfg = parse_config(BASE, "alphanav.toml").config
    dbc, dc = cfg.can
    assert isinstance(dbc, CanConfig) and isinstance(dc, DroneCanConfig)
    assert dc.gps is not None and dc.gps.node_id == 12 and dc.specific_force is None and dc.angular_rate is None
    assert dc.lever_arm_b == (0.1, 0.0, -0.2) and dc.bus.channel == "b"
    infos = sources(cfg)
    assert [(i.key, i.protocol, sorted(i.kinds)) for i in infos] == [
        ("can[0]", "dbc", ["angular_acceleration", "angular_rate", "specific_force"]),
        ("can[1]", "dronecan", ["gps"]),
    ]


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            ('protocol = "dronecan"', 'protocol = "uavcan"'),
            "alphanav.toml:11: can[1].protocol: expected one of 'dbc', 'dronecan', got 'uavcan'",
        ),
        (
            ("node_id = 12", "node_id = 200"),
            "alphanav.toml:14: can[1].gps.node_id: expected an integer within 0..127 (0: the first node heard), "
            "got 200",
        ),
        (
            ("uavcan.equipment.gnss.Fix2", "uavcan.equipment.gnss.Fix"),
            "alphanav.toml:14: can[1].gps: gps.message 'uavcan.equipment.gnss.Fix': this input reads "
            "uavcan.equipment.gnss.Fix2",
        ),
        (
            ('read = ["gps"]', 'read = ["gps", "angular_rate"]'),
            "",  # two gyros: checked below
        ),
        (
            ("lever_arm_b", "lever_arm"),
            "alphanav.toml:15: can[1].lever_arm: unknown key",
        ),
    ],
)
def test_mistakes_are_named(change: tuple[str, str], message: str) -> None:
    text = BASE.replace(*change)
    with pytest.raises(ConfigError) as err:
        parse_config(text, "alphanav.toml")
    if "angular_rate" in change[1]:
        assert "can[1].angular_rate" in str(err.value) and "more than one sensor" in str(err.value)
    else:
        assert str(err.value).startswith(message)


def test_top_level_dronecan_table_is_refused() -> None:
    with pytest.raises(ConfigError, match='a \\[\\[can\\]\\] table with protocol = "dronecan"'):
        parse_config(BASE + '\n[[dronecan]]\nsource = "x"\n', "alphanav.toml")
