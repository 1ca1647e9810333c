"""``alphanav echo --ros``: every ROS 2 message of a domain on rmw_zenoh's keys, decoded, one line each.

::

    alphanav echo --ros --connect tcp/127.0.0.1:7447 --mode client          # through a router (rmw_zenohd)
    alphanav echo --ros --domain 0 --json --count 10                        # JSON lines

A line names the topic, the type, the attachment's sequence number and the message's main values in ROS frames
(Odometry: ENU position and yaw, FLU velocity; NavSatFix: degrees and status; Imu: FLU rate; the angular
acceleration; diagnostics: level and message). ``--json`` writes every field of the message instead.
"""

from __future__ import annotations

import argparse
import json
import math
import queue
import sys
import time
from typing import Any

from alphanav.bridge.ros2.listen import RosListener, RosSample
from alphanav.bridge.session import SessionConfigError, SessionError, open_session


def _to_jsonable(msg: Any) -> Any:
    fields = getattr(msg, "__dataclass_fields__", None)
    if fields is not None:
        return {k: _to_jsonable(getattr(msg, k)) for k in fields if k != "__msgtype__"}
    if hasattr(msg, "tolist"):
        return msg.tolist()
    if isinstance(msg, list):
        return [_to_jsonable(m) for m in msg]
    return msg


def describe(s: RosSample) -> str:
    """A one-line human view of a decoded sample."""
    m = s.message
    head = f"{s.topic} [{s.msgtype.rsplit('/', 1)[-1]}] #{s.sequence}"
    if s.msgtype == "nav_msgs/msg/Odometry":
        p, q, v = m.pose.pose.position, m.pose.pose.orientation, m.twist.twist.linear
        yaw = math.degrees(math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z)))
        sd = math.sqrt(max(m.pose.covariance[0], 0.0))
        return (
            f"{head} {m.header.frame_id}->{m.child_frame_id} pos_enu=({p.x:+.2f},{p.y:+.2f},{p.z:+.2f}) m "
            f"(1-sigma E {sd:.2f} m) yaw_enu={yaw:+.1f} deg v_flu=({v.x:+.2f},{v.y:+.2f},{v.z:+.2f}) m/s"
        )
    if s.msgtype == "sensor_msgs/msg/NavSatFix":
        return f"{head} lat={m.latitude:.7f} lon={m.longitude:.7f} h={m.altitude:.2f} m status={m.status.status}"
    if s.msgtype == "sensor_msgs/msg/Imu":
        w = m.angular_velocity
        return f"{head} rate_flu=({w.x:+.3f},{w.y:+.3f},{w.z:+.3f}) rad/s"
    if s.msgtype == "geometry_msgs/msg/AccelWithCovarianceStamped":
        a = m.accel.accel.angular
        return f"{head} alpha_flu=({a.x:+.2f},{a.y:+.2f},{a.z:+.2f}) rad/s^2"
    if s.msgtype == "diagnostic_msgs/msg/DiagnosticArray":
        return "; ".join(f"{head} level={st.level} {st.name}: {st.message}" for st in m.status) or head
    return head


def run(args: argparse.Namespace, session_config: Any) -> int:
    """Run ``alphanav echo --ros``; returns the exit status."""
    try:
        session = open_session(session_config)
    except (SessionConfigError, SessionError) as exc:
        print(f"alphanav echo: {exc}", file=sys.stderr)
        return 2
    samples: queue.SimpleQueue[RosSample] = queue.SimpleQueue()
    listener = RosListener(session, args.domain, samples.put)
    print(f"# listening on ROS domain {args.domain} ({args.domain}/**)", file=sys.stderr, flush=True)
    deadline = time.monotonic() + args.duration if args.duration > 0 else math.inf
    shown = 0
    try:
        while (args.count <= 0 or shown < args.count) and time.monotonic() < deadline:
            try:
                s = samples.get(timeout=0.2)
            except queue.Empty:
                continue
            if args.json:
                line = {"topic": s.topic, "type": s.msgtype, "sequence": s.sequence, "message": _to_jsonable(s.message)}
                print(json.dumps(line), flush=True)
            else:
                print(describe(s), flush=True)
            shown += 1
    except KeyboardInterrupt:
        pass
    finally:
        listener.close()
        session.close()
    rejected = ", ".join(f"{k} {v}" for k, v in sorted(listener.rejected.items())) or "none"
    print(
        f"# {shown} shown; {listener.received} ROS messages decoded, not decoded: {rejected}",
        file=sys.stderr,
        flush=True,
    )
    return 0
