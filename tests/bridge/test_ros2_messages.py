"""ROS 2 messages: the precompiled layouts equal rosbags' serializer byte for byte; golden payloads; decoded values."""

from __future__ import annotations

import math
import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from alphanav.bridge.ros2.frames import EnuOrigin
from alphanav.bridge.ros2.messages import (
    ACCEL,
    CDR_LE_HEADER,
    DIAGNOSTICS,
    IMU,
    MESSAGE_TYPES,
    NAVSATFIX,
    ODOMETRY,
    STATUS_FIX,
    STATUS_NO_FIX,
    FrameIds,
    RosMessages,
    stamp,
)
from alphanav.bridge.testing import distinct_nav_state
from alphanav.estimator.health import Health

GOLDEN = Path(__file__).parent / "golden" / "ros2"
FIXED = (ODOMETRY, NAVSATFIX, IMU, ACCEL)
T_UNIX = 1767225600.123456789


def _messages(**kw: object) -> RosMessages:
    return RosMessages(FrameIds(**kw), hardware_id="uav1")  # type: ignore[arg-type]


@pytest.mark.parametrize("frame_ids", [{}, {"world": "odom", "child": "imu_link_x", "navsat": "gps"}, {"world": "w"}])
@pytest.mark.parametrize("covariance", [False, True])
def test_precompiled_layouts_equal_rosbags_byte_for_byte(frame_ids: dict[str, str], covariance: bool) -> None:
    # frame ids of several lengths move the padding before the first float64
    m = _messages(**frame_ids)
    for seq in range(0, 40, 7):
        p = m.prepare(distinct_nav_state(seq, covariance=covariance))
        for msgtype in FIXED:
            fast = m.encode(msgtype, p, T_UNIX + seq)
            ref = bytes(m.store.serialize_cdr(m.reference(msgtype, p, T_UNIX + seq), msgtype))
            assert fast == ref, msgtype
            assert fast[:4] == CDR_LE_HEADER


def test_stamp_splits_seconds_and_nanoseconds() -> None:
    assert stamp(1767225600.5) == (1767225600, 500_000_000)
    assert stamp(0.999_999_999_9) == (1, 0)
    assert stamp(12.000_000_001) == (12, 1)


def _golden_state():  # type: ignore[no-untyped-def]
    return replace(distinct_nav_state(12345, covariance=True), health=int(Health.GYRO_REJECTED))


@pytest.mark.parametrize("msgtype", MESSAGE_TYPES)
def test_golden_payloads(msgtype: str) -> None:
    """The bytes of each message type for one fixed state; a change of any byte is a change of the wire."""
    state = _golden_state()
    m = RosMessages(FrameIds(), origin=EnuOrigin(state.lat - 1e-5, state.lon + 2e-5, 390.0), hardware_id="uav1")
    payload = m.encode(msgtype, m.prepare(state), 1767225600.25, {"publisher.published": "10"})
    path = GOLDEN / (msgtype.replace("/", "_") + ".cdr")
    if not path.exists() and os.environ.get("ALPHANAV_WRITE_GOLDEN") == "1":
        path.write_bytes(payload)
    assert payload == path.read_bytes()


def test_decoded_values_are_the_state_in_ros_frames() -> None:
    state = replace(distinct_nav_state(8, covariance=True), health=int(Health.DEAD_RECKONING))
    m = _messages()
    p = m.prepare(state)
    store = m.store
    odom = store.deserialize_cdr(m.encode(ODOMETRY, p, T_UNIX), ODOMETRY)
    assert (odom.header.stamp.sec, odom.header.stamp.nanosec) == stamp(T_UNIX)
    assert odom.header.frame_id == "map" and odom.child_frame_id == "base_link"
    pos = odom.pose.pose.position
    assert (pos.x, pos.y, pos.z) == pytest.approx((0.0, 0.0, 0.0), abs=1e-9)  # the first state is the origin
    o = odom.pose.pose.orientation
    assert (o.w, o.x, o.y, o.z) == p.q_enu_flu
    assert odom.pose.covariance.tolist() == p.pose_cov
    assert odom.twist.covariance.tolist() == p.twist_cov
    speed = math.sqrt(sum(v * v for v in state.v_eb_n))
    lin = odom.twist.twist.linear
    assert math.sqrt(lin.x**2 + lin.y**2 + lin.z**2) == pytest.approx(speed, rel=1e-12)

    fix = store.deserialize_cdr(m.encode(NAVSATFIX, p, T_UNIX), NAVSATFIX)
    assert fix.latitude == math.degrees(state.lat) and fix.altitude == state.height
    assert fix.status.status == STATUS_NO_FIX and fix.position_covariance_type == 3
    e_var, n_var, u_var = (state.covariance[i * 19] for i in (1, 0, 2))
    assert np.diag(fix.position_covariance.reshape(3, 3)).tolist() == [e_var, n_var, u_var]
    p_ok = m.prepare(replace(state, health=0))
    assert store.deserialize_cdr(m.encode(NAVSATFIX, p_ok, T_UNIX), NAVSATFIX).status.status == STATUS_FIX

    imu = store.deserialize_cdr(m.encode(IMU, p, T_UNIX), IMU)
    w = state.omega_ib_b
    assert (imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z) == (w[0], -w[1], -w[2])
    assert imu.linear_acceleration_covariance[0] == -1.0  # no estimate (the state has no specific force)

    acc = store.deserialize_cdr(m.encode(ACCEL, p, T_UNIX), ACCEL)
    a = state.alpha_ib_b
    assert (acc.accel.accel.angular.x, acc.accel.accel.angular.y, acc.accel.accel.angular.z) == (a[0], -a[1], -a[2])

    diag = store.deserialize_cdr(m.encode(DIAGNOSTICS, p, T_UNIX, {"k": "v"}), DIAGNOSTICS)
    status = diag.status[0]
    assert status.level == 1 and status.message == "dead_reckoning" and status.hardware_id == "uav1"
    values = {kv.key: kv.value for kv in status.values}
    assert values["mode"] == "AAINS" and values["seq"] == "8" and values["k"] == "v"


def test_origin_offsets_position() -> None:
    state = distinct_nav_state(1)
    m = RosMessages(FrameIds(), origin=EnuOrigin(state.lat, state.lon, state.height - 12.5))
    odom = m.store.deserialize_cdr(m.encode(ODOMETRY, m.prepare(state), T_UNIX), ODOMETRY)
    assert odom.pose.pose.position.z == pytest.approx(12.5, abs=1e-6)
