"""RosPublisher: navigation states as ROS 2 topics over Zenoh, as rmw_zenoh publishes them.

A ROS 2 host running rmw_zenoh (``RMW_IMPLEMENTATION=rmw_zenoh_cpp``) connected to the same Zenoh router sees a
node (``/alphanav`` by default) with one publisher per configured topic, in ``ros2 node list`` and
``ros2 topic list``, and its subscribers decode the samples: the keys, attachments, liveliness tokens and CDR
payloads are rmw_zenoh's (:mod:`bridge.ros2.wire`, :mod:`bridge.ros2.messages`).

Threading is the native publisher's (:mod:`bridge.publisher`): :meth:`RosPublisher.publish` runs on the
estimator's thread and costs a rate check per topic and a hand-off to a bounded queue; a publishing thread
converts and serializes the state once for every topic due and puts the samples. When the queue is full the
oldest state is dropped and counted (``queue_full``). Each topic has its own rate, in estimator time (a replay
publishes the same states at any speed).

Connection: by default its own Zenoh session, a client of the router on ``tcp/127.0.0.1:7447`` (the default of
rmw_zenoh's router ``rmw_zenohd``); ``session = "shared"`` uses the daemon's native session instead.
"""

from __future__ import annotations

import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import zenoh

from alphanav.estimator.domain import above, any_finite, check_domains, count, setting
from alphanav.estimator.state import NavState

from ..session import SessionConfig
from ..timeref import ClockReference
from .frames import EnuOrigin
from .messages import ACCEL, DIAGNOSTICS, IMU, MESSAGE_TYPES, NAVSATFIX, ODOMETRY, FrameIds, RosMessages
from .px4 import PX4_ODOMETRY, Px4Odometry
from .wire import (
    DISTROS,
    RELIABILITY,
    NodeIdentity,
    attachment,
    gid_of,
    join_name,
    qos_chunk,
    topic_key,
    validate_name,
)

log = logging.getLogger(__name__)

#: rmw_zenohd's default listen endpoint: where a ROS 2 host's router is.
ROUTER_ENDPOINT: Final = "tcp/127.0.0.1:7447"
#: Message types a topic may have: the ROS messages, and PX4's VehicleOdometry (experimental, :mod:`.px4`).
TOPIC_TYPES: Final = (*MESSAGE_TYPES, PX4_ODOMETRY)
SESSION_CHOICES: Final = ("own", "shared")
DROP_REASONS: Final = ("queue_full", "encode_error", "put_error", "closed")


@dataclass(frozen=True, kw_only=True)
class TopicConfig:
    """One ROS topic: its message type, name and rate.

    Attributes
    ----------
    type : str
        ``nav_msgs/msg/Odometry``, ``sensor_msgs/msg/NavSatFix``, ``sensor_msgs/msg/Imu``,
        ``geometry_msgs/msg/AccelWithCovarianceStamped``, ``diagnostic_msgs/msg/DiagnosticArray``, or
        (experimental, for PX4's zenoh module) ``px4_msgs/msg/VehicleOdometry`` on ``/fmu/in/vehicle_visual_odometry``
        or ``/fmu/in/vehicle_mocap_odometry``.
    name : str
        Topic name: absolute (``/diagnostics``) or relative to the node's namespace (``odom``).
    rate_hz : float
        At most this many messages per second of estimator time (> 0); the decimation of this topic.
    """

    type: str
    name: str
    rate_hz: float = field(metadata={"domain": above(0.0, "Hz")})  # required: no default

    def __post_init__(self) -> None:
        check_domains(self)
        if self.type not in TOPIC_TYPES:
            raise ValueError(f"type {self.type!r} is not a message type alphanav publishes: {', '.join(TOPIC_TYPES)}")
        relative = self.name if self.name.startswith("/") else "/" + self.name
        validate_name("name", relative)


def _default_topics() -> tuple[TopicConfig, ...]:
    return (
        TopicConfig(type=ODOMETRY, name="odom", rate_hz=50.0),
        TopicConfig(type=NAVSATFIX, name="fix", rate_hz=10.0),
        TopicConfig(type=IMU, name="imu", rate_hz=100.0),
        TopicConfig(type=ACCEL, name="angular_acceleration", rate_hz=100.0),
        TopicConfig(type=DIAGNOSTICS, name="/diagnostics", rate_hz=1.0),
    )


