"""PX4's ``px4_msgs/msg/VehicleOdometry`` over Zenoh, for PX4's zenoh module (experimental, off by default).

PX4 (v1.17, experimental) bridges uORB topics over Zenoh with rmw_zenoh's keys; its default subscriptions include
``/fmu/in/vehicle_visual_odometry`` and ``/fmu/in/vehicle_mocap_odometry`` of type ``px4_msgs/msg/VehicleOdometry``,
which EKF2 fuses as external vision (``EKF2_EV_CTRL``). Configured as a ``[[ros2.topics]]`` entry of this type, the
ROS 2 output publishes it on ``<domain>/fmu/in/vehicle_visual_odometry/px4_msgs::msg::dds_::VehicleOdometry_/
RIHS01_<hash>`` with the rmw_zenoh attachment, the hash computed by rosbags from the definition below (PX4's
``msg/versioned/VehicleOdometry.msg``, ``MESSAGE_VERSION = 0``; a PX4 built from another version of the message
has another hash, and its subscriber does not match).

Payload: CDR little endian, 118 bytes. PX4's subscriber reads it as XCDR2 from offset 4; for this message the two
encodings are the same bytes, since its only 8-byte fields (``timestamp``, ``timestamp_sample``) come first, at
offsets 0 and 8, and everything after them needs at most 4-byte alignment.

Fields: ``pose_frame = POSE_FRAME_NED``, ``position`` NED from the ROS output's origin (ENU origin, the same
point), ``q = q_nb`` (w, x, y, z), body FRD to NED; ``velocity_frame = VELOCITY_FRAME_NED``, ``velocity =
v_eb_n``; ``angular_velocity``: body rate relative to the local frame, FRD; variances: the diagonals of the
position and velocity blocks (NED) and of the attitude error expressed in the body frame (``C_bn P_eps C_bn^T``,
as the message defines it); ``reset_counter`` +1 on a GPS or gyro reset, an angular-accelerometer bias relearn, a
new alignment, or time going back; ``quality`` 0 (PX4: "unused").

Time: PX4's zenoh module has no time synchronization yet: its subscriber overwrites ``timestamp`` with its own
receive time, and EKF2 takes ``timestamp_sample`` as the measurement's time of validity. ``timestamp_sample`` is
the state's time on the autopilot's clock when one is known (the MAVLink ODOMETRY output's TIMESYNC offset, when
it runs beside this one), else the state's time on this host's monotonic clock, which PX4 cannot relate to its
own. MAVLink ODOMETRY (``[mavlink_out]``) is the recommended path into EKF2.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from typing import Any, Final

import numpy as np

from alphanav.estimator.health import Health
from alphanav.estimator.indices import BLOCKS, N_STATES
from alphanav.estimator.state import NavState

from .frames import omega_nb_b_frd

PX4_ODOMETRY: Final = "px4_msgs/msg/VehicleOdometry"

#: PX4's msg/versioned/VehicleOdometry.msg (MESSAGE_VERSION = 0), comments left out (they are not hashed).
DEFINITION: Final = """
uint32 MESSAGE_VERSION = 0
uint64 timestamp
uint64 timestamp_sample
uint8 pose_frame
uint8 POSE_FRAME_UNKNOWN = 0
uint8 POSE_FRAME_NED = 1
uint8 POSE_FRAME_FRD = 2
float32[3] position
float32[4] q
uint8 velocity_frame
uint8 VELOCITY_FRAME_UNKNOWN = 0
uint8 VELOCITY_FRAME_NED = 1
uint8 VELOCITY_FRAME_FRD = 2
uint8 VELOCITY_FRAME_BODY_FRD = 3
float32[3] velocity
float32[3] angular_velocity
float32[3] position_variance
float32[3] orientation_variance
float32[3] velocity_variance
uint8 reset_counter
int8 quality
"""
POSE_FRAME_NED, VELOCITY_FRAME_NED = 1, 1
_RESETS: Final = (Health.GPS_RESET, Health.GYRO_RESET, Health.ANGULAR_ACCEL_BIAS_RELEARN)
_lock = threading.Lock()


def register(store: Any) -> None:
    """Add ``px4_msgs/msg/VehicleOdometry`` to a rosbags typestore (once)."""
    from rosbags.typesys import get_types_from_msg

    with _lock:
        if PX4_ODOMETRY not in store.types:
            store.register(get_types_from_msg(DEFINITION, PX4_ODOMETRY))


class Px4Odometry:
    """Builds VehicleOdometry messages of successive states (keeps the reset counter).

    Parameters
    ----------
    store : rosbags Typestore
    autopilot_time : callable(state, t_recv) -> float or None, optional
        The state's time of validity on the autopilot's clock, s; None (or no callable): the host's clock.
    """

    def __init__(
        self, store: Any, *, autopilot_time: Callable[[NavState, float | None], float | None] | None = None
    ) -> None:
        register(store)
        self.store = store
        self._type = store.types[PX4_ODOMETRY]
        self._autopilot_time = autopilot_time
        self.reset_counter = 0
        self._last_health = 0
        self._last_time: float | None = None

    def _count_reset(self, state: NavState) -> None:
        rising = state.health & ~self._last_health
        jumped = any(rising & bit for bit in _RESETS) or (self._last_time is not None and state.time < self._last_time)
        if jumped:
            self.reset_counter = (self.reset_counter + 1) % 256
        self._last_health, self._last_time = state.health, state.time

    def message(self, state: NavState, position_enu: tuple[float, float, float], t_recv: float | None) -> Any:
        """The rosbags message of ``state`` (``position_enu``: from the ROS output's origin)."""
        self._count_reset(state)
        t = self._autopilot_time(state, t_recv) if self._autopilot_time is not None else None
        t_us = max(0, round((state.time if t is None else t) * 1e6))
        if state.covariance is not None:  # the full matrix when published (as every output), else the std
            P = np.array(state.covariance, dtype=float).reshape(N_STATES, N_STATES)
            var = np.diag(P).copy()
            P_eps = P[BLOCKS["eps_n"], BLOCKS["eps_n"]]
        else:
            var = np.square(np.array(state.std, dtype=float))
            P_eps = np.diag(var[BLOCKS["eps_n"]])
        w, x, y, z = state.q_nb
        C_bn = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y + w * z), 2 * (x * z - w * y)],
                [2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)],
                [2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)],
            ]
        )
        e, n, u = position_enu
        rate = omega_nb_b_frd(state.omega_ib_b, state.q_nb, state.lat, state.height, state.v_eb_n)
        f32 = np.float32
        return self._type(
            timestamp=t_us,
            timestamp_sample=t_us,
            pose_frame=POSE_FRAME_NED,
            position=np.array([n, e, -u], dtype=f32),
            q=np.array(state.q_nb, dtype=f32),
            velocity_frame=VELOCITY_FRAME_NED,
            velocity=np.array(state.v_eb_n, dtype=f32),
            angular_velocity=np.array(rate, dtype=f32),
            position_variance=var[BLOCKS["dp_n"]].astype(f32),
            orientation_variance=np.diag(C_bn @ P_eps @ C_bn.T).astype(f32),
            velocity_variance=var[BLOCKS["dv_n"]].astype(f32),
            reset_counter=self.reset_counter,
            quality=0,
        )

    def encode(self, state: NavState, position_enu: tuple[float, float, float], t_recv: float | None) -> bytes:
        """CDR of :meth:`message`."""
        msg = self.message(state, position_enu, t_recv)
        if not all(math.isfinite(float(v)) for v in (*msg.position, *msg.q, *msg.velocity)):
            raise ValueError(f"state seq {state.seq}: non-finite position, attitude or velocity")
        return bytes(self.store.serialize_cdr(msg, PX4_ODOMETRY))
