"""MAVLink ODOMETRY (#331) out to an autopilot: the navigation state as external odometry, in the autopilot's clock.

What is sent (frames and covariances also in docs/consumers.md):

- ``frame_id`` / ``child_frame_id``: per autopilot, as its documentation asks for external navigation
  (PX4 "External Position Estimation": ``MAV_FRAME_LOCAL_NED`` with ``MAV_FRAME_BODY_FRD``; ArduPilot "Non-GPS
  navigation" / VISION odometry: ``MAV_FRAME_LOCAL_FRD`` with ``MAV_FRAME_BODY_FRD``). alphanav's local frame
  is north-aligned NED from the origin (configured, or the first state's position) in both cases: an
  ArduPilot ``LOCAL_FRD`` frame whose initial heading is north.
- ``x, y, z``: NED offset from the origin, m (exact, through ECEF); ``q``: ``q_nb`` (w, x, y, z), body FRD to
  NED; ``vx, vy, vz``: velocity over the Earth in the child frame (body FRD); roll/pitch/yaw speed: body rate
  relative to the local frame (the inertial rate less Earth and transport rate), FRD.
- ``pose_covariance`` (x, y, z, roll, pitch, yaw) and ``velocity_covariance`` (vx, vy, vz, rollspeed,
  pitchspeed, yawspeed): the upper triangle, row by row (21 numbers each), of ``J P J^T`` from the filter's
  error covariance ``P`` (full when published, else ``diag(std^2)``). The attitude rows map ``eps_n`` (a small
  rotation about the NED axes) to z-y-x Euler angle errors; the velocity rows are ``C_bn dv_n + C_bn [v_n x]
  eps_n``.
- ``reset_counter``: +1 (mod 256) whenever the estimate jumps: a GPS or gyro reset, an angular-accelerometer bias
  relearn coming on, the estimator aligning again, or its time going backwards.
- ``estimator_type``: ``MAV_ESTIMATOR_TYPE_GPS_INS`` while GPS-aided, ``MAV_ESTIMATOR_TYPE_NAIVE`` (inertial
  dead reckoning) otherwise; configurable.
- ``quality``: -1 when the state is not to be trusted (aligning, IMU timeout, covariance or numerical fault),
  else ``round(100 / (1 + sigma_h))`` with ``sigma_h`` the horizontal position 1-sigma in metres (100 at 0 m,
  50 at 1 m, 9 at 10 m), at least 1.
- ``time_usec``: the state's time of validity on the autopilot's boot clock. The output runs its own TIMESYNC
  exchange with the autopilot on this link (requests ``tc1 = 0``, ``ts1`` = host ns; the autopilot's answer
  carries its clock in ``tc1``): offset = ``(t1 + t4) / 2 - tc1``, the answer with the smallest round trip in
  a 10 s window (:class:`drivers.clocksync.ClockOffset`). Until the first answer no ODOMETRY is sent
  (counted ``no_timesync``) unless ``require_timesync = false``, which sends host time (for an autopilot that
  maps a companion's clock itself). The output does not answer the autopilot's own TIMESYNC requests, so the
  autopilot does not map these times a second time.

Threading: :meth:`OdometryOutput.publish` runs on the estimator's thread (a rate check and a hand-off); a thread of
its own converts, packs and writes, and reads the link for TIMESYNC answers. Signing: when configured, every
outgoing message is signed.
"""

from __future__ import annotations

import functools
import logging
import math
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Final

import numpy as np

from alphanav.drivers.base import DriverError
from alphanav.drivers.clocksync import ClockOffset
from alphanav.drivers.mavlink.config import LinkConfig, SigningConfig
from alphanav.drivers.mavlink.dialect import mavlink, new_mavlink
from alphanav.drivers.mavlink.links import Link, link_kind, open_link
from alphanav.drivers.mavlink.signing import signing_timestamp
from alphanav.estimator import earth
from alphanav.estimator.domain import any_finite, check_domains, count, setting, within
from alphanav.estimator.health import Health
from alphanav.estimator.indices import BLOCKS, N_STATES
from alphanav.estimator.state import NavState

log = logging.getLogger(__name__)

