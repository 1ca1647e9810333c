"""The ROS 2 messages of a navigation state, as CDR (little endian, with its 4-byte encapsulation header).

Two ways to the same bytes:

- the reference: rosbags' message classes and its CDR serializer (``Typestore.serialize_cdr``), a maintained
  implementation of ROS 2's wire format, for every message (:meth:`RosMessages.reference`);
- the fast path for the fixed-layout messages published at tens to hundreds of Hz (``Odometry``, ``Imu``,
  ``NavSatFix``, ``AccelWithCovarianceStamped``): their layout is fixed once the frame ids are known, so it is
  precompiled into one ``struct.Struct`` each at start-up (:class:`_Layout`); a test checks it byte for byte
  against rosbags for many states. rosbags alone costs about 60 us per Odometry (building the message objects
  and serializing them); the precompiled layout a few us plus the frame conversion.

``DiagnosticArray`` (variable length, at the health rate) always goes through rosbags.

What each message carries (frames and covariances: :mod:`bridge.ros2.frames`, docs/consumers.md):

- ``nav_msgs/msg/Odometry``: ``header.frame_id`` the world frame (ENU, origin configurable, default the first
  state's position), ``child_frame_id`` the body (FLU); pose (ENU position from the origin, FLU->ENU
  orientation), twist in the child frame (velocity over the Earth, body rate relative to the world frame);
  both 6x6 covariances rotated from the filter's.
- ``sensor_msgs/msg/NavSatFix``: latitude and longitude in degrees, altitude = height above the WGS84 ellipsoid,
  ENU position covariance, ``COVARIANCE_TYPE_KNOWN``; status ``STATUS_FIX`` while GPS-aided, ``STATUS_NO_FIX``
  while dead reckoning (the position is then the inertial solution: read Odometry for it).
- ``sensor_msgs/msg/Imu``: orientation FLU->ENU and its covariance, the IMU's inertial angular rate (bias
  corrected) in FLU and its covariance. The state carries no specific force, so ``linear_acceleration`` is zero
  with ``linear_acceleration_covariance[0] = -1``: ROS's "no estimate" marker.
- ``geometry_msgs/msg/AccelWithCovarianceStamped``: the angular acceleration (FLU, child frame) that AINS and
  AAINS measure directly; its covariance block is the angular-accelerometer bias estimate's (white sensor noise
  not included); the linear part is zero with -1 on its diagonal (not provided).
- ``diagnostic_msgs/msg/DiagnosticArray``: one status, level OK / WARN / ERROR from the health bits, with mode,
  sequence, health names and test ratios as key-value pairs.
"""

from __future__ import annotations

import math
import operator
import struct
from dataclasses import dataclass
from typing import Any, Final

import numpy as np

from alphanav.estimator.health import Health
from alphanav.estimator.indices import BLOCKS, N_STATES
from alphanav.estimator.state import NavState

from . import frames
from .frames import EnuOrigin
from .wire import typestore

CDR_LE_HEADER: Final = b"\x00\x01\x00\x00"

ODOMETRY: Final = "nav_msgs/msg/Odometry"
NAVSATFIX: Final = "sensor_msgs/msg/NavSatFix"
IMU: Final = "sensor_msgs/msg/Imu"
ACCEL: Final = "geometry_msgs/msg/AccelWithCovarianceStamped"
DIAGNOSTICS: Final = "diagnostic_msgs/msg/DiagnosticArray"
MESSAGE_TYPES: Final = (ODOMETRY, NAVSATFIX, IMU, ACCEL, DIAGNOSTICS)

STATUS_NO_FIX, STATUS_FIX = -1, 0
SERVICE_GPS = 1
COVARIANCE_TYPE_KNOWN = 3
DIAG_OK, DIAG_WARN, DIAG_ERROR = 0, 1, 2

#: Health bits that make the diagnostic level ERROR (the state is not to be trusted); any other bit is WARN.
_ERROR_BITS: Final = int(Health.IMU_TIMEOUT | Health.COVARIANCE_FAULT | Health.NUMERICAL_FAULT)


