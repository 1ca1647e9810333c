"""Configuration of a DroneCAN source: the bus, which nodes to hear, which message feeds which estimator input.

Frozen dataclasses of plain types, mapped from a ``[[can]]`` table with ``protocol = "dronecan"`` by the daemon's
TOML loader. The bus is the DBC driver's :class:`~drivers.can.config.BusConfig` (same interfaces, same reopen
policy). Each estimator input names the DSDL message that feeds it and, optionally, the one node it must come
from; ``node_id = 0`` takes the first node heard sending that message and rejects the others (``other_node``),
so two GNSS receivers never interleave into one stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from alphanav.drivers.can.config import IDENTITY, TIME_POLICIES, BusConfig, Matrix3, check_rotation
from alphanav.estimator.samples import Vector3

from .types import ANGULAR_ACCELERATION, FIX2, RAW_IMU

#: Which value of ``RawIMU`` becomes the sample: the integral over ``integration_interval`` divided by it (float32,
#: the mean over the interval), or the latest sample (float16).
IMU_VALUES = ("integral", "latest")

#: The estimator inputs and the messages that may feed them.
INPUT_MESSAGES: dict[str, tuple[str, ...]] = {
    "gps": (FIX2,),
    "specific_force": (RAW_IMU,),
    "angular_rate": (RAW_IMU,),
    "angular_acceleration": (ANGULAR_ACCELERATION,),
}


@dataclass(frozen=True, kw_only=True)
class InputMap:
    """One estimator input: the DSDL message (full name) and the node it comes from (0: the first one heard)."""

    message: str
    node_id: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.node_id <= 127:
            raise ValueError(f"node_id must be 1..127 (0: the first node heard), not {self.node_id}")


@dataclass(frozen=True, kw_only=True)
class DroneCanConfig:
    """A CAN bus read as DroneCAN (UAVCAN v0).

    Attributes
    ----------
    source : str
        The source's name in samples, counters and logs.
    bus : BusConfig
        The python-can bus (as the DBC driver's).
    nodes : tuple of int
        Node ids heard at all (others are filtered, counted); empty: every node.
    gps, specific_force, angular_rate, angular_acceleration : InputMap or None
        Which message feeds each estimator input (None: not read from this source).
    imu_value : str
        ``"integral"`` or ``"latest"`` (see :data:`IMU_VALUES`); ``integral`` falls back to the latest sample
        when ``integration_interval`` is not positive.
    time_policy : str
        ``"host"``: the transfer's ``timestamp`` mapped onto the host clock by the estimated offset of the node's
        clock (:class:`drivers.clocksync.ClockOffset`, as the MAVLink driver); ``"sensor"``: the timestamp plus
        ``time_offset_s``; ``"receive"``: the receive time of the transfer's first frame.
    time_offset_s : float
        ``sensor`` policy: added to the node's timestamp, s.
    max_jump_s : float
        A timestamp whose step differs from the receive time's step by more than this is a jump, s.
    restart_confirm : int
        Transfers in a row on a new timeline that make it a node restart (else each is ``time_jump``).
    sync_window_s, sync_slew, sync_step_s : float
        The clock-offset estimator (``host`` policy), as in the MAVLink driver's ``time`` table.
    min_fix_status : int
        Lowest ``Fix2.status`` accepted: 3 (3D fix, default) or 2 (2D fixes too).
    max_node_health : int
        Highest ``NodeStatus.health`` whose data is used: 0 OK, 1 WARNING, 2 ERROR (default), 3 CRITICAL.
    silent_after_s : float
        A node heard before is reported silent after this long without a transfer, s (NodeStatus'
        ``OFFLINE_TIMEOUT_MS`` by default).
    transfer_timeout_s : float
        A multi-frame transfer with no frame for this long is given up (counted ``incomplete_transfer``), s.
    C_bs : 3x3 tuple
        Rotation from the IMU's axes (RawIMU, the angular-accelerometer triad) to the body frame.
    lever_arm_b : Vector3
        GNSS antenna position relative to the IMU, body frame, m.
    """

    source: str = "dronecan"
    bus: BusConfig = field(default_factory=BusConfig)
    nodes: tuple[int, ...] = ()
    gps: InputMap | None = field(default_factory=lambda: InputMap(message=FIX2))
    specific_force: InputMap | None = field(default_factory=lambda: InputMap(message=RAW_IMU))
    angular_rate: InputMap | None = field(default_factory=lambda: InputMap(message=RAW_IMU))
    angular_acceleration: InputMap | None = field(default_factory=lambda: InputMap(message=ANGULAR_ACCELERATION))
    imu_value: str = "integral"
    time_policy: str = "host"
    time_offset_s: float = 0.0
    max_jump_s: float = 1.0
    restart_confirm: int = 3
    sync_window_s: float = 10.0
    sync_slew: float = 1e-3
    sync_step_s: float = 0.5
    min_fix_status: int = 3
    max_node_health: int = 2
    silent_after_s: float = 3.0
    transfer_timeout_s: float = 1.0
    C_bs: Matrix3 = IDENTITY
    lever_arm_b: Vector3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        for kind, allowed in INPUT_MESSAGES.items():
            m = getattr(self, kind)
            if m is not None and m.message not in allowed:
                raise ValueError(f"{kind}.message {m.message!r}: this input reads {' or '.join(allowed)}")
        if all(getattr(self, k) is None for k in INPUT_MESSAGES):
            raise ValueError("no input: map at least one of " + ", ".join(INPUT_MESSAGES))
        if any(not 1 <= n <= 127 for n in self.nodes) or len(set(self.nodes)) != len(self.nodes):
            raise ValueError(f"nodes must list distinct node ids 1..127, not {list(self.nodes)}")
        if self.imu_value not in IMU_VALUES:
            raise ValueError(f"imu_value must be one of {IMU_VALUES}, not {self.imu_value!r}")
        if self.time_policy not in TIME_POLICIES:
            raise ValueError(f"time_policy must be one of {TIME_POLICIES}, not {self.time_policy!r}")
        if not math.isfinite(self.time_offset_s):
            raise ValueError("time_offset_s must be finite")
        if not (self.max_jump_s > 0 and self.restart_confirm >= 1 and self.sync_window_s > 0):
            raise ValueError("max_jump_s and sync_window_s must be positive and restart_confirm >= 1")
        if not (0 < self.sync_slew < 0.1 and self.sync_step_s > 0):
            raise ValueError("sync_slew must be in (0, 0.1) and sync_step_s positive")
        if self.min_fix_status not in (2, 3):
            raise ValueError(f"min_fix_status must be 2 (2D) or 3 (3D), not {self.min_fix_status}")
        if not 0 <= self.max_node_health <= 3:
            raise ValueError(f"max_node_health must be 0..3, not {self.max_node_health}")
        if not (self.silent_after_s > 0 and self.transfer_timeout_s > 0):
            raise ValueError("silent_after_s and transfer_timeout_s must be positive")
        check_rotation(self.C_bs, "C_bs")
        if not all(math.isfinite(v) for v in self.lever_arm_b):
            raise ValueError("lever_arm_b must be finite")

    def inputs(self) -> dict[str, InputMap]:
        """The mapped inputs by estimator kind."""
        return {k: m for k in INPUT_MESSAGES if (m := getattr(self, k)) is not None}