def _router_session() -> SessionConfig:
    return SessionConfig(mode="client", connect=(ROUTER_ENDPOINT,))


@dataclass(frozen=True, kw_only=True)
class RosConfig:
    """The ROS 2 output (``[ros2]`` in the daemon's TOML). Off unless ``enabled``.

    Attributes
    ----------
    enabled : bool
    domain_id : int
        ROS_DOMAIN_ID, 0..232 (the first chunk of every key).
    distro : str
        ``humble`` (type hash ``TypeHashNotSupported``), ``jazzy``, ``kilted`` or ``rolling`` (``RIHS01_...``).
    node, namespace, enclave : str
        The node's name (one token), namespace and security enclave (absolute ROS names).
    world_frame, child_frame, navsat_frame : str
        Frame ids: Odometry's header (ENU world) and child (FLU body), NavSatFix's header.
    origin : tuple of 3 floats
        World frame origin: latitude and longitude in degrees, height above the WGS84 ellipsoid in m; empty:
        the first state's position.
    reliability : str
        ``reliable`` (ROS's default; congestion control block) or ``best_effort`` (drop).
    depth : int
        History depth announced in the publisher's QoS (keep last).
    queue_depth : int
        States waiting for the publishing thread before the oldest is dropped.
    session : str
        ``own``: a Zenoh session of its own from ``zenoh`` (default: client of the router on
        tcp/127.0.0.1:7447); ``shared``: the daemon's native session.
    zenoh : SessionConfig
    topics : tuple of TopicConfig
    """

    enabled: bool = False
    domain_id: int = setting(0, count(0, 232, note="ROS_DOMAIN_ID"))
    distro: str = "jazzy"
    node: str = "alphanav"
    namespace: str = "/"
    enclave: str = "/"
    world_frame: str = "map"
    child_frame: str = "base_link"
    navsat_frame: str = "base_link"
    origin: tuple[float, ...] = setting((), any_finite(note="lat_deg, lon_deg, height_m; empty: the first fix"))
    reliability: str = "reliable"
    depth: int = setting(10, count(1, 100_000))
    queue_depth: int = setting(256, count(1, 1_000_000))
    session: str = "own"
    zenoh: SessionConfig = field(default_factory=_router_session)
    topics: tuple[TopicConfig, ...] = field(default_factory=_default_topics)

    def __post_init__(self) -> None:
        check_domains(self)
        if self.distro not in DISTROS:
            raise ValueError(f"distro {self.distro!r} is not one of {', '.join(DISTROS)}")
        validate_name("node", self.node, absolute=False)
        validate_name("namespace", self.namespace)
        validate_name("enclave", self.enclave)
        for name in ("world_frame", "child_frame", "navsat_frame"):
            value = getattr(self, name)
            if not value or not value.isprintable() or any(c.isspace() for c in value):
                raise ValueError(f"{name} must be a non-empty frame id without spaces, got {value!r}")
        if self.origin and (len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin)):
            raise ValueError(f"origin must be [lat_deg, lon_deg, height_m] or empty, got {list(self.origin)}")
        if self.origin and not (-90.0 <= self.origin[0] <= 90.0 and -180.0 <= self.origin[1] <= 180.0):
            raise ValueError(f"origin latitude/longitude out of range: {list(self.origin)}")
        if self.reliability not in RELIABILITY:
            raise ValueError(f"reliability {self.reliability!r} is not one of {', '.join(RELIABILITY)}")
        if self.session not in SESSION_CHOICES:
            raise ValueError(f"session {self.session!r} is not one of {', '.join(SESSION_CHOICES)}")
        seen: set[str] = set()
        for t in self.topics:
            full = self.topic_name(t)
            if full in seen:
                raise ValueError(f"topics: {full} appears twice")
            seen.add(full)

    def topic_name(self, topic: TopicConfig) -> str:
        """The fully qualified name of ``topic``."""
        return join_name(self.namespace, topic.name)