AUTOPILOTS: Final = ("px4", "ardupilot")
#: (frame_id, child_frame_id) each autopilot's documentation asks for.
FRAMES: Final = {
    "px4": (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD),
    "ardupilot": (mavlink.MAV_FRAME_LOCAL_FRD, mavlink.MAV_FRAME_BODY_FRD),
}
_FRAME_NAMES: Final = {"local_ned": mavlink.MAV_FRAME_LOCAL_NED, "local_frd": mavlink.MAV_FRAME_LOCAL_FRD}
ESTIMATOR_TYPES: Final = {
    "auto": -1,
    "naive": mavlink.MAV_ESTIMATOR_TYPE_NAIVE,
    "gps_ins": mavlink.MAV_ESTIMATOR_TYPE_GPS_INS,
    "vio": mavlink.MAV_ESTIMATOR_TYPE_VIO,
}
DROP_REASONS: Final = ("queue_full", "no_timesync", "no_time", "encode_error", "write_error", "closed")

#: Health bits that make ``quality`` -1.
_FAILED: Final = int(Health.IMU_TIMEOUT | Health.COVARIANCE_FAULT | Health.NUMERICAL_FAULT)
#: Health bits whose rising edge is a jump of the estimate (``reset_counter`` + 1).
_RESETS: Final = (Health.GPS_RESET, Health.GYRO_RESET, Health.ANGULAR_ACCEL_BIAS_RELEARN)
_TIMESYNC_MAX_RTT_S: Final = 0.5
#: Longest wait on the link per loop, s: the added latency of an ODOMETRY message at most.
_LINK_WAIT_S: Final = 0.005


def _default_link() -> LinkConfig:
    return LinkConfig(url="udpout:127.0.0.1:14540", heartbeat_interval_s=1.0, timesync_interval_s=1.0)


@dataclass(frozen=True, kw_only=True)
class OdometryOutConfig:
    """MAVLink ODOMETRY to an autopilot (``[mavlink_out]`` in the daemon's TOML). Off unless ``enabled``.

    Attributes
    ----------
    enabled : bool
    autopilot : str
        ``px4`` or ``ardupilot``: the frame ids its documentation asks for.
    link : LinkConfig
        ``udpout:HOST:PORT`` (default ``udpout:127.0.0.1:14540``), ``tcp:HOST:PORT`` or a serial device; the
        heartbeat and TIMESYNC intervals apply (TIMESYNC is needed for ``time_usec``).
    rate_hz : float
        ODOMETRY messages per second of estimator time (> 0; 50 by default; PX4 and ArduPilot take 30-50 Hz).
    frame : str
        ``""`` (the autopilot's choice), ``local_ned`` or ``local_frd``: ``frame_id`` explicitly.
    estimator_type : str
        ``auto`` (GPS_INS while GPS-aided, NAIVE dead reckoning), ``naive``, ``gps_ins`` or ``vio``.
    origin : tuple of 3 floats
        Local frame origin: latitude, longitude in degrees, height above the WGS84 ellipsoid in m; empty: the
        first state's position.
    require_timesync : bool
        Send nothing until the autopilot has answered a TIMESYNC request (see the module docstring).
    queue_depth : int
    signing : SigningConfig or None
        Sign every outgoing message.
    """

    enabled: bool = False
    autopilot: str = "px4"
    link: LinkConfig = field(default_factory=_default_link)
    rate_hz: float = setting(50.0, within(0.0, 1000.0, "Hz", lo_open=True))
    frame: str = ""
    estimator_type: str = "auto"
    origin: tuple[float, ...] = setting((), any_finite(note="lat_deg, lon_deg, height_m; empty: the first fix"))
    require_timesync: bool = True
    queue_depth: int = setting(64, count(1, 1_000_000))
    signing: SigningConfig | None = None

    def __post_init__(self) -> None:
        check_domains(self)
        if self.autopilot not in AUTOPILOTS:
            raise ValueError(f"autopilot {self.autopilot!r} is not one of {', '.join(AUTOPILOTS)}")
        if self.frame and self.frame not in _FRAME_NAMES:
            raise ValueError(f"frame {self.frame!r} is not one of {', '.join(_FRAME_NAMES)} (or empty)")
        if self.estimator_type not in ESTIMATOR_TYPES:
            raise ValueError(f"estimator_type {self.estimator_type!r} is not one of {', '.join(ESTIMATOR_TYPES)}")
        if self.origin and (len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin)):
            raise ValueError(f"origin must be [lat_deg, lon_deg, height_m] or empty, got {list(self.origin)}")
        if self.link.is_tlog:
            raise ValueError("link: url must be a live link (udpout, tcp, serial), not a log file")

    @property
    def frame_ids(self) -> tuple[int, int]:
        """(frame_id, child_frame_id)."""
        frame, child = FRAMES[self.autopilot]
        return (_FRAME_NAMES[self.frame] if self.frame else frame), child


