"""The consumer outputs in the daemon's TOML: defaults, a full [ros2] section, and every mistake refused at start-up
with file, line and key."""

from __future__ import annotations

import pytest

from alphanav.tools.daemon.config import parse_config
from alphanav.tools.daemon.consumers import clock_for
from alphanav.tools.daemon.tomlmap import ConfigError

from .test_daemon_config import BASE

ROS = """
[ros2]
enabled = true
domain_id = 3
distro = "humble"
namespace = "/fleet/uav1"
origin = [47.4, 8.5, 420.0]
reliability = "best_effort"
depth = 5

[[ros2.topics]]
type = "nav_msgs/msg/Odometry"
name = "odom"
rate_hz = 100.0

[[ros2.topics]]
type = "diagnostic_msgs/msg/DiagnosticArray"
name = "/diagnostics"
rate_hz = 1
"""


def test_off_by_default() -> None:
    cfg = parse_config(BASE, "alphanav.toml", deep=False).config
    assert not cfg.ros2.enabled
    assert cfg.ros2.zenoh.mode == "client" and cfg.ros2.zenoh.connect == ("tcp/127.0.0.1:7447",)
    assert [t.name for t in cfg.ros2.topics] == ["odom", "fix", "imu", "angular_acceleration", "/diagnostics"]


def test_a_full_section() -> None:
    cfg = parse_config(BASE + ROS, "alphanav.toml").config
    ros = cfg.ros2
    assert ros.enabled and ros.domain_id == 3 and ros.distro == "humble" and ros.origin == (47.4, 8.5, 420.0)
    assert [(t.type, ros.topic_name(t), t.rate_hz) for t in ros.topics] == [
        ("nav_msgs/msg/Odometry", "/fleet/uav1/odom", 100.0),
        ("diagnostic_msgs/msg/DiagnosticArray", "/diagnostics", 1.0),
    ]


def _line_of(text: str, needle: str, nth: int = 1) -> int:
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if needle in line]
    return lines[nth - 1]


@pytest.mark.parametrize(
    ("old", "new", "key", "needle", "message"),
    [
        ('type = "nav_msgs/msg/Odometry"', 'type = "nav_msgs/msg/Path"', "ros2.topics[0].type", "nav_msgs/msg/Path",
         "not a message type alphanav publishes"),
        ('name = "odom"', 'name = "odom//x"', "ros2.topics[0].name", "odom//x", "//"),
        ('name = "odom"', 'name = "1odom"', "ros2.topics[0].name", "1odom", "token '1odom'"),
        ('rate_hz = 100.0', 'rate_hz = 0.0', "ros2.topics[0].rate_hz", "rate_hz = 0.0", "rate_hz must be > 0"),
        ('rate_hz = 1\n', 'rate_hz = -5\n', "ros2.topics[1].rate_hz", "rate_hz = -5", "rate_hz must be > 0"),
        ('namespace = "/fleet/uav1"', 'namespace = "fleet"', "ros2.namespace", 'namespace = "fleet"', "absolute"),
        ('distro = "humble"', 'distro = "noetic"', "ros2.distro", "noetic", "not one of humble"),
        ('domain_id = 3', 'domain_id = 300', "ros2.domain_id", "domain_id = 300", "0..232"),
        ('depth = 5', 'depth = 5\nwhat = 1', "ros2.what", "what = 1", "unknown key"),
    ],
)  # fmt: skip
def test_mistakes_name_file_line_and_key(old: str, new: str, key: str, needle: str, message: str) -> None:
    text = (BASE + ROS).replace(old, new, 1)
    assert text != BASE + ROS
    with pytest.raises(ConfigError) as info:
        parse_config(text, "uav1.toml")
    err = info.value
    assert err.key == key, str(err)
    assert err.where == f"uav1.toml:{_line_of(text, needle)}", str(err)
    assert message in err.detail, str(err)


def test_a_shared_session_needs_the_native_one() -> None:
    text = BASE + ROS.replace("depth = 5", 'depth = 5\nsession = "shared"') + "\n[pipeline]\npublish = false\n"
    text = text.replace("[pipeline]\nreorder_window_s = 0.002\n", "")
    with pytest.raises(ConfigError, match=r"pipeline\.publish") as info:
        parse_config(text, "uav1.toml")
    assert info.value.key == "ros2.session"


def test_the_clock_follows_the_sources_time_bases() -> None:
    from alphanav.tools.daemon.config import sources

    cfg = parse_config(BASE, "alphanav.toml", deep=False).config
    clock = clock_for(sources(cfg))
    assert clock.base == "host_monotonic" and "imu" in clock.detail
    assert clock_for(sources(cfg), replay=True).base == "replay"


MAVOUT = """
[mavlink_out]
enabled = true
autopilot = "ardupilot"
rate_hz = 30
link = { url = "udpout:127.0.0.1:14551" }
"""


def test_mavlink_out_section() -> None:
    cfg = parse_config(BASE + MAVOUT, "alphanav.toml").config
    out = cfg.mavlink_out
    assert out.enabled and out.autopilot == "ardupilot" and out.rate_hz == 30.0
    assert out.link.url == "udpout:127.0.0.1:14551" and out.link.timesync_interval_s == 1.0
    assert not parse_config(BASE, "alphanav.toml", deep=False).config.mavlink_out.enabled


@pytest.mark.parametrize(
    ("old", "new", "key", "needle", "message"),
    [
        ("rate_hz = 30", "rate_hz = 0", "mavlink_out.rate_hz", "rate_hz = 0", "rate_hz must be > 0"),
        ('autopilot = "ardupilot"', 'autopilot = "inav"', "mavlink_out.autopilot", "inav", "not one of px4"),
        ("udpout:127.0.0.1:14551", "udpin:0.0.0.0:14540", "mavlink_out.link.url", "udpin:0.0.0.0:14540",
         "opened by the source px4"),
        ("udpout:127.0.0.1:14551", "carrier-pigeon:1", "mavlink_out.link.url", "carrier-pigeon", "carrier-pigeon"),
    ],
)  # fmt: skip
def test_mavlink_out_mistakes(old: str, new: str, key: str, needle: str, message: str) -> None:
    text = (BASE + MAVOUT).replace(old, new, 1)
    with pytest.raises(ConfigError) as info:
        parse_config(text, "uav1.toml")
    err = info.value
    last = _line_of(text, needle, nth=text.count(needle))  # the [mavlink_out] table comes last
    assert (err.key, err.where) == (key, f"uav1.toml:{last}"), str(err)
    assert message in err.detail, str(err)
