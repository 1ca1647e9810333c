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
from alphanav.estimator.domain import Domain, above, any_finite, check_domains, count, setting, within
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
    node_id: int = setting(0, count(0, 127, note="0: the first node heard"))

    def __post_init__(self) -> None:
        check_domains(self)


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
    nodes: tuple[int, ...] = setting((), count(1, 127, note="node ids; empty: every node"))
    gps: InputMap | None = field(default_factory=lambda: InputMap(message=FIX2))
    specific_force: InputMap | None = field(default_factory=lambda: InputMap(message=RAW_IMU))
    angular_rate: InputMap | None = field(default_factory=lambda: InputMap(message=RAW_IMU))
    angular_acceleration: InputMap | None = field(default_factory=lambda: InputMap(message=ANGULAR_ACCELERATION))
    imu_value: str = "integral"
    time_policy: str = "host"
    time_offset_s: float = setting(0.0, any_finite("s"))
    max_jump_s: float = setting(1.0, above(0.0, "s"))
    restart_confirm: int = setting(3, count(1))
    sync_window_s: float = setting(10.0, above(0.0, "s"))
    sync_slew: float = setting(1e-3, Domain(lo=0.0, hi=0.1, lo_open=True, hi_open=True, unit="s/s"))
    sync_step_s: float = setting(0.5, above(0.0, "s"))
    min_fix_status: int = setting(3, count(2, 3, note="2: 2D fixes too, 3: 3D only"))
    max_node_health: int = setting(2, count(0, 3, note="0 OK, 1 WARNING, 2 ERROR, 3 CRITICAL"))
    silent_after_s: float = setting(3.0, above(0.0, "s"))
    transfer_timeout_s: float = setting(1.0, above(0.0, "s"))
    C_bs: Matrix3 = setting(IDENTITY, within(-1.0, 1.0))
    lever_arm_b: Vector3 = setting((0.0, 0.0, 0.0), any_finite("m"))

    def __post_init__(self) -> None:
        check_domains(self)
        for kind, allowed in INPUT_MESSAGES.items():
            m = getattr(self, kind)
            if m is not None and m.message not in allowed:
                raise ValueError(f"{kind}.message {m.message!r}: this input reads {' or '.join(allowed)}")
        if all(getattr(self, k) is None for k in INPUT_MESSAGES):
            raise ValueError("no input: map at least one of " + ", ".join(INPUT_MESSAGES))
        if len(set(self.nodes)) != len(self.nodes):
            raise ValueError(f"nodes must list distinct node ids, not {list(self.nodes)}")
        if self.imu_value not in IMU_VALUES:
            raise ValueError(f"imu_value must be one of {IMU_VALUES}, not {self.imu_value!r}")
        if self.time_policy not in TIME_POLICIES:
            raise ValueError(f"time_policy must be one of {TIME_POLICIES}, not {self.time_policy!r}")
        if all(math.isfinite(c) for row in self.C_bs for c in row):
            check_rotation(self.C_bs, "C_bs")

    def inputs(self) -> dict[str, InputMap]:
        """The mapped inputs by estimator kind."""
        return {k: m for k in INPUT_MESSAGES if (m := getattr(self, k)) is not None}