def upper_triangle(C: np.ndarray) -> list[float]:
    """The 21 numbers of a 6x6 matrix's upper triangle, row by row (MAVLink's covariance layout)."""
    return [float(C[i, j]) for i in range(6) for j in range(i, 6)]


def euler_error_map(q_nb: tuple[float, float, float, float]) -> np.ndarray:
    """3x3 ``M^-1``: z-y-x Euler angle errors (roll, pitch, yaw) from a small NED rotation ``eps_n``.

    ``eps_n = M d(roll, pitch, yaw)`` with the columns of ``M`` the roll, pitch and yaw axes in NED: the body x
    axis after yaw and pitch, the y axis after yaw, and down. Singular at pitch +-90 deg (gimbal lock), where
    the pseudo-inverse keeps the numbers finite.
    """
    _, pitch, yaw = _euler(q_nb)
    cp, sp, cy, sy = math.cos(pitch), math.sin(pitch), math.cos(yaw), math.sin(yaw)
    M = np.array([[cp * cy, -sy, 0.0], [cp * sy, cy, 0.0], [-sp, 0.0, 1.0]])
    out: np.ndarray = np.linalg.pinv(M)
    return out


def _euler(q: tuple[float, float, float, float]) -> tuple[float, float, float]:
    w, x, y, z = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


@dataclass(frozen=True)
class OdometryFields:
    """The ODOMETRY fields of one state, before the time and the counters."""

    x: float
    y: float
    z: float
    q: tuple[float, float, float, float]
    v_b: tuple[float, float, float]
    omega_b: tuple[float, float, float]
    pose_covariance: list[float]
    velocity_covariance: list[float]
    quality: int
    gps_aided: bool


