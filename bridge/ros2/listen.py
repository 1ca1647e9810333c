"""A subscriber of rmw_zenoh-format topics that decodes what it receives (``alphanav echo --ros``).

It subscribes to every data key of a ROS domain (``<domain_id>/**``), names each sample's topic and type from its
key (``0/uav1/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_...``), decodes the CDR payload with rosbags and the
attachment (:func:`bridge.ros2.wire.parse_attachment`). Samples of types rosbags does not know, and payloads or
attachments that do not decode, are counted by reason, never raised.
"""

from __future__ import annotations

import contextlib
import threading
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import zenoh

from .wire import parse_attachment, typestore


@dataclass(frozen=True)
class RosSample:
    """One decoded sample."""

    topic: str
    msgtype: str
    type_hash: str
    sequence: int
    source_timestamp_ns: int
    gid: bytes
    message: Any


def ros_type_of(dds_name: str) -> str:
    """``nav_msgs::msg::dds_::Odometry_`` -> ``nav_msgs/msg/Odometry``; ValueError for another form."""
    parts = dds_name.split("::")
    if len(parts) != 4 or parts[2] != "dds_" or not parts[3].endswith("_"):
        raise ValueError(f"{dds_name!r} is not a DDS type name of the form pkg::msg::dds_::Name_")
    return f"{parts[0]}/{parts[1]}/{parts[3][:-1]}"


class RosListener:
    """Decoded ROS samples of one domain, handed to ``callback`` on Zenoh's thread. Close with :meth:`close`.

    Parameters
    ----------
    session : zenoh.Session
    domain_id : int
    callback : callable(RosSample)
    distro : str
        Whose message definitions decode the payloads.
    """

    def __init__(
        self, session: zenoh.Session, domain_id: int, callback: Callable[[RosSample], None], *, distro: str = "jazzy"
    ) -> None:
        self._store = typestore(distro)
        self._callback = callback
        self._lock = threading.Lock()
        #: Samples not decoded, by reason: ``bad_key``, ``unknown_type``, ``bad_attachment``, ``bad_payload``.
        self.rejected: Counter[str] = Counter()
        self.received = 0
        self._sub = session.declare_subscriber(f"{domain_id}/**", self._on_sample)

    def _reject(self, reason: str) -> None:
        with self._lock:
            self.rejected[reason] += 1

    def _on_sample(self, sample: zenoh.Sample) -> None:
        parts = str(sample.key_expr).split("/")
        if len(parts) < 4:
            self._reject("bad_key")
            return
        try:
            msgtype = ros_type_of(parts[-2])
        except ValueError:
            self._reject("bad_key")
            return
        if msgtype not in self._store.types:
            self._reject("unknown_type")
            return
        att = sample.attachment
        try:
            seq, ts, gid = parse_attachment(att.to_bytes() if att is not None else b"")
        except ValueError:
            self._reject("bad_attachment")
            return
        try:
            msg = self._store.deserialize_cdr(sample.payload.to_bytes(), msgtype)
        except Exception:  # rosbags raises several kinds for a payload that is not the type's CDR
            self._reject("bad_payload")
            return
        with self._lock:
            self.received += 1
        self._callback(RosSample("/" + "/".join(parts[1:-2]), msgtype, parts[-1], seq, ts, gid, msg))

    def close(self) -> None:
        """Undeclare the subscriber."""
        with contextlib.suppress(zenoh.ZError):
            self._sub.undeclare()
