"""The ROS 2 output read back by a subscriber in another process that decodes with rosbags (tests.integration.
ros2_listener): keys, attachments, liveliness tokens and payloads as rmw_zenoh writes them."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from alphanav.bridge.ros2.messages import FrameIds, RosMessages
from alphanav.bridge.ros2.publisher import RosConfig, RosPublisher
from alphanav.bridge.ros2.wire import gid_of, type_hash
from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import distinct_nav_state, loopback_endpoint, wait_until

from .ros2_listener import flatten

ROOT = Path(__file__).resolve().parents[2]


def _listener(endpoint: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "tests.integration.ros2_listener", "--listen", endpoint, "--domain", "5"],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )


def test_every_message_is_decoded_by_rosbags_in_another_process() -> None:
    endpoint = loopback_endpoint()
    proc = _listener(endpoint)
    try:
        assert proc.stdout is not None and proc.stdin is not None
        assert json.loads(proc.stdout.readline())["event"] == "ready"
        cfg = RosConfig(enabled=True, domain_id=5, namespace="/uav1", session="shared")
        session = open_session(SessionConfig(connect=(endpoint,), multicast_scouting=False))
        try:
            with RosPublisher(session, cfg, hardware_id="uav1") as pub:
                assert wait_until(lambda: all(t.publisher.matching_status.matching for t in pub.topics), 10.0)
                for seq in range(200):  # 0.2 s of estimator time at 1 kHz
                    pub.publish(distinct_nav_state(seq, covariance=seq % 2 == 0))
                assert pub.flush(10.0)
                counters = pub.counters()
                topics = {t.name: t for t in pub.topics}
            total = sum(v for k, v in counters.items() if k.startswith("published."))
            session.close()
            proc.stdin.write(f"expect {total} {len(topics) + 1}\n")  # and the node's and publishers' tokens gone
            proc.stdin.flush()
            summary = json.loads(proc.stdout.readline())
        finally:
            session.close()
    finally:
        if proc.stdin is not None:
            proc.stdin.close()
        proc.wait(10)
        if proc.stdout is not None:
            proc.stdout.close()
    assert summary["errors"] == []
    per_topic = {name: [s for s in summary["samples"] if s["key"] == t.key] for name, t in topics.items()}
    # 0.2 s: odom 50 Hz, fix 10 Hz, imu and angular acceleration 100 Hz, diagnostics 1 Hz (the first state)
    expected = {"/uav1/odom": 10, "/uav1/fix": 2, "/uav1/imu": 20, "/uav1/angular_acceleration": 20, "/diagnostics": 1}
    assert {k: len(v) for k, v in per_topic.items()} == expected
    assert counters["dropped.queue_full"] == 0 and counters["dropped.encode_error"] == 0
    odom_key = topics["/uav1/odom"].key
    assert odom_key == f"5/uav1/odom/nav_msgs::msg::dds_::Odometry_/{type_hash('nav_msgs/msg/Odometry', 'jazzy')}"

    reference = RosMessages(FrameIds(), hardware_id="uav1")
    reference.prepare(distinct_nav_state(0, covariance=True))  # the same origin: the first state's position
    for name, samples in per_topic.items():
        topic = topics[name]
        assert [s["seq"] for s in samples] == list(range(1, len(samples) + 1)), name
        stamps = [s["source_timestamp_ns"] for s in samples]
        assert stamps == sorted(stamps) and stamps[0] > 1.7e18  # Unix ns at publication
        assert {s["gid"] for s in samples} == {gid_of(topic.token_key).hex()}
        assert {s["payload_header"] for s in samples} == {"00010000"}  # CDR little endian
        for s in samples:
            f = s["fields"]
            t = f["header.stamp.sec"] + f["header.stamp.nanosec"] * 1e-9  # no clock given: the state's time
            seq = round((t - 100.0) / 1e-3)
            state = distinct_nav_state(seq, covariance=seq % 2 == 0)
            expected_msg = reference.reference(topic.config.type, reference.prepare(state), state.time)
            want = flatten(expected_msg)
            if topic.config.type.startswith("diagnostic"):
                assert f["status[0].hardware_id"] == "uav1" and f["status[0].values[1].value"] == str(seq)
                continue
            assert f == want, name  # exact: JSON carries floats exactly

    node_tokens = [k for k in summary["tokens"] if "/NN/" in k]
    assert len(node_tokens) == 1 and node_tokens[0].endswith("/NN/%/%uav1/alphanav")
    # declared while publishing, undeclared at close (the summary is taken after the publisher closed)
    assert summary["tokens"][node_tokens[0]] == ["put", "delete"]
    for topic in topics.values():
        assert summary["tokens"].get(topic.token_key) == ["put", "delete"], topic.token_key
