"""``alphanav echo --ros`` as a separate process: every ROS message of the domain, decoded, human and JSON lines."""

from __future__ import annotations

import json
import subprocess
import sys
import threading
from pathlib import Path

from alphanav.bridge.ros2.publisher import RosConfig, RosPublisher
from alphanav.bridge.session import SessionConfig, open_session
from alphanav.bridge.testing import distinct_nav_state, loopback_endpoint, wait_until

ROOT = Path(__file__).resolve().parents[2]


def _run_echo(*args: str) -> tuple[str, str]:
    endpoint = loopback_endpoint()
    with (
        open_session(SessionConfig(listen=(endpoint,), multicast_scouting=False)) as session,
        RosPublisher(session, RosConfig(enabled=True, domain_id=4, session="shared")) as pub,
    ):
        command = [sys.executable, "-m", "alphanav.tools.cli", "echo", "--ros", "--domain", "4"]
        command += ["--no-multicast-scouting", "--connect", endpoint, "--duration", "30", *args]
        proc = subprocess.Popen(command, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert wait_until(lambda: pub.topics[0].publisher.matching_status.matching or proc.poll() is not None, 20.0)
        stop = threading.Event()

        def feed() -> None:
            seq = 0
            while not stop.is_set():  # estimator time 1 kHz; paced only to keep the machine free
                pub.publish(distinct_nav_state(seq, covariance=True))
                seq += 1
                stop.wait(0.001)

        thread = threading.Thread(target=feed)
        thread.start()
        try:
            out, err = proc.communicate(timeout=60)
        finally:
            stop.set()
            thread.join()
    return out, err


def test_human_lines_name_topic_type_and_values() -> None:
    out, err = _run_echo("--count", "40")
    lines = out.splitlines()
    assert len(lines) == 40, err
    assert any(line.startswith("/odom [Odometry] #") and "pos_enu=" in line for line in lines), out
    assert any(line.startswith("/imu [Imu]") and "rate_flu=" in line for line in lines), out
    assert any("[AccelWithCovarianceStamped]" in line and "alpha_flu=" in line for line in lines), out
    assert "# 40 shown;" in err and "not decoded: none" in err


def test_json_lines_carry_every_field() -> None:
    out, err = _run_echo("--count", "12", "--json")
    docs = [json.loads(line) for line in out.splitlines()]
    assert len(docs) == 12, err
    odom = next(d for d in docs if d["type"] == "nav_msgs/msg/Odometry")
    assert odom["topic"] == "/odom" and odom["sequence"] >= 1
    assert odom["message"]["header"]["frame_id"] == "map" and len(odom["message"]["pose"]["covariance"]) == 36