def stamp(t: float) -> tuple[int, int]:
    """``builtin_interfaces/Time`` (sec, nanosec) of ``t`` seconds (rounded to the nanosecond)."""
    sec, nsec = divmod(round(t * 1e9), 1_000_000_000)
    return sec, nsec


class _Layout:
    """A CDR layout precompiled from the constant frame ids: header bytes, then one struct for the numbers.

    CDR aligns each primitive to its size, counted from the end of the 4-byte encapsulation header.
    """

    def __init__(self) -> None:
        self.off = 0
        self.fmt = "<"

    def _align(self, n: int) -> None:
        pad = (-self.off) % n
        if pad:
            self.fmt += f"{pad}x"
            self.off += pad

    def prim(self, code: str, count: int = 1) -> _Layout:
        size = struct.calcsize("<" + code)
        self._align(size)
        self.fmt += f"{count}{code}" if count > 1 else code
        self.off += size * count
        return self

    def const_string(self, text: str) -> bytes:
        """A constant string: its bytes go in the constant part (``prim`` may not precede it)."""
        raw = text.encode() + b"\0"
        pad = (-self.off) % 4
        self.off += pad + 4 + len(raw)
        return b"\0" * pad + struct.pack("<I", len(raw)) + raw


@dataclass(frozen=True)
class _Precompiled:
    """stamp struct, the constant frame-id bytes (with the padding that follows), the struct of the rest."""

    head: bytes
    body: struct.Struct

    def pack(self, sec: int, nsec: int, values: tuple[Any, ...]) -> bytes:
        return CDR_LE_HEADER + _STAMP.pack(sec, nsec) + self.head + self.body.pack(*values)


_STAMP: Final = struct.Struct("<iI")


def _precompile(frame_ids: tuple[str, ...], body: list[tuple[str, int]]) -> _Precompiled:
    layout = _Layout()
    layout.off = 8  # after the stamp (int32 sec, uint32 nanosec)
    head = b"".join(layout.const_string(f) for f in frame_ids)
    # the padding between the constant part and the first number belongs to the constant part
    pad = (-layout.off) % struct.calcsize("<" + body[0][0])
    head += b"\0" * pad
    numbers = _Layout()
    numbers.off = layout.off + pad
    for code, count in body:
        numbers.prim(code, count)
    return _Precompiled(head, struct.Struct(numbers.fmt))


@dataclass(frozen=True, kw_only=True)
class FrameIds:
    """The frame ids of the messages."""

    world: str = "map"
    child: str = "base_link"
    navsat: str = "base_link"


