"""rmw_zenoh's wire conventions: data keys, type names and hashes, the attachment, liveliness tokens, GIDs.

As rmw_zenoh_cpp builds them (``liveliness_utils.cpp``, ``attachment_helpers.cpp``; ros2/rmw_zenoh):

- data key: ``<domain_id>/<topic without leading or trailing '/'>/<DDS type name>/<type hash>``, for example
  ``0/alphanav/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_3cc9...``. The type hash is ``RIHS01_`` and the
  SHA-256 of the type description (REP-2011), as ROS computes it from Iron on; Humble's rmw_zenoh writes
  ``TypeHashNotSupported`` instead.
- attachment of every sample (rmw_zenoh drops a sample without one), zenoh-ext serialization: ``int64`` sequence
  number, ``int64`` source timestamp (Unix ns, at publication), then the 16-byte GID as a sequence: its length
  (one LEB128 byte, 16) and the bytes. 33 bytes.
- liveliness tokens: ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<NN|MP>/<enclave>/<namespace>/<node>``,
  and for a publisher ``/<topic>/<type>/<hash>/<qos>`` after that; every ``/`` inside a name becomes ``%`` (the
  root namespace and enclave ``/`` are ``%``). ``<qos>`` lists reliability, durability, history and depth,
  deadline, lifespan and liveliness, each empty when equal to ROS's default profile.
- an entity's GID is the XXH3-128 hash of its liveliness key expression (low 64 bits, then high, little endian).

ROS names (topics, nodes, namespaces) are checked with ROS's rules (``rcl`` ``validate_topic_name``): letters,
digits, ``_`` and ``/``; no empty token, no token starting with a digit, no ``//``, no trailing ``/``; ``~`` and
substitutions are not supported here. A name that passes is a valid sequence of Zenoh key chunks.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from functools import cache
from typing import Any, Final

import xxhash

ADMIN_SPACE: Final = "@ros2_lv"
TYPE_HASH_NOT_SUPPORTED: Final = "TypeHashNotSupported"
#: Distros whose rmw_zenoh writes the RIHS01 hash; Humble's writes TypeHashNotSupported.
DISTROS: Final = ("humble", "jazzy", "kilted", "rolling")
GID_SIZE: Final = 16

_ATTACHMENT: Final = struct.Struct("<qqB16s")
_TOKEN: Final = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

# ROS's default QoS profile (rmw_qos_profile_default): reliable, volatile, keep last 10. rmw_zenoh writes a
# field of the QoS key chunk only where the entity's QoS differs from it.
RELIABILITY: Final = {"reliable": 1, "best_effort": 2}
_DEFAULT_RELIABILITY, _DEFAULT_DEPTH = 1, 10


class RosNameError(ValueError):
    """A topic, node or namespace name that ROS (and so rmw_zenoh) would refuse."""


def validate_name(what: str, name: str, *, absolute: bool = True) -> str:
    """Return ``name`` if it is a valid fully qualified ROS name (``/a/b``); else raise :class:`RosNameError`.

    With ``absolute=False``, a single relative token (a node name).
    """
    if not isinstance(name, str) or not name:
        raise RosNameError(f"{what} must be a non-empty string, got {name!r}")
    if not absolute:
        if not _TOKEN.fullmatch(name):
            raise RosNameError(
                f"{what} {name!r} is not a valid ROS node name: letters, digits and '_', not starting with a digit"
            )
        return name
    if name == "/":
        return name
    if not name.startswith("/"):
        raise RosNameError(f"{what} {name!r} must be absolute (start with '/'), for example '/alphanav/odom'")
    if name.endswith("/"):
        raise RosNameError(f"{what} {name!r} must not end with '/'")
    for token in name[1:].split("/"):
        if not token:
            raise RosNameError(f"{what} {name!r} contains '//' (an empty token)")
        if not _TOKEN.fullmatch(token):
            raise RosNameError(
                f"{what} {name!r}: token {token!r} is not valid: letters, digits and '_', not starting with a digit"
            )
    return name


def join_name(namespace: str, name: str) -> str:
    """A topic name under a namespace: absolute names stay, relative ones go under ``namespace``."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def dds_type_name(msgtype: str) -> str:
    """``nav_msgs/msg/Odometry`` -> ``nav_msgs::msg::dds_::Odometry_`` (the name rmw_zenoh puts on the wire)."""
    pkg, kind, name = msgtype.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