def odometry_fields(state: NavState, origin: tuple[float, float, float]) -> OdometryFields:
    """Position, attitude, velocity, rate and covariances of ``state`` in ODOMETRY's frames (module docstring)."""
    d_n = earth.ned_offset(*origin, state.lat, state.lon, state.height)
    if state.covariance is not None:
        P = np.array(state.covariance, dtype=float).reshape(N_STATES, N_STATES)
    else:
        P = np.diag(np.square(np.array(state.std, dtype=float)))
    dp, dv, eps, dw = (BLOCKS[k] for k in ("dp_n", "dv_n", "eps_n", "domega_b"))
    w, x, y, z = state.q_nb
    C_bn = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)],
            [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)],
            [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    v_n = np.array(state.v_eb_n, dtype=float)
    J_pose = np.zeros((6, N_STATES))
    J_pose[:3, dp] = np.eye(3)
    J_pose[3:, eps] = euler_error_map(state.q_nb)
    vn, ve, vd = state.v_eb_n
    J_vel = np.zeros((6, N_STATES))
    J_vel[:3, dv] = C_bn
    J_vel[:3, eps] = C_bn @ np.array([[0.0, -vd, ve], [vd, 0.0, -vn], [-ve, vn, 0.0]])
    J_vel[3:, dw] = np.eye(3)
    w_in_n = earth.omega_ie_n(state.lat) + earth.omega_en_n(state.lat, state.height, v_n)
    omega_nb_b = np.array(state.omega_ib_b, dtype=float) - C_bn @ w_in_n
    v_b = C_bn @ v_n
    sigma_h = math.sqrt(max(P[dp.start, dp.start] + P[dp.start + 1, dp.start + 1], 0.0))
    quality = -1 if state.health & _FAILED else max(1, min(100, round(100.0 / (1.0 + sigma_h))))
    return OdometryFields(
        x=float(d_n[0]),
        y=float(d_n[1]),
        z=float(d_n[2]),
        q=state.q_nb,
        v_b=(float(v_b[0]), float(v_b[1]), float(v_b[2])),
        omega_b=(float(omega_nb_b[0]), float(omega_nb_b[1]), float(omega_nb_b[2])),
        pose_covariance=upper_triangle(J_pose @ P @ J_pose.T),
        velocity_covariance=upper_triangle(J_vel @ P @ J_vel.T),
        quality=quality,
        gps_aided=not state.health & Health.DEAD_RECKONING,
    )


class _Writer:
    def __init__(self) -> None:
        self.link: Link | None = None

    def write(self, data: bytes) -> None:
        if self.link is not None:
            self.link.write(data)


class OdometryOutput:
    """ODOMETRY to one autopilot link (see the module docstring). Use as a context manager or call :meth:`close`.

    Parameters
    ----------
    config : OdometryOutConfig
    host_time : callable(state, t_recv) -> float or None
        The state's time of validity on this host's ``time.monotonic()`` clock (the daemon knows its time base);
        None when it has none (a replay): the state is not sent (``no_time``).
    link_opener : callable
        Opens the link (:func:`drivers.mavlink.links.open_link`).
    """

    def __init__(
        self,
        config: OdometryOutConfig,
        *,
        host_time: Callable[[NavState, float | None], float | None] | None = None,
        link_opener: Callable[[LinkConfig], Link] = open_link,
    ) -> None:
        link_kind(config.link.url)
        self.config = cfg = config
        self._host_time = host_time or (lambda state, _t_recv: state.time)
        self._frame_id, self._child_frame_id = cfg.frame_ids
        self._origin: tuple[float, float, float] | None = (
            (math.radians(cfg.origin[0]), math.radians(cfg.origin[1]), cfg.origin[2]) if cfg.origin else None
        )
        self._writer = _Writer()
        self._mav = new_mavlink(self._writer, system_id=cfg.link.own_system_id, component_id=cfg.link.own_component_id)
        if cfg.signing is not None:
            s = self._mav.signing
            s.secret_key = cfg.signing.secret_key()
            s.link_id = cfg.signing.link_id
            s.sign_outgoing = True
            s.timestamp = signing_timestamp(time.time())
        self._parser = new_mavlink(None, system_id=cfg.link.own_system_id, component_id=cfg.link.own_component_id)
        self.offset = ClockOffset(window_s=10.0, slew=1e-3, step_s=0.5)  # autopilot boot clock: host = ap + offset
        self._sent_ts1: dict[int, float] = {}
        #: ``host - autopilot`` clock offset, s, after each TIMESYNC answer (one attribute store: safe to read
        #: from other threads, unlike ``offset`` itself); None before the first answer.
        self.autopilot_offset_s: float | None = None
        self._interval = 1.0 / cfg.rate_hz
        self._next_due: float | None = None
        self._reset_counter = 0
        self._last_health = 0
        self._last_time: float | None = None
        self._states_in = 0
        self._accepted = 0
        self._sent = 0
        self._timesync_answers = 0
        self._done = 0
        self._dropped = dict.fromkeys(DROP_REASONS, 0)
        self._warned: set[str] = set()
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._closed = threading.Event()
        self._link = link_opener(cfg.link)
        self._writer.link = self._link
        self._thread = threading.Thread(target=self._run, name="alphanav-mavlink-odometry", daemon=True)
        self._thread.start()

    # ----------------------------------------------------------------------------------------------------------
    # The estimator's side

    def publish(self, state: NavState, t_recv_mono: float | None = None) -> bool:
        """Hand ``state`` over when ODOMETRY is due at its time; returns whether it was queued."""
        self._states_in += 1
        t = state.time
        nxt, interval = self._next_due, self._interval
        if nxt is None or t < nxt - 2.0 * interval:
            self._next_due = t + interval
        elif t < nxt - 1e-9:
            return False
        else:
            self._next_due = nxt + interval if t < nxt + interval else t + interval
        with self._lock:
            if self._closed.is_set():
                self._dropped["closed"] += 1
                return False
            self._accepted += 1
            if self._queue.qsize() >= self.config.queue_depth:
                try:
                    self._queue.get_nowait()
                    self._dropped["queue_full"] += 1
                except queue.Empty:
                    pass
            self._queue.put((state, t_recv_mono))
        return True

    # ----------------------------------------------------------------------------------------------------------
    # The output's thread

    def _run(self) -> None:
        cfg = self.config.link
        next_heartbeat = next_timesync = time.monotonic()
        while not self._closed.is_set() or not self._queue.empty():
            now = time.monotonic()
            if cfg.heartbeat_interval_s is not None and now >= next_heartbeat:
                self._write(self._heartbeat)
                next_heartbeat = now + cfg.heartbeat_interval_s
            if cfg.timesync_interval_s is not None and now >= next_timesync:
                ts1 = time.monotonic_ns()
                self._sent_ts1[ts1] = ts1 * 1e-9
                while len(self._sent_ts1) > 16:
                    self._sent_ts1.pop(next(iter(self._sent_ts1)))
                self._write(functools.partial(self._mav.timesync_send, 0, ts1))
                next_timesync = now + cfg.timesync_interval_s
            # wait on the link, not on the queue: a TIMESYNC answer is stamped when it is read, so the wait
            # bounds how late its receive time can be (and so the offset's error, with the round trip)
            self._read_link(_LINK_WAIT_S)
            while True:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                try:
                    self._send(*item)
                finally:
                    self._done += 1

    def _heartbeat(self) -> None:
        self._mav.heartbeat_send(
            mavlink.MAV_TYPE_ONBOARD_CONTROLLER, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, mavlink.MAV_STATE_ACTIVE
        )

    def _read_link(self, timeout_s: float) -> None:
        try:
            chunks = self._link.read(timeout_s)
        except DriverError as exc:
            self._warn("link", f"reading the autopilot link failed: {exc}")
            return
        for data, t4 in chunks:
            try:
                messages = self._parser.parse_buffer(data) or []
            except mavlink.MAVError:
                continue
            for msg in messages:
                if msg.get_type() == "TIMESYNC" and msg.tc1 != 0:
                    t1 = self._sent_ts1.pop(msg.ts1, None)
                    if t1 is None:
                        continue  # not an answer to one of our requests
                    rtt = t4 - t1
                    if 0.0 <= rtt <= _TIMESYNC_MAX_RTT_S:
                        self.offset.observe_round_trip((t1 + t4) / 2.0 - msg.tc1 * 1e-9, rtt, t4)
                        self.autopilot_offset_s = self.offset.estimate
                        self._timesync_answers += 1

    def _warn(self, reason: str, detail: str) -> None:
        if reason not in self._warned:
            self._warned.add(reason)
            log.warning("MAVLink ODOMETRY: %s; further ones are only counted", detail)

    def _drop(self, reason: str, detail: str) -> None:
        self._dropped[reason] += 1
        self._warn(reason, f"not sent ({reason}): {detail}")

    def _write(self, send: Callable[[], None]) -> bool:
        try:
            send()
            return True
        except DriverError as exc:
            self._drop("write_error", str(exc))
            return False

    def _counter(self, state: NavState) -> int:
        rising = state.health & ~self._last_health
        jumped = any(rising & bit for bit in _RESETS)
        if self._last_time is not None and state.time < self._last_time:
            jumped = True
        if jumped:
            self._reset_counter = (self._reset_counter + 1) % 256
        self._last_health, self._last_time = state.health, state.time
        return self._reset_counter

    def _send(self, state: NavState, t_recv: float | None) -> None:
        reset_counter = self._counter(state)
        host_t = self._host_time(state, t_recv)
        if host_t is None:
            self._drop("no_time", f"state seq {state.seq}: its time base has no host-time mapping")
            return
        offset = self.offset.estimate
        if offset is None:
            if self.config.require_timesync:
                self._drop("no_timesync", "the autopilot has not answered a TIMESYNC request yet")
                return
            offset = 0.0
        time_usec = round((host_t - offset) * 1e6)
        if time_usec <= 0:
            self._drop("no_time", f"state seq {state.seq}: before the autopilot's boot ({time_usec} us)")
            return
        if self._origin is None:
            self._origin = (state.lat, state.lon, state.height)
        try:
            f = odometry_fields(state, self._origin)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            self._drop("encode_error", f"state seq {state.seq}: {exc}")
            return
        est = ESTIMATOR_TYPES[self.config.estimator_type]
        if est < 0:
            est = mavlink.MAV_ESTIMATOR_TYPE_GPS_INS if f.gps_aided else mavlink.MAV_ESTIMATOR_TYPE_NAIVE
        ok = self._write(
            lambda: self._mav.odometry_send(
                time_usec, self._frame_id, self._child_frame_id, f.x, f.y, f.z, f.q, *f.v_b, *f.omega_b,
                f.pose_covariance, f.velocity_covariance, reset_counter, est, f.quality,
            )
        )  # fmt: skip
        if ok:
            self._sent += 1

    # ----------------------------------------------------------------------------------------------------------
    # Introspection and close

    def counters(self) -> dict[str, int]:
        """States in, accepted, ODOMETRY sent, TIMESYNC answers used, drops by reason, queued, reset counter."""
        return {
            "states_in": self._states_in,
            "accepted": self._accepted,
            "sent": self._sent,
            "timesync_answers": self._timesync_answers,
            "queued": max(0, self._accepted - self._done - self._dropped["queue_full"]),
            "reset_counter": self._reset_counter,
            **{f"dropped.{k}": v for k, v in self._dropped.items()},
        }

    def flush(self, timeout_s: float = 2.0) -> bool:
        """Wait until every queued state is sent or dropped; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while self.counters()["queued"]:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.001)
        return True

    def close(self, timeout_s: float = 2.0) -> None:
        """Send what is queued (up to ``timeout_s``), stop the thread, close the link. Idempotent."""
        with self._lock:
            if self._closed.is_set():
                return
            self._closed.set()
        self._thread.join(timeout_s)
        self._link.close()

    def __enter__(self) -> OdometryOutput:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