class RosMessages:
    """Builds the ROS messages of navigation states for one configuration of frames, origin and distro.

    Parameters
    ----------
    frame_ids : FrameIds
    origin : EnuOrigin, optional
        The world frame's origin; None: the first state's position (fixed from then on).
    distro : str
        Whose message definitions rosbags uses (the ones here are the same from Humble on).
    hardware_id : str
        ``DiagnosticStatus.hardware_id`` (the vehicle name).
    """

    def __init__(
        self, frame_ids: FrameIds, *, origin: EnuOrigin | None = None, distro: str = "jazzy", hardware_id: str = ""
    ) -> None:
        self.frame_ids = f = frame_ids
        self.origin = origin
        self.store = typestore(distro)
        self.hardware_id = hardware_id
        self._odom = _precompile((f.world, f.child), [("d", 7), ("d", 36), ("d", 6), ("d", 36)])
        self._imu = _precompile((f.child,), [("d", 4), ("d", 9), ("d", 3), ("d", 9), ("d", 3), ("d", 9)])
        self._fix = _precompile((f.navsat,), [("b", 1), ("H", 1), ("d", 3), ("d", 9), ("B", 1)])
        self._accel = _precompile((f.child,), [("d", 3), ("d", 3), ("d", 36)])

    # ------------------------------------------------------------------------------------------------------
    # What every message of a state shares

    def prepare(self, state: NavState) -> Prepared:
        """The conversions of ``state`` that several messages use; fixes the origin at the first state."""
        if self.origin is None:
            self.origin = EnuOrigin(state.lat, state.lon, state.height)
        return Prepared(state, self.origin)

    # ------------------------------------------------------------------------------------------------------
    # Fast path: precompiled layouts

    def odometry(self, p: Prepared, t: float) -> bytes:
        sec, nsec = stamp(t)
        pos, q = p.position_enu, p.q_enu_flu
        twist = p.twist
        values = (
            *pos, q[1], q[2], q[3], q[0], *p.pose_cov, *twist, *p.twist_cov,
        )  # fmt: skip
        return self._odom.pack(sec, nsec, values)

    def imu(self, p: Prepared, t: float) -> bytes:
        sec, nsec = stamp(t)
        q = p.q_enu_flu
        values = (
            q[1], q[2], q[3], q[0], *p.orientation_cov,
            *frames.frd_to_flu(p.state.omega_ib_b), *p.body_rate_cov,
            0.0, 0.0, 0.0, -1.0, *([0.0] * 8),
        )  # fmt: skip
        return self._imu.pack(sec, nsec, values)

    def navsatfix(self, p: Prepared, t: float) -> bytes:
        sec, nsec = stamp(t)
        s = p.state
        status = STATUS_NO_FIX if s.health & Health.DEAD_RECKONING else STATUS_FIX
        values = (
            status, SERVICE_GPS, math.degrees(s.lat), math.degrees(s.lon), s.height,
            *p.position_cov, COVARIANCE_TYPE_KNOWN,
        )  # fmt: skip
        return self._fix.pack(sec, nsec, values)

    def accel(self, p: Prepared, t: float) -> bytes:
        sec, nsec = stamp(t)
        return self._accel.pack(sec, nsec, (0.0, 0.0, 0.0, *frames.frd_to_flu(p.state.alpha_ib_b), *p.accel_cov))

    def encode(self, msgtype: str, p: Prepared, t: float, extra: dict[str, str] | None = None) -> bytes:
        """CDR of ``msgtype`` for the prepared state ``p`` stamped ``t`` (Unix s); ``extra`` adds diagnostics."""
        if msgtype == ODOMETRY:
            return self.odometry(p, t)
        if msgtype == IMU:
            return self.imu(p, t)
        if msgtype == NAVSATFIX:
            return self.navsatfix(p, t)
        if msgtype == ACCEL:
            return self.accel(p, t)
        return bytes(self.store.serialize_cdr(self.reference(DIAGNOSTICS, p, t, extra), DIAGNOSTICS))

    # ------------------------------------------------------------------------------------------------------
    # Reference: rosbags' message objects

    def reference(self, msgtype: str, p: Prepared, t: float, extra: dict[str, str] | None = None) -> Any:
        """The rosbags message object of ``msgtype`` (serialize with ``self.store.serialize_cdr``)."""
        T = self.store.types
        sec, nsec = stamp(t)
        s = p.state

        def header(frame: str) -> Any:
            return T["std_msgs/msg/Header"](
                stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame
            )

        def vec(v: Any) -> Any:
            return T["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

        def quat(q: tuple[float, float, float, float]) -> Any:
            return T["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0])

        f = self.frame_ids
        if msgtype == ODOMETRY:
            pos = p.position_enu
            return T[ODOMETRY](
                header=header(f.world),
                child_frame_id=f.child,
                pose=T["geometry_msgs/msg/PoseWithCovariance"](
                    pose=T["geometry_msgs/msg/Pose"](
                        position=T["geometry_msgs/msg/Point"](x=pos[0], y=pos[1], z=pos[2]),
                        orientation=quat(p.q_enu_flu),
                    ),
                    covariance=np.array(p.pose_cov),
                ),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=vec(p.twist[:3]), angular=vec(p.twist[3:])),
                    covariance=np.array(p.twist_cov),
                ),
            )
        if msgtype == IMU:
            no_estimate = np.zeros(9)
            no_estimate[0] = -1.0
            return T[IMU](
                header=header(f.child),
                orientation=quat(p.q_enu_flu),
                orientation_covariance=np.array(p.orientation_cov),
                angular_velocity=vec(frames.frd_to_flu(s.omega_ib_b)),
                angular_velocity_covariance=np.array(p.body_rate_cov),
                linear_acceleration=vec((0.0, 0.0, 0.0)),
                linear_acceleration_covariance=no_estimate,
            )
        if msgtype == NAVSATFIX:
            return T[NAVSATFIX](
                header=header(f.navsat),
                status=T["sensor_msgs/msg/NavSatStatus"](
                    status=STATUS_NO_FIX if s.health & Health.DEAD_RECKONING else STATUS_FIX, service=SERVICE_GPS
                ),
                latitude=math.degrees(s.lat),
                longitude=math.degrees(s.lon),
                altitude=s.height,
                position_covariance=np.array(p.position_cov),
                position_covariance_type=COVARIANCE_TYPE_KNOWN,
            )
        if msgtype == ACCEL:
            return T[ACCEL](
                header=header(f.child),
                accel=T["geometry_msgs/msg/AccelWithCovariance"](
                    accel=T["geometry_msgs/msg/Accel"](
                        linear=vec((0.0, 0.0, 0.0)), angular=vec(frames.frd_to_flu(s.alpha_ib_b))
                    ),
                    covariance=np.array(p.accel_cov),
                ),
            )
        if msgtype == DIAGNOSTICS:
            return self._diagnostics(p, header(""), extra or {})
        raise ValueError(f"unknown message type {msgtype!r}; known: {', '.join(MESSAGE_TYPES)}")

    def _diagnostics(self, p: Prepared, hdr: Any, extra: dict[str, str]) -> Any:
        T = self.store.types
        s = p.state
        names = s.health_names()
        level = DIAG_OK if not s.health else DIAG_ERROR if s.health & _ERROR_BITS else DIAG_WARN
        tr = s.test_ratios
        values = {
            "mode": str(s.mode),
            "seq": str(s.seq),
            "time": repr(s.time),
            "health": str(s.health),
            "health_names": ",".join(names),
            "test_ratio.gyro": "" if tr.gyro is None else repr(tr.gyro),
            "test_ratio.gps_position": "" if tr.gps_position is None else repr(tr.gps_position),
            "test_ratio.gps_velocity": "" if tr.gps_velocity is None else repr(tr.gps_velocity),
            **extra,
        }
        kv = T["diagnostic_msgs/msg/KeyValue"]
        status = T["diagnostic_msgs/msg/DiagnosticStatus"](
            level=level,
            name="alphanav: navigation",
            message=", ".join(names) if names else "ok",
            hardware_id=self.hardware_id,
            values=[kv(key=k, value=v) for k, v in values.items()],
        )
        return T[DIAGNOSTICS](header=hdr, status=[status])


