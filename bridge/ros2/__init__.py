"""ROS 2 over Zenoh, as rmw_zenoh publishes it: a ROS 2 host with rmw_zenoh reads alphanav's states unchanged.

- :mod:`bridge.ros2.frames`: NED/FRD to ENU/FLU (REP-103/105), covariances rotated from the filter's.
- :mod:`bridge.ros2.messages`: the messages (Odometry, NavSatFix, Imu, AccelWithCovarianceStamped,
  DiagnosticArray) as CDR: rosbags' serializer as the reference, precompiled layouts as the fast path.
- :mod:`bridge.ros2.wire`: rmw_zenoh's keys, type hashes, attachment, liveliness tokens and GIDs; ROS names.
- :mod:`bridge.ros2.publisher`: :class:`~bridge.ros2.publisher.RosPublisher`, its configuration and thread.
"""
