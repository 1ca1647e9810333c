"""PX4 VehicleOdometry over Zenoh (experimental): key with rosbags' hash, the payload's layout, values, counters."""

from __future__ import annotations

import struct
from dataclasses import replace

import numpy as np
import pytest

from alphanav.bridge.ros2.publisher import RosConfig, RosPublisher, TopicConfig
from alphanav.bridge.ros2.px4 import PX4_ODOMETRY, Px4Odometry
from alphanav.bridge.ros2.wire import attachment, gid_of, parse_attachment, topic_key, type_hash, typestore
from alphanav.bridge.testing import distinct_nav_state, wait_until
from alphanav.estimator.health import Health
from alphanav.estimator.rotation import quat_to_dcm

#: XCDR1 and XCDR2 agree for this message: its 8-byte fields sit at offsets 0 and 8, the rest needs 4 at most.
LAYOUT = struct.Struct("<QQB3x3f4fB3x3f3f3f3f3fBb")


def test_key_and_hash() -> None:
    store = typestore("jazzy")
    Px4Odometry(store)  # registers the type
    h = type_hash(PX4_ODOMETRY, "jazzy")
    assert h == store.hash_rihs01(PX4_ODOMETRY) and h.startswith("RIHS01_")
    assert topic_key(0, "/fmu/in/vehicle_visual_odometry", PX4_ODOMETRY, "jazzy") == (
        f"0/fmu/in/vehicle_visual_odometry/px4_msgs::msg::dds_::VehicleOdometry_/{h}"
    )


def test_payload_layout_values_and_reset_counter() -> None:
    store = typestore("jazzy")
    px4 = Px4Odometry(store, autopilot_time=lambda s, _t: s.time - 1000.0 if s.time > 1000.0 else None)
    state = replace(distinct_nav_state(3, covariance=True), time=1234.5)
    payload = px4.encode(state, (1.0, 2.0, 3.0), None)
    assert len(payload) == 4 + LAYOUT.size == 118
    v = LAYOUT.unpack(payload[4:])
    assert v[0] == v[1] == 234_500_000  # the autopilot's clock, us
    assert v[2] == 1 and v[3:6] == pytest.approx((2.0, 1.0, -3.0))  # NED from ENU
    assert v[6:10] == pytest.approx(state.q_nb, abs=1e-7) and v[10] == 1
    assert v[11:14] == pytest.approx(state.v_eb_n, rel=1e-6)
    P = np.array(state.covariance).reshape(18, 18)
    assert v[17:20] == pytest.approx(np.diag(P)[0:3], rel=1e-6)  # position variance, NED
    C_bn = quat_to_dcm(np.array(state.q_nb)).T
    assert v[20:23] == pytest.approx(np.diag(C_bn @ P[6:9, 6:9] @ C_bn.T), rel=1e-5)  # attitude, body frame
    assert v[23:26] == pytest.approx(np.diag(P)[3:6], rel=1e-6)
    assert (v[26], v[27]) == (0, 0)  # reset counter, quality
    # the decoder's view (rosbags) of the same bytes
    msg = store.deserialize_cdr(payload, PX4_ODOMETRY)
    assert msg.timestamp_sample == 234_500_000 and msg.pose_frame == 1
    # resets: a rising GPS reset bit, then time going back
    reset = replace(state, time=1234.6, health=int(Health.GPS_RESET))
    assert LAYOUT.unpack(px4.encode(reset, (0, 0, 0), None)[4:])[26] == 1
    assert LAYOUT.unpack(px4.encode(replace(reset, time=1234.7), (0, 0, 0), None)[4:])[26] == 1  # still set
    assert LAYOUT.unpack(px4.encode(replace(state, time=1200.0), (0, 0, 0), None)[4:])[26] == 2
    # no autopilot clock: the state's own time
    assert LAYOUT.unpack(px4.encode(replace(state, time=500.25), (0, 0, 0), None)[4:])[0] == 500_250_000


def test_published_on_pxs_key_with_the_attachment(sessions) -> None:  # type: ignore[no-untyped-def]
    pub_session, sub_session = sessions
    cfg = RosConfig(
        enabled=True,
        session="shared",
        topics=(TopicConfig(type=PX4_ODOMETRY, name="/fmu/in/vehicle_visual_odometry", rate_hz=30.0),),
    )
    got: list[tuple[str, bytes, bytes]] = []
    sub = sub_session.declare_subscriber(
        "0/fmu/**", lambda s: got.append((str(s.key_expr), s.payload.to_bytes(), s.attachment.to_bytes()))
    )
    try:
        with RosPublisher(pub_session, cfg) as pub:
            topic = pub.topics[0]
            assert wait_until(lambda: topic.publisher.matching_status.matching)
            for seq in range(100):  # 0.1 s at 1 kHz: 30 Hz gives 3
                pub.publish(distinct_nav_state(seq))
            assert pub.flush()
            assert wait_until(lambda: len(got) == 3)
    finally:
        sub.undeclare()
    assert {k for k, _, _ in got} == {topic.key}
    assert [parse_attachment(a)[0] for _, _, a in got] == [1, 2, 3]
    assert {parse_attachment(a)[2] for _, _, a in got} == {gid_of(topic.token_key)}
    assert len(attachment(1, 2, gid_of(topic.token_key))) == 33
    store = typestore("jazzy")
    first = store.deserialize_cdr(got[0][1], PX4_ODOMETRY)
    assert first.position.tolist() == pytest.approx([0.0, 0.0, 0.0], abs=1e-3)  # the first state is the origin