_N = N_STATES
_DV0, _EPS0, _DW0, _BAL0 = (BLOCKS[k].start for k in ("dv_n", "eps_n", "domega_b", "b_alpha"))
_POSE_FLAT: Final = [int(i) * _N + int(j) for i in frames.POSE_INDEX for j in frames.POSE_INDEX]
_POSE_SIGNS: Final = [float(a * b) for a in frames.POSE_SIGN for b in frames.POSE_SIGN]
_POSE_GET: Final = operator.itemgetter(*_POSE_FLAT)
_TWIST_GET: Final = operator.itemgetter(*[i * _N + j for i in range(_DV0, _DW0 + 3) for j in range(_DV0, _DW0 + 3)])
_FLU: Final = (1.0, -1.0, -1.0)
_FLU_SIGNS: Final = [a * b for a in _FLU for b in _FLU]
_BAL_GET: Final = operator.itemgetter(*[(_BAL0 + i) * _N + _BAL0 + j for i in range(3) for j in range(3)])
_POSE_DIAG: Final = [int(i) for i in frames.POSE_INDEX]
_ACCEL_LINEAR: Final = [-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0]
_ZEROS3: Final = [0.0, 0.0, 0.0]


class Prepared:
    """The conversions of one state that several messages share (computed once, on the publishing thread).

    The same numbers as :mod:`bridge.ros2.frames` computes with whole matrices (a test compares them), with as
    few numpy calls as possible: the pose covariance is a signed permutation of the filter's (an index gather),
    the twist covariance one ``J B J^T`` over the 9 states it depends on, the rest scalar arithmetic.

    Attributes
    ----------
    pose_cov, twist_cov : list of 36 floats
        Row major, as the messages carry them.
    body_rate_cov : list of 9 floats
        The angular-rate block of ``twist_cov`` (FLU).
    """

    __slots__ = (
        "accel_cov",
        "body_rate_cov",
        "orientation_cov",
        "pose_cov",
        "position_cov",
        "position_enu",
        "q_enu_flu",
        "state",
        "twist",
        "twist_cov",
    )

    def __init__(self, state: NavState, origin: EnuOrigin) -> None:
        self.state = state
        self.position_enu = origin.enu_offset(state.lat, state.lon, state.height)
        self.q_enu_flu = frames.q_enu_flu(state.q_nb)
        w, x, y, z = state.q_nb
        # C_bn rows, then D_FLU_FRD applied (rows 2 and 3 negated)
        c00, c01, c02 = 1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)
        c10, c11, c12 = -2 * (x * y - w * z), -(1 - 2 * (x * x + z * z)), -2 * (y * z + w * x)
        c20, c21, c22 = -2 * (x * z + w * y), -2 * (y * z - w * x), -(1 - 2 * (x * x + y * y))
        vn, ve, vd = state.v_eb_n
        # DC @ [v x]: row r of DC times the skew matrix of v
        rows = ((c00, c01, c02), (c10, c11, c12), (c20, c21, c22))
        jac: list[float] = []
        for a, b, c in rows:
            jac += (a, b, c, b * vd - c * ve, c * vn - a * vd, a * ve - b * vn, 0.0, 0.0, 0.0)
        jac += (0.0,) * 6 + (1.0, 0.0, 0.0) + (0.0,) * 6 + (0.0, -1.0, 0.0) + (0.0,) * 6 + (0.0, 0.0, -1.0)
        J = np.array(jac).reshape(6, 9)
        cov = state.covariance
        if cov is not None:
            self.pose_cov = [v * s for v, s in zip(_POSE_GET(cov), _POSE_SIGNS, strict=True)]
            block = np.array(_TWIST_GET(cov)).reshape(9, 9)
            twist_cov = J @ block @ J.T
            bal = [v * s for v, s in zip(_BAL_GET(cov), _FLU_SIGNS, strict=True)]
        else:
            var = [v * v for v in state.std]
            pose = [0.0] * 36
            for k, i in enumerate(_POSE_DIAG):
                pose[7 * k] = var[i]
            self.pose_cov = pose
            twist_cov = (J * np.array(var[_DV0 : _DW0 + 3])) @ J.T
            bal = [var[_BAL0], 0.0, 0.0, 0.0, var[_BAL0 + 1], 0.0, 0.0, 0.0, var[_BAL0 + 2]]
        self.twist_cov: list[float] = twist_cov.ravel().tolist()
        tc = self.twist_cov
        self.body_rate_cov = [tc[21], tc[22], tc[23], tc[27], tc[28], tc[29], tc[33], tc[34], tc[35]]
        pc = self.pose_cov
        self.position_cov = [pc[0], pc[1], pc[2], pc[6], pc[7], pc[8], pc[12], pc[13], pc[14]]
        self.orientation_cov = [pc[21], pc[22], pc[23], pc[27], pc[28], pc[29], pc[33], pc[34], pc[35]]
        self.accel_cov = _ACCEL_LINEAR + _ZEROS3 + bal[0:3] + _ZEROS3 + bal[3:6] + _ZEROS3 + bal[6:9]
        # velocity over the Earth in FLU, and the body rate relative to the world frame in FLU
        wx, wy, wz = frames.omega_nb_b_frd(state.omega_ib_b, state.q_nb, state.lat, state.height, state.v_eb_n)
        self.twist = (
            c00 * vn + c01 * ve + c02 * vd, c10 * vn + c11 * ve + c12 * vd, c20 * vn + c21 * ve + c22 * vd,
            wx, -wy, -wz,
        )  # fmt: skip
