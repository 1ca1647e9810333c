"""``alphanav run --demo --outputs``: one flag turns on every consumer output; the ROS 2 topics arrive decoded in
this process (rosbags), MAVLink ODOMETRY goes out, and the final log counts both."""

from __future__ import annotations

import signal
import threading
from collections import Counter

from alphanav.bridge.ros2.listen import RosListener, RosSample
from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import free_tcp_port, wait_until

from .daemon_process import daemon_process

FIXED = (
    "nav_msgs/msg/Odometry",
    "sensor_msgs/msg/NavSatFix",
    "sensor_msgs/msg/Imu",
    "geometry_msgs/msg/AccelWithCovarianceStamped",
)


def test_the_demo_with_outputs_publishes_every_ros_message_and_odometry() -> None:
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    seen: Counter[str] = Counter()
    lock = threading.Lock()
    frames: set[tuple[str, str]] = set()

    def on_sample(s: RosSample) -> None:
        with lock:
            seen[s.msgtype] += 1
            if s.msgtype == "nav_msgs/msg/Odometry":
                frames.add((s.message.header.frame_id, s.message.child_frame_id))

    with daemon_process("--demo", "--outputs", "--no-screen", "--listen", endpoint, "--duration", "120") as daemon:
        daemon.wait_event("ready", 60.0)
        session = open_session(SessionConfig(connect=(endpoint,), multicast_scouting=False))
        try:
            listener = RosListener(session, 0, on_sample)
            try:
                # the diagnostics come at 1 Hz: wait for one, and for every fixed-layout type
                assert wait_until(
                    lambda: all(seen[t] for t in (*FIXED, "diagnostic_msgs/msg/DiagnosticArray")), 60.0
                ), dict(seen)
                assert listener.rejected == {}
            finally:
                listener.close()
        finally:
            session.close()
        daemon.proc.send_signal(signal.SIGTERM)
        assert daemon.wait() == 0
        counters = {e["output"]: e for e in daemon.events_named("output_counters")}
    assert frames == {("map", "base_link")}
    assert set(counters) == {"ros2", "mavlink_out"}
    assert int(counters["ros2"]["published.odom"]) >= seen["nav_msgs/msg/Odometry"] > 0
    assert int(counters["mavlink_out"]["sent"]) > 0  # sent on the host clock: nobody answers TIMESYNC here
    assert int(counters["mavlink_out"]["dropped.write_error"]) == 0