class _RateGate:
    """At most ``rate_hz`` per second of estimator time, on a fixed grid (as the native publisher decimates)."""

    __slots__ = ("_interval", "_next")

    def __init__(self, rate_hz: float) -> None:
        self._interval = 1.0 / rate_hz
        self._next: float | None = None

    def due(self, t: float) -> bool:
        interval, nxt = self._interval, self._next
        if nxt is None or t < nxt - 2.0 * interval:  # first state, or time went back (reset, new replay)
            self._next = t + interval
            return True
        if t < nxt - 1e-9:
            return False
        self._next = nxt + interval if t < nxt + interval else t + interval
        return True


@dataclass
class _Topic:
    config: TopicConfig
    name: str
    key: str
    token_key: str
    gid: bytes
    gate: _RateGate
    publisher: Any = None
    seq: int = 0
    published: int = 0


_STOP: Final = object()


class RosPublisher:
    """The ROS 2 topics of :class:`RosConfig` on ``session``. Use as a context manager or call :meth:`close`.

    Parameters
    ----------
    session : zenoh.Session
        Open; the caller closes it after the publisher.
    config : RosConfig
    clock : ClockReference, optional
        Maps the states' time to Unix time for ``header.stamp``; without it (or without a mapping) the stamp is
        the state's ``time``.
    hardware_id : str
        ``DiagnosticStatus.hardware_id``.
    extra_diagnostics : callable returning a dict of str, optional
        More key-value pairs for the diagnostics (called on the publishing thread).
    autopilot_time : callable(state, t_recv) -> float or None, optional
        PX4 VehicleOdometry topics: the state's time on the autopilot's clock, s (:mod:`bridge.ros2.px4`).
    """

    def __init__(
        self,
        session: zenoh.Session,
        config: RosConfig,
        *,
        clock: ClockReference | None = None,
        hardware_id: str = "",
        extra_diagnostics: Callable[[], dict[str, str]] | None = None,
        autopilot_time: Callable[[NavState, float | None], float | None] | None = None,
    ) -> None:
        self.config = cfg = config
        self.clock = clock
        self._extra = extra_diagnostics
        origin = (
            EnuOrigin(math.radians(cfg.origin[0]), math.radians(cfg.origin[1]), cfg.origin[2]) if cfg.origin else None
        )
        self.messages = RosMessages(
            FrameIds(world=cfg.world_frame, child=cfg.child_frame, navsat=cfg.navsat_frame),
            origin=origin,
            distro=cfg.distro,
            hardware_id=hardware_id,
        )
        self.node = NodeIdentity(
            domain_id=cfg.domain_id,
            zid=str(session.info.zid()),
            name=cfg.node,
            namespace=cfg.namespace,
            enclave=cfg.enclave,
        )
        self._px4 = (
            Px4Odometry(self.messages.store, autopilot_time=autopilot_time)
            if any(t.type == PX4_ODOMETRY for t in cfg.topics)
            else None
        )  # registers the PX4 type before its key (with its hash) is made
        qos = qos_chunk(reliability=cfg.reliability, depth=cfg.depth)
        self.topics: list[_Topic] = []
        for entity_id, t in enumerate(cfg.topics, start=1):
            name = cfg.topic_name(t)
            token_key = self.node.publisher_token(entity_id, name, t.type, cfg.distro, qos)
            self.topics.append(
                _Topic(
                    config=t,
                    name=name,
                    key=topic_key(cfg.domain_id, name, t.type, cfg.distro),
                    token_key=token_key,
                    gid=gid_of(token_key),
                    gate=_RateGate(t.rate_hz),
                )
            )
        self._states_in = 0
        self._accepted = 0
        self._dropped = dict.fromkeys(DROP_REASONS, 0)
        self._warned: set[str] = set()
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._closed = False
        self._done = 0  # states the publishing thread has finished with (written by that thread only)
        self._undeclare: list[Callable[[], None]] = []
        congestion = zenoh.CongestionControl.BLOCK if cfg.reliability == "reliable" else zenoh.CongestionControl.DROP
        try:
            node_token = session.liveliness().declare_token(self.node.node_token())
            self._undeclare.append(node_token.undeclare)
            for topic in self.topics:
                topic.publisher = session.declare_publisher(topic.key, congestion_control=congestion)
                self._undeclare.append(topic.publisher.undeclare)
                token = session.liveliness().declare_token(topic.token_key)
                self._undeclare.append(token.undeclare)
        except zenoh.ZError:
            self._undeclare_all()
            raise
        self._thread = threading.Thread(target=self._run, name="alphanav-ros2", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------------------------------------------------
    # The estimator's side

    def publish(self, state: NavState, t_recv_mono: float | None = None) -> bool:
        """Hand ``state`` over if any topic is due at its time; returns whether it was queued."""
        self._states_in += 1
        t = state.time
        due = tuple(topic for topic in self.topics if topic.gate.due(t))
        if not due:
            return False
        with self._lock:
            if self._closed:
                self._dropped["closed"] += 1
                return False
            self._accepted += 1
            q = self._queue
            if q.qsize() >= self.config.queue_depth:
                try:
                    q.get_nowait()
                    self._dropped["queue_full"] += 1
                except queue.Empty:
                    pass
            q.put((state, t_recv_mono, due))
        return True

    # ----------------------------------------------------------------------------------------------------------
    # The publishing thread

    def _run(self) -> None:
        q = self._queue
        while True:
            item = q.get()
            if item is _STOP:
                return
            try:
                self._send(*item)
            finally:
                self._done += 1

    def _drop(self, reason: str, detail: str) -> None:
        self._dropped[reason] += 1
        if reason not in self._warned:
            self._warned.add(reason)
            log.warning("ROS 2 message dropped (%s): %s; further drops of this reason are only counted", reason, detail)

    def _send(self, state: NavState, t_recv_mono: float | None, due: tuple[_Topic, ...]) -> None:
        unix = self.clock.to_unix(state.time, t_recv_mono) if self.clock is not None else None
        t_stamp = state.time if unix is None else unix
        try:
            prepared = self.messages.prepare(state)
        except (ValueError, TypeError, ArithmeticError) as exc:
            self._drop("encode_error", f"state seq {state.seq}: {exc}")
            return
        for topic in due:
            msgtype = topic.config.type
            try:
                if msgtype == PX4_ODOMETRY and self._px4 is not None:
                    payload = self._px4.encode(state, prepared.position_enu, t_recv_mono)
                else:
                    extra = self._extra() if (msgtype == DIAGNOSTICS and self._extra is not None) else None
                    payload = self.messages.encode(msgtype, prepared, t_stamp, extra)
            except (ValueError, TypeError, ArithmeticError, KeyError) as exc:
                self._drop("encode_error", f"{topic.name} seq {state.seq}: {exc}")
                continue
            topic.seq += 1
            try:
                topic.publisher.put(payload, attachment=attachment(topic.seq, time.time_ns(), topic.gid))
            except zenoh.ZError as exc:
                self._drop("put_error", f"{topic.name}: {exc}")
                continue
            topic.published += 1

    # ----------------------------------------------------------------------------------------------------------
    # Introspection and close

    def _pending(self) -> int:
        return max(0, self._accepted - self._done - self._dropped["queue_full"])

    def counters(self) -> dict[str, int]:
        """States in, accepted, drops by reason, queued, and messages published per topic (``published.odom``)."""
        out = {
            "states_in": self._states_in,
            "accepted": self._accepted,
            "queued": self._pending(),
            **{f"dropped.{k}": v for k, v in self._dropped.items()},
        }
        # topic /uav1/odom -> published.uav1.odom: a plain key in logs and status (no '/')
        out.update({f"published.{t.name.strip('/').replace('/', '.')}": t.published for t in self.topics})
        return out

    def flush(self, timeout_s: float = 2.0) -> bool:
        """Wait until every queued state is published or dropped; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while self._pending() > 0:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.001)
        return True

    def close(self, timeout_s: float = 2.0) -> None:
        """Publish what is queued (up to ``timeout_s``), then undeclare everything. Idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            self._queue.put(_STOP)
        self._thread.join(timeout_s)
        self._undeclare_all()

    def _undeclare_all(self) -> None:
        while self._undeclare:
            undeclare = self._undeclare.pop()
            try:
                undeclare()
            except zenoh.ZError as exc:
                log.debug("undeclare: %s", exc)

    def __enter__(self) -> RosPublisher:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