@cache
def type_hash(msgtype: str, distro: str) -> str:
    """The type hash chunk of ``msgtype`` for ``distro``: ``RIHS01_<sha256>`` (rosbags' REP-2011 computation), or
    ``TypeHashNotSupported`` for Humble."""
    if distro == "humble":
        return TYPE_HASH_NOT_SUPPORTED
    return typestore(distro).hash_rihs01(msgtype)


@cache
def typestore(distro: str) -> Any:  # rosbags' Typestore
    """rosbags' message definitions of ``distro`` (the serializers and hashes use them)."""
    from rosbags.typesys import Stores, get_typestore

    if distro not in DISTROS:
        raise ValueError(f"ROS distro {distro!r} is not one of {', '.join(DISTROS)}")
    store = {"humble": Stores.ROS2_HUMBLE, "jazzy": Stores.ROS2_JAZZY, "kilted": Stores.ROS2_KILTED}.get(
        distro, Stores.LATEST
    )
    return get_typestore(store)


def topic_key(domain_id: int, topic: str, msgtype: str, distro: str) -> str:
    """The data key expression of ``topic`` (fully qualified) of ``msgtype``."""
    return f"{domain_id}/{topic.strip('/')}/{dds_type_name(msgtype)}/{type_hash(msgtype, distro)}"


def mangle(name: str) -> str:
    """A ROS name as one key chunk: every ``/`` becomes ``%``."""
    return name.replace("/", "%")


def qos_chunk(*, reliability: str = "reliable", depth: int = _DEFAULT_DEPTH) -> str:
    """rmw_zenoh's QoS key chunk of a volatile, keep-last publisher with default deadline, lifespan, liveliness."""
    rel = RELIABILITY[reliability]
    r = "" if rel == _DEFAULT_RELIABILITY else str(rel)
    d = "" if depth == _DEFAULT_DEPTH else str(depth)
    return f"{r}::,{d}:,:,:,,"


@dataclass(frozen=True, kw_only=True)
class NodeIdentity:
    """The ROS node alphanav appears as: domain, session id, node id, namespace, name, enclave."""

    domain_id: int
    zid: str
    name: str
    namespace: str = "/"
    enclave: str = "/"
    node_id: int = 0

    def _head(self, entity_id: int, kind: str) -> str:
        return (
            f"{ADMIN_SPACE}/{self.domain_id}/{self.zid}/{self.node_id}/{entity_id}/{kind}/"
            f"{mangle(self.enclave)}/{mangle(self.namespace)}/{self.name}"
        )

    def node_token(self) -> str:
        """Liveliness key expression of the node (``NN``)."""
        return self._head(self.node_id, "NN")

    def publisher_token(self, entity_id: int, topic: str, msgtype: str, distro: str, qos: str) -> str:
        """Liveliness key expression of a publisher (``MP``) of ``topic`` (fully qualified)."""
        return (
            f"{self._head(entity_id, 'MP')}/{mangle(topic)}/{dds_type_name(msgtype)}/{type_hash(msgtype, distro)}/{qos}"
        )


def gid_of(liveliness_key: str) -> bytes:
    """The 16-byte GID rmw_zenoh derives from an entity's liveliness key expression (XXH3-128)."""
    h = xxhash.xxh3_128_intdigest(liveliness_key.encode())
    return struct.pack("<QQ", h & 0xFFFFFFFFFFFFFFFF, h >> 64)


def attachment(sequence: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """The attachment of one sample (33 bytes, see the module docstring)."""
    return _ATTACHMENT.pack(sequence, source_timestamp_ns, GID_SIZE, gid)


def parse_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence, source timestamp ns, GID) of an attachment; ValueError if it is not rmw_zenoh's layout."""
    if len(data) != _ATTACHMENT.size:
        raise ValueError(f"attachment of {len(data)} bytes, rmw_zenoh's has {_ATTACHMENT.size}")
    seq, ts, n, gid = _ATTACHMENT.unpack(data)
    if n != GID_SIZE:
        raise ValueError(f"attachment GID length {n}, expected {GID_SIZE}")
    return seq, ts, gid
