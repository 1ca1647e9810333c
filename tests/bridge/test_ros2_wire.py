"""rmw_zenoh's wire conventions: type hashes, keys, the attachment, liveliness tokens, GIDs, ROS names."""

from __future__ import annotations

import pytest
import xxhash
import zenoh.ext

from alphanav.bridge.ros2 import wire
from alphanav.bridge.ros2.messages import MESSAGE_TYPES
from alphanav.bridge.ros2.wire import NodeIdentity, RosNameError

#: The hash rmw_zenoh's documentation (docs/design.md, "Topic and Service name mapping") shows for std_msgs/String.
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


def test_type_hash_of_std_msgs_string_is_rmw_zenohs_documented_one() -> None:
    assert wire.type_hash("std_msgs/msg/String", "jazzy") == STRING_HASH
    assert wire.type_hash("std_msgs/msg/String", "humble") == "TypeHashNotSupported"


@pytest.mark.parametrize("msgtype", MESSAGE_TYPES)
@pytest.mark.parametrize("distro", ["jazzy", "kilted", "rolling"])
def test_type_hashes_are_rosbags_computation(msgtype: str, distro: str) -> None:
    from rosbags.typesys import Stores, get_typestore

    h = wire.type_hash(msgtype, distro)
    assert h.startswith("RIHS01_") and len(h) == 7 + 64
    assert h == get_typestore(Stores.ROS2_JAZZY).hash_rihs01(msgtype)  # these messages did not change since


def test_data_key() -> None:
    key = wire.topic_key(0, "/alphanav/odom", "nav_msgs/msg/Odometry", "jazzy")
    assert key == f"0/alphanav/odom/nav_msgs::msg::dds_::Odometry_/{wire.type_hash('nav_msgs/msg/Odometry', 'jazzy')}"
    assert wire.topic_key(7, "/fix", "sensor_msgs/msg/NavSatFix", "humble") == (
        "7/fix/sensor_msgs::msg::dds_::NavSatFix_/TypeHashNotSupported"
    )


def test_attachment_is_zenoh_ext_serialization_of_seq_timestamp_gid() -> None:
    gid = bytes(range(100, 116))
    ours = wire.attachment(42, 1767225600_123456789, gid)
    theirs = zenoh.ext.z_serialize((zenoh.ext.Int64(42), zenoh.ext.Int64(1767225600_123456789), gid)).to_bytes()
    assert ours == theirs and len(ours) == 33 and ours[16] == 16
    assert wire.parse_attachment(ours) == (42, 1767225600_123456789, gid)
    back = zenoh.ext.z_deserialize(tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes], zenoh.ZBytes(ours))
    assert (int(back[0]), int(back[1]), back[2]) == (42, 1767225600_123456789, gid)
    with pytest.raises(ValueError, match="33"):
        wire.parse_attachment(ours[:-1])


def test_liveliness_tokens_have_rmw_zenohs_layout() -> None:
    node = NodeIdentity(domain_id=3, zid="1a2b3c", name="alphanav", namespace="/fleet/uav1")
    assert node.node_token() == "@ros2_lv/3/1a2b3c/0/0/NN/%/%fleet%uav1/alphanav"
    qos = wire.qos_chunk()
    assert qos == "::,:,:,:,,"  # ROS's default profile: every field empty
    assert wire.qos_chunk(reliability="best_effort", depth=5) == "2::,5:,:,:,,"
    token = node.publisher_token(4, "/fleet/uav1/odom", "nav_msgs/msg/Odometry", "jazzy", qos)
    parts = token.split("/")
    assert parts[:9] == ["@ros2_lv", "3", "1a2b3c", "0", "4", "MP", "%", "%fleet%uav1", "alphanav"]
    assert parts[9:] == [
        "%fleet%uav1%odom",
        "nav_msgs::msg::dds_::Odometry_",
        wire.type_hash("nav_msgs/msg/Odometry", "jazzy"),
        qos,
    ]
    assert all(parts), "rmw_zenoh refuses a token with an empty chunk"


def test_gid_is_xxh3_128_of_the_token_low_half_first() -> None:
    key = "@ros2_lv/0/abc/0/1/MP/%/%/alphanav/%odom/t/h/::,:,:,:,,"
    gid = wire.gid_of(key)
    digest = xxhash.xxh3_128(key.encode()).intdigest()
    assert len(gid) == 16
    assert int.from_bytes(gid[:8], "little") == digest & (2**64 - 1)
    assert int.from_bytes(gid[8:], "little") == digest >> 64


@pytest.mark.parametrize("name", ["/", "/odom", "/a/b_c/d1", "/_x"])
def test_valid_names(name: str) -> None:
    assert wire.validate_name("topic", name) == name


@pytest.mark.parametrize(
    ("name", "why"),
    [
        ("odom", "absolute"),
        ("/odom/", "end with"),
        ("/a//b", "//"),
        ("/1abc", "token '1abc'"),
        ("/a b", "token 'a b'"),
        ("/a*", "token 'a\\*'"),
        ("", "non-empty"),
    ],
)
def test_invalid_names_are_refused_with_the_reason(name: str, why: str) -> None:
    with pytest.raises(RosNameError, match=why):
        wire.validate_name("topic", name)


def test_node_name_is_one_token() -> None:
    assert wire.validate_name("node", "alphanav_1", absolute=False) == "alphanav_1"
    with pytest.raises(RosNameError):
        wire.validate_name("node", "alpha/nav", absolute=False)
