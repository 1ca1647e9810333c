"""The ROS 2 cost benchmark measures every figure it reports (tiny sizes; no timing is asserted)."""

from __future__ import annotations

import math

from alphanav.tools.bench.ros2_cost import bench_ros2


def test_every_figure_is_a_positive_time() -> None:
    r = bench_ros2(n_states=40, repeats=1)
    keys = [k for k in r if k.endswith(("/full_covariance", "/std_only"))]
    assert len(keys) == 6
    keys.append("publish_handoff_us")
    for k in keys:
        assert isinstance(r[k], float) and math.isfinite(r[k]) and r[k] > 0, k
    assert r["message_types"] == [
        "nav_msgs/msg/Odometry",
        "sensor_msgs/msg/Imu",
        "sensor_msgs/msg/NavSatFix",
        "geometry_msgs/msg/AccelWithCovarianceStamped",
    ]
